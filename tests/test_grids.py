"""ESRI ASCII grids as GIS users meet them: GDAL (through rasterio) opens what we write."""
import numpy as np
import pytest
import rasterio
from landscapes import preset_landscape
from rasterio.warp import transform as gdal_transform

from engine.errors import GridError
from engine.export import layer, layer_names, write_all
from engine.grids import Header, laea_forward, parse_ascii, read_grid, to_ascii, write_grid
from engine.landuse import CODES


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    ls = preset_landscape("DE14")
    out = tmp_path_factory.mktemp("de14")
    write_all(ls, out)
    return ls, out


def test_every_layer_opens_in_gdal_with_shape_transform_dtype_values(written):
    ls, out = written
    rows, cols = ls.shape
    for name in layer_names(ls):
        values, decimals = layer(ls, name)
        with rasterio.open(out / f"{name}.asc") as ds:
            assert ds.driver == "AAIGrid"
            assert (ds.height, ds.width) == (rows, cols)
            assert ds.transform.a == ls.cellsize and ds.transform.e == -ls.cellsize
            assert (ds.transform.c == pytest.approx(ls.xll)
                    and ds.transform.f == pytest.approx(ls.yll + rows * ls.cellsize))
            assert ds.crs.to_epsg() == 3035
            assert ds.nodata == -9999
            data = ds.read(1)
            if decimals is None:
                assert np.issubdtype(data.dtype, np.integer), (name, data.dtype)
                np.testing.assert_array_equal(data, values)
            else:
                assert np.issubdtype(data.dtype, np.floating)
                np.testing.assert_allclose(data, values, atol=0.006)


def test_land_use_shares_exact_in_gdal(written):
    ls, out = written
    with rasterio.open(out / "CAP209.asc") as ds:
        data = ds.read(1)
    for key, code in CODES.items():
        assert np.count_nonzero(data == code) == ls.scenarios["CAP209"].requested_cells[key]


def test_location_matches_gdal_projection(written):
    ls, _ = written
    for lat, lon in [(48.3, 9.2), (59.75, 13.25), (35.92, 14.43), (52.0, 10.0), (45.75, 27.85)]:
        x, y = laea_forward(lat, lon)
        (gx,), (gy,) = gdal_transform("EPSG:4326", "EPSG:3035", [lon], [lat])
        assert x == pytest.approx(gx, abs=0.01) and y == pytest.approx(gy, abs=0.01)
    # the grid is centred on the region's location
    x, y = laea_forward(ls.lat, ls.lon)
    rows, cols = ls.shape
    assert abs(ls.xll + cols * ls.cellsize / 2 - x) <= ls.cellsize
    assert abs(ls.yll + rows * ls.cellsize / 2 - y) <= ls.cellsize


def test_round_trip_through_our_reader(tmp_path):
    values = np.arange(12, dtype=float).reshape(3, 4) * 1.25
    values[1, 2] = np.nan
    h = Header(4, 3, 100.0, 200.0, 20.0)
    write_grid(tmp_path / "g.asc", np.nan_to_num(values, nan=-9999), h, decimals=2)
    got, head = read_grid(tmp_path / "g.asc")
    assert head == h
    np.testing.assert_allclose(got, values)  # NODATA comes back as NaN
    assert (tmp_path / "g.prj").read_text().startswith('PROJCS["ETRS89-extended / LAEA Europe"')


def test_reader_accepts_xllcenter():
    text = "ncols 3\nnrows 3\nxllcenter 10\nyllcenter 10\ncellsize 20\n" + "1 2 3\n" * 3
    _, h = parse_ascii(text)
    assert (h.xllcorner, h.yllcorner) == (0.0, 0.0)


@pytest.mark.parametrize("text, field, words", [
    ("nrows 3\nxllcorner 0\nyllcorner 0\ncellsize 20\n1 2 3\n", "grid.header", "missing ncols"),
    ("ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 20\n1 2 3\n", "grid.values", "expected 3 x 3"),
    ("ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize -5\n" + "1 2 3\n" * 3, "grid.cellsize", "> 0"),
    ("ncols 3\nnrows 3\nxllcorner zero\nyllcorner 0\ncellsize 5\n" + "1 2 3\n" * 3, "grid.xllcorner",
     "not a number"),
    ("ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 5\n" + "1 a 3\n" * 3, "grid.values", "numbers"),
])
def test_bad_grids_name_field_and_rule(text, field, words):
    with pytest.raises(GridError) as e:
        parse_ascii(text)
    assert e.value.field == field and words in str(e.value)


def test_integer_grid_text_is_plain():
    text = to_ascii(np.array([[1, 2], [3, 4], [5, 6]], np.uint8), Header(2, 3, 0, 0, 20))
    assert text.splitlines()[6:] == ["1 2", "3 4", "5 6"]


def test_every_layer_reads_the_same_from_asc_and_tif(preset):
    """GDAL reads the same values, data type, nodata and georeferencing from both formats: the
    DEM rounded to 0.01 m in both (the GeoTIFF is float32 of the .asc's decimals), the codes
    int32, nodata -9999."""
    import rasterio
    from rasterio.io import MemoryFile

    from engine.export import header, layer, layer_names
    from engine.grids import to_geotiff

    for name in layer_names(preset):
        values, decimals = layer(preset, name)
        with MemoryFile(to_ascii(values, header(preset), decimals).encode()) as a_mem, a_mem.open() as asc, \
                MemoryFile(to_geotiff(values, header(preset), decimals)) as t_mem, t_mem.open() as tif:
            a, t = asc.read(1), tif.read(1)
            assert asc.dtypes == tif.dtypes and asc.nodata == tif.nodata == -9999, name
            assert asc.transform == tif.transform and tif.crs == rasterio.crs.CRS.from_epsg(3035), name
            assert np.array_equal(a, t), f"{name}: {np.count_nonzero(a != t)} cells differ"
        if decimals is not None:  # the documented rounding, against the generator's own values
            assert np.abs(t.astype(np.float64) - values).max() <= 0.5 * 10 ** -decimals + 1e-4


def test_nan_cells_are_nodata_in_both_formats():
    import rasterio  # noqa: F401
    from rasterio.io import MemoryFile

    from engine.grids import to_geotiff
    values = np.array([[1.234, np.nan, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]])
    head = Header(3, 3, 0, 0, 20)
    assert "-9999.00" in to_ascii(values, head, 2).splitlines()[6]
    with MemoryFile(to_geotiff(values, head, 2)) as mem, mem.open() as ds:
        masked = ds.read(1, masked=True)
        assert masked.mask[0, 1] and not masked.mask[0, 0] and masked[0, 0] == np.float32(1.23)
