"""Renderer benchmark: one JSON object per line, {"name", "median_ms", "runs", ...}.

    python benchmarks/render.py [--region DE14] [--runs 15]

* scene build of a 257 x 257 landscape (numpy scene and GPU upload, nothing cached);
* a view end to end (draw, read back, JPEG encode) at 1024 x 768 and 2048 x 1536 in each
  style, plus a close-up in which the near trees are meshes;
* throughput of 8 different uncached views (8 new scenes) submitted at once to two render
  workers, as the store does, and the latency of one such view alone; each against the same
  views with the scene built, planned and lit inside the GL job (the pipeline before the scene
  moved off the GL thread), measured in the same run, round by round;
* the peer: pyvista (VTK) rendering the same terrain mesh with the same trees as cone glyphs
  offscreen on the same machine, screenshot and JPEG encode included, with the ratio to ours.

pyvista is a benchmark-only dependency (the ``bench`` extra).
"""
from __future__ import annotations

import argparse
import io
import json
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from engine.landscape import generate  # noqa: E402
from engine.render import ViewParams, camera_for, context, render_view  # noqa: E402
from engine.render.encode import encode  # noqa: E402
from engine.render.gpu import Stage, StagedScene  # noqa: E402
from engine.render.instances import BROADLEAF, BUSH, CONIFER, ORCHARD  # noqa: E402
from engine.render.lighting import lighting, view_block  # noqa: E402
from engine.render.pipeline import SCENES, passes  # noqa: E402
from engine.render.plan import View, plan_view  # noqa: E402
from engine.render.scene import Scene, build_scene  # noqa: E402
from engine.render.styles import STYLES  # noqa: E402
from engine.spec import preset_spec  # noqa: E402


def timed(fn, runs: int) -> list[float]:
    fn()   # warm: shaders, caches
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1000)
    return out


def emit(name: str, times: list[float], **extra) -> float:
    median = statistics.median(times)
    print(json.dumps({"name": name, "median_ms": round(median, 2), "runs": len(times), **extra}), flush=True)
    return median


def scene_build(landscape, scenario: str, runs: int) -> None:
    def job(ctx, state):
        stage = Stage(ctx)
        times, count = [], 0
        for _ in range(runs + 1):
            t = time.perf_counter()
            scene = Scene((landscape.key, scenario), build_scene(landscape, scenario))
            staged = StagedScene(stage, scene)
            ctx.finish()
            times.append((time.perf_counter() - t) * 1000)
            count = len(scene.data.instances)
            staged.release()
        stage.release()
        return times[1:], count
    times, count = context.run(job)
    emit(f"scene_build_{landscape.dem.shape[0]}", times, instances=count)


def render_in_gl_job(landscape, scenario: str, params: ViewParams) -> bytes:
    """A view as the pipeline made it before: the scene built, planned and lit in the GL job,
    so that every render worker queues behind that work. The same steps and bytes."""
    cam, style = camera_for(landscape, params), STYLES[params.style]
    draw = passes(params.style)

    def job(ctx, state):
        if "stage" not in state:
            state["stage"] = Stage(ctx)
        stage = state["stage"]
        scene = Scene((landscape.key, scenario), build_scene(landscape, scenario))
        light = lighting(params.datetime, landscape.lat, landscape.lon)
        block = view_block(cam, light, scene.data, highlight=params.highlight, background=None,
                           visibility=style.visibility)
        view = View(scene=scene, plan=plan_view(scene, cam, style), block=block,
                    surface=scene.surface(light.sun), width=cam.width, height=cam.height, background=None)
        return draw(stage, view)

    return encode(context.run(job), params.format, params.quality)


class Fresh:
    """Landscapes no view has seen: a new seed for each, so every scene is built anew."""

    def __init__(self, regions=("RO024", "MT00", "DE14", "SE061")):
        self.regions, self.seed = regions, 1000

    def views(self, n: int) -> list[tuple]:
        out = []
        while len(out) < n:
            self.seed += 1
            for region in self.regions:
                ls = generate(preset_spec(region, seed=self.seed))
                out += [(ls, "baseline"), (ls, "CAP209")]
        return out[:n]


def throughput(rounds: int) -> None:
    """8 different uncached views at once on two workers (the store's), rounds of the current
    pipeline and of the scene-in-the-GL-job one taking turns; then one such view alone."""
    params = ViewParams(width=1024, height=768)
    ways = {"now": render_view, "in_gl_job": render_in_gl_job}
    fresh, walls, alone = Fresh(), {w: [] for w in ways}, {w: [] for w in ways}
    with ThreadPoolExecutor(max_workers=2) as workers:
        def batch(way: str) -> float:
            views = fresh.views(8)
            t = time.perf_counter()
            list(workers.map(lambda v: ways[way](v[0], v[1], params), views))
            return time.perf_counter() - t

        for way in ways:
            batch(way)   # warm: kernels, shaders
        for i in range(rounds):
            for way in (list(ways) if i % 2 else list(ways)[::-1]):   # turns, each first as often
                walls[way].append(batch(way))
                SCENES.clear()
    for i in range(rounds * 2):
        for way in (list(ways) if i % 2 else list(ways)[::-1]):
            fn = ways[way]
            ls, scenario = fresh.views(1)[0]
            t = time.perf_counter()
            fn(ls, scenario, params)
            alone[way].append((time.perf_counter() - t) * 1000)
            SCENES.clear()
    rate = {w: 8 / statistics.median(walls[w]) for w in ways}
    print(json.dumps({"name": "throughput_8_uncached_views_1024x768",
                      "views_per_s": round(rate["now"], 2),
                      "peer_views_per_s": round(rate["in_gl_job"], 2),
                      "ratio_to_scene_in_gl_job": round(rate["now"] / rate["in_gl_job"], 2),
                      "rounds": rounds}), flush=True)
    latency = {w: statistics.median(alone[w]) for w in ways}
    emit("view_uncached_scene_1024x768", alone["now"],
         ratio_to_scene_in_gl_job=round(latency["now"] / latency["in_gl_job"], 2))


def pyvista_peer(landscape, scenario: str, params: ViewParams, runs: int) -> tuple[list[float], int]:
    """The same terrain (every DEM vertex) and the same trees (a cone glyph each) in pyvista."""
    import pyvista as pv
    from PIL import Image

    data = build_scene(landscape, scenario)
    rows, cols, cs = data.rows, data.cols, data.cellsize
    x = (np.arange(cols) + 0.5) * cs
    y = (rows - np.arange(rows) - 0.5) * cs
    gx, gy = np.meshgrid(x, y)
    terrain = pv.StructuredGrid(gx, gy, data.heights.astype(float))
    from engine.landuse import palette
    terrain.point_data["rgb"] = palette()[data.landuse].reshape(-1, 3)

    inst = data.instances
    trees = inst[np.isin(inst[:, 7], (CONIFER, BROADLEAF, BUSH, ORCHARD))]
    points = pv.PolyData(trees[:, :3].astype(float))
    points.point_data["size"] = trees[:, 3].astype(float)
    forest = points.glyph(geom=pv.Cone(center=(0, 0, 0.5), direction=(0, 0, 1), height=1.0, radius=0.3,
                                       resolution=6), scale="size", orient=False)

    cam = camera_for(landscape, params)
    pl = pv.Plotter(off_screen=True, window_size=(params.width, params.height))
    pl.add_mesh(terrain, scalars="rgb", rgb=True)
    pl.add_mesh(forest, color=(0.15, 0.3, 0.12))
    pl.set_background((0.74, 0.82, 0.90))
    pl.camera.position, pl.camera.focal_point, pl.camera.up = tuple(cam.eye), tuple(cam.poi), tuple(cam.up)
    pl.camera.view_angle = params.aov
    pl.camera.clipping_range = (cam.near, cam.far)

    def frame():
        pl.render()
        img = pl.screenshot(return_img=True)
        out = io.BytesIO()
        Image.fromarray(img).save(out, "JPEG", quality=params.quality)

    times = timed(frame, runs)
    pl.close()
    return times, len(trees)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--region", default="DE14", help="preset to generate (257 x 257)")
    ap.add_argument("--scenario", default="CAP209")
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--no-peer", action="store_true", help="skip pyvista")
    ap.add_argument("--throughput-rounds", type=int, default=7,
                    help="rounds of 8 uncached views per pipeline")
    args = ap.parse_args()

    landscape = generate(preset_spec(args.region, n=8))
    context.start()
    scene_build(landscape, args.scenario, max(5, args.runs // 2))
    throughput(args.throughput_rounds)

    def view(params: ViewParams) -> list[float]:
        return timed(lambda: render_view(landscape, args.scenario, params), args.runs)

    ours = {}
    for style in ("realistic", "schematic"):
        for w, h in ((1024, 768), (2048, 1536)):
            ours[(style, w)] = emit(f"view_{style}_{w}x{h}", view(ViewParams(style=style, width=w, height=h)))
        emit(f"view_{style}_1024x768_closeup", view(ViewParams(style=style, pitch=12, distance=900)))

    if not args.no_peer:
        params = ViewParams(style="realistic")
        times, trees = pyvista_peer(landscape, args.scenario, params, max(5, args.runs // 2))
        peer = statistics.median(times)
        emit("peer_pyvista_1024x768", times, trees=trees,
             ratio_to_realistic=round(peer / ours[("realistic", 1024)], 2))
    context.stop()


if __name__ == "__main__":
    main()
