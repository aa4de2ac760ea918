"""/api/v1: thematic map images (engine.maps) for the browser's map dialogue: a landscape's land
use and changes, and an indicator over Europe. PNG, or .json for what the image shows."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from engine import __version__, maps
from engine.cache import cache_key
from engine.errors import InputError, NotFoundError
from engine.europe import member_states
from engine.landuse import BY_KEY, LAND_USES
from engine.spec import spec_key

from .colours import division_from_query, legend_url
from .common import cached, not_modified, store_of
from .indicators import BUILTIN, SCHEME_OF_SOURCE, regions_of, table

router = APIRouter(prefix="/api/v1", tags=["maps"])

MAP_VERSION = "1"  # part of every map's cache key: bump when the same request would draw other pixels
FORMATS = {"png": "image/png", "json": "application/json"}
ValueKind = Literal["relative", "change", "policy", "baseline"]


def _split(name: str) -> tuple[str, str]:
    base, dot, suffix = name.rpartition(".")
    if not dot or suffix.lower() not in FORMATS:
        raise NotFoundError(f"map {name!r}: ends in .png or .json", "format")
    return base, suffix.lower()


@router.get(
    "/landscapes/{ident}/maps/{name}",
    response_class=Response,
    summary="A 2D map of a landscape: <scenario>.png (land use), <policy>-changes.png (BrBG); "
    ".json: its legend",
)
async def get_landscape_map(
    request: Request,
    ident: str,
    name: str,
    bbox: str | None = Query(
        None, description="x0,y0,x1,y1 in landscape-local metres (from the lower-left corner); default: all"
    ),
    width: int = 512,
    height: int = 512,
    land_use: str | None = Query(
        None, description="-changes: the land use whose gains and losses are shown (default: most changed)"
    ),
    block: int = Query(1, description="-changes: cells per block side; net change per block"),
):
    layer, fmt = _split(name)
    s = store_of(request)
    spec = await run_in_threadpool(s.spec, ident)
    if layer not in spec.scenarios and not (
        layer.endswith("-changes") and layer[:-8] in spec.scenarios and layer[:-8] != "baseline"
    ):
        names = [*spec.scenarios, *[f"{p}-changes" for p in spec.scenarios if p != "baseline"]]
        raise NotFoundError(f"map {layer!r}: this landscape's maps are {', '.join(names)}", "layer")
    if fmt == "json":
        info = await run_in_threadpool(_landscape_info, s, ident, layer, land_use, block)
        return Response(_json(info), media_type=FORMATS["json"])
    key = cache_key(
        "map", spec_key(spec), layer, bbox, width, height, land_use, block, MAP_VERSION, __version__
    )
    early = not_modified(request, key)
    if early:
        return early

    def make() -> bytes:
        ls = s.landscape(ident)
        win = maps.window(bbox, width, height, maps.landscape_extent(ls))
        return maps.landscape_map(ls, layer, win, land_use, block)

    data, hit = await run_in_threadpool(s.cache.get_or_create, key, make)
    return cached(data, key, hit, FORMATS["png"])


def _landscape_info(s, ident: str, layer: str, land_use: str | None, block: int) -> dict:
    ls = s.landscape(ident)
    kind, scenario = maps.layer_of(ls, layer)
    out = {
        "landscape": ident,
        "layer": layer,
        "kind": kind,
        "scenario": scenario,
        "extent": list(maps.landscape_extent(ls)),
        "cellsize": ls.cellsize,
        "crs": "landscape-local metres from the lower-left corner (EPSG:3035 offsets in the grids' header)",
        "land_uses": [
            {"key": lu.key, "code": lu.code, "label": lu.label, "rgb": "#{:02X}{:02X}{:02X}".format(*lu.rgb)}
            for lu in LAND_USES
        ],
    }
    if kind == "changes":
        chosen, _, result, _ = maps.change_grid(ls, scenario, land_use, block)
        out.update(
            land_use=chosen,
            land_use_label=BY_KEY[chosen].label,
            block=block,
            classification=result.as_dict(),
            legend=legend_url(result, "% of block, net", f"{BY_KEY[chosen].label}: net change"),
            summary=maps.change_summary(ls, scenario),
        )
    elif land_use is not None or block != 1:
        raise InputError(
            [
                (f, "only a -changes map takes it")
                for f, v in (("land_use", land_use), ("block", block != 1))
                if v
            ]
        )
    return out


@router.get(
    "/indicator-maps/{name}",
    response_class=Response,
    summary="A map of one indicator over Europe (<indicator>.png), member states filled and NUTS "
    "regions as discs, coloured as classify divides the values; .json: what it shows",
)
async def get_indicator_map(
    request: Request,
    name: str,
    table_id: str = Query(BUILTIN, alias="table", description="an uploaded table's id"),
    scenario: str | None = Query(None, description="policy case (default: the first)"),
    value: ValueKind = Query(
        "relative", description="relative change %, change, or the policy or baseline value"
    ),
    bbox: str | None = Query(None, description="x0,y0,x1,y1, EPSG:3035 metres"),
    width: int = 800,
    height: int = 760,
    method: str = Query("equal", description="scale division, as for classify"),
    scheme: str | None = Query(None, description="default: PuOr9, BrBG9 for land use"),
    range: str | None = Query(None, description="low,high"),
    step: float | None = None,
    breaks: str | None = Query(None, description="b1,b2,..."),
    centre: float | None = None,
    threshold: float | None = None,
    jump: bool = False,
    exceed: Literal["above", "below"] = "above",
    function: str | None = None,
    reverse: bool = False,
) -> Response:
    indicator, fmt = _split(name)
    query = dict(request.query_params)
    s = store_of(request)
    t = await run_in_threadpool(table, request, table_id)
    if indicator not in t.indicators:
        raise NotFoundError(
            f"indicator {indicator!r}: this table has {', '.join(sorted(t.indicators))}", "indicator"
        )
    ind = t.indicators[indicator]
    rows = [v for v in t.values if v.indicator == indicator]
    scenarios = sorted({v.scenario for v in rows})
    scenario = scenario or scenarios[0]
    if scenario not in scenarios:
        raise NotFoundError(f"scenario {scenario!r}: {indicator} has {', '.join(scenarios)}", "scenario")
    rows = [v for v in rows if v.scenario == scenario]
    query.setdefault("scheme", SCHEME_OF_SOURCE[ind.source] + "9")
    division = division_from_query(
        {k: v for k, v in query.items() if k not in ("table", "scenario", "value", "bbox", "width", "height")}
    )
    numbers = [getattr(v, value) for v in rows]
    result = division.run(numbers)
    regions = {r["region"]: r for r in regions_of(request, t)}
    colours = dict(zip([v.region for v in rows], result.colour_of))
    symbols, listed = [], []
    states = member_states()
    for v, number, cls, colour in zip(rows, numbers, result.class_of, result.colour_of):
        r = regions.get(v.region, {})
        state = v.region.upper() in states
        x, y = r.get("x"), r.get("y")
        if state:
            symbols.append(maps.Symbol(v.region, colour))
        elif x is not None:
            symbols.append(maps.Symbol(v.region, colour, x, y))
        listed.append(
            {
                "region": v.region,
                "name": r.get("name", ""),
                "kind": "state" if state else "region",
                "x": x,
                "y": y,
                "located": state or x is not None,
                "value": number,
                "class": cls,
                "colour": colour,
                "baseline": v.baseline,
                "policy": v.policy,
                "change": v.change,
                "relative": v.relative,
                "fact_sheet": v.fact_sheet,
            }
        )
    win = maps.europe_window(bbox, width, height)
    if fmt == "json":
        unit = "%" if value == "relative" else ind.unit
        return Response(
            _json(
                {
                    "indicator": {
                        "id": ind.id,
                        "name": ind.name,
                        "unit": ind.unit,
                        "dimension": ind.dimension,
                        "threshold": ind.threshold,
                    },
                    "scenario": scenario,
                    "scenarios": scenarios,
                    "value": value,
                    "bbox": [win.x0, win.y0, win.x1, win.y1],
                    "crs": "EPSG:3035",
                    "classification": result.as_dict(),
                    "legend": legend_url(result, unit, ind.id),
                    "regions": listed,
                }
            ),
            media_type="application/json",
        )
    key = cache_key(
        "indicator-map",
        t.key(),
        indicator,
        scenario,
        value,
        [win.x0, win.y0, win.x1, win.y1],
        width,
        height,
        sorted(colours.items(), key=lambda kv: kv[0]),
        sorted((sym.region, sym.x, sym.y) for sym in symbols if sym.x is not None),
        MAP_VERSION,
    )
    early = not_modified(request, key)
    if early:
        return early
    data, hit = await run_in_threadpool(s.cache.get_or_create, key, lambda: maps.europe_map(symbols, win))
    return cached(data, key, hit, FORMATS["png"])


def _json(doc: dict) -> bytes:
    import json

    return json.dumps(doc, ensure_ascii=False, separators=(",", ":")).encode("utf-8")
