"""/api/v1: regions, styles, land uses, landscapes, their grids and their views."""
from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query, Request, Response
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from engine.landuse import LAND_USES, SUB_LAND_USES
from engine.spec import check_spec_bytes
from engine.store import GRID_FORMATS, VIEW_FORMATS, regions

from ..params import STYLES, split_suffix, view_request
from .common import cached, not_modified, prefix_of, store_of

router = APIRouter(prefix="/api/v1", tags=["landscapes"])



@router.get("/regions", summary="The preset NUTS x regions of the report's Table 1")
def list_regions() -> list[dict]:
    return regions()


@router.get("/styles", summary="Render styles")
def list_styles() -> list[dict]:
    return STYLES


@router.get("/land-uses", summary="The land-use code table (grids) and the sub-land-uses")
def land_uses() -> dict:
    return {"land_uses": [{"key": lu.key, "code": lu.code, "label": lu.label, "clc": lu.clc,
                           "rgb": list(lu.rgb)} for lu in LAND_USES],
            "sub_land_uses": [{"key": s.key, "code": s.code, "parent": s.parent, "label": s.label}
                              for s in SUB_LAND_USES],
            "changes": "0 unchanged, else from_code * 10 + to_code"}


@router.post("/landscapes", status_code=201, summary="Register a landscape spec; its id",
             responses={201: {"content": {"application/json": {
                 "example": {"id": "0123456789abcdef01234567"}}}}})
async def create_landscape(request: Request, spec: Annotated[dict[str, Any], Body(
        description="a landscape spec, as for `siat generate --spec`")]) -> JSONResponse:
    check_spec_bytes(len(await request.body()), "body")  # the limits of every face (engine.spec)
    ident = await run_in_threadpool(store_of(request).create, spec)
    href = f"{prefix_of(request)}/api/v1/landscapes/{ident}"  # through the proxy's prefix, if any
    return JSONResponse({"id": ident, "href": href}, status_code=201, headers={"Location": href})


@router.get("/landscapes/{ident}", summary="The report of a landscape (generated on first use)")
def get_landscape(request: Request, ident: str) -> Response:
    return Response(content=store_of(request).report(ident), media_type="application/json")


@router.get("/landscapes/{ident}/grids/{name}",
            summary="A grid layer: .asc (ESRI ASCII), .prj, .tif (GeoTIFF)",
            response_class=Response)
async def get_grid(request: Request, ident: str, name: str) -> Response:
    layer, fmt = split_suffix(name, GRID_FORMATS, "grid")
    return await answer(request, ident, lambda s: s.grid_key(ident, layer, fmt),
                        lambda s: s.grid(ident, layer, fmt),
                        GRID_FORMATS[fmt], filename=f"{ident}-{name}")


async def answer(request: Request, ident: str, key_of, make, media_type: str,
                 filename: str | None = None) -> Response:
    """304, a hit from memory right here on the event loop, or the full path (other layers,
    rendering, generating) on a worker thread. Keys of ids not yet seen need I/O: thread too."""
    s = store_of(request)
    if s.is_known(ident):
        key = key_of(s)
        early = not_modified(request, key)
        if early:
            return early
        data = s.cache.get_local(key)
        if data is not None:
            return cached(data, key, True, media_type, filename)
    else:
        key = await run_in_threadpool(key_of, s)
        early = not_modified(request, key)
        if early:
            return early
    data, key, hit = await run_in_threadpool(make, s)
    return cached(data, key, hit, media_type, filename)


@router.get("/landscapes/{ident}/views/{name}", summary="A perspective view (.jpg or .png)",
            response_class=Response)
async def get_view(request: Request, ident: str, name: str,
                   style: Literal["realistic", "schematic"] = "realistic",
                   yaw: float | None = Query(None, description="degrees clockwise from north"),
                   pitch: float | None = Query(None,
                                               description="degrees; positive looks down from above the POI"),
                   distance: float | None = Query(None, description="m from observer to POI"),
                   aov: float | None = Query(None, description="full vertical angle of view, degrees"),
                   roll: float | None = None,
                   width: int | None = None, height: int | None = None,
                   datetime: str | None = Query(None, description="ISO 8601; sets the sun"),
                   quality: int | None = Query(None, description="JPEG quality 1..100"),
                   highlight: bool = False, legend: bool = False,
                   poi: str | None = Query(None, description="x,y[,z] in landscape-local metres"),
                   background: str | None = Query(None, description="sky colour, hex RRGGBB"),
                   antialias: bool = Query(True, description="smooth edges; false: raw pixels, each "
                                                             "one surface's colour")) -> Response:
    # the declared parameters document and type-check the query (a test holds them to
    # app.params.VIEW_QUERY); view_request reads it, as app.api.front does for hits
    scenario, params = view_request(name, request.query_params, request.app.state.settings.max_size)
    return await answer(request, ident, lambda s: s.view_key(ident, scenario, params),
                        lambda s: s.view(ident, scenario, params), VIEW_FORMATS[params.format])
