"""The artificial digital terrain model (ADTM): a spatial-network random midpoint displacement.

As in the report (section 3): a 9 x 9 network of cells, one every 2**(n-3) cells (640 m at
n = 8), gets preset elevations; diamond-square midpoint displacement fills every other cell,
averaging the cells around it (network cells included) and adding a uniform random value in
[-k, k]; k shrinks by 2**-r per level (r: roughness). Network cells are never changed.

What the report leaves open, decided here:
- The network elevations come from a smooth random field (white noise, Gaussian-smoothed, plus
  a regional tilt) whose ranks are mapped onto the requested elevation-class distribution, so
  mountains cluster and valleys connect, and no node stands out alone.
- The random range k is scaled by the relief typical of the local elevation class
  (CLASS_RELIEF), so lowlands stay gentle and mountains get rugged.
- Midpoint displacement smooths the class distribution of the network, so a monotone
  piecewise-linear height mapping (fit_elevation_classes) moves the class boundaries to the
  heights where each class holds its share (to the cell, up to ties). It keeps every cell's rank
  and the shape within each class; the network cells are mapped with it, and the network the
  report gives is read back from the final DEM.
"""
from __future__ import annotations

import numpy as np
from numba import njit
from scipy.ndimage import gaussian_filter

from .spec import CELLSIZE, ELEVATION_CLASSES

CLASS_NAMES = tuple(ELEVATION_CLASSES)
NETWORK_SIZE = 9
#: Random range (m) of the first displacement level below a 640 m network spacing, per
#: elevation class: a rough measure of local relief (assumption, tuned by eye against the
#: report's figures 10-13).
CLASS_RELIEF = {"lowland": 6.0, "hills": 30.0, "mountains": 90.0, "high_mountains": 160.0, "alps": 220.0}
#: An empty class between two requested ones still needs some cells, or the terrain would
#: jump across it in a cliff; it gets this share (three such classes at most: 1.8 points
#: taken from the others, inside the 2-point tolerance).
MIN_INTERIOR_SHARE = 0.006
#: The highest requested class reaches this fraction of its range (assumption: hypsometry
#: thins out upwards; a region "20 % mountains" rarely has its tops at the class ceiling).
TOP_REACH = 0.6
REFERENCE_SPACING = 640.0  # m: network spacing at n = 8, where CLASS_RELIEF applies


def network_step(n: int) -> int:
    return 2 ** (n - 3)


def network_elevations(shares: dict[str, float], rng: np.random.Generator) -> np.ndarray:
    """(9, 9) elevations in metres whose class distribution follows ``shares``."""
    field = gaussian_filter(rng.standard_normal((NETWORK_SIZE, NETWORK_SIZE)), 1.3, mode="reflect")
    field /= field.std() + 1e-12
    angle = rng.uniform(0, 2 * np.pi)
    yy, xx = np.mgrid[-1:1:NETWORK_SIZE * 1j, -1:1:NETWORK_SIZE * 1j]
    field += 0.8 * (np.cos(angle) * xx + np.sin(angle) * yy)
    ranks = np.empty(field.size)
    ranks[np.argsort(field, axis=None, kind="stable")] = (np.arange(field.size) + 0.5) / field.size
    return _class_quantiles(shares, ranks).reshape(field.shape)


def _class_quantiles(shares: dict[str, float], u: np.ndarray) -> np.ndarray:
    """Inverse CDF of the piecewise-uniform distribution the class shares describe."""
    p = np.array([shares.get(c, 0.0) for c in CLASS_NAMES], float)
    p = p / p.sum()
    cum = np.concatenate([[0.0], np.cumsum(p)])
    top = int(np.flatnonzero(p > 0)[-1])
    out = np.empty_like(u)
    for i, c in enumerate(CLASS_NAMES):
        lo, hi = ELEVATION_CLASSES[c]
        sel = (u >= cum[i]) & (u < cum[i + 1]) if i < top else (u >= cum[i])
        if p[i] > 0:
            t = np.clip((u[sel] - cum[i]) / p[i], 0.0, 1.0)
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
    u = np.float32(noise[y * dem.shape[1] + x]) * np.float32(2.0 ** -31) - np.float32(1.0)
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
def _diamond_square(dem, step0, scale0, roughness, noise, lut):
    """Fill ``dem`` in place from the cells on the ``step0`` lattice (never written).

    Coarse levels interpolate with the 4-point rule where its stencil fits in the grid; the
    last level (three quarters of the cells) and the borders average their neighbours."""
    size = dem.shape[0]
    step = step0
    scale = np.float32(scale0)
    shrink = np.float32(2.0 ** (-roughness))
    quarter = np.float32(0.25)
    half_ = np.float32(0.5)
    while step > 1:
        half = step // 2
        smooth = half >= 2
        h3 = 3 * half
        # diamond: centres of squares
        for y in range(half, size, step):
            for x in range(half, size, step):
                if smooth and y >= h3 and x >= h3 and y + h3 < size and x + h3 < size:
                    avg = _four_point(_row_point(dem, y - h3, x, half, h3), _row_point(dem, y - half, x, half, h3),
                                      _row_point(dem, y + half, x, half, h3), _row_point(dem, y + h3, x, half, h3))
                else:
                    avg = quarter * (dem[y - half, x - half] + dem[y - half, x + half]
                                     + dem[y + half, x - half] + dem[y + half, x + half])
                _displace(dem, y, x, avg, scale, noise, lut)
        # square: edge midpoints; the grid's border has three neighbours, not four
        for y in range(0, size, half):
            x0 = half if (y // half) % 2 == 0 else 0
            for x in range(x0, size, step):
                if smooth and y >= h3 and x >= h3 and y + h3 < size and x + h3 < size:
                    avg = half_ * (_four_point(dem[y - h3, x], dem[y - half, x], dem[y + half, x], dem[y + h3, x])
                                   + _four_point(dem[y, x - h3], dem[y, x - half], dem[y, x + half], dem[y, x + h3]))
                elif y == 0 or y == size - 1 or x == 0 or x == size - 1:
                    avg = _edge_average(dem, y, x, half, size)
                else:
                    avg = quarter * (dem[y - half, x] + dem[y + half, x] + dem[y, x - half] + dem[y, x + half])
                _displace(dem, y, x, avg, scale, noise, lut)
        step = half
        scale *= shrink


def relief_table(relief: dict[str, float] | None = None) -> np.ndarray:
    """Random range per RELIEF_LUT_STEP of height, interpolated between class centres."""
    relief = relief or CLASS_RELIEF
    centres = [sum(ELEVATION_CLASSES[c]) / 2 for c in CLASS_NAMES]
    top = ELEVATION_CLASSES[CLASS_NAMES[-1]][1]
    z = np.arange(0.0, top + RELIEF_LUT_STEP, RELIEF_LUT_STEP)
    return np.interp(z, centres, [relief[c] for c in CLASS_NAMES]).astype(np.float32)


def midpoint_displacement(network: np.ndarray, n: int, roughness: float,
                          rng: np.random.Generator, relief: dict[str, float] | None = None) -> np.ndarray:
    """(2**n+1)² DEM (float32, m) grown from a 9 x 9 ``network`` that it leaves unchanged.

    The random value added at a cell lies in [-k, k]; k is the relief of the local elevation
    class (``relief``, default CLASS_RELIEF) at the 640 m reference spacing, shrinking by
    2**-roughness per level.
    """
    size = 2 ** n + 1
    step = network_step(n)
    dem = np.zeros((size, size), np.float32)
    dem[::step, ::step] = network
    # the generator's raw 64-bit words, read as two 32-bit uniforms each
    noise = rng.bit_generator.random_raw(size * size // 2 + 1).view(np.uint32)
    # random range at the first level, scaled from the reference spacing
    scale0 = (step * CELLSIZE / REFERENCE_SPACING) ** roughness
    _diamond_square(dem, step, scale0, roughness, noise, relief_table(relief))
    return dem


@njit(cache=True)
def _thresholds(values, lo, hi, targets, bins):
    """Values below which a share ``targets[j]`` of ``values`` lies (histogram, refined
    linearly inside the bin)."""
    flat = values.ravel()
    inv = bins / (hi - lo) if hi > lo else 1.0
    width = 1.0 / inv
    hist = np.zeros(bins + 1, np.int64)
    for i in range(flat.size):
        hist[int((flat[i] - lo) * inv)] += 1
    targets = targets * flat.size
    out = np.empty(targets.size)
    cum = 0
    j = 0
    for b in range(bins + 1):
        while j < targets.size and cum + hist[b] >= targets[j]:
            frac = (targets[j] - cum) / hist[b] if hist[b] > 0 else 0.0
            out[j] = lo + (b + frac) * width
            j += 1
        cum += hist[b]
    while j < targets.size:
        out[j] = hi
        j += 1
    return out


@njit(cache=True)
def _piecewise_linear(values, xs, ys):
    """Map ``values`` through the increasing knots (xs, ys), clamped at both ends."""
    m = xs.size
    slope = np.empty(m - 1, np.float32)
    for j in range(m - 1):
        slope[j] = (ys[j + 1] - ys[j]) / (xs[j + 1] - xs[j])
    x = xs.astype(np.float32)
    y = ys.astype(np.float32)
    out = np.empty_like(values)
    flat = values.ravel()
    res = out.ravel()
    for i in range(flat.size):
        v = min(max(flat[i], x[0]), x[m - 1])
        j = 0
        while j < m - 2 and v > x[j + 1]:
            j += 1
        res[i] = y[j] + slope[j] * (v - x[j])
    return out


def fit_targets(shares: dict[str, float]) -> np.ndarray:
    """Class shares to fit: the requested ones, with each empty class between two requested
    ones given a band of MIN_INTERIOR_SHARE, taken from the others in proportion."""
    p = np.array([shares.get(c, 0.0) for c in CLASS_NAMES], float)
    p = p / p.sum()
    nz = np.flatnonzero(p > 0)
    interior = np.zeros(p.size, bool)
    interior[nz[0] + 1:nz[-1]] = True
    band = np.where(interior, np.maximum(MIN_INTERIOR_SHARE - p, 0.0), 0.0)
    return p * (1.0 - band.sum()) + band


def fit_elevation_classes(dem: np.ndarray, shares: dict[str, float]) -> np.ndarray:
    """Monotone height mapping so that each elevation class holds its requested share."""
    p = fit_targets(shares)
    nz = np.flatnonzero(p > 0)
    first, last = nz[0], nz[-1]
    bounds = [ELEVATION_CLASSES[c] for c in CLASS_NAMES]
    lo_v, hi_v = float(dem.min()), float(dem.max())
    # boundaries between the lowest and the highest requested class, placed from a regular
    # sample of about 2**16 cells: well inside the 2-point tolerance, and O(sample) fast
    cut = list(range(first, last))
    stride = max(1, int(np.sqrt(dem.size / 65536)))
    targets = np.array([p[: i + 1].sum() for i in cut])
    q = _thresholds(dem[::stride, ::stride], lo_v, hi_v, targets, 8192) if cut else np.empty(0)
    lo_c, hi_c = bounds[first][0], bounds[last][1]
    if cut:
        b = np.array([bounds[i][1] for i in cut])
        xs = np.concatenate([[lo_v], q, [hi_v]])
        ys = np.concatenate([[min(max(b[0] - (q[0] - lo_v), lo_c), b[0])], b,
                             [max(min(b[-1] + (hi_v - q[-1]), hi_c), b[-1])]])
    else:
        xs = np.array([lo_v, hi_v])
        y0, y1 = max(lo_v, lo_c), min(hi_v, hi_c)
        if y1 <= y0:  # a field outside its class: compress it into the middle of the class
            mid = 0.5 * (lo_c + hi_c)
            half = min(0.5 * (hi_v - lo_v), 0.45 * (hi_c - lo_c))
            y0, y1 = mid - half, mid + half
        ys = np.array([y0, y1])
    keep = np.concatenate([[True], np.diff(xs) > 0])  # knots must increase
    if keep.sum() < 2:  # a flat field
        return np.full_like(dem, ys[0])
    return _piecewise_linear(dem, xs[keep], ys[keep])


def class_shares(dem: np.ndarray) -> dict[str, float]:
    """Share of the DEM's cells in each elevation class (the top class is closed above)."""
    edges = np.array([ELEVATION_CLASSES[c][1] for c in CLASS_NAMES[:-1]])
    counts = np.bincount(np.searchsorted(edges, dem.ravel(), side="right"), minlength=len(CLASS_NAMES))
    return {c: float(counts[i]) / dem.size for i, c in enumerate(CLASS_NAMES)}


def artificial_dem(shares: dict[str, float], n: int, roughness: float,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The ADTM: (DEM float32 in m, the 9 x 9 network as it stands in the DEM)."""
    network = network_elevations(shares, rng)
    raw = midpoint_displacement(network, n, roughness, rng)
    dem = fit_elevation_classes(raw, shares)
    step = network_step(n)
    return dem, dem[::step, ::step].copy()


def fbm(shape: tuple[int, int], roughness: float, rng: np.random.Generator) -> np.ndarray:
    """Plain random midpoint displacement (NLMpy's ``mpd``): a fractal field in [0, 1] of
    ``shape``, from random corners, random range shrinking by 2**-roughness per level."""
    n = max(1, int(np.ceil(np.log2(max(shape) - 1)))) if max(shape) > 2 else 1
    size = 2 ** n + 1
    field = np.zeros((size, size), np.float32)
    field[::size - 1, ::size - 1] = rng.random((2, 2))
    noise = rng.bit_generator.random_raw(size * size // 2 + 1).view(np.uint32)
    flat = np.ones(1, np.float32)
    _diamond_square(field, size - 1, 1.0, roughness, noise, flat)
    field = field[: shape[0], : shape[1]]
    lo, hi = field.min(), field.max()
    return (field - lo) / (hi - lo) if hi > lo else np.zeros(shape, np.float32)
