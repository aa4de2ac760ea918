"""View planning, on the caller's thread: which terrain chunks and instance tiles a view draws,
at which detail, as indirect draw commands (a DrawPlan); with the view's uniform block and its
sun's shadows, a View, all that the GL thread gets of it.

llvmpipe (the CPU rasteriser) is bound by triangles, not pixels, so the plan keeps them few:
terrain chunks out of view are skipped and far ones drawn at a coarser vertex stride (the
fragment shader still lights every pixel from the full-resolution heights); trees and buildings
are meshes only in the tiles nearest the observer, within a budget, and point sprites beyond.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import Camera
from .instances import GROUPS
from .meshes import LODS, unit_meshes
from .scene import Scene
from .styles import Style

#: Projected size (px) from which an instance tile is drawn as meshes rather than sprites.
MESH_FROM_PX = {"conifer": 26.0, "broadleaf": 26.0, "house": 9.0, "block": 9.0}
#: The least share of a far tile's sprites drawn (the same floor as in sprite.vert.glsl).
THIN_FLOOR = 0.1
#: Smallest on-screen terrain triangle edge (px) the vertex stride aims for: llvmpipe shades
#: whole 4 x 4 pixel blocks, so triangles much smaller than that waste most of their shading.
TERRAIN_EDGE_PX = 8.0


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
    ground_bounds: tuple[int, int, int, int]   # the same for the ground out to the horizon (the
                                               # apron too): above it only sky (ground_bounds())
    thin_px: float                      # the style's sprite thinning (sprite.vert.glsl's u_thin)
    density: float                      # and the cover thinned sprites keep (u_density)


@dataclass(frozen=True)
class View:
    """One view, prepared on the caller's thread: the GL thread only uploads what the GPU
    lacks of it (the scene, the sun's surface texture) and draws."""
    scene: Scene
    plan: DrawPlan
    block: bytes                          # the View uniform block (lighting.view_block)
    surface: tuple[tuple, np.ndarray]     # (sun key, shadows) of this view's sun (Scene.surface)
    width: int
    height: int
    background: tuple | None              # linear RGB replacing the sky, or the style's own
    antialias: bool = True                # the anti-aliasing pass over the finished image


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


def ground_bounds(cam: Camera, top_z: float, pad_px: float) -> tuple[int, int, int, int]:
    """The pixel rectangle (GL: y up, end exclusive) below the horizon, padded: all that can
    show anything but sky when nothing drawn reaches ``top_z`` and the eye is above it (a
    point below the eye is seen along a ray that points down, and such rays meet the screen
    below the horizon line, tilted by the roll: its highest end counts). The whole image where
    something drawn may reach the eye's height, or the camera's up vector does not point up."""
    full = (0, 0, cam.width, cam.height)
    if not cam.eye[2] > top_z or not cam.up[2] > 1e-6:
        return full
    focal = cam.focal_px
    # the ray through (u, v) tangent units off the centre: forward + u right + v up; level where
    # its z is zero, and v is largest at the image's side where the roll lifts the line
    v = (-cam.forward[2] + abs(cam.right[2]) * cam.width / (2 * focal)) / cam.up[2]
    y1 = int(min(max(math.ceil(cam.height / 2 + v * focal + pad_px), 0), cam.height))
    return (0, 0, cam.width, y1) if y1 > 0 else (0, 0, 0, 0)


def plan_view(scene: Scene, cam: Camera, style: Style) -> DrawPlan:
    """Cull and choose detail for one view; commands sorted near to far (early depth test).

    Far tiles draw only the share of their sprites that the sprite shader would keep at the
    tile's largest projected size (the style's ``thin_px``, ``density``: see sprite.vert.glsl):
    instances are sorted by rank within a tile, so that share is the tile's leading range.
    """
    data, mesh, chunk_boxes = scene.data, scene.mesh, scene.chunk_boxes
    thin_px, density, mesh_budget = style.thin_px, style.density, style.mesh_budget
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
    variant = scene.chunk_variants[idx[order]]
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
    occupied = torder[data.ranges[:, torder, 1].sum(axis=0) > 0]
    drawn = np.concatenate([chunk_boxes[idx], data.tile_boxes[occupied]])
    bounds = screen_bounds(drawn, cam, thin_px + BOUNDS_PAD_PX)
    # the terrain's, the instances' tiles' and the tallest instance above the highest ground (the
    # apron lies lower: the landscape's edge levelling off to its mean)
    top = max(float(chunk_boxes[:, 5].max(initial=-np.inf)),
              float(data.tile_boxes[:, 5].max(initial=-np.inf)),
              float(data.heights.max()) + float(data.tile_max_height.max(initial=0.0)))
    ground = ground_bounds(cam, top, thin_px + BOUNDS_PAD_PX)
    return DrawPlan(terrain=terrain, meshes=meshes, sprites=sprites, mesh_instances=n_mesh,
                    sprite_instances=n_sprite, bounds=bounds, ground_bounds=ground, thin_px=thin_px,
                    density=density)
