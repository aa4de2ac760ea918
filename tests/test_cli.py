"""`siat generate` as a user runs it: a real process, real files, clear errors."""
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rasterio

from engine.landuse import CODES

SIAT = [sys.executable, "-m", "app.cli"]
ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd=ROOT):
    return subprocess.run([*SIAT, *args], cwd=cwd, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONHASHSEED": "random"})


def digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("region", ["RO024", "MT00", "DE14", "SE061"])
def test_generate_each_preset_writes_exact_grids(tmp_path, region):
    r = run("generate", "--region", region, "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    names = {p.name for p in tmp_path.iterdir()}
    for layer in ("dem", "baseline", "CAP209", "CAP209-changes", "CAP219", "CAP219-changes", "baseline-sub"):
        assert f"{layer}.asc" in names and f"{layer}.prj" in names
    assert {"report.json", "preview.png"} <= names
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["codes"] == CODES
    for scenario in ("baseline", "CAP209", "CAP219"):
        with rasterio.open(tmp_path / f"{scenario}.asc") as ds:
            data = ds.read(1)
        got = {k: int(np.count_nonzero(data == c)) for k, c in CODES.items()}
        assert (got == report["scenarios"][scenario]["requested_cells"]
                == report["scenarios"][scenario]["realized_cells"])


def test_two_processes_write_identical_files(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert run("generate", "--region", "DE14", "--seed", "11", "--out", str(a)).returncode == 0
    assert run("generate", "--region", "DE14", "--seed", "11", "--out", str(b)).returncode == 0
    assert digest(a) == digest(b)


def test_spec_file_and_overrides(tmp_path):
    spec = {"region": "X1", "name": "hand-written", "n": 6, "seed": 2,
            "elevation": {"lowland": 1.0},
            "scenarios": {"baseline": {"arable_land": 50, "forest": 30, "pastures": 20,
                                       "artificial_surfaces": 0, "permanent_crops": 0, "open_spaces": 0,
                                       "water_bodies": 0, "semi_natural_vegetation": 0,
                                       "shrubs_herbaceous": 0}}}
    f = tmp_path / "spec.json"
    f.write_text(json.dumps(spec))
    r = run("generate", "--spec", str(f), "--n", "5", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    with rasterio.open(tmp_path / "o" / "dem.asc") as ds:
        assert ds.shape == (33, 33)


@pytest.mark.parametrize("args, words", [
    (["--region", "XX"], "region: unknown preset"),
    (["--region", "DE14", "--n", "13"], "n: Input should be less than or equal to 11"),
    ([], "give exactly one of --region CODE or --spec FILE.json"),
    (["--spec", "/no/such.json"], "no such file"),
])
def test_errors_exit_non_zero_with_message_on_stderr(tmp_path, args, words):
    r = run("generate", *args, "--out", str(tmp_path))
    assert r.returncode != 0
    assert words in r.stderr and "Traceback" not in r.stderr


def test_bad_json_spec(tmp_path):
    f = tmp_path / "bad.json"
    f.write_text("{not json")
    r = run("generate", "--spec", str(f), "--out", str(tmp_path))
    assert r.returncode == 2 and "not valid JSON" in r.stderr


def test_batch_with_progress(tmp_path):
    r = run("generate", "--region", "MT00", "--seeds", "1,2", "--n", "5", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "MT00" / "seed-1" / "baseline.asc").exists()
    assert (tmp_path / "MT00" / "seed-2" / "baseline.asc").exists()
    assert "generating" in r.stderr


def test_external_grids_replace_generated_ones(tmp_path):
    """The report's "part of a modelling system" mode: a DEM and a land-use grid from
    another model; the policy case is derived from that baseline."""
    rows, cols = 40, 50
    yy, xx = np.mgrid[0:rows, 0:cols]
    dem = 300 + 2.0 * xx + 30 * np.sin(yy / 6)
    lu = np.full((rows, cols), CODES["arable_land"])
    lu[:, 35:] = CODES["forest"]
    lu[:8, :10] = CODES["artificial_surfaces"]
    hdr = (f"ncols {cols}\nnrows {rows}\nxllcorner 4300000\nyllcorner 2900000\n"
           "cellsize 25\nNODATA_value -9999\n")
    (tmp_path / "dem.asc").write_text(hdr + "\n".join(" ".join(f"{v:.2f}" for v in row) for row in dem))
    (tmp_path / "lu.asc").write_text(hdr + "\n".join(" ".join(str(v) for v in row) for row in lu))
    base = {k: 0 for k in CODES}
    policy = dict(base, arable_land=60, forest=30, artificial_surfaces=4, shrubs_herbaceous=6)
    spec = {"region": "EXT", "scenarios": {"baseline": {}, "P1": policy}}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    r = run("generate", "--spec", str(tmp_path / "spec.json"), "--dem", str(tmp_path / "dem.asc"),
            "--landuse", str(tmp_path / "lu.asc"), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    with rasterio.open(tmp_path / "o" / "baseline.asc") as ds:
        np.testing.assert_array_equal(ds.read(1), lu)
        assert ds.transform.c == 4300000 and ds.transform.a == 25
    with rasterio.open(tmp_path / "o" / "dem.asc") as ds:
        np.testing.assert_allclose(ds.read(1), dem, atol=0.006)
    with rasterio.open(tmp_path / "o" / "P1.asc") as ds:
        p1 = ds.read(1)
    assert np.count_nonzero(p1 == CODES["shrubs_herbaceous"]) == 120  # 6 % of 2000
    changed = p1 != lu
    assert set(np.unique(lu[changed])) <= {CODES["arable_land"], CODES["forest"],
                                           CODES["artificial_surfaces"]}


def test_external_grid_errors(tmp_path):
    (tmp_path / "lu.asc").write_text("ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 20\n"
                                     "1 2 3\n4 5 6\n7 8 42\n")
    (tmp_path / "s.json").write_text(json.dumps({"region": "E", "elevation": {"hills": 1},
                                                 "scenarios": {"baseline": {}}}))
    r = run("generate", "--spec", str(tmp_path / "s.json"), "--landuse", str(tmp_path / "lu.asc"),
            "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "baseline" in r.stderr and "42" in r.stderr


@pytest.mark.parametrize("style, suffix", [("realistic", "jpg"), ("schematic", "png")])
def test_render_writes_a_view(tmp_path, style, suffix):
    from PIL import Image
    out = tmp_path / f"view.{suffix}"
    r = run("render", "--region", "MT00", "--scenario", "CAP209", "--style", style, "--yaw", "120",
            "--width", "320", "--height", "240", "--highlight", "--out", str(out))
    assert r.returncode == 0, r.stderr
    img = Image.open(out)
    assert img.size == (320, 240) and img.format == ("JPEG" if suffix == "jpg" else "PNG")


@pytest.mark.parametrize("args, words", [
    (["--region", "DE14", "--scenario", "CAP999"], "--scenario"),
    (["--region", "DE14", "--pitch", "95"], "pitch"),
    (["--region", "DE14", "--width", "99999"], "width"),
])
def test_render_errors(tmp_path, args, words):
    r = run("render", *args, "--out", str(tmp_path / "v.jpg"))
    assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr


def test_render_refuses_unknown_format(tmp_path):
    r = run("render", "--region", "DE14", "--out", str(tmp_path / "v.gif"))
    assert r.returncode == 2 and "--out" in r.stderr


def test_output_and_input_paths_that_cannot_work_are_clear_errors_before_any_work(tmp_path):
    (tmp_path / "afile").write_text("x")
    cases = [
        (["generate", "--region", "MT00", "--n", "5", "--out", str(tmp_path / "afile")], "not a directory"),
        (["generate", "--region", "MT00", "--n", "5", "--out", str(tmp_path / "afile" / "sub")],
         "cannot create"),
        (["generate", "--spec", str(tmp_path), "--out", str(tmp_path / "o")], "--spec"),
        (["render", "--region", "MT00", "--n", "5", "--out", str(tmp_path / "afile" / "v.png")],
         "not a directory"),
        (["generate", "--region", "MT00", "--seeds", ",", "--out", str(tmp_path / "o")], "--seeds"),
    ]
    for args, words in cases:
        r = run(*args)
        assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)


def _grid_text(values, fmt="{:.2f}") -> str:
    rows, cols = values.shape
    head = (f"ncols {cols}\nnrows {rows}\nxllcorner 4300000\nyllcorner 2900000\n"
            "cellsize 20\nNODATA_value -9999\n")
    return head + "\n".join(" ".join(fmt.format(v) for v in row) for row in values)


def test_external_dem_must_be_finite_metres_in_epsg_3035(tmp_path):
    from rasterio.crs import CRS
    spec = tmp_path / "s.json"
    spec.write_text(json.dumps({"region": "E", "scenarios": {"baseline": {"forest": 1, **{
        k: 0 for k in CODES if k != "forest"}}}}))
    dem = 200 + np.arange(33 * 33, dtype=float).reshape(33, 33) / 10

    def generate_with(values, prj=None):
        (tmp_path / "dem.asc").write_text(_grid_text(values))
        if prj is None:
            (tmp_path / "dem.prj").unlink(missing_ok=True)
        else:
            (tmp_path / "dem.prj").write_text(prj)
        return run("generate", "--spec", str(spec), "--dem", str(tmp_path / "dem.asc"),
                   "--out", str(tmp_path / "o"))

    bad = dem.copy()
    bad[3, 4] = np.inf
    r = generate_with(bad)
    assert r.returncode == 2 and "dem" in r.stderr and "finite" in r.stderr, r.stderr
    r = generate_with(dem, CRS.from_epsg(32632).to_wkt())
    assert r.returncode == 2 and "EPSG:32632" in r.stderr and "EPSG:3035" in r.stderr, r.stderr
    r = generate_with(dem, CRS.from_epsg(3035).to_wkt())
    assert r.returncode == 0, r.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["n"] == 5 and report["shape"] == [33, 33]


def _spec_file(path: Path, scenarios: int, pad: int = 0) -> Path:
    from engine.spec import preset_spec
    base = preset_spec("MT00").model_dump(mode="json")
    shares = list(base["scenarios"].values())
    base["scenarios"] = {"baseline": shares[0], **{f"P{i}": shares[1] for i in range(scenarios - 1)}}
    path.write_text(json.dumps(base) + " " * pad)
    return path


@pytest.mark.parametrize("scenarios, pad, extra, words", [
    (17, 0, [], "error: scenarios: at most 16 scenarios (the baseline and 15 policy cases); got 17"),
    (5, 0, ["--n", "11"], "error: scenarios: (2^n+1)^2 cells x scenarios must be at most 16810000: at n = 11 "
                          "at most 4 scenarios (got 5)"),
    (2, 70_000, [], "error: --spec: a landscape spec must be at most 65536 bytes of JSON (got 70"),
])
def test_generate_spec_is_held_to_the_services_limits(tmp_path, scenarios, pad, extra, words):
    """The same limits as REST and SOAP (engine/spec.py), refused before any work or output."""
    spec = _spec_file(tmp_path / "s.json", scenarios, pad)
    r = run("generate", "--spec", str(spec), *extra, "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()
