"""Trees, bushes and buildings: every instance with its own size, colour variation and a random
rank (for thinning far away), placed by a counter-based hash of (seed, cell, slot) (see
:mod:`engine.render.hashing`), so a cell that did not change between scenarios gets the very
same trees.

Instances are sorted by mesh group, then by tile (TILE x TILE cells), then by rank (in 64
steps), so that a view can pick, per tile, meshes near the observer and sprites far away with
one indirect draw per group, and draw only the leading share of a far tile's sprites (those of
lowest rank).
"""
from __future__ import annotations

from functools import partial

import numpy as np
from numba import njit
from scipy import ndimage

from ..landuse import CODES
from .hashing import GOLDEN, seed_hash, splitmix1, uniform
from .surface import bilinear1

TILE = 16          # cells per instance tile side
# instance kinds (the shaders switch on them) and the mesh group each is drawn with
CONIFER, BROADLEAF, BUSH, ORCHARD, HOUSE, BLOCK, FLAT_HOUSE = range(7)
#: The land use a road cell is given for drawing (engine.render.scene): nothing stands on it.
ROAD_CELL = 10
GROUP_OF_KIND = np.array([0, 1, 1, 1, 2, 3, 3])
GROUPS = ("conifer", "broadleaf", "house", "block")
#: pos_h (x, y, z, height), shape (radius, half length, yaw, kind), look (tint, changed, rank, 0)
INSTANCE_FLOATS = 12
#: Landscapes of more cells get proportionally fewer trees and houses (n = 10, 11: a quarter, a
#: sixteenth), so that instances stay near a million: at 20 or 40 km, trees are under a pixel.
FULL_DENSITY_CELLS = 513 * 513
#: South of this latitude houses have flat roofs and stone walls (the Mediterranean).
FLAT_ROOFS_SOUTH_OF = 42.0


@njit(cache=True, nogil=True)
def _slot_kernel(mask, occupancy, n, start, salt, jitter, cellsize):
    """The kept slots of the masked cells: cell, position and the slot's hash (for its draws).

    Cells are visited tile by tile (TILE x TILE cells, row-major within a tile): the order of
    the instance sort's buckets, so that its writes stay local. ``occupancy`` holds one value
    for all cells or one per masked cell in row-major order. Per tile, the hashes of all its
    slots are computed first (a loop without branches, which the compiler vectorises), then
    the kept ones are picked out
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
                    h = splitmix1(splitmix1(key + np.uint64(salt)) ^ start)
                    hk[k, i] = h
                    keep[k, i] = float(splitmix1(h + GOLDEN) >> np.uint64(40)) * scale < cell_occ[i]
            n_picked = 0
            for i in range(cnt):          # cell by cell, slot by slot: the order of the output
                for k in range(nn):
                    picked[n_picked] = k * cap + i
                    n_picked += keep[k, i]
            for j in range(n_picked):
                k, i = picked[j] // cap, picked[j] % cap
                ky, kx = k // n, k - (k // n) * n
                r, c, h = cell_r[i], cell_c[i], hk[k, i]
                ju = float(splitmix1(h + np.uint64(2) * GOLDEN) >> np.uint64(40)) * scale
                jv = float(splitmix1(h + np.uint64(3) * GOLDEN) >> np.uint64(40)) * scale
                rr[kept], cc[kept], hs[kept] = r, c, h
                xs[kept] = (c + (kx + 0.5 + (ju - 0.5) * jitter) / n) * cellsize
                ys[kept] = (rows - 1 - r + (ky + 0.5 + (jv - 0.5) * jitter) / n) * cellsize
                kept += 1
    return rr[:kept], cc[:kept], xs[:kept], ys[:kept], hs[:kept]


@njit(cache=True, nogil=True)
def _slot_draw(hs, d):
    """Each slot's uniform number d (0, 1, ...) in [0, 1), as float32 (exact: 24 bits)."""
    out = np.empty(len(hs), np.float32)
    step = np.uint64(4 + d) * GOLDEN
    scale = 1.0 / (1 << 24)
    for i in range(len(hs)):
        out[i] = float(splitmix1(hs[i] + step) >> np.uint64(40)) * scale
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
        self.r, self.c, self.x, self.y, self._hash = _slot_kernel(
            mask, np.ascontiguousarray(occ.reshape(-1)), n, seed_hash(seed), salt, jitter, cellsize)
        self.i = 0

    def __len__(self) -> int:
        return len(self.r)

    def u(self) -> np.ndarray:
        """The slot's next independent uniform in [0, 1)."""
        self.i += 1
        return _slot_draw(self._hash, self.i - 1)


class Instances:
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
                           col(radius if half_length is None else half_length),
                           col(0.0 if yaw is None else yaw), col(kind), tint, rank))


def vegetation(out: Instances, landuse, sub, edge, dem, tree_line, slots):
    """Trees and bushes: forests by their sub-land-use, shrubs, orchards, solitary trees."""
    # tree growth fades out towards the tree line
    vigour = np.clip((tree_line - dem) / 250.0, 0.35, 1.0).astype(np.float32)

    forest = landuse == CODES["forest"]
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
    s = slots(landuse == CODES["semi_natural_vegetation"], 3, 200, 0.5)
    young, con, t1, t2 = s.u() < 0.3, s.u() < 0.4, s.u(), s.u()
    h = np.where(young, 5.0 + 7.0 * t1, 1.2 + 2.3 * t1) * vigour[s.r, s.c]
    out.add(s, np.where(young, np.where(con, CONIFER, BROADLEAF), BUSH), h,
            np.where(young, h * (0.25 + 0.1 * t2), 0.9 + 1.4 * t2))

    # shrubs and herbaceous vegetation: scattered bushes
    s = slots(landuse == CODES["shrubs_herbaceous"], 3, 300, 0.35)
    out.add(s, BUSH, (0.8 + 2.2 * s.u()) * vigour[s.r, s.c], 0.8 + 1.6 * s.u())

    # orchards, olive and citrus groves: trees in rows (vineyards and nurseries are drawn by
    # the terrain shader)
    pc_type = np.where(landuse == CODES["permanent_crops"], sub % 100, -1)
    s = slots(np.isin(pc_type, (0, 1, 2, 3, 4, 6)), 3, 400, 0.93, jitter=0.08)
    olive = np.isin(pc_type[s.r, s.c], (1, 6))
    t1, t2 = s.u(), s.u()
    out.add(s, ORCHARD, np.where(olive, 3.0 + 2.0 * t1, 3.5 + 1.5 * t1), np.where(olive, 2.2, 1.7) + 0.6 * t2)

    # solitary trees: hedgerows on pasture rims, a few in pastures and at field edges
    pasture, arable = landuse == CODES["pastures"], landuse == CODES["arable_land"]
    occ = np.where(edge == 0, 0.16, 0.012) * np.where(arable, 0.3, 1.0)
    lone = (pasture | arable) & (vigour > 0.5)
    s = slots(lone, 2, 500, occ[lone])
    con, t1, t2 = s.u() < 0.2, s.u(), s.u()
    h = (9.0 + 9.0 * t1) * vigour[s.r, s.c]
    out.add(s, np.where(con, CONIFER, BROADLEAF), h, np.where(con, h * 0.2, h * (0.32 + 0.1 * t2)))


def buildings(out: Instances, landuse, seed, flat_roofs: bool, slots):
    """Houses on artificial surfaces, denser and taller towards the core of larger towns;
    flat-roofed stone houses where ``flat_roofs`` (the Mediterranean)."""
    art = landuse == CODES["artificial_surfaces"]
    if not art.any():
        return
    town = art | (landuse == ROAD_CELL)    # a road through town is not its rim: the core stays
    depth = ndimage.distance_transform_cdt(town, metric="chessboard")  # 1 on the rim
    labels, _ = ndimage.label(town)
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


@njit(cache=True, nogil=True)
def _count_buckets(r, c, kind, rank, group_of_kind, tile_cols, n_tiles, bucket, sizes):
    """Each instance's sort bucket (key = group * tiles + tile, then 64 rank steps) into
    ``bucket``; the bucket sizes added to ``sizes[bucket + 1]``."""
    for i in range(len(r)):
        tile = (r[i] // TILE) * tile_cols + c[i] // TILE
        key = group_of_kind[int(kind[i])] * n_tiles + tile
        b = key * RANK_BUCKETS + min(int(rank[i] * RANK_BUCKETS), RANK_BUCKETS - 1)
        bucket[i] = b
        sizes[b + 1] += 1


@njit(cache=True, nogil=True)
def _scatter(r, c, x, y, height, radius, half_length, yaw, kind, tint, rank, bucket, next_row,
             out, counts, tallest, heights, changed, cellsize):
    """Instances into their rows of the sorted table (``next_row``: the next free row of each
    bucket), with their ground height and changed flag; per key the count and the tallest."""
    for i in range(len(r)):
        b = bucket[i]
        j = next_row[b]
        next_row[b] += 1
        out[j, 0], out[j, 1] = x[i], y[i]
        out[j, 2] = bilinear1(heights, np.float64(x[i]), np.float64(y[i]), cellsize)
        out[j, 3], out[j, 4], out[j, 5] = height[i], radius[i], half_length[i]
        out[j, 6], out[j, 7] = yaw[i], kind[i]
        out[j, 8] = tint[i]
        out[j, 9] = 1.0 if changed[r[i], c[i]] else 0.0
        out[j, 10], out[j, 11] = rank[i], 0.0
        k = b // RANK_BUCKETS
        counts[k] += 1
        tallest[k] = max(tallest[k], height[i] + radius[i])


def sort_instances(parts, n_groups, tile_cols, n_tiles, heights, changed, cellsize):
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



def place_instances(landuse, sub, edge, heights, changed, *, seed: int, cellsize: float, tree_line: float,
                    flat_roofs: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every instance of a scene: the table sorted by (group, tile, rank), per group and tile
    the first instance and count (groups, tiles, 2), and the tallest (height + radius)."""
    rows, cols = landuse.shape
    found = Instances()
    slots = partial(Slots, seed=seed, cellsize=cellsize, density=min(1.0, FULL_DENSITY_CELLS / (rows * cols)))
    vegetation(found, landuse, sub, edge, heights, tree_line, slots)
    buildings(found, landuse, seed, flat_roofs, slots)
    tr, tc = (rows + TILE - 1) // TILE, (cols + TILE - 1) // TILE
    table, counts, tallest = sort_instances(found.parts, len(GROUPS), tc, tr * tc, heights, changed, cellsize)
    counts = counts.reshape(len(GROUPS), tr * tc)
    starts = np.concatenate([[0], np.cumsum(counts.ravel())[:-1]]).reshape(counts.shape)
    return table, np.stack([starts, counts], axis=-1), tallest.reshape(len(GROUPS), tr * tc)
