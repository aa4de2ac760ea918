"""generate(spec) -> Landscape: the one entry point that ties terrain, suitability,
distribution and policy together.

Data flow: spec -> terrain (DEM) -> developing centres and characteristics -> baseline
distribution -> roads -> policy cases (roads kept) -> report. Grids and views are made from the Landscape.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from . import __version__
from .dem_metrics import terrain_report
from .distribute import distribute_baseline, distribute_subs, field_ids, largest_remainder, sieve_baseline
from .errors import GridError
from .grids import Header, lower_left
from .landuse import CODES, KEYS, LAND_USES, ROAD_CODE, SUB_BY_CODE, SUB_LAND_USES
from .notes import Note, texts
from .policy import derive_policy, hold_printed, river_order, rule_warnings
from .roads import Roads, lay_roads, road_network
from .spec import CELLSIZE, DIRECTIONS, ELEVATION_CLASSES, LandscapeSpec, Plan, spec_key
from .suitability import Suitability, characteristics, default_centre_count, developing_centres, slope_degrees
from .terrain import artificial_dem, class_shares, network_step
from .water import Water, place_water


@dataclass
class Scenario:
    """One land-use map of a landscape: the baseline or a policy case."""
    name: str
    landuse: np.ndarray          # uint8 (rows, cols), codes of engine.landuse (1..9)
    sub: np.ndarray              # uint16 (rows, cols), sub-land-use codes (parent * 100 + i)
    changes: np.ndarray | None   # uint8, 0 unchanged else from * 10 + to; None for the baseline
    requested_cells: dict[str, int] = field(default_factory=dict)
    realized_cells: dict[str, int] = field(default_factory=dict)
    transitions: dict[str, dict[str, int]] | None = None


@dataclass
class Landscape:
    """A generated (or imported) landscape. Row 0 is the northern edge, column 0 the western.

    Cell (r, c) has its centre at x = xll + (c + 0.5) * cellsize,
    y = yll + (rows - r - 0.5) * cellsize, in ETRS89-LAEA (EPSG:3035) metres.
    """
    spec: LandscapeSpec
    key: str                     # stable id: hash of the normalised spec and the version
    dem: np.ndarray              # float32 (rows, cols), metres above sea level
    scenarios: dict[str, Scenario]   # "baseline" first, then the policy cases in spec order
    centres: np.ndarray          # int32 (k, 2): (row, col) of the developing centres
    xll: float
    yll: float
    lat: float                   # centre of the landscape, WGS84 degrees (for the sun)
    lon: float
    tree_line: float             # m
    cellsize: float = CELLSIZE
    report: dict = field(default_factory=dict)
    water: Water | None = None   # rivers and lakes as placed (None: water from a baseline grid)
    roads: Roads | None = None   # the road network as laid (None: land use from a baseline grid)

    @property
    def shape(self) -> tuple[int, int]:
        return self.dem.shape

    @property
    def nbytes(self) -> int:
        """Bytes of its grids: what keeping it in memory costs (the store's memo is bounded by it)."""
        grids = [self.dem, self.centres]
        if self.roads is not None:
            grids += [self.roads.mask, self.roads.path, self.roads.order]
        for sc in self.scenarios.values():
            grids += [sc.landuse, sc.sub] + ([sc.changes] if sc.changes is not None else [])
        return sum(g.nbytes for g in grids)

    @property
    def baseline(self) -> Scenario:
        return self.scenarios["baseline"]

    @property
    def policies(self) -> list[str]:
        return [s for s in self.scenarios if s != "baseline"]


# --- generation -----------------------------------------------------------------------------

@dataclass(frozen=True)
class ExternalGrids:
    """Grids from another model that replace the generated ones (the report's "part of a
    modelling system" mode): a DEM (m) and/or a baseline land-use grid (codes 1..9)."""
    dem: tuple[np.ndarray, Header] | None = None
    baseline: tuple[np.ndarray, Header] | None = None

    def digest(self) -> bytes:
        h = hashlib.sha256()
        for grid in (self.dem, self.baseline):
            if grid is not None:
                values, header = grid
                h.update(np.ascontiguousarray(values, np.float64).tobytes())
                h.update(repr(header).encode())
            h.update(b"|")
        return h.digest()


#: What an external DEM may hold (m): Earth's range, with a margin; anything beyond is not metres.
MIN_ELEVATION, MAX_ELEVATION = -11000.0, 9000.0

#: Independent random streams per stage, so that changing one stage never shifts another.
_STAGES = {"terrain": 1, "centres": 2, "baseline": 3, "subs": 4, "policy": 5, "site": 6, "jitter": 7}
#: Random part of static suitability: ragged, natural patch edges, and no ties.
JITTER = 0.04


def _rng(seed: int, stage: str, index: int = 0) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, _STAGES[stage], index]))


def generate(spec: LandscapeSpec, external: ExternalGrids | None = None) -> Landscape:
    """The landscape of ``spec``: DEM, baseline, every policy case, and the report."""
    external = external or ExternalGrids()
    given = external.dem or external.baseline  # a grid brings its own cell size
    plan = Plan(spec, external_dem=external.dem is not None, external_baseline=external.baseline is not None,
                cellsize=given[1].cellsize if given else CELLSIZE)
    notes: list[Note] = list(plan.notes)
    seed = spec.seed

    # 1. terrain
    dem, header_in, terrain = _terrain(plan, external, notes)
    rows, cols = dem.shape
    cellsize = plan.cellsize
    cells = rows * cols

    # 2. cell counts per scenario, by largest remainder
    base_grid = _baseline_grid(external, dem.shape)
    requested = {name: largest_remainder(shares, cells) for name, shares in plan.shares.items()}
    if base_grid is not None:
        grid_counts = {k: int(np.count_nonzero(base_grid == CODES[k])) for k in KEYS}
        if "baseline" in requested and requested["baseline"] != grid_counts:
            notes.append(Note("relaxation", "baseline: shares taken from the baseline grid; the spec's "
                                            "baseline shares are ignored"))
        requested["baseline"] = grid_counts

    # 2b. water first, where water collects (the DEM is levelled under lakes)
    water = None
    if base_grid is None:
        routing = terrain.routing if terrain else None
        water = place_water(dem, routing, requested["baseline"]["water_bodies"], cellsize)
        notes += water.notes

    # 3. developing centres and cell characteristics
    slope = slope_degrees(dem, cellsize)
    iso = plan.intervals["artificial_surfaces"].get("isoline")
    if iso is None:
        lo, hi = float(dem.min()), float(dem.max())
        iso = (lo, lo + 0.5 * (hi - lo))
    n_centres = spec.centres or default_centre_count(requested["baseline"]["artificial_surfaces"])
    centres, centre_notes = developing_centres(dem, slope, n_centres, iso, _rng(seed, "centres"))
    notes += centre_notes
    ch = characteristics(dem, slope, centres, cellsize, _rng(seed, "site"))
    jitter = _rng(seed, "jitter").random(dem.shape, dtype=np.float32) * np.float32(JITTER)
    suit = Suitability(ch, plan.controllers, DIRECTIONS, jitter)

    # 4. baseline
    if base_grid is None:
        base_lu = distribute_baseline(requested["baseline"], suit, centres, plan, _rng(seed, "baseline"),
                                      notes, water=water.mask)
        # 4b. roads between the centres and out of the tile, inside the artificial share
        roads = road_network(dem, slope, centres, base_lu == CODES["water_bodies"],
                             base_lu == CODES["artificial_surfaces"], spec.tree_line,
                             requested["baseline"]["artificial_surfaces"])
        base_lu, road_notes = lay_roads(base_lu, roads.mask, suit.static("artificial_surfaces"),
                                        CODES["artificial_surfaces"], CODES["water_bodies"])
        notes += roads.notes + road_notes
        # what the roads cut below its minimum mapping unit merges again (roads stay put)
        base_lu[roads.mask & (base_lu == CODES["artificial_surfaces"])] = _KEPT_ROAD  # hidden from it
        sieve_baseline(base_lu, suit, plan, fixed=(int(_KEPT_ROAD),))
        base_lu[base_lu == _KEPT_ROAD] = CODES["artificial_surfaces"]
    else:
        base_lu = base_grid
        roads = None
    fields = None
    if any(len(w) > 1 for sw in plan.sub_weights.values() for k, w in sw.items() if k != "forest"):
        fields = field_ids(dem.shape, _rng(seed, "subs"))
    base_sub = _with_roads(distribute_subs(base_lu, plan.sub_weights["baseline"], dem, fields),
                           roads, base_lu)
    scenarios = {"baseline": Scenario("baseline", base_lu, base_sub, None, requested["baseline"],
                                      _counts(base_lu))}
    warnings: list[str] = []

    # 5. policy cases
    orders: list[np.ndarray] = []  # where new water goes, computed once if a policy adds water

    def water_order() -> np.ndarray:
        if not orders:
            orders.append(river_order(dem, terrain.routing if terrain else None, cellsize, slope,
                                      plan.intervals["water_bodies"]["max_slope"] or 90.0,
                                      base_lu == CODES["water_bodies"]))
        return orders[0]

    cache: dict = {}  # what every policy case of this baseline shares
    derived: dict[int, tuple] = {}  # policies asking the same get the same map: derived once
    for name in plan.policies:
        if base_grid is None:  # shares printed as in the baseline keep their cells
            requested[name] = hold_printed(spec.scenarios["baseline"], spec.scenarios[name],
                                           requested["baseline"], requested[name], plan.shares[name],
                                           name, notes)
        warnings += rule_warnings(name, requested["baseline"], requested[name])
        # seeded by what the policy asks, so two policies asking the same get the same map
        asked = int.from_bytes(hashlib.sha256(repr(sorted(requested[name].items())).encode()).digest()[:8],
                               "little")
        if asked in derived:
            notes.append(Note("note", f"{name}: asks what {derived[asked][3]} asks: the same map"))
        else:
            derived[asked] = *derive_policy(base_lu, requested[name], suit, plan, _rng(seed, "policy", asked),
                                           name, notes, mode=spec.policy_mode,
                                           keep=_kept_roads(roads, base_lu.shape, requested[name]),
                                           water_order=water_order, cache=cache), name
        lu, changes, transitions = (derived[asked][0].copy(), derived[asked][1].copy(),
                                    {k: dict(v) for k, v in derived[asked][2].items()})
        subs = _with_roads(distribute_subs(lu, plan.sub_weights[name], dem, fields,
                                           keep=scenarios["baseline"].sub),
                           roads, lu)
        scenarios[name] = Scenario(name, lu, subs, changes, requested[name], _counts(lu), transitions)

    xll, yll = ((header_in.xllcorner, header_in.yllcorner) if header_in
                else lower_left(*plan.location, dem.shape, cellsize))
    ls = Landscape(spec=spec,
                   key=spec_key(spec, external.digest() if (external.dem or external.baseline) else b""),
                   dem=dem, scenarios=scenarios, centres=centres, xll=xll, yll=yll,
                   lat=plan.location[0], lon=plan.location[1], tree_line=spec.tree_line, cellsize=cellsize,
                   water=water, roads=roads)
    ls.report = build_report(ls, plan, notes, warnings, terrain)
    ls.report["terrain"] = terrain_report(ls.dem, cellsize, water, terrain, plan.elevation or None, slope)
    return ls


#: Grid value that hides laid road cells from the sieve after the roads (not a land-use code).
_KEPT_ROAD = np.uint8(10)


def _kept_roads(roads: Roads | None, shape, counts: dict[str, int]) -> np.ndarray | None:
    """The road cells a policy case keeps (never changes): all its artificial share holds,
    the most important links first (a policy with fewer artificial cells than roads keeps the
    main roads)."""
    if roads is None or roads.order.size == 0:
        return None
    keep = np.zeros(shape, bool)
    keep.ravel()[roads.order[:counts["artificial_surfaces"]]] = True
    return keep


def _with_roads(sub: np.ndarray, roads: Roads | None, lu: np.ndarray) -> np.ndarray:
    """The sub-land-use map with road cells (still artificial) as ROAD_CODE."""
    if roads is not None:
        sub[roads.mask & (lu == CODES["artificial_surfaces"])] = ROAD_CODE
    return sub


def _terrain(plan, external: ExternalGrids, notes: list[Note]):
    if external.dem is None:
        n, header = plan.spec.n, None
        if external.baseline is not None:  # generate the DEM to fit the land-use grid
            values, header = external.baseline
            _check_codes(values)
            n = _grid_n(values.shape)
            if n != plan.spec.n:
                notes.append(Note("note", f"n: {n}, from the {values.shape[0]} x {values.shape[1]} "
                                          "baseline grid"))
        terrain = artificial_dem(plan.elevation, n, plan.spec.roughness, _rng(plan.spec.seed, "terrain"))
        notes += terrain.notes
        return terrain.dem, header, terrain
    values, header = external.dem
    if np.isnan(values).any():
        raise GridError(("dem", "NODATA cells: every cell needs an elevation"))
    if not np.isfinite(values).all() or values.min() < MIN_ELEVATION or values.max() > MAX_ELEVATION:
        raise GridError(("dem", f"elevations must be finite metres between {MIN_ELEVATION:g} and "
                                f"{MAX_ELEVATION:g}; this grid has "
                                f"{float(values.min()):g} .. {float(values.max()):g}"))
    if plan.spec.elevation is not None:
        notes.append(Note("relaxation", "elevation: taken from the DEM grid; the spec's elevation shares "
                                        "are ignored"))
    notes.append(Note("note", f"dem: external grid of {header.nrows} x {header.ncols} cells of "
                              f"{header.cellsize:g} m"))
    return values.astype(np.float32), header, None


def _baseline_grid(external: ExternalGrids, shape) -> np.ndarray | None:
    if external.baseline is None:
        return None
    values, header = external.baseline
    if values.shape != shape:
        raise GridError(("baseline", f"grid is {values.shape[0]} x {values.shape[1]} cells, the DEM "
                                     f"{shape[0]} x {shape[1]}: they must match"))
    _check_codes(values)
    return values.astype(np.uint8)


def _check_codes(values: np.ndarray) -> None:
    if np.isnan(values).any():
        raise GridError(("baseline", "NODATA cells: every cell needs a land-use code"))
    bad = sorted(set(np.unique(values).tolist()) - set(CODES.values()))
    if bad:
        raise GridError(("baseline", f"unknown land-use codes {', '.join(f'{b:g}' for b in bad[:5])}; "
                                     "codes are " + ", ".join(f"{c}={k}" for k, c in CODES.items())))


def _grid_n(shape: tuple[int, int]) -> int:
    rows, cols = shape
    n = int(round(np.log2(max(rows - 1, 1))))
    if rows != cols or rows != 2 ** n + 1 or not 5 <= n <= 11:
        raise GridError(("baseline", f"a land-use grid without a DEM must have (2^n+1) x (2^n+1) cells, "
                                     f"5 <= n <= 11 (it has {rows} x {cols}); give a DEM grid as well"))
    return n


def _counts(lu: np.ndarray) -> dict[str, int]:
    counts = code_counts(lu, 256)
    return {k: int(counts[CODES[k]]) for k in KEYS}


@njit(cache=True)
def code_counts(grid, size):
    """Cells per code (0..size-1) of a uint8 or uint16 grid: np.bincount widens to int64 first
    (10x slower), np.unique sorts the grid (20x)."""
    out = np.zeros(size, np.int64)
    for v in grid.ravel():
        out[v] += 1
    return out


def build_report(ls: Landscape, plan, notes: list[Note], warnings: list[str], terrain=None) -> dict:
    """report.json: what was asked, what was made, and every compromise on the way."""
    spec = ls.spec
    step = None if terrain is None else network_step(_n_of(ls.dem.shape))
    network = None if step is None else ls.dem[::step, ::step]  # as it stands, lakes levelled
    cells = ls.dem.size
    return {
        "generator": "3DLG", "version": __version__, "id": ls.key,
        "region": spec.region, "name": spec.name, "seed": spec.seed, "n": _n_of(ls.dem.shape),
        "shape": list(ls.dem.shape), "cellsize": ls.cellsize,
        "crs": "EPSG:3035", "xllcorner": ls.xll, "yllcorner": ls.yll,
        "location": {"lat": ls.lat, "lon": ls.lon},
        "tree_line": ls.tree_line,
        "codes": dict(CODES),
        "land_uses": [{"key": lu.key, "code": lu.code, "label": lu.label, "clc": lu.clc, "rgb": list(lu.rgb)}
                      for lu in LAND_USES],
        "sub_codes": {s.key: s.code for s in SUB_LAND_USES},
        "elevation": {
            "classes": {k: list(v) for k, v in ELEVATION_CLASSES.items()},
            "requested": plan.elevation or None,
            "realized": class_shares(ls.dem),
            "min": float(ls.dem.min()), "max": float(ls.dem.max()),
            # the 9 x 9 spatial network as it stands in the DEM (cells every network_step)
            "network": None if network is None else np.round(network.astype(float), 2).tolist(),
            "network_step": step,
        },
        "centres": [{"row": int(r), "col": int(c), "z": float(ls.dem[r, c])} for r, c in ls.centres],
        "roads": None if ls.roads is None else {
            "cells": int(ls.roads.mask.sum()), "links": ls.roads.links, "left_out": ls.roads.dropped,
            "sub_code": ROAD_CODE},
        "scenarios": {
            name: {
                "requested_shares": (plan.shares.get(name)
                                     or {k: v / cells for k, v in s.requested_cells.items()}),
                "requested_cells": s.requested_cells,
                "realized_cells": s.realized_cells,
                "sub_cells": _sub_counts(s.sub),
                **({"changed_cells": int(np.count_nonzero(s.changes)), "transitions": s.transitions}
                   if s.changes is not None else {}),
            }
            for name, s in ls.scenarios.items()
        },
        "normalisations": texts(notes, "normalisation"),
        "relaxations": texts(notes, "relaxation"),
        "notes": texts(notes, "relaxation", "note"),
        "warnings": warnings,
    }


def _n_of(shape: tuple[int, int]) -> int | None:
    """n of a (2^n+1)^2 grid; None for an external grid of another shape."""
    rows, cols = shape
    n = (rows - 1).bit_length() - 1
    return n if rows == cols and rows == 2 ** n + 1 else None


def _sub_counts(sub: np.ndarray) -> dict[str, int]:
    counts = code_counts(np.ascontiguousarray(sub, np.uint16), 65536)  # ascending codes, as np.unique
    return {SUB_BY_CODE[int(c)].key: int(counts[c]) for c in np.flatnonzero(counts)}

