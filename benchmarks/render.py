"""Renderer benchmark: one JSON object per line, {"name", "median_ms", "runs", ...}.

    python benchmarks/render.py [--region DE14] [--runs 15]

* scene build of a 257 x 257 landscape (numpy scene and GPU upload, nothing cached);
* a view end to end (draw, read back, JPEG encode) at 1024 x 768 and 2048 x 1536 in each
  style, plus a close-up in which the near trees are meshes;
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
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from engine.landscape import generate  # noqa: E402
from engine.render import ViewParams, camera_for, context, render_view  # noqa: E402
from engine.render.gpu import Stage, StagedScene  # noqa: E402
from engine.render.instances import BROADLEAF, BUSH, CONIFER, ORCHARD  # noqa: E402
from engine.render.scene import Scene, build_scene  # noqa: E402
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
            staged = StagedScene(stage, Scene((landscape.key, scenario), build_scene(landscape, scenario)))
            ctx.finish()
            times.append((time.perf_counter() - t) * 1000)
            count = len(staged.data.instances)
            staged.release()
        stage.release()
        return times[1:], count
    times, count = context.run(job)
    emit(f"scene_build_{landscape.dem.shape[0]}", times, instances=count)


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
    args = ap.parse_args()

    landscape = generate(preset_spec(args.region, n=8))
    context.start()
    scene_build(landscape, args.scenario, max(5, args.runs // 2))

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
