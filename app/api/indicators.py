"""/api/v1: indicator tables (upload and the built-in land-use shares), the known scenes
(landscapes by region) and the member-state table: what the browser dialogues show."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from engine import europe
from engine.errors import NotFoundError
from engine.indicators import (
    DIMENSIONS,
    FIELDS,
    LAND_USE_IDS,
    REQUIRED,
    Table,
    land_use_table,
    parse,
    scene_shares,
)
from engine.landuse import LAND_USES
from engine.maps import lonlat_to_laea
from engine.render.styles import STYLES
from engine.spec import CELLSIZE

from .common import store_of

router = APIRouter(prefix="/api/v1", tags=["indicators"])

BUILTIN = "builtin"
#: The scheme each kind of indicator is drawn in (report 5.1.2): BrBG for land use, PuOr for the rest.
SCHEME_OF_SOURCE = {"landscape": "BrBG", "upload": "PuOr"}


def _row_schema() -> dict:
    """The JSON shape of one row, for the OpenAPI document."""
    number, text = {"type": "number"}, {"type": "string"}
    props = {f: text for f in FIELDS}
    props.update(baseline=number, policy=number, threshold=number)
    props["dimension"] = {"type": "string", "enum": list(DIMENSIONS)}
    return {"type": "object", "properties": props, "required": list(REQUIRED), "additionalProperties": False}


_ROW = _row_schema()
_EXAMPLE_CSV = (
    "region,indicator,name,dimension,unit,baseline,policy,scenario,threshold,fact_sheet\n"
    "DE14,ENV3.1,Nitrogen surplus,Environment,kg/ha,62,55,CAP209,50,https://example.org/n\n"
    "RO024,ENV3.1,Nitrogen surplus,Environment,kg/ha,31,35,CAP209,50,\n"
)


def builtin(request: Request) -> Table:
    return land_use_table(store_of(request).known())


def table(request: Request, ident: str) -> Table:
    """The built-in table, or an uploaded one with the built-in land-use shares added."""
    base = builtin(request)
    if ident == BUILTIN:
        return base
    found = store_of(request).kept(f"indicators-{ident}") if _is_key(ident) else None
    if found is None:
        raise NotFoundError(
            f"indicator table {ident[:64]!r}: no such table (POST one to /api/v1/indicators, "
            f"or use {BUILTIN!r})",
            "table",
        )
    return Table.from_json(found).merged(base)


def _is_key(ident: str) -> bool:
    return len(ident) == 32 and all(c in "0123456789abcdef" for c in ident)


def regions_of(request: Request, t: Table) -> list[dict]:
    """Every region the table has values for, with its name, member state, location (EPSG:3035)
    and the landscapes (scenes) generated for it."""
    states = europe.member_states()
    scenes: dict[str, list] = {}
    for ident, spec in store_of(request).known():
        scenes.setdefault(spec.region, []).append((ident, spec))
    out = []
    for code in sorted({v.region for v in t.values} | set(scenes)):
        country = europe.country_of(code)
        state = states.get(country) if country else None
        specs = scenes.get(code, [])
        name = next((s.name for _, s in specs if s.name), None) or (
            state["name"] if state and code == country else ""
        )
        x = y = None
        located = next((s.location for _, s in specs if s.location), None)
        if located is not None:
            x, y = lonlat_to_laea(located.lon, located.lat)
        elif state and code.upper() == country:
            x, y = state["centroid_x"], state["centroid_y"]
        out.append(
            {
                "region": code,
                "name": name,
                "country": country,
                "country_name": state["name"] if state else None,
                "landscapes": [i for i, _ in specs],
                "x": x,
                "y": y,
                "has_values": any(v.region == code for v in t.values),
            }
        )
    return out


def document(request: Request, ident: str, t: Table) -> dict:
    return {
        "table": ident,
        "dimensions": list(DIMENSIONS),
        "indicators": [
            {
                "id": i.id,
                "name": i.name,
                "dimension": i.dimension,
                "unit": i.unit,
                "threshold": i.threshold,
                "source": i.source,
                "scheme": SCHEME_OF_SOURCE[i.source],
            }
            for i in sorted(t.indicators.values(), key=lambda i: (DIMENSIONS.index(i.dimension), i.id))
        ],
        "scenarios": sorted({v.scenario for v in t.values}),
        "regions": regions_of(request, t),
        "values": [
            {
                "region": v.region,
                "indicator": v.indicator,
                "scenario": v.scenario,
                "baseline": v.baseline,
                "policy": v.policy,
                "change": v.change,
                "relative": v.relative,
                "fact_sheet": v.fact_sheet,
            }
            for v in t.values
        ],
    }


@router.post(
    "/indicators",
    status_code=201,
    summary="Upload an indicator table (CSV or JSON); its id",
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "text/csv": {"schema": {"type": "string"}, "example": _EXAMPLE_CSV},
                "application/json": {
                    "schema": {
                        "oneOf": [
                            {"type": "array", "items": _ROW},
                            {
                                "type": "object",
                                "properties": {"rows": {"type": "array", "items": _ROW}},
                                "required": ["rows"],
                            },
                        ]
                    }
                },
            },
        }
    },
    responses={
        201: {
            "content": {
                "application/json": {
                    "example": {
                        "id": "0123456789abcdef0123456789abcdef",
                        "href": "/api/v1/indicators/0123456789abcdef0123456789abcdef",
                        "rows": 2,
                        "indicators": ["ENV3.1"],
                        "regions": ["DE14", "RO024"],
                        "scenarios": ["CAP209"],
                    }
                }
            }
        }
    },
)
async def post_indicators(request: Request) -> JSONResponse:
    body = await request.body()
    t = await run_in_threadpool(parse, body, request.headers.get("content-type", ""))
    ident = t.key()
    # a user's upload with an id, as a spec is: kept for good, before the id is handed out
    await run_in_threadpool(store_of(request).keep, f"indicators-{ident}", t.to_json())
    href = f"/api/v1/indicators/{ident}"
    return JSONResponse(
        {
            "id": ident,
            "href": href,
            "rows": len(t.values),
            "indicators": sorted(t.indicators),
            "regions": sorted({v.region for v in t.values}),
            "scenarios": sorted({v.scenario for v in t.values}),
        },
        status_code=201,
        headers={"Location": href},
    )


@router.get("/indicators", summary="The built-in indicators: the land-use shares of every known landscape")
def get_builtin(request: Request) -> dict:
    return document(request, BUILTIN, builtin(request))


@router.get(
    "/indicators/{table_id}", summary="An uploaded indicator table, with the built-in land-use shares"
)
def get_table(request: Request, table_id: str) -> dict:
    return document(request, table_id, table(request, table_id))


@router.get(
    "/scenes",
    summary="The known landscapes by region, with the land-use shares they were generated "
    "from, and the land-use colours of each render style",
)
def get_scenes(request: Request) -> dict:
    scenes = [
        {
            "id": ident,
            "region": spec.region,
            "name": spec.name,
            "preset": ident == spec.region,
            "scenarios": list(spec.scenarios),
            "n": spec.n,
            "seed": spec.seed,
            "extent_m": (2**spec.n + 1) * CELLSIZE,
            "shares": scene_shares(spec),
        }
        for ident, spec in store_of(request).known()
    ]
    legend = {
        name: [
            {
                "indicator": f"LU{lu.code}",
                "key": lu.key,
                "label": lu.label,
                "rgb": "#{:02X}{:02X}{:02X}".format(*style.legend_rgb[lu.code]),
            }
            for lu in LAND_USES
        ]
        for name, style in STYLES.items()
    }
    legend["map"] = [
        {"indicator": f"LU{lu.code}", "key": lu.key, "label": lu.label,
         "rgb": "#{:02X}{:02X}{:02X}".format(*lu.rgb)}
        for lu in LAND_USES
    ]
    return {"scenes": scenes, "legends": legend, "land_use_indicators": sorted(LAND_USE_IDS)}


@router.get(
    "/member-states", summary="The member-state table of the country order selector, with its sources"
)
def get_member_states() -> dict:
    return {
        "states": list(europe.member_states().values()),
        "orders": list(europe.ORDERS),
        "source": europe.source(),
    }
