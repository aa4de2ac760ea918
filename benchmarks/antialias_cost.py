"""What anti-aliasing costs a view, and of what: one JSON object per line.

    python -m benchmarks.antialias_cost [--runs 13]

* antialias_cost_<style>_1024x768: the render thread's job of a view (draw and read back, as
  the product runs it: no finish between the steps), new camera and date each run, in three
  modes taking turns: ``raw`` (no anti-aliasing), ``no_pass`` (the anti-aliasing path with
  its draw left out: the copy into the pass's target where it makes one, and the read back
  of the parts it hands on) and ``antialias``; medians of wall and process CPU ms, and the differences:
  ``overhead`` (no_pass - raw, what is not the pass's own work) and ``pass`` (antialias -
  no_pass).
* antialias_pass_1024x768: the pass alone over a whole real frame (ctx.finish() around it),
  and in turns the same pass without its two filtered taps and a pass of one texel fetch,
  to say where the pass's own time goes (those two are not images anyone gets).

On a machine shared with other work the wall times are inflated; the CPU times much less.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import moderngl
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.render import new_view
from engine.landscape import generate
from engine.render import ViewParams, camera_for, context, realistic, render_pixels, schematic
from engine.render.gpu import Stage
from engine.render.lighting import lighting, view_block
from engine.render.pipeline import SCENES
from engine.render.plan import View, plan_view
from engine.render.shaders import shader_source
from engine.render.styles import STYLES
from engine.spec import preset_spec

MODES = ("raw", "no_pass", "antialias")


def make_view(landscape, scenario: str, params: ViewParams) -> View:
    """The View the pipeline hands the render thread (pipeline._render_rgba's steps)."""
    cam, style = camera_for(landscape, params), STYLES[params.style]
    scene = SCENES.get(landscape, scenario)
    light = lighting(params.datetime, landscape.lat, landscape.lon)
    block = view_block(cam, light, scene.data, highlight=params.highlight, background=None,
                       visibility=style.visibility)
    return View(scene=scene, plan=plan_view(scene, cam, style), block=block, surface=scene.surface(light.sun),
                width=cam.width, height=cam.height, background=None, antialias=params.antialias)


class _Idle:
    def render(self, *args, **kwargs) -> None:
        pass


def without_pass(antialias):
    """draw.antialias with its draw left out: its copy (if any), and what it hands the read."""
    def run(stage, frame, source, source_fbo, bounds):
        stage.sky_vao = lambda prog: _Idle()
        try:
            return antialias(stage, frame, source, source_fbo, bounds)
        finally:
            del stage.sky_vao
    return run


def view_modes(landscape, scenario: str, style: str, runs: int) -> None:
    module = realistic if style == "realistic" else schematic
    real = module.antialias
    views = [make_view(landscape, scenario, new_view(ViewParams(style=style), i)) for i in range(runs + 1)]

    def job_for(mode: str, view: View):
        def job(ctx, state):
            stage = state.setdefault("stage", Stage(ctx))
            module.antialias = without_pass(real) if mode == "no_pass" else real
            try:
                ctx.finish()
                t, c = time.perf_counter(), time.process_time()
                module.render(stage, dataclasses.replace(view, antialias=mode != "raw"))
                return (time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000
            finally:
                module.antialias = real
        return job

    for mode in MODES:   # warm: shaders, framebuffers
        context.run(job_for(mode, views[0]))
    wall, cpu = {m: [] for m in MODES}, {m: [] for m in MODES}
    for i in range(1, runs + 1):
        for mode in (MODES if i % 2 else MODES[::-1]):
            w, c = context.run(job_for(mode, views[i]))
            wall[mode].append(w)
            cpu[mode].append(c)
    med = {m: (statistics.median(wall[m]), statistics.median(cpu[m])) for m in MODES}
    row = {"name": f"antialias_cost_{style}_1024x768", "runs": runs}
    for m in MODES:
        row[f"{m}_ms"], row[f"{m}_cpu_ms"] = round(med[m][0], 2), round(med[m][1], 2)
    row["overhead_cpu_ms"] = round(med["no_pass"][1] - med["raw"][1], 2)
    row["pass_cpu_ms"] = round(med["antialias"][1] - med["no_pass"][1], 2)
    print(json.dumps(row), flush=True)


def pass_alone(landscape, scenario: str, runs: int) -> None:
    image = render_pixels(landscape, scenario, ViewParams(style="realistic", antialias=False))[0]
    rgba = np.dstack([image, np.full(image.shape[:2], 255, np.uint8)])[::-1]
    full = shader_source("antialias.frag.glsl")
    taps = ("vec3 far = 0.5 * (texture(u_colour, uv - span / 3.0).rgb"
            " + texture(u_colour, uv + span / 3.0).rgb);")
    assert taps in full, "antialias.frag.glsl changed: update the variant"
    variants = {"pass": full, "without_taps": full.replace(taps, "vec3 far = centre + vec3(span, 0.0);"),
                "one_fetch": "#version 330\nuniform sampler2D u_colour;\nout vec4 f_colour;\nvoid main() {\n"
                             "f_colour = vec4(texelFetch(u_colour, ivec2(gl_FragCoord.xy), 0).rgb, 1.0); }\n"}

    def job(ctx, state):
        h, w = rgba.shape[:2]
        source = ctx.texture((w, h), 4, np.ascontiguousarray(rgba))
        source.filter = (moderngl.LINEAR, moderngl.LINEAR)
        source.repeat_x = source.repeat_y = False
        target = ctx.framebuffer([ctx.texture((w, h), 4)])
        made = []
        for fs in variants.values():
            prog = ctx.program(vertex_shader=shader_source("sky.vert.glsl"), fragment_shader=fs)
            prog["u_colour"].value = 3
            made.append((prog, ctx.vertex_array(prog, [])))
        source.use(3)
        target.use()
        ctx.viewport = (0, 0, w, h)
        ctx.enable_only(moderngl.NOTHING)
        times = {k: ([], []) for k in variants}
        for i in range(runs + 1):
            order = list(zip(variants, made, strict=True))
            for name, (_, vao) in (order if i % 2 else order[::-1]):
                ctx.finish()
                t, c = time.perf_counter(), time.process_time()
                vao.render(moderngl.TRIANGLES, vertices=3)
                ctx.finish()
                if i:   # the first: the driver's first calls
                    times[name][0].append((time.perf_counter() - t) * 1000)
                    times[name][1].append((time.process_time() - c) * 1000)
        for prog, vao in made:
            vao.release()
            prog.release()
        for obj in (*target.color_attachments, target, source):
            obj.release()
        return times

    times = context.run(job)
    row = {"name": "antialias_pass_1024x768", "runs": runs}
    for name, (wall, cpu) in times.items():
        row[f"{name}_ms"] = round(statistics.median(wall), 2)
        row[f"{name}_cpu_ms"] = round(statistics.median(cpu), 2)
    print(json.dumps(row), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--region", default="DE14", help="preset to generate (257 x 257)")
    ap.add_argument("--scenario", default="CAP209")
    ap.add_argument("--runs", type=int, default=13)
    args = ap.parse_args()
    landscape = generate(preset_spec(args.region, n=8))
    context.start()
    for style in ("realistic", "schematic"):
        view_modes(landscape, args.scenario, style, args.runs)
    pass_alone(landscape, args.scenario, 2 * args.runs)
    context.stop()


if __name__ == "__main__":
    main()
