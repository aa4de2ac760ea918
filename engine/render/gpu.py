"""GL objects, on the render thread only: the programs, framebuffers and buffers kept between
views (Stage), and each scene's textures, buffers and vertex arrays (StagedScene).

Uploads only: what they hold is made elsewhere (engine.render.scene, .meshes), as numpy.
"""
from __future__ import annotations

from collections import OrderedDict

import moderngl
import numpy as np

from .instances import INSTANCE_FLOATS
from .lighting import VIEW_BLOCK_BYTES
from .meshes import TerrainMesh, unit_meshes
from .scene import SCENE_CACHE, SHADOW_CACHE, Scene
from .shaders import program

FRAME_CACHE = 4      # framebuffer sets (style, width, height) kept


class Stage:
    """The render thread's GL objects: programs, unit meshes, scenes, framebuffers, buffers."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.ubo = ctx.buffer(reserve=VIEW_BLOCK_BYTES)
        self.programs: dict[str, object] = {}
        self.scenes: OrderedDict = OrderedDict()
        self.frames: OrderedDict = OrderedDict()
        self.terrain_indices: dict[tuple, object] = {}
        self.commands: dict[str, object] = {}
        self.fullscreen: dict[int, object] = {}
        self.unit = {}
        for g, (verts, idx) in unit_meshes().items():
            self.unit[g] = (ctx.buffer(verts.tobytes()), ctx.buffer(idx.tobytes()))

    def program(self, vertex: str, fragment: str, *defines: str):
        key = f"{vertex}|{fragment}|{'|'.join(defines)}"
        if key not in self.programs:
            self.programs[key] = program(self.ctx, vertex, fragment, defines)
        return self.programs[key]

    def scene(self, scene: Scene) -> StagedScene:
        """The scene on the GPU, uploaded unless it is there already; LRU-bounded."""
        key = scene.key
        if key in self.scenes:
            self.scenes.move_to_end(key)
            return self.scenes[key]
        staged = StagedScene(self, scene)
        self.scenes[key] = staged
        while len(self.scenes) > SCENE_CACHE:
            self.scenes.popitem(last=False)[1].release()
        return staged

    def frame(self, key: tuple, make):
        """Framebuffers for (style, width, height), made once by ``make(ctx)``; LRU-bounded."""
        if key in self.frames:
            self.frames.move_to_end(key)
            return self.frames[key]
        self.frames[key] = make(self.ctx)
        while len(self.frames) > FRAME_CACHE:
            for obj in self.frames.popitem(last=False)[1].values():
                obj.release()
        return self.frames[key]

    def sky_vao(self, prog):
        """A vertex array without buffers, for full-screen passes (vertex ids only)."""
        if id(prog) not in self.fullscreen:
            self.fullscreen[id(prog)] = self.ctx.vertex_array(prog, [])
        return self.fullscreen[id(prog)]

    def terrain_index_buffer(self, mesh: TerrainMesh, shape: tuple):
        if shape not in self.terrain_indices:
            self.terrain_indices[shape] = self.ctx.buffer(mesh.indices.tobytes())
        return self.terrain_indices[shape]

    def command_buffer(self, name: str, commands: np.ndarray):
        """An indirect buffer holding these commands (grown, never shrunk)."""
        data = np.ascontiguousarray(commands, np.uint32).tobytes()
        buf = self.commands.get(name)
        if buf is None or buf.size < len(data):
            if buf is not None:
                buf.release()
            buf = self.commands[name] = self.ctx.buffer(reserve=max(len(data), 1024))
        buf.write(data)
        return buf

    def release(self):
        for staged in self.scenes.values():
            staged.release()
        for frame in self.frames.values():
            for obj in frame.values():
                obj.release()
        unit_buffers = [b for pair in self.unit.values() for b in pair]
        for obj in [self.ubo, *self.programs.values(), *self.terrain_indices.values(),
                    *self.commands.values(), *self.fullscreen.values(), *unit_buffers]:
            obj.release()


class StagedScene:
    """A scene on the GPU: its textures and buffers, and the vertex arrays that bind them to
    each program."""

    def __init__(self, stage: Stage, scene: Scene):
        ctx, data = stage.ctx, scene.data
        self.stage, self.size, self.normals = stage, (data.cols, data.rows), data.normals
        # arrays go to GL through the buffer protocol: no copies into bytes first
        self.heights = ctx.texture((data.cols, data.rows), 1, np.ascontiguousarray(data.heights), dtype="f4")
        self.heights.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.heights.repeat_x = self.heights.repeat_y = False
        self.cells = ctx.texture((data.cols, data.rows), 4, np.ascontiguousarray(data.cells), dtype="u1")
        self.cells.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.cells.repeat_x = self.cells.repeat_y = False
        payload = data.instances if len(data.instances) else np.zeros(INSTANCE_FLOATS, "f4")
        self.instances = ctx.buffer(np.ascontiguousarray(payload))
        self.apron_vertices = ctx.buffer(scene.apron_vertices)
        self.apron_indices = ctx.buffer(scene.apron_indices)
        self.terrain_indices = stage.terrain_index_buffer(scene.mesh, (data.rows, data.cols))
        self.vaos: dict[tuple, object] = {}
        self.surfaces: OrderedDict[tuple, object] = OrderedDict()

    def surface_texture(self, surface: tuple[tuple, np.ndarray]):
        """The scene's surface texture for a sun, (key, shadows) of Scene.surface: normal x, y
        and the shadow map, which every shader gets with one filtered fetch (common.glsl
        surface_at()). Uploaded once per sun direction, a few kept."""
        key, shadows = surface
        if key in self.surfaces:
            self.surfaces.move_to_end(key)
            return self.surfaces[key]
        texels = self.normals.copy()
        texels[..., 2] = shadows
        tex = self.stage.ctx.texture(self.size, 4, texels)
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = False
        self.surfaces[key] = tex
        while len(self.surfaces) > SHADOW_CACHE:
            self.surfaces.popitem(last=False)[1].release()
        return tex

    def terrain_vao(self, prog):
        key = ("terrain", id(prog))
        if key not in self.vaos:
            self.vaos[key] = self.stage.ctx.vertex_array(prog, [], index_buffer=self.terrain_indices,
                                                         index_element_size=4)
        return self.vaos[key]

    def apron_vao(self, prog):
        key = ("apron", id(prog))
        if key not in self.vaos:
            self.vaos[key] = self.stage.ctx.vertex_array(
                prog, [(self.apron_vertices, "3f", "a_pos")], index_buffer=self.apron_indices,
                index_element_size=4)
        return self.vaos[key]

    def mesh_vao(self, prog, group: str):
        key = (group, id(prog))
        if key not in self.vaos:
            vbo, ibo = self.stage.unit[group]
            self.vaos[key] = self.stage.ctx.vertex_array(prog, [
                (vbo, "3f 3f 1f", "m_pos", "m_nrm", "m_part"),
                (self.instances, "4f 4f 4f/i", "i_pos_h", "i_shape", "i_look"),
            ], index_buffer=ibo, index_element_size=4, skip_errors=True)
        return self.vaos[key]

    def sprite_vao(self, prog):
        key = ("sprite", id(prog))
        if key not in self.vaos:
            self.vaos[key] = self.stage.ctx.vertex_array(prog, [
                (self.instances, "4f 4f 4f", "i_pos_h", "i_shape", "i_look")], skip_errors=True)
        return self.vaos[key]

    def release(self):
        for obj in [*self.vaos.values(), *self.surfaces.values()]:
            obj.release()
        for obj in (self.heights, self.cells, self.instances, self.apron_vertices, self.apron_indices):
            obj.release()
