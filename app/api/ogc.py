"""What the OGC map and coverage faces (app.api.wms, app.api.wcs) share: layer names, the
case-insensitive KVP and its checked values, where a landscape lies without generating it, and
cached image answers. Errors are OGCError here; each face writes its own exception report.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from fastapi import Request, Response

from engine import __version__, geo
from engine.cache import cache_key
from engine.errors import EngineError, InputError, NotFoundError
from engine.grids import lower_left
from engine.spec import DEFAULT_LOCATION, spec_key

from ..errors import status_for
from .common import cached, not_modified, store_of

#: Part of every OGC image and coverage cache key: bump when the same request would give other bytes.
OGC_VERSION = "1"
_POSTED = re.compile(r"L([0-9a-f]{24})")


@dataclass
class OGCError(Exception):
    """An OGC exception: its code (OGC's words), the key at fault, the text, the HTTP status."""

    code: str
    locator: str
    text: str
    status: int = 400
    headers: dict = field(default_factory=dict)


def kvp_of(request: Request) -> dict[str, str]:
    """The query's keys in upper case (OGC keys are case-insensitive), the first of repeats;
    ``SUBSET`` (WCS 2.0 repeats it) as the list of all under ``SUBSET*``."""
    out: dict[str, str] = {}
    for k, v in request.query_params.multi_items():
        out.setdefault(k.upper(), v)
    out["SUBSET*"] = [v for k, v in request.query_params.multi_items() if k.upper() == "SUBSET"]
    return out


def required(kvp: dict, key: str, what: str = "") -> str:
    value = kvp.get(key, "")
    if not value.strip():
        raise OGCError("MissingParameterValue", key, f"{key} is required{': ' + what if what else ''}")
    return value.strip()


def number(kvp: dict, key: str, text: str | None = None) -> float:
    """A finite number (``text``: the value, else kvp[key])."""
    raw = kvp.get(key, "") if text is None else text
    try:
        value = float(raw)
    except ValueError:
        raise OGCError("InvalidParameterValue", key, f"{key} must be a number, not {raw!r}") from None
    if not math.isfinite(value):
        raise OGCError("InvalidParameterValue", key, f"{key} must be a finite number, not {raw!r}")
    return value


def whole(kvp: dict, key: str, low: int = 1, high: int = geo.MAX_PX) -> int:
    value = number(kvp, key, required(kvp, key))
    if value != int(value) or not low <= value <= high:
        raise OGCError(
            "InvalidParameterValue", key, f"{key} must be a whole number {low}..{high}, not {kvp[key]!r}"
        )
    return int(value)


def numbers(kvp: dict, key: str, count: int) -> list[float]:
    parts = required(kvp, key).split(",")
    if len(parts) != count:
        raise OGCError("InvalidParameterValue", key, f"{key} must be {count} comma-separated numbers")
    return [number(kvp, key, p) for p in parts]


def crs_code(kvp: dict, key: str) -> str:
    """The CRS named by ``key``, one GDAL knows; InvalidCRS otherwise."""
    code = required(kvp, key)
    try:
        geo.crs_of(code)
    except InputError:
        raise OGCError(
            "InvalidCRS",
            key,
            f"{key} {code!r}: not a CRS this service knows; use one of {', '.join(geo.CRS_CODES)}",
        ) from None
    return geo.crs_name(code)


def layer_name(ident: str, layer: str) -> str:
    """A layer's public name, ``DE14.CAP209``: an XML NCName (a WCS 2.0 coverage id), so a
    posted landscape's hex id (which may start with a digit) gets an ``L`` in front."""
    return f"{'L' if ident[:1].isdigit() else ''}{ident}.{layer}"


def parse_name(name: str, key: str) -> tuple[str, str]:
    """(landscape id, layer) of a public layer name; LayerNotDefined-style errors via the face."""
    ident, dot, layer = name.strip().partition(".")
    if not dot or not ident or not layer:
        raise OGCError("LayerNotDefined", key, f"{key} {name!r}: names are <landscape>.<layer> (DE14.CAP209)")
    posted = _POSTED.fullmatch(ident)
    return (posted.group(1) if posted else ident), layer


def known(request: Request):
    """(id, spec) of every landscape the service lists: the presets, the newest POSTed to any
    replica (the spec store), and those this process was given."""
    return store_of(request).known()


def spec_bounds(spec) -> tuple[float, float, float, float]:
    """A landscape's EPSG:3035 bounds from its spec alone (no generation): its centre's cell-
    snapped lower-left corner, as the generator places it."""
    loc = (spec.location.lat, spec.location.lon) if spec.location else DEFAULT_LOCATION
    side = 2**spec.n + 1
    xll, yll = lower_left(*loc, (side, side), 20.0)
    return xll, yll, xll + side * 20.0, yll + side * 20.0


def landscape_for(request: Request, ident: str, key: str):
    """The generated landscape of an id, or the face's not-found error at ``key``."""
    try:
        return store_of(request).landscape(ident)
    except NotFoundError as e:
        raise OGCError("LayerNotDefined", key, str(e), 404) from None


def cached_answer(request: Request, parts: tuple, make, media_type: str) -> Response:
    """The cached bytes of a request decided by ``parts`` (ETag, 304, X-Cache), made once."""
    key = cache_key("ogc", *parts, OGC_VERSION, __version__)
    early = not_modified(request, key)
    if early:
        return early
    data, hit = store_of(request).cache.get_or_create(key, make)
    return cached(data, key, hit, media_type)


def spec_key_of(request: Request, ident: str) -> str:
    return spec_key(store_of(request).spec(ident))


def engine_error(e: EngineError, locator_of) -> OGCError:
    """An engine error as an OGCError: 400 for bad input (OGC clients expect it), the locator
    from its field."""
    status = status_for(e)
    status = 400 if status == 422 else status
    fieldname = getattr(e, "field", "") or ""
    code = "InvalidParameterValue" if status < 500 else "NoApplicableCode"
    return OGCError(code, locator_of(fieldname), str(e), status, {})
