"""Cell characteristics and suitability (the report's Definitions 1-4 and Axioms 1-3).

Per cell: Euclidean distance to the nearest developing centre (m), slope from the Moore
range-one neighbourhood (degrees), height difference to the nearest centre (m), elevation (m),
distance to agriculture and to forest (m, the report's adjacency rules), and the count of
range-one neighbours of the same land use. Each characteristic maps linearly onto [0, 1/k]
over all cells of the grid (Axiom 1: min -> 1/k, max -> 0; reversed where more is better); a
land use's weights sum to k (Definition 4), so total suitability lies in [0, 1] and ranks the
cells (Axiom 3). The neighbour count changes while land uses are placed, so it is added inside
the growth kernel (engine.distribute); the two adjacency distances are measured by
engine.distribute once agriculture and forest stand (``Suitability.measure_near``); the rest is
computed here.

Distances saturate: to a centre at DISTANCE_CAP, to agriculture or forest at NEAR_CAP. Beyond
a town's hinterland every cell is simply far. The window is not the world: there are towns
beyond it too, so a cell's distance to a centre is at most its distance to the window's edge
plus EDGE_TOWN. Without both, the farthest cells are the window's corners and edges, and
forest, which likes far, crowded into the outer band.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.ndimage import distance_transform_edt

from .landuse import KEYS
from .notes import Note
from .spec import CHARACTERISTICS
from .terrain import fbm

K = len(CHARACTERISTICS)
#: Developing centres keep this far (fraction of the grid side) from its border: a town cut
#: in half by the edge of the 5 km window reads as a glitch.
CENTRE_MARGIN = 0.08
CENTRE_MAX_SLOPE = 8.0  # degrees: towns grow from flat ground
CELLS_PER_CENTRE = 1500  # default: one developing centre per 60 ha of artificial surfaces
DISTANCE_CAP = 1500.0   # m: the distance characteristic saturates here (a town's hinterland)
NEAR_CAP = 300.0        # m: so do the adjacency distances (beyond, a cell is not "near")
EDGE_TOWN = 1000.0      # m beyond the window's edge: where the nearest town outside may lie
#: The land uses the report's adjacency rules name, per characteristic.
NEAR = {"near_agriculture": ("arable_land", "permanent_crops", "pastures"), "near_forest": ("forest",)}


@njit(cache=True)
def slope_degrees(dem, cellsize):
    """Slope (degrees) by Horn's method over the Moore range-one neighbourhood; the border
    repeats its nearest row or column."""
    rows, cols = dem.shape
    out = np.empty((rows, cols), np.float32)
    f = 1.0 / (8.0 * cellsize)
    deg = 180.0 / np.pi
    for r in range(rows):
        r0 = max(r - 1, 0)
        r1 = min(r + 1, rows - 1)
        for c in range(cols):
            c0 = max(c - 1, 0)
            c1 = min(c + 1, cols - 1)
            dzdx = ((dem[r0, c1] + 2.0 * dem[r, c1] + dem[r1, c1])
                    - (dem[r0, c0] + 2.0 * dem[r, c0] + dem[r1, c0])) * f
            dzdy = ((dem[r1, c0] + 2.0 * dem[r1, c] + dem[r1, c1])
                    - (dem[r0, c0] + 2.0 * dem[r0, c] + dem[r0, c1])) * f
            out[r, c] = np.arctan(np.sqrt(dzdx * dzdx + dzdy * dzdy)) * deg
    return out


def default_centre_count(artificial_cells: int) -> int:
    return max(1, int(round(artificial_cells / CELLS_PER_CENTRE)))


def developing_centres(dem: np.ndarray, slope: np.ndarray, count: int, isoline: tuple[float, float],
                       rng: np.random.Generator) -> tuple[np.ndarray, list[str]]:
    """(count, 2) cells (row, col) for the developing centres, inside the isoline range, on
    flat ground, spread apart; and notes on any rule that had to give way."""
    rows, cols = dem.shape
    notes: list[Note] = []
    margin = int(CENTRE_MARGIN * min(rows, cols))
    inner = np.zeros(dem.shape, bool)
    inner[margin:rows - margin, margin:cols - margin] = True
    within = (dem >= isoline[0]) & (dem <= isoline[1])
    for mask, note in ((within & inner & (slope <= CENTRE_MAX_SLOPE), None),
                       (within & inner, f"developing centres: no flat cell (<= {CENTRE_MAX_SLOPE} deg) "
                                        "inside the isoline range; slope ignored"),
                       (inner, "developing centres: no cell inside the isoline range "
                               f"[{isoline[0]:g}, {isoline[1]:g}] m; isoline ignored")):
        candidates = np.flatnonzero(mask)
        if candidates.size:
            if note:
                notes.append(Note("relaxation", note))
            break
    if not candidates.size:
        candidates = np.arange(dem.size)
    # a random sample of candidates, flattest first, then spaced greedily
    sample = rng.choice(candidates, size=min(candidates.size, 64 * count + 64), replace=False)
    sample = sample[np.argsort(slope.ravel()[sample] + rng.random(sample.size) * CENTRE_MAX_SLOPE,
                               kind="stable")]
    chosen = _spaced(sample.astype(np.int64), cols, count, 0.6 * min(rows, cols) / np.sqrt(count))
    centres = np.stack([chosen // cols, chosen % cols], axis=1).astype(np.int32)
    return centres, notes


@njit(cache=True)
def _spaced(cells, cols, count, spacing):
    """The first ``count`` of ``cells`` (in order) that keep ``spacing`` cells apart; the
    spacing shrinks when there is not room enough."""
    chosen = np.empty(count, np.int64)
    taken = np.zeros(cells.size, np.bool_)
    m = 0
    while m < count:
        for i in range(cells.size):
            if m == count:
                break
            if taken[i]:
                continue
            r, c = cells[i] // cols, cells[i] % cols
            ok = True
            for j in range(m):
                dr = r - chosen[j] // cols
                dc = c - chosen[j] % cols
                if dr * dr + dc * dc < spacing * spacing:
                    ok = False
                    break
            if ok:
                chosen[m] = cells[i]
                taken[i] = True
                m += 1
        if spacing < 1.0:  # fewer candidates than centres: centres may share a cell
            for i in range(m, count):
                chosen[i] = cells[i % cells.size]
            m = count
        spacing *= 0.7
    return chosen


@dataclass
class Characteristics:
    """The characteristics of every cell (Definition 1: ch_1..ch_3, elevation, site, and the
    adjacency distances once measured; None before: no cell nearer than another)."""
    distance: np.ndarray           # m to the nearest developing centre
    slope: np.ndarray              # degrees
    height_difference: np.ndarray  # |z - z(nearest centre)|, m
    elevation: np.ndarray          # m
    site: dict[str, np.ndarray]    # land use -> site quality in [0, 1]
    near_agriculture: np.ndarray | None = None  # m to arable land, permanent crops or pastures (capped)
    near_forest: np.ndarray | None = None       # m to forest (capped)
    cellsize: float = 20.0                      # m
    _capped: np.ndarray | None = field(default=None, init=False, repr=False)

    def get(self, name: str, land_use: str) -> np.ndarray | None:
        """The characteristic as suitability sees it (distances saturated)."""
        if name == "site":
            return self.site[land_use]
        if name == "distance":
            if self._capped is None:
                rows, cols = self.distance.shape
                r = np.minimum(np.arange(rows), np.arange(rows)[::-1])[:, None]
                c = np.minimum(np.arange(cols), np.arange(cols)[::-1])[None, :]
                edge = (np.minimum(r, c) + 0.5) * self.cellsize + EDGE_TOWN
                self._capped = np.minimum(np.minimum(self.distance, edge), DISTANCE_CAP).astype(np.float32)
            return self._capped
        return getattr(self, name)


SITE_ROUGHNESS = 0.7  # rougher than terrain: soils and ownership change over a few fields


def site_fields(shape: tuple[int, int], rng: np.random.Generator) -> dict[str, np.ndarray]:
    """One site-quality field per land use: the four mirrorings of a fractal field (views,
    no copies), each a different pattern; three fields serve nine land uses."""
    fields = []
    while len(fields) < len(KEYS):
        f = fbm(shape, SITE_ROUGHNESS, rng)
        fields += [f, f[::-1], f[:, ::-1], f[::-1, ::-1]]
    return dict(zip(KEYS, fields))


def characteristics(dem: np.ndarray, slope: np.ndarray, centres: np.ndarray, cellsize: float,
                    rng: np.random.Generator) -> Characteristics:
    mask = np.ones(dem.shape, bool)
    mask[centres[:, 0], centres[:, 1]] = False
    dist, (ir, ic) = distance_transform_edt(mask, sampling=cellsize, return_indices=True)
    hdiff = np.abs(dem - dem[ir, ic])
    site = site_fields(dem.shape, rng)
    return Characteristics(dist.astype(np.float32), slope, hdiff.astype(np.float32),
                           dem.astype(np.float32, copy=False), site, cellsize=float(cellsize))


#: The static characteristics, in the order _weighted_sum takes them.
STATIC = ("distance", "slope", "height_difference", "elevation", "site", "near_agriculture", "near_forest")


class Suitability:
    """Static suitability per land use (Definition 4 without the neighbour term, which
    changes as land uses are placed), computed once per landscape and shared by the
    baseline and every policy case; plus a small random jitter for ragged, natural edges."""

    def __init__(self, ch: Characteristics, controllers: dict, directions: dict, jitter: np.ndarray):
        self.ch, self.controllers, self.directions, self.jitter = ch, controllers, directions, jitter
        self._range: dict[str, tuple[float, float]] = {}
        self._static: dict[str, np.ndarray] = {}

    def measure_near(self, lu: np.ndarray, name: str, extra: np.ndarray | None = None) -> None:
        """Measure adjacency characteristic ``name`` (NEAR) on land-use map ``lu`` (codes):
        the distance to its land uses' cells, or to ``extra`` cells (ground they will take),
        capped at NEAR_CAP. Suitabilities that weigh it are recomputed when next asked."""
        from .landuse import CODES
        target = np.isin(lu, [CODES[k] for k in NEAR[name]])
        if extra is not None:
            target |= extra
        if target.any():
            d = distance_to(~target, self.ch.cellsize)
            value = np.minimum(d, NEAR_CAP).astype(np.float32)
        else:
            value = None
        setattr(self.ch, name, value)
        self._range.pop(name, None)
        for key in [k for k in self._static if self.controllers[k][name] > 0]:
            del self._static[key]

    def _span(self, name: str) -> tuple[float, float]:
        if name == "site":
            return 0.0, 1.0  # site fields span [0, 1]
        if name not in self._range:
            v = self.ch.get(name, "")
            self._range[name] = (0.0, 0.0) if v is None else (float(v.min()), float(v.max()))
        return self._range[name]

    def static(self, key: str) -> np.ndarray:
        """Sum of weight * S over the static characteristics, in [0, 1 - w_neighbours / k]."""
        if key not in self._static:
            weights, dirs = self.controllers[key], self.directions[key]
            # S = a * value + b for each characteristic (Axiom 1), summed in one pass
            coef = np.zeros((len(STATIC), 2), np.float32)
            ch = self.ch
            values = []
            for i, name in enumerate(STATIC):
                lo, hi = self._span(name)
                w = weights[name]
                v = ch.get(name, key)
                values.append(v if v is not None and w > 0 else self.jitter)
                if hi <= lo or v is None:
                    coef[i] = (0.0, w / K)
                elif dirs[name] > 0:
                    coef[i] = (w / ((hi - lo) * K), -w * lo / ((hi - lo) * K))
                else:
                    coef[i] = (-w / ((hi - lo) * K), w * hi / ((hi - lo) * K))
                if w <= 0:
                    coef[i] = (0.0, 0.0)
            self._static[key] = _weighted_sum(*values, self.jitter, coef)
        return self._static[key]


@njit(cache=True)
def _weighted_sum(d, s, h, e, site, na, nf, jitter, coef):
    rows, cols = d.shape
    out = np.empty((rows, cols), np.float32)
    b = coef[0, 1] + coef[1, 1] + coef[2, 1] + coef[3, 1] + coef[4, 1] + coef[5, 1] + coef[6, 1]
    for r in range(rows):
        for c in range(cols):
            out[r, c] = (jitter[r, c] + b + coef[0, 0] * d[r, c] + coef[1, 0] * s[r, c]
                         + coef[2, 0] * h[r, c] + coef[3, 0] * e[r, c] + coef[4, 0] * site[r, c]
                         + coef[5, 0] * na[r, c] + coef[6, 0] * nf[r, c])
    return out


def neighbour_weight(weights: dict[str, float]) -> float:
    """Suitability added per same-use range-one neighbour (S maps 0..8 onto [0, 1/k])."""
    return weights["neighbours"] / (8.0 * K)


def distance_to(background: np.ndarray, sampling: float = 1.0) -> np.ndarray:
    """scipy's distance_transform_edt(background, sampling) (float64: the distance of each cell
    to the nearest 0 cell), bit for bit, from exact integer squared distances (a two-pass
    lower envelope of parabolas, Felzenszwalb and Huttenlocher) in one numba pass: 4-8x
    faster at 1025². Exact where sampling² x the squared distance stays an integer below 2^53;
    other samplings, and a grid without a 0 cell, go to scipy."""
    s = float(sampling)
    feature = ~np.asarray(background, bool)
    rows, cols = feature.shape
    if (not s.is_integer() or s <= 0 or s * s * (rows * rows + cols * cols) >= 2.0 ** 53
            or not feature.any()):
        return distance_transform_edt(background, sampling=None if s == 1.0 else s)
    return _distance_to(feature, s * s)


@njit(cache=True)
def _distance_to(feature, s2):
    rows, cols = feature.shape
    g = np.empty((rows, cols), np.int64)  # squared distance to the nearest feature in the column
    last = np.full(cols, -1, np.int64)
    for r in range(rows):
        for c in range(cols):
            if feature[r, c]:
                last[c] = r
            g[r, c] = r - last[c] if last[c] >= 0 else -1
    last[:] = -1
    for r in range(rows - 1, -1, -1):
        for c in range(cols):
            if feature[r, c]:
                last[c] = r
            if last[c] >= 0 and (g[r, c] < 0 or last[c] - r < g[r, c]):
                g[r, c] = last[c] - r
    out = np.empty((rows, cols), np.float64)
    v = np.empty(cols, np.int64)  # the parabolas of the lower envelope ...
    h = np.empty(cols, np.int64)  # ... their g² + q² ...
    z = np.empty(cols + 1, np.float64)  # ... and where each starts
    for r in range(rows):
        k = -1
        for q in range(cols):
            gq = g[r, q]
            if gq < 0:
                continue  # no feature in this column
            hq = gq * gq + q * q
            if k < 0:
                k = 0
                v[0], h[0], z[0] = q, hq, -np.inf
                continue
            s = (hq - h[k]) / (2.0 * (q - v[k]))
            while s <= z[k]:
                k -= 1
                s = (hq - h[k]) / (2.0 * (q - v[k]))
            k += 1
            v[k], h[k], z[k] = q, hq, s
        j = 0
        for c in range(cols):
            while j < k and z[j + 1] < c:
                j += 1
            p = v[j]
            out[r, c] = np.sqrt(((c - p) * (c - p) + (h[j] - p * p)) * s2)
    return out
