"""The landscape spec: what a SIAT user (or program) asks the generator for, and its validation.

A spec is plain JSON, written by hand or by other programs::

    {"region": "DE14", "name": "Tübingen", "n": 8, "seed": 7,
     "elevation": {"lowland": 0.1, "hills": 0.7, "mountains": 0.2, "high_mountains": 0, "alps": 0},
     "scenarios": {"baseline": {"arable_land": 0.319, ...nine land uses...},
                   "CAP209": {...}}}

Shares are fractions summing to 1 or percentages summing to 100. Printed tables round, so sums
within 0.5 % of the total are normalised (and the report says so); beyond that, an error.
A scenario may instead give hectares of the SIAT sub-land-uses (CAPRI crops, EFISCEN forest
types, see :mod:`engine.landuse`), and of the land uses without sub-land-uses; each maps onto
its land use and the shares follow from the hectares.

Everything optional has a documented default below (DEFAULT_CONTROLLERS, DEFAULT_INTERVALS,
ELEVATION_CLASSES, ...). Bad input raises :class:`engine.errors.SpecError`, naming the field and
the rule.
"""
from __future__ import annotations

import hashlib
import json
import math
from functools import lru_cache
from importlib import resources
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from . import __version__
from .errors import SpecError, TooLarge
from .landuse import KEYS, SIAT_SUB_PARENT
from .notes import Note

# --- Elevation classes ----------------------------------------------------------------------
#: Metre ranges of the report's five elevation classes. The report gives none; these are the
#: DTM classes of the European landscape typology LANMAP (Mücher et al. 2003, 2006), on which
#: the SENSOR cluster report (Renetzeder et al. 2006) draws: lowland 0-100 m, hills 100-500 m,
#: mountains 500-1500 m, high mountains 1500-2500 m, alpine above 2500 m. The upper end of the
#: alpine class (4500 m) is our assumption: it only bounds generated terrain.
ELEVATION_CLASSES: dict[str, tuple[float, float]] = {
    "lowland": (0.0, 100.0),
    "hills": (100.0, 500.0),
    "mountains": (500.0, 1500.0),
    "high_mountains": (1500.0, 2500.0),
    "alps": (2500.0, 4500.0),
}

CELLSIZE = 20.0  # metres, fixed by the report (5 x 5 km at n = 8)

#: Characteristics of a cell (report, Definition 1). ``elevation`` and ``site`` are among its
#: "other characteristics": elevation puts water on low ground and open spaces above the tree
#: line; site stands for what a DEM does not show (soil, exposure, ownership): a seeded fractal
#: field per land use, without which suitability is rings around the centres.
#: ``near_agriculture`` and ``near_forest`` are the report's adjacency rules (shrubs near
#: agriculture, semi-natural vegetation near forest): the distance (m) to the nearest cell of
#: arable land, permanent crops or pastures, and of forest, measured when the land use that
#: weighs them is placed (engine.distribute places agriculture and forest first).
CHARACTERISTICS = ("distance", "slope", "height_difference", "elevation", "site", "near_agriculture",
                   "near_forest", "neighbours")

# Controllers: weights per characteristic per land use (Definition 4; rescaled to sum to k = 8).
# Chosen from the report's land-use assumptions (section 3); directions below. Shrubs weigh
# nearness to agriculture and semi-natural vegetation nearness to forest (the report's
# adjacency rules); shrubs weigh slope less than semi-natural vegetation, which the report puts
# "farther and steeper".
_W = dict
DEFAULT_CONTROLLERS: dict[str, dict[str, float]] = {
    "water_bodies":            _W(distance=0.0, slope=0.5, height_difference=0.0, elevation=3.0, site=1.0,
                                  near_agriculture=0.0, near_forest=0.0, neighbours=0.75),
    "artificial_surfaces":     _W(distance=2.0, slope=1.0, height_difference=1.0, elevation=0.25, site=0.75,
                                  near_agriculture=0.0, near_forest=0.0, neighbours=0.75),
    "open_spaces":             _W(distance=0.0, slope=0.5, height_difference=0.0, elevation=3.0, site=1.0,
                                  near_agriculture=0.0, near_forest=0.0, neighbours=1.5),
    "permanent_crops":         _W(distance=1.5, slope=1.0, height_difference=0.5, elevation=0.5, site=1.5,
                                  near_agriculture=0.0, near_forest=0.0, neighbours=1.5),
    "arable_land":             _W(distance=1.5, slope=1.5, height_difference=0.5, elevation=0.5, site=1.5,
                                  near_agriculture=0.0, near_forest=0.0, neighbours=1.0),
    "pastures":                _W(distance=1.25, slope=1.25, height_difference=0.5, elevation=0.5, site=1.5,
                                  near_agriculture=0.0, near_forest=0.0, neighbours=1.5),
    "shrubs_herbaceous":       _W(distance=0.5, slope=0.5, height_difference=0.0, elevation=0.0, site=1.0,
                                  near_agriculture=3.0, near_forest=0.0, neighbours=2.0),
    "semi_natural_vegetation": _W(distance=1.0, slope=1.5, height_difference=0.0, elevation=0.0, site=1.0,
                                  near_agriculture=0.0, near_forest=3.0, neighbours=2.0),
    "forest":                  _W(distance=1.0, slope=1.0, height_difference=0.5, elevation=0.5, site=1.5,
                                  near_agriculture=0.0, near_forest=0.0, neighbours=2.0),
}
#: Which end of each characteristic suits a land use: -1 less is better (min -> 1/k), +1 more
#: is better (reversed). Shrubs, semi-natural vegetation and forest prefer far and steep; near
#: agriculture and near forest mean less distance is better.
_LOW = _W(distance=-1, slope=-1, height_difference=-1, elevation=-1, site=+1,
          near_agriculture=-1, near_forest=-1, neighbours=+1)
_HIGH = _W(distance=+1, slope=+1, height_difference=+1, elevation=+1, site=+1,
           near_agriculture=-1, near_forest=-1, neighbours=+1)
DIRECTIONS: dict[str, dict[str, int]] = {
    "water_bodies": _LOW, "artificial_surfaces": _LOW, "open_spaces": _HIGH,
    "permanent_crops": _LOW, "arable_land": _LOW, "pastures": _LOW,
    "shrubs_herbaceous": _HIGH, "semi_natural_vegetation": _HIGH, "forest": _HIGH,
}

#: Suitability intervals per land use (the report's "land use suitability-intervals"): a cell
#: outside them is not eligible until the interval is relaxed. None = unbounded.
#: ``patch_ha`` (mean patch size) is the controller of the cellular growth: how many seeds a
#: land use starts from. ``isoline`` (artificial surfaces only) bounds the developing centres;
#: None there means the lower half of the terrain's height range.
#: ``min_patch_ha`` is the minimum mapping unit: no patch of the land use is smaller (a smaller
#: one merges into its neighbours, which give the cells back at the edge of its larger
#: patches), 1 ha for artificial surfaces and water (the smallest village or pond a land-cover
#: map shows), 0.5 ha for the others; a share below it makes one smaller patch.
DEFAULT_INTERVALS: dict[str, dict[str, Any]] = {
    "water_bodies":            _W(max_distance=None, max_height_difference=None, max_slope=8.0,
                                  min_neighbours=3, patch_ha=60.0, min_patch_ha=1.0),
    "artificial_surfaces":     _W(max_distance=None, max_height_difference=150.0, max_slope=15.0,
                                  min_neighbours=2, patch_ha=40.0, min_patch_ha=1.0, isoline=None),
    "open_spaces":             _W(max_distance=None, max_height_difference=None, max_slope=None,
                                  min_neighbours=2, patch_ha=3.0, min_patch_ha=0.5),
    "permanent_crops":         _W(max_distance=None, max_height_difference=None, max_slope=20.0,
                                  min_neighbours=2, patch_ha=8.0, min_patch_ha=0.5),
    "arable_land":             _W(max_distance=None, max_height_difference=None, max_slope=12.0,
                                  min_neighbours=2, patch_ha=40.0, min_patch_ha=0.5),
    "pastures":                _W(max_distance=None, max_height_difference=None, max_slope=25.0,
                                  min_neighbours=2, patch_ha=15.0, min_patch_ha=0.5),
    "shrubs_herbaceous":       _W(max_distance=None, max_height_difference=None, max_slope=None,
                                  min_neighbours=2, patch_ha=4.0, min_patch_ha=0.5),
    "semi_natural_vegetation": _W(max_distance=None, max_height_difference=None, max_slope=None,
                                  min_neighbours=2, patch_ha=8.0, min_patch_ha=0.5),
    "forest":                  _W(max_distance=None, max_height_difference=None, max_slope=None,
                                  min_neighbours=2, patch_ha=60.0, min_patch_ha=0.5),
}
#: Rules no relaxation gives up (only a share that nothing else can hold breaks them, and the
#: report says so): artificial surfaces stay below the tree line and off slopes steeper than
#: TOWN_MAX_SLOPE; arable land and permanent crops stay below the tree line until relaxed.
TOWN_MAX_SLOPE = 25.0  # degrees
BELOW_TREE_LINE = ("artificial_surfaces", "arable_land", "permanent_crops", "forest")

#: How a policy case changes the baseline (engine.policy). "plausible": a growing land use
#: extends its own patches at their edges (new towns at town edges, new forest beside forest),
#: by conversion chains where needed (arable beside a town becomes artificial, released
#: pasture becomes arable), so up to twice the sum of the decreases changes. "minimal": the
#: report's algorithm as written, the fewest changes (exactly the sum of the decreases): the
#: released cells, wherever they lie, take the new land uses.
DEFAULT_POLICY_MODE = "plausible"

DEFAULT_TREE_LINE = 2000.0  # m; the alpine tree line of central Europe (1800-2200 m)
DEFAULT_ROUGHNESS = 1.0     # random range shrinks by 2**-r per level (r = 1: halves)
#: Where the landscape lies when a spec gives no location: the natural origin of ETRS89-LAEA.
DEFAULT_LOCATION = (52.0, 10.0)

SHARE_TOLERANCE = 0.005     # 0.5 % of the total

# --- Work limits ----------------------------------------------------------------------------
#: What one spec may ask for, on every face (REST, SOAP CreateLandscape, siat generate --spec),
#: so that one request's work is bounded: a landscape holds 4 bytes a cell per scenario (land
#: use, sub-land use, changes) and generation grows with cells x scenarios. The largest spec
#: admitted (n = 10 with 16 scenarios, or n = 11 with 4) is about 70 MB and generates in a few
#: seconds on 2 cores (benchmarks/limits.py), well inside the service's render timeout.
MAX_SCENARIOS = 16          # the baseline and up to 15 policy cases (the report's have 2 or 3)
MAX_CELL_SCENARIOS = 16 * 1025 ** 2
MAX_SPEC_BYTES = 64 << 10   # the spec's JSON as sent: a 16-scenario spec in hectares is ~25 KB


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Location(_Model):
    """Centre of the landscape (WGS84 degrees); decides the grids' place and the sun."""
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)


class ElevationShares(_Model):
    lowland: float = Field(0.0, ge=0)
    hills: float = Field(0.0, ge=0)
    mountains: float = Field(0.0, ge=0)
    high_mountains: float = Field(0.0, ge=0)
    alps: float = Field(0.0, ge=0)


class Controller(_Model):
    """Weights of the characteristics for one land use (any omitted keeps its default)."""
    distance: float | None = Field(None, ge=0, le=100)
    slope: float | None = Field(None, ge=0, le=100)
    height_difference: float | None = Field(None, ge=0, le=100)
    elevation: float | None = Field(None, ge=0, le=100)
    site: float | None = Field(None, ge=0, le=100)
    near_agriculture: float | None = Field(None, ge=0, le=100,
                                           description="nearness to arable land, permanent crops, pastures")
    near_forest: float | None = Field(None, ge=0, le=100, description="nearness to forest")
    neighbours: float | None = Field(None, ge=0, le=100)


class Interval(_Model):
    """Suitability interval of one land use (any omitted keeps its default)."""
    max_distance: float | None = Field(None, gt=0, description="m to the nearest developing centre")
    max_height_difference: float | None = Field(None, gt=0, description="m to the nearest centre")
    max_slope: float | None = Field(None, gt=0, le=90, description="degrees")
    min_neighbours: int | None = Field(None, ge=0, le=8, description="range-one neighbours of the same use")
    patch_ha: float | None = Field(None, gt=0, le=100000, description="mean patch size, ha")
    min_patch_ha: float | None = Field(None, ge=0, le=1000,
                                       description="minimum mapping unit: smallest patch, ha")
    isoline: tuple[float, float] | None = Field(None,
                                                description="artificial surfaces: [min, max] m for centres")

    @field_validator("isoline")
    @classmethod
    def _isoline_order(cls, v):
        if v is not None and not (v[0] < v[1]):
            raise ValueError("isoline must be [min, max] with min < max")
        return v


SCENARIO_PATTERN = r"^[A-Za-z][A-Za-z0-9_]{0,31}$"
REGION_PATTERN = r"^[A-Za-z0-9_]{1,16}$"
ScenarioName = Annotated[str, Field(pattern=SCENARIO_PATTERN)]


class LandscapeSpec(_Model):
    """A landscape to generate. See the module docstring for the JSON form."""
    region: str = Field(pattern=REGION_PATTERN, description="NUTS x code or any short id")
    name: str = Field("", max_length=120)
    n: int = Field(8, ge=5, le=11, description="grid is (2**n + 1)**2 cells of 20 m")
    seed: int = Field(0, ge=0, le=2**63 - 1)
    location: Location | None = None
    elevation: ElevationShares | None = Field(None, description="required unless a DEM grid is given")
    scenarios: dict[ScenarioName, dict[str, float]]
    roughness: float = Field(DEFAULT_ROUGHNESS, gt=0, le=4)
    tree_line: float = Field(DEFAULT_TREE_LINE, gt=0, le=9000)
    centres: int | None = Field(None, ge=1, le=256,
                                description="developing centres; default from the artificial share")
    controllers: dict[str, Controller] = Field(default_factory=dict)
    intervals: dict[str, Interval] = Field(default_factory=dict)
    policy_mode: Literal["plausible", "minimal"] = Field(
        DEFAULT_POLICY_MODE,
        description="how policy cases change the baseline: 'plausible' (growing land uses "
                    "extend their own patches, changed cells <= 2x the sum of the decreases) "
                    "or 'minimal' (changed cells = the sum of the decreases)")

    @field_validator("controllers", "intervals")
    @classmethod
    def _known_land_uses(cls, v):
        for key in v:
            if key not in KEYS:
                raise ValueError(f"unknown land use {key!r}; expected one of {', '.join(KEYS)}")
        return v

    @field_validator("scenarios", mode="before")
    @classmethod
    def _bounded(cls, v, info):
        """The work limits, before each scenario is read (a flood of them costs nothing)."""
        if isinstance(v, dict):
            if len(v) > MAX_SCENARIOS:
                raise ValueError(f"at most {MAX_SCENARIOS} scenarios (the baseline and {MAX_SCENARIOS - 1} "
                                 f"policy cases); got {len(v)}")
            n = info.data.get("n")
            if isinstance(n, int) and (2 ** n + 1) ** 2 * len(v) > MAX_CELL_SCENARIOS:
                most = MAX_CELL_SCENARIOS // (2 ** n + 1) ** 2
                raise ValueError(f"(2^n+1)^2 cells x scenarios must be at most {MAX_CELL_SCENARIOS}: "
                                 f"at n = {n} at most {most} scenarios (got {len(v)})")
        return v

    @field_validator("scenarios")
    @classmethod
    def _has_baseline(cls, v):
        if "baseline" not in v:
            raise ValueError("a 'baseline' scenario is required")
        if "dem" in v:
            raise ValueError("'dem' is reserved for the elevation grid")
        for name, values in v.items():
            for key, value in values.items():
                if not math.isfinite(value):
                    raise ValueError(f"{name}.{key} must be a finite number")
        return v

    @model_validator(mode="after")
    def _check(self):
        for key, iv in self.intervals.items():
            if iv.isoline is not None and key != "artificial_surfaces":
                raise ValueError(f"intervals.{key}.isoline: only artificial_surfaces has an isoline range")
        return self


class Plan:
    """A validated spec resolved into what the generator works with; frozen once made (the
    generator returns what it finds, it writes nothing back here).

    shares:      scenario -> land use -> fraction (sums to 1)
    sub_weights: scenario -> land use -> sub-land-use key -> fraction of that land use
    cellsize:    metres (CELLSIZE, or an external grid's)
    notes:       normalisations the report must say (engine.notes.Note)
    """

    def __init__(self, spec: LandscapeSpec, *, external_dem: bool = False, external_baseline: bool = False,
                 cellsize: float = CELLSIZE):
        self.spec = spec
        self.notes: list[Note] = []
        problems: list[tuple[str, str]] = []
        if spec.elevation is None and not external_dem:
            problems.append(("elevation", "required unless a DEM grid is given"))
        self.elevation: dict[str, float] = {}
        if spec.elevation is not None:
            self.elevation = _normalise("elevation", spec.elevation.model_dump(), problems, self.notes)
        self.shares: dict[str, dict[str, float]] = {}
        self.sub_weights: dict[str, dict[str, dict[str, float]]] = {}
        for name, values in spec.scenarios.items():
            if name == "baseline" and external_baseline and not values:
                continue
            shares, subs = _scenario_shares(f"scenarios.{name}", values, problems, self.notes)
            if shares is not None:
                self.shares[name] = shares
                self.sub_weights[name] = subs
        if problems:
            raise SpecError(problems)
        if external_baseline and "baseline" not in self.sub_weights:  # the grid's land uses, as they are
            self.sub_weights["baseline"] = {k: {k: 1.0} for k in KEYS}
        self.controllers = {k: _weights(k, spec.controllers.get(k)) for k in KEYS}
        self.intervals = {k: _interval(k, spec.intervals.get(k)) for k in KEYS}
        self.location = (spec.location.lat, spec.location.lon) if spec.location else DEFAULT_LOCATION
        self.cellsize = float(cellsize)
        self._frozen = True

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"Plan is frozen: {name} cannot be set once the spec is resolved")
        object.__setattr__(self, name, value)

    @property
    def policies(self) -> list[str]:
        return [s for s in self.spec.scenarios if s != "baseline"]


def _normalise(field: str, values: dict[str, float], problems, notes) -> dict[str, float]:
    for key, v in values.items():
        if v < 0:
            problems.append((f"{field}.{key}", f"must be >= 0, got {v}"))
    if any(v < 0 for v in values.values()):
        return values
    total = sum(values.values())
    if abs(total - 1.0) <= SHARE_TOLERANCE:
        scale = 1.0
    elif abs(total - 100.0) <= 100.0 * SHARE_TOLERANCE:
        scale = 100.0
    else:
        hint = ("; hectares are read only with SIAT sub-land-uses among them (soft_wheat, conifer, ...)"
                if total > 150 else "")
        problems.append((field, f"shares sum to {total:g}: fractions must sum to 1 and percentages "
                                f"to 100 (within 0.5 %){hint}"))
        return values
    if abs(total - scale) > 1e-9 * scale:
        unit = "" if scale == 1.0 else " %"
        notes.append(Note("normalisation", f"{field}: shares summed to {total:g}{unit} of "
                                           f"{scale:g}{unit}, normalised"))
    return {k: v / total for k, v in values.items()}


def _scenario_shares(field: str, values: dict[str, float], problems, notes):
    """Shares of the nine land uses and the sub-land-use weights of one scenario."""
    unknown = [k for k in values if k not in KEYS and k not in SIAT_SUB_PARENT]
    for key in unknown:
        problems.append((f"{field}.{key}", "unknown land use; expected one of the nine land uses "
                                            f"({', '.join(KEYS)}) or a SIAT sub-land-use"))
    if unknown:
        return None, None
    hectares = any(k in SIAT_SUB_PARENT for k in values)
    if not hectares:
        missing = [k for k in KEYS if k not in values]
        if missing:
            problems.append((field, f"missing land use(s) {', '.join(missing)}: give all nine land "
                                    f"uses as shares, or hectares of the SIAT sub-land-uses"))
            return None, None
        shares = _normalise(field, {k: values[k] for k in KEYS}, problems, notes)
        return shares, {k: {k: 1.0} for k in KEYS}
    # Hectares: each value adds to its land use; a land use's own key is its generic part.
    nine = sum(values[k] for k in KEYS if k in values)
    if all(k in values for k in KEYS) and any(abs(nine - scale) <= scale * SHARE_TOLERANCE
                                              for scale in (1.0, 100.0)):
        extra = ", ".join(k for k in values if k in SIAT_SUB_PARENT)
        problems.append((field, f"the nine land uses read as shares (they sum to {nine:g}), but {extra} "
                                "(sub-land-uses) can only be hectares: give the nine shares alone, or "
                                "hectares throughout (sub-land-uses, and land uses without them)"))
        return None, None
    bad = [(k, v) for k, v in values.items() if v < 0]
    for k, v in bad:
        problems.append((f"{field}.{k}", f"hectares must be >= 0, got {v}"))
    if bad:
        return None, None
    ha = {k: 0.0 for k in KEYS}
    subs: dict[str, dict[str, float]] = {k: {} for k in KEYS}
    for key, v in values.items():
        parent = SIAT_SUB_PARENT.get(key, key)
        ha[parent] += v
        if v > 0:
            subs[parent][key] = subs[parent].get(key, 0.0) + v
    total = sum(ha.values())
    if total <= 0:
        problems.append((field, "hectares sum to 0"))
        return None, None
    notes.append(Note("normalisation", f"{field}: {total:g} ha of sub-land-uses mapped onto the nine "
                                       "land uses"))
    weights = {}
    for k in KEYS:
        s = sum(subs[k].values())
        weights[k] = {sk: v / s for sk, v in subs[k].items()} if s > 0 else {k: 1.0}
    return {k: ha[k] / total for k in KEYS}, weights


def _weights(key: str, c: Controller | None) -> dict[str, float]:
    w = dict(DEFAULT_CONTROLLERS[key])
    if c is not None:
        w.update({k: v for k, v in c.model_dump().items() if v is not None})
    total = sum(w.values())
    k = len(CHARACTERISTICS)
    if total <= 0:
        raise SpecError((f"controllers.{key}", "at least one weight must be > 0"))
    return {name: w[name] * k / total for name in CHARACTERISTICS}


def _interval(key: str, iv: Interval | None) -> dict[str, Any]:
    out = dict(DEFAULT_INTERVALS[key])
    if iv is not None:
        out.update({k: v for k, v in iv.model_dump(exclude_unset=True).items()})
    return out


def check_spec_bytes(size: int, field: str) -> None:
    """TooLarge (a 413) for a spec's JSON over MAX_SPEC_BYTES; field: what the face calls it."""
    if size > MAX_SPEC_BYTES:
        raise TooLarge((field, f"a landscape spec must be at most {MAX_SPEC_BYTES} bytes of JSON "
                               f"(got {size})"))


def parse_spec(data: Any) -> LandscapeSpec:
    """Validate a spec from parsed JSON (a dict) or a JSON string; SpecError on bad input."""
    try:
        if isinstance(data, (str, bytes)):
            return LandscapeSpec.model_validate_json(data)
        return LandscapeSpec.model_validate(data)
    except ValidationError as e:
        raise SpecError([(_loc(err), _msg(err)) for err in e.errors()]) from None


def _loc(err) -> str:
    return ".".join(str(p) for p in err.get("loc", ()) if p != "__root__")


#: The naming rules behind the spec's patterns, in words.
_PATTERN_RULES = {SCENARIO_PATTERN: "a scenario name is a letter, then up to 31 letters, digits or _ "
                                    "(it names grid files)",
                  REGION_PATTERN: "1 to 16 letters, digits or _"}


def _msg(err) -> str:
    if err.get("type") == "string_pattern_mismatch":
        rule = _PATTERN_RULES.get((err.get("ctx") or {}).get("pattern"))
        if rule:
            return f"{rule}; got {str(err.get('input'))[:40]!r}"
    msg = err.get("msg", "invalid")
    return msg.removeprefix("Value error, ")


def spec_key(spec: LandscapeSpec, extra: bytes = b"") -> str:
    """Stable id of a spec: hash of its normalised JSON and the generator version."""
    canon = json.dumps(spec.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    h = hashlib.sha256(f"3dlg/{__version__}\n{canon}\n".encode() + extra)
    return h.hexdigest()[:24]


# --- Presets --------------------------------------------------------------------------------

@lru_cache(maxsize=1)
def presets() -> dict[str, dict]:
    """The report's Table 1 regions (engine/data/presets.json), code -> spec dict."""
    text = resources.files("engine").joinpath("data/presets.json").read_text(encoding="utf-8")
    return {r["region"]: r for r in json.loads(text)["regions"]}


def preset_spec(region: str, *, seed: int | None = None, n: int | None = None) -> LandscapeSpec:
    table = presets()
    if region not in table:
        raise SpecError(("region", f"unknown preset {region!r}; presets are {', '.join(table)}"))
    data = {k: v for k, v in table[region].items() if not k.startswith("_")}
    if seed is not None:
        data["seed"] = seed
    if n is not None:
        data["n"] = n
    return parse_spec(data)
