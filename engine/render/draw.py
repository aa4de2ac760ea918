"""Drawing shared by both styles, on the render thread: trees and buildings (meshes near,
sprites far), the terrain's shader variants, the anti-aliasing pass, and reading the pixels
back."""
from __future__ import annotations

import moderngl
import numpy as np

from .gpu import Stage, StagedScene
from .instances import GROUPS
from .plan import DrawPlan
from .scene import TERRAIN_ALPINE, TERRAIN_WATER

#: The shader defines of each chunk variant bit.
VARIANT_DEFINES = {TERRAIN_WATER: "TERRAIN_WATER", TERRAIN_ALPINE: "TERRAIN_ALPINE"}

#: Sprite shape per instance kind, the same in both styles (sprite.vert.glsl defines).
SPRITE_SHAPE = {"conifer": "SHAPE_CONE", "broadleaf": "SHAPE_BALL", "house": "SHAPE_BUILDING",
                "block": "SHAPE_BUILDING"}


def draw_objects(stage: Stage, staged: StagedScene, plan: DrawPlan, style: str) -> None:
    """Trees and buildings of a view: near ones as instanced meshes, far ones as sprites, with
    ``style``'s fragment shaders (``<style>_instance.frag.glsl``, ``<style>_sprite.frag.glsl``)."""
    mesh_prog = stage.program("instance.vert.glsl", f"{style}_instance.frag.glsl")
    for g, name in enumerate(GROUPS):
        cmds = plan.meshes[name]
        if len(cmds):
            mesh_prog["u_group"].value = g
            staged.mesh_vao(mesh_prog, name).render_indirect(
                stage.command_buffer(f"mesh-{name}", cmds), moderngl.TRIANGLES, count=len(cmds))
    for name, cmds in plan.sprites.items():
        if len(cmds):
            prog = stage.program("sprite.vert.glsl", f"{style}_sprite.frag.glsl", SPRITE_SHAPE[name],
                                 style.upper())
            prog["u_thin"].value = plan.thin_px
            prog["u_density"].value = plan.density
            staged.sprite_vao(prog).render_indirect(
                stage.command_buffer(f"sprites-{name}", cmds), moderngl.POINTS, count=len(cmds))


def variant_defines(variant: int) -> tuple[str, ...]:
    return tuple(d for bit, d in VARIANT_DEFINES.items() if variant & bit)


def smooth_target(ctx, width: int, height: int) -> dict:
    """The anti-aliasing pass's target (added to each style's framebuffer set)."""
    smooth = ctx.texture((width, height), 4)
    return {"smooth": smooth, "smoothed": ctx.framebuffer([smooth])}


def antialias(stage: Stage, frame: dict, source, source_fbo, bounds: tuple[int, int, int, int]):
    """The finished image (texture ``source``, attached to ``source_fbo``) anti-aliased into the
    frame's ``smoothed`` framebuffer (antialias.frag.glsl), which it returns. Only over
    ``bounds`` (a rectangle holding everything drawn): beyond it is sky or paper, copied as it
    is. One full-screen pass over that
    rectangle: its cost is flat per pixel, whatever the scene holds."""
    ctx = stage.ctx
    width, height = source.size
    target = frame["smoothed"]
    x0, y0, x1, y1 = bounds
    # two pixels more each way: the ink reaches one pixel left of and below the bounds, and the
    # pixel beyond that meets it
    x0, y0, x1, y1 = max(x0 - 2, 0), max(y0 - 2, 0), min(x1 + 2, width), min(y1 + 2, height)
    if (x0, y0, x1, y1) != (0, 0, width, height):
        ctx.copy_framebuffer(target, source_fbo)
    if x1 <= x0 or y1 <= y0:
        return target
    source.filter = (moderngl.LINEAR, moderngl.LINEAR)
    source.repeat_x = source.repeat_y = False
    target.use()
    ctx.viewport = (0, 0, width, height)
    ctx.enable_only(moderngl.NOTHING)
    ctx.scissor = (x0, y0, x1 - x0, y1 - y0)
    source.use(3)
    prog = stage.program("sky.vert.glsl", "antialias.frag.glsl")
    stage.sky_vao(prog).render(moderngl.TRIANGLES, vertices=3)
    ctx.scissor = None
    return target


def read_rgba(fbo, width: int, height: int) -> np.ndarray:
    """The framebuffer's pixels as (height, width, 4) uint8, top row first (a view, no copy).

    Four components, because reading three makes the driver repack every pixel (llvmpipe: ~4x
    the time); the JPEG encoder takes RGBX as it is."""
    data = fbo.read(components=4, alignment=1)
    return np.frombuffer(data, np.uint8).reshape(height, width, 4)[::-1]
