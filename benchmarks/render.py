"""Renderer benchmark: one JSON object per line, {"name", "median_ms", "min_ms", "max_ms", "runs", ...}.

    python benchmarks/render.py [--region DE14] [--runs 21] [--no-peer]

* scene_build_257_cold: a 257 x 257 scene from the landscape to the GPU (build_scene, the
  Scene's terrain mesh, chunk boxes and apron, the upload) with nothing kept: the terrain mesh
  and unit mesh caches (engine.render.meshes, lru_cache) cleared and a new GL Stage (its index
  buffers) each run; beside it scene_build_257_mesh_kept, a second scene of the same grid size
  (the mesh and index buffer already there), as a replica serving many landscapes meets it.
* views end to end (plan, sun shadows, draw, read back, JPEG encode) in each style, 1024 x 768
  and 2048 x 1536, with and without anti-aliasing, each twice: ``_repeated`` (one camera and
  date for every run: the sun's shadows and the plan's inputs stay warm) and ``_new`` (camera
  and date new in every run, from a fixed sequence: the shadows are cast anew each time);
  plus a close-up in which the near trees are meshes.
* antialiasing_edges_<style>: the share of pixels along strong edges that take an intermediate
  value, without and with anti-aliasing and in a 2x supersampled render (benchmarks/edges.py).
* throughput of 8 different uncached views (8 new scenes) submitted at once to two render
  workers, as the store does, and the latency of one such view alone; each against the same
  views with the scene built, planned and lit inside the GL job, round by round.
* the peer: pyvista (VTK) rendering the same terrain mesh with the same trees as cone glyphs
  offscreen, screenshot and JPEG encode included, in two pairings measured in turns with ours
  in one loop: pyvista with MSAA off against our views without anti-aliasing, and pyvista as
  configured by default (MSAA; llvmpipe gives it 4 samples) against ours with it.

Budgets (2 cores, llvmpipe): realistic 1024 x 768 with anti-aliasing <= 70 ms, schematic
<= 55 ms, and >= 3x pyvista in both pairings. pyvista is benchmark-only (the ``bench`` extra).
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

from benchmarks.edges import edge_shares
from engine.landscape import generate
from engine.render import (
    ViewParams,
    camera_for,
    context,
    meshes,
    render_pixels,
    render_view,
)
from engine.render.encode import encode
from engine.render.gpu import Stage, StagedScene
from engine.render.instances import BROADLEAF, BUSH, CONIFER, ORCHARD
from engine.render.lighting import lighting, view_block
from engine.render.pipeline import SCENES, passes
from engine.render.plan import View, plan_view
from engine.render.scene import Scene, build_scene
from engine.render.styles import STYLES
from engine.spec import preset_spec

BUDGET_MS = {"realistic": 70.0, "schematic": 55.0}
PEER_RATIO = 3.0


def summary(times: list[float]) -> dict:
    return {"median_ms": round(statistics.median(times), 2), "min_ms": round(min(times), 2),
            "max_ms": round(max(times), 2), "runs": len(times)}


def emit(name: str, times: list[float], cpu: list[float] | None = None, **extra) -> float:
    """A row; ``cpu``: the process's CPU time of each run (the render thread, llvmpipe's
    threads, the encoder), which a machine shared with other work inflates much less than
    the wall time."""
    if cpu:
        extra = {"cpu_median_ms": round(statistics.median(cpu), 2), "cpu_min_ms": round(min(cpu), 2), **extra}
    print(json.dumps({"name": name, **summary(times), **extra}), flush=True)
    return statistics.median(times)


def clocked(fn) -> tuple[float, float]:
    """(wall ms, process CPU ms) of one call."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return (time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000


def timed(fn, runs: int) -> list[float]:
    fn()   # warm: shaders, caches
    out = []
    for i in range(runs):
        t = time.perf_counter()
        fn(i)
        out.append((time.perf_counter() - t) * 1000)
    return out


def scene_build(landscape, scenario: str, runs: int) -> None:
    def job(ctx, state):
        times = {"cold": [], "mesh_kept": []}
        count = 0
        kept = Stage(ctx)
        for i in range(2 * runs + 2):
            cold = i % 2 == 0
            if cold:
                meshes.terrain_mesh.cache_clear()
                meshes.unit_meshes.cache_clear()
            t = time.perf_counter()
            stage = Stage(ctx) if cold else kept
            scene = Scene((landscape.key, scenario), build_scene(landscape, scenario))
            staged = StagedScene(stage, scene)
            ctx.finish()
            elapsed = (time.perf_counter() - t) * 1000
            count = len(scene.data.instances)
            staged.release()
            if cold:
                stage.release()
            if i >= 2:   # the first of each: numba's and the driver's first calls
                times["cold" if cold else "mesh_kept"].append(elapsed)
        kept.release()
        return times, count
    times, count = context.run(job)
    n = landscape.dem.shape[0]
    emit(f"scene_build_{n}_cold", times["cold"], instances=count,
         cleared="terrain_mesh and unit_meshes lru_caches, the GL Stage (index buffers)")
    emit(f"scene_build_{n}_mesh_kept", times["mesh_kept"], instances=count,
         kept="terrain mesh and its index buffer of this grid size (a second scene of it)")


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
                    surface=scene.surface(light.sun), width=cam.width, height=cam.height, background=None,
                    antialias=params.antialias)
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
    rate = {w: [8 / s for s in walls[w]] for w in ways}
    print(json.dumps({"name": "throughput_8_uncached_views_1024x768",
                      "views_per_s": round(statistics.median(rate["now"]), 2),
                      "min_views_per_s": round(min(rate["now"]), 2),
                      "max_views_per_s": round(max(rate["now"]), 2),
                      "peer_views_per_s": round(statistics.median(rate["in_gl_job"]), 2),
                      "ratio_to_scene_in_gl_job": round(statistics.median(rate["now"])
                                                        / statistics.median(rate["in_gl_job"]), 2),
                      "rounds": rounds}), flush=True)
    latency = {w: statistics.median(alone[w]) for w in ways}
    emit("view_uncached_scene_1024x768", alone["now"],
         ratio_to_scene_in_gl_job=round(latency["now"] / latency["in_gl_job"], 2))


def new_view(params: ViewParams, i: int) -> ViewParams:
    """The i-th of a fixed sequence of new cameras and dates around the landscape: yaw, pitch
    and distance vary, and the date and hour (so the sun, and its shadows, are new each time)."""
    rng = np.random.default_rng(1000 + i)
    day, hour = 1 + int(rng.integers(0, 28)), 8 + int(rng.integers(0, 9))
    return params.model_copy(update={
        "yaw": float(rng.uniform(0, 360)), "pitch": float(rng.uniform(12, 35)),
        "distance": float(rng.uniform(3500, 6500)),
        "datetime": f"2025-{4 + int(rng.integers(0, 6)):02d}-{day:02d}"
                    f"T{hour:02d}:{int(rng.integers(0, 60)):02d}:00"})


def views(landscape, scenario: str, runs: int) -> dict:
    """Every style x size x anti-aliasing, repeated and new; returns the medians by row name."""
    medians = {}
    for style in ("realistic", "schematic"):
        for w, h in ((1024, 768), (2048, 1536)):
            for aa in (True, False):
                params = ViewParams(style=style, width=w, height=h, antialias=aa)
                name = f"view_{style}_{w}x{h}{'' if aa else '_no_aa'}"
                wall = {"repeated": [], "new": []}
                cpu = {"repeated": [], "new": []}
                render_view(landscape, scenario, params)                       # warm
                for i in range(runs):   # in turns, so that both meet the same machine
                    for kind in (("repeated", "new") if i % 2 else ("new", "repeated")):
                        p = params if kind == "repeated" else new_view(params, i)
                        ms, cpu_ms = clocked(lambda: render_view(landscape, scenario, p))
                        wall[kind].append(ms)
                        cpu[kind].append(cpu_ms)
                budget = {"budget_ms": BUDGET_MS[style]} if aa and w == 1024 else {}
                for kind in ("repeated", "new"):
                    medians[f"{name}_{kind}"] = emit(f"{name}_{kind}", wall[kind], cpu[kind], **budget)
        closeup = ViewParams(style=style, pitch=12, distance=900)
        emit(f"view_{style}_1024x768_closeup",
             timed(lambda i=0: render_view(landscape, scenario, closeup), runs))
    return medians


def antialiasing_edges(landscape, scenario: str) -> None:
    for style in ("realistic", "schematic"):
        params = ViewParams(style=style, antialias=False)
        raw = render_pixels(landscape, scenario, params)[0]
        smooth = render_pixels(landscape, scenario, params.model_copy(update={"antialias": True}))[0]
        double = render_pixels(landscape, scenario,
                               params.model_copy(update={"width": 2048, "height": 1536}))[0]
        print(json.dumps({"name": f"antialiasing_edges_{style}_1024x768",
                          "intermediate_share": edge_shares(raw, smooth, double)}), flush=True)


class Pyvista:
    """The same terrain (every DEM vertex) and the same trees (a cone glyph each) in pyvista,
    with its default anti-aliasing (MSAA) or with none."""

    def __init__(self, landscape, scenario: str, params: ViewParams, msaa: bool):
        import pyvista as pv

        from engine.landuse import palette
        data = build_scene(landscape, scenario)
        rows, cols, cs = data.rows, data.cols, data.cellsize
        x = (np.arange(cols) + 0.5) * cs
        y = (rows - np.arange(rows) - 0.5) * cs
        gx, gy = np.meshgrid(x, y)
        terrain = pv.StructuredGrid(gx, gy, data.heights.astype(float))
        terrain.point_data["rgb"] = palette()[data.landuse].reshape(-1, 3)
        inst = data.instances
        trees = inst[np.isin(inst[:, 7], (CONIFER, BROADLEAF, BUSH, ORCHARD))]
        points = pv.PolyData(trees[:, :3].astype(float))
        points.point_data["size"] = trees[:, 3].astype(float)
        forest = points.glyph(geom=pv.Cone(center=(0, 0, 0.5), direction=(0, 0, 1), height=1.0, radius=0.3,
                                           resolution=6), scale="size", orient=False)
        cam = camera_for(landscape, params)
        self.pl = pl = pv.Plotter(off_screen=True, window_size=(params.width, params.height))
        if not msaa:
            pl.disable_anti_aliasing()
        pl.add_mesh(terrain, scalars="rgb", rgb=True)
        pl.add_mesh(forest, color=(0.15, 0.3, 0.12))
        pl.set_background((0.74, 0.82, 0.90))
        pl.camera.position, pl.camera.focal_point = tuple(cam.eye), tuple(cam.poi)
        pl.camera.up = tuple(cam.up)
        pl.camera.view_angle = params.aov
        pl.camera.clipping_range = (cam.near, cam.far)
        self.quality, self.trees = params.quality, len(trees)
        self.frame()
        self.samples = int(pl.ren_win.GetMultiSamples())

    def frame(self) -> None:
        from PIL import Image
        self.pl.render()
        img = self.pl.screenshot(return_img=True)
        Image.fromarray(img).save(io.BytesIO(), "JPEG", quality=self.quality)

    def close(self) -> None:
        self.pl.close()


def peer_pairings(landscape, scenario: str, runs: int) -> None:
    """pyvista without MSAA against ours without anti-aliasing, pyvista's default MSAA against
    ours with it: all four in turns in one loop, repeated camera (as pyvista renders it)."""
    base = ViewParams(style="realistic")
    peers = {aa: Pyvista(landscape, scenario, base, msaa=aa) for aa in (False, True)}
    ours = {aa: base.model_copy(update={"antialias": aa}) for aa in (False, True)}
    times = {(who, aa): [] for who in ("ours", "peer") for aa in (False, True)}
    cpu = {key: [] for key in times}
    for aa in (False, True):
        render_view(landscape, scenario, ours[aa])
    for i in range(runs):
        order = [("ours", False), ("peer", False), ("ours", True), ("peer", True)]
        for who, aa in (order if i % 2 else order[::-1]):
            ms, cpu_ms = clocked(lambda: render_view(landscape, scenario, ours[aa]) if who == "ours"
                                 else peers[aa].frame())
            times[(who, aa)].append(ms)
            cpu[(who, aa)].append(cpu_ms)
    for aa in (False, True):
        label = "msaa_default" if aa else "msaa_off"
        ours_ms, peer_ms = statistics.median(times[("ours", aa)]), statistics.median(times[("peer", aa)])
        emit(f"pair_{label}_ours_realistic_1024x768{'' if aa else '_no_aa'}", times[("ours", aa)],
             cpu[("ours", aa)])
        emit(f"pair_{label}_peer_pyvista_1024x768", times[("peer", aa)], cpu[("peer", aa)], peer=True,
             trees=peers[aa].trees, multisamples=peers[aa].samples,
             ratio_peer_to_ours=round(peer_ms / ours_ms, 2),
             cpu_ratio_peer_to_ours=round(statistics.median(cpu[("peer", aa)])
                                          / statistics.median(cpu[("ours", aa)]), 2),
             budget_ratio=PEER_RATIO)
    for peer in peers.values():
        peer.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--region", default="DE14", help="preset to generate (257 x 257)")
    ap.add_argument("--scenario", default="CAP209")
    ap.add_argument("--runs", type=int, default=21)
    ap.add_argument("--no-peer", action="store_true", help="skip pyvista")
    ap.add_argument("--only", choices=("scene", "throughput", "views", "edges", "peer"), action="append",
                    help="run only these parts (repeatable)")
    ap.add_argument("--throughput-rounds", type=int, default=7,
                    help="rounds of 8 uncached views per pipeline")
    args = ap.parse_args()
    parts = set(args.only or ("scene", "throughput", "views", "edges", "peer"))
    if args.no_peer:
        parts.discard("peer")

    landscape = generate(preset_spec(args.region, n=8))
    context.start()
    print(json.dumps({"name": "renderer", "gl": context.identity()}), flush=True)
    if "scene" in parts:
        scene_build(landscape, args.scenario, max(7, args.runs // 2))
    if "throughput" in parts:
        throughput(args.throughput_rounds)
    if "views" in parts:
        views(landscape, args.scenario, args.runs)
    if "edges" in parts:
        antialiasing_edges(landscape, args.scenario)
    if "peer" in parts:
        peer_pairings(landscape, args.scenario, args.runs)
    context.stop()


if __name__ == "__main__":
    main()
