"""WMS and WCS as GIS users meet them, with clients no one here wrote: OWSLib's WebMapService and
WebCoverageService, GDAL's WMS and WCS drivers (through rasterio); every answer checked against
the grids themselves (the REST .tif) and the generator's own colours."""

import io
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import rasterio
from landscapes import preset_landscape
from owslib.wcs import WebCoverageService
from owslib.wms import WebMapService
from PIL import Image
from rasterio.io import MemoryFile

from engine import geo
from engine.spec import preset_spec

OGC_NS = "{http://www.opengis.net/ogc}"
OWS20 = "{http://www.opengis.net/ows/2.0}"


def grid_of(client, ident: str, layer: str):
    with (
        MemoryFile(client.get(f"/api/v1/landscapes/{ident}/grids/{layer}.tif").content) as mem,
        mem.open() as ds,
    ):
        return ds.read(1), ds.transform, ds.bounds


@pytest.fixture(scope="module")
def posted(client):
    """A POSTed landscape (the OGC faces list those too): its id."""
    spec = preset_spec("MT00", n=6).model_dump(mode="json", exclude_none=True) | {"region": "OGCP"}
    return client.post("/api/v1/landscapes", json=spec).json()["id"]


def _name(ident: str, layer: str) -> str:
    return f"{'L' if ident[0].isdigit() else ''}{ident}.{layer}"


# --- WMS ------------------------------------------------------------------------------------


@pytest.mark.parametrize("version", ["1.3.0", "1.1.1"])
def test_owslib_reads_the_wms_capabilities(server, posted, version):
    wms = WebMapService(f"{server.url}/wms", version=version)
    assert wms.identification.type in ("WMS", "OGC:WMS") and wms.version == version
    names = set(wms.contents)
    for region in ("RO024", "MT00", "DE14", "SE061"):
        assert {
            f"{region}.dem",
            f"{region}.baseline",
            f"{region}.CAP209",
            f"{region}.CAP219-changes",
        } <= names
    assert {_name(posted, "baseline"), _name(posted, "dem")} <= names
    layer = wms["DE14.CAP209"]
    assert {"EPSG:3035", "EPSG:4326", "EPSG:3857"} <= set(layer.crsOptions) and layer.queryable
    w, s, e, n = layer.boundingBoxWGS84
    assert 9.1 < w < e < 9.3 and 48.2 < s < n < 48.4  # Tuebingen
    assert "GetLegendGraphic" in layer.styles["default"]["legend"]
    assert {"GetMap", "GetFeatureInfo"} <= {op.name for op in wms.operations}


def test_getmap_in_epsg_3035_is_the_landscape_in_the_reports_colours(server, client):
    """One pixel per cell over the landscape's own bounds: exactly the generator's colours."""
    wms = WebMapService(f"{server.url}/wms", version="1.3.0")
    ls = preset_landscape("DE14")
    x0, y0, x1, y1 = geo.bounds_of(ls)
    for layer in ("CAP209", "CAP209-changes", "dem"):
        img = wms.getmap(
            layers=[f"DE14.{layer}"],
            styles=[""],
            srs="EPSG:3035",
            bbox=(x0, y0, x1, y1),
            size=ls.shape[::-1],
            format="image/png",
        )
        pixels = np.asarray(Image.open(io.BytesIO(img.read())).convert("RGB"))
        assert np.array_equal(pixels, geo.picture(ls, layer)), layer


@pytest.mark.parametrize("crs", ["EPSG:4326", "EPSG:3857", "CRS:84", "EPSG:4258"])
def test_getmap_reprojected_by_gdal(server, crs):
    wms = WebMapService(f"{server.url}/wms", version="1.3.0")
    ls = preset_landscape("SE061")
    x0, y0, x1, y1 = geo.bounds_in(ls, crs)
    pad = (x1 - x0) * 0.25
    img = wms.getmap(
        layers=["SE061.baseline"],
        styles=["default"],
        srs=crs,
        bbox=(x0 - pad, y0, x1 + pad, y1),
        size=(300, 200),
        format="image/png",
        transparent=True,
    )
    rgba = np.asarray(Image.open(io.BytesIO(img.read())))
    assert rgba.shape == (200, 300, 4)
    assert rgba[:, :30, 3].max() == 0 and rgba[:, -30:, 3].max() == 0  # off the landscape: transparent
    inside = rgba[:, 80:220][rgba[:, 80:220, 3] == 255][:, :3]
    base = {tuple(c) for c in geo.picture(ls, "baseline").reshape(-1, 3)}
    assert len(inside) > 10_000 and {tuple(c) for c in inside} <= base  # nearest cell: the cells' own colours


def test_getmap_jpeg_bgcolor_and_two_landscapes(server, client):
    wms = WebMapService(f"{server.url}/wms", version="1.1.1")
    img = wms.getmap(
        layers=["DE14.dem", "DE14.CAP219"],
        styles=["", ""],
        srs="EPSG:4326",
        bbox=(9.0, 48.2, 9.4, 48.4),
        size=(256, 128),
        format="image/jpeg",
        bgcolor="#102030",
    )  # OWSLib sends 0x102030
    pic = Image.open(io.BytesIO(img.read()))
    assert pic.format == "JPEG" and pic.size == (256, 128)
    corner = np.asarray(pic)[:8, :8].reshape(-1, 3).mean(axis=0)
    assert np.allclose(corner, (16, 32, 48), atol=6)


def test_getfeatureinfo_says_what_the_grids_hold(server, client):
    """At 20 random cells: land use, elevation and change as the REST grids have them."""
    wms = WebMapService(f"{server.url}/wms", version="1.3.0")
    ls = preset_landscape("DE14")
    x0, y0, x1, y1 = geo.bounds_of(ls)
    rows, cols = ls.shape
    base, _, _ = grid_of(client, "DE14", "CAP209")
    changes, _, _ = grid_of(client, "DE14", "CAP209-changes")
    dem, _, _ = grid_of(client, "DE14", "dem")
    rng = np.random.default_rng(7)
    for r, c in rng.integers(0, rows, size=(20, 2)):
        info = wms.getfeatureinfo(
            layers=["DE14.CAP209"],
            query_layers=["DE14.CAP209", "DE14.CAP209-changes", "DE14.dem"],
            srs="EPSG:3035",
            bbox=(x0, y0, x1, y1),
            size=(cols, rows),
            format="image/png",
            xy=(int(c), int(r)),
            info_format="application/json",
        )
        features = {f["layer"]: f for f in json.loads(info.read())["features"]}
        f = features["DE14.CAP209"]
        assert (f["row"], f["col"]) == (r, c)
        assert f["land_use"]["CAP209"]["code"] == base[r, c]
        assert f["elevation_m"] == pytest.approx(float(dem[r, c]), abs=0.006)
        change = features["DE14.CAP209-changes"]["changes"]["CAP209"]
        assert change["code"] == changes[r, c] and change["changed"] == bool(changes[r, c])
    text = (
        wms.getfeatureinfo(
            layers=["DE14.dem"],
            query_layers=["DE14.dem"],
            srs="EPSG:4326",
            bbox=geo.bounds_in(ls, "EPSG:4326"),
            size=(100, 100),
            format="image/png",
            xy=(50, 50),
            info_format="text/plain",
        )
        .read()
        .decode()
    )
    assert text.startswith("DE14.dem: ") and " m" in text


def test_getlegendgraphic(client):
    for layer in ("DE14.baseline", "DE14.CAP209-changes", "DE14.dem"):
        r = client.get(
            "/wms",
            params={
                "SERVICE": "WMS",
                "VERSION": "1.3.0",
                "REQUEST": "GetLegendGraphic",
                "LAYER": layer,
                "FORMAT": "image/png",
            },
        )
        assert r.status_code == 200 and Image.open(io.BytesIO(r.content)).format == "PNG", layer


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")  # the capabilities' dataset
def test_gdal_wms_driver_reads_the_map(server):
    """GDAL's WMS driver (rasterio), from the capabilities' subdatasets and from a GetMap URL."""
    with rasterio.open(f"WMS:{server.url}/wms?SERVICE=WMS&REQUEST=GetCapabilities") as ds:
        subsets = ds.subdatasets
    assert any("LAYERS=DE14.CAP209&" in s for s in subsets)
    ls = preset_landscape("DE14")
    x0, y0, x1, y1 = geo.bounds_of(ls)
    url = (
        f"WMS:{server.url}/wms?SERVICE=WMS&VERSION=1.3.0&REQUEST=GetMap&LAYERS=DE14.CAP209&CRS=EPSG:3035"
        f"&BBOX={y0},{x0},{y1},{x1}&FORMAT=image/png"
    )  # northing first: EPSG:3035's axis order in 1.3.0
    with rasterio.open(url) as ds:
        assert ds.crs.to_epsg() == 3035 and ds.count >= 3
        assert np.allclose(tuple(ds.bounds), (x0, y0, x1, y1))
        pixels = ds.read((1, 2, 3), out_shape=(3, 257, 257))
    assert np.array_equal(np.moveaxis(pixels, 0, 2), geo.picture(ls, "CAP209"))  # GDAL's tiles, put together


@pytest.mark.parametrize(
    "params, code, locator",
    [
        ({"REQUEST": "GetMap", "LAYERS": "XX9.baseline"}, "LayerNotDefined", "LAYERS"),
        ({"REQUEST": "GetMap", "LAYERS": "DE14.nope"}, "LayerNotDefined", "LAYERS"),
        ({"REQUEST": "GetMap", "LAYERS": "nodot"}, "LayerNotDefined", "LAYERS"),
        ({"REQUEST": "GetMap", "STYLES": "fancy"}, "StyleNotDefined", "STYLES"),
        ({"REQUEST": "GetMap", "CRS": "EPSG:999999"}, "InvalidCRS", "CRS"),
        ({"REQUEST": "GetMap", "FORMAT": "image/gif"}, "InvalidFormat", "FORMAT"),
        ({"REQUEST": "GetMap", "BBOX": "1,2,3"}, "InvalidParameterValue", "BBOX"),
        ({"REQUEST": "GetMap", "BBOX": "5,5,1,1"}, "InvalidParameterValue", "BBOX"),
        ({"REQUEST": "GetMap", "BBOX": "nan,1,2,3"}, "InvalidParameterValue", "BBOX"),
        ({"REQUEST": "GetMap", "WIDTH": "NaN"}, "InvalidParameterValue", "WIDTH"),
        ({"REQUEST": "GetMap", "WIDTH": "inf"}, "InvalidParameterValue", "WIDTH"),
        ({"REQUEST": "GetMap", "HEIGHT": "99999"}, "InvalidParameterValue", "HEIGHT"),
        ({"REQUEST": "GetMap", "TRANSPARENT": "maybe"}, "InvalidParameterValue", "TRANSPARENT"),
        ({"REQUEST": "GetMap", "BGCOLOR": "red"}, "InvalidParameterValue", "BGCOLOR"),
        ({"REQUEST": "GetMap", "LAYERS": ""}, "MissingParameterValue", "LAYERS"),
        ({"REQUEST": "GetMap", "VERSION": "9.9.9"}, "InvalidParameterValue", "VERSION"),
        (
            {"REQUEST": "GetFeatureInfo", "QUERY_LAYERS": "DE14.baseline", "I": "999", "J": "1"},
            "InvalidParameterValue",
            "I",
        ),
        (
            {
                "REQUEST": "GetFeatureInfo",
                "QUERY_LAYERS": "DE14.baseline",
                "I": "1",
                "J": "1",
                "INFO_FORMAT": "x/y",
            },
            "InvalidFormat",
            "INFO_FORMAT",
        ),
        (
            {"REQUEST": "GetLegendGraphic", "LAYER": "DE14.baseline", "FORMAT": "image/gif"},
            "InvalidFormat",
            "FORMAT",
        ),
        ({"REQUEST": "DescribeLayer"}, "OperationNotSupported", "REQUEST"),
        ({"REQUEST": ""}, "MissingParameterValue", "REQUEST"),
        ({"SERVICE": "WFS", "REQUEST": "GetMap"}, "InvalidParameterValue", "SERVICE"),
    ],
)
def test_wms_errors_are_service_exception_reports(client, params, code, locator):
    base = {
        "SERVICE": "WMS",
        "VERSION": "1.3.0",
        "LAYERS": "DE14.baseline",
        "STYLES": "",
        "CRS": "EPSG:3035",
        "BBOX": "2796260,4259060,2801400,4264200",
        "WIDTH": "64",
        "HEIGHT": "64",
        "FORMAT": "image/png",
    }
    r = client.get("/wms", params={**base, **params})
    assert r.status_code in (400, 404) and r.headers["content-type"].startswith("text/xml"), r.text
    ex = ET.fromstring(r.content).find(f"{OGC_NS}ServiceException")
    assert ex.get("code") == code and ex.get("locator") == locator, r.text


def test_wms_111_errors_say_srs(client):
    r = client.get(
        "/wms",
        params={
            "SERVICE": "WMS",
            "VERSION": "1.1.1",
            "REQUEST": "GetMap",
            "LAYERS": "DE14.dem",
            "STYLES": "",
            "SRS": "EPSG:0",
            "BBOX": "0,0,1,1",
            "WIDTH": "8",
            "HEIGHT": "8",
            "FORMAT": "image/png",
        },
    )
    ex = ET.fromstring(r.content).find("ServiceException")
    assert r.status_code == 400 and ex.get("code") == "InvalidSRS" and ex.get("locator") == "SRS"


# --- WCS ------------------------------------------------------------------------------------


@pytest.mark.parametrize("version", ["1.0.0", "2.0.1"])
def test_owslib_reads_the_wcs_capabilities_and_descriptions(server, posted, version):
    wcs = WebCoverageService(f"{server.url}/wcs", version=version)
    names = set(wcs.contents)
    assert {
        "DE14.dem",
        "DE14.baseline",
        "DE14.CAP209-changes",
        "DE14.baseline-sub",
        _name(posted, "dem"),
    } <= names
    cov = wcs.contents["DE14.dem"]
    if version == "1.0.0":
        assert "GeoTIFF" in cov.supportedFormats and cov.grid.highlimits == ["256", "256"]
        w, s, e, n = cov.boundingBoxWGS84
        assert 9.1 < w < e < 9.3 and 48.2 < s < n < 48.4
    else:
        assert "image/tiff" in cov.supportedFormats and cov.grid.axislabels == ["i", "j"]
        assert cov.boundingboxes[0]["nativeSrs"].endswith("/EPSG/0/3035")


def test_owslib_getcoverage_is_the_grid(server, client):
    dem, transform, (x0, y0, x1, y1) = grid_of(client, "DE14", "dem")
    wcs1 = WebCoverageService(f"{server.url}/wcs", version="1.0.0")
    whole = wcs1.getCoverage(
        identifier="DE14.dem", bbox=(x0, y0, x1, y1), crs="EPSG:3035", format="GeoTIFF", width=257, height=257
    ).read()
    assert (
        whole == client.get("/api/v1/landscapes/DE14/grids/dem.tif").content
    )  # the grid itself, the same bytes
    part = wcs1.getCoverage(
        identifier="DE14.CAP219",
        bbox=(x0 + 400, y0 + 1000, x0 + 2000, y0 + 1600),
        crs="EPSG:3035",
        format="AAIGrid",
        resx=20,
        resy=20,
    ).read()
    values, _, _ = grid_of(client, "DE14", "CAP219")
    with MemoryFile(part, ext=".asc") as mem, mem.open() as ds:
        assert ds.driver == "AAIGrid" and ds.shape == (30, 80)
        assert np.array_equal(ds.read(1), values[257 - 80 : 257 - 50, 20:100])
    wcs2 = WebCoverageService(f"{server.url}/wcs", version="2.0.1")
    cut = wcs2.getCoverage(
        identifier="DE14.dem", format="image/tiff", subsets=[("X", x0 + 200, x0 + 1200), ("Y", y1 - 600, y1)]
    ).read()
    with MemoryFile(cut) as mem, mem.open() as ds:
        assert ds.shape == (30, 50) and ds.crs.to_epsg() == 3035 and ds.nodata == -9999
        assert np.array_equal(ds.read(1), dem[:30, 10:60])


@pytest.mark.parametrize("version, key", [("1.0.0", "COVERAGE"), ("2.0.1", "COVERAGEID")])
def test_gdal_wcs_driver_reads_every_kind_of_coverage(server, client, version, key):
    for layer in ("dem", "CAP209-changes", "baseline-sub"):
        values, transform, _ = grid_of(client, "SE061", layer)
        with rasterio.open(f"WCS:{server.url}/wcs?VERSION={version}&{key}=SE061.{layer}") as ds:
            assert ds.crs.to_epsg() == 3035 and ds.shape == values.shape
            assert ds.transform.almost_equals(transform)
            assert np.array_equal(ds.read(1), values), (version, layer)
            window = ds.read(1, window=((100, 140), (30, 90)))
        assert np.array_equal(window, values[100:140, 30:90])


def test_wcs_reprojects_through_gdal(client):
    r = client.get(
        "/wcs",
        params={
            "SERVICE": "WCS",
            "VERSION": "2.0.1",
            "REQUEST": "GetCoverage",
            "COVERAGEID": "DE14.dem",
            "SUBSETTINGCRS": "http://www.opengis.net/def/crs/EPSG/0/4326",
            "SUBSET": ["Long(9.17,9.23)", "Lat(48.28,48.32)"],
            "SCALESIZE": "i(120),j(80)",
        },
    )
    assert r.status_code == 200, r.text
    dem, _, _ = grid_of(client, "DE14", "dem")
    with MemoryFile(r.content) as mem, mem.open() as ds:
        assert ds.crs.to_epsg() == 4326 and ds.shape == (80, 120)
        assert np.allclose(tuple(ds.bounds), (9.17, 48.28, 9.23, 48.32))
        values = ds.read(1, masked=True)
        assert (
            values.count() > 0.95 * values.size
            and dem.min() - 1 <= values.min() <= values.max() <= dem.max() + 1
        )
    r = client.get(
        "/wcs",
        params={
            "SERVICE": "WCS",
            "VERSION": "1.0.0",
            "REQUEST": "GetCoverage",
            "COVERAGE": "DE14.baseline",
            "CRS": "EPSG:3035",
            "RESPONSE_CRS": "EPSG:3857",
            "BBOX": "4259060,2796260,4264200,2801400",
            "WIDTH": "100",
            "HEIGHT": "100",
            "FORMAT": "GeoTIFF",
        },
    )
    with MemoryFile(r.content) as mem, mem.open() as ds:
        assert ds.crs.to_epsg() == 3857 and set(np.unique(ds.read(1))) <= set(range(1, 10)) | {-9999}


@pytest.mark.parametrize(
    "params, code, locator",
    [
        (
            {"VERSION": "2.0.1", "REQUEST": "GetCoverage", "COVERAGEID": "DE14.nope"},
            "NoSuchCoverage",
            "COVERAGEID",
        ),
        (
            {"VERSION": "2.0.1", "REQUEST": "DescribeCoverage", "COVERAGEID": "XX.dem"},
            "NoSuchCoverage",
            "COVERAGEID",
        ),
        (
            {"VERSION": "2.0.1", "REQUEST": "GetCoverage", "COVERAGEID": "DE14.dem", "SUBSET": "Q(1,2)"},
            "InvalidSubsetting",
            "SUBSET",
        ),
        (
            {"VERSION": "2.0.1", "REQUEST": "GetCoverage", "COVERAGEID": "DE14.dem", "SUBSET": "X(nan,2)"},
            "InvalidParameterValue",
            "SUBSET",
        ),
        (
            {"VERSION": "2.0.1", "REQUEST": "GetCoverage", "COVERAGEID": "DE14.dem", "SUBSET": "X(0,1)"},
            "InvalidSubsetting",
            "SUBSET",
        ),
        (
            {"VERSION": "2.0.1", "REQUEST": "GetCoverage", "COVERAGEID": "DE14.dem", "FORMAT": "image/png"},
            "InvalidParameterValue",
            "FORMAT",
        ),
        (
            {"VERSION": "2.0.1", "REQUEST": "GetCoverage", "COVERAGEID": "DE14.dem", "SCALEFACTOR": "0"},
            "InvalidScaleFactor",
            "SCALEFACTOR",
        ),
        (
            {
                "VERSION": "2.0.1",
                "REQUEST": "GetCoverage",
                "COVERAGEID": "DE14.dem",
                "SCALESIZE": "i(inf),j(3)",
            },
            "InvalidParameterValue",
            "SCALESIZE",
        ),
        (
            {"VERSION": "2.0.1", "REQUEST": "GetCoverage", "COVERAGEID": "DE14.dem", "OUTPUTCRS": "EPSG:0"},
            "InvalidCRS",
            "OUTPUTCRS",
        ),
        ({"VERSION": "2.0.1", "REQUEST": "GetMap"}, "OperationNotSupported", "REQUEST"),
        (
            {"VERSION": "3.0.0", "REQUEST": "GetCoverage", "COVERAGEID": "DE14.dem"},
            "InvalidParameterValue",
            "VERSION",
        ),
    ],
)
def test_wcs20_errors_are_ows_exception_reports(client, params, code, locator):
    r = client.get("/wcs", params={"SERVICE": "WCS", **params})
    assert r.status_code in (400, 404), r.text
    ex = ET.fromstring(r.content).find(f"{OWS20}Exception")
    assert ex.get("exceptionCode") == code and ex.get("locator") == locator, r.text


@pytest.mark.parametrize(
    "params, code, locator",
    [
        ({"COVERAGE": "DE14.nope"}, "CoverageNotDefined", "COVERAGE"),
        ({"FORMAT": "netCDF"}, "InvalidFormat", "FORMAT"),
        ({"CRS": "EPSG:0"}, "InvalidCRS", "CRS"),
        ({"BBOX": "1,2"}, "InvalidParameterValue", "BBOX"),
        ({"WIDTH": "NaN"}, "InvalidParameterValue", "WIDTH"),
        ({"WIDTH": "", "HEIGHT": "", "RESX": "-20", "RESY": "20"}, "InvalidParameterValue", "RESX"),
        ({"WIDTH": "", "HEIGHT": ""}, "MissingParameterValue", "WIDTH"),
        ({"INTERPOLATION": "cubic"}, "InvalidParameterValue", "INTERPOLATION"),
    ],
)
def test_wcs10_errors_are_service_exception_reports(client, params, code, locator):
    base = {
        "SERVICE": "WCS",
        "VERSION": "1.0.0",
        "REQUEST": "GetCoverage",
        "COVERAGE": "DE14.dem",
        "CRS": "EPSG:3035",
        "BBOX": "4259060,2796260,4264200,2801400",
        "WIDTH": "10",
        "HEIGHT": "10",
        "FORMAT": "GeoTIFF",
    }
    r = client.get("/wcs", params={**base, **params})
    assert r.status_code in (400, 404), r.text
    ex = ET.fromstring(r.content).find(f"{OGC_NS}ServiceException")
    assert ex.get("code") == code and ex.get("locator") == locator, r.text
