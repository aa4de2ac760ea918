"""Measures of a DEM as a hydrologist or geomorphologist would take them, the same for generated
and real terrain: the landscape report, the tests and the benchmark table against real DEMs.

- slope (Horn, degrees): median, p90, the share above 60 deg;
- closed depressions: cells a priority-flood fill from the grid's edge raises (water cells not
  counted), their share and mean depth;
- drainage-area exceedance exponent: P(A >= a) ~ a^-beta for D8 areas a of 0.02-1 km² (real
  river networks: beta ~ 0.4-0.6; a surface of random bumps drains in many small parallel
  basins and gives more);
- lattice artefacts: row/column parity of roughness, roughness at network nodes, and the
  grain (the axes' and diagonals' share of the fine detail's gradient directions).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.ndimage import gaussian_filter, uniform_filter

from .hydrology import Flow, depressions, priority_flood
from .suitability import slope_degrees

EXCEEDANCE_RANGE_KM2 = (0.02, 1.0)


def slope_stats(dem: np.ndarray, cellsize: float, mask: np.ndarray | None = None,
                slope: np.ndarray | None = None) -> dict[str, float]:
    """Median, 90th percentile and share over 60 degrees of the slope; ``slope``: the DEM's
    slope_degrees when already known (not computed twice)."""
    s = slope_degrees(np.asarray(dem, np.float32), float(cellsize)) if slope is None else slope
    if mask is not None:
        s = s[mask]
    if s.size == 0:
        return {"median": 0.0, "p90": 0.0, "over_60": 0.0}
    return {
        "median": float(np.median(s)),
        "p90": float(np.percentile(s, 90)),
        "over_60": float(np.mean(s > 60.0)),
    }


def depression_stats(dem: np.ndarray, water: np.ndarray | None = None) -> dict[str, float]:
    """Share of cells in closed depressions and their mean depth (m). Without a cell that has
    no lower neighbour (edge and water cells aside) there is no depression: then the fill is
    not needed."""
    if not _has_pits(np.asarray(dem, np.float32), np.zeros(dem.shape, bool) if water is None else water):
        return {"share": 0.0, "mean_depth": 0.0}
    mask, depth = depressions(dem, water)
    share = float(mask.mean())
    return {"share": share, "mean_depth": float(depth[mask].mean()) if mask.any() else 0.0}


@njit(cache=True)
def _has_pits(z, water):
    rows, cols = z.shape
    for r in range(1, rows - 1):
        for c in range(1, cols - 1):
            if water[r, c]:
                continue
            v = z[r, c]
            low = False
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    if z[r + dr, c + dc] < v:
                        low = True
            if not low:
                return True
    return False


def strict_flow(dem: np.ndarray, cellsize: float) -> Flow:
    """D8 flow of the DEM with its depressions filled and flats given a slight gradient (the
    usual way to route water over a real DEM)."""
    filled = priority_flood(np.asarray(dem, np.float32), True, np.empty((0, 0), np.bool_))
    return Flow(filled, cellsize)


def exceedance_exponent(
    dem: np.ndarray,
    cellsize: float,
    flow: Flow | None = None,
    range_km2: tuple[float, float] = EXCEEDANCE_RANGE_KM2,
    lakes: np.ndarray | None = None,
) -> float:
    """beta of P(A >= a) ~ a^-beta over all cells but lakes (a lake's flat surface is no
    drainage network; its rivers are), least squares in log-log over ``range_km2``."""
    flow = flow or strict_flow(dem, cellsize)
    area = flow.area if lakes is None else flow.area[~lakes.ravel()]
    a = np.sort(area) / 1e6
    lo, hi = range_km2
    pts = np.geomspace(lo, hi, 16)
    p = 1.0 - np.searchsorted(a, pts, side="left") / a.size
    ok = p > 0
    slope = np.polyfit(np.log(pts[ok]), np.log(p[ok]), 1)[0]
    return float(-slope)


def _residual(dem: np.ndarray) -> np.ndarray:
    """|z - mean of its 8 neighbours| of the interior cells."""
    z = np.asarray(dem, np.float64)
    ring = (uniform_filter(z, 3, mode="nearest") * 9 - z) / 8
    return np.abs(z - ring)[1:-1, 1:-1]


def row_parity(dem: np.ndarray) -> float:
    """Roughness of odd over even rows and columns, the larger ratio minus 1 (0: no parity)."""
    res = _residual(dem)  # res[0] is row 1
    rows = res.mean(axis=1)
    cols = res.mean(axis=0)
    out = 0.0
    for v in (rows, cols):
        odd, even = v[0::2].mean(), v[1::2].mean()
        if min(odd, even) > 0:
            out = max(out, max(odd, even) / min(odd, even) - 1.0)
    return float(out)


def node_outliers(dem: np.ndarray, step: int) -> float:
    """Median roughness at the cells every ``step`` (the network nodes) over the median
    roughness of all cells (medians: channels make roughness heavy-tailed, and a few dozen
    nodes would make a mean ratio mostly noise)."""
    res = _residual(dem)
    nodes = res[step - 1 :: step, step - 1 :: step]
    m = float(np.median(res))
    return float(np.median(nodes) / m) if m > 0 else 1.0


def grain(dem: np.ndarray, sigma: float = 1.5) -> float:
    """Lattice grain: the four-fold harmonic of the gradient directions of the DEM's fine
    detail (less a Gaussian of ``sigma`` cells), weighted by gradient²: 0 when no direction is
    preferred, 1 when every gradient runs along the axes (or all along the diagonals). A
    grid's axes and diagonals show here; a valley network does not (real DEMs: under 0.08)."""
    z = np.asarray(dem, np.float64)
    hp = z - gaussian_filter(z, sigma, mode="nearest")
    gy, gx = np.gradient(hp)
    w = gx * gx + gy * gy
    total = w.sum()
    if total <= 0:
        return 0.0
    return float(np.abs((w * np.exp(4j * np.arctan2(gy, gx))).sum()) / total)


def terrain_metrics(
    dem: np.ndarray,
    cellsize: float,
    water: np.ndarray | None = None,
    step: int | None = None,
    lakes: np.ndarray | None = None,
) -> dict[str, float]:
    """Every measure above for one DEM (a generated tile or a real window); ``water`` cells are
    not counted as depressions, ``lakes`` not in the drainage statistics."""
    s = slope_stats(dem, cellsize)
    d = depression_stats(dem, water)
    out = {
        "slope_median": s["median"],
        "slope_p90": s["p90"],
        "slope_over_60": s["over_60"],
        "depression_share": d["share"],
        "depression_depth": d["mean_depth"],
        "exceedance_exponent": exceedance_exponent(dem, cellsize, lakes=lakes),
        "relief": float(dem.max() - dem.min()),
        "row_parity": row_parity(dem),
        "grain": grain(dem),
    }
    if step:
        out["node_roughness"] = node_outliers(dem, step)
    return out


def class_moves(
    dem: np.ndarray, requested: dict[str, float] | None, targets: dict[str, float] | None
) -> dict:
    """Elevation-class shares that moved from the request (over 0.5 points): transitions the
    terrain added and what the remap could not hold."""
    from .terrain import class_shares

    got = class_shares(dem)
    if not requested:
        return {}
    out = {}
    for c, share in got.items():
        want = requested.get(c, 0.0)
        if abs(share - want) > 0.005:
            out[c] = {
                "requested": round(want, 4),
                "realized": round(share, 4),
                **({"fitted": round(targets[c], 4)} if targets else {}),
            }
    return out


def terrain_report(
    dem: np.ndarray, cellsize: float, water, terrain, requested: dict[str, float] | None,
    slope: np.ndarray | None = None,
) -> dict:
    """The report's terrain section: drainage, rivers, lakes, slopes, shares that moved
    (``slope``: slope_degrees of ``dem``, when the caller has it)."""
    mask = None if water is None else water.mask
    s = slope_stats(dem, cellsize, slope=slope)
    d = depression_stats(dem, mask)
    out = {
        "closed_depression_share": round(d["share"], 5),
        "closed_depression_mean_depth_m": round(d["mean_depth"], 3),
        "slope_deg": {
            "median": round(s["median"], 2),
            "p90": round(s["p90"], 2),
            "over_60": round(s["over_60"], 5),
        },
        "main_river_km": round(water.main_river_km, 3) if water is not None else None,
        "river_cells": int(water.river.sum()) if water is not None and water.river is not None else 0,
        "lakes": [
            {
                "level_m": round(lk.level, 2),
                "cells": lk.cells,
                "ha": round(lk.cells * cellsize**2 / 1e4, 2),
                "row": lk.row,
                "col": lk.col,
            }
            for lk in (water.lake_list if water is not None else [])
        ],
        "shares_moved": class_moves(dem, requested, terrain.targets if terrain else None),
    }
    if terrain is not None:
        out["transition_share"] = round(terrain.transition_share, 4)
        out["valley_scale"] = round(terrain.valley_scale, 3)
    return out
