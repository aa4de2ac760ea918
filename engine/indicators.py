"""SIAT's indicators: tables of values per region, for the baseline and a policy case (2025
without and with the scenario), each indicator with a sustainability dimension (Social,
Environment, Economy), a unit and optionally a threshold (report 5.2.2, 6.1).

A table comes as CSV (a header row, then one row per region x indicator [x scenario]; comma,
semicolon or tab separated, a decimal comma where the separator is not a comma) or JSON (a
list of row objects, or {"rows": [...]}); every problem is named by row and field. Out of the
box, the land-use shares of every known landscape are indicators of the Environment dimension
(``LU1`` .. ``LU9``, the land-use codes, in % of the landscape), so the dialogues work without
an upload.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import asdict, dataclass

from .cache import cache_key
from .errors import InputError
from .landuse import LAND_USES

DIMENSIONS = ("Social", "Environment", "Economy")
_DIMENSION_NAMES = {
    "social": "Social",
    "soc": "Social",
    "environment": "Environment",
    "env": "Environment",
    "environmental": "Environment",
    "economy": "Economy",
    "eco": "Economy",
    "economic": "Economy",
}
FIELDS = (
    "region",
    "indicator",
    "name",
    "dimension",
    "unit",
    "baseline",
    "policy",
    "scenario",
    "threshold",
    "fact_sheet",
)
REQUIRED = ("region", "indicator", "name", "dimension", "baseline", "policy")
_ALIASES = {
    "indicator_id": "indicator",
    "id": "indicator",
    "fact_sheet_url": "fact_sheet",
    "factsheet": "fact_sheet",
    "fact_sheet_link": "fact_sheet",
    "indicator_name": "name",
    "units": "unit",
    "region_code": "region",
    "nuts": "region",
    "policy_case": "policy",
    "base": "baseline",
}
MAX_ROWS = 20_000
MAX_PROBLEMS = 20
DEFAULT_SCENARIO = "policy"
#: The built-in land-use indicators' ids: LU + the land-use code.
LAND_USE_IDS = {f"LU{lu.code}": lu for lu in LAND_USES}

_REGION = re.compile(r"[A-Za-z0-9_]{1,16}")
_INDICATOR = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,31}")
_SCENARIO = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
_URL = re.compile(r"https?://[^\s<>\"']{1,490}")


@dataclass(frozen=True)
class Indicator:
    id: str
    name: str
    dimension: str
    unit: str = ""
    threshold: float | None = None
    source: str = "upload"  # "upload" or "landscape" (the built-in land-use shares)


@dataclass(frozen=True)
class Value:
    region: str
    indicator: str
    scenario: str
    baseline: float
    policy: float
    fact_sheet: str | None = None

    @property
    def change(self) -> float:
        return self.policy - self.baseline

    @property
    def relative(self) -> float | None:
        """Relative change in % of the baseline; None where the baseline is 0 and the policy not."""
        if self.baseline == 0:
            return 0.0 if self.policy == 0 else None
        return (self.policy - self.baseline) / abs(self.baseline) * 100.0


@dataclass
class Table:
    indicators: dict[str, Indicator]
    values: list[Value]

    def to_json(self) -> bytes:
        """Canonical JSON: the same table always gives the same bytes (and id)."""
        doc = {
            "indicators": [asdict(i) for i in sorted(self.indicators.values(), key=lambda i: i.id)],
            "values": [
                asdict(v) for v in sorted(self.values, key=lambda v: (v.indicator, v.region, v.scenario))
            ],
        }
        return json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode("utf-8")

    @classmethod
    def from_json(cls, data: bytes) -> Table:
        doc = json.loads(data)
        return cls({i["id"]: Indicator(**i) for i in doc["indicators"]}, [Value(**v) for v in doc["values"]])

    def key(self) -> str:
        return cache_key("indicators", self.to_json())

    def merged(self, other: Table) -> Table:
        """This table and another's indicators (ids never clash: uploads cannot use LU1..LU9)."""
        return Table({**other.indicators, **self.indicators}, [*self.values, *other.values])


# --- parsing -------------------------------------------------------------------------------


def parse_csv(text: str) -> Table:
    text = text.lstrip("\ufeff")
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise InputError(("body", "an empty CSV table: a header row, then one row per region and indicator"))
    head = lines[0]
    delimiter = max((",", ";", "\t"), key=head.count)
    decimal_comma = delimiter != ","
    reader = csv.reader(io.StringIO(text), delimiter=delimiter)
    try:
        header = next(reader)
    except csv.Error as e:
        raise InputError(("body", f"not CSV: {e}")) from None
    names = [_column(h) for h in header]
    problems = _header_problems(names, "header")
    if problems:
        raise InputError(problems)
    rows = []
    try:
        for line_no, cells in enumerate(reader, start=2):
            if not any(c.strip() for c in cells):
                continue
            if len(cells) != len(names):
                rows.append((f"line {line_no}", {"__width__": len(cells)}))
                continue
            rows.append((f"line {line_no}", {n: c.strip() for n, c in zip(names, cells)}))
            if len(rows) > MAX_ROWS:
                break
    except csv.Error as e:
        raise InputError(("body", f"not CSV: {e}")) from None
    return _table(rows, decimal_comma, columns=len(names))


def parse_json(data) -> Table:
    if isinstance(data, dict):
        unknown = set(data) - {"rows"}
        if unknown or "rows" not in data:
            raise InputError(("body", 'must be a list of rows, or {"rows": [...]}'))
        data = data["rows"]
    if not isinstance(data, list):
        raise InputError(("body", 'must be a list of rows, or {"rows": [...]}'))
    rows = []
    for i, row in enumerate(data[: MAX_ROWS + 1]):
        if not isinstance(row, dict):
            rows.append((f"rows.{i}", {"__notobject__": True}))
            continue
        rows.append((f"rows.{i}", {_column(str(k)): v for k, v in row.items()}))
    return _table(rows, decimal_comma=False)


def _column(name: str) -> str:
    key = re.sub(r"[\s\-]+", "_", name.strip().lower())
    return _ALIASES.get(key, key)


def _header_problems(names: list[str], where: str) -> list[tuple[str, str]]:
    problems = []
    unknown = [n for n in names if n not in FIELDS]
    if unknown:
        problems.append(
            (where, f"unknown column {', '.join(repr(u) for u in unknown)}; columns are {', '.join(FIELDS)}")
        )
    missing = [f for f in REQUIRED if f not in names]
    if missing:
        problems.append((where, f"missing column {', '.join(missing)} (required: {', '.join(REQUIRED)})"))
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        problems.append((where, f"column {', '.join(twice)} given twice"))
    return problems


def _table(rows: list[tuple[str, dict]], decimal_comma: bool, columns: int | None = None) -> Table:
    problems: list[tuple[str, str]] = []
    if not rows:
        raise InputError(("body", "no rows: one row per region and indicator (and scenario)"))
    if len(rows) > MAX_ROWS:
        raise InputError(("body", f"at most {MAX_ROWS} rows"))
    indicators: dict[str, tuple[str, Indicator]] = {}
    values: dict[tuple[str, str, str], str] = {}
    out: list[Value] = []
    for where, row in rows:
        if "__width__" in row:
            problems.append((where, f"has {row['__width__']} cells; the header has {columns}"))
            continue
        if "__notobject__" in row:
            problems.append((where, "must be an object with the fields " + ", ".join(REQUIRED)))
            continue
        unknown = [f for f in row if f not in FIELDS]
        if unknown:  # (a CSV header's unknown columns were refused before any row)
            problems += [(f"{where}.{f}", f"unknown field; fields are {', '.join(FIELDS)}") for f in unknown]
            continue
        parsed = _row(where, row, decimal_comma, problems)
        if parsed is None:
            continue
        ind, value = parsed
        seen = indicators.get(ind.id)
        if seen is None:
            indicators[ind.id] = (where, ind)
        elif seen[1] != ind:
            field = next(
                f
                for f in ("name", "dimension", "unit", "threshold")
                if getattr(seen[1], f) != getattr(ind, f)
            )
            problems.append(
                (
                    f"{where}.{field}",
                    f"indicator {ind.id} has {field} {getattr(seen[1], field)!r} at "
                    f"{seen[0]}; one indicator has one {field}",
                )
            )
        k = (value.region, value.indicator, value.scenario)
        if k in values:
            problems.append(
                (where, f"{value.region} / {value.indicator} / {value.scenario} is also at {values[k]}")
            )
        else:
            values[k] = where
        out.append(value)
        if len(problems) > MAX_PROBLEMS:
            break
    if problems:
        extra = len(problems) - MAX_PROBLEMS
        shown = problems[:MAX_PROBLEMS] + (
            [("body", f"... and more problems after these {MAX_PROBLEMS}")] if extra > 0 else []
        )
        raise InputError(shown)
    return Table({k: v[1] for k, v in indicators.items()}, out)


def _row(where: str, row: dict, decimal_comma: bool, problems: list) -> tuple[Indicator, Value] | None:
    before = len(problems)

    def text(
        field: str, pattern: re.Pattern | None, rule: str, default: str | None = None, limit: int = 200
    ) -> str | None:
        raw = row.get(field)
        if raw is None or (isinstance(raw, str) and not raw.strip()):
            if default is None and field in REQUIRED:
                problems.append((f"{where}.{field}", "required"))
            return default
        if not isinstance(raw, str):
            problems.append((f"{where}.{field}", f"must be text ({rule})"))
            return None
        raw = raw.strip()
        if (pattern is not None and not pattern.fullmatch(raw)) or len(raw) > limit:
            problems.append((f"{where}.{field}", f"must be {rule} (got {raw[:40]!r})"))
            return None
        return raw

    def number(field: str, required: bool) -> float | None:
        raw = row.get(field)
        if raw is None or (isinstance(raw, str) and not raw.strip()):
            if required:
                problems.append((f"{where}.{field}", "required: a number"))
            return None
        if isinstance(raw, bool) or not isinstance(raw, (int, float, str)):
            problems.append((f"{where}.{field}", "must be a number"))
            return None
        if isinstance(raw, str):
            s = raw.strip().replace("\u2212", "-")
            if decimal_comma and s.count(",") == 1 and "." not in s:
                s = s.replace(",", ".")
            try:
                value = float(s)
            except ValueError:
                problems.append((f"{where}.{field}", f"must be a number (got {raw[:40]!r})"))
                return None
        else:
            value = float(raw)
        if not math.isfinite(value):
            problems.append((f"{where}.{field}", "must be a finite number"))
            return None
        return value

    region = text("region", _REGION, "1 to 16 letters, digits or _ (a NUTS code: DE14)")
    ident = text("indicator", _INDICATOR, "a letter or digit, then up to 31 letters, digits, '_', '-' or '.'")
    if ident in LAND_USE_IDS:
        problems.append(
            (f"{where}.indicator", f"{ident}: LU1 to LU9 are the built-in land-use shares; choose another id")
        )
    name = text("name", None, "at most 200 characters")
    dim_raw = text("dimension", None, "Social, Environment or Economy", limit=32)
    dimension = None
    if dim_raw is not None:
        dimension = _DIMENSION_NAMES.get(dim_raw.lower())
        if dimension is None:
            problems.append(
                (f"{where}.dimension", f"must be Social, Environment or Economy (got {dim_raw[:40]!r})")
            )
    unit = text("unit", None, "at most 32 characters", default="", limit=32)
    scenario = text(
        "scenario",
        _SCENARIO,
        "a letter, then up to 31 letters, digits or _ (CAP209)",
        default=DEFAULT_SCENARIO,
    )
    fact_sheet = (
        text(
            "fact_sheet",
            _URL,
            "an http:// or https:// address of at most 500 characters",
            default="",
            limit=500,
        )
        or None
    )
    baseline, policy = number("baseline", True), number("policy", True)
    threshold = number("threshold", False)
    if len(problems) > before:
        return None
    return (
        Indicator(ident, name, dimension, unit or "", threshold, "upload"),
        Value(region, ident, scenario, baseline, policy, fact_sheet),
    )


def parse(body: bytes, content_type: str) -> Table:
    """A table from a request body, by its media type (text/csv or application/json)."""
    media = content_type.split(";")[0].strip().lower()
    charset = "utf-8"
    for part in content_type.split(";")[1:]:
        k, _, v = part.strip().partition("=")
        if k.lower() == "charset" and v:
            charset = v.strip('"').lower()
    try:
        text = body.decode(charset)
    except (LookupError, UnicodeDecodeError):
        raise InputError(("body", f"must be text in its declared charset ({charset})")) from None
    if media in ("text/csv", "application/csv", "text/plain"):
        return parse_csv(text)
    if media == "application/json" or media.endswith("+json"):
        try:
            data = json.loads(text)
        except ValueError as e:
            raise InputError(("body", f"not JSON: {e}")) from None
        return parse_json(data)
    raise InputError(("content-type", f"must be text/csv or application/json (got {media or 'none'!r})"))


# --- the built-in land-use indicators -------------------------------------------------------


def land_use_table(landscapes: list[tuple[str, object]]) -> Table:
    """The land-use shares of the landscapes (id, spec) as Environment indicators, in % of the
    landscape: one value per land use and policy case. Where several landscapes share a
    region, the region's values are its preset's (the landscape whose id is the region code),
    else those of the first landscape by id."""
    from .spec import Plan

    chosen: dict[str, tuple[str, object]] = {}
    for ident, spec in sorted(landscapes, key=lambda x: (x[0] != x[1].region, x[0])):
        chosen.setdefault(spec.region, (ident, spec))
    indicators = {
        i: Indicator(
            i,
            f"Land use: {lu.label.lower()} (share of the landscape)",
            "Environment",
            "% of landscape",
            None,
            "landscape",
        )
        for i, lu in LAND_USE_IDS.items()
    }
    values = []
    for region, (_ident, spec) in sorted(chosen.items()):
        shares = Plan(spec).shares
        for scenario in [s for s in shares if s != "baseline"]:
            for i, lu in LAND_USE_IDS.items():
                values.append(
                    Value(
                        region, i, scenario, _pct(shares["baseline"][lu.key]), _pct(shares[scenario][lu.key])
                    )
                )
    return Table(indicators, values)


def scene_shares(spec) -> dict[str, dict[str, float]]:
    """scenario -> land-use id (LU1..) -> % of the landscape, as the generator was asked."""
    from .spec import Plan

    return {s: {i: _pct(sh[lu.key]) for i, lu in LAND_USE_IDS.items()} for s, sh in Plan(spec).shares.items()}


def _pct(share: float) -> float:
    return round(share * 100.0, 6)
