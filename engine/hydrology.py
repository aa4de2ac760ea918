"""Flow on a DEM: D8 receivers, the receiver order, drainage area, depression filling, and the
FastScape erosion step that carves valleys (Braun & Willett 2013).

Conventions: grids are C-ordered 2D arrays, cells are flat indices. D8: each cell drains to
the neighbour of steepest descent (drop / distance, diagonals at sqrt 2); a cell without a
lower neighbour is its own receiver: on the grid's edge an outlet (water leaves the window
there), inside a pit. The receiver order (``order``) lists outlets and pits first, then every
cell after its receiver (breadth first over the donor lists): O(n), and drainage area is one
pass over it backwards.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], np.int64)
_DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], np.int64)
_DIAG = np.array([1, 0, 1, 0, 0, 1, 0, 1], np.bool_)
SQRT2 = np.sqrt(2.0)


@njit(cache=True)
def d8_receivers(z, cellsize, rec, dist, rho):
    """Steepest-descent receiver of every cell (flat index, into ``rec``) and the distance to
    it (m, into ``dist``; 0 for an outlet or pit).

    ``rho`` (uniform [0, 1) per cell, or empty): Rho8 (Fairfield & Leymarie 1991), the drop
    to a diagonal neighbour is divided by 2 - rho instead of sqrt 2, so that flow paths on
    smooth slopes do not run in straight lines along the eight directions (their mean
    direction is the slope's); the distance kept is the true one."""
    rows, cols = z.shape
    zf = z.ravel()
    inv_d = 1.0 / SQRT2
    use_rho = rho.size == zf.size
    for r in range(rows):
        for c in range(cols):
            i = r * cols + c
            zi = zf[i]
            if use_rho:
                inv_d = 1.0 / (2.0 - rho[i])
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
def receiver_order(rec, order):
    """Fill ``order`` with every cell after its receiver (roots first); returns the number of
    roots (outlets and pits). Donor lists in CSR form, then breadth first from the roots."""
    n = rec.size
    count = np.zeros(n + 1, np.int32)
    for i in range(n):
        if rec[i] != i:
            count[rec[i] + 1] += 1
    for i in range(n):
        count[i + 1] += count[i]
    donors = np.empty(max(count[n], 1), np.int32)
    fill = count[:n].copy()
    for i in range(n):
        r = rec[i]
        if r != i:
            donors[fill[r]] = i
            fill[r] += 1
    head = 0
    for i in range(n):
        if rec[i] == i:
            order[head] = i
            head += 1
    roots = head
    k = 0
    while k < head:
        i = order[k]
        for j in range(count[i], count[i + 1]):
            order[head] = donors[j]
            head += 1
        k += 1
    return roots


@njit(cache=True)
def drainage_area(rec, order, cell_area):
    """Area (m²) draining through each cell, itself included."""
    area = np.full(rec.size, cell_area)
    for k in range(order.size - 1, -1, -1):
        i = order[k]
        r = rec[i]
        if r != i:
            area[r] += area[i]
    return area


NO_RHO = np.empty(0, np.float32)


class Flow:
    """D8 flow of a DEM: receivers, distances, the receiver order and drainage area (m²)."""

    def __init__(self, dem: np.ndarray, cellsize: float, rho: np.ndarray | None = None):
        self.shape = dem.shape
        n = dem.size
        self.receivers = np.empty(n, np.int32)
        self.distance = np.empty(n, np.float32)
        d8_receivers(dem, float(cellsize), self.receivers, self.distance, NO_RHO if rho is None else rho)
        self.order = np.empty(n, np.int32)
        self.roots = receiver_order(self.receivers, self.order)
        self.area = drainage_area(self.receivers, self.order, float(cellsize) ** 2)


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
def diffuse(z, kappa, out, edges):
    """One explicit step of linear diffusion (9-point Laplacian, isotropic to second order:
    no preference for axes or diagonals), ``kappa`` = D dt / dx² <= 0.15. ``edges``: the
    border is smoothed too (mirrored neighbours), else it keeps its values (base levels)."""
    rows, cols = z.shape
    a = 4.0 / 6.0
    b = 1.0 / 6.0
    for r in range(rows):
        r0 = r - 1 if r > 0 else 1
        r1 = r + 1 if r < rows - 1 else rows - 2
        border = r == 0 or r == rows - 1
        for c in range(cols):
            if not edges and (border or c == 0 or c == cols - 1):
                out[r, c] = z[r, c]
                continue
            c0 = c - 1 if c > 0 else 1
            c1 = c + 1 if c < cols - 1 else cols - 2
            lap = (
                a * (z[r0, c] + z[r1, c] + z[r, c0] + z[r, c1])
                + b * (z[r0, c0] + z[r0, c1] + z[r1, c0] + z[r1, c1])
                - (4.0 * a + 4.0 * b) * z[r, c]
            )
            out[r, c] = z[r, c] + kappa * lap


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
            up = np.nextafter(level, np.float32(np.inf))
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
                if zf[j] <= level:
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
    cells are base levels. Returns the last flow (every cell above its receiver)."""
    fill_drained(z)
    kappa_total = diffusion / cellsize**2
    passes = max(1, int(np.ceil(kappa_total / MAX_KAPPA)))
    tmp = np.empty_like(z)
    flow = None
    for _ in range(steps):
        flow = Flow(z, cellsize, rng.random(z.size, dtype=np.float32))
        stream_power_step(z, flow.receivers, flow.distance, flow.order, flow.area, k_dt, m)
        for _ in range(passes):
            diffuse(z, kappa_total / passes, tmp, False)
            z[:] = tmp
        drain_along(z, flow.receivers, flow.order)
    return flow


MAX_KAPPA = 0.15  # D dt / dx² per explicit diffusion pass (stable below 0.375 for this stencil)
