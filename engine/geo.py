"""A landscape's layers as georeferenced rasters, warped by rasterio (GDAL) onto any CRS, box and
size: what the WMS face draws and the WCS face serves (report: "raster maps accessible through
a standard interface"). No projection maths here: GDAL does it all.

Layers by name, as the grids are named (engine.export): ``dem`` (hill-shaded elevation as a
picture, metres as a coverage), ``<scenario>`` (land use, the report's colours, hill-shaded),
``<policy>-changes`` (a picture: BrBG net change of the most changed land use, engine.maps; a
coverage: the from * 10 + to codes), ``<scenario>-sub`` (coverage only).
"""

from __future__ import annotations

import io
import math
import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from PIL import Image

from .colours import Scheme
from .errors import InputError, NotFoundError
from .export import header, layer, layer_names
from .grids import PRJ_WKT, stored_values
from .landuse import BY_CODE, LAND_USES
from .maps import CHANGE_SCHEME, change_grid, change_rgb
from .preview import _hillshade, scenario_map

MAX_PX = 4096
#: CRS codes the faces offer (any GDAL knows would do; these are the ones clients ask for).
CRS_CODES = ("EPSG:3035", "EPSG:4326", "EPSG:4258", "EPSG:3857", "CRS:84")
#: Hypsometric tint of the DEM picture, lowest first (green lowland to pale summits).
ELEVATION = Scheme(
    "elevation",
    "Elevation",
    "the DEM's picture",
    ("#4f8a46", "#9cbf6a", "#e3d99a", "#c9a46e", "#9a7653", "#efeae4"),
)


@dataclass(frozen=True)
class Box:
    """What a request shows: x0, y0, x1, y1 in ``crs`` (its x, then its y: easting or
    longitude first, whatever order the CRS defines), at width x height px."""

    crs: str
    x0: float
    y0: float
    x1: float
    y1: float
    width: int
    height: int


def crs_name(code: str) -> str:
    """The short name of a CRS code: ``EPSG:4326`` for EPSG:4326, its OGC URN and URI;
    ``CRS:84`` for CRS:84, OGC:CRS84 and its URI; anything else as given."""
    text = code.strip()
    uri = re.fullmatch(
        r"(?:https?://www\.opengis\.net/def/crs/|urn:ogc:def:crs:)(\w+)[/:][^/:]*[/:]+(\w+)", text, re.I
    )
    if uri:
        text = f"{uri.group(1)}:{uri.group(2)}"
    if text.upper() in ("CRS:84", "OGC:CRS84"):
        return "CRS:84"
    return text.upper() if text.upper().startswith("EPSG:") else text


def crs_of(code: str):
    """A rasterio CRS from a CRS code (EPSG:n, CRS:84, an OGC URN or URI); InputError else."""
    from rasterio.crs import CRS
    from rasterio.errors import CRSError

    name = crs_name(code)
    try:
        return CRS.from_user_input("OGC:CRS84" if name == "CRS:84" else name)
    except CRSError:
        raise InputError(("crs", f"{code!r} is not a coordinate reference system GDAL knows")) from None


@lru_cache(maxsize=64)
def northing_first(code: str) -> bool:
    """Whether the CRS's own axis order puts north (latitude, northing) first, as EPSG:4326 and
    EPSG:3035 do: WMS 1.3.0 and WCS 2.0 then give boxes and points in that order."""
    axes = re.findall(r'AXIS\["[^"]*",(\w+)', crs_of(code).to_wkt(version="WKT2_2019"))
    return bool(axes) and axes[0].upper() in ("NORTH", "SOUTH")


def native_crs():
    from rasterio.crs import CRS

    return CRS.from_wkt(PRJ_WKT)


def transform_of(ls):
    from rasterio.transform import from_origin

    rows, _ = ls.shape
    return from_origin(ls.xll, ls.yll + rows * ls.cellsize, ls.cellsize, ls.cellsize)


def bounds_of(ls) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) of the landscape in EPSG:3035 metres."""
    rows, cols = ls.shape
    return ls.xll, ls.yll, ls.xll + cols * ls.cellsize, ls.yll + rows * ls.cellsize


def bounds_in(ls, code: str) -> tuple[float, float, float, float]:
    """The landscape's bounds in another CRS (x, then y)."""
    return bounds_in_crs(bounds_of(ls), code)


def bounds_in_crs(bounds: tuple[float, float, float, float], code: str) -> tuple[float, float, float, float]:
    """EPSG:3035 bounds in another CRS (x, then y; densified edges, as GDAL does)."""
    from rasterio.warp import transform_bounds

    return tuple(transform_bounds(native_crs(), crs_of(code), *bounds, densify_pts=21))


def box(code: str, values: list[float], width: int, height: int, field: str = "bbox") -> Box:
    """A Box, checked: four finite numbers, x0 < x1, y0 < y1, a size of 1..MAX_PX px."""
    problems = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        problems.append((field, "must be four finite numbers: minx,miny,maxx,maxy"))
    elif not (values[0] < values[2] and values[1] < values[3]):
        problems.append((field, "must have minx < maxx and miny < maxy"))
    for name, v in (("width", width), ("height", height)):
        if not 1 <= v <= MAX_PX:
            problems.append((name, f"must be 1..{MAX_PX} px"))
    if problems:
        raise InputError(problems)
    crs_of(code)
    return Box(crs_name(code), *values, width, height)


def _warp(bands: np.ndarray, ls, target: Box, resampling: str, nodata: float) -> np.ndarray:
    """``bands`` (n, rows, cols) of ``ls`` warped onto ``target``: (n, height, width), ``nodata``
    off the landscape."""
    from rasterio.enums import Resampling
    from rasterio.transform import from_bounds
    from rasterio.warp import reproject

    out = np.full((bands.shape[0], target.height, target.width), nodata, dtype=bands.dtype)
    dst = from_bounds(target.x0, target.y0, target.x1, target.y1, target.width, target.height)
    reproject(
        bands,
        out,
        src_transform=transform_of(ls),
        src_crs=native_crs(),
        src_nodata=nodata,
        dst_transform=dst,
        dst_crs=crs_of(target.crs),
        dst_nodata=nodata,
        resampling=getattr(Resampling, resampling),
    )
    return out


# --- pictures (WMS) -------------------------------------------------------------------------


def picture_layers(ls) -> list[str]:
    """The layers a map shows: dem, each scenario, each policy's changes."""
    return [
        "dem",
        *ls.scenarios,
        *[f"{p}-changes" for p, sc in ls.scenarios.items() if sc.changes is not None],
    ]


def picture(ls, name: str) -> np.ndarray:
    """(rows, cols, 3) uint8 of a layer in its map colours."""
    if name == "dem":
        return dem_rgb(ls)
    if name in ls.scenarios:
        return scenario_map(ls, name, highlight=False)
    if name.endswith("-changes") and name.removesuffix("-changes") in picture_layers(ls)[1:]:
        return change_rgb(ls, name.removesuffix("-changes"))
    raise NotFoundError(f"layer {name!r}: layers are {', '.join(picture_layers(ls))}", "layer")


def dem_rgb(ls) -> np.ndarray:
    """The DEM hypsometrically tinted between its lowest and highest cell, hill-shaded."""
    dem = ls.dem.astype(np.float64)
    lo, hi = float(np.nanmin(dem)), float(np.nanmax(dem))
    t = (dem - lo) / (hi - lo) if hi > lo else np.zeros_like(dem)
    stops = np.array([ELEVATION.rgb(i) for i in range(ELEVATION.k)], np.float64)
    pos = np.clip(t, 0, 1) * (ELEVATION.k - 1)
    i = np.minimum(pos.astype(int), ELEVATION.k - 2)
    f = (pos - i)[..., None]
    rgb = stops[i] * (1 - f) + stops[i + 1] * f
    rgb *= (0.35 + 0.65 * _hillshade(ls.dem, ls.cellsize))[..., None]
    return np.clip(rgb, 0, 255).astype(np.uint8)


def map_image(
    layers: list[tuple[object, str]],
    target: Box,
    fmt: str = "png",
    transparent: bool = False,
    background: tuple[int, int, int] = (255, 255, 255),
) -> bytes:
    """(landscape, layer) pairs, first at the bottom, drawn onto ``target`` (nearest cell: codes
    stay crisp) and encoded as PNG (transparent off the landscapes when asked) or JPEG."""
    canvas = np.zeros((target.height, target.width, 4), np.uint8)
    canvas[..., :3] = background
    canvas[..., 3] = 0 if transparent else 255
    for ls, name in layers:
        rgb = picture(ls, name)
        rgba = np.concatenate([rgb, np.full((*rgb.shape[:2], 1), 255, np.uint8)], axis=2)
        warped = np.moveaxis(_warp(np.moveaxis(rgba, 2, 0).copy(), ls, target, "nearest", 0), 0, 2)
        inside = warped[..., 3] > 0
        canvas[inside] = warped[inside]
    out = io.BytesIO()
    if fmt == "jpeg":
        Image.fromarray(canvas[..., :3]).save(out, format="JPEG", quality=90)
    else:
        Image.fromarray(canvas if transparent else canvas[..., :3]).save(out, format="PNG", optimize=False)
    return out.getvalue()


def legend_of(ls, name: str):
    """(scheme, rows, title, units) of a layer's legend, for engine.legend.png."""
    from .colours import SCHEMES
    from .legend import Row, rows

    if name == "dem":
        lo, hi = float(np.nanmin(ls.dem)), float(np.nanmax(ls.dem))
        step = (hi - lo) / ELEVATION.k
        return (
            ELEVATION,
            [
                Row(c, f"{lo + i * step:.0f} - {lo + (i + 1) * step:.0f}")
                for i, c in enumerate(ELEVATION.colours)
            ],
            "Elevation",
            "m",
        )
    picture(ls, name)  # NotFoundError naming the layers
    if name.endswith("-changes"):
        land_use, _, result, _ = change_grid(ls, name.removesuffix("-changes"), None, 1)
        edges = [result.classes[0].lower, *[c.upper for c in result.classes]]
        return (
            SCHEMES[CHANGE_SCHEME],
            rows(SCHEMES[CHANGE_SCHEME], edges, [c.index for c in result.classes]),
            f"{BY_CODE_KEY[land_use]}: net change",
            "% of cell",
        )
    scheme = Scheme(
        "land-use",
        "Land use",
        "the report's land-use colours",
        tuple("#{:02x}{:02x}{:02x}".format(*lu.rgb) for lu in LAND_USES),
        tuple(lu.label for lu in LAND_USES),
    )
    return scheme, [Row(c, t) for c, t in zip(scheme.colours, scheme.labels)], f"Land use, {name}", None


BY_CODE_KEY = {lu.key: lu.label for lu in LAND_USES}


def feature_info(ls, code: str, x: float, y: float) -> dict | None:
    """What lies at (x, y) of ``code`` (x then y): the cell, its elevation, land use in each
    scenario and each policy's change; None off the landscape."""
    from rasterio.warp import transform

    xs, ys = transform(crs_of(code), native_crs(), [x], [y])
    ex, ny = xs[0], ys[0]
    rows, cols = ls.shape
    col = math.floor((ex - ls.xll) / ls.cellsize)
    row = rows - 1 - math.floor((ny - ls.yll) / ls.cellsize)
    if not (0 <= row < rows and 0 <= col < cols):
        return None
    out = {
        "row": row,
        "col": col,
        "x_3035": round(ex, 2),
        "y_3035": round(ny, 2),
        "elevation_m": round(float(ls.dem[row, col]), 2),
        "land_use": {},
        "changes": {},
    }
    for name, sc in ls.scenarios.items():
        lu = BY_CODE[int(sc.landuse[row, col])]
        out["land_use"][name] = {"code": lu.code, "key": lu.key, "label": lu.label}
        if sc.changes is not None:
            c = int(sc.changes[row, col])
            out["changes"][name] = (
                {"code": 0, "changed": False}
                if c == 0
                else {"code": c, "changed": True, "from": BY_CODE[c // 10].key, "to": BY_CODE[c % 10].key}
            )
    return out


# --- coverages (WCS) ------------------------------------------------------------------------


def coverage_layers(ls) -> list[str]:
    return layer_names(ls)


def coverage(ls, name: str, target: Box | None, fmt: str) -> bytes:
    """A layer's values on ``target`` (None: its own grid, untouched) as a GeoTIFF ("tif") or
    an ESRI ASCII grid ("asc"): the DEM float32 (bilinear when warped), codes int32 (nearest),
    nodata -9999 off the landscape, as the grids themselves."""
    from rasterio.io import MemoryFile
    from rasterio.transform import from_bounds

    values, decimals = layer(ls, name)
    head = header(ls)
    dtype = "float32" if decimals is not None else "int32"
    data = stored_values(values, head, decimals).astype(dtype)[None]
    if target is None:
        crs, transform = native_crs(), transform_of(ls)
    else:
        data = _warp(data, ls, target, "bilinear" if decimals is not None else "nearest", head.nodata)
        crs = crs_of(target.crs)
        transform = from_bounds(target.x0, target.y0, target.x1, target.y1, target.width, target.height)
    with MemoryFile() as mem:
        with mem.open(
            driver="GTiff",
            height=data.shape[1],
            width=data.shape[2],
            count=1,
            dtype=dtype,
            crs=crs,
            transform=transform,
            nodata=head.nodata,
            compress="deflate",
        ) as ds:
            ds.write(data)
        if fmt == "tif":
            return mem.read()
        from rasterio.shutil import copy

        with mem.open() as ds, MemoryFile(ext=".asc") as out:
            # GDAL's AAIGrid writer: the DEM with the .asc's two decimals; dx/dy where cells are not square
            copy(ds, out.name, driver="AAIGrid", **({"DECIMAL_PRECISION": 2} if decimals is not None else {}))
            return out.read()
