"""Geometry as numpy, built once and uploaded by the GL thread: the terrain's index lists per
chunk and level of detail (the vertex shader makes positions from vertex ids), the apron of
ground around the landscape out to the horizon, and the unit meshes of trees and buildings."""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

CHUNK = 32         # quads per terrain chunk side
LODS = (1, 2, 4, 8)   # terrain vertex strides
SKIRT = 1 << 30    # vertex ids at or above this are skirt copies of id - SKIRT


@dataclass(frozen=True)
class TerrainMesh:
    """Index lists of the terrain chunks at each LOD (triangle strips, restart index -1),
    each chunk with its skirt; the vertex shader makes positions from vertex ids."""
    indices: np.ndarray      # int32
    commands: np.ndarray     # int64 (chunks, lods, 2): first index, index count
    boxes: np.ndarray        # float32 (chunks, 4): xmin, ymin, xmax, ymax
    chunk_cells: np.ndarray  # int64 (chunks, 4): r0, r1, c0, c1 (vertex rows / cols, inclusive)


def _steps(a: int, b: int, stride: int) -> np.ndarray:
    s = list(range(a, b, stride))
    return np.array(s + [b], np.int64)


@lru_cache(maxsize=8)
def terrain_mesh(rows: int, cols: int, cellsize: float) -> TerrainMesh:
    pieces: list[np.ndarray] = []
    commands, boxes, cells = [], [], []
    offset = 0
    restart = np.array([-1], np.int64)
    for r0 in range(0, max(rows - 1, 1), CHUNK):
        r1 = min(r0 + CHUNK, rows - 1)
        for c0 in range(0, max(cols - 1, 1), CHUNK):
            c1 = min(c0 + CHUNK, cols - 1)
            per_lod = []
            for stride in LODS:
                rs, cs = _steps(r0, r1, stride), _steps(c0, c1, stride)
                grid = rs[:, None] * cols + cs[None, :]
                strips = []
                for i in range(len(rs) - 1):
                    s = np.empty(2 * len(cs), np.int64)
                    s[0::2], s[1::2] = grid[i + 1], grid[i]
                    strips += [s, restart]
                for edge in (grid[0], grid[-1], grid[:, 0], grid[:, -1]):
                    s = np.empty(2 * len(edge), np.int64)
                    s[0::2], s[1::2] = edge, edge + SKIRT
                    strips += [s, restart]
                idx = np.concatenate(strips)
                pieces.append(idx)
                per_lod.append((offset, len(idx)))
                offset += len(idx)
            commands.append(per_lod)
            boxes.append((c0 * cellsize, (rows - 1 - r1) * cellsize,
                          (c1 + 1) * cellsize, (rows - r0) * cellsize))
            cells.append((r0, r1, c0, c1))
    return TerrainMesh(np.concatenate(pieces).astype(np.int32), np.array(commands, np.int64),
                       np.array(boxes, np.float32), np.array(cells, np.int64))


#: Distances (m) of the apron's rings beyond the landscape's edge.
APRON_RINGS = (0.0, 400.0, 1600.0, 6000.0, 25000.0, 90000.0)
#: How far (m) beyond the edge the apron's heights level off to their mean (by 1/e).
APRON_LEVELLING_M = 3000.0


def apron_mesh(heights: np.ndarray, cellsize: float) -> tuple[np.ndarray, np.ndarray]:
    """Ground around the landscape, out to the horizon, so that a low view does not end in a
    cut edge over empty sky: the edge's heights carried outward, levelling off to their mean.
    Returns vertices (n, 3) float32 and triangle-strip indices (restart -1) int32."""
    rows, cols = heights.shape
    # the border vertices in order around the landscape (vertices sit at cell centres)
    ring = ([(0, c) for c in range(cols)] + [(r, cols - 1) for r in range(1, rows)]
            + [(rows - 1, c) for c in range(cols - 2, -1, -1)] + [(r, 0) for r in range(rows - 2, 0, -1)])
    rr, cc = np.array(ring).T
    x, y = (cc + 0.5) * cellsize, (rows - rr - 0.5) * cellsize
    z = heights[rr, cc].astype(np.float64)
    centre = np.array([cols * cellsize / 2, rows * cellsize / 2])
    out = np.stack([x - centre[0], y - centre[1]], -1)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    verts = []
    for d in APRON_RINGS:
        level = np.exp(-d / APRON_LEVELLING_M)
        height = z * level + z.mean() * (1 - level) - 0.3 * (d > 0)
        verts.append(np.stack([x + out[:, 0] * d, y + out[:, 1] * d, height], -1))
    verts = np.concatenate(verts)
    n = len(ring)
    strips = []
    for k in range(len(APRON_RINGS) - 1):
        idx = np.r_[np.arange(n), 0]
        s = np.empty(2 * len(idx), np.int64)
        s[0::2], s[1::2] = k * n + idx, (k + 1) * n + idx
        strips += [s, np.array([-1])]
    return verts.astype(np.float32), np.concatenate(strips).astype(np.int32)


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
