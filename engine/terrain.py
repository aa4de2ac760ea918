"""The artificial digital terrain model (ADTM): a spatial-network random midpoint displacement,
conditioned so that it drains like real land.

1. Network (the report, section 3): a 9 x 9 network of cells, one every 2**(n-3) cells (640 m
   at n = 8), gets preset elevations from a smooth random field with a regional tilt, its
   ranks mapped onto the class distribution: mountains cluster and valleys connect. The tilt
   grows with the relief the shares ask of the tile (steep demands come as one mountainside).
2. Midpoint displacement (the report's method), level by level: diamond-square fills every
   other cell, averaging around it (4-point rule) and adding a random value in [-k, k]; k is
   the relief typical of the local elevation class (CLASS_RELIEF), shrinking by 2**-r per level.
3. Conditioning, large scale first: after each level down to 40 m the lattice is relaxed
   (lattice kinks smoothed), filled to drain to the edge, and eroded by a few FastScape steps
   (engine.hydrology.erode: implicit stream power with Rho8 receivers + hillslope diffusion,
   Braun & Willett 2013), so valleys form at every scale and the finer levels inherit them.
4. Relief that fits the tile: at 40 m the surface is split into a smooth trend (TREND_SIGMA),
   valleys and small valleys (VALLEY_SIGMA); the valleys are scaled (``valley_scale``) so the
   median slope after the class remap is that of real land of that relief (RELIEF_SLOPE), and
   keep their depth in metres where the remap stretches the trend (steep classes do not get
   gorges). The last level is interpolated (4-point), given a texture in proportion to the
   local curvature (isotropic: no lattice grain) and smoothed, then filled so every cell
   drains to the edge.
5. A strictly monotone C1 remap (PCHIP through the class quantiles) onto the class shares:
   ranks are kept, so every cell keeps its downhill neighbour. An empty class between two
   requested ones is a transition: it takes the share that keeps its median slope at
   TRANSITION_SLOPE (found by bisection), the requested classes keep their proportions. The
   lowest and highest classes reach as far into their range as the neighbouring class's
   density of cells per metre (or END_SLOPE) allows: no plateau walls, no cliff belts.

Lakes and rivers are placed on this DEM by engine.water.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.ndimage import gaussian_filter, laplace

from . import hydrology
from .notes import Note
from .spec import CELLSIZE, ELEVATION_CLASSES

CLASS_NAMES = tuple(ELEVATION_CLASSES)
MIN_SHARE = 1e-6
CLASS_RANGES = np.array([hi - lo for lo, hi in ELEVATION_CLASSES.values()])
NETWORK_SIZE = 9
#: Random range (m) of the first displacement level below a 640 m network spacing, per
#: elevation class: a rough measure of local relief (assumption, tuned by eye against the
#: report's figures 10-13).
CLASS_RELIEF = {"lowland": 6.0, "hills": 30.0, "mountains": 90.0, "high_mountains": 160.0, "alps": 220.0}
#: The highest requested class reaches at most this fraction of its range (hypsometry thins
#: out upwards; a region "20 % mountains" rarely has its tops at the class ceiling).
TOP_REACH = 0.6
REFERENCE_SPACING = 640.0  # m: network spacing at n = 8, where CLASS_RELIEF applies

# --- the network's large-scale field
NETWORK_SMOOTHING = 1.3  # sigma of the Gaussian on the 9 x 9 white noise, network cells
TILT = 0.8  # regional tilt across the tile, in standard deviations of the field
TILT_PER_DEMAND = 10.0  # more tilt per unit of the steepest ramp slope the shares need
NETWORK_TRANSITION = 2.0  # the network gives transitions this many times their first guess:
# a wide gentle zone, of which the remap takes what it needs
# --- conditioning (engine.hydrology.erode), per level down to LAST_EROSION_SPACING
LAST_EROSION_SPACING = 40.0  # m
RELAX_PASSES, RELAX_KAPPA = 2, 0.15  # lattice relaxation before and after each level's erosion
EROSION_STEPS = 3
EROSION_K_DT = 0.3  # K dt of stream power (m = 0.5, n = 1): dimensionless
EROSION_M = 0.5
COARSE_SPACING = 320.0  # m: above this spacing (n > 8: tiles over 5 km) ...
COARSE_EROSION = 0.6  # ... K dt grows as (spacing / COARSE_SPACING)**this: big valleys
EROSION_DIFFUSION = 500.0  # D dt, m²: hillslope diffusion per step
# --- relief that fits the tile
TREND_SIGMA = 3000.0  # m: what the hypsometry shapes
VALLEY_SIGMA = 250.0  # m: below this, small valleys (kept: they make the drainage network)
SMALL_VALLEYS = 0.8  # weight of the small valleys
VALLEY_SCALE = (0.1, 2.0)  # range of the valleys' scale (below 1: shallower than eroded)
RELIEF_SLOPE = 1.6  # median tan(slope) per relief / tile side (a real DEM's ~1.5-2) ...
REFERENCE_TILE = 5120.0  # m: ... over at most this side (the valleys' scale, not the region's)
MAX_MEDIAN_SLOPE = 30.0  # deg: and at most this (threshold hillslopes: steep real ranges)
MAX_P90_SLOPE = 43.0  # deg, at 40 m
STEEP_SLOPE, MAX_STEEP_SHARE = 50.0, 0.003  # at most this share above STEEP_SLOPE, at 40 m
TEXTURE = 2.0  # last level's texture per unit of 40 m curvature (m per m of Laplacian)
FINAL_PASSES, FINAL_KAPPA = 3, 0.15
# --- the class remap
TRANSITION_SLOPE = 35.5  # deg: median slope an empty class between requested ones is given
TRANSITION_CONTOUR = 1.2  # first guess of a transition's share: contour length / tile side ...
TRANSITION_DESIGN = 35.0  # ... at this slope
MAX_TRANSITION = 0.8  # transitions take at most this share of the tile
END_SLOPE = 10.0  # deg: lowest/highest class's reach when no class lies between them
PLAUSIBLE_RAMP = 40.0  # deg: a requested class that needs more even as a plain ramp cannot fit
SEARCH_CELLS = 2048  # slopes are estimated on about this many 40 m cells


def network_step(n: int) -> int:
    return 2 ** (n - 3)


def class_targets(shares: dict[str, float], transition: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(share per class, which classes are empty between requested ones). The empty ones
    together take ``transition``, split by their height range; the requested ones keep their
    proportions in the rest."""
    p = np.array([shares.get(c, 0.0) for c in CLASS_NAMES], float)
    p = p / p.sum()
    p[p < MIN_SHARE] = 0.0  # less than a cell in a million: not asked for
    p = p / p.sum()
    nz = np.flatnonzero(p > 0)
    empty = np.zeros(p.size, bool)
    empty[nz[0] + 1 : nz[-1]] = True
    empty &= p == 0
    if not empty.any():
        return p, empty
    t = np.where(empty, CLASS_RANGES, 0.0)
    return p * (1.0 - transition) + t / t.sum() * transition, empty


def prior_transition(shares: dict[str, float], side: float) -> float:
    """First guess of the transition share: the empty classes' height range as a slope of
    TRANSITION_DESIGN across the tile, times TRANSITION_CONTOUR."""
    _, empty = class_targets(shares)
    if not empty.any():
        return 0.0
    t = TRANSITION_CONTOUR * CLASS_RANGES[empty].sum() / (side * np.tan(np.radians(TRANSITION_DESIGN)))
    return float(min(t, MAX_TRANSITION))


def ramp_slopes(targets: np.ndarray, side: float) -> dict[str, float]:
    """Slope (deg) each class between the lowest and highest needs as one straight ramp across
    the tile (its height range over its share of the side): no arrangement is gentler."""
    nz = np.flatnonzero(targets > 0)
    return {
        CLASS_NAMES[i]: float(np.degrees(np.arctan(CLASS_RANGES[i] / (targets[i] * side))))
        for i in range(nz[0] + 1, nz[-1])
    }


def network_elevations(shares: dict[str, float], rng: np.random.Generator, n: int = 8) -> np.ndarray:
    """(9, 9) elevations in metres whose class distribution follows ``shares`` (transitions
    included), tilted the more the steeper the shares make the tile."""
    side = 2**n * CELLSIZE
    targets, _ = class_targets(
        shares, min(NETWORK_TRANSITION * prior_transition(shares, side), MAX_TRANSITION)
    )
    demand = max(np.tan(np.radians(list(ramp_slopes(targets, side).values()) or [0.0])))
    field = gaussian_filter(
        rng.standard_normal((NETWORK_SIZE, NETWORK_SIZE)), NETWORK_SMOOTHING, mode="reflect"
    )
    field /= field.std() + 1e-12
    angle = rng.uniform(0, 2 * np.pi)
    yy, xx = np.mgrid[-1 : 1 : NETWORK_SIZE * 1j, -1 : 1 : NETWORK_SIZE * 1j]
    field += (TILT + TILT_PER_DEMAND * demand) * (np.cos(angle) * xx + np.sin(angle) * yy)
    ranks = np.empty(field.size)
    ranks[np.argsort(field, axis=None, kind="stable")] = (np.arange(field.size) + 0.5) / field.size
    return _class_quantiles(targets, ranks).reshape(field.shape)


def _class_quantiles(targets: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse CDF of the piecewise-uniform distribution the class shares describe."""
    cum = np.concatenate([[0.0], np.cumsum(targets)])
    top = int(np.flatnonzero(targets > 0)[-1])
    out = np.empty_like(u)
    for i, c in enumerate(CLASS_NAMES):
        lo, hi = ELEVATION_CLASSES[c]
        sel = (u >= cum[i]) & (u < cum[i + 1]) if i < top else (u >= cum[i])
        if targets[i] > 0:
            t = np.clip((u[sel] - cum[i]) / targets[i], 0.0, 1.0)
            if i == top:  # summits are rare: density falls off over the lower TOP_REACH of the class
                t = TOP_REACH * (1.0 - np.sqrt(1.0 - t))
            out[sel] = lo + t * (hi - lo)
        if i == top:
            break
    return out


RELIEF_LUT_STEP = 10.0  # m per entry of the relief lookup table


@njit(cache=True)
def _displace(dem, y, x, avg, scale, noise, lut):
    """dem[y, x] = avg + a uniform value in [-k, k), k = scale * relief(avg).

    float32 throughout: mixing in float64 costs a third of the kernel's time."""
    i = min(max(np.int32(avg * np.float32(1.0 / RELIEF_LUT_STEP)), 0), lut.size - 1)
    u = np.float32(noise[y * dem.shape[1] + x]) * np.float32(2.0**-31) - np.float32(1.0)
    dem[y, x] = avg + scale * lut[i] * u


@njit(cache=True)
def _edge_average(dem, y, x, half, size):
    s = np.float32(0.0)
    m = 0
    if y >= half:
        s += dem[y - half, x]
        m += 1
    if y + half < size:
        s += dem[y + half, x]
        m += 1
    if x >= half:
        s += dem[y, x - half]
        m += 1
    if x + half < size:
        s += dem[y, x + half]
        m += 1
    return s / np.float32(m)


@njit(cache=True)
def _four_point(a, b, c, d):
    """Interpolatory 4-point rule (Dubuc-Deslauriers) for the midpoint of b and c: smooth
    across lattice points, so coarse points, network nodes first, do not stand out as the
    tips of tents the way they do with plain averaging."""
    return np.float32(0.5625) * (b + c) - np.float32(0.0625) * (a + d)


@njit(cache=True)
def _row_point(dem, y, x, half, h3):
    return _four_point(dem[y, x - h3], dem[y, x - half], dem[y, x + half], dem[y, x + h3])


@njit(cache=True)
def _displace_level(dem, step, scale, noise, lut):
    """One level of diamond-square: fill the cells halfway between the ``step`` lattice
    (never written) with the average around them plus a random value in [-k, k].

    Coarse levels interpolate with the 4-point rule where its stencil fits in the grid; the
    last level (three quarters of the cells) and the borders average their neighbours."""
    size = dem.shape[0]
    scale = np.float32(scale)
    quarter = np.float32(0.25)
    half_ = np.float32(0.5)
    half = step // 2
    smooth = half >= 2
    h3 = 3 * half
    # diamond: centres of squares
    for y in range(half, size, step):
        for x in range(half, size, step):
            if smooth and y >= h3 and x >= h3 and y + h3 < size and x + h3 < size:
                avg = _four_point(
                    _row_point(dem, y - h3, x, half, h3),
                    _row_point(dem, y - half, x, half, h3),
                    _row_point(dem, y + half, x, half, h3),
                    _row_point(dem, y + h3, x, half, h3),
                )
            else:
                avg = quarter * (
                    dem[y - half, x - half]
                    + dem[y - half, x + half]
                    + dem[y + half, x - half]
                    + dem[y + half, x + half]
                )
            _displace(dem, y, x, avg, scale, noise, lut)
    # square: edge midpoints; the grid's border has three neighbours, not four
    for y in range(0, size, half):
        x0 = half if (y // half) % 2 == 0 else 0
        for x in range(x0, size, step):
            if smooth and y >= h3 and x >= h3 and y + h3 < size and x + h3 < size:
                avg = half_ * (
                    _four_point(dem[y - h3, x], dem[y - half, x], dem[y + half, x], dem[y + h3, x])
                    + _four_point(dem[y, x - h3], dem[y, x - half], dem[y, x + half], dem[y, x + h3])
                )
            elif y == 0 or y == size - 1 or x == 0 or x == size - 1:
                avg = _edge_average(dem, y, x, half, size)
            else:
                avg = quarter * (dem[y - half, x] + dem[y + half, x] + dem[y, x - half] + dem[y, x + half])
            _displace(dem, y, x, avg, scale, noise, lut)


@njit(cache=True)
def _diamond_square(dem, step0, scale0, roughness, noise, lut):
    """Fill ``dem`` in place from the cells on the ``step0`` lattice (never written), level
    by level, the random range shrinking by 2**-roughness per level."""
    step = step0
    scale = np.float32(scale0)
    shrink = np.float32(2.0 ** (-roughness))
    while step > 1:
        _displace_level(dem, step, scale, noise, lut)
        step = step // 2
        scale *= shrink


def relief_table(relief: dict[str, float] | None = None) -> np.ndarray:
    """Random range per RELIEF_LUT_STEP of height, interpolated between class centres."""
    relief = relief or CLASS_RELIEF
    centres = [sum(ELEVATION_CLASSES[c]) / 2 for c in CLASS_NAMES]
    top = ELEVATION_CLASSES[CLASS_NAMES[-1]][1]
    z = np.arange(0.0, top + RELIEF_LUT_STEP, RELIEF_LUT_STEP)
    return np.interp(z, centres, [relief[c] for c in CLASS_NAMES]).astype(np.float32)


def midpoint_displacement(
    network: np.ndarray,
    n: int,
    roughness: float,
    rng: np.random.Generator,
    relief: dict[str, float] | None = None,
) -> np.ndarray:
    """(2**n+1)² DEM (float32, m) grown from a 9 x 9 ``network`` that it leaves unchanged.

    The random value added at a cell lies in [-k, k]; k is the relief of the local elevation
    class (``relief``, default CLASS_RELIEF) at the 640 m reference spacing, shrinking by
    2**-roughness per level.
    """
    size = 2**n + 1
    step = network_step(n)
    dem = np.zeros((size, size), np.float32)
    dem[::step, ::step] = network
    # the generator's raw 64-bit words, read as two 32-bit uniforms each
    noise = rng.bit_generator.random_raw(size * size // 2 + 1).view(np.uint32)
    # random range at the first level, scaled from the reference spacing
    scale0 = (step * CELLSIZE / REFERENCE_SPACING) ** roughness
    _diamond_square(dem, step, scale0, roughness, noise, relief_table(relief))
    return dem


# --- conditioning ---------------------------------------------------------------------------


@dataclass
class Terrain:
    """The ADTM and what the report says about it."""

    dem: np.ndarray  # float32 (rows, cols), m
    network: np.ndarray  # the 9 x 9 network as it stands in the DEM
    targets: dict[str, float]  # class shares fitted (the requested ones, transitions)
    transition_share: float  # share of the cells in transition classes
    valley_scale: float  # valleys' depth relative to the eroded surface
    routing: np.ndarray  # float32, the drained surface before the remap (same order)
    notes: list[Note] = field(default_factory=list)


def artificial_dem(shares: dict[str, float], n: int, roughness: float, rng: np.random.Generator) -> Terrain:
    """The conditioned ADTM of (2**n + 1)² cells whose elevation classes hold ``shares``."""
    side = 2**n * CELLSIZE
    network = network_elevations(shares, rng, n)
    u, lattice, info = conditioned_surface(network, shares, n, roughness, rng)
    targets, empty = class_targets(shares, info["transition"])
    dem = fit_elevation_classes(u, targets, side)
    step = network_step(n)
    notes: list[Note] = []
    if empty.any():
        names = ", ".join(c for c, e in zip(CLASS_NAMES, empty) if e)
        notes.append(Note(
            "note",
            f"elevation: {names} (not requested, between requested classes) take "
            f"{info['transition']:.1%} of the cells as a transition at a median slope of about "
            f"{TRANSITION_SLOPE:g} deg; the requested classes keep their proportions",
        ))
        if info["transition"] >= MAX_TRANSITION - 1e-9:
            notes.append(Note(
                "note",
                f"elevation: the transition is capped at {MAX_TRANSITION:.0%} of the cells; "
                "it is steeper than real land here",
            ))
    for c, slope in ramp_slopes(targets, side).items():
        if slope > PLAUSIBLE_RAMP and not empty[CLASS_NAMES.index(c)]:
            notes.append(Note(
                "note",
                f"elevation: {c} ({targets[CLASS_NAMES.index(c)]:.1%}) spans "
                f"{CLASS_RANGES[CLASS_NAMES.index(c)]:g} m: even as one straight slope across the "
                f"tile it needs {slope:.0f} deg; the requested shares cannot fit at plausible slopes "
                "(a larger n or more of that class would)",
            ))
    return Terrain(
        dem,
        dem[::step, ::step].copy(),
        {c: float(v) for c, v in zip(CLASS_NAMES, targets)},
        float(info["transition"]),
        float(info["valley_scale"]),
        u,
        notes,
    )


def conditioned_surface(
    network: np.ndarray, shares: dict[str, float], n: int, roughness: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, dict]:
    """The drained surface (float32, raw metres, before the class remap), its 40 m lattice,
    and the transition share and valley scale chosen for it."""
    size = 2**n + 1
    side = (size - 1) * CELLSIZE
    step = network_step(n)
    dem = np.zeros((size, size), np.float32)
    dem[::step, ::step] = network
    noise = rng.bit_generator.random_raw(size * size // 2 + 1).view(np.uint32)
    scale = (step * CELLSIZE / REFERENCE_SPACING) ** roughness
    lut = relief_table()
    last = max(1, int(LAST_EROSION_SPACING // CELLSIZE))
    flow_rng = np.random.default_rng(rng.integers(2**63))
    while step > last:
        _displace_level(dem, step, scale, noise, lut)
        step //= 2
        scale *= np.float32(2.0**-roughness)
        sub = np.ascontiguousarray(dem[::step, ::step])
        _relax(sub, RELAX_PASSES)
        k_dt = EROSION_K_DT * max(1.0, step * CELLSIZE / COARSE_SPACING) ** COARSE_EROSION
        flow = hydrology.erode(
            sub, step * CELLSIZE, EROSION_STEPS, k_dt, EROSION_M, EROSION_DIFFUSION, flow_rng
        )
        _relax(sub, RELAX_PASSES)
        hydrology.drain_along(sub, flow.receivers, flow.order)
        dem[::step, ::step] = sub
    sub = np.ascontiguousarray(dem[::step, ::step])
    lattice, info = _fit_relief(sub, shares, step * CELLSIZE, side, roughness)
    dem[::step, ::step] = lattice
    while step > 1:
        _upsample_level(dem, step)
        step //= 2
    _texture(dem, lattice, rng)
    return dem, lattice, info


def _relax(z: np.ndarray, passes: int) -> None:
    hydrology.diffuse_passes(z, RELAX_KAPPA, passes, np.empty_like(z), True)


def _smooth(z: np.ndarray, sigma_cells: float) -> np.ndarray:
    """Gaussian-like smoothing in O(n) whatever its width: three box filters (each what
    scipy.ndimage.uniform_filter(mode="nearest") gives, bit for bit, at twice its speed)."""
    w = max(1, int(round(np.sqrt(4.0 * sigma_cells**2 + 1.0))))  # 3 boxes of w: variance 3 (w² - 1) / 12
    return _box3(z.astype(np.float32), w)


@njit(cache=True)
def _box3(out, w):
    tmp = np.empty_like(out)
    for _ in range(3):
        _box_cols(out, w, tmp)
        _box_rows(tmp, w, out)
    return out


@njit(cache=True)
def _box_cols(z, w, out):
    """uniform_filter1d(z, w, axis=0, mode="nearest") into ``out`` (float32) with scipy's
    arithmetic: a running float64 sum over the edge-extended line, divided by w. All columns
    at once, row after row."""
    rows, cols = z.shape
    size1 = w // 2
    tmp = np.zeros(cols)
    for k in range(w):
        src = min(max(k - size1, 0), rows - 1)
        for c in range(cols):
            tmp[c] += z[src, c]
    for c in range(cols):
        out[0, c] = tmp[c] / w
    for r in range(1, rows):
        a = min(max(r + w - 1 - size1, 0), rows - 1)
        b = min(max(r - 1 - size1, 0), rows - 1)
        for c in range(cols):
            tmp[c] += np.float64(z[a, c]) - np.float64(z[b, c])
            out[r, c] = tmp[c] / w


@njit(cache=True)
def _box_rows(z, w, out):
    """The same along axis 1, all rows at once, column after column."""
    rows, cols = z.shape
    size1 = w // 2
    tmp = np.zeros(rows)
    for k in range(w):
        src = min(max(k - size1, 0), cols - 1)
        for r in range(rows):
            tmp[r] += z[r, src]
    for r in range(rows):
        out[r, 0] = tmp[r] / w
    for c in range(1, cols):
        a = min(max(c + w - 1 - size1, 0), cols - 1)
        b = min(max(c - 1 - size1, 0), cols - 1)
        for r in range(rows):
            tmp[r] += np.float64(z[r, a]) - np.float64(z[r, b])
            out[r, c] = tmp[r] / w


def _fit_relief(
    sub: np.ndarray, shares: dict[str, float], cellsize: float, side: float, roughness: float
) -> tuple[np.ndarray, dict]:
    """Scale the valleys of the 40 m lattice so the class remap leaves real-land slopes; choose
    the transition share. Returns the drained lattice and {transition, valley_scale}."""
    trend = _smooth(sub, TREND_SIGMA / cellsize)
    below = _smooth(sub, VALLEY_SIGMA / cellsize)
    valleys = below - trend
    small = sub - below
    # the remap's stretch on the trend: valleys are added in metres, not stretched with it
    t0 = prior_transition(shares, side)
    targets0, empty = class_targets(shares, t0)
    xs, ys = _knots(
        _knot_sample(trend[::2, ::2], targets0), float(trend.min()), float(trend.max()), targets0, side
    )
    stretch = np.maximum(_hermite_slope(trend, xs, ys, _pchip_slopes(xs, ys)), np.float32(1e-3))
    search = _Search(trend, valleys, small, stretch, cellsize)

    def blend_ok(q, t):
        z, s = search.slopes(q, shares, t, side)
        relief = float(z.max() - z.min())
        target = np.degrees(
            np.arctan(RELIEF_SLOPE * 2.0 ** (1.0 - roughness) * relief / min(side, REFERENCE_TILE))
        )
        s = np.sort(s)
        return (
            _median(s) <= min(target, MAX_MEDIAN_SLOPE)
            and _percentile(s, 90) <= MAX_P90_SLOPE
            and np.count_nonzero(s > STEEP_SLOPE) / s.size <= MAX_STEEP_SHARE
        )

    t = search.transition(1.0, shares, side, t0) if empty.any() else 0.0
    lo, hi = VALLEY_SCALE
    q = 1.0
    if blend_ok(1.0, t):
        lo = 1.0
    else:
        hi = 1.0
    for _ in range(5):
        mid = 0.5 * (lo + hi)
        if blend_ok(mid, t):
            lo = mid
        else:
            hi = mid
    q = lo
    if empty.any():
        t = search.transition(q, shares, side, t)
    lattice = search.blend(q)
    hydrology.breach_drained(lattice, np.float32(0.0))
    return lattice, {"transition": t, "valley_scale": q}


class _Search:
    """The valley-scale and transition searches, on about SEARCH_CELLS cells of the 40 m
    lattice with their 8 neighbours (the slope needs them): fast, and the median and p90 of
    that many cells are within a few tenths of a degree of the whole grid's."""

    def __init__(self, trend, valleys, small, stretch, cellsize):
        m = trend.shape[0]
        stride = max(1, int(round(np.sqrt((m - 2) ** 2 / SEARCH_CELLS))))
        r, c = np.mgrid[1 : m - 1 : stride, 1 : m - 1 : stride]
        centre = (r * m + c).ravel()
        offs = np.array([dr * m + dc for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
        idx = centre[:, None] + offs[None, :]
        self.trend, self.valleys, self.small, self.stretch = trend, valleys, small, stretch
        self.t9 = trend.ravel()[idx]
        self.v9 = (valleys / stretch).ravel()[idx]
        self.s9 = (small / stretch).ravel()[idx]
        self.cellsize = cellsize
        self.targets = {}  # transition share -> class_targets (the shares do not change)

    def blend(self, q: float) -> np.ndarray:
        w = SMALL_VALLEYS * max(1.0, q)
        return (self.trend + (q * self.valleys + w * self.small) / self.stretch).astype(np.float32)

    def slopes(self, q, shares, t, side):
        """(mapped heights, slopes in deg) of the sample cells for valley scale q and transition t."""
        u9 = _blend9(self.t9, self.v9, self.s9, q, SMALL_VALLEYS * max(1.0, q))
        if t not in self.targets:
            self.targets[t] = class_targets(shares, t)[0]
        targets = self.targets[t]
        centre = _knot_sample(u9[:, 4], targets)
        xs, ys = _knots(centre, float(centre[0]), float(centre[-1]), targets, side)
        return _sample_slopes(u9, xs, ys, self.cellsize)

    def transition(self, q, shares, side, t0):
        """The smallest transition share whose empty classes' median slope is at most
        TRANSITION_SLOPE (bisection from ``t0``)."""
        _, empty = class_targets(shares)
        bands = [ELEVATION_CLASSES[CLASS_NAMES[i]] for i in np.flatnonzero(empty)]

        def ok(t):
            z, s = self.slopes(q, shares, t, side)
            for lo, hi in bands:
                band = (z >= lo) & (z < hi)
                if band.sum() > 10 and _median(np.sort(s[band])) > TRANSITION_SLOPE:
                    return False
            return True

        lo, hi = 0.0, MAX_TRANSITION
        t = max(t0, 0.005)
        while hi - lo > 0.01:
            if ok(t):
                hi = t
            else:
                lo = t
            t = 0.5 * (lo + hi)
        return hi


@njit(cache=True)
def _blend9(t9, v9, s9, q, w):
    """t9 + q v9 + w s9 as numpy computes it on float32 arrays (the scalars as float32), in
    one pass without temporaries."""
    out = np.empty_like(t9)
    qf = t9.dtype.type(q)
    wf = t9.dtype.type(w)
    for a in range(t9.shape[0]):
        for b in range(t9.shape[1]):
            out[a, b] = t9[a, b] + qf * v9[a, b] + wf * s9[a, b]
    return out


def _median(s: np.ndarray) -> float:
    """np.median of sorted ``s``, bit for bit, without its overhead."""
    h = s.size // 2
    return float(s[h]) if s.size % 2 else (float(s[h - 1]) + float(s[h])) / 2.0


def _percentile(s: np.ndarray, q: float) -> float:
    """np.percentile(s, q) (method "linear") of sorted ``s``, bit for bit (numpy's lerp)."""
    v = (s.size - 1) * (q / 100)
    if v >= s.size - 1:
        return float(s[-1])
    k = int(np.floor(v))
    g = v - k
    a, b = float(s[k]), float(s[k + 1])
    return b - (b - a) * (1 - g) if g >= 0.5 else a + (b - a) * g


@njit(cache=True)
def _sample_slopes(u9, xs, ys, cellsize):
    """Heights and Horn slopes (deg) of sample cells (rows of u9: the cell and its 8
    neighbours, row-major) after the piecewise-linear map through the knots."""
    k = u9.shape[0]
    zc = np.empty(k)
    out = np.empty(k)
    w = np.empty(9)
    f = 1.0 / (8.0 * cellsize)
    m = xs.size
    for a in range(k):
        for b in range(9):
            v = u9[a, b]
            if v <= xs[0]:
                w[b] = ys[0]
            elif v >= xs[m - 1]:
                w[b] = ys[m - 1]
            else:
                j = 0
                while v > xs[j + 1]:
                    j += 1
                w[b] = ys[j] + (ys[j + 1] - ys[j]) * (v - xs[j]) / (xs[j + 1] - xs[j])
        dzdx = ((w[2] + 2 * w[5] + w[8]) - (w[0] + 2 * w[3] + w[6])) * f
        dzdy = ((w[6] + 2 * w[7] + w[8]) - (w[0] + 2 * w[1] + w[2])) * f
        zc[a] = w[4]
        out[a] = np.degrees(np.arctan(np.sqrt(dzdx * dzdx + dzdy * dzdy)))
    return zc, out


@njit(cache=True)
def _upsample_level(dem, step):
    """Fill the cells halfway between the ``step`` lattice by the 4-point rule, rows then
    columns (linear extrapolation past the edge), no noise."""
    size = dem.shape[0]
    half = step // 2
    h3 = 3 * half
    c1 = np.float32(0.5625)
    c3 = np.float32(0.0625)
    two = np.float32(2.0)
    for y in range(0, size, step):
        for x in range(half, size, step):
            a = dem[y, x - h3] if x >= h3 else two * dem[y, x - half] - dem[y, x + half]
            d = dem[y, x + h3] if x + h3 < size else two * dem[y, x + half] - dem[y, x - half]
            dem[y, x] = c1 * (dem[y, x - half] + dem[y, x + half]) - c3 * (a + d)
    for y in range(half, size, step):
        for x in range(0, size, half):
            a = dem[y - h3, x] if y >= h3 else two * dem[y - half, x] - dem[y + half, x]
            d = dem[y + h3, x] if y + h3 < size else two * dem[y + half, x] - dem[y - half, x]
            dem[y, x] = c1 * (dem[y - half, x] + dem[y + half, x]) - c3 * (a + d)


def _texture(dem: np.ndarray, lattice: np.ndarray, rng: np.random.Generator) -> None:
    """The last levels' detail, in place: noise on every cell (no lattice, no grain) in
    proportion to the 40 m lattice's curvature, smoothed; then filled to drain."""
    k = (dem.shape[0] - 1) // (lattice.shape[0] - 1)
    if k > 1:
        curv = gaussian_filter(np.abs(laplace(lattice)), 1.0, mode="nearest").astype(np.float32)
        _add_noise(dem, curv * np.float32(TEXTURE), k, rng.random(dem.shape, dtype=np.float32))
    hydrology.diffuse_passes(dem, FINAL_KAPPA, FINAL_PASSES, np.empty_like(dem), True)
    hydrology.fill_drained(dem)


@njit(cache=True)
def _add_noise(dem, amp, k, u):
    """dem += amp (one value per k x k block) * (2 u - 1), in float32."""
    two = np.float32(2.0)
    one = np.float32(1.0)
    for y in range(dem.shape[0]):
        for x in range(dem.shape[1]):
            dem[y, x] += amp[y // k, x // k] * (u[y, x] * two - one)


# --- the class remap ------------------------------------------------------------------------


def _knots(
    sorted_u: np.ndarray, lo_u: float, hi_u: float, targets: np.ndarray, side: float
) -> tuple[np.ndarray, np.ndarray]:
    """Increasing knots (raw height -> m): the class boundaries at the quantiles of their
    cumulative shares; the lowest and highest class reach as far as the next class's density
    (cells per metre) would take them, or END_SLOPE across their share of the side."""
    nz = np.flatnonzero(targets > 0)
    first, last = nz[0], nz[-1]
    cum = np.cumsum(targets)
    xs, ys = [lo_u], []
    for i in range(first, last):
        k = min(int(cum[i] * sorted_u.size), sorted_u.size - 1)
        xs.append(float(sorted_u[k]))
        ys.append(ELEVATION_CLASSES[CLASS_NAMES[i]][1])
    xs.append(hi_u)
    lo_c = ELEVATION_CLASSES[CLASS_NAMES[first]][0]
    hi_c = ELEVATION_CLASSES[CLASS_NAMES[last]][1]
    if ys:
        if last - first >= 2 and min(targets[first + 1], targets[last - 1]) > 1e-9:
            e_bot = targets[first] * CLASS_RANGES[first + 1] / targets[first + 1]
            e_top = targets[last] * CLASS_RANGES[last - 1] / targets[last - 1]
        else:
            ramp = side * np.tan(np.radians(END_SLOPE))
            e_bot = min(xs[1] - xs[0], targets[first] * ramp)
            e_top = min(xs[-1] - xs[-2], targets[last] * ramp)
        ys = [ys[0] - min(e_bot, ys[0] - lo_c)] + ys + [ys[-1] + min(e_top, (hi_c - ys[-1]) * TOP_REACH)]
    else:  # one class: the raw range, inside the class
        y0, y1 = (
            max(lo_u, lo_c),
            min(hi_u, lo_c + (hi_c - lo_c) * (TOP_REACH if last == len(CLASS_NAMES) - 1 else 1.0)),
        )
        if y1 <= y0:  # a field outside its class: into the middle of the class
            mid = 0.5 * (lo_c + hi_c)
            half = min(0.5 * (hi_u - lo_u), 0.45 * (hi_c - lo_c))
            y0, y1 = mid - half, mid + half
        ys = [y0, y1]
    xs, ys = np.array(xs), np.array(ys)
    keep = np.concatenate([[True], np.diff(ys) > 0])
    xs, ys = xs[keep], ys[keep]
    eps = max(hi_u - lo_u, 1.0) * 1e-7  # a class too small for the sample still gets its band
    for k in range(1, xs.size):
        xs[k] = max(xs[k], xs[k - 1] + eps)
    return xs, ys


def _knot_sample(u: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """``u`` flattened, partitioned so that the entries _knots reads (the first, the last and
    those at the classes' cumulative shares) hold what a full sort puts there: the same knots
    as np.sort gives, in a fraction of its time."""
    a = np.ravel(u)
    nz = np.flatnonzero(targets > 0)
    cum = np.cumsum(targets)
    ks = {0, a.size - 1} | {min(int(cum[i] * a.size), a.size - 1) for i in range(nz[0], nz[-1])}
    return np.partition(a, sorted(ks))


def _pchip_slopes(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Knot derivatives of the monotone cubic (Fritsch & Carlson); secants at the ends."""
    h = np.diff(xs)
    d = np.diff(ys) / h
    m = np.empty_like(xs)
    m[0], m[-1] = d[0], d[-1]
    for k in range(1, xs.size - 1):
        w1, w2 = 2 * h[k] + h[k - 1], h[k] + 2 * h[k - 1]
        m[k] = (w1 + w2) / (w1 / d[k - 1] + w2 / d[k])
    return m


@njit(cache=True)
def _hermite(u, xs, ys, ms):
    """The monotone cubic through the knots at every cell (clamped at the ends), float32."""
    out = np.empty(u.shape, np.float32)
    uf = u.ravel()
    of = out.ravel()
    m = xs.size
    for i in range(uf.size):
        v = min(max(np.float64(uf[i]), xs[0]), xs[m - 1])
        j = 0
        while j < m - 2 and v > xs[j + 1]:
            j += 1
        h = xs[j + 1] - xs[j]
        t = (v - xs[j]) / h
        t2 = t * t
        t3 = t2 * t
        of[i] = (
            (2 * t3 - 3 * t2 + 1) * ys[j]
            + (t3 - 2 * t2 + t) * h * ms[j]
            + (3 * t2 - 2 * t3) * ys[j + 1]
            + (t3 - t2) * h * ms[j + 1]
        )
    return out


@njit(cache=True)
def _hermite_slope(u, xs, ys, ms):
    """Its derivative (m of DEM per raw unit) at every cell."""
    out = np.empty(u.shape, np.float32)
    uf = u.ravel()
    of = out.ravel()
    m = xs.size
    for i in range(uf.size):
        v = min(max(np.float64(uf[i]), xs[0]), xs[m - 1])
        j = 0
        while j < m - 2 and v > xs[j + 1]:
            j += 1
        h = xs[j + 1] - xs[j]
        t = (v - xs[j]) / h
        t2 = t * t
        of[i] = (
            (6 * t2 - 6 * t) * (ys[j] - ys[j + 1]) / h
            + (3 * t2 - 4 * t + 1) * ms[j]
            + (3 * t2 - 2 * t) * ms[j + 1]
        )
    return out


def fit_elevation_classes(u: np.ndarray, targets: np.ndarray, side: float) -> np.ndarray:
    """The strictly monotone C1 remap of ``u`` onto the class shares ``targets`` (quantiles
    from a regular sample of about 2**16 cells: well inside the 1.5-point tolerance)."""
    stride = max(1, int(np.sqrt(u.size / 65536)))
    sample = _knot_sample(u[::stride, ::stride], targets)
    xs, ys = _knots(sample, float(u.min()), float(u.max()), targets, side)
    if xs.size < 2:  # a flat field
        return np.full(u.shape, ys[0], np.float32)
    return _hermite(u, xs, ys, _pchip_slopes(xs, ys))


def class_shares(dem: np.ndarray) -> dict[str, float]:
    """Share of the DEM's cells in each elevation class (the top class is closed above)."""
    edges = np.array([ELEVATION_CLASSES[c][1] for c in CLASS_NAMES[:-1]])
    counts = np.bincount(np.searchsorted(edges, dem.ravel(), side="right"), minlength=len(CLASS_NAMES))
    return {c: float(counts[i]) / dem.size for i, c in enumerate(CLASS_NAMES)}


def fbm(shape: tuple[int, int], roughness: float, rng: np.random.Generator) -> np.ndarray:
    """Plain random midpoint displacement (NLMpy's ``mpd``): a fractal field in [0, 1] of
    ``shape``, from random corners, random range shrinking by 2**-roughness per level."""
    n = max(1, int(np.ceil(np.log2(max(shape) - 1)))) if max(shape) > 2 else 1
    size = 2**n + 1
    field = np.zeros((size, size), np.float32)
    field[:: size - 1, :: size - 1] = rng.random((2, 2))
    noise = rng.bit_generator.random_raw(size * size // 2 + 1).view(np.uint32)
    flat = np.ones(1, np.float32)
    _diamond_square(field, size - 1, 1.0, roughness, noise, flat)
    field = field[: shape[0], : shape[1]]
    lo, hi = field.min(), field.max()
    return (field - lo) / (hi - lo) if hi > lo else np.zeros(shape, np.float32)
