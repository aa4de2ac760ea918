"""OGC WMS 1.3.0 (and 1.1.1, which OWSLib and GDAL ask for by default) at /wms: the land-use,
policy, changes and hill-shaded DEM layers as maps in any CRS GDAL knows (EPSG:3035 natively;
EPSG:4326, EPSG:3857 ... by reprojection), for QGIS, OWSLib, GDAL's WMS driver, OpenLayers.

Layers are named ``<landscape>.<layer>`` (``DE14.CAP209``, ``DE14.CAP209-changes``,
``DE14.dem``; engine.geo draws them); GetCapabilities lists the presets and every landscape this
process has been given. GetMap: LAYERS, STYLES (empty or ``default``), CRS (SRS in 1.1.1),
BBOX, WIDTH, HEIGHT, FORMAT (image/png, image/jpeg), TRANSPARENT, BGCOLOR. WMS 1.3.0 takes
BBOX and reports bounding boxes in the CRS's own axis order (EPSG:4326: lat, lon; EPSG:3035:
northing, easting); 1.1.1 and CRS:84 are always x, y. GetFeatureInfo (I, J; X, Y in 1.1.1):
the cell's elevation, land use in each scenario and change (text/plain, application/json,
text/html). GetLegendGraphic: LAYER, FORMAT=image/png. Errors: a ServiceExceptionReport with
the code and the key at fault (HTTP 400, 404 for a landscape that does not exist).
"""

from __future__ import annotations

import json
import logging
from html import escape

from fastapi import APIRouter, Request, Response
from lxml import etree as ET

from engine import geo, legend
from engine.errors import EngineError

from . import ogc
from .common import base_of, store_of

router = APIRouter(tags=["ogc"])
log = logging.getLogger("siat")

WMS = "http://www.opengis.net/wms"
OGC = "http://www.opengis.net/ogc"
SLD = "http://www.opengis.net/sld"
XLINK = "http://www.w3.org/1999/xlink"
VERSIONS = ("1.3.0", "1.1.1")
MAP_FORMATS = {"image/png": "png", "image/jpeg": "jpeg"}
INFO_FORMATS = ("text/plain", "application/json", "text/html")


@router.get(
    "/wms",
    summary="OGC WMS 1.3.0 / 1.1.1: GetCapabilities, GetMap, GetFeatureInfo, GetLegendGraphic",
    response_class=Response,
)
def wms(request: Request) -> Response:
    kvp = ogc.kvp_of(request)
    version = kvp.get("VERSION") or kvp.get("WMTVER") or "1.3.0"
    version = version if version in VERSIONS else "1.3.0"
    try:
        service = kvp.get("SERVICE", "WMS")  # optional in GetMap (1.3.0 7.3.2), defaulted for every request
        if service.upper() != "WMS":
            raise ogc.OGCError("InvalidParameterValue", "SERVICE", f"SERVICE must be WMS, not {service!r}")
        req = ogc.required(
            kvp, "REQUEST", "GetCapabilities, GetMap, GetFeatureInfo or GetLegendGraphic"
        ).lower()
        if req in ("getcapabilities", "capabilities"):
            return capabilities(request, _negotiate(kvp))
        if kvp.get("VERSION") and kvp["VERSION"] not in VERSIONS:
            raise ogc.OGCError(
                "InvalidParameterValue",
                "VERSION",
                f"VERSION {kvp['VERSION']!r}: this service speaks WMS {' and '.join(VERSIONS)}",
            )
        if req in ("getmap", "map"):
            return get_map(request, kvp, version)
        if req in ("getfeatureinfo", "feature_info"):
            return feature_info(request, kvp, version)
        if req == "getlegendgraphic":
            return legend_graphic(request, kvp)
        raise ogc.OGCError(
            "OperationNotSupported",
            "REQUEST",
            f"REQUEST {kvp['REQUEST']!r}: use GetCapabilities, GetMap, GetFeatureInfo or GetLegendGraphic",
        )
    except ogc.OGCError as e:
        return exception_report(e, version)
    except EngineError as e:
        return exception_report(ogc.engine_error(e, lambda f: _LOCATOR.get(f, f.upper())), version)
    except Exception as e:  # a bug: still the report the client expects
        log.error("unexpected error", exc_info=e)
        return exception_report(ogc.OGCError("NoApplicableCode", "", "internal error", 500), version)


_LOCATOR = {
    "bbox": "BBOX",
    "width": "WIDTH",
    "height": "HEIGHT",
    "crs": "CRS",
    "layer": "LAYERS",
    "landscape": "LAYERS",
}


def _negotiate(kvp: dict) -> str:
    """GetCapabilities' version: the one asked for if spoken, else the highest (WMS 1.3.0 6.2.4)."""
    asked = kvp.get("VERSION") or kvp.get("WMTVER") or ""
    return asked if asked in VERSIONS else "1.3.0" if not asked or asked > "1.3.0" else "1.1.1"


def exception_report(e: ogc.OGCError, version: str) -> Response:
    new = version == "1.3.0"
    code = "InvalidSRS" if e.code == "InvalidCRS" and not new else e.code
    root = ET.Element(
        f"{{{OGC}}}ServiceExceptionReport" if new else "ServiceExceptionReport",
        {"version": version},
        nsmap={None: OGC} if new else None,
    )
    attrs = {"code": code} | ({"locator": e.locator} if e.locator else {})
    ET.SubElement(root, f"{{{OGC}}}ServiceException" if new else "ServiceException", attrs).text = e.text
    body = ET.tostring(root, xml_declaration=True, encoding="utf-8")
    return Response(
        body,
        status_code=e.status,
        headers=e.headers,
        media_type="text/xml" if new else "application/vnd.ogc.se_xml",
    )


# --- GetCapabilities ------------------------------------------------------------------------


def capabilities(request: Request, version: str) -> Response:
    new = version == "1.3.0"
    ns = f"{{{WMS}}}" if new else ""
    E = lambda parent, tag, attrs=None, text=None: _el(parent, ns + tag, attrs, text)
    href = f"{base_of(request)}/wms?"
    root = ET.Element(
        ns + ("WMS_Capabilities" if new else "WMT_MS_Capabilities"),
        {"version": version},
        nsmap={None: WMS, "xlink": XLINK, "sld": SLD} if new else {"xlink": XLINK},
    )
    service = E(root, "Service")
    E(service, "Name", text="WMS" if new else "OGC:WMS")
    E(service, "Title", text="SIAT landscapes: land-use, policy and change maps")
    E(
        service,
        "Abstract",
        text="Synthetic 5 x 5 km landscapes of the SENSOR 3D Landscape Generator: the "
        "land use of the baseline and each policy case in the report's colours, the net "
        "change (BrBG) and the hill-shaded terrain.",
    )
    E(service, "OnlineResource", {f"{{{XLINK}}}type": "simple", f"{{{XLINK}}}href": href})
    if new:
        E(service, "MaxWidth", text=str(geo.MAX_PX))
        E(service, "MaxHeight", text=str(geo.MAX_PX))
    capability = E(root, "Capability")
    req = E(capability, "Request")
    operations = (
        ("GetCapabilities", ["text/xml"] if new else ["application/vnd.ogc.wms_xml"]),
        ("GetMap", list(MAP_FORMATS)),
        ("GetFeatureInfo", list(INFO_FORMATS)),
        ("GetLegendGraphic", ["image/png"]),
    )
    for name, formats in operations:
        tag = f"{{{SLD}}}{name}" if new and name == "GetLegendGraphic" else ns + name
        op = _el(req, tag)
        for f in formats:
            E(op, "Format", text=f)
        get = E(E(E(op, "DCPType"), "HTTP"), "Get")
        E(get, "OnlineResource", {f"{{{XLINK}}}type": "simple", f"{{{XLINK}}}href": href})
    E(E(capability, "Exception"), "Format", text="XML" if new else "application/vnd.ogc.se_xml")
    top = E(capability, "Layer")
    E(top, "Title", text="SIAT landscapes")
    for code in geo.CRS_CODES:
        E(top, "CRS" if new else "SRS", text=code)
    landscapes = [(ident, spec, ogc.spec_bounds(spec)) for ident, spec in ogc.known(request)]
    if landscapes:
        _bounds(E, top, new, _union([b for _, _, b in landscapes]))
    for ident, spec, bounds in landscapes:
        group = E(top, "Layer")
        title = f"{spec.region} {spec.name}".strip()
        E(group, "Title", text=title)
        _bounds(E, group, new, bounds)
        names = ["dem", *spec.scenarios, *[f"{p}-changes" for p in list(spec.scenarios)[1:]]]
        for name in names:
            layer = E(group, "Layer", {"queryable": "1", "opaque": "1"})
            E(layer, "Name", text=ogc.layer_name(ident, name))
            E(layer, "Title", text=f"{title}: {_title(name)}")
            _bounds(E, layer, new, bounds)
            style = E(layer, "Style")
            E(style, "Name", text="default")
            E(style, "Title", text=_title(name))
            url = E(style, "LegendURL", {"width": str(legend.WIDTH), "height": "240"})
            E(url, "Format", text="image/png")
            E(
                url,
                "OnlineResource",
                {
                    f"{{{XLINK}}}type": "simple",
                    f"{{{XLINK}}}href": f"{href}SERVICE=WMS&VERSION={version}&REQUEST=GetLegendGraphic"
                    f"&FORMAT=image/png&LAYER={ogc.layer_name(ident, name)}",
                },
            )
    body = ET.tostring(root, xml_declaration=True, encoding="utf-8")
    return Response(body, media_type="text/xml" if new else "application/vnd.ogc.wms_xml")


def _el(parent, tag, attrs=None, text=None):
    e = ET.SubElement(parent, tag, attrs or {})
    if text is not None:
        e.text = text
    return e


def _title(name: str) -> str:
    if name == "dem":
        return "terrain (hill-shaded elevation)"
    if name.endswith("-changes"):
        return f"{name.removesuffix('-changes')}: net change against the baseline"
    return f"{name}: land use"


def _union(boxes):
    return (
        min(b[0] for b in boxes),
        min(b[1] for b in boxes),
        max(b[2] for b in boxes),
        max(b[3] for b in boxes),
    )


def _bounds(E, layer, new: bool, bounds3035) -> None:
    """EX_GeographicBoundingBox (LatLonBoundingBox in 1.1.1) and a BoundingBox per CRS, in
    each CRS's axis order where 1.3.0 says so."""
    from rasterio.warp import transform_bounds

    w, s, e, n = transform_bounds(geo.native_crs(), geo.crs_of("CRS:84"), *bounds3035, densify_pts=21)
    if new:
        geo_box = E(layer, "EX_GeographicBoundingBox")
        for tag, v in (
            ("westBoundLongitude", w),
            ("eastBoundLongitude", e),
            ("southBoundLatitude", s),
            ("northBoundLatitude", n),
        ):
            E(geo_box, tag, text=f"{v:.6f}")
    else:
        E(
            layer,
            "LatLonBoundingBox",
            {"minx": f"{w:.6f}", "miny": f"{s:.6f}", "maxx": f"{e:.6f}", "maxy": f"{n:.6f}"},
        )
    for code in geo.CRS_CODES:
        x0, y0, x1, y1 = transform_bounds(geo.native_crs(), geo.crs_of(code), *bounds3035, densify_pts=21)
        if new and geo.northing_first(code):
            x0, y0, x1, y1 = y0, x0, y1, x1
        digits = 6 if geo.crs_of(code).is_geographic else 2
        E(
            layer,
            "BoundingBox",
            {
                "CRS" if new else "SRS": code,
                "minx": f"{x0:.{digits}f}",
                "miny": f"{y0:.{digits}f}",
                "maxx": f"{x1:.{digits}f}",
                "maxy": f"{y1:.{digits}f}",
            },
        )


# --- GetMap ---------------------------------------------------------------------------------


def _layers(request: Request, kvp: dict, key: str) -> list[tuple[str, str]]:
    """(landscape id, layer) of each name in ``key``, each one that exists."""
    names = [n for n in ogc.required(kvp, key).split(",") if n.strip()]
    if not names:
        raise ogc.OGCError("MissingParameterValue", key, f"{key} is required")
    out = []
    for name in names:
        ident, layer = ogc.parse_name(name, key)
        try:
            spec = store_of(request).spec(ident)
        except EngineError:
            spec = None
        offered = (
            ["dem", *spec.scenarios, *[f"{p}-changes" for p in list(spec.scenarios)[1:]]] if spec else []
        )
        if layer not in offered:
            raise ogc.OGCError(
                "LayerNotDefined", key, f"{key}: no layer {name.strip()!r}; GetCapabilities lists them"
            )
        out.append((ident, layer))
    return out


def _target(kvp: dict, version: str) -> geo.Box:
    """The Box of a GetMap (or GetFeatureInfo): CRS (SRS), BBOX in its axis order, WIDTH, HEIGHT."""
    key = "CRS" if version == "1.3.0" else "SRS"
    if key not in kvp and ("SRS" if key == "CRS" else "CRS") in kvp:  # a client mixing the versions' keys
        key = "SRS" if key == "CRS" else "CRS"
    code = ogc.crs_code(kvp, key)
    values = ogc.numbers(kvp, "BBOX", 4)
    if version == "1.3.0" and geo.northing_first(code):
        values = [values[1], values[0], values[3], values[2]]
    if not (values[0] < values[2] and values[1] < values[3]):
        raise ogc.OGCError("InvalidParameterValue", "BBOX", "BBOX must have minx < maxx and miny < maxy")
    return geo.box(code, values, ogc.whole(kvp, "WIDTH"), ogc.whole(kvp, "HEIGHT"))


def _styles(kvp: dict, count: int) -> None:
    styles = kvp.get("STYLES", "")
    given = [s.strip() for s in styles.split(",")] if styles.strip() else []
    if given and len(given) != count:
        raise ogc.OGCError(
            "StyleNotDefined",
            "STYLES",
            f"STYLES: {len(given)} styles for {count} layers; give one per layer, or none",
        )
    bad = [s for s in given if s not in ("", "default")]
    if bad:
        raise ogc.OGCError(
            "StyleNotDefined", "STYLES", f"STYLES {bad[0]!r}: each layer has the style 'default'"
        )


def get_map(request: Request, kvp: dict, version: str) -> Response:
    layers = _layers(request, kvp, "LAYERS")
    _styles(kvp, len(layers))
    fmt = ogc.required(kvp, "FORMAT").lower().split(";")[0].strip()
    if fmt not in MAP_FORMATS:
        raise ogc.OGCError(
            "InvalidFormat", "FORMAT", f"FORMAT {kvp['FORMAT']!r}: use {' or '.join(MAP_FORMATS)}"
        )
    target = _target(kvp, version)
    transparent = kvp.get("TRANSPARENT", "FALSE").strip().upper()
    if transparent not in ("TRUE", "FALSE"):
        raise ogc.OGCError("InvalidParameterValue", "TRANSPARENT", "TRANSPARENT must be TRUE or FALSE")
    background = _bgcolor(kvp)
    parts = (
        "map",
        *[(ogc.spec_key_of(request, i), n) for i, n in layers],
        target.crs,
        target.x0,
        target.y0,
        target.x1,
        target.y1,
        target.width,
        target.height,
        fmt,
        transparent,
        background,
    )

    def make() -> bytes:
        drawn = [(ogc.landscape_for(request, ident, "LAYERS"), name) for ident, name in layers]
        return geo.map_image(
            drawn, target, MAP_FORMATS[fmt], transparent == "TRUE" and fmt == "image/png", background
        )

    return ogc.cached_answer(request, parts, make, fmt)


def _bgcolor(kvp: dict) -> tuple[int, int, int]:
    text = kvp.get("BGCOLOR", "0xFFFFFF").strip()
    hexes = text[2:] if text.lower().startswith("0x") else text.lstrip("#")
    if len(hexes) != 6 or any(c not in "0123456789abcdefABCDEF" for c in hexes):
        raise ogc.OGCError("InvalidParameterValue", "BGCOLOR", f"BGCOLOR {text!r}: use 0xRRGGBB")
    return tuple(int(hexes[i : i + 2], 16) for i in (0, 2, 4))


# --- GetFeatureInfo -------------------------------------------------------------------------


def feature_info(request: Request, kvp: dict, version: str) -> Response:
    _layers(request, kvp, "LAYERS")
    queried = _layers(request, kvp, "QUERY_LAYERS")
    target = _target(kvp, version)
    ikey, jkey = ("I", "J") if version == "1.3.0" else ("X", "Y")
    if ikey not in kvp and {"I": "X", "J": "Y", "X": "I", "Y": "J"}[ikey] in kvp:
        ikey, jkey = {"I": "X", "X": "I"}[ikey], {"J": "Y", "Y": "J"}[jkey]
    i, j = ogc.whole(kvp, ikey, 0, target.width - 1), ogc.whole(kvp, jkey, 0, target.height - 1)
    info_format = kvp.get("INFO_FORMAT", "text/plain").lower().strip()
    if info_format not in INFO_FORMATS:
        raise ogc.OGCError(
            "InvalidFormat",
            "INFO_FORMAT",
            f"INFO_FORMAT {kvp['INFO_FORMAT']!r}: use one of {', '.join(INFO_FORMATS)}",
        )
    x = target.x0 + (i + 0.5) * (target.x1 - target.x0) / target.width
    y = target.y1 - (j + 0.5) * (target.y1 - target.y0) / target.height
    features = []
    for ident, name in queried:
        ls = ogc.landscape_for(request, ident, "QUERY_LAYERS")
        info = geo.feature_info(ls, target.crs, x, y)
        if info is not None:
            features.append(
                {
                    "layer": ogc.layer_name(ident, name),
                    "landscape": ident,
                    "value": _value(info, name),
                    **info,
                }
            )
    doc = {"type": "FeatureInfo", "crs": target.crs, "x": x, "y": y, "features": features}
    if info_format == "application/json":
        return Response(json.dumps(doc, ensure_ascii=False), media_type="application/json")
    if info_format == "text/html":
        rows = "".join(
            f"<tr><td>{escape(f['layer'])}</td><td>{escape(str(f['value']))}</td>"
            f"<td>{f['elevation_m']}</td></tr>"
            for f in features
        )
        return Response(
            f"<html><body><table><tr><th>layer</th><th>value</th><th>elevation (m)</th></tr>{rows}"
            "</table></body></html>",
            media_type="text/html",
        )
    lines = [
        f"{f['layer']}: {f['value']} (elevation {f['elevation_m']} m, cell row {f['row']} col {f['col']})"
        for f in features
    ] or ["no landscape at this point"]
    return Response("\n".join(lines) + "\n", media_type="text/plain")


def _value(info: dict, name: str) -> str:
    if name == "dem":
        return f"{info['elevation_m']} m"
    if name.endswith("-changes"):
        c = info["changes"][name.removesuffix("-changes")]
        return f"{c['from']} -> {c['to']}" if c["changed"] else "unchanged"
    return info["land_use"][name]["label"]


# --- GetLegendGraphic -----------------------------------------------------------------------


def legend_graphic(request: Request, kvp: dict) -> Response:
    (ident, name), *more = _layers(request, kvp, "LAYER")
    if more:
        raise ogc.OGCError("InvalidParameterValue", "LAYER", "LAYER: one layer per legend")
    fmt = kvp.get("FORMAT", "image/png").lower().strip()
    if fmt != "image/png":
        raise ogc.OGCError("InvalidFormat", "FORMAT", f"FORMAT {kvp['FORMAT']!r}: legends are image/png")
    if kvp.get("STYLE", "").strip() not in ("", "default"):
        raise ogc.OGCError(
            "StyleNotDefined", "STYLE", f"STYLE {kvp['STYLE']!r}: each layer has the style 'default'"
        )

    def make() -> bytes:
        scheme, rows, title, units = geo.legend_of(ogc.landscape_for(request, ident, "LAYER"), name)
        return legend.png(scheme, rows, title, units)

    return ogc.cached_answer(request, ("legend", ogc.spec_key_of(request, ident), name), make, "image/png")
