"""Roads: the developing centres joined by least-cost paths over low slopes, and the towns
linked to the edge of the tile, laid inside the artificial share.

The network is the minimum spanning tree of the centres under a travel cost that rises steeply
with slope (nearly forbidding > 25 deg), avoids water (a crossing is a bridge: it stays water)
and ground above the tree line (where it must cross such ground, a tunnel: no road cell), and
is cheap through towns. One multi-source Dijkstra from all
centres gives each cell its nearest centre; adjacent cells of two centres' regions give the
candidate links (Mehlhorn's construction: their MST is the MST of the centres' least-cost
distances), so the whole network costs one search. Large grids are searched on every
``step``-th cell (at most 257 per side), the paths drawn between those cells.

``lay_roads`` puts the network into a land-use map with every share exact to the cell: each
road cell taken from a land use X is paid back by a town-edge cell touching X.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .hydrology import heap_pop, heap_push
from .notes import Note

#: Cost of a cell: 1 + (slope / SLOPE_SCALE) ** 3; beyond MAX_SLOPE the STEEP penalty.
SLOPE_SCALE = 5.0
MAX_SLOPE = 25.0
STEEP = 2000.0
#: A cell of water (a bridge), above the tree line, and the factor inside a town.
WATER = 80.0
ALPINE = 300.0
TOWN = 0.5
#: The network takes at most this share of the artificial cells (tiny shares: the most
#: important links, shortest first).
MAX_SHARE = 0.3
#: Largest searched grid per side; larger grids are searched on every step-th cell.
SEARCH_SIDE = 129
#: Links to the edge of the tile, on opposite sides; one is left out where more than this
#: share of it would be tunnel.
EXITS = 2
EXIT_TUNNEL = 0.1

_DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], np.int64)
_DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], np.int64)


@dataclass
class Roads:
    """The network on a grid: ``mask`` its road cells, ``path`` every cell it crosses: bridges
    over water and tunnels under ground steeper than MAX_SLOPE or above the tree line too,
    ``order`` the road cells' flat indices, most important link first (what a shrinking
    artificial share keeps longest)."""
    mask: np.ndarray
    path: np.ndarray
    order: np.ndarray
    anchors: np.ndarray          # (k, 2) the cells the network joins: each centre's town
    links: int = 0
    dropped: int = 0
    notes: list[Note] = field(default_factory=list)


@njit(cache=True)
def cell_cost(slope, water, dem, tree_line, town, step):
    """Travel cost of every step-th cell (1 on flat open ground): the mean over the step x
    step block around it of 1 + (slope / SLOPE_SCALE) ** 3, plus STEEP beyond MAX_SLOPE, WATER
    on water, ALPINE above the tree line; times TOWN in a town."""
    rows, cols = slope.shape
    cr, cc = (rows - 1) // step + 1, (cols - 1) // step + 1
    h = step // 2
    out = np.zeros((cr, cc))
    for i in range(cr):
        for j in range(cc):
            total = 0.0
            for r in range(i * step - h, i * step - h + step):
                rr = min(max(r, 0), rows - 1)
                for c in range(j * step - h, j * step - h + step):
                    k = min(max(c, 0), cols - 1)
                    s = min(slope[rr, k], 60.0) / SLOPE_SCALE
                    x = 1.0 + s * s * s
                    if slope[rr, k] > MAX_SLOPE:
                        x += STEEP
                    if water[rr, k]:
                        x += WATER
                    if dem[rr, k] > tree_line:
                        x += ALPINE
                    if town[rr, k]:
                        x *= TOWN
                    total += x
            out[i, j] = total / (step * step)
    return out


def road_network(dem: np.ndarray, slope: np.ndarray, centres: np.ndarray, water: np.ndarray,
                 town: np.ndarray, tree_line: float, artificial_cells: int) -> Roads:
    """The road network joining ``centres`` (k, 2) and, where there are towns, leaving the tile;
    within MAX_SHARE of ``artificial_cells``."""
    rows, cols = dem.shape
    if artificial_cells <= 0 or len(centres) == 0:
        return Roads(np.zeros(dem.shape, bool), np.zeros(dem.shape, bool), np.zeros(0, np.int64),
                     np.zeros((0, 2), np.int32))
    centres = anchor_cells(centres, town, water)
    step = max(1, -(-(max(rows, cols) - 1) // (SEARCH_SIDE - 1)))
    coarse = cell_cost(slope, water, dem, float(tree_line), town, step)
    crows, ccols = coarse.shape
    nodes = np.unique(np.minimum(np.round(centres / step).astype(np.int64), [crows - 1, ccols - 1])
                      @ np.array([ccols, 1]))
    dist, label, pred = _dijkstra(coarse, nodes)
    links = _candidate_links(dist, label, coarse, len(nodes))
    links.sort(order=["w", "a", "b"])
    exits = _exits(dist, label)

    cap = int(MAX_SHARE * artificial_cells)
    path = np.zeros(dem.shape, bool)
    mask = np.zeros(dem.shape, bool)
    order: list[np.ndarray] = []
    laid = [0]
    parent = list(range(len(nodes)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    forbidden = (slope > MAX_SLOPE) | (dem > tree_line)
    off_road = (water | forbidden).ravel()   # bridges and tunnels: the path, not road cells

    def add(cells: np.ndarray) -> bool:
        new = cells[~mask.ravel()[cells] & ~off_road[cells]]
        new = np.unique(new)
        if laid[0] + new.size > cap:
            return False
        path.ravel()[cells] = True
        mask.ravel()[new] = True
        laid[0] += new.size
        order.append(new)
        return True

    wanted = kept = dropped = 0
    for a, b, u, v, _ in links:
        if find(a) == find(b):
            continue
        wanted += 1
        route = np.concatenate([_trace(pred, u)[::-1], _trace(pred, v)])
        if add(_draw(route, ccols, step, rows, cols, centres)):
            parent[find(a)] = find(b)
            kept += 1
        else:
            dropped += 1
    notes: list[Note] = []
    for u in exits:
        cells = _draw(_trace(pred, u)[::-1], ccols, step, rows, cols, centres, to_edge=True)
        if forbidden.ravel()[cells].mean() > EXIT_TUNNEL:  # not worth a long tunnel
            notes.append(Note("note", "roads: a link to the edge of the tile left out: it would cross "
                                      f"ground steeper than {MAX_SLOPE:g} deg or above the tree line"))
            continue
        wanted += 1
        if add(cells):
            kept += 1
        else:
            dropped += 1
    if dropped:
        notes.append(Note("note", f"roads: {dropped} of {wanted} links left out, to keep the network "
                                  f"within {MAX_SHARE:.0%} of the artificial surfaces ({cap} cells); "
                                  "the shortest kept"))
    order_cells = np.concatenate(order) if order else np.zeros(0, np.int64)
    return Roads(mask, path, order_cells, centres, kept, dropped, notes)


#: How far (cells) a centre looks for its town, or for land.
ANCHOR_REACH = 25


def anchor_cells(centres: np.ndarray, town: np.ndarray, water: np.ndarray) -> np.ndarray:
    """Each centre's road end: the nearest town cell within ANCHOR_REACH (a centre is where a
    town grew from, not always in it: it may lie in a lake), else the nearest land cell."""
    rows, cols = town.shape
    out = np.array(centres, np.int32).reshape(-1, 2).copy()
    for i, (r, c) in enumerate(out):
        r0, r1 = max(r - ANCHOR_REACH, 0), min(r + ANCHOR_REACH + 1, rows)
        c0, c1 = max(c - ANCHOR_REACH, 0), min(c + ANCHOR_REACH + 1, cols)
        for want in (town[r0:r1, c0:c1], ~water[r0:r1, c0:c1]):
            rr, cc = np.nonzero(want)
            if rr.size:
                j = np.argmin((rr + r0 - r) ** 2 + (cc + c0 - c) ** 2)
                out[i] = rr[j] + r0, cc[j] + c0
                break
    return out


@njit(cache=True)
def _dijkstra(cost, sources):
    """Least-cost distance from the nearest source, that source's index and the predecessor
    (flat index, -1 at a source) of every cell; 8 neighbours, an edge costs its length times
    the mean of its two cells' costs. A binary heap with lazy deletion, on a grid framed by
    cells that are never entered (no bounds checks)."""
    rows, cols = cost.shape
    w = cols + 2
    n = (rows + 2) * w
    c2 = np.full(n, np.inf)
    for r in range(rows):
        for c in range(cols):
            c2[(r + 1) * w + c + 1] = 0.5 * cost[r, c]
    dist = np.full(n, np.inf)
    label = np.full(n, -1, np.int32)
    pred = np.full(n, -1, np.int64)
    cap = 8 * rows * cols + sources.size + 1
    hk = np.empty(cap, np.float64)
    hv = np.empty(cap, np.int64)
    size = 0
    for i in range(sources.size):
        s = (sources[i] // cols + 1) * w + sources[i] % cols + 1
        if dist[s] == 0.0:
            continue
        dist[s] = 0.0
        label[s] = i
        size = heap_push(hk, hv, size, 0.0, s)
    off = np.array([-w - 1, -w, -w + 1, -1, 1, w - 1, w, w + 1], np.int64)
    length = np.array([np.sqrt(2.0), 1.0, np.sqrt(2.0), 1.0, 1.0, np.sqrt(2.0), 1.0, np.sqrt(2.0)])
    while size > 0:
        d = hk[0]
        u = hv[0]
        size = heap_pop(hk, hv, size)
        if d > dist[u]:
            continue
        cu = c2[u]
        for k in range(8):
            v = u + off[k]
            nd = d + length[k] * (cu + c2[v])
            if nd < dist[v]:
                dist[v] = nd
                label[v] = label[u]
                pred[v] = u
                size = heap_push(hk, hv, size, nd, v)
    # back to the unframed grid
    out_d = np.empty((rows, cols))
    out_l = np.empty((rows, cols), np.int32)
    out_p = np.empty(rows * cols, np.int64)
    for r in range(rows):
        for c in range(cols):
            x = (r + 1) * w + c + 1
            out_d[r, c], out_l[r, c] = dist[x], label[x]
            p = pred[x]
            out_p[r * cols + c] = -1 if p < 0 else (p // w - 1) * cols + p % w - 1
    return out_d, out_l, out_p


_LINK = np.dtype([("a", np.int64), ("b", np.int64), ("u", np.int64), ("v", np.int64), ("w", np.float64)])


def _candidate_links(dist, label, cost, k):
    a, b, u, v, w = _links_kernel(dist, label, cost, k)
    out = np.empty(a.size, _LINK)
    out["a"], out["b"], out["u"], out["v"], out["w"] = a, b, u, v, w
    return out


@njit(cache=True)
def _links_kernel(dist, label, cost, k):
    """Per pair of centres whose regions touch, the cheapest path through two adjacent cells
    of theirs: (a, b, cell u of a, cell v of b, total cost)."""
    rows, cols = dist.shape
    best = np.full((k, k), np.inf)
    bu = np.zeros((k, k), np.int64)
    bv = np.zeros((k, k), np.int64)
    diag = np.sqrt(2.0)
    for r in range(rows):
        for c in range(cols):
            la = label[r, c]
            for k2 in range(4, 8):  # each neighbour pair once: E, SW, S, SE
                rr, cc = r + _DR[k2], c + _DC[k2]
                if rr >= rows or cc < 0 or cc >= cols:
                    continue
                lb = label[rr, cc]
                if lb == la or la < 0 or lb < 0:
                    continue
                length = diag if (_DR[k2] != 0 and _DC[k2] != 0) else 1.0
                w = dist[r, c] + dist[rr, cc] + length * 0.5 * (cost[r, c] + cost[rr, cc])
                i, j = min(la, lb), max(la, lb)
                if w < best[i, j]:
                    best[i, j] = w
                    bu[i, j], bv[i, j] = ((r * cols + c, rr * cols + cc) if la == i
                                          else (rr * cols + cc, r * cols + c))
    n = 0
    for i in range(k):
        for j in range(k):
            if best[i, j] < np.inf:
                n += 1
    a, b = np.empty(n, np.int64), np.empty(n, np.int64)
    u, v = np.empty(n, np.int64), np.empty(n, np.int64)
    w = np.empty(n, np.float64)
    m = 0
    for i in range(k):
        for j in range(k):
            if best[i, j] < np.inf:
                a[m], b[m], u[m], v[m], w[m] = i, j, bu[i, j], bv[i, j], best[i, j]
                m += 1
    return a, b, u, v, w


def _exits(dist, label) -> list[int]:
    """Up to EXITS cells on the edge of the grid: the cheapest to reach from a centre, then the
    cheapest on the opposite side."""
    rows, cols = dist.shape
    sides = [np.arange(cols), (rows - 1) * cols + np.arange(cols),        # N, S
             np.arange(rows) * cols, np.arange(rows) * cols + cols - 1]   # W, E
    flat = dist.ravel()
    best = [int(s[np.argmin(flat[s])]) for s in sides]
    first = min(range(4), key=lambda i: (flat[best[i]], i))
    out = [best[first]]
    if EXITS > 1:
        opposite = first ^ 1
        if best[opposite] != out[0] and np.isfinite(flat[best[opposite]]):
            out.append(best[opposite])
    return [u for u in out if np.isfinite(flat[u])]


@njit(cache=True)
def _trace(pred, u):
    """The cells from ``u`` back to its source, ``u`` first."""
    n = 1
    x = u
    while pred[x] >= 0:
        x = pred[x]
        n += 1
    out = np.empty(n, np.int64)
    x = u
    for i in range(n):
        out[i] = x
        x = pred[x]
    return out


def _draw(route: np.ndarray, ccols: int, step: int, rows: int, cols: int, centres: np.ndarray,
          to_edge: bool = False) -> np.ndarray:
    """Flat indices of the full grid's cells along a route of searched cells: the route itself
    when every cell was searched, else straight 8-connected lines between its cells, joined to
    the centres at its ends (and to the grid's edge for an exit)."""
    r = np.minimum(route // ccols * step, rows - 1)
    c = np.minimum(route % ccols * step, cols - 1)
    if step > 1:
        pts = [np.stack([r, c], 1)]
        ends = [(r[0], c[0]), (r[-1], c[-1])]
        for i, (er, ec) in enumerate(ends):  # the nearest centre to each end (none for an exit's edge end)
            if to_edge and i == 1:
                continue
            d = np.abs(centres[:, 0] - er) + np.abs(centres[:, 1] - ec)
            j = int(np.argmin(d))
            if d[j] <= 2 * step:
                tip = np.array([[centres[j, 0], centres[j, 1]]])
                pts = [tip, *pts] if i == 0 else [*pts, tip]
        pts = np.concatenate(pts)
        r, c = _lines(pts[:, 0].astype(np.int64), pts[:, 1].astype(np.int64))
    return r * cols + c


@njit(cache=True)
def _lines(r, c):
    """8-connected cells along the polyline through (r, c)."""
    total = 1
    for i in range(1, r.size):
        total += max(abs(r[i] - r[i - 1]), abs(c[i] - c[i - 1]))
    outr = np.empty(total, np.int64)
    outc = np.empty(total, np.int64)
    outr[0], outc[0] = r[0], c[0]
    m = 1
    for i in range(1, r.size):
        dr, dc = r[i] - r[i - 1], c[i] - c[i - 1]
        n = max(abs(dr), abs(dc))
        for s in range(1, n + 1):
            outr[m] = r[i - 1] + int(np.floor(dr * s / n + 0.5))
            outc[m] = c[i - 1] + int(np.floor(dc * s / n + 0.5))
            m += 1
    return outr[:m], outc[:m]


def lay_roads(lu: np.ndarray, road: np.ndarray, preference: np.ndarray, artificial: int,
              water: int) -> tuple[np.ndarray, list[str]]:
    """``lu`` with the ``road`` cells made ``artificial``, every share kept exact to the cell:
    each road cell taken from a land use X is paid back by an artificial cell (not a road) that
    touches X, at a town's edge, lowest ``preference`` first (the town's least suitable cells).
    Where no town touches X, the town cell goes to a neighbour Y and a cell of Y beside X to X."""
    lu = lu.copy()
    notes: list[Note] = []
    need = np.bincount(lu[road & (lu != artificial)], minlength=256)
    lu[road] = artificial
    free = (lu == artificial) & ~road
    pref = preference.ravel()
    flat, free_flat = lu.ravel(), free.ravel()

    def take(cells: np.ndarray, count: int) -> np.ndarray:
        return cells[np.argsort(pref[cells], kind="stable")][:count]

    for x in np.flatnonzero(need):
        while need[x] > 0:  # town cells touching X, round by round (each round exposes more)
            got = take(np.flatnonzero(free & _touches(lu == x)), need[x])
            if got.size == 0:
                break
            flat[got], free_flat[got] = x, False
            need[x] -= got.size
        for y in range(1, 256):  # a chain through a neighbour Y of the towns
            if need[x] == 0:
                break
            if y in (x, artificial, water) or not (lu == y).any():
                continue
            while need[x] > 0:
                a = take(np.flatnonzero(free & _touches(lu == y)), need[x])
                b = take(np.flatnonzero((lu == y) & _touches(lu == x)), a.size)
                if a.size == 0 or b.size == 0:
                    break
                a = a[:b.size]
                flat[a], free_flat[a] = y, False
                flat[b] = x
                need[x] -= b.size
        if need[x] > 0:  # nowhere near: any town cell
            got = take(np.flatnonzero(free), need[x])
            flat[got], free_flat[got] = x, False
            notes.append(Note("note", f"roads: {got.size} cells of code {x} paid back away from its patches"))
            need[x] -= got.size
    return lu, notes


def _touches(mask: np.ndarray) -> np.ndarray:
    """Cells with a 4-neighbour in ``mask``."""
    out = np.zeros_like(mask)
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out
