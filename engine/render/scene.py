"""What the GPU needs to draw one scenario of a landscape, built once and reused by every view.

Two halves: :func:`build_scene` is numpy and numba only (any thread) and makes a
:class:`SceneData`; :class:`GpuScene` turns it into textures and buffers on the render thread.
The numba kernels are written for speed but give exactly what the numpy they replaced gave
(the scene, and so the images, are the same byte for byte).

* Terrain: the DEM as a float texture (the vertex shader reads heights by vertex id), a normal
  map (relief per pixel whatever the mesh detail; on the GPU it shares one texture with the
  shadow map of the view's sun, see draw.StagedScene.surface_texture) and one cell texture (land
  use, the sub-land-use shown, parcel boundaries, changed flag, distance to the patch edge).
  Water patches are levelled to their lowest cell, so lakes lie flat.
* Instances: every tree, bush and building with its own size, colour variation and a random
  rank (for thinning far away), placed by a counter-based hash of (seed, cell, slot): a cell
  that did not change between scenarios gets the very same trees, so baseline and policy views
  differ only where the land use did.
* Instances are sorted by mesh group, then by tile (16 x 16 cells), then by rank (in 64 steps),
  so that a view can pick, per tile, meshes near the observer and sprites far away with one
  indirect draw per group, and draw only the leading share of a far tile's sprites (those of
  lowest rank).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache, partial

import numpy as np
from numba import njit
from scipy import ndimage

from ..landuse import CODES

TILE = 16          # cells per instance tile side
CHUNK = 32         # quads per terrain chunk side
LODS = (1, 2, 4, 8)   # terrain vertex strides
SKIRT = 1 << 30    # vertex ids at or above this are skirt copies of id - SKIRT

# instance kinds (the shaders switch on them) and the mesh group each is drawn with
CONIFER, BROADLEAF, BUSH, ORCHARD, HOUSE, BLOCK, FLAT_HOUSE = range(7)
GROUP_OF_KIND = np.array([0, 1, 1, 1, 2, 3, 3])
#: Landscapes of more cells get proportionally fewer trees and houses (n = 10, 11: a quarter, a
#: sixteenth), so that instances stay near a million: at 20 or 40 km, trees are under a pixel.
FULL_DENSITY_CELLS = 513 * 513
#: South of this latitude houses have flat roofs and stone walls (the Mediterranean).
FLAT_ROOFS_SOUTH_OF = 42.0
GROUPS = ("conifer", "broadleaf", "house", "block")
INSTANCE_FLOATS = 12   # pos_h (x, y, z, height), shape (radius, half length, yaw, kind), look (tint, changed, rank, 0)

LU = CODES


@dataclass
class SceneData:
    """CPU side of a scene: everything numpy, nothing GL."""
    rows: int
    cols: int
    cellsize: float
    heights: np.ndarray      # float32 (rows, cols), water levelled
    normals: np.ndarray      # uint8 (rows, cols, 4): normal x, y (see normal_map)
    cells: np.ndarray        # uint8 (rows, cols, 4): land use | changed << 7, sub-land-use shown,
                             # parcel bits (see parcels()), distance to the patch edge
    instances: np.ndarray    # float32 (n, INSTANCE_FLOATS), sorted by (group, tile, rank)
    ranges: np.ndarray       # int64 (groups, tiles, 2): first instance and count
    tile_max_height: np.ndarray  # float32 (groups, tiles): tallest instance (LOD choice)
    tile_boxes: np.ndarray   # float32 (tiles, 6): xmin, ymin, zmin, xmax, ymax, zmax
    landuse: np.ndarray      # uint8 (rows, cols), as given
    changed: np.ndarray      # bool (rows, cols)
    tree_line: float


# --- hashing: counter-based, so a cell's trees depend on nothing but the cell ---------------

_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser."""
    with np.errstate(over="ignore"):
        x = x ^ (x >> np.uint64(30))
        x = x * _M1
        x = x ^ (x >> np.uint64(27))
        x = x * _M2
        return x ^ (x >> np.uint64(31))


@njit(cache=True)
def _mix1(x):
    """splitmix64 finaliser on one uint64 (inside kernels); the same as _mix."""
    x = x ^ (x >> np.uint64(30))
    x = x * _M1
    x = x ^ (x >> np.uint64(27))
    x = x * _M2
    return x ^ (x >> np.uint64(31))


def uniform(seed: int, *keys: np.ndarray) -> np.ndarray:
    """Deterministic uniform [0, 1) floats, one per element of the broadcast keys."""
    with np.errstate(over="ignore"):
        h = _mix(np.uint64(seed & 0xFFFFFFFFFFFFFFFF) + _GOLDEN)
        for k in keys:
            h = _mix(h ^ (np.asarray(k).astype(np.uint64) + _GOLDEN))
    return (h >> np.uint64(40)).astype(np.float64) / float(1 << 24)


@njit(cache=True)
def _bilinear1(grid, x, y, cellsize):
    """Grid value at one (x, y) (float64), interpolated between cell centres."""
    rows, cols = grid.shape
    fc = min(max(x / cellsize - 0.5, 0.0), cols - 1.0)
    fr = min(max(rows - y / cellsize - 0.5, 0.0), rows - 1.0)
    c0, r0 = min(int(fc), max(cols - 2, 0)), min(int(fr), max(rows - 2, 0))
    c1, r1 = min(c0 + 1, cols - 1), min(r0 + 1, rows - 1)
    tc, tr = fc - c0, fr - r0
    top = grid[r0, c0] * (1 - tc) + grid[r0, c1] * tc
    bottom = grid[r1, c0] * (1 - tc) + grid[r1, c1] * tc
    return top * (1 - tr) + bottom * tr


@njit(cache=True)
def _bilinear(grid, x, y, cellsize):
    out = np.empty(len(x), np.float32)
    for i in range(len(x)):
        out[i] = _bilinear1(grid, x[i], y[i], cellsize)
    return out


def bilinear(grid: np.ndarray, x: np.ndarray, y: np.ndarray, cellsize: float) -> np.ndarray:
    """Grid value at landscape-local (x, y), interpolated between cell centres."""
    return _bilinear(np.ascontiguousarray(grid, np.float32), np.ascontiguousarray(x, np.float64),
                     np.ascontiguousarray(y, np.float64), float(cellsize))


# --- terrain --------------------------------------------------------------------------------

@njit(cache=True)
def _lowest(heights, labels, n):
    """The lowest height of each labelled patch (labels 1..n)."""
    low = np.full(n, np.inf, np.float32)
    rows, cols = heights.shape
    for r in range(rows):
        for c in range(cols):
            k = labels[r, c]
            if k > 0 and heights[r, c] < low[k - 1]:
                low[k - 1] = heights[r, c]
    return low


def level_water(dem: np.ndarray, landuse: np.ndarray, cellsize: float) -> np.ndarray:
    """The DEM with each water patch at the height of its lowest cell and gentle banks.

    Land next to a lake is lowered (never raised) to rise gently from the water, steeper
    further out, so that a lake never ends in a wall of water-coloured slope.
    """
    water = landuse == LU["water_bodies"]
    out = dem.astype(np.float32, copy=True)
    if not water.any():
        return out
    labels, n = ndimage.label(water, structure=np.ones((3, 3)))
    out[water] = _lowest(out, labels, n)[labels[water] - 1]
    dist, (ir, ic) = ndimage.distance_transform_edt(~water, return_indices=True)
    bank = (dist > 0) & (dist <= 8)
    level = out[ir[bank], ic[bank]]
    d = dist[bank] * cellsize
    out[bank] = np.minimum(out[bank], level + 1.0 + 0.08 * d + 0.004 * d * d)
    return out


@njit(cache=True)
def _normal_kernel(heights, cellsize):
    rows, cols = heights.shape
    out = np.zeros((rows, cols, 4), np.uint8)
    two = 2.0 * cellsize
    for r in range(rows):
        for c in range(cols):
            # central differences inside, one-sided at the edges (as numpy.gradient)
            if c == 0:
                gx = (np.float64(heights[r, 1]) - np.float64(heights[r, 0])) / cellsize
            elif c == cols - 1:
                gx = (np.float64(heights[r, c]) - np.float64(heights[r, c - 1])) / cellsize
            else:
                gx = (np.float64(heights[r, c + 1]) - np.float64(heights[r, c - 1])) / two
            if r == 0:
                gy = (np.float64(heights[1, c]) - np.float64(heights[0, c])) / cellsize
            elif r == rows - 1:
                gy = (np.float64(heights[r, c]) - np.float64(heights[r - 1, c])) / cellsize
            else:
                gy = (np.float64(heights[r + 1, c]) - np.float64(heights[r - 1, c])) / two
            nx, ny = -gx, gy                   # row index grows southwards: dz/dy = -gy
            norm = np.sqrt(nx * nx + ny * ny + 1.0)
            out[r, c, 0] = np.uint8(np.rint((nx / norm * 0.5 + 0.5) * 255))
            out[r, c, 1] = np.uint8(np.rint((ny / norm * 0.5 + 0.5) * 255))
    return out


def normal_map(heights: np.ndarray, cellsize: float) -> np.ndarray:
    """uint8 (rows, cols, 4): the terrain normal's x and y (east, north) as 0..255."""
    if min(heights.shape) < 2:   # too small for differences: flat
        out = np.zeros(heights.shape + (4,), np.uint8)
        out[..., :2] = 128
        return out
    return _normal_kernel(np.ascontiguousarray(heights, np.float32), float(cellsize))


def _edge_distance(landuse: np.ndarray) -> np.ndarray:
    """Cells to the nearest cell of another land use (0 on a patch's rim), capped at 255."""
    edge = np.zeros(landuse.shape, bool)
    edge[:-1] |= landuse[:-1] != landuse[1:]
    edge[1:] |= landuse[1:] != landuse[:-1]
    edge[:, :-1] |= landuse[:, :-1] != landuse[:, 1:]
    edge[:, 1:] |= landuse[:, 1:] != landuse[:, :-1]
    if not edge.any():
        return np.full(landuse.shape, 255, np.uint8)
    d = ndimage.distance_transform_cdt(~edge, metric="chessboard")
    return np.minimum(d, 255).astype(np.uint8)


#: Parcel layout per land use: (strip widths, lengths) in cells. Fields are strips in blocks
#: of 24 x 24 cells, each block with its own direction; town blocks are street blocks.
PARCELS = {LU["arable_land"]: ((3, 8), (6, 16)), LU["permanent_crops"]: ((2, 4), (3, 8)),
           LU["pastures"]: ((4, 10), (5, 12)), LU["artificial_surfaces"]: ((2, 3), (2, 4))}
PARCEL_BLOCK = 24
#: Crops drawn for arable cells without a sub-land-use: soft wheat, barley, maize, rape,
#: sugar beet, fallow.
GENERIC_CROPS = np.array([1, 4, 6, 9, 15, 28])
W_EDGE, E_EDGE, S_EDGE, N_EDGE, ROWS_ALONG_Y = 1, 2, 4, 8, 16


@njit(cache=True)
def _unit(h):
    """A hash as a uniform float in [0, 1), as :func:`uniform` makes it."""
    return float(h >> np.uint64(40)) / 16777216.0


@njit(cache=True)
def _key(h, k):
    """One key step of :func:`uniform`'s hash chain (negative keys wrap, as numpy casts them)."""
    return _mix1(h ^ (np.uint64(k) + _GOLDEN))


@njit(cache=True)
def _parcel_kernel(landuse, sub_index, seed_hash, wmin, wspan, lmin, lspan, is_parcel, arable, generic_crops):
    rows, cols = landuse.shape
    B = PARCEL_BLOCK
    nbr, nbc = (rows - 1) // B + 1, (cols - 1) // B + 1
    # the draws of each block (and of each strip of a block)
    along_x_b = np.empty((nbr, nbc), np.bool_)
    u_w, u_l = np.empty((nbr, nbc)), np.empty((nbr, nbc))
    u_shift = np.empty((nbr, nbc, B))
    for b0 in range(nbr):
        for b1 in range(nbc):
            h = _key(_key(seed_hash, b0), b1)
            along_x_b[b0, b1] = _unit(_key(h, 11)) < 0.5
            u_w[b0, b1], u_l[b0, b1] = _unit(_key(h, 12)), _unit(_key(h, 13))
            for k in range(B):
                u_shift[b0, b1, k] = _unit(_key(_key(h, k), 14))
    field = np.empty((rows, cols), np.int64)
    mid_r, mid_c = np.empty((rows, cols), np.int64), np.empty((rows, cols), np.int64)
    for r in range(rows):
        br = r // B
        for c in range(cols):
            bc = c // B
            lu = landuse[r, c]
            along_x = along_x_b[br, bc]
            width = wmin[lu] + np.int64(u_w[br, bc] * wspan[lu])
            length = lmin[lu] + np.int64(u_l[br, bc] * lspan[lu])
            across = r - br * B if along_x else c - bc * B
            along = c - bc * B if along_x else r - br * B
            strip = across // width
            shift = np.int64(u_shift[br, bc, strip] * length)
            segment = (along + shift) // length
            f = ((br * 4099 + bc) * 64 + strip) * 64 + segment
            field[r, c] = f * 16 + lu if is_parcel[lu] else -1 - np.int64(lu)
            # the middle cell of the field
            mid_across = min(strip * width + width // 2, B - 1)
            mid_along = min(max(segment * length - shift + length // 2, 0), B - 1)
            mid_r[r, c] = min(max(br * B + (mid_across if along_x else mid_along), 0), rows - 1)
            mid_c[r, c] = min(max(bc * B + (mid_along if along_x else mid_across), 0), cols - 1)
    shown = np.empty((rows, cols), np.uint8)
    bits = np.empty((rows, cols), np.uint8)
    for r in range(rows):
        br = r // B
        for c in range(cols):
            f = field[r, c]
            mr, mc = mid_r[r, c], mid_c[r, c]
            sh = np.uint8(sub_index[mr, mc] if field[mr, mc] == f else sub_index[r, c])
            fh = _key(seed_hash, f)
            if landuse[r, c] == arable and sh == 0:
                sh = np.uint8(generic_crops[np.int64(_unit(_key(fh, 15)) * len(generic_crops))])
            shown[r, c] = sh
            b = 0
            if c > 0 and field[r, c - 1] != f:
                b |= W_EDGE
            if c < cols - 1 and field[r, c + 1] != f:
                b |= E_EDGE
            if r < rows - 1 and field[r + 1, c] != f:
                b |= S_EDGE
            if r > 0 and field[r - 1, c] != f:
                b |= N_EDGE
            if not along_x_b[br, c // B]:
                b |= ROWS_ALONG_Y
            b |= np.int64(_unit(_key(fh, 16)) * 8) << 5
            bits[r, c] = b
    return shown, bits


def _parcel_tables():
    """Per land use code: strip width min and span, length min and span, whether it has parcels."""
    wmin, wspan = np.ones(256, np.int64), np.ones(256, np.int64)
    lmin, lspan = np.full(256, 4, np.int64), np.full(256, 9, np.int64)
    is_parcel = np.zeros(256, np.bool_)
    for code, ((w0, w1), (l0, l1)) in PARCELS.items():
        wmin[code], wspan[code], lmin[code], lspan[code] = w0, w1 - w0 + 1, l0, l1 - l0 + 1
        is_parcel[code] = True
    return wmin, wspan, lmin, lspan, is_parcel


_PARCEL_TABLES = _parcel_tables()


def parcels(landuse: np.ndarray, sub_index: np.ndarray, seed: int):
    """Fields, plots, paddocks and street blocks as groups of cells.

    Returns the sub-land-use index each cell shows (a field takes the crop of its middle cell,
    so a field is one crop however the crops were allocated), and per cell the bits of the
    cell sides on a parcel boundary, the row direction and a shade (bits 5-7).

    Fields are strips in blocks of PARCEL_BLOCK x PARCEL_BLOCK cells, each block with its own
    direction (draw 11), strip width (12) and length (13) within the land use's ranges, each
    strip shifted along its length (14); a generic crop (15) and a shade (16) per field.
    """
    seed_hash = _mix(np.uint64(seed & 0xFFFFFFFFFFFFFFFF) + _GOLDEN)
    return _parcel_kernel(np.ascontiguousarray(landuse, np.uint8), np.ascontiguousarray(sub_index, np.int64),
                          seed_hash, *_PARCEL_TABLES, LU["arable_land"], GENERIC_CROPS)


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
            boxes.append((c0 * cellsize, (rows - 1 - r1) * cellsize, (c1 + 1) * cellsize, (rows - r0) * cellsize))
            cells.append((r0, r1, c0, c1))
    return TerrainMesh(np.concatenate(pieces).astype(np.int32), np.array(commands, np.int64),
                       np.array(boxes, np.float32), np.array(cells, np.int64))


#: Height (m) of what stands on a cell, for the shadows it casts: canopies, roofs.
CANOPY_M = {LU["forest"]: 18.0, LU["semi_natural_vegetation"]: 5.0, LU["artificial_surfaces"]: 6.0,
            LU["permanent_crops"]: 3.0, LU["shrubs_herbaceous"]: 1.0}
SHADOW_REACH_CELLS = 120


@njit(cache=True)
def _shadow_kernel(ground, canopy, sx, sy, rise, reach):
    """1 where a cell's top sees the sun, 0 where terrain or a canopy towards the sun hides it;
    (sx, sy) cells east and north per step, ``rise`` metres up per step."""
    rows, cols = ground.shape
    top = ground + canopy
    highest = top.max()
    out = np.ones((rows, cols), np.uint8)
    for r in range(rows):
        for c in range(cols):
            z = top[r, c] + 0.5 - 0.5 * rise    # the ray as it reaches the near edge of each cell
            for k in range(1, reach):
                z += rise
                if z > highest:
                    break
                cc = int(round(c + sx * k))
                rr = int(round(r - sy * k))
                if cc < 0 or rr < 0 or cc >= cols or rr >= rows:
                    break
                if top[rr, cc] > z:
                    out[r, c] = 0
                    break
    return out


def sun_shadows(data: "SceneData", sun: np.ndarray) -> np.ndarray:
    """uint8 (rows, cols), 255 where sunlit: shadows cast by the terrain and by what stands on
    it (forest canopies, houses), marched one cell at a time along the larger of the sun's
    east and north components."""
    along = max(abs(float(sun[0])), abs(float(sun[1])))
    if along < 1e-6:            # the sun overhead
        return np.full((data.rows, data.cols), 255, np.uint8)
    canopy = np.zeros(256, np.float32)
    for code, metres in CANOPY_M.items():
        canopy[code] = metres
    rise = data.cellsize * float(sun[2]) / along      # metres the ray climbs per step
    lit = _shadow_kernel(data.heights, canopy[data.landuse], float(sun[0]) / along, float(sun[1]) / along,
                         rise, SHADOW_REACH_CELLS)
    return lit * np.uint8(255)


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


# --- instances ------------------------------------------------------------------------------

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True)
def _slot_kernel(mask, occupancy, n, seed_hash, salt, jitter, cellsize):
    """The kept slots of the masked cells: cell, position and the slot's hash (for its draws).

    Cells are visited tile by tile (TILE x TILE cells, row-major within a tile): the order of
    the instance sort's buckets, so that its writes stay local. ``occupancy`` holds one value
    for all cells or one per masked cell in row-major order. Per tile, the hashes of all its slots are computed first (a loop
    without branches, which the compiler vectorises), then the kept ones are picked out
    (without branches either) and only they are placed."""
    rows, cols = mask.shape
    nn = n * n
    row_start = np.empty(rows + 1, np.int64)   # masked cells before each row
    row_start[0] = 0
    for r in range(rows):
        count = 0
        for c in range(cols):
            count += mask[r, c]
        row_start[r + 1] = row_start[r] + count
    per_cell = len(occupancy) > 1
    row_next = np.empty(TILE, np.int64)        # row-major index of the next masked cell per row
    m = row_start[rows] * nn
    rr, cc = np.empty(m, np.int64), np.empty(m, np.int64)
    xs, ys = np.empty(m, np.float32), np.empty(m, np.float32)
    hs = np.empty(m, np.uint64)
    scale = 1.0 / (1 << 24)
    cap = TILE * TILE
    cell_r, cell_c = np.empty(cap, np.int64), np.empty(cap, np.int64)
    cell_key, cell_occ = np.empty(cap, np.uint64), np.empty(cap, np.float64)
    hk = np.empty((nn, cap), np.uint64)
    keep = np.empty((nn, cap), np.bool_)
    picked = np.empty(nn * cap, np.int64)
    kept = 0
    for tr in range(0, rows, TILE):
        for r in range(tr, min(tr + TILE, rows)):
            row_next[r - tr] = row_start[r]
        for tc in range(0, cols, TILE):
            cnt = 0
            for r in range(tr, min(tr + TILE, rows)):
                for c in range(tc, min(tc + TILE, cols)):
                    if mask[r, c]:
                        cell_r[cnt], cell_c[cnt] = r, c
                        cell_key[cnt] = np.uint64(r * cols + c) * np.uint64(16)
                        cell_occ[cnt] = occupancy[row_next[r - tr]] if per_cell else occupancy[0]
                        row_next[r - tr] += 1
                        cnt += 1
            for k in range(nn):
                for i in range(cnt):
                    key = (cell_key[i] + np.uint64(k)) * np.uint64(4096)
                    h = _mix1(_mix1(key + np.uint64(salt)) ^ seed_hash)
                    hk[k, i] = h
                    keep[k, i] = float(_mix1(h + _GOLDEN) >> np.uint64(40)) * scale < cell_occ[i]
            n_picked = 0
            for i in range(cnt):          # cell by cell, slot by slot: the order of the output
                for k in range(nn):
                    picked[n_picked] = k * cap + i
                    n_picked += keep[k, i]
            for j in range(n_picked):
                k, i = picked[j] // cap, picked[j] % cap
                ky, kx = k // n, k - (k // n) * n
                r, c, h = cell_r[i], cell_c[i], hk[k, i]
                ju = float(_mix1(h + np.uint64(2) * _GOLDEN) >> np.uint64(40)) * scale
                jv = float(_mix1(h + np.uint64(3) * _GOLDEN) >> np.uint64(40)) * scale
                rr[kept], cc[kept], hs[kept] = r, c, h
                xs[kept] = (c + (kx + 0.5 + (ju - 0.5) * jitter) / n) * cellsize
                ys[kept] = (rows - 1 - r + (ky + 0.5 + (jv - 0.5) * jitter) / n) * cellsize
                kept += 1
    return rr[:kept], cc[:kept], xs[:kept], ys[:kept], hs[:kept]


@njit(cache=True)
def _slot_draw(hs, d):
    """Each slot's uniform number d (0, 1, ...) in [0, 1), as float32 (exact: 24 bits)."""
    out = np.empty(len(hs), np.float32)
    step = np.uint64(4 + d) * _GOLDEN
    scale = 1.0 / (1 << 24)
    for i in range(len(hs)):
        out[i] = float(_mix1(hs[i] + step) >> np.uint64(40)) * scale
    return out


class Slots:
    """Jittered n x n sub-cell slots of some cells, each kept with its cell's occupancy (times
    ``density``, below 1 only for very large landscapes).

    Each slot hashes (seed, cell, slot, salt) once; :meth:`u` hands out its independent
    uniforms, so a slot's tree depends on nothing but the slot.
    """

    def __init__(self, mask: np.ndarray, n: int, salt: int, occupancy, *, seed: int, cellsize: float,
                 density: float, jitter: float = 0.7):
        mask = np.ascontiguousarray(mask, np.bool_)
        occ = np.asarray(occupancy, np.float64) * density    # one for all cells, or one per masked cell
        seed_hash = _mix(np.uint64(seed & 0xFFFFFFFFFFFFFFFF) + _GOLDEN)
        self.r, self.c, self.x, self.y, self._hash = _slot_kernel(
            mask, np.ascontiguousarray(occ.reshape(-1)), n, seed_hash, salt, jitter, cellsize)
        self.i = 0

    def __len__(self) -> int:
        return len(self.r)

    def u(self) -> np.ndarray:
        """The slot's next independent uniform in [0, 1)."""
        self.i += 1
        return _slot_draw(self._hash, self.i - 1)


class _Instances:
    """Collects instances, per call of :meth:`add` as columns: cell row and column, x, y,
    height, radius, half length, yaw, kind, tint, rank (the sort puts them in one table)."""

    def __init__(self):
        self.parts: list[tuple[np.ndarray, ...]] = []

    def add(self, slots: Slots, kind, height, radius, half_length=None, yaw=None):
        n = len(slots)
        if n == 0:
            return

        def col(v):
            return np.ascontiguousarray(np.broadcast_to(np.asarray(v, np.float32), (n,)))

        tint, rank = slots.u(), slots.u()
        self.parts.append((slots.r, slots.c, slots.x, slots.y, col(height), col(radius),
                           col(radius if half_length is None else half_length), col(0.0 if yaw is None else yaw),
                           col(kind), tint, rank))


def _vegetation(out: _Instances, landuse, sub, edge, dem, tree_line, slots):
    """Trees and bushes: forests by their sub-land-use, shrubs, orchards, solitary trees."""
    # tree growth fades out towards the tree line
    vigour = np.clip((tree_line - dem) / 250.0, 0.35, 1.0).astype(np.float32)

    forest = landuse == LU["forest"]
    forest_type = np.where(forest, sub % 100, 0)
    # conifer share of a forest cell: broadleaved 501, conifer 502, mixed 503 / generic 500
    conifer_share = np.select([forest_type == 1, forest_type == 2], [0.1, 0.92], 0.5)
    # conifers on a 3 x 3 grid of slots, the wider broadleaf crowns on 2 x 2
    s = slots(forest, 3, 100, 0.72 * conifer_share[forest])
    h = (15.0 + 13.0 * s.u()) * vigour[s.r, s.c]
    out.add(s, CONIFER, h, h * (0.15 + 0.07 * s.u()))
    s = slots(forest, 2, 110, 0.85 * (1 - conifer_share[forest]))
    h = (12.0 + 10.0 * s.u()) * vigour[s.r, s.c]
    out.add(s, BROADLEAF, h, h * (0.30 + 0.12 * s.u()))

    # transitional woodland-shrub: young trees among bushes
    s = slots(landuse == LU["semi_natural_vegetation"], 3, 200, 0.5)
    young, con, t1, t2 = s.u() < 0.3, s.u() < 0.4, s.u(), s.u()
    h = np.where(young, 5.0 + 7.0 * t1, 1.2 + 2.3 * t1) * vigour[s.r, s.c]
    out.add(s, np.where(young, np.where(con, CONIFER, BROADLEAF), BUSH), h,
            np.where(young, h * (0.25 + 0.1 * t2), 0.9 + 1.4 * t2))

    # shrubs and herbaceous vegetation: scattered bushes
    s = slots(landuse == LU["shrubs_herbaceous"], 3, 300, 0.35)
    out.add(s, BUSH, (0.8 + 2.2 * s.u()) * vigour[s.r, s.c], 0.8 + 1.6 * s.u())

    # orchards, olive and citrus groves: trees in rows (vineyards and nurseries are drawn by
    # the terrain shader)
    pc_type = np.where(landuse == LU["permanent_crops"], sub % 100, -1)
    s = slots(np.isin(pc_type, (0, 1, 2, 3, 4, 6)), 3, 400, 0.93, jitter=0.08)
    olive = np.isin(pc_type[s.r, s.c], (1, 6))
    t1, t2 = s.u(), s.u()
    out.add(s, ORCHARD, np.where(olive, 3.0 + 2.0 * t1, 3.5 + 1.5 * t1), np.where(olive, 2.2, 1.7) + 0.6 * t2)

    # solitary trees: hedgerows on pasture rims, a few in pastures and at field edges
    pasture, arable = landuse == LU["pastures"], landuse == LU["arable_land"]
    occ = np.where(edge == 0, 0.16, 0.012) * np.where(arable, 0.3, 1.0)
    lone = (pasture | arable) & (vigour > 0.5)
    s = slots(lone, 2, 500, occ[lone])
    con, t1, t2 = s.u() < 0.2, s.u(), s.u()
    h = (9.0 + 9.0 * t1) * vigour[s.r, s.c]
    out.add(s, np.where(con, CONIFER, BROADLEAF), h, np.where(con, h * 0.2, h * (0.32 + 0.1 * t2)))


def _buildings(out: _Instances, landuse, seed, flat_roofs: bool, slots):
    """Houses on artificial surfaces, denser and taller towards the core of larger towns;
    flat-roofed stone houses where ``flat_roofs`` (the Mediterranean)."""
    art = landuse == LU["artificial_surfaces"]
    if not art.any():
        return
    depth = ndimage.distance_transform_cdt(art, metric="chessboard")   # 1 on the rim
    labels, _ = ndimage.label(art)
    size = np.bincount(labels.ravel())[labels]                          # patch cells
    core = art & (depth >= 6) & (size >= 300)
    # a street grid per town quarter: buildings face the streets (0 or 90 degrees)
    qr, qc = np.indices(((art.shape[0] + 5) // 6, (art.shape[1] + 5) // 6))
    quarter_yaw = np.where(uniform(seed, qr, qc, 7) < 0.5, 0.0, np.pi / 2).astype(np.float32)
    quarter_yaw = quarter_yaw.repeat(6, 0).repeat(6, 1)[:art.shape[0], :art.shape[1]]

    houses = art & ~core
    occ = np.clip(0.35 + 0.17 * (depth - 1), 0.35, 0.85)
    s = slots(houses, 2, 600, occ[houses], jitter=0.25)
    t1, t2, t3, t4 = s.u(), s.u(), s.u(), s.u()
    out.add(s, FLAT_HOUSE if flat_roofs else HOUSE, 4.5 + 3.5 * t1 + 1.5 * (depth[s.r, s.c] > 2),
            3.2 + 1.6 * t2, half_length=4.0 + 2.5 * t3, yaw=quarter_yaw[s.r, s.c] + (t4 - 0.5) * 0.12)

    s = slots(core, 1, 700, 0.9, jitter=0.1)
    t1, t2, t3 = s.u(), s.u(), s.u()
    storeys = 3 + np.floor(t1 * (2 + np.minimum(depth[s.r, s.c], 8) * 0.6))
    out.add(s, FLAT_HOUSE if flat_roofs else BLOCK, storeys * 3.0, 5.0 + 2.0 * t2,
            half_length=6.5 + 2.0 * t3, yaw=quarter_yaw[s.r, s.c])

    # gardens: a tree now and then among the houses
    s = slots(houses, 2, 800, 0.06)
    h = 7.0 + 7.0 * s.u()
    out.add(s, BROADLEAF, h, h * 0.33)


RANK_BUCKETS = 64


@njit(cache=True)
def _count_buckets(r, c, kind, rank, group_of_kind, tile_cols, n_tiles, bucket, sizes):
    """Each instance's sort bucket (key = group * tiles + tile, then 64 rank steps) into
    ``bucket``; the bucket sizes added to ``sizes[bucket + 1]``."""
    for i in range(len(r)):
        tile = (r[i] // TILE) * tile_cols + c[i] // TILE
        key = group_of_kind[int(kind[i])] * n_tiles + tile
        b = key * RANK_BUCKETS + min(int(rank[i] * RANK_BUCKETS), RANK_BUCKETS - 1)
        bucket[i] = b
        sizes[b + 1] += 1


@njit(cache=True)
def _scatter(r, c, x, y, height, radius, half_length, yaw, kind, tint, rank, bucket, next_row,
             out, counts, tallest, heights, changed, cellsize):
    """Instances into their rows of the sorted table (``next_row``: the next free row of each
    bucket), with their ground height and changed flag; per key the count and the tallest."""
    for i in range(len(r)):
        b = bucket[i]
        j = next_row[b]
        next_row[b] += 1
        out[j, 0], out[j, 1] = x[i], y[i]
        out[j, 2] = _bilinear1(heights, np.float64(x[i]), np.float64(y[i]), cellsize)
        out[j, 3], out[j, 4], out[j, 5], out[j, 6], out[j, 7] = height[i], radius[i], half_length[i], yaw[i], kind[i]
        out[j, 8] = tint[i]
        out[j, 9] = 1.0 if changed[r[i], c[i]] else 0.0
        out[j, 10], out[j, 11] = rank[i], 0.0
        k = b // RANK_BUCKETS
        counts[k] += 1
        tallest[k] = max(tallest[k], height[i] + radius[i])


def _sort_instances(parts, n_groups, tile_cols, n_tiles, heights, changed, cellsize):
    """The instance table sorted by (group, tile, rank): a counting sort over the key and 64
    rank buckets, which keeps the generation order within a bucket (deterministic). Returns the
    table and per key the count and the tallest (height + radius)."""
    n_keys = n_groups * n_tiles
    sizes = np.zeros(n_keys * RANK_BUCKETS + 1, np.int64)
    buckets = []
    for part in parts:
        r, c, kind, rank = part[0], part[1], part[8], part[10]
        bucket = np.empty(len(r), np.int64)
        _count_buckets(r, c, kind, rank, GROUP_OF_KIND, tile_cols, n_tiles, bucket, sizes)
        buckets.append(bucket)
    next_row = np.cumsum(sizes)
    out = np.empty((int(next_row[-1]), INSTANCE_FLOATS), np.float32)
    counts, tallest = np.zeros(n_keys, np.int64), np.zeros(n_keys, np.float32)
    for part, bucket in zip(parts, buckets, strict=True):
        _scatter(*part, bucket, next_row, out, counts, tallest, heights, changed, cellsize)
    return out, counts, tallest


def build_scene(landscape, scenario: str) -> SceneData:
    """Everything a view of this scenario needs, as numpy arrays (no GL)."""
    sc = landscape.scenarios[scenario]
    landuse = np.ascontiguousarray(sc.landuse, np.uint8)
    sub = np.ascontiguousarray(sc.sub, np.uint16)
    rows, cols = landuse.shape
    cs = float(landscape.cellsize)
    seed = int(landscape.spec.seed)
    heights = level_water(np.asarray(landscape.dem, np.float32), landuse, cs)
    changed = np.zeros((rows, cols), bool) if sc.changes is None else np.asarray(sc.changes) != 0
    edge = _edge_distance(landuse)

    cells = np.empty((rows, cols, 4), np.uint8)
    shown, bits = parcels(landuse, np.where(sub // 100 == landuse, sub % 100, 0), seed)
    cells[..., 0] = landuse | (changed.astype(np.uint8) << 7)
    cells[..., 1] = shown
    cells[..., 2] = bits
    cells[..., 3] = edge

    found = _Instances()
    slots = partial(Slots, seed=seed, cellsize=cs, density=min(1.0, FULL_DENSITY_CELLS / (rows * cols)))
    _vegetation(found, landuse, sub, edge, heights, float(landscape.tree_line), slots)
    _buildings(found, landuse, seed, landscape.lat < FLAT_ROOFS_SOUTH_OF, slots)
    tr, tc = (rows + TILE - 1) // TILE, (cols + TILE - 1) // TILE
    data, counts, tallest = _sort_instances(found.parts, len(GROUPS), tc, tr * tc, heights, changed, cs)
    counts = counts.reshape(len(GROUPS), tr * tc)
    starts = np.concatenate([[0], np.cumsum(counts.ravel())[:-1]]).reshape(counts.shape)
    ranges = np.stack([starts, counts], axis=-1)

    # tile boxes: terrain range plus the tallest instance
    pad_r, pad_c = tr * TILE - rows, tc * TILE - cols
    hp = np.pad(heights, ((0, pad_r), (0, pad_c)), mode="edge").reshape(tr, TILE, tc, TILE)
    zmin, zmax = hp.min(axis=(1, 3)).ravel(), hp.max(axis=(1, 3)).ravel() + 40.0
    ti, tj = np.divmod(np.arange(tr * tc), tc)
    boxes = np.stack([tj * TILE * cs, (rows - np.minimum((ti + 1) * TILE, rows)) * cs, zmin,
                      np.minimum((tj + 1) * TILE, cols) * cs, (rows - ti * TILE) * cs, zmax], -1)

    return SceneData(rows=rows, cols=cols, cellsize=cs, heights=heights,
                     normals=normal_map(heights, cs), cells=cells,
                     instances=data, ranges=ranges,
                     tile_max_height=tallest.reshape(len(GROUPS), tr * tc), tile_boxes=boxes.astype(np.float32),
                     landuse=landuse, changed=changed,
                     tree_line=float(landscape.tree_line))


# --- the GPU half ---------------------------------------------------------------------------

class GpuScene:
    """Textures and buffers of one SceneData; lives on (and is used by) the render thread."""

    def __init__(self, ctx, data: SceneData):
        import moderngl
        self.data = data
        # arrays go to GL through the buffer protocol: no copies into bytes first
        self.heights = ctx.texture((data.cols, data.rows), 1, np.ascontiguousarray(data.heights), dtype="f4")
        self.heights.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.heights.repeat_x = self.heights.repeat_y = False
        self.cells = ctx.texture((data.cols, data.rows), 4, np.ascontiguousarray(data.cells), dtype="u1")
        self.cells.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.cells.repeat_x = self.cells.repeat_y = False
        payload = np.ascontiguousarray(data.instances if len(data.instances) else np.zeros(INSTANCE_FLOATS, "f4"))
        self.instances = ctx.buffer(payload)
        verts, strips = apron_mesh(data.heights, data.cellsize)
        self.apron_vertices, self.apron_indices = ctx.buffer(verts), ctx.buffer(strips)
        self.nbytes = self.heights.size[0] * self.heights.size[1] * 8 + payload.nbytes

    def release(self):
        for obj in (self.heights, self.cells, self.instances, self.apron_vertices, self.apron_indices):
            obj.release()
