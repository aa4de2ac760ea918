"""The realistic style (the role of L-VIS): one forward pass into one framebuffer.

Order matters on a CPU rasteriser: near instance meshes first (they hide the most), then the
far sprites (cheap, and under a forest canopy the costly terrain shading is then skipped), then
the terrain chunks near to far, the apron of country around the landscape, and the sky last,
only where nothing was drawn (it sits on the far plane), so its pixels are shaded once.
"""
from __future__ import annotations

import moderngl
import numpy as np

from .camera import Camera
from .draw import draw_objects, read_rgba, variant_defines
from .gpu import Stage, StagedScene
from .lighting import Lighting, view_block
from .plan import plan_view

#: Sprites smaller than this (px) are thinned (fewer, larger): same cover, fewer points.
THIN_PX = 10.0
#: The sprite shape compiled for each instance group.
#: The cover thinned sprites keep: the ground beneath is painted like a canopy.
DENSITY = 0.5


def _frame(width: int, height: int):
    def make(ctx):
        colour = ctx.texture((width, height), 4)     # reads back faster than a renderbuffer
        depth = ctx.depth_renderbuffer((width, height))
        return {"fbo": ctx.framebuffer([colour], depth), "colour": colour, "depth": depth}
    return make


def render(stage: Stage, staged: StagedScene, cam: Camera, light: Lighting, *, highlight: bool,
           background: tuple | None) -> np.ndarray:
    """Draw one view; (height, width, 4) uint8 RGBA (alpha unused), top row first."""
    ctx = stage.ctx
    frame = stage.frame(("realistic", cam.width, cam.height), _frame(cam.width, cam.height))
    stage.ubo.write(view_block(cam, light, staged.data, highlight=highlight, background=background))
    stage.ubo.bind_to_uniform_block(0)
    scene = staged.scene
    plan = plan_view(scene.data, scene.mesh, scene.chunk_boxes, scene.chunk_variants, cam, THIN_PX, DENSITY)

    fbo = frame["fbo"]
    fbo.use()
    ctx.viewport = (0, 0, cam.width, cam.height)
    fbo.clear(depth=1.0)
    ctx.enable_only(moderngl.DEPTH_TEST | moderngl.PROGRAM_POINT_SIZE)
    ctx.depth_func = "<="
    staged.heights.use(0)
    staged.cells.use(1)
    staged.surface_texture(light.sun).use(2)

    draw_objects(stage, staged, plan, "realistic", THIN_PX, DENSITY)

    for variant, cmds in plan.terrain.items():
        prog = stage.program("terrain.vert.glsl", "realistic_terrain.frag.glsl", *variant_defines(variant))
        staged.terrain_vao(prog).render_indirect(
            stage.command_buffer(f"terrain-{variant}", cmds), moderngl.TRIANGLE_STRIP, count=len(cmds))

    apron = stage.program("apron.vert.glsl", "realistic_apron.frag.glsl")
    staged.apron_vao(apron).render(moderngl.TRIANGLE_STRIP)

    sky = stage.program("realistic_sky.vert.glsl", "realistic_sky.frag.glsl")
    stage.sky_vao(sky).render(moderngl.TRIANGLES, vertices=3)

    return read_rgba(fbo, cam.width, cam.height)

#: Legend swatches: the colour each land use mostly shows in this style.
LEGEND_RGB = {1: (168, 120, 100), 2: (204, 186, 110), 3: (112, 128, 60), 4: (112, 148, 60),
              5: (38, 66, 26), 6: (120, 126, 70), 7: (96, 128, 62), 8: (150, 146, 138),
              9: (40, 80, 100)}
