"""The view parameters of every face, in one place.

``engine.render.ViewParams`` is the one model of a view: its fields, defaults, ranges, the
"x,y[,z]" POI and the colour forms, and the messages naming the field. Each face spells the
parameters its own way and maps that spelling onto it through this module: the REST query and
the cache front (a field's name is its query key, the format the file's suffix), SOAP (GetView's
elements), WPVS (its KVP keys: ``app.api.wpvs.VIEW_KVP``), the CLI (``--`` options). A face
imports this module, never another face; :func:`view_params` applies this service's limits, the
same for all of them.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from engine.errors import InputError, NotFoundError
from engine.render.camera import IMAGE_SUFFIXES, ViewParams, poi_values

__all__ = ["IMAGE_SUFFIXES", "STYLES", "VIEW_QUERY", "ViewParams", "poi_values", "split_suffix",
           "view_params", "view_request"]

#: The render styles as the faces list them (REST /styles, WPVS capabilities).
STYLES = [
    {"id": "realistic", "title": "Realistic",
     "role": "L-VIS: lit terrain, individual trees, buildings, haze"},
    {"id": "schematic", "title": "Schematic", "role": "Lenné3D: an illustration, flat colours and outlines"},
]

#: The query keys of a view: every ViewParams field under its own name, but the format, which
#: the file name's suffix gives.
VIEW_QUERY = tuple(name for name in ViewParams.model_fields if name != "format")


def view_params(given: Mapping[str, Any], limit: int | None = None) -> ViewParams:
    """ViewParams of what a face was given (a None value: not given), with width and height
    at most ``limit`` px (the service's SIAT_MAX_SIZE; None: the renderer's own bound). A
    default size over the limit is shrunk to fit; a size asked for over it is refused."""
    given = {k: v for k, v in given.items() if v is not None}
    params = ViewParams.parse(given)
    if limit is None:
        return params
    if max(params.width, params.height) > limit and "width" not in given and "height" not in given:
        scale = limit / max(params.width, params.height)
        params = ViewParams.parse({**given, "width": max(16, int(params.width * scale)),
                                   "height": max(16, int(params.height * scale))})
    problems = [(f, f"must be <= {limit} px on this service") for f in ("width", "height")
                if getattr(params, f) > limit]
    if problems:
        raise InputError(problems)
    return params


def view_request(name: str, query: Mapping[str, str], limit: int) -> tuple[str, ViewParams]:
    """(scenario, ViewParams) of a REST view: its file name (``CAP209.jpg``) and query string.
    The route and the cache front both read a view through this, so both see the same view."""
    scenario, suffix = split_suffix(name, IMAGE_SUFFIXES, "view")
    given: dict[str, Any] = {k: query[k] for k in VIEW_QUERY if k in query}
    given["format"] = IMAGE_SUFFIXES[suffix]
    return scenario, view_params(given, limit)


def split_suffix(name: str, suffixes: Mapping[str, Any], what: str) -> tuple[str, str]:
    """(base, suffix in lower case) of a file name; NotFoundError if the suffix is not one of
    ``suffixes`` (a view or grid file that cannot exist)."""
    base, dot, suffix = name.rpartition(".")
    if not dot or suffix.lower() not in suffixes:
        endings = ", ".join("." + f for f in suffixes)
        raise NotFoundError(f"{what} {name!r}: ends in one of {endings}", "format")
    return base, suffix.lower()
