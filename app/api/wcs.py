"""OGC WCS 1.0.0 and 2.0.1 at /wcs: every grid layer of every landscape as a coverage (the DEM in
metres, float32; land use, changes and sub-land-use codes, int32; nodata -9999), as GeoTIFF or
ESRI ASCII grid, whole or cut out, in EPSG:3035 or reprojected by GDAL (engine.geo).

Coverages are named as the WMS layers: ``<landscape>.<layer>`` (``DE14.dem``, ``DE14.CAP209-changes``,
``DE14.baseline-sub``), XML NCNames as WCS 2.0 needs. WCS 1.0.0: GetCapabilities,
DescribeCoverage (COVERAGE), GetCoverage (COVERAGE, CRS, BBOX in x, y order, WIDTH and HEIGHT or
RESX and RESY, FORMAT GeoTIFF | AAIGrid, RESPONSE_CRS, INTERPOLATION). WCS 2.0.1 (core, KVP,
GeoTIFF, CRS and scaling extensions): GetCapabilities, DescribeCoverage (COVERAGEID),
GetCoverage (COVERAGEID, SUBSET=Y(lo,hi) and X(lo,hi) on EPSG:3035's axes, northing first as the
CRS defines them, or Lat/Long with SUBSETTINGCRS=EPSG:4326; OUTPUTCRS; SCALESIZE=i(w),j(h) or
SCALEFACTOR; FORMAT image/tiff | application/x-ogc-aaigrid). Without subset or scaling, the
grid itself: the same bytes as the REST .tif. Errors: a ServiceExceptionReport (1.0.0) or an
ows:ExceptionReport (2.0.1) naming the key at fault.
"""

from __future__ import annotations

import logging
import math
import re

from fastapi import APIRouter, Request, Response
from lxml import etree as ET

from engine import geo
from engine.errors import EngineError

from . import ogc
from .common import base_of, store_of

router = APIRouter(tags=["ogc"])
log = logging.getLogger("siat")

WCS10 = "http://www.opengis.net/wcs"
WCS20 = "http://www.opengis.net/wcs/2.0"
OWS20 = "http://www.opengis.net/ows/2.0"
GML = "http://www.opengis.net/gml"
GML32 = "http://www.opengis.net/gml/3.2"
GMLCOV = "http://www.opengis.net/gmlcov/1.0"
SWE = "http://www.opengis.net/swe/2.0"
OGC = "http://www.opengis.net/ogc"
XLINK = "http://www.w3.org/1999/xlink"
CRS_URI = "http://www.opengis.net/def/crs/EPSG/0/"
NS10 = {None: WCS10, "gml": GML, "xlink": XLINK}
NS20 = {"wcs": WCS20, "ows": OWS20, "gml": GML32, "gmlcov": GMLCOV, "swe": SWE, "xlink": XLINK}
#: Formats of each version and the engine.geo coverage format each names.
FORMATS_10 = {"geotiff": "tif", "gtiff": "tif", "image/tiff": "tif", "aaigrid": "asc", "arcgrid": "asc"}
FORMATS_20 = {"image/tiff": "tif", "application/x-ogc-aaigrid": "asc", "text/plain": "asc"}
MEDIA = {"tif": "image/tiff", "asc": "text/plain; charset=us-ascii"}


def _el(parent, tag, attrs=None, text=None):
    e = ET.SubElement(parent, tag, attrs or {})
    if text is not None:
        e.text = text
    return e


def _xml(root) -> Response:
    return Response(ET.tostring(root, xml_declaration=True, encoding="utf-8"), media_type="application/xml")


@router.get(
    "/wcs",
    summary="OGC WCS 1.0.0 / 2.0.1: GetCapabilities, DescribeCoverage, GetCoverage",
    response_class=Response,
)
def wcs(request: Request) -> Response:
    kvp = ogc.kvp_of(request)
    asked = kvp.get("VERSION") or kvp.get("ACCEPTVERSIONS", "").split(",")[0].strip() or "2.0.1"
    version = "1.0.0" if asked.startswith("1.") else "2.0.1"
    try:
        service = ogc.required(kvp, "SERVICE", "WCS")
        if service.upper() != "WCS":
            raise ogc.OGCError("InvalidParameterValue", "SERVICE", f"SERVICE must be WCS, not {service!r}")
        req = ogc.required(kvp, "REQUEST", "GetCapabilities, DescribeCoverage or GetCoverage").lower()
        if req == "getcapabilities":
            accepted = [v.strip() for v in kvp.get("ACCEPTVERSIONS", "").split(",") if v.strip()]
            if accepted and not {"1.0.0", "2.0.1", "2.0.0"} & set(accepted):
                raise ogc.OGCError(
                    "VersionNegotiationFailed",
                    "ACCEPTVERSIONS",
                    f"ACCEPTVERSIONS {accepted}: this service speaks WCS 1.0.0 and 2.0.1",
                )
            return capabilities10(request) if version == "1.0.0" else capabilities20(request)
        if kvp.get("VERSION") and kvp["VERSION"] not in ("1.0.0", "2.0.1", "2.0.0"):
            raise ogc.OGCError(
                "InvalidParameterValue",
                "VERSION",
                f"VERSION {kvp['VERSION']!r}: this service speaks WCS 1.0.0 and 2.0.1",
            )
        if req == "describecoverage":
            return describe10(request, kvp) if version == "1.0.0" else describe20(request, kvp)
        if req == "getcoverage":
            return get_coverage10(request, kvp) if version == "1.0.0" else get_coverage20(request, kvp)
        raise ogc.OGCError(
            "OperationNotSupported",
            "REQUEST",
            f"REQUEST {kvp['REQUEST']!r}: use GetCapabilities, DescribeCoverage or GetCoverage",
        )
    except ogc.OGCError as e:
        return exception_report(e, version)
    except EngineError as e:
        key = "COVERAGE" if version == "1.0.0" else "COVERAGEID"
        locators = {
            "bbox": "BBOX" if version == "1.0.0" else "SUBSET",
            "width": "WIDTH",
            "height": "HEIGHT",
            "crs": "CRS",
            "layer": key,
            "landscape": key,
        }
        return exception_report(ogc.engine_error(e, lambda f: locators.get(f, f.upper())), version)
    except Exception as e:  # a bug: still the report the client expects
        log.error("unexpected error", exc_info=e)
        return exception_report(ogc.OGCError("NoApplicableCode", "", "internal error", 500), version)


def exception_report(e: ogc.OGCError, version: str) -> Response:
    if version == "1.0.0":
        code = "CoverageNotDefined" if e.code == "NoSuchCoverage" else e.code
        root = ET.Element(f"{{{OGC}}}ServiceExceptionReport", {"version": "1.2.0"}, nsmap={None: OGC})
        attrs = {"code": code} | ({"locator": e.locator} if e.locator else {})
        _el(root, f"{{{OGC}}}ServiceException", attrs, e.text)
        media = "application/vnd.ogc.se_xml"
    else:
        root = ET.Element(f"{{{OWS20}}}ExceptionReport", {"version": "2.0.0"}, nsmap={"ows": OWS20})
        ex = _el(
            root,
            f"{{{OWS20}}}Exception",
            {"exceptionCode": e.code} | ({"locator": e.locator} if e.locator else {}),
        )
        _el(ex, f"{{{OWS20}}}ExceptionText", text=e.text)
        media = "application/xml"
    status = 404 if e.code in ("NoSuchCoverage", "CoverageNotDefined") else e.status
    return Response(
        ET.tostring(root, xml_declaration=True, encoding="utf-8"),
        status_code=status,
        headers=e.headers,
        media_type=media,
    )


# --- the coverages --------------------------------------------------------------------------


def _offered(spec) -> list[str]:
    names = ["dem"]
    for i, scenario in enumerate(spec.scenarios):
        names.append(scenario)
        if i:
            names.append(f"{scenario}-changes")
    return names + [f"{s}-sub" for s in spec.scenarios]


def _coverages(request: Request):
    """(name, id, spec, layer, EPSG:3035 bounds) of every coverage."""
    for ident, spec in ogc.known(request):
        bounds = ogc.spec_bounds(spec)
        for layer in _offered(spec):
            yield ogc.layer_name(ident, layer), ident, spec, layer, bounds


def _coverage(request: Request, name: str, key: str):
    """(id, spec, layer) of a coverage name; NoSuchCoverage otherwise."""
    try:
        ident, layer = ogc.parse_name(name, key)
        spec = store_of(request).spec(ident)
    except (ogc.OGCError, EngineError):
        spec = None
    if spec is None or layer not in _offered(spec):
        raise ogc.OGCError(
            "NoSuchCoverage", key, f"{key}: no coverage {name!r}; GetCapabilities lists them", 404
        )
    return ident, spec, layer


def _label(spec, layer: str) -> str:
    what = (
        "elevation (m)"
        if layer == "dem"
        else "sub-land-use codes"
        if layer.endswith("-sub")
        else "change codes (from * 10 + to)"
        if layer.endswith("-changes")
        else "land-use codes"
    )
    return f"{spec.region} {spec.name}: {layer}, {what}".replace("  ", " ")


def _wgs84(bounds) -> tuple[float, float, float, float]:
    from rasterio.warp import transform_bounds

    return transform_bounds(geo.native_crs(), geo.crs_of("CRS:84"), *bounds, densify_pts=21)


def _answer(request: Request, ident: str, layer: str, target: geo.Box | None, fmt: str) -> Response:
    parts = (
        "coverage",
        ogc.spec_key_of(request, ident),
        layer,
        fmt,
        None
        if target is None
        else (target.crs, target.x0, target.y0, target.x1, target.y1, target.width, target.height),
    )

    def make() -> bytes:
        return geo.coverage(ogc.landscape_for(request, ident, "COVERAGE"), layer, target, fmt)

    response = ogc.cached_answer(request, parts, make, MEDIA[fmt])
    if response.status_code == 200:
        response.headers["Content-Disposition"] = f'inline; filename="{ogc.layer_name(ident, layer)}.{fmt}"'
    return response


# --- WCS 1.0.0 ------------------------------------------------------------------------------


def capabilities10(request: Request) -> Response:
    href = f"{base_of(request)}/wcs?"
    W = f"{{{WCS10}}}"
    root = ET.Element(W + "WCS_Capabilities", {"version": "1.0.0"}, nsmap=NS10)
    service = _el(root, W + "Service")
    _el(service, W + "name", text="WCS")
    _el(service, W + "label", text="SIAT landscapes: grids as coverages")
    _el(service, W + "fees", text="NONE")  # required by the schema (and OWSLib)
    _el(service, W + "accessConstraints", text="NONE")
    capability = _el(root, W + "Capability")
    req = _el(capability, W + "Request")
    for op in ("GetCapabilities", "DescribeCoverage", "GetCoverage"):
        get = _el(_el(_el(_el(req, W + op), W + "DCPType"), W + "HTTP"), W + "Get")
        _el(get, W + "OnlineResource", {f"{{{XLINK}}}href": href})
    _el(_el(capability, W + "Exception"), W + "Format", text="application/vnd.ogc.se_xml")
    content = _el(root, W + "ContentMetadata")
    for name, _, spec, layer, bounds in _coverages(request):
        brief = _el(content, W + "CoverageOfferingBrief")
        _el(brief, W + "name", text=name)
        _el(brief, W + "label", text=_label(spec, layer))
        _lonlat(brief, bounds)
    return _xml(root)


def _lonlat(parent, bounds) -> None:
    w, s, e, n = _wgs84(bounds)
    env = _el(parent, f"{{{WCS10}}}lonLatEnvelope", {"srsName": "urn:ogc:def:crs:OGC:1.3:CRS84"})
    _el(env, f"{{{GML}}}pos", text=f"{w:.8f} {s:.8f}")
    _el(env, f"{{{GML}}}pos", text=f"{e:.8f} {n:.8f}")


def describe10(request: Request, kvp: dict) -> Response:
    W = f"{{{WCS10}}}"
    root = ET.Element(W + "CoverageDescription", {"version": "1.0.0"}, nsmap=NS10)
    for name in ogc.required(kvp, "COVERAGE").split(","):
        ident, spec, layer = _coverage(request, name.strip(), "COVERAGE")
        x0, y0, x1, y1 = bounds = ogc.spec_bounds(spec)
        side = 2**spec.n + 1
        offering = _el(root, W + "CoverageOffering")
        _el(offering, W + "name", text=ogc.layer_name(ident, layer))
        _el(offering, W + "label", text=_label(spec, layer))
        _lonlat(offering, bounds)
        domain = _el(_el(offering, W + "domainSet"), W + "spatialDomain")
        env = _el(domain, f"{{{GML}}}Envelope", {"srsName": "EPSG:3035"})
        _el(env, f"{{{GML}}}pos", text=f"{x0:.3f} {y0:.3f}")
        _el(env, f"{{{GML}}}pos", text=f"{x1:.3f} {y1:.3f}")
        grid = _el(domain, f"{{{GML}}}RectifiedGrid", {"dimension": "2", "srsName": "EPSG:3035"})
        limits = _el(_el(grid, f"{{{GML}}}limits"), f"{{{GML}}}GridEnvelope")
        _el(limits, f"{{{GML}}}low", text="0 0")
        _el(limits, f"{{{GML}}}high", text=f"{side - 1} {side - 1}")
        _el(grid, f"{{{GML}}}axisName", text="x")
        _el(grid, f"{{{GML}}}axisName", text="y")
        origin = _el(grid, f"{{{GML}}}origin")  # the centre of the north-west cell (GML's grid points)
        _el(origin, f"{{{GML}}}pos", text=f"{x0 + 10:.3f} {y1 - 10:.3f}")
        _el(grid, f"{{{GML}}}offsetVector", text="20 0")
        _el(grid, f"{{{GML}}}offsetVector", text="0 -20")
        ranges = _el(_el(offering, W + "rangeSet"), W + "RangeSet")
        _el(ranges, W + "name", text=layer)
        _el(ranges, W + "label", text=_label(spec, layer))
        _el(_el(ranges, W + "nullValues"), W + "singleValue", text="-9999")
        crss = _el(offering, W + "supportedCRSs")
        for code in geo.CRS_CODES:
            _el(crss, W + "requestResponseCRSs", text=code)
        _el(crss, W + "nativeCRSs", text="EPSG:3035")
        formats = _el(offering, W + "supportedFormats", {"nativeFormat": "GeoTIFF"})
        for f in ("GeoTIFF", "AAIGrid"):
            _el(formats, W + "formats", text=f)
        methods = _el(offering, W + "supportedInterpolations", {"default": "nearest neighbor"})
        for m in ("nearest neighbor", "bilinear"):
            _el(methods, W + "interpolationMethod", text=m)
    return _xml(root)


def get_coverage10(request: Request, kvp: dict) -> Response:
    ident, spec, layer = _coverage(request, ogc.required(kvp, "COVERAGE"), "COVERAGE")
    fmt_text = ogc.required(kvp, "FORMAT")
    fmt = FORMATS_10.get(fmt_text.lower())
    if fmt is None:
        raise ogc.OGCError("InvalidFormat", "FORMAT", f"FORMAT {fmt_text!r}: use GeoTIFF or AAIGrid")
    code = ogc.crs_code(kvp, "CRS")
    out_code = ogc.crs_code(kvp, "RESPONSE_CRS") if kvp.get("RESPONSE_CRS") else code
    _interpolation(kvp, layer)
    if "BBOX" not in kvp:
        raise ogc.OGCError("MissingParameterValue", "BBOX", "BBOX is required (minx,miny,maxx,maxy in CRS)")
    x0, y0, x1, y1 = ogc.numbers(kvp, "BBOX", 4)
    if not (x0 < x1 and y0 < y1):
        raise ogc.OGCError("InvalidParameterValue", "BBOX", "BBOX must have minx < maxx and miny < maxy")
    if out_code != code:
        from rasterio.warp import transform_bounds

        x0, y0, x1, y1 = transform_bounds(
            geo.crs_of(code), geo.crs_of(out_code), x0, y0, x1, y1, densify_pts=21
        )
    width, height = _size10(kvp, x1 - x0, y1 - y0)
    target = geo.box(out_code, [x0, y0, x1, y1], width, height)
    return _answer(request, ident, layer, _native_or(target, spec), fmt)


def _size10(kvp: dict, dx: float, dy: float) -> tuple[int, int]:
    if kvp.get("WIDTH") or kvp.get("HEIGHT"):
        return ogc.whole(kvp, "WIDTH"), ogc.whole(kvp, "HEIGHT")
    if kvp.get("RESX") or kvp.get("RESY"):
        rx, ry = (
            ogc.number(kvp, "RESX", ogc.required(kvp, "RESX")),
            ogc.number(kvp, "RESY", ogc.required(kvp, "RESY")),
        )
        for key, r, d in (("RESX", rx, dx), ("RESY", ry, dy)):
            if r <= 0 or not 1 <= round(d / r) <= geo.MAX_PX:
                raise ogc.OGCError(
                    "InvalidParameterValue", key, f"{key} must be > 0 and give 1..{geo.MAX_PX} cells"
                )
        return max(1, round(dx / rx)), max(1, round(dy / ry))
    raise ogc.OGCError("MissingParameterValue", "WIDTH", "WIDTH and HEIGHT (or RESX and RESY) are required")


def _interpolation(kvp: dict, layer: str) -> None:
    method = kvp.get("INTERPOLATION", "").strip().lower()
    if method and method not in ("nearest neighbor", "nearest", "bilinear"):
        raise ogc.OGCError(
            "InvalidParameterValue",
            "INTERPOLATION",
            f"INTERPOLATION {kvp['INTERPOLATION']!r}: use nearest neighbor or bilinear (the DEM "
            "is warped bilinearly, codes by the nearest cell)",
        )


def _native_or(target: geo.Box, spec) -> geo.Box | None:
    """None (the grid as it is) when ``target`` is exactly the landscape's own grid."""
    if geo.crs_of(target.crs) != geo.native_crs() and target.crs.upper() != "EPSG:3035":
        return target
    side = 2**spec.n + 1
    same = all(
        math.isclose(a, b, abs_tol=1e-6)
        for a, b in zip((target.x0, target.y0, target.x1, target.y1), ogc.spec_bounds(spec))
    )
    return None if same and target.width == side and target.height == side else target


# --- WCS 2.0.1 ------------------------------------------------------------------------------


def capabilities20(request: Request) -> Response:
    href = f"{base_of(request)}/wcs?"
    OW, W = f"{{{OWS20}}}", f"{{{WCS20}}}"
    root = ET.Element(W + "Capabilities", {"version": "2.0.1"}, nsmap=NS20)
    ident = _el(root, OW + "ServiceIdentification")
    _el(ident, OW + "Title", text="SIAT landscapes: grids as coverages")
    _el(ident, OW + "ServiceType", {"codeSpace": "OGC"}, "OGC WCS")
    _el(ident, OW + "ServiceTypeVersion", text="2.0.1")
    for profile in ("core", "get-kvp", "geotiff", "crs", "scaling"):
        spec_uri = {
            "core": "WCS/2.0/conf/core",
            "get-kvp": "WCS_protocol-binding_get-kvp/1.0/conf/get-kvp",
            "geotiff": "GMLCOV_geotiff-coverages/1.0/conf/geotiff-coverage",
            "crs": "WCS_service-extension_crs/1.0/conf/crs",
            "scaling": "WCS_service-extension_scaling/1.0/conf/scaling",
        }[profile]
        _el(ident, OW + "Profile", text=f"http://www.opengis.net/spec/{spec_uri}")
    provider = _el(root, OW + "ServiceProvider")  # required by OWS Common 2.0 (and OWSLib)
    _el(provider, OW + "ProviderName", text="SIAT landscapes")
    _el(_el(provider, OW + "ServiceContact"), OW + "IndividualName", text="SIAT landscapes service")
    ops = _el(root, OW + "OperationsMetadata")
    for op in ("GetCapabilities", "DescribeCoverage", "GetCoverage"):
        http = _el(_el(_el(ops, OW + "Operation", {"name": op}), OW + "DCP"), OW + "HTTP")
        _el(http, OW + "Get", {f"{{{XLINK}}}href": href})
    meta = _el(root, W + "ServiceMetadata")
    for f in FORMATS_20:
        if f != "text/plain":
            _el(meta, W + "formatSupported", text=f)
    contents = _el(root, W + "Contents")
    for name, _, _, _, bounds in _coverages(request):
        summary = _el(contents, W + "CoverageSummary")
        _el(summary, W + "CoverageId", text=name)
        _el(summary, W + "CoverageSubtype", text="RectifiedGridCoverage")
        w, s, e, n = _wgs84(bounds)
        box = _el(summary, OW + "WGS84BoundingBox")
        _el(box, OW + "LowerCorner", text=f"{w:.8f} {s:.8f}")
        _el(box, OW + "UpperCorner", text=f"{e:.8f} {n:.8f}")
    return _xml(root)


def describe20(request: Request, kvp: dict) -> Response:
    G, W = f"{{{GML32}}}", f"{{{WCS20}}}"
    root = ET.Element(W + "CoverageDescriptions", nsmap=NS20)
    srs = CRS_URI + "3035"
    for name in ogc.required(kvp, "COVERAGEID").split(","):
        ident, spec, layer = _coverage(request, name.strip(), "COVERAGEID")
        cid = ogc.layer_name(ident, layer)
        x0, y0, x1, y1 = ogc.spec_bounds(spec)
        side = 2**spec.n + 1
        desc = _el(root, W + "CoverageDescription", {G + "id": cid})
        # EPSG:3035's own axis order: northing (Y), then easting (X)
        env = _el(
            _el(desc, G + "boundedBy"),
            G + "Envelope",
            {"srsName": srs, "axisLabels": "Y X", "uomLabels": "m m", "srsDimension": "2"},
        )
        _el(env, G + "lowerCorner", text=f"{y0:.3f} {x0:.3f}")
        _el(env, G + "upperCorner", text=f"{y1:.3f} {x1:.3f}")
        _el(desc, W + "CoverageId", text=cid)
        grid = _el(
            _el(desc, G + "domainSet"), G + "RectifiedGrid", {G + "id": f"grid-{cid}", "dimension": "2"}
        )
        limits = _el(_el(grid, G + "limits"), G + "GridEnvelope")
        _el(limits, G + "low", text="0 0")
        _el(limits, G + "high", text=f"{side - 1} {side - 1}")
        _el(grid, G + "axisLabels", text="i j")
        point = _el(_el(grid, G + "origin"), G + "Point", {G + "id": f"origin-{cid}", "srsName": srs})
        _el(point, G + "pos", text=f"{y1 - 10:.3f} {x0 + 10:.3f}")  # centre of the north-west cell
        _el(grid, G + "offsetVector", {"srsName": srs}, "0 20")  # i: east
        _el(grid, G + "offsetVector", {"srsName": srs}, "-20 0")  # j: south
        record = _el(_el(desc, f"{{{GMLCOV}}}rangeType"), f"{{{SWE}}}DataRecord")
        quantity = _el(_el(record, f"{{{SWE}}}field", {"name": layer}), f"{{{SWE}}}Quantity")
        _el(quantity, f"{{{SWE}}}description", text=_label(spec, layer))
        _el(_el(quantity, f"{{{SWE}}}nilValues"), f"{{{SWE}}}NilValues")
        nil = quantity.find(f"{{{SWE}}}nilValues/{{{SWE}}}NilValues")
        _el(nil, f"{{{SWE}}}nilValue", {"reason": "http://www.opengis.net/def/nil/OGC/0/missing"}, "-9999")
        _el(quantity, f"{{{SWE}}}uom", {"code": "m" if layer == "dem" else "1"})
        params = _el(desc, W + "ServiceParameters")
        _el(params, W + "CoverageSubtype", text="RectifiedGridCoverage")
        _el(params, W + "nativeFormat", text="image/tiff")
    return _xml(root)


_SUBSET = re.compile(r"^\s*(\w+)(?:,[^()]*)?\(\s*([^,()]*?)\s*(?:,\s*([^,()]*?)\s*)?\)\s*$")
_SCALE = re.compile(r"^\s*(\w+)\(\s*([^()]*?)\s*\)\s*$")
#: Axis labels of a subset, by whether they name easting/longitude ("x") or northing/latitude ("y").
_AXES = {
    "x": "x",
    "e": "x",
    "easting": "x",
    "long": "x",
    "lon": "x",
    "longitude": "x",
    "y": "y",
    "n": "y",
    "northing": "y",
    "lat": "y",
    "latitude": "y",
}


def get_coverage20(request: Request, kvp: dict) -> Response:
    ident, spec, layer = _coverage(request, ogc.required(kvp, "COVERAGEID"), "COVERAGEID")
    fmt_text = kvp.get("FORMAT", "image/tiff")
    fmt = FORMATS_20.get(fmt_text.lower())
    if fmt is None:
        raise ogc.OGCError(
            "InvalidParameterValue",
            "FORMAT",
            f"FORMAT {fmt_text!r}: use image/tiff or application/x-ogc-aaigrid",
        )
    subsetting = _crs20(kvp, "SUBSETTINGCRS")
    output = _crs20(kvp, "OUTPUTCRS") or subsetting or "EPSG:3035"
    subsetting = subsetting or "EPSG:3035"
    full = ogc.spec_bounds(spec)
    if subsetting != "EPSG:3035":
        full = geo.bounds_in_crs(full, subsetting)
    lo = {"x": full[0], "y": full[1]}
    hi = {"x": full[2], "y": full[3]}
    seen = set()
    for text in kvp["SUBSET*"]:
        m = _SUBSET.match(text)
        axis = _AXES.get(m.group(1).lower()) if m else None
        if axis is None or m.group(3) is None:
            raise ogc.OGCError(
                "InvalidSubsetting" if m else "InvalidParameterValue",
                "SUBSET",
                f"SUBSET {text!r}: use Y(low,high) and X(low,high) (E/N, Lat/Long too)",
            )
        if axis in seen:
            raise ogc.OGCError("InvalidAxisLabel", "SUBSET", f"SUBSET: axis {m.group(1)} given twice")
        seen.add(axis)
        a, b = ogc.number(kvp, "SUBSET", m.group(2)), ogc.number(kvp, "SUBSET", m.group(3))
        if a >= b:
            raise ogc.OGCError("InvalidSubsetting", "SUBSET", f"SUBSET {text!r}: low must be below high")
        lo[axis], hi[axis] = max(a, lo[axis]), min(b, hi[axis])
        if lo[axis] >= hi[axis]:
            raise ogc.OGCError("InvalidSubsetting", "SUBSET", f"SUBSET {text!r}: outside the coverage")
    box = [lo["x"], lo["y"], hi["x"], hi["y"]]
    if output != subsetting:
        from rasterio.warp import transform_bounds

        box = list(transform_bounds(geo.crs_of(subsetting), geo.crs_of(output), *box, densify_pts=21))
    width, height = _size20(kvp, box, output, spec)
    target = geo.box(output, box, width, height)
    return _answer(request, ident, layer, _native_or(target, spec), fmt)


def _crs20(kvp: dict, key: str) -> str | None:
    return ogc.crs_code(kvp, key) if kvp.get(key) else None


def _size20(kvp: dict, box, code: str, spec) -> tuple[int, int]:
    """Pixels of the output: SCALESIZE, else SCALEFACTOR, else the grid's own 20 m cells."""
    if kvp.get("SCALESIZE"):
        sizes = {}
        for part in kvp["SCALESIZE"].split(","):
            m = _SCALE.match(part)
            label = m.group(1).lower() if m else ""
            axis = {"i": "x", "j": "y"}.get(label) or _AXES.get(label)
            if axis is None:
                raise ogc.OGCError(
                    "InvalidParameterValue", "SCALESIZE", f"SCALESIZE {part!r}: use i(width),j(height)"
                )
            sizes[axis] = ogc.whole({"SCALESIZE": m.group(2)}, "SCALESIZE")
        if set(sizes) != {"x", "y"}:
            raise ogc.OGCError(
                "InvalidParameterValue", "SCALESIZE", "SCALESIZE must give i(width) and j(height)"
            )
        return sizes["x"], sizes["y"]
    factor = ogc.number(kvp, "SCALEFACTOR") if kvp.get("SCALEFACTOR") else 1.0
    if factor <= 0:
        raise ogc.OGCError("InvalidScaleFactor", "SCALEFACTOR", "SCALEFACTOR must be > 0")
    native = ogc.spec_bounds(spec)
    cells = 2**spec.n + 1
    if code != "EPSG:3035":  # as many cells across as the landscape's own part of the box
        full = geo.bounds_in_crs(native, code)
        fx, fy = (box[2] - box[0]) / (full[2] - full[0]), (box[3] - box[1]) / (full[3] - full[1])
    else:
        fx, fy = (box[2] - box[0]) / (native[2] - native[0]), (box[3] - box[1]) / (native[3] - native[1])
    w, h = max(1, round(cells * fx / factor)), max(1, round(cells * fy / factor))
    if max(w, h) > geo.MAX_PX:
        raise ogc.OGCError("InvalidScaleFactor", "SCALEFACTOR", f"the output would be over {geo.MAX_PX} px")
    return w, h
