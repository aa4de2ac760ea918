"""/api/v1: colour schemes, scale division (classify) and legends (engine.colours, engine.legend)."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request, Response
from pydantic import BaseModel, ConfigDict, Field

from engine import legend
from engine.colours import METHODS, SCHEMES, classify
from engine.errors import InputError, NotFoundError

from .common import CACHE_CONTROL, etag_of, not_modified

router = APIRouter(prefix="/api/v1", tags=["colours"])

Finite = Annotated[float, Field(allow_inf_nan=False)]
MAX_VALUES = 100_000


class Division(BaseModel):
    """How to divide the scale (report 5.3.7) and on which scheme; engine/colours.py explains each."""

    model_config = ConfigDict(extra="forbid")
    method: Literal["equal", "clamped", "sd", "percentile", "damage", "manual"] = "equal"
    scheme: str = Field("PuOr9", description=f"one of {', '.join(SCHEMES)}")
    centre: Finite | None = Field(
        None, description="the value the middle colour stands for (default: threshold, else 0)"
    )
    threshold: Finite | None = None
    range: tuple[Finite, Finite] | None = Field(
        None,
        description="equal: the potential range; clamped: the range divided, with open end classes beyond",
    )
    step: Finite | None = Field(
        None, description="sd: SDs per class (1); percentile: percentage points per class"
    )
    breaks: list[Finite] | None = Field(
        None, max_length=64, description="manual: class boundaries, ascending"
    )
    jump: bool = Field(False, description="manual: a value exceeding the threshold takes the extreme class")
    exceed: Literal["above", "below"] = "above"
    function: str | None = Field(None, max_length=200, description="damage: the damage as a function of x")
    reverse: bool = False

    def run(self, values):
        return classify(
            values,
            self.method,
            self.scheme,
            centre=self.centre,
            threshold=self.threshold,
            value_range=self.range,
            step=self.step,
            breaks=self.breaks,
            jump=self.jump,
            exceed=self.exceed,
            function=self.function,
            reverse=self.reverse,
        )


class ClassifyRequest(Division):
    values: list[Finite | None] = Field(..., max_length=MAX_VALUES, description="numbers; null for missing")
    units: str | None = Field(None, max_length=32, description="for the legend")
    title: str | None = Field(None, max_length=80, description="for the legend")


def division_from_query(query: Mapping[str, str]) -> Division:
    """A Division from query parameters (lists comma-separated: range=-10,10, breaks=1,2,3)."""
    given = {}
    problems = []
    for name in Division.model_fields:
        if name not in query:
            continue
        raw = query[name]
        if name in ("range", "breaks"):
            try:
                given[name] = [float(p) for p in raw.split(",")] if raw.strip() else []
            except ValueError:
                problems.append((name, "must be numbers separated by commas"))
        else:
            given[name] = raw
    if problems:
        raise InputError(problems)
    try:
        return Division.model_validate(given)
    except Exception as e:  # pydantic's ValidationError, as field: rule
        raise InputError(
            [(".".join(str(p) for p in err["loc"]) or "query", err["msg"]) for err in e.errors()]
        ) from None


def legend_url(result, units: str | None = None, title: str | None = None, fmt: str = "svg") -> str | None:
    """The legend of a classification's classes; None when there are none (every value missing)."""
    from urllib.parse import urlencode

    if not result.classes:
        return None

    edges = [result.classes[0].lower, *[c.upper for c in result.classes]]
    query = {
        "edges": ",".join(legend.edge_text(e) for e in edges),
        "classes": ",".join(str(c.index) for c in result.classes),
    }
    if "reverse" in result.params:
        query["reverse"] = "true"
    if units:
        query["units"] = units
    if title:
        query["title"] = title
    return f"/api/v1/legends/{result.scheme}.{fmt}?{urlencode(query)}"


@router.get("/schemes", summary="The colour schemes (report 5.3), lowest class first")
def list_schemes() -> list[dict]:
    return [
        {
            "id": s.id,
            "title": s.title,
            "role": s.role,
            "colours": list(s.colours),
            "labels": list(s.labels),
            "classes": s.k,
            "credit": s.credit,
        }
        for s in SCHEMES.values()
    ]


@router.post(
    "/classify",
    summary="Divide values into a scheme's classes (report 5.3.7)",
    responses={
        200: {
            "content": {
                "application/json": {
                    "example": {
                        "scheme": "PuOr9",
                        "method": "equal",
                        "centre": 0,
                        "breaks": [-0.5, 0.5],
                        "classes": [
                            {
                                "class": 3,
                                "lower": -1.5,
                                "upper": -0.5,
                                "colour": "#FEE0B6",
                                "count": 1,
                                "label": "-1.5 to -0.5",
                            }
                        ],
                        "class_of": [3, 4, 5],
                        "colour_of": ["#FEE0B6", "#F7F7F7", "#D8DAEB"],
                    }
                }
            }
        }
    },
)
def post_classify(body: ClassifyRequest) -> dict:
    result = body.run(body.values)
    out = result.as_dict()
    out["legend"] = {f: legend_url(result, body.units, body.title, f) for f in ("svg", "png")}
    return out


LEGEND_FORMATS = {"svg": "image/svg+xml", "png": "image/png"}


@router.get(
    "/legends/{name}",
    summary="A scheme's legend (.svg or .png): its classes, with breaks and units",
    response_class=Response,
)
def get_legend(
    request: Request,
    name: str,
    edges: str | None = Query(
        None,
        description="class edges, ascending, comma-separated; the first or last empty for an open end class",
    ),
    classes: str | None = Query(None, description="colour index of each class, comma-separated"),
    units: str | None = Query(None, max_length=32),
    title: str | None = Query(None, max_length=80),
    reverse: bool = False,
) -> Response:
    base, dot, suffix = name.rpartition(".")
    if not dot or suffix.lower() not in LEGEND_FORMATS:
        raise NotFoundError(f"legend {name!r}: ends in .svg or .png", "format")
    if base not in SCHEMES:
        raise NotFoundError(f"scheme {base!r}: schemes are {', '.join(SCHEMES)}", "scheme")
    palette = SCHEMES[base]
    edge_list = _numbers(edges, "edges", allow_empty_ends=True) if edges is not None else None
    class_list = (
        [int(x) for x in _numbers(classes, "classes", integers=True)] if classes is not None else None
    )
    rows = legend.rows(palette, edge_list, class_list, reverse)
    fmt = suffix.lower()
    data = (legend.svg if fmt == "svg" else legend.png)(palette, rows, title, units)
    key = hashlib.sha256(data).hexdigest()[:32]
    early = not_modified(request, key)
    if early:
        return early
    return Response(
        data, media_type=LEGEND_FORMATS[fmt], headers={"ETag": etag_of(key), "Cache-Control": CACHE_CONTROL}
    )


def _numbers(text: str, field: str, allow_empty_ends: bool = False, integers: bool = False) -> list:
    parts = text.split(",")
    if len(parts) > legend.MAX_CLASSES + 1:
        raise InputError((field, f"at most {legend.MAX_CLASSES + 1} values"))
    out = []
    for i, p in enumerate(parts):
        p = p.strip()
        if not p and allow_empty_ends and i in (0, len(parts) - 1) and len(parts) > 1:
            out.append(None)
            continue
        try:
            v = int(p) if integers else float(p)
        except ValueError:
            rule = "whole numbers" if integers else "numbers (the first or last may be empty: open)"
            raise InputError((field, f"must be {rule}, separated by commas")) from None
        if not integers and not abs(v) < float("inf"):
            raise InputError((field, "must be finite numbers"))
        out.append(v)
    return out


__all__ = ["router", "Division", "division_from_query", "legend_url", "METHODS"]
