"""The realistic style (the role of L-VIS): one forward pass into one framebuffer, on the GL
thread (its plan, haze and swatches: engine.render.styles.REALISTIC).

Order matters on a CPU rasteriser: near instance meshes first (they hide the most), then the
far sprites (cheap, and under a forest canopy the costly terrain shading is then skipped), then
the terrain chunks near to far, the apron of country around the landscape, and the sky last,
only where nothing was drawn (it sits on the far plane), so its pixels are shaded once. Then,
unless the view asks for raw pixels, the anti-aliasing pass (draw.antialias).
"""
from __future__ import annotations

import moderngl
import numpy as np

from .draw import antialias, draw_objects, read_rgba, smooth_target, variant_defines
from .gpu import Stage
from .plan import View


def _frame(width: int, height: int):
    def make(ctx):
        colour = ctx.texture((width, height), 4)     # reads back faster than a renderbuffer
        depth = ctx.depth_renderbuffer((width, height))
        return {"fbo": ctx.framebuffer([colour], depth), "colour": colour, "depth": depth,
                **smooth_target(ctx, width, height)}
    return make


def render(stage: Stage, view: View) -> np.ndarray:
    """Draw one view; (height, width, 4) uint8 RGBA (alpha unused), top row first."""
    ctx, plan, staged = stage.ctx, view.plan, stage.scene(view.scene)
    frame = stage.frame(("realistic", view.width, view.height), _frame(view.width, view.height))
    stage.ubo.write(view.block)
    stage.ubo.bind_to_uniform_block(0)

    fbo = frame["fbo"]
    fbo.use()
    ctx.viewport = (0, 0, view.width, view.height)
    fbo.clear(depth=1.0)
    ctx.enable_only(moderngl.DEPTH_TEST | moderngl.PROGRAM_POINT_SIZE)
    ctx.depth_func = "<="
    staged.heights.use(0)
    staged.cells.use(1)
    staged.surface_texture(view.surface).use(2)

    draw_objects(stage, staged, plan, "realistic")

    for variant, cmds in plan.terrain.items():
        prog = stage.program("terrain.vert.glsl", "realistic_terrain.frag.glsl", *variant_defines(variant))
        staged.terrain_vao(prog).render_indirect(
            stage.command_buffer(f"terrain-{variant}", cmds), moderngl.TRIANGLE_STRIP, count=len(cmds))

    apron = stage.program("apron.vert.glsl", "realistic_apron.frag.glsl")
    staged.apron_vao(apron).render(moderngl.TRIANGLE_STRIP)

    sky = stage.program("realistic_sky.vert.glsl", "realistic_sky.frag.glsl")
    stage.sky_vao(sky).render(moderngl.TRIANGLES, vertices=3)

    if view.antialias:
        # below the horizon: the apron of country around the landscape reaches it, beyond the
        # plan's bounds (which hold the landscape only); above it is only sky
        fbo = antialias(stage, frame, frame["colour"], fbo, plan.ground_bounds)
    return read_rgba(fbo, view.width, view.height)
