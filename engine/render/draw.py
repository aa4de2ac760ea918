"""What both styles share for one view: shaders, unit meshes, the view uniforms, and the cull
and level-of-detail plan that turns a scene into a handful of indirect draw calls.

llvmpipe (the CPU rasteriser) is bound by triangles, not pixels, so the plan keeps them few:
terrain chunks out of view are skipped and far ones drawn at a coarser vertex stride (the
fragment shader still lights every pixel from the full-resolution heights); trees and buildings
are meshes only in the tiles nearest the observer, within a budget, and point sprites beyond.
"""
from __future__ import annotations

import math
import re
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np

from ..landuse import CHANGED_RGB
from .camera import MIN_SUN_ELEVATION, Camera, sun_position, sun_vector
from .scene import GROUPS, LODS, SceneData, TerrainMesh, sun_shadows

#: Projected size (px) from which an instance tile is drawn as meshes rather than sprites.
MESH_FROM_PX = {"conifer": 26.0, "broadleaf": 26.0, "house": 9.0, "block": 9.0}
#: At most this many instances of each group are meshes in one view (triangle budget).
MESH_BUDGET = {"conifer": 4000, "broadleaf": 3000, "house": 3000, "block": 1500}
#: The least share of a far tile's sprites drawn (the same floor as in sprite.vert.glsl).
THIN_FLOOR = 0.1
#: Smallest on-screen terrain triangle edge (px) the vertex stride aims for: llvmpipe shades
#: whole 4 x 4 pixel blocks, so triangles much smaller than that waste most of their shading.
TERRAIN_EDGE_PX = 8.0

#: Haze never hides the POI: the visibility (m) is at least this many times the view's distance.
HAZE_VIEW_DISTANCES = 3.0

#: Size of the View uniform block: two mat4 and fifteen vec4.
VIEW_BLOCK_BYTES = 4 * (2 * 16 + 15 * 4)


# --- shaders --------------------------------------------------------------------------------

@lru_cache(maxsize=None)
def shader_source(name: str, defines: tuple[str, ...] = ()) -> str:
    """A .glsl file beside this module, ``#include other.glsl`` lines expanded, and a
    ``#define`` for each of ``defines`` after the ``#version`` line."""
    text = resources.files(__package__).joinpath(name).read_text(encoding="utf-8")
    text = re.sub(r"^#include\s+(\S+)\s*$", lambda m: shader_source(m.group(1)), text, flags=re.M)
    if defines:
        text = re.sub(r"^(#version[^\n]*\n)", lambda m: m.group(1) + "".join(f"#define {d}\n" for d in defines),
                      text, count=1, flags=re.M)
    return text


#: The texture unit of each sampler, the same in every program.
TEXTURE_UNITS = {"u_heights": 0, "u_cells": 1, "u_surface": 2, "u_colour": 3, "u_aux": 4}
#: Surface textures (normals and the shadow map of one sun direction) kept per scene.
SHADOW_CACHE = 4


def program(ctx, vertex: str, fragment: str, defines: tuple[str, ...] = ()):
    prog = ctx.program(vertex_shader=shader_source(vertex, defines),
                       fragment_shader=shader_source(fragment, defines))
    if "View" in prog:
        prog["View"].binding = 0
    for name, unit in TEXTURE_UNITS.items():
        if name in prog:
            prog[name].value = unit
    return prog


# --- unit meshes (pos, normal, part) per instance group -------------------------------------

def _ring(z, r, n, phase=0.0):
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.c_[r * np.cos(a), r * np.sin(a), np.full(n, z)]


def _prism(r, z0, z1, n=3):
    """Open prism (a trunk): vertices and indices, normals pointing out."""
    lo, hi = _ring(z0, r, n), _ring(z1, r, n)
    v = np.r_[lo, hi]
    nrm = np.r_[lo * [1, 1, 0], hi * [1, 1, 0]]
    idx = []
    for i in range(n):
        j = (i + 1) % n
        idx += [i, j, n + j, i, n + j, n + i]
    return v, nrm, np.zeros(len(v)), idx


def _cone(z0, z1, r, n=6):
    """Cone mantle with smooth normals; one apex vertex per side."""
    ring = _ring(z0, r, n)
    slope = r / (z1 - z0)
    nrm_ring = ring * [1, 1, 0] + [0, 0, slope * r]
    apex = np.tile([0, 0, z1], (n, 1))
    mid = _ring(0, 1, n, phase=np.pi / n)
    nrm_apex = mid + [0, 0, slope]
    idx = []
    for i in range(n):
        idx += [i, (i + 1) % n, n + i]
    return np.r_[ring, apex], np.r_[nrm_ring, nrm_apex], np.ones(2 * n), idx


def _ellipsoid(cz, rz, n=6, rings=(-0.45, 0.45)):
    """Low-poly ellipsoid crown: poles plus rings at the given sines of latitude."""
    verts, nrms = [[0, 0, cz - rz]], [[0, 0, -1]]
    for k, s in enumerate(rings):
        ring = _ring(0, math.sqrt(1 - s * s), n, phase=(np.pi / n) * (k % 2))
        verts += list(ring * [1, 1, rz] + [0, 0, cz + s * rz])
        nrms += list(ring + [0, 0, s])
    verts.append([0, 0, cz + rz])
    nrms.append([0, 0, 1])
    idx = []
    top = len(verts) - 1
    for i in range(n):
        idx += [0, 1 + (i + 1) % n, 1 + i]
    for k in range(len(rings) - 1):
        a, b = 1 + k * n, 1 + (k + 1) * n
        for i in range(n):
            j = (i + 1) % n
            idx += [a + i, a + j, b + i, a + j, b + j, b + i]
    last = 1 + (len(rings) - 1) * n
    for i in range(n):
        idx += [last + i, last + (i + 1) % n, top]
    # normals of an ellipsoid of semi-axes (1, 1, rz): scale the sphere normal
    nrms = np.array(nrms) * [1, 1, 1 / rz]
    return np.array(verts), nrms, np.ones(len(verts)), idx


def _merge(*parts):
    """One mesh of several (vertices, normals, parts, indices)."""
    idx, offset = [], 0
    for verts, _, _, part_idx in parts:
        idx += [i + offset for i in part_idx]
        offset += len(verts)
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            np.concatenate([p[2] for p in parts]), idx)


def _quad(corners, normal, part):
    c = np.array(corners, float)
    return c, np.tile(normal, (4, 1)), np.full(4, part), [0, 1, 2, 0, 2, 3]


def _tri(corners, normal, part):
    return np.array(corners, float), np.tile(normal, (3, 1)), np.full(3, part), [0, 1, 2]


def _box_walls():
    return [_quad([(-1, -1, 0), (1, -1, 0), (1, -1, 1), (-1, -1, 1)], (0, -1, 0), 0),
            _quad([(1, 1, 0), (-1, 1, 0), (-1, 1, 1), (1, 1, 1)], (0, 1, 0), 0),
            _quad([(1, -1, 0), (1, 1, 0), (1, 1, 1), (1, -1, 1)], (1, 0, 0), 0),
            _quad([(-1, 1, 0), (-1, -1, 0), (-1, -1, 1), (-1, 1, 1)], (-1, 0, 0), 0)]


@lru_cache(maxsize=1)
def unit_meshes() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """group -> (vertices float32 (n, 7): pos, normal, part; indices int32)."""
    e = 1.06  # roof overhang
    meshes = {
        "conifer": _merge(_prism(0.05, 0.0, 0.2), _cone(0.12, 0.78, 1.0), _cone(0.45, 1.0, 0.68)),
        "broadleaf": _merge(_prism(0.08, 0.0, 0.5), _ellipsoid(0.62, 0.38)),
        "house": _merge(*_box_walls(),
                        _tri([(1, -1, 1), (1, 1, 1), (1, 0, 2)], (1, 0, 0), 0),
                        _tri([(-1, 1, 1), (-1, -1, 1), (-1, 0, 2)], (-1, 0, 0), 0),
                        _quad([(-e, -e, 0.95), (e, -e, 0.95), (e, 0, 2), (-e, 0, 2)], (0, -1, 1), 1),
                        _quad([(e, e, 0.95), (-e, e, 0.95), (-e, 0, 2), (e, 0, 2)], (0, 1, 1), 1)),
        "block": _merge(*_box_walls(), _quad([(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)], (0, 0, 1), 1)),
    }
    out = {}
    for g, (v, n, p, idx) in meshes.items():
        out[g] = (np.c_[v, n, p].astype(np.float32), np.array(idx, np.int32))
    return out


# --- the view uniform block -----------------------------------------------------------------

@dataclass(frozen=True)
class Lighting:
    sun: np.ndarray        # towards the sun, lighting elevation clamped
    strength: float        # 1 by day, less at dusk
    sun_rgb: tuple
    zenith: tuple
    horizon: tuple
    glow: float = 1.0      # the sun's disc and halo in the sky: 1 by day, 0 once it has set


def _mix(a: tuple, b: tuple, t: float) -> tuple:
    return tuple(float(x + (y - x) * t) for x, y in zip(a, b, strict=True))


def lighting(when: str, lat: float, lon: float) -> Lighting:
    """Sun and sky colours for the date, time and place: warmer and dimmer as the sun sinks."""
    azimuth, elevation = sun_position(when, lat, lon)
    low = float(np.clip((elevation - MIN_SUN_ELEVATION) / 20.0, 0.0, 1.0))   # 0 at dusk .. 1 high
    dusk = float(np.clip((MIN_SUN_ELEVATION - elevation) / 12.0, 0.0, 1.0))  # 0 day .. 1 night
    sun_rgb = _mix((1.0, 0.72, 0.48), (1.0, 0.96, 0.89), low)
    zenith = _mix(_mix((0.22, 0.33, 0.58), (0.27, 0.47, 0.78), low), (0.08, 0.11, 0.24), dusk)
    horizon = _mix(_mix((0.90, 0.74, 0.60), (0.74, 0.82, 0.90), low), (0.42, 0.36, 0.42), dusk)
    return Lighting(sun=sun_vector(azimuth, max(elevation, MIN_SUN_ELEVATION)),
                    strength=1.0 - 0.6 * dusk, sun_rgb=sun_rgb, zenith=zenith, horizon=horizon,
                    glow=float(np.clip(1.0 + elevation / 2.0, 0.0, 1.0)))  # gone 2 degrees below


def view_block(cam: Camera, light: Lighting, data: SceneData, *, highlight: bool,
               background: tuple | None, visibility: float = 18000.0, ambient: float = 0.42) -> bytes:
    """The std140 ``View`` block of common.glsl: two mat4, then vec4s in its order."""
    vp = cam.view_projection
    values = [
        *vp.T.ravel(), *np.linalg.inv(vp).T.ravel(),
        *cam.eye, cam.focal_px,
        *light.sun, light.strength,
        *light.sun_rgb, ambient,
        *light.zenith, light.glow,
        # haze relative to the view as well: a distant or telephoto observer still sees the
        # landscape (through haze), not a wall of it
        *light.horizon, max(visibility, HAZE_VIEW_DISTANCES * float(np.linalg.norm(cam.poi - cam.eye))),
        data.rows, data.cols, data.cellsize, data.tree_line,
        cam.width, cam.height, 1 / cam.width, 1 / cam.height,
        *cam.right, 1.0 if highlight else 0.0,
        *cam.up, cam.near,
        *cam.forward, 1.0 if background is not None else 0.0,
        *(background or (0.0, 0.0, 0.0)), 1.0,
        *(v / 255 for v in CHANGED_RGB), 1.0,
        *(np.array(light.sun_rgb) * light.strength), 0.0,
        *((np.array(light.horizon) + np.array(light.zenith)) * 0.5 * ambient), 0.0,
        float(cam.right @ light.sun), float(cam.up @ light.sun), float(cam.forward @ light.sun), 0.0,
    ]
    block = np.array(values, np.float32).tobytes()
    assert len(block) == VIEW_BLOCK_BYTES
    return block


# --- culling and level of detail ------------------------------------------------------------

def _planes(vp: np.ndarray) -> np.ndarray:
    """The six frustum planes (a, b, c, d), inside where a x + b y + c z + d >= 0."""
    m = vp
    return np.array([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[3] + m[2], m[3] - m[2]])


def _visible(boxes: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Which boxes (n, 6: min xyz, max xyz) are at least partly inside the frustum."""
    lo, hi = boxes[:, :3], boxes[:, 3:]
    inside = np.ones(len(boxes), bool)
    for a in planes:
        p = np.where(a[:3] > 0, hi, lo)
        inside &= p @ a[:3] + a[3] >= 0
    return inside


def _distance(boxes: np.ndarray, eye: np.ndarray) -> np.ndarray:
    closest = np.clip(eye, boxes[:, :3], boxes[:, 3:])
    return np.linalg.norm(closest - eye, axis=1)


@dataclass(frozen=True)
class DrawPlan:
    terrain: dict[int, np.ndarray]   # chunk variant (TERRAIN_WATER | TERRAIN_ALPINE bits) ->
                                     # uint32 (k, 5) DrawElementsIndirect commands
    meshes: dict[str, np.ndarray]    # group -> uint32 (k, 5) DrawElementsIndirect commands
    sprites: dict[str, np.ndarray]   # group -> uint32 (k, 5) DrawArraysIndirect commands (points),
                                     # padded to the 20-byte stride moderngl gives every indirect draw
    mesh_instances: int
    sprite_instances: int
    bounds: tuple[int, int, int, int]   # x0, y0, x1, y1 (pixels, GL: y up, end exclusive):
                                        # a rectangle holding every pixel the plan can draw


#: Pixels the drawn geometry may reach beyond its boxes' projection: thinned sprites are drawn
#: larger than their tree (up to the thinning size), and a margin for rounding.
BOUNDS_PAD_PX = 2.0


def screen_bounds(boxes: np.ndarray, cam: Camera, pad_px: float) -> tuple[int, int, int, int]:
    """The pixel rectangle (GL: y up, end exclusive) holding the projection of the boxes (n, 6),
    padded; the whole image where a box reaches behind the near plane (its projection is not
    bounded there) or when there are none to draw."""
    full = (0, 0, cam.width, cam.height)
    if not len(boxes):
        return full
    lo, hi = boxes[:, :3], boxes[:, 3:]
    corners = np.concatenate([np.stack([(hi if i & 1 else lo)[:, 0], (hi if i & 2 else lo)[:, 1],
                                        (hi if i & 4 else lo)[:, 2]], -1) for i in range(8)])
    clip = corners @ cam.view_projection[:, :3].T.astype(np.float64) + cam.view_projection[:, 3]
    w = clip[:, 3]
    if (w < cam.near).any():
        return full
    x = (clip[:, 0] / w * 0.5 + 0.5) * cam.width
    y = (clip[:, 1] / w * 0.5 + 0.5) * cam.height
    x0, x1 = int(max(np.floor(x.min() - pad_px), 0)), int(min(np.ceil(x.max() + pad_px), cam.width))
    y0, y1 = int(max(np.floor(y.min() - pad_px), 0)), int(min(np.ceil(y.max() + pad_px), cam.height))
    return (x0, y0, x1, y1) if x0 < x1 and y0 < y1 else (0, 0, 0, 0)


def plan_view(data: SceneData, mesh: TerrainMesh, chunk_boxes: np.ndarray, chunk_variants: np.ndarray,
              cam: Camera, thin_px: float, density: float, mesh_budget: dict[str, int] = MESH_BUDGET) -> DrawPlan:
    """Cull and choose detail for one view; commands sorted near to far (early depth test).

    Far tiles draw only the share of their sprites that the sprite shader would keep at the
    tile's largest projected size (``thin_px``, ``density``: see sprite.vert.glsl): instances
    are sorted by rank within a tile, so that share is the tile's leading range.
    """
    planes = _planes(cam.view_projection)
    focal = cam.focal_px

    vis = _visible(chunk_boxes, planes)
    idx = np.nonzero(vis)[0]
    dist = np.maximum(_distance(chunk_boxes[idx], cam.eye), 1.0)
    # a cell's size on screen, foreshortened where the ground is seen at a grazing angle
    centre = (chunk_boxes[idx, :3] + chunk_boxes[idx, 3:]) / 2
    grazing = np.clip((cam.eye[2] - centre[:, 2]) / np.linalg.norm(centre - cam.eye, axis=1), 0.1, 1.0)
    cell_px = data.cellsize * focal / dist * np.sqrt(grazing)
    # the first stride whose triangles reach the target size, the coarsest if none does
    too_small = np.array(LODS)[None, :] * cell_px[:, None] < TERRAIN_EDGE_PX
    lod = np.minimum(too_small.sum(axis=1), len(LODS) - 1)
    order = np.argsort(dist, kind="stable")
    first, count = mesh.commands[idx[order], lod[order], 0], mesh.commands[idx[order], lod[order], 1]
    z = np.zeros_like(first)
    commands = np.stack([count, z + 1, first, z, z], -1).astype(np.uint32)
    variant = chunk_variants[idx[order]]
    terrain = {int(v): commands[variant == v] for v in np.unique(variant)}

    tvis = _visible(data.tile_boxes, planes)
    tdist = np.maximum(_distance(data.tile_boxes, cam.eye), 1.0)
    torder = np.argsort(tdist, kind="stable")
    torder = torder[tvis[torder]]
    unit = unit_meshes()
    meshes, sprites = {}, {}
    n_mesh = n_sprite = 0
    for g, name in enumerate(GROUPS):
        start, cnt = data.ranges[g, torder, 0], data.ranges[g, torder, 1]
        proj = data.tile_max_height[g, torder] * focal / tdist[torder]
        near = (proj >= MESH_FROM_PX[name]) & (cnt > 0)
        near &= np.cumsum(np.where(near, cnt, 0)) <= mesh_budget[name]
        n_index = len(unit[name][1])
        s, c = start[near], cnt[near]
        zz = np.zeros_like(s)
        meshes[name] = np.stack([zz + n_index, c, zz, zz, s], -1).astype(np.uint32)
        far = ~near & (cnt > 0)
        keep = np.clip(((proj[far] * 1.08 + 1.0) / thin_px) ** 2, THIN_FLOOR, 1.0)
        keep *= density + (1.0 - density) * keep
        share = np.minimum(np.ceil(cnt[far] * keep * 1.05 + 1), cnt[far]).astype(np.int64)
        zf = np.zeros_like(share)
        sprites[name] = np.stack([share, zf + 1, start[far], zf, zf], -1).astype(np.uint32)
        n_mesh += int(c.sum())
        n_sprite += int(share.sum())
    drawn = np.concatenate([chunk_boxes[idx], data.tile_boxes[torder[data.ranges[:, torder, 1].sum(axis=0) > 0]]])
    bounds = screen_bounds(drawn, cam, thin_px + BOUNDS_PAD_PX)
    return DrawPlan(terrain=terrain, meshes=meshes, sprites=sprites,
                    mesh_instances=n_mesh, sprite_instances=n_sprite, bounds=bounds)


TERRAIN_WATER, TERRAIN_ALPINE = 1, 2
#: The shader defines of each chunk variant bit.
VARIANT_DEFINES = {TERRAIN_WATER: "TERRAIN_WATER", TERRAIN_ALPINE: "TERRAIN_ALPINE"}


#: Sprite shape per instance kind, the same in both styles (sprite.vert.glsl defines).
SPRITE_SHAPE = {"conifer": "SHAPE_CONE", "broadleaf": "SHAPE_BALL", "house": "SHAPE_BUILDING",
                "block": "SHAPE_BUILDING"}


def draw_objects(stage: "Stage", staged: "StagedScene", plan: DrawPlan, style: str, thin_px: float,
                 density: float) -> None:
    """Trees and buildings of a view: near ones as instanced meshes, far ones as sprites, with
    ``style``'s fragment shaders (``<style>_instance.frag.glsl``, ``<style>_sprite.frag.glsl``)."""
    import moderngl

    mesh_prog = stage.program("instance.vert.glsl", f"{style}_instance.frag.glsl")
    for g, name in enumerate(GROUPS):
        cmds = plan.meshes[name]
        if len(cmds):
            mesh_prog["u_group"].value = g
            staged.mesh_vao(mesh_prog, name).render_indirect(
                stage.command_buffer(f"mesh-{name}", cmds), moderngl.TRIANGLES, count=len(cmds))
    for name, cmds in plan.sprites.items():
        if len(cmds):
            prog = stage.program("sprite.vert.glsl", f"{style}_sprite.frag.glsl", SPRITE_SHAPE[name], style.upper())
            prog["u_thin"].value = thin_px
            prog["u_density"].value = density
            staged.sprite_vao(prog).render_indirect(
                stage.command_buffer(f"sprites-{name}", cmds), moderngl.POINTS, count=len(cmds))


def variant_defines(variant: int) -> tuple[str, ...]:
    return tuple(d for bit, d in VARIANT_DEFINES.items() if variant & bit)


def chunk_boxes(data: SceneData, mesh: TerrainMesh) -> tuple[np.ndarray, np.ndarray]:
    """Terrain chunk boxes with their height range (for culling), and each chunk's variant:
    whether it has water, whether it reaches the tree line. A chunk without is drawn by a
    shader compiled without that part, which a CPU rasteriser would otherwise run regardless."""
    boxes = np.empty((len(mesh.boxes), 6), np.float32)
    variants = np.zeros(len(mesh.boxes), np.int64)
    for i, (r0, r1, c0, c1) in enumerate(mesh.chunk_cells):
        h = data.heights[r0:r1 + 1, c0:c1 + 1]
        boxes[i] = (mesh.boxes[i, 0], mesh.boxes[i, 1], h.min() - 4 * data.cellsize,
                    mesh.boxes[i, 2], mesh.boxes[i, 3], h.max())
        near = data.landuse[max(r0 - 1, 0):r1 + 2, max(c0 - 1, 0):c1 + 2]
        variants[i] = ((TERRAIN_WATER if (near == 9).any() else 0)
                       | (TERRAIN_ALPINE if h.max() > data.tree_line - 120 else 0))
    return boxes, variants


def read_rgba(fbo, width: int, height: int) -> np.ndarray:
    """The framebuffer's pixels as (height, width, 4) uint8, top row first (a view, no copy).

    Four components, because reading three makes the driver repack every pixel (llvmpipe: ~4x
    the time); the JPEG encoder takes RGBX as it is."""
    data = fbo.read(components=4, alignment=1)
    return np.frombuffer(data, np.uint8).reshape(height, width, 4)[::-1]


# --- GL objects kept between views (render thread only) -------------------------------------

SCENE_CACHE = 4      # scenes (landscape, scenario) kept on the GPU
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

    def scene(self, key: tuple, build) -> "StagedScene":
        """The cached scene for key, else ``build()`` (a SceneData) uploaded; LRU-bounded."""
        if key in self.scenes:
            self.scenes.move_to_end(key)
            return self.scenes[key]
        staged = StagedScene(self, build())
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
    """A scene on the GPU plus the vertex arrays that bind it to each program."""

    def __init__(self, stage: Stage, data: SceneData):
        from .scene import GpuScene, terrain_mesh
        self.stage = stage
        self.data = data
        self.gpu = GpuScene(stage.ctx, data)
        self.mesh = terrain_mesh(data.rows, data.cols, data.cellsize)
        self.chunk_boxes, self.chunk_variants = chunk_boxes(data, self.mesh)
        self.vaos: dict[tuple, object] = {}
        self.shadows: dict[tuple, object] = {}

    def terrain_vao(self, prog):
        key = ("terrain", id(prog))
        if key not in self.vaos:
            ibo = self.stage.terrain_index_buffer(self.mesh, (self.data.rows, self.data.cols))
            self.vaos[key] = self.stage.ctx.vertex_array(prog, [], index_buffer=ibo, index_element_size=4)
        return self.vaos[key]

    def surface_texture(self, sun: np.ndarray):
        """The scene's surface texture for this sun (common.glsl surface_at(): normal x, y and
        the shadow map, which every shader then gets with one filtered fetch); made once per
        sun direction, a few kept."""
        import moderngl
        key = tuple(np.round(sun, 3))
        if key in self.shadows:
            self.shadows[key] = self.shadows.pop(key)
            return self.shadows[key]
        surface = self.data.normals.copy()
        surface[..., 2] = sun_shadows(self.data, sun)
        tex = self.stage.ctx.texture((self.data.cols, self.data.rows), 4, surface)
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = False
        self.shadows[key] = tex
        while len(self.shadows) > SHADOW_CACHE:
            self.shadows.pop(next(iter(self.shadows))).release()
        return tex

    def apron_vao(self, prog):
        key = ("apron", id(prog))
        if key not in self.vaos:
            self.vaos[key] = self.stage.ctx.vertex_array(
                prog, [(self.gpu.apron_vertices, "3f", "a_pos")], index_buffer=self.gpu.apron_indices,
                index_element_size=4)
        return self.vaos[key]

    def mesh_vao(self, prog, group: str):
        key = (group, id(prog))
        if key not in self.vaos:
            vbo, ibo = self.stage.unit[group]
            self.vaos[key] = self.stage.ctx.vertex_array(prog, [
                (vbo, "3f 3f 1f", "m_pos", "m_nrm", "m_part"),
                (self.gpu.instances, "4f 4f 4f/i", "i_pos_h", "i_shape", "i_look"),
            ], index_buffer=ibo, index_element_size=4, skip_errors=True)
        return self.vaos[key]

    def sprite_vao(self, prog):
        key = ("sprite", id(prog))
        if key not in self.vaos:
            self.vaos[key] = self.stage.ctx.vertex_array(prog, [
                (self.gpu.instances, "4f 4f 4f", "i_pos_h", "i_shape", "i_look")], skip_errors=True)
        return self.vaos[key]

    def release(self):
        for obj in [*self.vaos.values(), *self.shadows.values()]:
            obj.release()
        self.gpu.release()
