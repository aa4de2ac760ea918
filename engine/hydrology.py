"""Flow on a DEM: D8 receivers, the receiver order, drainage area, depression filling, and the
FastScape erosion step that carves valleys (Braun & Willett 2013).

Conventions: grids are C-ordered 2D arrays, cells are flat indices. D8: each cell drains to
the neighbour of steepest descent (drop / distance, diagonals at sqrt 2); a cell without a
lower neighbour is its own receiver: on the grid's edge an outlet (water leaves the window
there), inside a pit. The receiver order (``order``) lists outlets and pits first, then every
cell after its receiver (breadth first, each cell's donors in index order): O(n), and
drainage area is one pass over it backwards. erode works in another receiver order
(route_downstream's): any order with every cell after its receiver gives the same stream
power, drain_along and drainage area bit for bit, and that one is cheaper.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], np.int64)
_DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], np.int64)
_DIAG = np.array([1, 0, 1, 0, 0, 1, 0, 1], np.bool_)
NO_DONORS = np.empty(0, np.int32)
SQRT2 = np.sqrt(2.0)


@njit(cache=True)
def _offsets(cols):
    """Flat offsets of the 8 neighbours in the order of _DR, _DC (ascending index)."""
    off = np.empty(8, np.int64)
    for k in range(8):
        off[k] = _DR[k] * cols + _DC[k]
    return off


@njit(cache=True)
def _inner(i, rows, cols):
    """(row, col, whether all 8 neighbours lie in the grid) of flat index ``i``. The row by a
    float multiply, not an integer division: exact while i / cols is far (0.5 / cols) from
    rounding, i.e. for any grid below 2**40 cells."""
    r = int((i + 0.5) * (1.0 / cols))
    c = i - r * cols
    return r, c, r > 0 and c > 0 and r < rows - 1 and c < cols - 1


@njit(cache=True)
def _neighbour(i, k, r, c, inner, off, rows, cols):
    """Flat index of neighbour ``k`` (_DR/_DC order) of cell ``i`` at (r, c), or -1 outside the
    grid: ``i + off[k]`` for an inner cell (no bounds checks), checked at the border."""
    if inner:
        return i + off[k]
    rr = r + _DR[k]
    cc = c + _DC[k]
    if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
        return -1
    return rr * cols + cc


@njit(cache=True)
def d8_receivers(z, cellsize, rec, dist, rho, order, donors=NO_DONORS):
    """Steepest-descent receiver of every cell (flat index, into ``rec``) and the distance to
    it (m, into ``dist``; 0 for an outlet or pit); the roots (cells that are their own
    receiver) in index order at the head of ``order``, their number returned.

    ``rho`` (uniform [0, 1) per cell, or empty): Rho8 (Fairfield & Leymarie 1991), the drop
    to a diagonal neighbour is divided by 2 - rho instead of sqrt 2, so that flow paths on
    smooth slopes do not run in straight lines along the eight directions (their mean
    direction is the slope's); the distance kept is the true one. Row by row: the inner
    cells without branches (SIMD), the two border cells with bounds checks. ``donors`` (int32
    zeros, or empty): each cell's number of donors added to it."""
    rows, cols = z.shape
    zf = z.ravel()
    count = donors.size == zf.size
    use_rho = rho.size == zf.size
    inv = np.full(cols, 1.0 / SQRT2)
    roots = 0
    for r in range(rows):
        base = r * cols
        if use_rho:
            for c in range(cols):
                inv[c] = 1.0 / (2.0 - rho[base + c])
        inner = r > 0 and r < rows - 1
        if inner:
            _inner_receivers(
                z[r - 1], z[r], z[r + 1], inv, float(cellsize),
                rec[base : base + cols], dist[base : base + cols], base,
            )
        for c in range(cols):
            if inner and c > 0 and c < cols - 1:
                continue
            _edge_receiver(zf, r, c, rows, cols, inv[c], cellsize, rec, dist)
        for i in range(base, base + cols):
            if rec[i] == i:
                order[roots] = i
                roots += 1
            elif count:
                donors[rec[i]] += 1
    return roots


@njit(cache=True)
def _inner_receivers(up, mid, dn, inv, cellsize, rec, dist, base):
    """Receivers of one row's inner cells (``mid``; ``up``, ``dn``: the rows above and below;
    ``rec``, ``dist``: the row's slices): the first steepest of the 8 neighbours in _DR/_DC
    order, by selects only on row slices (so that the loop vectorises)."""
    cols = mid.size
    cd = cellsize * SQRT2
    for c in range(1, cols - 1):
        zi = mid[c]
        inv_d = inv[c]
        drop = 0.0
        off = 0
        dd = 0.0
        d = np.float64(zi - up[c - 1]) * inv_d
        g = d > drop
        off = -cols - 1 if g else off
        dd = cd if g else dd
        drop = d if g else drop
        d = np.float64(zi - up[c])
        g = d > drop
        off = -cols if g else off
        dd = cellsize if g else dd
        drop = d if g else drop
        d = np.float64(zi - up[c + 1]) * inv_d
        g = d > drop
        off = -cols + 1 if g else off
        dd = cd if g else dd
        drop = d if g else drop
        d = np.float64(zi - mid[c - 1])
        g = d > drop
        off = -1 if g else off
        dd = cellsize if g else dd
        drop = d if g else drop
        d = np.float64(zi - mid[c + 1])
        g = d > drop
        off = 1 if g else off
        dd = cellsize if g else dd
        drop = d if g else drop
        d = np.float64(zi - dn[c - 1]) * inv_d
        g = d > drop
        off = cols - 1 if g else off
        dd = cd if g else dd
        drop = d if g else drop
        d = np.float64(zi - dn[c])
        g = d > drop
        off = cols if g else off
        dd = cellsize if g else dd
        drop = d if g else drop
        d = np.float64(zi - dn[c + 1]) * inv_d
        g = d > drop
        off = cols + 1 if g else off
        dd = cd if g else dd
        rec[c] = base + c + off
        dist[c] = dd


@njit(cache=True)
def _edge_receiver(zf, r, c, rows, cols, inv_d, cellsize, rec, dist):
    i = r * cols + c
    zi = zf[i]
    best = i
    drop = 0.0
    diag = False
    for k in range(8):
        rr = r + _DR[k]
        cc = c + _DC[k]
        if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
            continue
        j = rr * cols + cc
        d = zi - zf[j]
        if _DIAG[k]:
            d *= inv_d
        if d > drop:
            drop = d
            best = j
            diag = _DIAG[k]
    rec[i] = best
    dist[i] = 0.0 if best == i else (cellsize * SQRT2 if diag else cellsize)


@njit(cache=True)
def receiver_order(rec, order, roots, rows, cols):
    """Complete ``order`` (its first ``roots`` entries: the roots, in index order) with every
    cell after its receiver: breadth first, each cell's donors (the neighbours that drain to
    it, D8 receivers being neighbours) in index order."""
    off = _offsets(cols)
    head = roots
    k = 0
    while k < head:
        i = order[k]
        k += 1
        r, c, inner = _inner(i, rows, cols)
        for q in range(8):
            j = _neighbour(i, q, r, c, inner, off, rows, cols)
            if j >= 0 and rec[j] == i:
                order[head] = j
                head += 1


@njit(cache=True)
def drainage_area(rec, order, area):
    """Area (m²) draining through each cell, itself included, in place (``area`` holds each
    cell's own area)."""
    for k in range(order.size - 1, -1, -1):
        i = order[k]
        r = rec[i]
        if r != i:
            area[r] += area[i]


@njit(cache=True)
def route(z, cellsize, rho, rec, dist, order, area):
    """Receivers, distances, the receiver order and drainage area in one call; the roots."""
    rows, cols = z.shape
    roots = d8_receivers(z, cellsize, rec, dist, rho, order)
    receiver_order(rec, order, roots, rows, cols)
    area[:] = cellsize * cellsize
    drainage_area(rec, order, area)
    return roots


@njit(cache=True)
def route_downstream(z, cellsize, rho, rec, dist, order, area, donors):
    """``route`` with another receiver order, cheaper and kinder to the cache (erode's): Kahn's,
    from each cell without donors (in index order) down its flow path as far as every donor
    of the next cell is done, accumulating the area on the way; ``order`` is that sequence
    backwards (every cell after its receiver). Drainage area is the same (sums of whole
    cells' areas are exact in any order), and so is whatever the receiver tree gives
    cell by cell in receiver order (stream power, drain_along). ``donors``: int32 work array."""
    n = rec.size
    donors[:] = 0
    roots = d8_receivers(z, cellsize, rec, dist, rho, order, donors)
    area[:] = cellsize * cellsize
    t = n - 1
    for i in range(n):
        if donors[i] != 0:
            continue
        j = i
        while True:
            donors[j] = -1
            order[t] = j
            t -= 1
            r = rec[j]
            if r == j:
                break
            area[r] += area[j]
            donors[r] -= 1
            if donors[r] != 0:
                break
            j = r
    return roots


NO_RHO = np.empty(0, np.float32)


class Flow:
    """D8 flow of a DEM: receivers, distances, the receiver order and drainage area (m²)."""

    def __init__(self, dem: np.ndarray, cellsize: float, rho: np.ndarray | None = None):
        self._alloc(dem.shape)
        self.roots = route(
            dem, float(cellsize), NO_RHO if rho is None else rho,
            self.receivers, self.distance, self.order, self.area,
        )

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> Flow:
        """Its arrays, to be filled by ``route`` (erode reuses them step after step)."""
        flow = cls.__new__(cls)
        flow._alloc(shape)
        flow.roots = 0
        return flow

    def _alloc(self, shape):
        n = shape[0] * shape[1]
        self.shape = tuple(shape)
        self.receivers = np.empty(n, np.int32)
        self.distance = np.empty(n, np.float32)
        self.order = np.empty(n, np.int32)
        self.area = np.empty(n, np.float64)


# --- depressions ----------------------------------------------------------------------------


@njit(cache=True)
def heap_push(hv, hi, size, v, i):
    k = size
    while k > 0:
        p = (k - 1) >> 1
        if hv[p] <= v:
            break
        hv[k] = hv[p]
        hi[k] = hi[p]
        k = p
    hv[k] = v
    hi[k] = i
    return size + 1


@njit(cache=True)
def heap_pop(hv, hi, size):
    """Remove the root; returns the new size (the caller read hv[0], hi[0] before)."""
    size -= 1
    v = hv[size]
    i = hi[size]
    k = 0
    while True:
        c = 2 * k + 1
        if c >= size:
            break
        if c + 1 < size and hv[c + 1] < hv[c]:
            c += 1
        if hv[c] >= v:
            break
        hv[k] = hv[c]
        hi[k] = hi[c]
        k = c
    hv[k] = v
    hi[k] = i
    return size


@njit(cache=True)
def priority_flood(z, strict, fixed):
    """Depression filling from the grid's edge (Priority-Flood, Barnes et al. 2014).

    Returns the filled surface (float64): each cell raised to the level at which water from
    it would spill out of the grid. ``strict``: every raised or flat cell ends a little above
    the cell it drains to (the next float32 up), so that D8 finds a downhill path everywhere.
    ``fixed`` (bool, same shape, or empty): cells never raised (lakes at their level)."""
    rows, cols = z.shape
    n = rows * cols
    zf = z.ravel()
    out = zf.astype(np.float64)
    has_fixed = fixed.size == n
    fx = fixed.ravel()
    seen = np.zeros(n, np.bool_)
    hv = np.empty(n, np.float64)
    hi = np.empty(n, np.int32)
    size = 0
    pit = np.empty(n, np.int32)  # cells filled to the current level: plain FIFO, no heap
    for r in range(rows):
        for c in range(cols):
            if r == 0 or c == 0 or r == rows - 1 or c == cols - 1:
                i = r * cols + c
                seen[i] = True
                size = heap_push(hv, hi, size, out[i], i)
    while size > 0:
        i = hi[0]
        size = heap_pop(hv, hi, size)
        ph = 0
        pt = 0
        pit[pt] = i
        pt += 1
        while ph < pt:
            cur = pit[ph]
            ph += 1
            level = out[cur]
            r = cur // cols
            c = cur - r * cols
            for k in range(8):
                rr = r + _DR[k]
                cc = c + _DC[k]
                if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                    continue
                j = rr * cols + cc
                if seen[j]:
                    continue
                seen[j] = True
                floor = level
                if strict and not (has_fixed and fx[j]):
                    floor = np.float64(np.nextafter(np.float32(level), np.float32(np.inf)))
                if out[j] <= floor and not (has_fixed and fx[j]):
                    out[j] = floor
                    pit[pt] = j
                    pt += 1
                else:
                    size = heap_push(hv, hi, size, out[j], j)
    return out.reshape(z.shape)


def depressions(dem: np.ndarray, water: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(mask, depth m) of the cells in closed depressions: where a priority-flood fill from
    the grid's edge raises the ground. Water cells are not counted (a lake at its spill
    level fills its basin; a lake at the bottom of a deeper basin leaves the rest of it)."""
    filled = priority_flood(np.asarray(dem, np.float64), False, np.empty((0, 0), np.bool_))
    depth = filled - dem
    mask = depth > 0
    if water is not None:
        mask &= ~water
    return mask, np.where(mask, depth, 0.0)


# --- erosion --------------------------------------------------------------------------------


@njit(cache=True)
def stream_power_step(z, rec, dist, order, area, k_dt, m):
    """One implicit step of detachment-limited stream power, dz/dt = -K A^m S (n = 1), in
    receiver order: z_i <- (z_i + F z_r) / (1 + F), F = K dt A^m / d. Unconditionally stable
    (Braun & Willett 2013, eq. 24); a cell stays above its receiver, so drainage is kept."""
    zf = z.ravel()
    half = m == 0.5
    for k in range(order.size):
        i = order[k]
        r = rec[i]
        if r == i:
            continue
        f = k_dt * (np.sqrt(area[i]) if half else area[i] ** m) / dist[i]
        zf[i] = (zf[i] + f * zf[r]) / (1.0 + f)


@njit(cache=True)
def drain_along(z, rec, order):
    """Raise every cell to just above its receiver where it is not (the next float32 up):
    pits that smoothing made are filled along the drainage tree they had, in O(n)."""
    zf = z.ravel()
    for k in range(order.size):
        i = order[k]
        r = rec[i]
        if r != i:
            floor = np.nextafter(np.float32(zf[r]), np.float32(np.inf))
            if zf[i] < floor:
                zf[i] = floor


@njit(cache=True)
def _diffused(z, r0, r, r1, c0, c, c1, kappa):
    a = 4.0 / 6.0
    b = 1.0 / 6.0
    lap = (
        a * (z[r0, c] + z[r1, c] + z[r, c0] + z[r, c1])
        + b * (z[r0, c0] + z[r0, c1] + z[r1, c0] + z[r1, c1])
        - (4.0 * a + 4.0 * b) * z[r, c]
    )
    return z[r, c] + kappa * lap


@njit(cache=True)
def diffuse(z, kappa, out, edges):
    """One explicit step of linear diffusion (9-point Laplacian, isotropic to second order:
    no preference for axes or diagonals), ``kappa`` = D dt / dx² <= 0.15. ``edges``: the
    border is smoothed too (mirrored neighbours), else it keeps its values (base levels)."""
    rows, cols = z.shape
    for r in range(rows):
        r0 = r - 1 if r > 0 else 1
        r1 = r + 1 if r < rows - 1 else rows - 2
        if not edges and (r == 0 or r == rows - 1):
            out[r, :] = z[r, :]
            continue
        if edges:
            out[r, 0] = _diffused(z, r0, r, r1, 1, 0, 1, kappa)
            out[r, cols - 1] = _diffused(z, r0, r, r1, cols - 2, cols - 1, cols - 2, kappa)
        else:
            out[r, 0] = z[r, 0]
            out[r, cols - 1] = z[r, cols - 1]
        for c in range(1, cols - 1):
            out[r, c] = _diffused(z, r0, r, r1, c - 1, c, c + 1, kappa)


@njit(cache=True)
def diffuse_passes(z, kappa, passes, tmp, edges):
    """``passes`` steps of ``diffuse`` on ``z`` in place, ``tmp`` (same shape) the other buffer."""
    src, dst = z, tmp
    for _ in range(passes):
        diffuse(src, kappa, dst, edges)
        src, dst = dst, src
    if passes % 2 == 1:
        z[:] = tmp


FILL_BUCKETS = 1 << 16


@njit(cache=True)
def edge_cells(rows, cols):
    out = np.empty(2 * (rows + cols) - 4, np.int64)
    k = 0
    for r in range(rows):
        for c in range(cols):
            if r == 0 or c == 0 or r == rows - 1 or c == cols - 1:
                out[k] = r * cols + c
                k += 1
    return out


@njit(cache=True)
def fill_drained(z):
    """Fill every depression so that every cell drains out of the grid, in place, O(n):
    Priority-Flood with a bucket queue over up to FILL_BUCKETS height steps, not a heap. A
    raised cell ends the next float32 above the cell it spills to, so D8 finds a downhill path
    everywhere. Within a step the order is last in, first out: a cell may end up to one step
    (range / FILL_BUCKETS) higher than an exact fill would put it, never lower."""
    rows, cols = z.shape
    n = rows * cols
    zf = z.ravel()
    lo = zf.min()
    hi = zf.max()
    if hi <= lo:
        return
    nb = min(FILL_BUCKETS, max(256, n // 2))
    inv = (nb - 1) / (hi - lo)
    head = np.full(nb, -1, np.int32)
    nxt = np.empty(n, np.int32)
    seen = np.zeros(n, np.bool_)
    pit = np.empty(n, np.int32)
    off = _offsets(cols)
    starts = edge_cells(rows, cols)
    for k in range(starts.size):
        i = starts[k]
        seen[i] = True
        b = int((zf[i] - lo) * inv)
        nxt[i] = head[b]
        head[b] = i
    b = 0
    while b < nb:
        i = head[b]
        if i < 0:
            b += 1
            continue
        head[b] = nxt[i]
        ph = 0
        pt = 1
        pit[0] = i
        while ph < pt:
            cur = pit[ph]
            ph += 1
            level = zf[cur]
            up = level  # its next float32 up, once a neighbour needs it
            r, c, inner = _inner(cur, rows, cols)
            for k in range(8):
                j = _neighbour(cur, k, r, c, inner, off, rows, cols)
                if j < 0 or seen[j]:
                    continue
                seen[j] = True
                if zf[j] <= level:
                    if up == level:
                        up = np.nextafter(level, np.float32(np.inf))
                    zf[j] = up
                    pit[pt] = j
                    pt += 1
                else:
                    bj = int((zf[j] - lo) * inv)
                    if bj < b:
                        bj = b
                    nxt[j] = head[bj]
                    head[bj] = j


@njit(cache=True)
def breach_drained(z, fill_fraction):
    """Make every cell drain to the grid's edge, in place, mostly by cutting: where the flood
    from the edge (Priority-Flood, bucket queue) enters a depression, the pit cell is raised
    ``fill_fraction`` of the way to the spill level and the path back out is lowered below
    it (a gorge through the sill, not a lake bed filled flat). Each cell ends above the cell
    it drains to."""
    rows, cols = z.shape
    n = rows * cols
    zf = z.ravel()
    lo = zf.min()
    hi = zf.max()
    if hi <= lo:
        return
    inv = (FILL_BUCKETS - 1) / (hi - lo)
    head = np.full(FILL_BUCKETS, -1, np.int32)
    nxt = np.empty(n, np.int32)
    parent = np.full(n, -1, np.int32)
    seen = np.zeros(n, np.bool_)
    off = _offsets(cols)
    for r in range(rows):
        for c in range(cols):
            if r == 0 or c == 0 or r == rows - 1 or c == cols - 1:
                i = r * cols + c
                seen[i] = True
                b = int((zf[i] - lo) * inv)
                nxt[i] = head[b]
                head[b] = i
    b = 0
    while b < FILL_BUCKETS:
        cur = head[b]
        if cur < 0:
            b += 1
            continue
        head[b] = nxt[cur]
        r, c, inner = _inner(cur, rows, cols)
        for k in range(8):
            j = _neighbour(cur, k, r, c, inner, off, rows, cols)
            if j < 0 or seen[j]:
                continue
            seen[j] = True
            parent[j] = cur
            if zf[j] <= zf[cur]:
                zf[j] = zf[j] + fill_fraction * (zf[cur] - zf[j])
                below = np.nextafter(zf[j], np.float32(-np.inf))
                p = cur
                while p >= 0 and zf[p] > below:
                    zf[p] = below
                    below = np.nextafter(below, np.float32(-np.inf))
                    p = parent[p]
            bj = int((zf[j] - lo) * inv)
            if bj < b:
                bj = b
            if bj >= FILL_BUCKETS:
                bj = FILL_BUCKETS - 1
            nxt[j] = head[bj]
            head[bj] = j


def erode(
    z: np.ndarray,
    cellsize: float,
    steps: int,
    k_dt: float,
    m: float,
    diffusion: float,
    rng: np.random.Generator,
) -> Flow:
    """FastScape on ``z`` (float32, in place): fill to drained, then ``steps`` times: Rho8
    receivers, drainage area, an implicit stream-power step, hillslope diffusion
    (``diffusion`` = D dt, m²) and the pits smoothing made filled along the receivers. Edge
    cells are base levels. Returns the last flow (every cell above its receiver; its order is
    route_downstream's, not Flow's breadth-first one)."""
    fill_drained(z)
    kappa_total = diffusion / cellsize**2
    passes = max(1, int(np.ceil(kappa_total / MAX_KAPPA)))
    flow = Flow.empty(z.shape)
    tmp = np.empty_like(z)
    donors = np.empty(z.size, np.int32)
    for _ in range(steps):
        flow.roots = _erode_step(
            z, float(cellsize), rng.random(z.size, dtype=np.float32), k_dt, m, kappa_total / passes, passes,
            flow.receivers, flow.distance, flow.order, flow.area, tmp, donors,
        )
    return flow


@njit(cache=True)
def _erode_step(z, cellsize, rho, k_dt, m, kappa, passes, rec, dist, order, area, tmp, donors):
    """One FastScape step in one call (no arrays allocated): route, stream power, diffusion,
    drain along the receivers."""
    roots = route_downstream(z, cellsize, rho, rec, dist, order, area, donors)
    stream_power_step(z, rec, dist, order, area, k_dt, m)
    diffuse_passes(z, kappa, passes, tmp, False)
    drain_along(z, rec, order)
    return roots


MAX_KAPPA = 0.15  # D dt / dx² per explicit diffusion pass (stable below 0.375 for this stencil)
