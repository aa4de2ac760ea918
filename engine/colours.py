"""SIAT's colour schemes and the ways of dividing a scale into their classes (report section 5).

Schemes (5.3): the diverging ColorBrewer schemes the report chose, purple-white-orange (PuOr)
for indicator values and green-white-brown (BrBG) for land-use change, in 9 and 11 classes (of
which one-signed data use 5 and 6: "9 (5)", "11 (6)"); the red/green binary scheme for
sustainability risk, the red/yellow/green traffic light for the quality estimate and the
black/white scheme for selections. The values come from palettable's copy of ColorBrewer, not
typed in. The report gives the binary and traffic-light colours only in figures, so those are
ColorBrewer's saturated Set1 red, yellow and green (5.3.4 asks for saturated colours).

Scale division (5.3.7), ``classify(values, method, scheme, ...)``; every method lays its
classes on the scheme centred at a value (``centre``, else ``threshold``, else 0; the mean
for ``sd``, the median for ``percentile``), so the middle colour always means the same thing:

- ``equal``: equal classes over the potential range (``range``, else the data's), centred:
  edges ``z + (i - K/2) * w`` for i = 0..K, w = 2 M / K, M the larger distance from the
  centre to an end of the range. With an odd K the middle class straddles the centre.
- ``clamped``: equal classes within ``range`` and two open end classes for whatever lies
  beyond: the K - 2 inner classes span z +- M, w = 2 M / (K - 2).
- ``sd``: standard deviations around the mean (population SD), ``step`` SDs wide (1), the
  end classes open: inner edges ``mean + (i - K/2) * step * sd``.
- ``percentile``: percentiles around the median, ``step`` percentage points wide (100 / K:
  classes of equal counts), the end classes open.
- ``damage``: equal classes of damage for a non-linear relationship: ``function`` of x
  (``1 - exp(-x / 50)``, increasing) maps values to damage, which is divided as ``equal``
  does; the edges are mapped back to values.
- ``manual``: ``breaks`` between classes; the class holding the centre gets the middle colour.
  With a ``threshold`` and ``jump``, a value exceeding it (``exceed``: above, or below) goes
  straight to the extreme class (the report's Fig. 40: from '0' straight to '-3').

Diverging data use the whole scheme; one-signed data only the half on their side, cut off at
the centre ("we extrapolate the colour scheme and cut it off respectively above or below
zero"): the classes shown are those the data (and ``range``) reach. Classes are
``[lower, upper)``, the last one closed; values off either end fall into the end classes.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import math
import operator
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Literal

import numpy as np

from .errors import InputError

CREDIT = (
    "Colours from www.ColorBrewer.org by Cynthia A. Brewer, Geography, Pennsylvania State "
    "University (Apache-2.0)"
)

Method = Literal["equal", "clamped", "sd", "percentile", "damage", "manual"]
METHODS: tuple[str, ...] = ("equal", "clamped", "sd", "percentile", "damage", "manual")


@dataclass(frozen=True)
class Scheme:
    id: str
    title: str
    role: str  # where SIAT uses it (report section 5)
    colours: tuple[str, ...]  # '#RRGGBB', lowest class first
    labels: tuple[str, ...] = ()  # names of the classes of a binary or categorical scheme
    credit: str | None = None

    @property
    def k(self) -> int:
        return len(self.colours)

    def rgb(self, i: int) -> tuple[int, int, int]:
        h = self.colours[i]
        return int(h[1:3], 16), int(h[3:5], 16), int(h[5:7], 16)


@cache
def _colorbrewer() -> dict:
    """palettable's copy of the ColorBrewer table (its JSON data file), read without importing
    palettable: its package imports every palette module, and matplotlib.pyplot where that is
    installed (~0.3 s of every start of the service)."""
    package = importlib.util.find_spec("palettable")   # finds the package, imports nothing
    folder = Path(package.submodule_search_locations[0]) / "colorbrewer" / "data"
    return json.loads((folder / "colorbrewer_all_schemes.json").read_text(encoding="utf-8"))


def _brewer(name: str) -> tuple[str, ...]:
    """Upper-case '#RRGGBB' of a ColorBrewer map ('PuOr_9')."""
    scheme, k = name.rsplit("_", 1)
    for kind in ("Diverging", "Qualitative"):
        if scheme in _colorbrewer()[kind]:
            return tuple("#{:02X}{:02X}{:02X}".format(*rgb)
                         for rgb in _colorbrewer()[kind][scheme][k]["Colors"])
    raise KeyError(name)


def _set1(*names: str) -> tuple[str, ...]:
    set1 = dict(
        zip(
            ("red", "blue", "green", "purple", "orange", "yellow", "brown", "pink", "grey"), _brewer("Set1_9")
        )
    )
    return tuple(set1[n] for n in names)


SCHEMES: dict[str, Scheme] = {
    s.id: s
    for s in (
        Scheme(
            "PuOr9",
            "Purple-white-orange, 9 classes",
            "indicator values (5.3.1)",
            _brewer("PuOr_9"),
            credit=CREDIT,
        ),
        Scheme(
            "PuOr11",
            "Purple-white-orange, 11 classes",
            "indicator values (5.3.1)",
            _brewer("PuOr_11"),
            credit=CREDIT,
        ),
        Scheme(
            "BrBG9",
            "Green-white-brown, 9 classes",
            "land-use change (5.3.1)",
            _brewer("BrBG_9"),
            credit=CREDIT,
        ),
        Scheme(
            "BrBG11",
            "Green-white-brown, 11 classes",
            "land-use change (5.3.1)",
            _brewer("BrBG_11"),
            credit=CREDIT,
        ),
        Scheme(
            "red_green",
            "Red/green binary",
            "sustainability risk (5.3.4)",
            _set1("red", "green"),
            labels=("sustainability risk", "no risk"),
            credit=CREDIT,
        ),
        Scheme(
            "traffic_light",
            "Red/yellow/green traffic light",
            "quality estimate (5.3.5)",
            _set1("red", "yellow", "green"),
            labels=("weak", "moderate", "good"),
            credit=CREDIT,
        ),
        Scheme(
            "black_white",
            "Black/white binary",
            "selected regions (5.3.3)",
            ("#FFFFFF", "#000000"),
            labels=("not selected", "selected"),
        ),
    )
}


def scheme(name: str) -> Scheme:
    if name not in SCHEMES:
        raise InputError(("scheme", f"must be one of {', '.join(SCHEMES)} (got {name!r})"))
    return SCHEMES[name]


# --- classification --------------------------------------------------------------------------


@dataclass
class ClassInfo:
    index: int  # colour index in the scheme
    lower: float | None  # None: open
    upper: float | None
    colour: str
    count: int = 0
    label: str = ""


@dataclass
class Classification:
    scheme: str
    method: str
    centre: float
    classes: list[ClassInfo]  # the classes shown, lowest first
    class_of: list[int | None]  # per value: colour index (None for a missing value)
    colours: tuple[str, ...]  # the scheme's colours, reversed if asked
    extent: tuple[float, float] | None
    params: dict = field(default_factory=dict)
    credit: str | None = None

    @property
    def breaks(self) -> list[float]:
        """The inner edges between the classes shown."""
        return [c.upper for c in self.classes[:-1] if c.upper is not None]

    @property
    def colour_of(self) -> list[str | None]:
        return [None if i is None else self.colours[i] for i in self.class_of]

    def as_dict(self) -> dict:
        return {
            "scheme": self.scheme,
            "method": self.method,
            "centre": self.centre,
            "extent": list(self.extent) if self.extent else None,
            "params": self.params,
            "classes": [
                {
                    "class": c.index,
                    "lower": c.lower,
                    "upper": c.upper,
                    "colour": c.colour,
                    "count": c.count,
                    "label": c.label,
                }
                for c in self.classes
            ],
            "breaks": self.breaks,
            "class_of": self.class_of,
            "colour_of": self.colour_of,
            "credit": self.credit,
        }


def classify(
    values,
    method: str = "equal",
    scheme_id: str = "PuOr9",
    *,
    centre: float | None = None,
    threshold: float | None = None,
    value_range: tuple[float, float] | None = None,
    step: float | None = None,
    breaks: list[float] | None = None,
    jump: bool = False,
    exceed: Literal["above", "below"] = "above",
    function: str | None = None,
    reverse: bool = False,
) -> Classification:
    """Classes of ``values`` (numbers; None or NaN for missing) on a scheme; see the module."""
    palette = scheme(scheme_id)
    colours = palette.colours[::-1] if reverse else palette.colours
    if method not in METHODS:
        raise InputError(("method", f"must be one of {', '.join(METHODS)} (got {method!r})"))
    try:
        v = np.array([np.nan if x is None else x for x in values], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(("values", "must be a list of numbers (or null for missing)")) from None
    if np.isinf(v).any():
        raise InputError(("values", "must be finite numbers (or null for missing)"))
    data = v[~np.isnan(v)]
    k = palette.k
    _check(
        method,
        k,
        data.size > 0,
        centre=centre,
        threshold=threshold,
        value_range=value_range,
        step=step,
        breaks=breaks,
        jump=jump,
        exceed=exceed,
        function=function,
    )
    params = {
        name: p
        for name, p in (
            ("centre", centre),
            ("threshold", threshold),
            ("range", value_range),
            ("step", step),
            ("breaks", breaks),
            ("function", function),
        )
        if p is not None
    }
    if jump:
        params.update(jump=True, exceed=exceed)
    if reverse:
        params["reverse"] = True
    out = Classification(palette.id, method, 0.0, [], [], colours, None, params, palette.credit)
    if method == "manual":
        return _manual(out, k, v, data, breaks, centre, threshold, jump, exceed)
    if data.size == 0 and (value_range is None or method in ("sd", "percentile")):
        # nothing to divide (every value missing): no classes, no colours; not an error, so a
        # matrix row or map without values for a scenario still draws
        out.centre = _tidy(
            float(centre if centre is not None else threshold if threshold is not None else 0.0)
        )
        out.class_of = [None] * len(v)
        return out

    lo = float(data.min()) if data.size else None
    hi = float(data.max()) if data.size else None
    if value_range is not None and method != "sd" and method != "percentile":
        r_lo, r_hi = float(value_range[0]), float(value_range[1])
        lo, hi = (r_lo if lo is None else min(lo, r_lo)), (r_hi if hi is None else max(hi, r_hi))
    f = _function(function) if method == "damage" else None
    scored = v if f is None else _damage(f, v, lo, hi)  # damage: classes are equal in damage
    if method == "sd":
        z = float(data.mean())
        edges = _centred(z, (step or 1.0) * float(data.std()), k, open_ends=True)
    elif method == "percentile":
        z = float(np.median(data))
        p = step or 100.0 / k
        edges = np.concatenate(
            [[-np.inf], np.percentile(data, [50.0 + (i - k / 2) * p for i in range(1, k)]), [np.inf]]
        )
    else:
        z = float(centre if centre is not None else threshold if threshold is not None else 0.0)
        tz, t_lo, t_hi = (z, lo, hi) if f is None else (float(x) for x in f(np.array([z, lo, hi])))
        if not math.isfinite(tz):
            raise InputError(("function", f"must give a finite number at the centre {fmt(z)}"))
        if method == "clamped":
            r_lo, r_hi = (float(x) for x in value_range)
            m = max(z - r_lo, r_hi - z, 0.0)
            edges = _centred(z, m * (2 / (k - 2)), k, open_ends=True)  # m * (2 / ...): no overflow near 1e308
        else:
            m = max(tz - t_lo, t_hi - tz, 0.0)
            edges = _centred(tz, m * (2 / k), k, open_ends=False)
    out.centre = _tidy(z)
    flat = lo is None or (lo == hi if method in ("sd", "percentile") else m == 0)
    if flat:
        # no spread (or nothing but missing values): one class, the middle one
        mid = k // 2
        out.classes = [ClassInfo(mid, _tidy(z), _tidy(z), colours[mid], int(data.size), fmt(z))]
        out.class_of = [None if np.isnan(x) else mid for x in v]
        out.extent = None if lo is None else (lo, hi)
        return out
    index = _class_index(scored, edges)
    shown = edges if f is None else _inverse(f, edges, lo, hi)
    ends = _class_index(np.array([lo, hi]) if f is None else f(np.array([lo, hi])), edges)
    if ends[1] > ends[0] and shown[ends[1]] == hi and not np.any((index == ends[1]) & ~np.isnan(v)):
        ends[1] -= 1  # the range ends on an edge and no value lies beyond it: the class below closes it
    for i in range(int(ends[0]), int(ends[1]) + 1):
        lower, upper = _finite(shown[i]), _finite(shown[i + 1])
        if method in ("equal", "clamped", "damage"):  # one-signed data: cut off at the centre
            if lower is not None and lower < z <= lo:
                lower = _tidy(z)
            if upper is not None and upper > z >= hi:
                upper = _tidy(z)
        c = ClassInfo(i, lower, upper, colours[i], int(np.count_nonzero((index == i) & ~np.isnan(v))))
        c.label = label(lower, upper)
        out.classes.append(c)
    out.class_of = [None if np.isnan(x) else int(i) for x, i in zip(v, index)]
    out.extent = (lo, hi)
    return out


def _centred(z: float, w: float, k: int, open_ends: bool) -> np.ndarray:
    """K + 1 class edges z + (i - K/2) w: the middle class straddles z (odd K), or z is the
    middle edge (even K)."""
    edges = np.array([z + (i - k / 2) * w for i in range(k + 1)], dtype=np.float64)
    if open_ends:
        edges[0], edges[-1] = -np.inf, np.inf
    return edges


def _class_index(v: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """[lower, upper) classes, the last closed; values off either end go to the end classes
    (missing values get one too; callers mask them)."""
    k = len(edges) - 1
    idx = np.searchsorted(edges[1:-1], v, side="right")
    idx = np.where(v == edges[-1], k - 1, idx)
    return np.clip(idx, 0, k - 1)


def _finite(x: float) -> float | None:
    return None if not math.isfinite(x) else _tidy(float(x))


def _tidy(x: float) -> float:
    """Round away float noise (0.30000000000000004 -> 0.3), keeping 12 significant digits."""
    return float(f"{x:.12g}")


def _manual(
    out: Classification,
    k: int,
    v: np.ndarray,
    data: np.ndarray,
    breaks: list[float],
    centre,
    threshold,
    jump: bool,
    exceed: str,
) -> Classification:
    """Manual breaks: the class holding the centre gets the middle colour, the others the next
    ones out; with jump, values exceeding the threshold take the extreme class."""
    b = [float(x) for x in breaks]
    mid = k // 2
    if jump:
        t = float(threshold)
        edges = np.array([-np.inf, *b, t, np.inf] if exceed == "above" else [-np.inf, t, *b, np.inf])
        n = len(edges) - 1
        over = n - 1 if exceed == "above" else 0  # the class of the values over the threshold
        safe = [j for j in range(n) if j != over]
        # the class next to the threshold on the safe side is the middle one, unless told otherwise
        j_z = (
            _class_index(np.array([float(centre)]), edges)[0]
            if centre is not None
            else safe[-1 if over else 0]
        )
        j_z = min(max(int(j_z), safe[0]), safe[-1])
    else:
        edges = np.array([-np.inf, *b, np.inf])
        n, over, safe = len(edges) - 1, None, list(range(len(edges) - 1))
        z = float(centre if centre is not None else threshold if threshold is not None else 0.0)
        j_z = int(_class_index(np.array([z]), edges)[0])
    colour = {j: mid + (j - j_z) for j in safe}
    room_below, room_above = mid, k - 1 - mid
    if over is not None:  # the extreme colour is the exceeded class's
        colour[over] = k - 1 if over else 0
        room_above, room_below = (room_above - 1, room_below) if over else (room_above, room_below - 1)
    problems = []
    if j_z - safe[0] > room_below:
        problems.append(
            (
                "breaks",
                f"{j_z - safe[0]} classes below the centre class; {out.scheme} has room for {room_below}",
            )
        )
    if safe[-1] - j_z > room_above:
        problems.append(
            (
                "breaks",
                f"{safe[-1] - j_z} classes above the centre class; {out.scheme} has room for {room_above}",
            )
        )
    if problems:
        raise InputError(problems)
    j = _class_index(v, edges)
    if jump and exceed == "above":  # a value at the threshold has not exceeded it
        j = np.where(v == float(threshold), n - 2, j)
    for jj in range(n):
        c = ClassInfo(
            colour[jj],
            _finite(edges[jj]),
            _finite(edges[jj + 1]),
            out.colours[colour[jj]],
            int(np.count_nonzero((j == jj) & ~np.isnan(v))),
        )
        c.label = label(c.lower, c.upper)
        out.classes.append(c)
    if jump:
        out.classes[over].label = f"{'>' if over else '<'} {fmt(float(threshold))} (exceeded)"
    out.centre = _tidy(float(centre if centre is not None else threshold if threshold is not None else 0.0))
    out.class_of = [None if np.isnan(x) else colour[int(i)] for x, i in zip(v, j)]
    out.extent = (float(data.min()), float(data.max())) if data.size else None
    return out


def _check(
    method: str,
    k: int,
    has_data: bool,
    *,
    centre,
    threshold,
    value_range,
    step,
    breaks,
    jump,
    exceed,
    function,
) -> None:
    """Every parameter problem at once, each naming its field."""
    problems = []
    if value_range is not None and (len(value_range) != 2 or not value_range[0] < value_range[1]):
        problems.append(("range", "must be [low, high] with low < high"))
    if method == "clamped":
        if value_range is None:
            problems.append(("range", "required for clamped: the range divided into equal classes"))
        if k < 3:
            problems.append(("scheme", "clamped needs at least 3 colours (two are the open end classes)"))
    if method in ("sd", "percentile"):
        if centre is not None:
            problems.append(
                (
                    "centre",
                    f"{method} classes are centred at the "
                    f"{'mean' if method == 'sd' else 'median'}: leave centre out",
                )
            )
        if value_range is not None:
            problems.append(("range", f"{method} takes its classes from the values: leave range out"))
    if step is not None:
        if method not in ("sd", "percentile"):
            problems.append(
                ("step", "only sd (SDs per class) and percentile (percentage points per class) take a step")
            )
        elif not step > 0:
            problems.append(("step", "must be > 0"))
        elif method == "percentile" and k > 2 and 50 + (k / 2 - 1) * step >= 100:
            problems.append(
                (
                    "step",
                    f"must be < {fmt(50 / (k / 2 - 1))} percentage points for {k} classes "
                    "(the outer breaks must stay within 0-100)",
                )
            )
    if method == "manual":
        if not breaks:
            problems.append(("breaks", "required for manual: one or more class boundaries, ascending"))
        elif any(not b > a for a, b in zip(breaks, breaks[1:])):
            problems.append(("breaks", "must be strictly ascending"))
        elif jump and threshold is not None:
            side = "below" if exceed == "above" else "above"
            if any((b >= threshold) if exceed == "above" else (b <= threshold) for b in breaks):
                problems.append(
                    (
                        "breaks",
                        f"with jump, every break must lie {side} the threshold "
                        f"{fmt(threshold)} (values {exceed} it all take the extreme class)",
                    )
                )
    elif breaks is not None:
        problems.append(("breaks", "only manual takes breaks"))
    if jump:
        if method != "manual":
            problems.append(("jump", "only manual takes jump"))
        elif threshold is None:
            problems.append(("threshold", "required with jump: exceeding it goes to the extreme class"))
    if method == "damage":
        if not function:
            problems.append(
                ("function", "required for damage: the damage as a function of x, e.g. 1 - exp(-x / 50)")
            )
    elif function is not None:
        problems.append(("function", "only damage takes a function"))
    if problems:
        raise InputError(problems)


# --- damage functions: a small, safe expression language in x -----------------------------

_FUNCS = {
    "exp": np.exp,
    "log": np.log,
    "log10": np.log10,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "tanh": np.tanh,
    "atan": np.arctan,
}
_CONSTS = {"pi": math.pi, "e": math.e}
_BINOPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}


def _function(text: str):
    """The damage function ``text`` (in x) as a numpy callable; refuses anything but arithmetic,
    numbers, x, pi, e and exp, log, log10, sqrt, abs, tanh, atan."""
    rule = f"an expression in x with numbers, + - * / **, ( ), pi, e and {', '.join(_FUNCS)} (got {text!r})"
    if not isinstance(text, str) or len(text) > 200:
        raise InputError(("function", "must be at most 200 characters"))
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        raise InputError(("function", f"must be {rule}")) from None

    def build(node):
        if isinstance(node, ast.Expression):
            return build(node.body)
        if (
            isinstance(node, ast.Constant)
            and isinstance(node.value, (int, float))
            and not isinstance(node.value, bool)
        ):
            value = np.float64(node.value)  # numpy: 1 / 0 and 9 ** 9 ** 9 give inf, never raise
            return lambda x: value
        if isinstance(node, ast.Name) and node.id == "x":
            return lambda x: x
        if isinstance(node, ast.Name) and node.id in _CONSTS:
            value = np.float64(_CONSTS[node.id])
            return lambda x: value
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            op, left, right = _BINOPS[type(node.op)], build(node.left), build(node.right)
            return lambda x: op(left(x), right(x))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            op, operand = _UNARY[type(node.op)], build(node.operand)
            return lambda x: op(operand(x))
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in _FUNCS
            and len(node.args) == 1
            and not node.keywords
        ):
            fn, arg = _FUNCS[node.func.id], build(node.args[0])
            return lambda x: fn(arg(x))
        raise InputError(("function", f"must be {rule}"))

    body = build(tree)

    def f(x):
        with np.errstate(all="ignore"):
            y = body(np.asarray(x, dtype=np.float64))
        return np.broadcast_to(np.asarray(y, dtype=np.float64), np.shape(x)).copy()

    return f


def _damage(f, v: np.ndarray, lo: float | None, hi: float | None) -> np.ndarray:
    """f(v), after checking that f is finite and increasing over the values' range."""
    if lo is not None and hi > lo:
        ys = f(np.linspace(lo, hi, 2001))
        if not np.isfinite(ys).all():
            raise InputError(("function", f"must give a finite number for every x in [{fmt(lo)}, {fmt(hi)}]"))
        if not (np.diff(ys) > 0).all():
            raise InputError(
                (
                    "function",
                    f"must increase with x over the values' range [{fmt(lo)}, {fmt(hi)}] "
                    "(negate it if damage falls as x rises)",
                )
            )
    out = f(v)
    out[np.isnan(v)] = np.nan
    return out


def _inverse(f, targets: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The x in [lo, hi] whose damage is each target (bisection on the increasing f); a target
    beyond f's values there is the nearer end."""
    out = np.empty_like(targets)
    f_lo, f_hi = (float(y) for y in f(np.array([lo, hi])))
    for i, target in enumerate(targets):
        if not math.isfinite(target):
            out[i] = target
        elif target <= f_lo:
            out[i] = lo
        elif target >= f_hi:
            out[i] = hi
        else:
            a, b = lo, hi
            for _ in range(200):
                m = 0.5 * (a + b)
                if m in (a, b):
                    break
                a, b = (m, b) if float(f(np.array([m]))[0]) < target else (a, m)
            out[i] = 0.5 * (a + b)
    return out


# --- labels ---------------------------------------------------------------------------------


def fmt(x: float) -> str:
    """A class edge for people: four significant digits, no trailing zeros, an exponent only
    beyond 1e9 or below 1e-6."""
    if x == 0:
        return "0"
    if not 1e-6 <= abs(x) < 1e9:
        return f"{x:.4g}"
    digits = max(0, 3 - int(math.floor(math.log10(abs(x)))))
    text = f"{x:.{min(digits, 8)}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def label(lower: float | None, upper: float | None) -> str:
    """'-1.5 to 1.5', '< -7', '>= 7'."""
    if lower is None and upper is None:
        return "all values"
    if lower is None:
        return f"< {fmt(upper)}"
    if upper is None:
        return f">= {fmt(lower)}"
    if lower == upper:
        return fmt(lower)
    return f"{fmt(lower)} to {fmt(upper)}"
