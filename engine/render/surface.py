"""The terrain surface of a scene, as numpy grids: heights with water levelled, interpolation
between cell centres, normals, the distance to a patch's edge, and the shadows of one sun.

Numba kernels written for speed that give exactly what the numpy they replaced gave.
"""
from __future__ import annotations

import numpy as np
from numba import njit
from scipy import ndimage

from ..landuse import CODES


@njit(cache=True)
def bilinear1(grid, x, y, cellsize):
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


@njit(cache=True, nogil=True)
def _bilinear(grid, x, y, cellsize):
    out = np.empty(len(x), np.float32)
    for i in range(len(x)):
        out[i] = bilinear1(grid, x[i], y[i], cellsize)
    return out


def bilinear(grid: np.ndarray, x: np.ndarray, y: np.ndarray, cellsize: float) -> np.ndarray:
    """Grid value at landscape-local (x, y), interpolated between cell centres."""
    return _bilinear(np.ascontiguousarray(grid, np.float32), np.ascontiguousarray(x, np.float64),
                     np.ascontiguousarray(y, np.float64), float(cellsize))


@njit(cache=True, nogil=True)
def _extremes(heights, labels, n):
    """The lowest and the highest height of each labelled patch (labels 1..n)."""
    low = np.full(n, np.inf, np.float32)
    high = np.full(n, -np.inf, np.float32)
    rows, cols = heights.shape
    for r in range(rows):
        for c in range(cols):
            k = labels[r, c]
            if k > 0:
                low[k - 1] = min(low[k - 1], heights[r, c])
                high[k - 1] = max(high[k - 1], heights[r, c])
    return low, high


#: A water patch whose cells span at most this (m), or a compact one (it fills at least
#: LAKE_FILL of its bounding box, at least LAKE_FILL as wide as long), is a lake: it lies flat
#: at its lowest cell. Rivers are long and thin, or wind across their box.
LAKE_RELIEF_M = 10.0
LAKE_FILL = 0.4
#: A water course (a patch spanning more) keeps the fall of its valley: each of its cells lies
#: at the lowest of its water within this many cells (level across its width) ...
COURSE_LEVEL_CELLS = 3
#: ... but never more than this (m) below its own ground: a steep stream follows its bed.
COURSE_MAX_DROP_M = 3.0
#: Land this many cells around a lake is lowered to rise gently from the water.
BANK_CELLS = 8


def _compact(labels: np.ndarray, n: int) -> np.ndarray:
    """Per patch (labels 1..n): whether it is blob-shaped (see LAKE_FILL)."""
    cells = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    out = np.zeros(n, bool)
    for k, (rs, cs) in enumerate(ndimage.find_objects(labels, n)):
        h, w = rs.stop - rs.start, cs.stop - cs.start
        out[k] = cells[k] >= LAKE_FILL * h * w and min(h, w) >= LAKE_FILL * max(h, w)
    return out


def level_water(dem: np.ndarray, landuse: np.ndarray, cellsize: float,
                lakes: np.ndarray | None = None) -> np.ndarray:
    """The DEM with lakes flat, water courses level across their width, and gentle lake banks.

    ``lakes``: water cells known to be lakes on a DEM already level under them (the generator's,
    engine.water), kept as they are. Any other lake lies at the height of its lowest cell. Land
    next to a lake is lowered (never raised) to rise gently from the water, steeper further out,
    so that a lake never ends in a wall of water-coloured slope. A river runs down its valley:
    levelled as one patch, it would lie at the height where it leaves the grid and cut a trench
    hundreds of metres deep through a mountain tile; it keeps its fall instead.
    """
    water = landuse == CODES["water_bodies"]
    out = dem.astype(np.float32, copy=True)
    if not water.any():
        return out
    known = water & lakes if lakes is not None else np.zeros_like(water)
    labels, n = ndimage.label(water, structure=np.ones((3, 3)))
    low, high = _extremes(out, labels, n)
    blob = np.concatenate(([False], (high - low <= LAKE_RELIEF_M) | _compact(labels, n)))[labels] & ~known
    course = water & ~known & ~blob
    out[blob] = low[labels[blob] - 1]
    if course.any():
        lowest = ndimage.minimum_filter(np.where(course, out, np.float32(np.inf)),
                                        size=2 * COURSE_LEVEL_CELLS + 1, mode="nearest")
        out[course] = np.maximum(lowest[course], out[course] - np.float32(COURSE_MAX_DROP_M))
    lake = known | blob
    if lake.any():
        dist, (ir, ic) = ndimage.distance_transform_edt(~lake, return_indices=True)
        bank = (dist > 0) & (dist <= BANK_CELLS) & ~water
        level = out[ir[bank], ic[bank]]
        d = dist[bank] * cellsize
        out[bank] = np.minimum(out[bank], level + 1.0 + 0.08 * d + 0.004 * d * d)
    return out


@njit(cache=True, nogil=True)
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


def edge_distance(landuse: np.ndarray) -> np.ndarray:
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


#: Height (m) of what stands on a cell, for the shadows it casts: canopies, roofs.
CANOPY_M = {CODES["forest"]: 18.0, CODES["semi_natural_vegetation"]: 5.0, CODES["artificial_surfaces"]: 6.0,
            CODES["permanent_crops"]: 3.0, CODES["shrubs_herbaceous"]: 1.0}
SHADOW_REACH_CELLS = 120


@njit(cache=True, nogil=True)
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


def sun_shadows(data, sun: np.ndarray) -> np.ndarray:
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
    lit = _shadow_kernel(data.heights, np.where(data.roads, np.float32(0), canopy[data.landuse]),
                         float(sun[0]) / along, float(sun[1]) / along, rise, SHADOW_REACH_CELLS)
    return lit * np.uint8(255)
