"""Water where water collects: rivers along the main flow paths, lakes filled to their spill
level, placed before any other land use (the report's priority: water first, lowest ground),
exactly as many cells as the water share asks.

- Routing: D8 on the conditioned surface before the class remap (engine.terrain), which is
  strictly drained; the remap keeps its order, so this is the DEM's own drainage. An external
  DEM is routed after a priority-flood fill (its own depressions become lake sites).
- Rivers (CLC 511, water courses): every cell on a flow path with drainage area A gets the key
  A / (2 d + 1)² for each channel cell at distance d (cells); the river is the cells of highest
  key. So its width grows as sqrt(A) (hydraulic geometry: w ~ Q^0.5), it starts where A is
  largest (at the grid's edge) and reaches upstream and into the tributaries as far as its
  share allows: one connected network, exact to the cell.
- Lakes: water beyond RIVER_MAX_SHARE of the grid fills valleys: from a dam site on a main
  river (low ground, not at the edge, its catchment at least LAKE_CATCHMENT times the lake)
  the lake takes the lowest cells of the catchment first, as water rising behind a sill would;
  its level is its highest cell's, the DEM under it is set to that level (flat, its shore an
  isoline) and the cells around it below that level (the sill) are raised to it. A lake too
  big for one valley spills into the next site.
- Drainage is then restored along the routing tree (every cell above the cell it drains to,
  lakes excepted), so there are closed depressions only under lakes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from . import hydrology
from .notes import Note

#: Rivers take at most this share of the grid; lakes take the rest of the water share.
RIVER_MAX_SHARE = 0.012
#: Channel cells considered for rivers: drainage area at least this (km²).
CHANNEL_KM2 = 0.02
#: Rivers start where a stream drains this share of the largest basin (or less, if the river's
#: share needs it): trunks and main tributaries, not every rill.
HEAD_FRACTION = 0.02
#: Widest river half-width considered (cells).
MAX_HALF_WIDTH = 6
#: A lake's catchment holds at least this many times its cells.
LAKE_CATCHMENT = 2.5
#: Dam sites keep this many cells (or a 16th of the side) from the grid's edge ...
EDGE_MARGIN = 8
#: ... and lakes this many.
EDGE_GAP = 4
#: The dam: the valley below a lake's site, this many cells around it (Chebyshev).
DAM_RADIUS = 12
#: A lake holds at least this many cells (2 ha at 20 m), unless less water is left.
LAKE_MIN_CELLS = 50
#: Islets up to this size inside a lake go under water.
ISLET_CELLS = 12
#: A lake whose valley spills lower than its top is dug at most this deep (m) ...
MAX_DIG = 3.0
#: ... and its ground falls to it over this many cells.
SHORE_CELLS = 8
#: Dam sites tried at most.
MAX_SITES = 60


@dataclass
class Lake:
    level: float  # m
    cells: int
    row: int  # the dam site (where it spills)
    col: int


@dataclass
class Water:
    mask: np.ndarray  # bool, the water cells
    lakes: np.ndarray  # int32, 0 or the lake's number (1...)
    lake_list: list[Lake] = field(default_factory=list)
    river: np.ndarray | None = None  # bool, river cells
    main_river_km: float = 0.0
    notes: list[Note] = field(default_factory=list)


def place_water(dem: np.ndarray, routing: np.ndarray | None, count: int, cellsize: float) -> Water:
    """Put ``count`` water cells on the DEM (modified in place under lakes and at their sills).

    ``routing``: a strictly drained surface in the DEM's order (the terrain's raw surface), or
    None: the DEM filled (an external DEM)."""
    if routing is None:
        routing = hydrology.priority_flood(dem.astype(np.float32), True, np.empty((0, 0), np.bool_))
        routing = routing.astype(np.float32)
    flow = hydrology.Flow(routing, cellsize)
    cells = dem.size
    lakes = np.zeros(dem.shape, np.int32)
    water = Water(np.zeros(dem.shape, bool), lakes, river=np.zeros(dem.shape, bool))
    if count <= 0:
        _drain(dem, flow, lakes)
        return water
    river_cells = min(count, int(RIVER_MAX_SHARE * cells))
    lake_cells = count - river_cells
    if lake_cells:
        placed = _lakes(dem, routing, flow, lake_cells, water, cellsize)
        river_cells += lake_cells - placed  # what no valley could hold goes to the rivers
    # the river starts where the stream drains a good part of the largest basin (a trunk, not
    # every rill), lower down when that does not hold the river's share
    area = flow.area.reshape(dem.shape)
    head = max(CHANNEL_KM2 * 1e6, float(area.max()) * HEAD_FRACTION)
    while True:
        key = river_keys(area, flow.receivers, head, MAX_HALF_WIDTH)
        key[water.mask] = -1.0  # lakes are taken
        if np.count_nonzero(key > 0) >= river_cells or head <= CHANNEL_KM2 * 1e6:
            break
        head = max(head / 2.0, CHANNEL_KM2 * 1e6)
    river = np.zeros(dem.size, bool)
    river[first_by_key(key.ravel(), river_cells)] = True
    river = whole_rivers(river.reshape(dem.shape), key, water.mask, min_patch_cells(cellsize))
    water.river = river
    water.mask |= river
    water.main_river_km = main_river_length(flow, river, cellsize)
    _drain(dem, flow, lakes)
    return water


def first_by_key(key: np.ndarray, count: int) -> np.ndarray:
    """The ``count`` cells of highest ``key``, ties to the lower index: the set a stable sort of
    -key puts first, found by a partition (not a sort of the grid)."""
    if count >= key.size:
        return np.arange(key.size)
    if count <= 0:
        return np.empty(0, np.int64)
    neg = -key
    cut = np.partition(neg, count - 1)[count - 1]
    above = np.flatnonzero(neg < cut)
    return np.concatenate((above, np.flatnonzero(neg == cut)[:count - above.size]))


def min_patch_cells(cellsize: float) -> int:
    """Water's minimum mapping unit in cells (engine.spec: min_patch_ha, 1 ha by default)."""
    from .spec import DEFAULT_INTERVALS
    return max(2, int(np.ceil(DEFAULT_INTERVALS["water_bodies"]["min_patch_ha"] * 1e4 / cellsize ** 2
                              - 1e-9)))


def whole_rivers(river: np.ndarray, key: np.ndarray, lakes: np.ndarray, min_cells: int) -> np.ndarray:
    """River pieces smaller than ``min_cells`` (a stretch cut off by the grid's edge, a rill
    of its own) give their cells to the larger ones: the next cells by key that touch them,
    else their lowest-keyed banks; the count stays."""
    from scipy.ndimage import binary_dilation, label
    eight = np.ones((3, 3), bool)
    for _ in range(8):
        labels, n = label(river | lakes, eight)
        sizes = np.bincount(labels.ravel())
        small = (sizes < min_cells) & (np.arange(sizes.size) > 0)
        if n <= 1 or not small[1:].any() or small[1:].all():
            return river
        cut = small[labels] & river
        river = river & ~cut
        owe = int(cut.sum())
        touch = binary_dilation(river | lakes, eight) & ~river & ~lakes & ~cut
        cells = np.flatnonzero(touch.ravel())
        cells = cells[np.argsort(-key.ravel()[cells], kind="stable")][:owe]
        river.ravel()[cells] = True
        if cells.size < owe:  # nothing touches: the pieces stay
            river.ravel()[np.flatnonzero(cut.ravel())[:owe - cells.size]] = True
    return river


@njit(cache=True)
def river_keys(area, rec, min_area, max_half):
    """Key of every cell: max over channel cells (area >= min_area) at Chebyshev-ring
    distance d <= max_half of area / (2 d + 1)² (round discs: d by Euclid, rounded)."""
    rows, cols = area.shape
    key = np.zeros((rows, cols))
    for r in range(rows):
        for c in range(cols):
            a = area[r, c]
            if a < min_area:
                continue
            if a > key[r, c]:
                key[r, c] = a
            for dr in range(-max_half, max_half + 1):
                rr = r + dr
                if rr < 0 or rr >= rows:
                    continue
                for dc in range(-max_half, max_half + 1):
                    cc = c + dc
                    if cc < 0 or cc >= cols or (dr == 0 and dc == 0):
                        continue
                    d = int(np.sqrt(dr * dr + dc * dc) + 0.5)
                    if d > max_half:
                        continue
                    k = a / ((2 * d + 1) * (2 * d + 1))
                    if k > key[rr, cc]:
                        key[rr, cc] = k
    return key


def main_river_length(flow: hydrology.Flow, river: np.ndarray, cellsize: float) -> float:
    """Length (km) of the longest flow path through river cells: from the river's top to
    where it leaves the grid or enters a lake, along the D8 receivers."""
    return float(_longest_path(flow.receivers, flow.order, flow.distance, river.ravel())) / 1000.0


@njit(cache=True)
def _longest_path(rec, order, dist, river):
    length = np.zeros(rec.size)
    best = 0.0
    for k in range(order.size):  # receivers first: a cell's length is its receiver's plus a step
        i = order[k]
        if not river[i]:
            continue
        r = rec[i]
        length[i] = (length[r] if r != i and river[r] else 0.0) + dist[i]
        if length[i] > best:
            best = length[i]
    return best


def _lakes(dem, routing, flow, count, water, cellsize) -> int:
    """Fill valleys with ``count`` cells of lake, one dam site after another, lowest sites first
    (water first, lowest ground); returns the cells placed (fewer when no site holds more)."""
    rows, cols = dem.shape
    area_cells = (flow.area / cellsize**2).reshape(dem.shape)
    r, c = np.mgrid[0:rows, 0:cols]
    margin = max(EDGE_MARGIN, rows // 16)
    inner = (r >= margin) & (c >= margin) & (r < rows - margin) & (c < cols - margin)
    left = count
    below_lake = np.zeros(dem.shape, bool)
    tried = 0
    while left >= min_patch_cells(cellsize) and tried < MAX_SITES:  # a smaller rest goes to the rivers
        free = inner & (water.lakes == 0) & ~_near(water.lakes > 0, 2) & ~below_lake
        if not free.any():
            break
        need = min(left, max(1, int(area_cells[free].max() / LAKE_CATCHMENT)))
        smallest = max(min(need, LAKE_MIN_CELLS), min_patch_cells(cellsize))
        sites = np.flatnonzero((free & (area_cells >= need * LAKE_CATCHMENT)).ravel())
        sites = sites[np.argsort(routing.ravel()[sites], kind="stable")]
        placed = False
        for site in sites[: MAX_SITES - tried]:
            tried += 1
            taken, level, state = _fill_lake(
                dem, routing, flow.receivers, flow.order, int(site), need, water.lakes, DAM_RADIUS, EDGE_GAP
            )
            # lower than the valley holds it: dig at most MAX_DIG, the higher cells stay land
            z = dem.ravel()[taken]
            taken = taken[: int(np.searchsorted(np.maximum.accumulate(z), level + MAX_DIG, side="right"))]
            if taken.size >= smallest:
                taken = _without_islets(taken, dem.shape)
                number = len(water.lake_list) + 1
                top = float(dem.ravel()[taken].max())
                _apply_lake(dem, water.lakes, taken, level, state, int(site), number, DAM_RADIUS, EDGE_GAP)
                if top - level > 0.5:
                    _taper_shore(dem, water.lakes == number, water.lakes > 0, level)
                water.lake_list.append(
                    Lake(float(level), int(taken.size), int(site) // cols, int(site) % cols)
                )
                left -= taken.size
                placed = True
                break
        if not placed:
            break
        # a site downstream of a lake would flood around its dam: none there
        below_lake = _accumulate(flow.receivers, flow.order, (water.lakes > 0).ravel()).reshape(dem.shape) > 0
    water.mask |= water.lakes > 0
    return count - left


@njit(cache=True)
def _accumulate(rec, order, weight):
    """Sum of ``weight`` over each cell's catchment (itself included)."""
    acc = weight.astype(np.float64)
    for k in range(order.size - 1, -1, -1):
        i = order[k]
        r = rec[i]
        if r != i:
            acc[r] += acc[i]
    return acc


def _near(mask: np.ndarray, d: int) -> np.ndarray:
    from scipy.ndimage import binary_dilation

    return binary_dilation(mask, iterations=d)


@njit(cache=True)
def _fill_lake(dem, routing, rec, order, site, count, lakes, dam_radius, edge_gap):
    """Grow a lake from ``site`` up its catchment, the lowest cells first (water rising behind
    a dam at the site), to ``count`` cells. Its level is the highest of them, or lower where
    the ground around it outside the catchment is lower (a saddle it spills over: the lake is
    dug down to that level); the valley just below the site, within ``dam_radius``, is the dam
    and does not count. Returns (cells, level, state: 1 above the site, 2 below it)."""
    rows, cols = dem.shape
    n = rows * cols
    zf = dem.ravel()
    uf = routing.ravel()
    lk = lakes.ravel()
    state = np.zeros(n, np.int8)
    j = rec[site]
    while j != site and state[j] == 0:  # the river below the site, to where it leaves the grid
        state[j] = 2
        if rec[j] == j:
            break
        j = rec[j]
    state[site] = 1
    for k in range(order.size):  # receivers first: a cell is where its receiver is
        i = order[k]
        if state[i] == 0:
            state[i] = 3 if rec[i] == i else state[rec[i]]
    sr = site // cols
    sc = site - sr * cols
    hv = np.empty(n, np.float64)
    hi = np.empty(n, np.int32)
    size = hydrology.heap_push(hv, hi, 0, uf[site], site)
    seen = np.zeros(n, np.bool_)
    seen[site] = True
    taken = np.empty(count, np.int32)
    inlake = np.zeros(n, np.bool_)
    got = 0
    level = -np.inf
    while size > 0 and got < count:
        i = hi[0]
        size = hydrology.heap_pop(hv, hi, size)
        r = i // cols
        c = i - r * cols
        taken[got] = i
        inlake[i] = True
        got += 1
        if zf[i] > level:
            level = zf[i]
        for k in range(8):
            rr = r + hydrology._DR[k]
            cc = c + hydrology._DC[k]
            if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                continue
            j = rr * cols + cc
            if rr < edge_gap or cc < edge_gap or rr >= rows - edge_gap or cc >= cols - edge_gap:
                continue  # the lake keeps off the grid's edge
            if not seen[j] and state[j] == 1 and lk[j] == 0:
                seen[j] = True
                size = hydrology.heap_push(hv, hi, size, uf[j], j)
    # the spill level: the lowest ground around it outside the catchment, the dam aside
    for m in range(got):
        i = taken[m]
        r = i // cols
        c = i - r * cols
        for k in range(8):
            rr = r + hydrology._DR[k]
            cc = c + hydrology._DC[k]
            if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                continue
            j = rr * cols + cc
            if inlake[j] or state[j] == 1:
                continue
            if state[j] == 2 and max(abs(rr - sr), abs(cc - sc)) <= dam_radius:
                continue
            if rr < edge_gap or cc < edge_gap or rr >= rows - edge_gap or cc >= cols - edge_gap:
                continue  # the shore between lake and edge: raised with the dam
            if zf[j] < level:
                level = zf[j]
    return taken[:got], level, state


@njit(cache=True)
def _apply_lake(dem, lakes, taken, level, state, site, number, dam_radius, edge_gap):
    """Set the DEM under the lake to its level and raise the dam (the valley just below the
    site, and the shore between lake and edge, where lower than the lake) to it."""
    rows, cols = dem.shape
    zf = dem.ravel()
    lk = lakes.ravel()
    lv = np.float32(level)
    sr = site // cols
    sc = site - sr * cols
    for m in range(taken.size):
        i = taken[m]
        lk[i] = number
        zf[i] = lv
    for m in range(taken.size):
        i = taken[m]
        r = i // cols
        c = i - r * cols
        for k in range(8):
            rr = r + hydrology._DR[k]
            cc = c + hydrology._DC[k]
            if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                continue
            j = rr * cols + cc
            dam = state[j] == 2 and max(abs(rr - sr), abs(cc - sc)) <= dam_radius
            shore = rr < edge_gap or cc < edge_gap or rr >= rows - edge_gap or cc >= cols - edge_gap
            if lk[j] == 0 and zf[j] < lv and (dam or shore):
                zf[j] = lv


def _without_islets(taken: np.ndarray, shape) -> np.ndarray:
    """Islets of ISLET_CELLS or fewer inside a lake (the texture's bumps on a flat valley
    floor) go under water; as many of the lake's highest cells (the last taken) give way."""
    from scipy.ndimage import binary_fill_holes, label

    rows, cols = shape
    lake = np.zeros(rows * cols, bool)
    lake[taken] = True
    lake = lake.reshape(shape)
    rr, cc = np.divmod(taken, cols)
    r0, r1, c0, c1 = rr.min(), rr.max() + 1, cc.min(), cc.max() + 1
    box = lake[r0:r1, c0:c1]
    holes = binary_fill_holes(box) & ~box
    labels, k = label(holes)
    if k == 0:
        return taken
    sizes = np.bincount(labels.ravel())
    small = (sizes <= ISLET_CELLS) & (np.arange(sizes.size) > 0)
    hr, hc = np.nonzero(small[labels])
    add = (hr + r0) * cols + (hc + c0)
    if add.size == 0 or add.size >= taken.size:
        return taken
    return np.concatenate([taken[: taken.size - add.size], add]).astype(taken.dtype)


def _taper_shore(dem: np.ndarray, lake: np.ndarray, any_lake: np.ndarray, level: float) -> None:
    """Where a lake was dug below its ground (its spill level lower than its highest cell),
    the ground around it falls to the lake over SHORE_CELLS instead of ending in a step."""
    from scipy.ndimage import distance_transform_edt

    rows, cols = lake.shape
    rr, cc = np.nonzero(lake)
    pad = SHORE_CELLS + 1
    r0, r1 = max(rr.min() - pad, 0), min(rr.max() + pad + 1, rows)
    c0, c1 = max(cc.min() - pad, 0), min(cc.max() + pad + 1, cols)
    box = dem[r0:r1, c0:c1]
    d = distance_transform_edt(~lake[r0:r1, c0:c1])
    near = (d > 0) & (d <= SHORE_CELLS) & (box > level) & ~any_lake[r0:r1, c0:c1]
    f = (d[near] / (SHORE_CELLS + 1)).astype(np.float32)
    box[near] = np.float32(level) + (box[near] - np.float32(level)) * f


def _drain(dem: np.ndarray, flow: hydrology.Flow, lakes: np.ndarray) -> None:
    """Every cell but lake cells ends above the cell it drains to (the next float32 up):
    ties the remap's rounding made, and the ground behind a sill, drain again."""
    _drain_along_except(dem, flow.receivers, flow.order, lakes.ravel() > 0)


@njit(cache=True)
def _drain_along_except(z, rec, order, skip):
    zf = z.ravel()
    for k in range(order.size):
        i = order[k]
        r = rec[i]
        if r == i or skip[i]:
            continue
        floor = np.nextafter(zf[r], np.float32(np.inf))
        if zf[i] < floor:
            zf[i] = floor
