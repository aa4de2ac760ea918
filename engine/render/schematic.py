"""The schematic style (the role of Lenné3D): an illustration, so that nobody over-reads detail
the generator invented. Drawn on the GL thread; its plan, haze and swatches:
engine.render.styles.SCHEMATIC.

Two passes. The first draws flat, banded colours onto bare paper (the sky) in one texture and,
into a second, per pixel the object id (land use, tree, building part), a coarse normal and the
log depth. The second, a full-screen pass (cut to the rectangle that holds what was drawn),
blends ink onto the colours where the id changes (land-use borders, tree and house
silhouettes), where the depth jumps (ridges in front of valleys) and where the surface turns
sharply (roof against wall). The ink is decided per pixel from exact ids, normals and depths;
anti-aliasing comes after it, a pass over the finished image (draw.antialias) that smooths the
colours' edges and the ink's alike (a multisample buffer would have to resolve the ids, which
cannot be averaged).
"""
from __future__ import annotations

import moderngl
import numpy as np

from .draw import antialias, draw_objects, read_rgba, smooth_target
from .gpu import Stage
from .plan import View

#: The paper of the illustration (schematic_common.glsl): the sky, and what far things fade to.
PAPER = (0.96, 0.95, 0.91)


def _frame(width: int, height: int):
    def make(ctx):
        colour = ctx.texture((width, height), 4)
        aux = ctx.texture((width, height), 4)
        for tex in (colour, aux):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        depth = ctx.depth_renderbuffer((width, height))
        return {"gbuffer": ctx.framebuffer([colour, aux], depth), "colour": colour, "aux": aux,
                "depth": depth, "post": ctx.framebuffer([colour]),   # ink blended onto the colours
                # to clear each attachment to its own value: the sky is bare paper
                "paper": ctx.framebuffer([colour]), "far": ctx.framebuffer([aux]),
                "near": ctx.framebuffer([], depth), **smooth_target(ctx, width, height)}
    return make


def render(stage: Stage, view: View) -> np.ndarray:
    """Draw one view; (height, width, 4) uint8 RGBA (alpha unused), top row first."""
    ctx, plan, staged = stage.ctx, view.plan, stage.scene(view.scene)
    frame = stage.frame(("schematic", view.width, view.height), _frame(view.width, view.height))
    stage.ubo.write(view.block)
    stage.ubo.bind_to_uniform_block(0)

    frame["paper"].clear(*(view.background or PAPER), 1.0)
    frame["far"].clear(0.0, 0.0, 1.0, 1.0)           # id 0, farthest depth
    frame["near"].clear(depth=1.0)
    gbuffer = frame["gbuffer"]
    gbuffer.use()
    ctx.viewport = (0, 0, view.width, view.height)
    ctx.enable_only(moderngl.DEPTH_TEST | moderngl.PROGRAM_POINT_SIZE)
    ctx.depth_func = "<="
    staged.cells.use(1)
    staged.surface_texture(view.surface).use(2)

    draw_objects(stage, staged, plan, "schematic")
    staged.heights.use(0)
    terrain = np.concatenate(list(plan.terrain.values())) if plan.terrain else np.zeros((0, 5), np.uint32)
    if len(terrain):
        prog = stage.program("terrain.vert.glsl", "schematic_terrain.frag.glsl")
        staged.terrain_vao(prog).render_indirect(
            stage.command_buffer("terrain", terrain), moderngl.TRIANGLE_STRIP, count=len(terrain))

    # outlines: ink blended onto the colours, only over the rectangle that holds everything drawn
    # (and one pixel left of and below it, which compares with its neighbours inside)
    x0, y0, x1, y1 = plan.bounds
    x0, y0 = max(x0 - 1, 0), max(y0 - 1, 0)
    if x1 > x0 and y1 > y0:
        frame["post"].use()
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.scissor = (x0, y0, x1 - x0, y1 - y0)
        frame["aux"].use(4)
        post = stage.program("sky.vert.glsl", "schematic_post.frag.glsl")
        stage.sky_vao(post).render(moderngl.TRIANGLES, vertices=3)
        ctx.scissor = None
        ctx.disable(moderngl.BLEND)
    fbo = (antialias(stage, frame, frame["colour"], frame["post"], plan.bounds) if view.antialias
           else frame["post"])
    return read_rgba(fbo, view.width, view.height)
