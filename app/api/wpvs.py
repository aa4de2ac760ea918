"""An OGC Web Perspective View Service face (deegree3 WPVS KVP): GetCapabilities and GetView.

Keys are case-insensitive. GetView takes deegree3's parameters: POI (x,y,z), YAW, PITCH,
DISTANCE, AOV, ROLL, WIDTH, HEIGHT, OUTPUTFORMAT (image/jpeg | image/png), DATASETS
(``<landscape>`` or ``<landscape>:<scenario>``, one per view), STYLES (realistic | schematic;
deegree3's client sends ``default``: realistic), QUALITY (0..1 as deegree3, or 1..100),
BACKGROUNDCOLOR (0xRRGGBB or #RRGGBB), DATETIME (ISO 8601), ANTIALIAS (true, the default, or
false: raw pixels; this service's own key). CRS=EPSG:3035 gives POI in
ETRS89-LAEA; without CRS (or CRS=local) POI is landscape-local metres, as in the REST API.
deegree3's other keys are checked and then have nothing left to decide: VERSION (1.0.0),
BOUNDINGBOX (x0,y0,x1,y1), ELEVATIONMODEL (the dataset's own landscape), FARCLIPPINGPLANE,
EXCEPTIONFORMAT (the reports are XML whatever it says); SCALE other than 1, BACKGROUND (a sky
image) and TRANSPARENT=true are refused, as what this service cannot draw. Unlike deegree3,
which requires them, the camera and size keys are optional: they take the REST defaults.
Errors are OGC ExceptionReports (HTTP 400 / 404 / 503) whose locator is the key at fault.

The capabilities are those deegree3's WPVS writes and its WPVSClient reads: namespace
``http://www.opengis.net/wpvs/1.0.0-pre`` bound to ``wpvs`` on the root (the client builds its
XPath prefixes from the root's declarations), each landscape and scenario a
``wpvs:Dataset[@queryable='true']`` with its ``wpvs:Name`` (``DE14:CAP209``), each landscape's
terrain a ``wpvs:ElevationModel`` with its ``wpvs:Name`` (``DE14``); the presets and every
landscape this process has been given.
"""
from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET

from fastapi import APIRouter, Request, Response

from engine.errors import EngineError, InputError
from engine.grids import lower_left
from engine.render.camera import parse_hex_colour
from engine.spec import DEFAULT_LOCATION
from engine.store import VIEW_FORMATS

from ..errors import headers_for, status_for
from ..params import IMAGE_SUFFIXES, STYLES, poi_values, view_params
from .common import cached, not_modified, public_base, store_of

router = APIRouter(tags=["wpvs"])

OWS = "http://www.opengis.net/ows/1.1"
WPVS = "http://www.opengis.net/wpvs/1.0.0-pre"  # as deegree3 writes it
XLINK = "http://www.w3.org/1999/xlink"
#: GetView's KVP keys and the ViewParams field (app.params) each one sets.
VIEW_KVP = {"POI": "poi", "YAW": "yaw", "PITCH": "pitch", "DISTANCE": "distance", "AOV": "aov",
            "ROLL": "roll", "WIDTH": "width", "HEIGHT": "height", "QUALITY": "quality",
            "BACKGROUNDCOLOR": "background", "DATETIME": "datetime", "STYLES": "style",
            "OUTPUTFORMAT": "format", "ANTIALIAS": "antialias"}
ET.register_namespace("ows", OWS)
ET.register_namespace("wpvs", WPVS)
ET.register_namespace("xlink", XLINK)


log = logging.getLogger("siat")


class OWSException(Exception):
    def __init__(self, code: str, locator: str, text: str, status: int = 400, headers: dict | None = None):
        super().__init__(text)
        self.code, self.locator, self.text = code, locator, text
        self.status, self.headers = status, headers or {}


def exception_report(e: OWSException) -> Response:
    root = ET.Element(f"{{{OWS}}}ExceptionReport", {"version": "1.1.0"})
    ex = ET.SubElement(root, f"{{{OWS}}}Exception", {"exceptionCode": e.code, "locator": e.locator})
    ET.SubElement(ex, f"{{{OWS}}}ExceptionText").text = e.text
    return Response(ET.tostring(root, xml_declaration=True, encoding="utf-8"), status_code=e.status,
                    media_type="application/vnd.ogc.se_xml", headers=e.headers)


@router.get("/wpvs", summary="OGC WPVS: GetCapabilities, GetView (deegree3 KVP)", response_class=Response)
def wpvs(request: Request) -> Response:
    kvp = {k.upper(): v for k, v in request.query_params.items()}
    try:
        service = kvp.get("SERVICE")
        if service is None:
            raise OWSException("MissingParameterValue", "SERVICE", "SERVICE is required (SERVICE=WPVS)")
        if service.upper() != "WPVS":
            raise OWSException("InvalidParameterValue", "SERVICE", f"SERVICE must be WPVS, not {service!r}")
        req = kvp.get("REQUEST")
        if req is None:
            raise OWSException("MissingParameterValue", "REQUEST",
                               "REQUEST is required: GetCapabilities or GetView")
        if req.lower() == "getcapabilities":
            accepted = [v.strip() for v in kvp.get("ACCEPTVERSIONS", "").split(",") if v.strip()]
            if accepted and "1.0.0" not in accepted:
                raise OWSException("VersionNegotiationFailed", "ACCEPTVERSIONS",
                                   f"ACCEPTVERSIONS {', '.join(accepted)}: this service speaks WPVS 1.0.0")
            return capabilities(request)
        if req.lower() == "getview":
            return get_view(request, kvp)
        raise OWSException("OperationNotSupported", "REQUEST",
                           f"REQUEST {req!r}: use GetCapabilities or GetView")
    except OWSException as e:
        return exception_report(e)
    except EngineError as e:
        return exception_report(ows_exception(e))
    except Exception as e:  # a bug: still an ExceptionReport, as the client expects one
        log.error("unexpected error", exc_info=e)
        return exception_report(OWSException("NoApplicableCode", "", "internal error", 500))


def ows_exception(e: EngineError) -> OWSException:
    """An engine error as an OWS exception: its field's key as the locator."""
    status = status_for(e)
    status = 400 if status == 422 else status  # OGC clients expect 400 for a bad parameter
    field = getattr(e, "field", "") or ""
    code = "InvalidParameterValue" if status < 500 else "NoApplicableCode"
    key = lambda f: _LOCATOR.get(f.split(".")[0], f.upper())
    problems = getattr(e, "problems", [])  # each in the KVP's words: "STYLE: ..." not "style: ..."
    text = "; ".join(f"{key(f)}: {r}" for f, r in problems) if isinstance(e, InputError) else str(e)
    return OWSException(code, key(field), text, status, headers_for(e))


#: The key an engine error's field is reported under (its locator).
_LOCATOR = {field: key for key, field in VIEW_KVP.items()} | {"landscape": "DATASETS", "scenario": "DATASETS"}


def _float(kvp: dict, key: str) -> float | None:
    if key not in kvp or kvp[key] == "":
        return None
    try:
        value = float(kvp[key])
    except ValueError:
        raise OWSException("InvalidParameterValue", key,
                           f"{key} must be a number, not {kvp[key]!r}") from None
    if not math.isfinite(value):
        raise OWSException("InvalidParameterValue", key, f"{key} must be a finite number, not {kvp[key]!r}")
    return value


def _int(kvp: dict, key: str) -> int | None:
    v = _float(kvp, key)
    if v is None:
        return None
    if v != int(v):
        raise OWSException("InvalidParameterValue", key, f"{key} must be a whole number")
    return int(v)


def get_view(request: Request, kvp: dict) -> Response:
    datasets = [d.strip() for d in kvp.get("DATASETS", "").split(",") if d.strip()]
    if not datasets:
        raise OWSException("MissingParameterValue", "DATASETS", "DATASETS is required: a landscape id or "
                           "region code, optionally with :scenario (DE14:CAP209)")
    if len(datasets) > 1:
        raise OWSException("InvalidParameterValue", "DATASETS",
                           f"DATASETS {','.join(datasets)}: one dataset per "
                           "view (a landscape, optionally :scenario); this service does not combine them")
    ident, _, scenario = datasets[0].partition(":")
    scenario = scenario or "baseline"
    fmt = kvp.get("OUTPUTFORMAT", "image/jpeg").lower()
    if not (fmt.startswith("image/") and fmt.removeprefix("image/") in IMAGE_SUFFIXES):
        raise OWSException("InvalidParameterValue", "OUTPUTFORMAT",
                           f"OUTPUTFORMAT {fmt!r}: use image/jpeg or image/png")
    style = (kvp.get("STYLES") or "realistic").split(",")[0].strip().lower() or "realistic"
    given = {"style": _STYLE_ALIASES.get(style, style), "format": IMAGE_SUFFIXES[fmt.removeprefix("image/")]}
    _deegree_keys(kvp, ident, fmt)
    for key in ("YAW", "PITCH", "DISTANCE", "AOV", "ROLL"):
        given[VIEW_KVP[key]] = _float(kvp, key)
    for key in ("WIDTH", "HEIGHT"):
        given[VIEW_KVP[key]] = _int(kvp, key)
    q = _float(kvp, "QUALITY")
    if q is not None:
        if not 0 < q <= 100:
            raise OWSException("InvalidParameterValue", "QUALITY", "QUALITY must be in (0, 1] (or 1..100)")
        given["quality"] = max(1, round(q * 100)) if q <= 1 else int(round(q))
    if kvp.get("BACKGROUNDCOLOR"):
        given["background"] = _colour(kvp["BACKGROUNDCOLOR"])
    if kvp.get("DATETIME"):
        given["datetime"] = kvp["DATETIME"]
    if kvp.get("POI"):
        given["poi"] = _poi(request, ident, kvp)
    if kvp.get("ANTIALIAS"):
        given["antialias"] = kvp["ANTIALIAS"]
    params = view_params(given, request.app.state.settings.max_size)
    key = store_of(request).view_key(ident, scenario, params)
    early = not_modified(request, key)
    if early:
        return early
    data, key, hit = store_of(request).view(ident, scenario, params)
    return cached(data, key, hit, VIEW_FORMATS[params.format])


#: STYLES values other than a style's id: deegree3's client always sends "default".
_STYLE_ALIASES = {"default": "realistic"}


def _deegree_keys(kvp: dict, ident: str, fmt: str) -> None:
    """deegree3's GetView keys that decide nothing here once checked; a value this service
    cannot honour is refused, naming the key."""
    def bad(key: str, rule: str):
        raise OWSException("InvalidParameterValue", key, f"{key} {kvp[key]!r}: {rule}")

    if kvp.get("VERSION") and kvp["VERSION"].strip() not in ("1.0.0", "0.4.0"):
        bad("VERSION", "this service speaks WPVS 1.0.0")
    if kvp.get("BOUNDINGBOX"):
        try:
            box = [float(v) for v in kvp["BOUNDINGBOX"].split(",")]
        except ValueError:
            box = []
        if len(box) != 4 or not all(math.isfinite(v) for v in box):
            bad("BOUNDINGBOX", "must be xmin,ymin,xmax,ymax: four finite numbers")
        if not (box[0] < box[2] and box[1] < box[3]):
            bad("BOUNDINGBOX", "must have xmin < xmax and ymin < ymax")
    if kvp.get("ELEVATIONMODEL") and kvp["ELEVATIONMODEL"].strip() != ident:
        bad("ELEVATIONMODEL", f"a dataset of {ident} is drawn on {ident}'s own terrain; leave it out or "
                              f"use ELEVATIONMODEL={ident}")
    for key in ("FARCLIPPINGPLANE", "SCALE"):
        value = _float(kvp, key)
        if value is not None and value <= 0:
            bad(key, "must be > 0")
    if _float(kvp, "SCALE") not in (None, 1.0):
        bad("SCALE", "this service draws heights at scale 1 only")
    if kvp.get("BACKGROUND"):
        bad("BACKGROUND", "this service has no sky images; BACKGROUNDCOLOR sets the sky's colour")
    transparent = kvp.get("TRANSPARENT", "false").strip().lower()
    if transparent not in ("true", "false", ""):
        bad("TRANSPARENT", "must be true or false")
    if transparent == "true":
        bad("TRANSPARENT", f"views have a sky; {fmt} has no transparency here")
    if kvp.get("EXCEPTIONFORMAT") and kvp["EXCEPTIONFORMAT"].strip().upper() not in _EXCEPTION_FORMATS:
        bad("EXCEPTIONFORMAT", f"use one of {', '.join(sorted(_EXCEPTION_FORMATS))} (reports are XML)")


_EXCEPTION_FORMATS = {"XML", "INIMAGE", "BLANK", "APPLICATION/VND.OGC.SE_XML"}


def _colour(text: str) -> str:
    """0xRRGGBB (deegree3, java.awt.Color.decode), #RRGGBB or RRGGBB, as ViewParams reads it."""
    try:
        parse_hex_colour(text)
    except ValueError:
        raise OWSException("InvalidParameterValue", "BACKGROUNDCOLOR",
                           f"BACKGROUNDCOLOR {text!r}: use 0xRRGGBB") from None
    return text


def _poi(request: Request, ident: str, kvp: dict) -> dict:
    try:
        xyz = poi_values(kvp["POI"])
    except ValueError:
        raise OWSException("InvalidParameterValue", "POI",
                           "POI must be x,y,z (for example 2570,2570,420)") from None
    crs = kvp.get("CRS", "local").upper()
    if crs in ("EPSG:3035", "URN:OGC:DEF:CRS:EPSG::3035"):
        xll, yll = _origin(request, ident)
        xyz[0] -= xll
        xyz[1] -= yll
    elif crs != "LOCAL":
        raise OWSException("InvalidCRS", "CRS", f"CRS {kvp['CRS']!r}: use EPSG:3035, or leave it out for "
                           "landscape-local metres")
    return dict(zip("xyz", xyz))


def _origin(request: Request, ident: str) -> tuple[float, float]:
    spec = store_of(request).spec(ident)
    loc = (spec.location.lat, spec.location.lon) if spec.location else DEFAULT_LOCATION
    side = 2 ** spec.n + 1
    return lower_left(*loc, (side, side), 20.0)


def capabilities(request: Request) -> Response:
    base = public_base(request.app.state.settings.public_url, request.headers.get, request.url.scheme,
                       request.headers.get("host"))
    root = ET.Element(f"{{{WPVS}}}Capabilities", {"service": "WPVS", "version": "1.0.0"})
    ident = ET.SubElement(root, f"{{{OWS}}}ServiceIdentification")
    ET.SubElement(ident, f"{{{OWS}}}Title").text = "SIAT landscape views"
    ET.SubElement(ident, f"{{{OWS}}}Abstract").text = (
        "Perspective views of synthetic 5 x 5 km landscapes (SENSOR 3D Landscape Generator), baseline and "
        "policy cases, realistic and schematic.")
    ET.SubElement(ident, f"{{{OWS}}}ServiceType").text = "WPVS"
    ET.SubElement(ident, f"{{{OWS}}}ServiceTypeVersion").text = "1.0.0"
    ops = ET.SubElement(root, f"{{{OWS}}}OperationsMetadata")
    for op in ("GetCapabilities", "GetView"):
        o = ET.SubElement(ops, f"{{{OWS}}}Operation", {"name": op})
        http = ET.SubElement(ET.SubElement(o, f"{{{OWS}}}DCP"), f"{{{OWS}}}HTTP")
        ET.SubElement(http, f"{{{OWS}}}Get", {f"{{{XLINK}}}href": f"{base}/wpvs?"})
    contents = ET.SubElement(root, f"{{{WPVS}}}Dataset", {"queryable": "false"})
    ET.SubElement(contents, f"{{{WPVS}}}Title").text = "Landscapes"
    for fmt in ("image/jpeg", "image/png"):
        ET.SubElement(contents, f"{{{WPVS}}}OutputFormat").text = fmt
    for landscape, spec in store_of(request).known():
        xll, yll = _origin(request, landscape)
        side = (2 ** spec.n + 1) * 20.0
        title = f"{spec.region} {spec.name}".strip()
        for scenario in spec.scenarios:
            ds = ET.SubElement(contents, f"{{{WPVS}}}Dataset", {"queryable": "true"})
            ET.SubElement(ds, f"{{{WPVS}}}Name").text = f"{landscape}:{scenario}"
            ET.SubElement(ds, f"{{{WPVS}}}Title").text = f"{title}, {scenario}"
            ET.SubElement(ds, f"{{{OWS}}}Identifier").text = f"{landscape}:{scenario}"
            _bbox(ds, xll, yll, side)
            for style in STYLES:
                st = ET.SubElement(ds, f"{{{WPVS}}}Style")
                ET.SubElement(st, f"{{{OWS}}}Identifier").text = style["id"]
                ET.SubElement(st, f"{{{OWS}}}Title").text = style["title"]
        dem = ET.SubElement(contents, f"{{{WPVS}}}ElevationModel", {"queryable": "true"})
        ET.SubElement(dem, f"{{{WPVS}}}Name").text = landscape
        ET.SubElement(dem, f"{{{WPVS}}}Title").text = f"{title}, terrain"
        _bbox(dem, xll, yll, side)
    return Response(ET.tostring(root, xml_declaration=True, encoding="utf-8"), media_type="application/xml")


def _bbox(parent, xll: float, yll: float, side: float) -> None:
    bbox = ET.SubElement(parent, f"{{{OWS}}}BoundingBox", {"crs": "EPSG:3035"})
    ET.SubElement(bbox, f"{{{OWS}}}LowerCorner").text = f"{xll:.0f} {yll:.0f}"
    ET.SubElement(bbox, f"{{{OWS}}}UpperCorner").text = f"{xll + side:.0f} {yll + side:.0f}"
