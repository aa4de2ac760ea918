"""ESRI ASCII grids (AAIGrid): the 3DLG's output format, readable by ArcGIS, R and GDAL.

Header ``ncols, nrows, xllcorner, yllcorner, cellsize, NODATA_value``, then rows from north to
south. Land-use grids hold the integer codes of engine.landuse; the DEM holds metres with two
decimals, in the GeoTIFF too (:func:`stored_values`), so both formats give GDAL the same values
and the same nodata (-9999). Each grid gets a ``.prj`` sidecar in ETRS89-LAEA (EPSG:3035).

Where a landscape lies: a spec's ``location`` (WGS84 lat/lon) is the centre of the grid; it is
projected to EPSG:3035 (ellipsoidal Lambert azimuthal equal-area, Snyder 1987, eq. 24-3 ff.)
and the lower-left corner snapped to whole cells.
"""
from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import GridError
from .landuse import NODATA

#: Part of every grid's cache key: bump when the same layer would be written as other bytes.
GRIDS_VERSION = "2"  # 2: the GeoTIFF holds the .asc's values (DEM rounded to 0.01 m), int32, nodata -9999

#: OGC WKT 1 of EPSG:3035 with its authority codes, so that GDAL recognises the CRS.
PRJ_WKT = (
    'PROJCS["ETRS89-extended / LAEA Europe",GEOGCS["ETRS89",'
    'DATUM["European_Terrestrial_Reference_System_1989",'
    'SPHEROID["GRS 1980",6378137,298.257222101,AUTHORITY["EPSG","7019"]],AUTHORITY["EPSG","6258"]],'
    'PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],'
    'AUTHORITY["EPSG","4258"]],PROJECTION["Lambert_Azimuthal_Equal_Area"],PARAMETER["latitude_of_center",52],'
    'PARAMETER["longitude_of_center",10],PARAMETER["false_easting",4321000],PARAMETER["false_northing",3210000],'
    'UNIT["metre",1,AUTHORITY["EPSG","9001"]],AXIS["Northing",NORTH],AXIS["Easting",EAST],AUTHORITY["EPSG","3035"]]'
)

_A = 6378137.0                 # GRS 1980
_F = 1 / 298.257222101
_E2 = _F * (2 - _F)
_E = math.sqrt(_E2)
_LAT0, _LON0 = math.radians(52.0), math.radians(10.0)
_FE, _FN = 4321000.0, 3210000.0


def _q(phi: float) -> float:
    s = math.sin(phi)
    return (1 - _E2) * (s / (1 - _E2 * s * s) - (1 / (2 * _E)) * math.log((1 - _E * s) / (1 + _E * s)))


def laea_forward(lat: float, lon: float) -> tuple[float, float]:
    """WGS84/ETRS89 degrees -> EPSG:3035 (easting, northing) in metres."""
    phi, lam = math.radians(lat), math.radians(lon)
    qp = _q(math.pi / 2)
    beta = math.asin(_q(phi) / qp)
    beta0 = math.asin(_q(_LAT0) / qp)
    rq = _A * math.sqrt(qp / 2)
    d = _A * math.cos(_LAT0) / math.sqrt(1 - _E2 * math.sin(_LAT0) ** 2) / (rq * math.cos(beta0))
    b = rq * math.sqrt(2 / (1 + math.sin(beta0) * math.sin(beta)
                            + math.cos(beta0) * math.cos(beta) * math.cos(lam - _LON0)))
    x = _FE + b * d * math.cos(beta) * math.sin(lam - _LON0)
    y = _FN + (b / d) * (math.cos(beta0) * math.sin(beta)
                         - math.sin(beta0) * math.cos(beta) * math.cos(lam - _LON0))
    return x, y


def lower_left(lat: float, lon: float, shape: tuple[int, int], cellsize: float) -> tuple[float, float]:
    """Lower-left corner of a grid centred on (lat, lon), on whole cells of EPSG:3035."""
    x, y = laea_forward(lat, lon)
    rows, cols = shape
    return (round((x - cols * cellsize / 2) / cellsize) * cellsize,
            round((y - rows * cellsize / 2) / cellsize) * cellsize)


@dataclass(frozen=True)
class Header:
    ncols: int
    nrows: int
    xllcorner: float
    yllcorner: float
    cellsize: float
    nodata: float = NODATA


def to_ascii(values: np.ndarray, header: Header, decimals: int | None = None) -> str:
    """The grid as AAIGrid text. Integers as they are; floats with ``decimals`` digits. NaN
    cells are written as the header's NODATA_value."""
    out = io.StringIO()
    out.write(f"ncols {header.ncols}\nnrows {header.nrows}\n"
              f"xllcorner {header.xllcorner:.3f}\nyllcorner {header.yllcorner:.3f}\n"
              f"cellsize {header.cellsize:g}\nNODATA_value {header.nodata:g}\n")
    if decimals is None:
        for row in values.astype(np.int64).tolist():
            out.write(" ".join(map(str, row)))
            out.write("\n")
    else:
        fmt = f"{{:.{decimals}f}}".format
        for row in stored_values(values, header, decimals).astype(np.float64).tolist():
            out.write(" ".join(map(fmt, row)))
            out.write("\n")
    return out.getvalue()


def stored_values(values: np.ndarray, header: Header, decimals: int | None) -> np.ndarray:
    """What every format of a grid holds: floats rounded to ``decimals`` (the DEM: 0.01 m),
    NaN as the header's nodata; integers as they are. The .asc text and the GeoTIFF are made
    from this, so GDAL reads the same values from both."""
    if decimals is None:
        return values
    rounded = np.round(values.astype(np.float64), decimals)
    return np.where(np.isnan(rounded), header.nodata, rounded)


def write_grid(path: str | os.PathLike, values: np.ndarray, header: Header,
               decimals: int | None = None) -> Path:
    """Write ``path`` (.asc) and its ``.prj``; each atomically (temp file, then rename)."""
    path = Path(path)
    atomic_write(path, to_ascii(values, header, decimals))
    atomic_write(path.with_suffix(".prj"), PRJ_WKT + "\n")
    return path


def atomic_write(path: Path, data: str | bytes) -> None:
    """Write a temporary file beside ``path``, then rename it: never a torn file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    os.replace(tmp, path)


_KEYS = ("ncols", "nrows", "xllcorner", "yllcorner", "cellsize", "nodata_value")


def parse_ascii(text: str, name: str = "grid") -> tuple[np.ndarray, Header]:
    """Read AAIGrid text -> (float64 values with NaN for NODATA, header). GridError on bad input."""
    head: dict[str, float] = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines) and len(head) < 6:
        parts = lines[i].split()
        if not parts:
            i += 1
            continue
        key = parts[0].lower()
        if key in ("xllcenter", "yllcenter"):
            key = key.replace("center", "corner") + "*"
        if key.rstrip("*") not in _KEYS:
            break
        if len(parts) != 2:
            raise GridError((f"{name}.header", f"line {i + 1}: expected '<key> <value>'"))
        try:
            head[key] = float(parts[1])
        except ValueError:
            raise GridError((f"{name}.{key.rstrip('*')}", f"not a number: {parts[1]!r}")) from None
        i += 1
    for key in ("ncols", "nrows", "cellsize"):
        if key not in head:
            raise GridError((f"{name}.header", f"missing {key}"))
    ncols, nrows, cellsize = int(head["ncols"]), int(head["nrows"]), head["cellsize"]
    if ncols < 3 or nrows < 3 or ncols != head["ncols"] or nrows != head["nrows"]:
        raise GridError((f"{name}.header", "ncols and nrows must be whole numbers >= 3"))
    if not cellsize > 0:
        raise GridError((f"{name}.cellsize", "must be > 0"))
    corner = []
    for axis in ("x", "y"):
        if f"{axis}llcorner" in head:
            corner.append(head[f"{axis}llcorner"])
        elif f"{axis}llcorner*" in head:  # given as the centre of the lower-left cell
            corner.append(head[f"{axis}llcorner*"] - cellsize / 2)
        else:
            raise GridError((f"{name}.header", f"missing {axis}llcorner"))
    xll, yll = corner
    nodata = head.get("nodata_value", NODATA)
    try:
        values = np.array(" ".join(lines[i:]).split(), dtype=np.float64)
    except ValueError:
        raise GridError((f"{name}.values", "values must be numbers")) from None
    if values.size != ncols * nrows:
        raise GridError((f"{name}.values", f"expected {nrows} x {ncols} = {ncols * nrows} values, "
                                           f"found {values.size}"))
    values = values.reshape(nrows, ncols)
    values[values == nodata] = np.nan
    return values, Header(ncols, nrows, xll, yll, cellsize, nodata)


def read_grid(path: str | os.PathLike) -> tuple[np.ndarray, Header]:
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii", errors="strict")
    except FileNotFoundError:
        raise GridError((str(path), "no such file")) from None
    except UnicodeDecodeError:
        raise GridError((str(path), "not an ESRI ASCII grid (binary or non-ASCII bytes); GeoTIFF "
                                    "and others: gdal_translate -of AAIGrid")) from None
    except OSError as e:
        raise GridError((str(path), f"cannot read: {e.strerror or e}")) from None
    _check_prj(path.with_suffix(".prj"))
    return parse_ascii(text, path.name)


def _check_prj(prj: Path) -> None:
    """A grid's .prj sidecar, where it has one, must say ETRS89-LAEA: grids are written with
    that .prj and their corners kept, so another CRS would be silently mislabelled."""
    if not prj.is_file():
        return  # no sidecar: EPSG:3035 assumed, as the README says
    import rasterio
    from rasterio.crs import CRS
    from rasterio.errors import CRSError
    try:
        with rasterio.Env():  # GDAL's complaints go to logging, not straight onto stderr
            crs = CRS.from_wkt(prj.read_text(encoding="utf-8", errors="replace"))
    except CRSError as e:
        raise GridError((str(prj), f"not a WKT coordinate reference system ({e})")) from None
    if crs != CRS.from_epsg(3035):
        name = crs.to_string() if crs.to_epsg() else crs.to_wkt().split('"')[1]
        raise GridError((str(prj), f"the grid is in {name}; external grids must be in ETRS89-LAEA "
                                   "(EPSG:3035): gdalwarp -t_srs EPSG:3035 -of AAIGrid"))


def to_geotiff(values: np.ndarray, header: Header, decimals: int | None = None) -> bytes:
    """The grid as a GeoTIFF (EPSG:3035, deflate): for GIS tools that prefer it to text. The
    same values, data type and nodata as GDAL reads from the .asc: float32 rounded to
    ``decimals`` (the DEM), else int32; nodata the header's (-9999)."""
    import rasterio
    from rasterio.io import MemoryFile
    from rasterio.transform import from_origin

    rows, cols = values.shape
    dtype = "float32" if decimals is not None else "int32"
    transform = from_origin(header.xllcorner, header.yllcorner + rows * header.cellsize,
                            header.cellsize, header.cellsize)
    with MemoryFile() as mem:
        with mem.open(driver="GTiff", height=rows, width=cols, count=1, dtype=dtype,
                      crs=rasterio.crs.CRS.from_wkt(PRJ_WKT), transform=transform,
                      nodata=header.nodata, compress="deflate") as ds:
            ds.write(stored_values(values, header, decimals).astype(dtype), 1)
        return mem.read()
