"""Calibration against real land cover (issue 10, item 6): class metrics on grids whose answer
is known by hand, the shared NLCD grid read and windowed, the issue's check (on held-out
windows the calibrated generator is at least twice as close to the real class metrics as the
defaults), and `siat calibrate` as a user runs it."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from engine.calibrate import calibrate, load_classes, merge_overrides, read_landcover, tuned_keys, windows
from engine.errors import InputError, SpecError
from engine.landmetrics import METRICS, class_metrics, diagonal_bias, min_perimeter
from engine.landscape import generate
from engine.landuse import CODES
from engine.spec import parse_spec, preset_spec

ROOT = Path(__file__).resolve().parents[1]
NLCD = ROOT.parent / "shared" / "data" / "reference" / "landcover" / "augusta-nlcd2011-west.tif"
if not NLCD.exists():
    NLCD = Path("/work/shared/data/reference/landcover/augusta-nlcd2011-west.tif")
needs_nlcd = pytest.mark.skipif(not NLCD.exists(), reason="the shared reference land cover is not here")
PD, AREA, ED, LPI, SHAPE = range(len(METRICS))


def metrics(grid, cellsize=10.0, codes=(1, 2, 3)):
    return class_metrics(np.asarray(grid, np.uint8), cellsize, list(codes))


# --- landmetrics on hand-made grids ---------------------------------------------------------

def test_one_square_patch():
    g = np.ones((10, 10), np.uint8)     # 1 ha of 10 m cells
    g[2:5, 3:6] = 2                     # 3 x 3 cells = 0.09 ha
    m = metrics(g)[1]
    assert m[PD] == pytest.approx(100.0)        # one patch in 1 ha = 100 per 100 ha
    assert m[AREA] == pytest.approx(0.09)
    assert m[ED] == pytest.approx(120.0)        # 12 sides of 10 m in 1 ha
    assert m[LPI] == pytest.approx(9.0)
    assert m[SHAPE] == pytest.approx(1.0)       # a square: as compact as can be


def test_diagonal_cells_are_one_patch_and_the_border_is_no_edge():
    g = np.ones((10, 10), np.uint8)
    g[0, 0] = g[1, 1] = g[2, 2] = 2     # 8-connected: one patch of three cells
    g[6, 6] = 2                         # a second patch
    g[9, 0:5] = 3                       # a line along the southern border
    m = metrics(g)
    assert m[1, PD] == pytest.approx(200.0) and m[1, AREA] == pytest.approx(0.02)
    assert m[1, LPI] == pytest.approx(3.0)
    # edges inside the grid only: the diagonal's 3 x 4 sides less the 2 on the border, + 4
    assert m[1, ED] == pytest.approx((12 - 2 + 4) * 10.0)
    # shape counts the border: 12 / 8 (least perimeter of 3 cells) and 4 / 4
    assert m[1, SHAPE] == pytest.approx((12 / 8 + 1.0) / 2)
    assert m[2, ED] == pytest.approx(6 * 10.0)  # the line: 5 sides above it and 1 at its end
    assert m[2, SHAPE] == pytest.approx(12 / 10)
    assert m[0, PD] == pytest.approx(100.0) and m[0, AREA] == pytest.approx(0.91)


def test_halves_share_one_edge_and_absent_classes_are_nan():
    g = np.ones((10, 10), np.uint8)
    g[:, 5:] = 2
    m = metrics(g, codes=(1, 2, 7))
    assert m[0, ED] == m[1, ED] == pytest.approx(100.0)   # 10 sides of 10 m
    assert m[0, LPI] == m[1, LPI] == pytest.approx(50.0)
    assert np.isnan(m[2]).all()


def test_least_perimeter_is_the_polyomino_bound():
    """Harary & Harborth (1976): the least perimeter of m unit squares is 2 ceil(2 sqrt m)."""
    m = np.arange(1, 2000)
    assert (min_perimeter(m) == 2 * np.ceil(2 * np.sqrt(m))).all()


def test_metrics_per_area_do_not_depend_on_the_cell_size():
    rng = np.random.default_rng(4)
    g = rng.integers(1, 4, (20, 20)).astype(np.uint8)
    coarse, fine = metrics(g, 20.0), metrics(np.kron(g, np.ones((2, 2), np.uint8)), 10.0)
    assert np.allclose(coarse[:, :SHAPE], fine[:, :SHAPE])


def test_diagonal_bias():
    g = np.ones((20, 20), np.uint8)
    for i in range(0, 20, 4):
        g[np.arange(20 - i), np.arange(i, 20)] = 2      # NW-SE lines: 19 + 15 + 11 + 7 + 3 pairs
    g[19, 0] = g[18, 1] = 3                             # one NE-SW pair
    assert diagonal_bias(g, [2, 3]) == pytest.approx(55 / 1)
    assert diagonal_bias(g[:, ::-1], [2, 3]) == pytest.approx(1 / 55)
    assert diagonal_bias(np.full((9, 9), 2, np.uint8), [2]) == 1.0


def test_small_patches_have_no_preferred_direction():
    """A generator check for the placement (not calibration): real land cover has none (0.98-1.02
    in the NLCD windows). Small patches once grew as NW-SE streaks (1.25: grow() queued the
    south-east neighbour last, last in first out); since the minimum mapping units and the
    nearest-ground seeding, 1.02-1.04 over seeds 1-5."""
    shares = {"forest": 0.8, "pastures": 0.1, "shrubs_herbaceous": 0.05, "artificial_surfaces": 0.05,
              "arable_land": 0, "permanent_crops": 0, "open_spaces": 0, "water_bodies": 0,
              "semi_natural_vegetation": 0}
    small = {k: {"patch_ha": 0.3} for k in ("pastures", "shrubs_herbaceous", "artificial_surfaces")}
    spec = parse_spec({"region": "X", "n": 8, "seed": 3, "elevation": {"lowland": 0.4, "hills": 0.6},
                       "intervals": small, "scenarios": {"baseline": shares}})
    assert diagonal_bias(generate(spec).baseline.landuse, [1, 4, 6]) < 1.1


def test_patch_counts_match_a_flood_fill():
    """Patch density against an independent count (a plain 8-neighbour flood fill)."""
    rng = np.random.default_rng(9)
    g = (rng.random((30, 30)) < 0.35).astype(np.uint8) + 1
    seen, patches = np.zeros(g.shape, bool), 0
    for r0, c0 in zip(*np.nonzero(g == 2)):
        if seen[r0, c0]:
            continue
        patches += 1
        stack = [(r0, c0)]
        seen[r0, c0] = True
        while stack:
            r, c = stack.pop()
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < 30 and 0 <= cc < 30 and g[rr, cc] == 2 and not seen[rr, cc]:
                        seen[rr, cc] = True
                        stack.append((rr, cc))
    area_ha = 900 * 0.01
    assert metrics(g)[1, PD] == pytest.approx(patches / area_ha * 100)


# --- the real grid ----------------------------------------------------------------------------

def test_class_tables(tmp_path):
    table = load_classes()
    assert table[11] == table[90] == "water_bodies" and table[52] == "semi_natural_vegetation"
    f = tmp_path / "t.csv"
    f.write_text("code,land_use\n1,forest\n2,water_bodies\n")
    assert load_classes(f) == {1: "forest", 2: "water_bodies"}
    f.write_text("1,woods\n")
    with pytest.raises(InputError, match="woods"):
        load_classes(f)


@needs_nlcd
def test_nlcd_grid_windows_are_disjoint_halves():
    grid, cellsize = read_landcover(NLCD, load_classes())
    assert cellsize == 30.0 and grid.shape == (440, 339)
    assert grid.all()                                # every NLCD class has its land use
    shares = np.bincount(grid.ravel(), minlength=10) / grid.size
    assert shares[CODES["forest"]] > 0.6 and shares[CODES["artificial_surfaces"]] > 0.05
    tune, test = windows(grid, cellsize)
    size = tune[0].grid.shape[0]
    assert size == 167                              # 5 km of 30 m cells
    assert max(w.row for w in tune) + size <= min(w.row for w in test)   # no cell in common
    assert tuned_keys(tune) == ["artificial_surfaces", "pastures", "shrubs_herbaceous",
                                "semi_natural_vegetation"]       # forest fills, water is hydrology


@needs_nlcd
def test_calibrated_generator_is_twice_as_close_on_held_out_windows():
    """The issue's check, on the shared NLCD grid, with a small budget (3 tuning windows,
    16 candidates for 9 generations): the median relative error of the five class metrics
    over the 8 held-out windows and their classes of >= 1 %. (Measured when written: 0.56 ->
    0.20, and 2.6-2.9x closer for seeds 0-2.)"""
    grid, cellsize = read_landcover(NLCD, load_classes())
    r = calibrate(grid, cellsize, seed=0, popsize=1, maxiter=8, tune_windows=3)
    assert len(r.windows["held_out"]) == 8
    assert r.default["median"] > 0.4                 # the defaults are far off: a check that can fail
    assert r.calibrated["median"] <= 0.5 * r.default["median"], (r.default, r.calibrated)
    # and it is the patterns that improved, not one metric alone
    better = [m for m in METRICS if r.calibrated[m] < r.default[m]]
    assert len(better) >= 4, (r.default, r.calibrated)


# --- using the result -------------------------------------------------------------------------

def test_merge_overrides_keeps_what_the_file_does_not_name():
    spec = parse_spec({"region": "X", "n": 6, "elevation": {"lowland": 1},
                       "intervals": {"pastures": {"max_slope": 10}},
                       "scenarios": {"baseline": {"forest": 0.5, "pastures": 0.5, "arable_land": 0,
                                                  "artificial_surfaces": 0, "permanent_crops": 0,
                                                  "open_spaces": 0, "water_bodies": 0,
                                                  "semi_natural_vegetation": 0, "shrubs_herbaceous": 0}}})
    merged = merge_overrides(spec, {"controllers": {"pastures": {"site": 3}},
                                    "intervals": {"pastures": {"patch_ha": 2.5}}})
    iv = merged.intervals["pastures"].model_dump(exclude_unset=True)
    assert iv == {"max_slope": 10, "patch_ha": 2.5}     # the spec's own kept, no default unset
    assert merged.controllers["pastures"].site == 3
    with pytest.raises(InputError, match="only controllers and intervals"):
        merge_overrides(spec, {"seed": 3})
    with pytest.raises(SpecError, match="patch_ha"):
        merge_overrides(spec, {"intervals": {"pastures": {"patch_ha": 0}}})


def siat(*args):
    return subprocess.run([sys.executable, "-m", "app.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env={**os.environ, "PYTHONHASHSEED": "random"})


@needs_nlcd
def test_siat_calibrate_writes_a_file_that_merges_into_a_spec(tmp_path):
    tiny = ["--landcover", str(NLCD), "--windows", "1", "--popsize", "1", "--maxiter", "1", "--seed", "5"]
    r = siat("calibrate", *tiny, "--out", str(tmp_path / "a.json"), "--report", str(tmp_path / "fit.json"))
    assert r.returncode == 0, r.stderr
    assert "calibrating" in r.stderr and "held-out windows: median relative error" in r.stdout
    data = json.loads((tmp_path / "a.json").read_text())
    assert set(data) == {"controllers", "intervals"}
    fit = json.loads((tmp_path / "fit.json").read_text())
    assert fit["result"] == data and set(fit["held_out"]) == {"default", "calibrated"}
    # the same seed in another process: the same bytes
    assert siat("calibrate", *tiny, "--out", str(tmp_path / "b.json")).returncode == 0
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    # siat generate merges it, and the land uses it tunes change
    out = tmp_path / "g"
    g = siat("generate", "--region", "DE14", "--n", "7", "--controllers", str(tmp_path / "a.json"),
             "--out", str(out))
    assert g.returncode == 0, g.stderr
    report = json.loads((out / "report.json").read_text())
    assert (report["scenarios"]["baseline"]["realized_cells"]
            == report["scenarios"]["baseline"]["requested_cells"])
    # REST and SOAP users put the same two fields into the spec they send
    spec = preset_spec("DE14", n=7).model_dump(mode="json", exclude_unset=True)
    sent = parse_spec({**spec, **data})
    assert sent.intervals == merge_overrides(preset_spec("DE14", n=7), data).intervals
    assert report["id"] == generate(sent).key
    assert not np.array_equal(generate(sent).baseline.landuse,
                              generate(preset_spec("DE14", n=7)).baseline.landuse)


def test_siat_calibrate_refuses_bad_input(tmp_path):
    r = siat("calibrate", "--landcover", str(tmp_path / "none.tif"), "--out", str(tmp_path / "c.json"))
    assert r.returncode == 2 and "--landcover" in r.stderr
    r = siat("calibrate", "--landcover", str(NLCD), "--elevation", "plains=1",
             "--out", str(tmp_path / "c.json"))
    assert r.returncode == 2 and "--elevation" in r.stderr
    r = siat("calibrate", "--landcover", str(NLCD), "--elevation", "lowland=0.3",
             "--out", str(tmp_path / "c.json"))
    assert r.returncode == 2 and "--elevation" in r.stderr and "sum" in r.stderr
    r = siat("calibrate", "--landcover", str(NLCD), "--min-patch-ha", "0.01",
             "--out", str(tmp_path / "c.json"))
    assert r.returncode == 2 and "--min-patch-ha" in r.stderr
    assert not (tmp_path / "c.json").exists()
