"""Calibration against real land cover (the report's steps 4-5): tune the controllers,
intervals and patch sizes so that generated landscapes with a real window's shares have that
window's class metrics (engine.landmetrics).

1. A real land-cover grid (GeoTIFF or ESRI ASCII, projected, in metres) is reclassified to the
   nine land uses by a class table (default: NLCD, engine/data/nlcd_classes.json).
2. It is cut into windows of ``window_m`` (5 km). The grid's longer axis is split in two: the
   windows of the first half tune, those of the second half (no cell in common) are held out
   to judge the result.
3. Per window, a spec with the window's shares is generated (n = 8: 257 cells of 20 m, 5.14 km),
   resampled by nearest neighbour to the real grid's cell size and cut to the window's size,
   so that both are measured at one cell size and extent (cell size shapes edges and the
   smallest patches even in per-area metrics).
4. The objective: the mean relative error |generated - real| / real over windows, classes with
   at least MIN_SHARE of the window, and the five metrics (each error capped at ERROR_CAP so
   that one wild value does not steer the search). Each window keeps one generator seed for the
   whole search (common random numbers: the objective is deterministic and differences between
   candidates are not noise).
5. The optimiser: scipy's differential evolution. No new dependency; the parameters are a
   handful of bounded continuous ones (and integer ``min_neighbours``, which it handles by
   ``integrality``); it needs no gradient of an objective that is piecewise constant in the
   parameters; it is deterministic with a seed; the defaults enter as one member of the first
   population, so the result is never worse than them on the tuning windows.

Tuned per land use of at least MIN_SHARE (mean over the tuning windows), except water (placed
by the hydrology, engine.water, not by the controllers) and the largest land use (the filler
takes what the others leave): ``patch_ha`` (how many patches it starts from), the weights of
``neighbours`` (compact patches) and ``site`` (ragged, fractal patches) and ``min_neighbours``
(the CA's rule). The result is {"controllers": ..., "intervals": ...}, which merges into a spec.
"""
from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError, SpecError
from .landmetrics import METRICS, class_metrics
from .landscape import generate
from .landuse import CODES, KEYS
from .spec import CELLSIZE, DEFAULT_CONTROLLERS, DEFAULT_INTERVALS, Plan, parse_spec

MIN_SHARE = 0.01          # a class's metrics count where it holds 1 % of the window or more
ERROR_CAP = 2.0           # relative errors beyond 200 % count as 200 % in the objective
WINDOW_M = 5000.0
DEFAULT_ELEVATION = {"lowland": 0.4, "hills": 0.6}   # the shares' terrain, when the user gives none
UNTUNED = ("water_bodies",)
#: The default budget: POPSIZE x (4 x tuned land uses) candidates per generation, MAXITER
#: generations after the first, each candidate one n = 8 landscape per tuning window (about
#: 0.07 s each on one core): 512 candidates for four tuned uses, 145 s on a busy 2-core machine.
POPSIZE, MAXITER, TUNE_WINDOWS = 2, 15, 4
#: The smallest bound of patch_ha, 2 cells of 20 m: NLCD's Augusta asks for patches of about
#: 1 ha and less. (The generator grows patches of a few ha and less as NW-SE streaks, which the
#: five metrics do not see: landmetrics.diagonal_bias does. See the README.)
MIN_PATCH_HA = 0.05
#: Bounds of the tuned parameters (log10 ha for patch_ha).
BOUNDS = {"patch_ha": (math.log10(MIN_PATCH_HA), math.log10(500.0)), "neighbours": (0.0, 8.0),
          "site": (0.0, 8.0), "min_neighbours": (0, 5)}
PARAMS = tuple(BOUNDS)
CODE_LIST = [CODES[k] for k in KEYS]


# --- the real grid --------------------------------------------------------------------------

def load_classes(path: str | Path | None = None) -> dict[int, str]:
    """A class table: real class code -> land-use key. JSON ({"classes": {"11": "water_bodies"}}
    or a flat object) or CSV (code,land_use; a header row is skipped). Default: NLCD."""
    if path is None:
        text, suffix = (resources.files("engine").joinpath("data/nlcd_classes.json").read_text("utf-8"),
                        ".json")
    else:
        path = Path(path)
        try:
            text, suffix = path.read_text("utf-8"), path.suffix.lower()
        except OSError as e:
            raise InputError(("--classes", f"{path}: cannot read it ({e.strerror or e})")) from None
    try:
        if suffix == ".csv":
            rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].startswith("#")]
            table = {r[0].strip(): r[1].strip() for r in rows if r[0].strip().lstrip("-").isdigit()}
        else:
            data = json.loads(text)
            table = data.get("classes", data) if isinstance(data, dict) else None
            if not isinstance(table, dict):
                raise ValueError("a JSON object of code -> land use")
            table = {k: v for k, v in table.items() if not k.startswith("_")}
        out = {int(k): str(v) for k, v in table.items()}
    except (ValueError, IndexError) as e:
        raise InputError(("--classes", f"not a class table ({e})")) from None
    bad = sorted({v for v in out.values() if v not in CODES})
    if bad or not out:
        raise InputError(("--classes", f"unknown land use(s) {', '.join(bad)}; expected {', '.join(KEYS)}"
                          if bad else "no class in the table"))
    return out


def read_landcover(path: str | Path, classes: dict[int, str]) -> tuple[np.ndarray, float]:
    """The grid as land-use codes (uint8; 0 = no data or a class not in the table) and its
    cell size (m)."""
    import rasterio
    try:
        with rasterio.open(path) as ds:
            values = ds.read(1, masked=True)
            crs, res = ds.crs, ds.res
    except rasterio.errors.RasterioIOError as e:
        raise InputError(("--landcover", f"{path}: cannot read it as a grid ({e})")) from None
    if crs is not None and not crs.is_projected:
        raise InputError(("--landcover", f"{path}: cells in degrees; reproject it to metres "
                                         "(gdalwarp -t_srs EPSG:3035 -tr 30 30)"))
    if abs(res[0] - res[1]) > 1e-6 * res[0]:
        raise InputError(("--landcover", f"{path}: cells of {res[0]:g} x {res[1]:g} m; square cells only"))
    top = int(values.max()) if values.count() else 0
    lut = np.zeros(max(max(classes), top, 0) + 1, np.uint8)
    for code, key in classes.items():
        if code >= 0:
            lut[code] = CODES[key]
    raw = np.asarray(values.filled(0)).astype(np.int64)
    grid = np.where((raw >= 0) & ~np.ma.getmaskarray(values), lut[np.clip(raw, 0, lut.size - 1)], 0)
    return grid.astype(np.uint8), float(res[0])


@dataclass
class Window:
    """A window of the real grid: where it is, its land uses, its shares and metrics."""
    row: int
    col: int
    grid: np.ndarray
    shares: dict[str, float]
    metrics: np.ndarray           # (9, 5), KEYS x METRICS
    counted: np.ndarray           # (9,) bool: classes of at least MIN_SHARE
    seed: int = 0


def windows(grid: np.ndarray, cellsize: float,
            window_m: float = WINDOW_M) -> tuple[list[Window], list[Window]]:
    """The tuning and the held-out windows: the grid's longer axis split in halves, in each
    half windows at a stride of half a window (only those without no-data cells)."""
    size = int(round(window_m / cellsize))
    axis = 0 if grid.shape[0] >= grid.shape[1] else 1
    half = grid.shape[axis] // 2
    if min(half, grid.shape[1 - axis]) < size:
        raise InputError(("--landcover", f"the grid is {grid.shape[0]} x {grid.shape[1]} cells "
                                         f"of {cellsize:g} m: "
                                         f"it needs two windows of {window_m / 1000:g} km ({size} cells) "
                                         "side by side"))
    parts = []
    for lo, hi in ((0, half), (half, grid.shape[axis])):
        spans = [(lo, hi), (0, grid.shape[1 - axis])]
        if axis == 1:
            spans.reverse()
        starts = [_starts(a, b, size) for a, b in spans]
        found = []
        for r in starts[0]:
            for c in starts[1]:
                win = grid[r:r + size, c:c + size]
                if win.all():
                    found.append(_window(r, c, win, cellsize))
        parts.append(found)
    if not parts[0] or not parts[1]:
        raise InputError(("--landcover", "every window holds no-data cells (or classes not in the table)"))
    return parts[0], parts[1]


def _starts(lo: int, hi: int, size: int) -> list[int]:
    k = max(1, math.ceil((hi - lo - size) / (size // 2)) + 1)
    return sorted({int(round(v)) for v in np.linspace(lo, hi - size, k)})


def _window(r: int, c: int, win: np.ndarray, cellsize: float) -> Window:
    counts = np.bincount(win.ravel(), minlength=10)[1:10]
    shares = {k: float(counts[CODES[k] - 1]) / win.size for k in KEYS}
    counted = np.array([shares[k] >= MIN_SHARE for k in KEYS])
    return Window(r, c, win, shares, class_metrics(win, cellsize, CODE_LIST), counted)


def spread(items: list, count: int | None) -> list:
    """At most ``count`` of ``items``, evenly spread over them."""
    if count is None or count >= len(items):
        return list(items)
    return [items[i] for i in np.round(np.linspace(0, len(items) - 1, count)).astype(int)]


# --- generated windows and the error -------------------------------------------------------

def generated_window(overrides: dict, win: Window, cellsize: float, n: int, elevation: dict,
                     seed: int) -> np.ndarray:
    """The baseline of a landscape with the window's shares, at the real grid's cell size and
    the window's extent (nearest neighbour, the centre kept)."""
    spec = parse_spec({"region": "CALIBRATE", "n": n, "seed": seed, "elevation": elevation,
                       "scenarios": {"baseline": win.shares}, **overrides})
    lu = generate(spec).baseline.landuse
    size = win.grid.shape[0]
    cells = int(lu.shape[0] * CELLSIZE // cellsize)
    if cells < size:
        raise InputError(("--n", f"n = {n} makes {lu.shape[0] * CELLSIZE / 1000:g} km, less than the "
                                 f"{size * cellsize / 1000:g} km window"))
    idx = np.minimum(((np.arange(cells) + 0.5) * cellsize / CELLSIZE).astype(np.int64), lu.shape[0] - 1)
    off = (cells - size) // 2
    idx = idx[off:off + size]
    return lu[np.ix_(idx, idx)]


def relative_errors(generated: np.ndarray, win: Window) -> np.ndarray:
    """(classes counted, 5): |generated - real| / real; a class the generator lacks is 100 % off."""
    real = win.metrics[win.counted]
    gen = generated[win.counted]
    err = np.abs(gen - real) / np.abs(real)
    return np.where(np.isnan(err), 1.0, err)


def window_errors(overrides: dict, wins: list[Window], cellsize: float, n: int,
                  elevation: dict) -> list[np.ndarray]:
    return [relative_errors(class_metrics(generated_window(overrides, w, cellsize, n, elevation, w.seed),
                                          cellsize, CODE_LIST), w) for w in wins]


def summary(errors: list[np.ndarray]) -> dict:
    """Median relative error over every (window, class, metric), and per metric."""
    stacked = np.concatenate(errors)
    return {"median": round(float(np.median(stacked)), 4),
            **{m: round(float(np.median(stacked[:, i])), 4) for i, m in enumerate(METRICS)}}


# --- the parameters ---------------------------------------------------------------------------

@dataclass
class Space:
    """The tuned parameters: PARAMS for each land use of ``keys``."""
    keys: list[str]
    min_patch_ha: float = MIN_PATCH_HA

    @property
    def bounds(self) -> list[tuple[float, float]]:
        lowest = {**BOUNDS, "patch_ha": (math.log10(self.min_patch_ha), BOUNDS["patch_ha"][1])}
        return [lowest[p] for _ in self.keys for p in PARAMS]

    @property
    def integrality(self) -> np.ndarray:
        return np.array([p == "min_neighbours" for _ in self.keys for p in PARAMS])

    def defaults(self) -> np.ndarray:
        out = []
        for k in self.keys:
            iv, w = DEFAULT_INTERVALS[k], DEFAULT_CONTROLLERS[k]
            out += [math.log10(iv["patch_ha"]), w["neighbours"], w["site"], iv["min_neighbours"] or 0]
        lo, hi = np.array(self.bounds).T
        return np.clip(np.array(out, float), lo, hi)

    def overrides(self, x) -> dict:
        """{"controllers": ..., "intervals": ...} of a parameter vector (rounded: a file a
        person reads)."""
        controllers, intervals = {}, {}
        for i, k in enumerate(self.keys):
            ha, nb, site, mn = x[i * len(PARAMS):(i + 1) * len(PARAMS)]
            controllers[k] = {"neighbours": round(float(nb), 3), "site": round(float(site), 3)}
            intervals[k] = {"patch_ha": float(f"{10 ** ha:.3g}"), "min_neighbours": int(round(mn))}
        return {"controllers": controllers, "intervals": intervals}


def tuned_keys(wins: list[Window]) -> list[str]:
    mean = {k: float(np.mean([w.shares[k] for w in wins])) for k in KEYS}
    filler = max(KEYS, key=lambda k: mean[k])
    return [k for k in KEYS if mean[k] >= MIN_SHARE and k != filler and k not in UNTUNED]


# --- calibration ------------------------------------------------------------------------------

@dataclass
class Result:
    overrides: dict                       # {"controllers": ..., "intervals": ...}
    tuned: list[str]
    windows: dict                         # tuning and held-out window corners
    default: dict                         # summary() of the defaults on the held-out windows
    calibrated: dict                      # summary() of the result on the held-out windows
    tuning: dict                          # the same two on the tuning windows
    evaluations: int
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)


def calibrate(grid: np.ndarray, cellsize: float, *, seed: int = 0, n: int = 8, window_m: float = WINDOW_M,
              elevation: dict | None = None, popsize: int = POPSIZE, maxiter: int = MAXITER,
              tune_windows: int | None = TUNE_WINDOWS, test_windows: int | None = None,
              min_patch_ha: float = MIN_PATCH_HA,
              progress: Callable[[int, int], None] | None = None) -> Result:
    """Tune the generator to the real ``grid`` (land-use codes, 0 = no data). ``popsize`` x
    the number of parameters candidates per generation, ``maxiter`` generations, each
    candidate one landscape per tuning window. ``progress(done, total)`` after each candidate."""
    import time

    from scipy.optimize import differential_evolution
    start = time.perf_counter()
    if not MIN_PATCH_HA <= min_patch_ha < 10 ** BOUNDS["patch_ha"][1]:
        raise InputError(("--min-patch-ha", f"must be {MIN_PATCH_HA:g} ha or more and under "
                                            f"{10 ** BOUNDS['patch_ha'][1]:g} ha"))
    elevation = dict(elevation or DEFAULT_ELEVATION)
    tune_all, test_all = windows(grid, cellsize, window_m)
    if (2 ** n + 1) * CELLSIZE < tune_all[0].grid.shape[0] * cellsize:
        raise InputError(("--n", f"n = {n} makes {(2 ** n + 1) * CELLSIZE / 1000:g} km landscapes, less than "
                                 f"the {window_m / 1000:g} km window"))
    tune, test = spread(tune_all, tune_windows), spread(test_all, test_windows)
    for stream, wins in ((1, tune), (2, test)):  # held-out seeds do not hang on the tuning's
        for w, s in zip(wins, np.random.SeedSequence([seed, stream]).generate_state(len(wins), np.uint64)):
            w.seed = int(s >> np.uint64(1))
    try:  # a bad --elevation now, not in the first candidate
        Plan(parse_spec({"region": "CALIBRATE", "n": n, "elevation": elevation,
                         "scenarios": {"baseline": tune[0].shares}}))
    except SpecError as e:
        raise InputError([(f"--elevation ({f})" if f.startswith("elevation") else f, r)
                          for f, r in e.problems]) from None
    space = Space(tuned_keys(tune), min_patch_ha)
    if not space.keys:
        raise InputError(("--landcover", "no land use but the largest holds 1 % of the windows: "
                                         "nothing to tune"))
    total = popsize * len(space.bounds) * (maxiter + 1)
    done = [0]

    def objective(x) -> float:
        errs = window_errors(space.overrides(x), tune, cellsize, n, elevation)
        done[0] += 1
        if progress:
            progress(min(done[0], total), total)
        return float(np.mean(np.minimum(np.concatenate(errs), ERROR_CAP)))

    x0 = space.defaults()
    res = differential_evolution(objective, space.bounds, seed=seed, popsize=popsize, maxiter=maxiter,
                                 polish=False, init="latinhypercube", x0=x0, integrality=space.integrality,
                                 updating="immediate", tol=0.0)
    best = space.overrides(res.x)
    defaults: dict = {}   # the spec's defaults, untouched
    if progress:
        progress(total, total)
    return Result(
        overrides=best, tuned=space.keys,
        windows={"size_cells": tune[0].grid.shape[0], "cellsize": cellsize,
                 "tuning": [[w.row, w.col] for w in tune], "held_out": [[w.row, w.col] for w in test]},
        default=summary(window_errors(defaults, test, cellsize, n, elevation)),
        calibrated=summary(window_errors(best, test, cellsize, n, elevation)),
        tuning={"default": summary(window_errors(defaults, tune, cellsize, n, elevation)),
                "calibrated": summary(window_errors(best, tune, cellsize, n, elevation))},
        evaluations=int(res.nfev), seconds=round(time.perf_counter() - start, 1))


def result_report(r: Result) -> dict:
    """What a calibration found, for a person: the median relative errors (all and per metric)
    of the defaults and of the result, on the held-out and the tuning windows."""
    return {"tuned_land_uses": r.tuned, "windows": r.windows, "evaluations": r.evaluations,
            "seconds": r.seconds, "held_out": {"default": r.default, "calibrated": r.calibrated},
            "tuning": r.tuning, "result": r.overrides}


# --- using the result -------------------------------------------------------------------------

OVERRIDE_FIELDS = ("controllers", "intervals")


def merge_overrides(spec, overrides: dict, field: str = "controllers"):
    """``spec`` with a calibration's {"controllers": ..., "intervals": ...} merged in, per land
    use and per key (the file's values win). REST and SOAP users put the same two fields into
    the spec they send."""
    if not isinstance(overrides, dict) or set(overrides) - set(OVERRIDE_FIELDS):
        extra = (", ".join(sorted(set(overrides) - set(OVERRIDE_FIELDS)))
                 if isinstance(overrides, dict) else "")
        raise InputError((field, "a JSON object with only controllers and intervals"
                                 + (f"; not {extra}" if extra else "")))
    data = spec.model_dump(mode="json", exclude_unset=True)  # unset stays unset: defaults hold
    for section in OVERRIDE_FIELDS:
        given = overrides.get(section) or {}
        if not isinstance(given, dict) or not all(isinstance(v, dict) for v in given.values()):
            raise InputError((f"{field}.{section}", "an object of land use -> {key: value}"))
        merged = {k: dict(v) for k, v in (data.get(section) or {}).items()}
        for key, values in given.items():
            merged.setdefault(key, {}).update(values)
        data[section] = merged
    try:
        return parse_spec(data)
    except SpecError as e:  # it names the spec's field; say where the value came from
        raise SpecError([(f"{field} ({f})", r) for f, r in e.problems]) from None
