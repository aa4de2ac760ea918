"""Terrain that drains like real land (issue 9), checked as the issue says: on the four presets,
on the issue's mixes and on random mixes, at n = 8 and n = 10, with the same measures taken on
real DEMs (Big Tujunga, SRTM; benchmarks/reference_dems.py)."""

import functools
import hashlib
import subprocess
import sys

import numpy as np
import pytest
from scipy.ndimage import label

from benchmarks.reference_dems import bigtujunga, reference_dir, windows
from engine import dem_metrics, terrain
from engine.landscape import generate
from engine.landuse import CODES
from engine.spec import ELEVATION_CLASSES, parse_spec, preset_spec
from engine.suitability import slope_degrees

CLASSES = tuple(ELEVATION_CLASSES)
BASE = {
    "arable_land": 0.3,
    "artificial_surfaces": 0.05,
    "forest": 0.38,
    "open_spaces": 0.02,
    "pastures": 0.2,
    "permanent_crops": 0.0,
    "semi_natural_vegetation": 0.03,
    "shrubs_herbaceous": 0.0,
    "water_bodies": 0.02,
}
MIXES = {
    "hills+alps": {"hills": 0.87, "alps": 0.13},  # the wall mixes
    "lowland+high": {"lowland": 0.6, "high_mountains": 0.4},
    "alpine": {"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3},
    "DE14-like": {"lowland": 0.1, "hills": 0.7, "mountains": 0.2},
}
PRESETS = ("RO024", "MT00", "DE14", "SE061")


def random_mix(i: int) -> dict[str, float]:
    """Random elevation mixes: each class present with probability 0.6, random weights."""
    r = np.random.default_rng(7000 + i)
    v = r.random(5) * (r.random(5) < 0.6)
    if v.sum() == 0:
        v[r.integers(5)] = 1.0
    return {c: round(float(x / v.sum()), 4) for c, x in zip(CLASSES, v)}


CASES = (
    [(p, 8) for p in PRESETS]
    + [(m, 8) for m in MIXES]
    + [(f"random{i}", 8) for i in range(6)]
    + [(p, 10) for p in PRESETS]
    + [(m, 10) for m in MIXES]
    + [(f"random{i}", 10) for i in range(2)]
)


HILLS = [("DE14-like", 8), ("DE14-like", 10), ("DE14", 8), ("DE14", 10)]


def spec_of(name: str, n: int):
    if name in PRESETS:
        return preset_spec(name, n=n)
    shares = MIXES.get(name) or random_mix(int(name.removeprefix("random")))
    total = sum(shares.values())
    elevation = {c: shares.get(c, 0.0) / total for c in CLASSES}
    return parse_spec(
        {"region": "X", "n": n, "seed": 11, "elevation": elevation, "scenarios": {"baseline": BASE}}
    )


@functools.cache
def case(name: str, n: int):
    """(landscape, its measures), generated once per session."""
    ls = generate(spec_of(name, n))
    water = ls.baseline.landuse == CODES["water_bodies"]
    m = dem_metrics.terrain_metrics(
        ls.dem, ls.cellsize, water=water, step=2 ** (n - 3), lakes=ls.water.lakes > 0
    )
    return ls, water, m


def ids(cases):
    return [f"{name}-n{n}" for name, n in cases]


def cannot_fit(ls) -> bool:
    return any("cannot fit at plausible slopes" in note for note in ls.report["notes"])


@pytest.mark.parametrize("name,n", CASES, ids=ids(CASES))
def test_few_cells_steeper_than_60_degrees(name, n):
    ls, _, m = case(name, n)
    asked = spec_of(name, n).elevation.alps
    if asked >= 0.2 or cannot_fit(ls):
        pytest.skip("alps >= 0.2, or the report says the shares cannot fit at plausible slopes")
    assert m["slope_over_60"] <= 0.005


@pytest.mark.parametrize("name,n", CASES, ids=ids(CASES))
def test_an_empty_class_between_requested_ones_is_a_transition_not_a_wall(name, n):
    ls, _, _ = case(name, n)
    shares = spec_of(name, n).elevation.model_dump()
    _, empty = terrain.class_targets(shares)
    if not empty.any():
        pytest.skip("no empty class between requested ones")
    slope = slope_degrees(ls.dem, ls.cellsize)
    for c, e in zip(CLASSES, empty):
        if e:
            lo, hi = ELEVATION_CLASSES[c]
            band = (ls.dem >= lo) & (ls.dem < hi)
            assert band.mean() > 0.01 and np.median(slope[band]) <= 45.0, c


@pytest.mark.parametrize("name,n", CASES, ids=ids(CASES))
def test_no_closed_depressions_but_lakes(name, n):
    ls, water, m = case(name, n)
    assert m["depression_share"] <= 0.01 and m["depression_depth"] <= 3.0
    assert ls.report["terrain"]["closed_depression_share"] == pytest.approx(m["depression_share"], abs=1e-6)


NAMED = [c for c in CASES if not c[0].startswith("random")]


@pytest.mark.parametrize("name,n", NAMED, ids=ids(NAMED))
def test_drainage_area_exceedance_exponent_of_a_river_network(name, n):
    _, _, m = case(name, n)
    assert 0.45 <= m["exceedance_exponent"] <= 0.62


def test_drainage_area_exceedance_exponent_of_random_mixes_as_spread_as_real_land():
    """Random mixes: real 5 km windows of one range hold 6 % outside 0.45-0.62 (Big Tujunga:
    0.43-0.66); random tiles: at most a quarter outside it, none outside 0.40-0.67."""
    betas = [case(name, n)[2]["exceedance_exponent"] for name, n in CASES if name.startswith("random")]
    outside = sum(not 0.45 <= b <= 0.62 for b in betas)
    assert outside <= len(betas) // 4 and all(0.40 <= b <= 0.67 for b in betas), betas


@pytest.mark.parametrize("n", [8, 10])
def test_the_alpine_mix_is_as_steep_as_real_mountains_not_steeper(n):
    _, _, m = case("alpine", n)
    assert m["slope_median"] <= 35.0 and m["slope_p90"] <= 50.0


@pytest.mark.parametrize("name,n", HILLS, ids=ids(HILLS))
def test_a_hill_mix_is_gentle(name, n):
    _, _, m = case(name, n)
    assert m["slope_median"] <= 12.0


@pytest.mark.parametrize("name,n", CASES, ids=ids(CASES))
def test_lakes_are_level(name, n):
    ls, _, _ = case(name, n)
    for k, lake in enumerate(ls.report["terrain"]["lakes"], start=1):
        cells = ls.dem[ls.water.lakes == k]
        assert cells.size == lake["cells"] and float(cells.max() - cells.min()) <= 0.5
        assert float(cells.max()) == pytest.approx(lake["level_m"], abs=0.01)


def _longest_extent_km(mask: np.ndarray, cellsize: float) -> float:
    """Length of a connected water body as a user would measure it: the longest of the
    shortest 8-connected paths inside it (two breadth-first passes)."""
    from collections import deque

    cells = set(zip(*np.nonzero(mask)))

    def farthest(start):
        dist = {start: 0.0}
        q = deque([start])
        far = start
        while q:
            r, c = q.popleft()
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    nb = (r + dr, c + dc)
                    if nb in cells and nb not in dist:
                        dist[nb] = dist[(r, c)] + (1.4142 if dr and dc else 1.0)
                        q.append(nb)
                        if dist[nb] > dist[far]:
                            far = nb
        return far, dist[far]

    a, _ = farthest(next(iter(cells)))
    _, d = farthest(a)
    return d * cellsize / 1000.0


@pytest.mark.parametrize("name,n", CASES, ids=ids(CASES))
def test_water_of_a_percent_in_relief_includes_a_river_of_a_kilometre(name, n):
    ls, water, _ = case(name, n)
    if water.mean() < 0.01 or float(ls.dem.max() - ls.dem.min()) < 300:
        pytest.skip("water under 1 % or relief under 300 m")
    river = ls.water.river
    labels, k = label(river, structure=np.ones((3, 3)))
    longest = max(_longest_extent_km(labels == i, ls.cellsize) for i in range(1, k + 1))
    assert longest >= 1.0
    assert ls.report["terrain"]["main_river_km"] >= 1.0


@pytest.mark.parametrize("name,n", CASES, ids=ids(CASES))
def test_water_share_exact_rivers_connected_to_the_edge(name, n):
    ls, water, _ = case(name, n)
    assert int(water.sum()) == ls.baseline.requested_cells["water_bodies"]
    assert not (ls.water.river & (ls.water.lakes > 0)).any()
    if ls.water.river.any():  # the river network reaches the grid's edge or a lake
        labels, k = label(water, structure=np.ones((3, 3)))
        edge = np.zeros(water.shape, bool)
        edge[[0, -1], :] = edge[:, [0, -1]] = True
        for i in range(1, k + 1):
            body = labels == i
            assert (body & edge).any() or (body & (ls.water.lakes > 0)).any()


@pytest.mark.parametrize("name,n", CASES, ids=ids(CASES))
def test_elevation_class_shares(name, n):
    ls, _, _ = case(name, n)
    shares = spec_of(name, n).elevation.model_dump()
    got = terrain.class_shares(ls.dem)
    _, empty = terrain.class_targets(shares)
    requested = [c for c in CLASSES if shares[c] > 0]
    if not empty.any():
        for c in CLASSES:
            assert abs(got[c] - shares[c]) <= 0.015, (c, got)
        return
    inside = sum(got[c] for c in requested)
    for c in requested:
        assert abs(got[c] / inside - shares[c]) <= 0.015, (c, got)
    transition = sum(got[c] for c, e in zip(CLASSES, empty) if e)
    assert abs(transition - ls.report["terrain"]["transition_share"]) <= 0.015
    assert any("transition" in note for note in ls.report["notes"])


@pytest.mark.parametrize("name,n", CASES, ids=ids(CASES))
def test_no_lattice_artefacts_in_a_tile(name, n):
    ls, _, m = case(name, n)
    assert m["row_parity"] <= 0.05  # diamond-square's every-other-row roughness: gone
    if not cannot_fit(ls):  # a cliff the shares force dominates the gradient directions
        assert m["grain"] <= 0.10  # no preferred axis or diagonal (real DEMs: <= 0.08)


def test_network_nodes_are_no_outliers():
    """Median roughness at the 9 x 9 network nodes over that of all cells, per tile: a few
    dozen nodes make it noisy (real windows: 0.6-1.4), so over all tiles: the old generator's
    were 1.7-2.7 in every tile."""
    ratios = [case(name, n)[2]["node_roughness"] for name, n in CASES if n == 8]
    assert np.median(ratios) <= 1.3 and max(ratios) <= 2.0


def test_same_bytes_in_another_process():
    ls, _, _ = case("hills+alps", 8)
    here = hashlib.sha256(ls.dem.tobytes() + ls.baseline.landuse.tobytes()).hexdigest()
    code = (
        "import hashlib, sys; sys.path.insert(0, 'tests'); from test_terrain_realism import spec_of; "
        "from engine.landscape import generate; ls = generate(spec_of('hills+alps', 8)); "
        "print(hashlib.sha256(ls.dem.tobytes() + ls.baseline.landuse.tobytes()).hexdigest())"
    )
    there = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout.strip()
    assert here == there


# --- the same measures on real DEMs ---------------------------------------------------------


@pytest.fixture(scope="module")
def real():
    if reference_dir() is None:
        pytest.skip("no reference data (../shared/data/reference or SIAT_REFERENCE_DATA)")
    return [dem_metrics.terrain_metrics(w, 20.0, step=32) for w in windows(bigtujunga(20.0))]


def test_real_dems_pass_the_checks_generated_terrain_must_pass(real):
    """The measures are those of real land: Big Tujunga's windows drain (almost), their
    exceedance exponent is a river network's, they have no lattice."""
    med = {k: float(np.median([m[k] for m in real])) for k in real[0]}
    assert med["depression_share"] <= 0.01 and 0.45 <= med["exceedance_exponent"] <= 0.62
    assert max(m["row_parity"] for m in real) <= 0.05 and max(m["grain"] for m in real) <= 0.10
    assert 18 <= med["slope_median"] <= 26  # README: 22 deg


def test_generated_mountains_look_like_real_ones(real):
    """A generated steep tile against Big Tujunga (900 m relief per 5 km window): within its
    ranges of drainage and no steeper than it where the relief is alike."""
    lo_b = min(m["exceedance_exponent"] for m in real)
    hi_b = max(m["exceedance_exponent"] for m in real)
    for name in ("DE14", "SE061", "alpine"):
        _, _, m = case(name, 8)
        assert lo_b - 0.05 <= m["exceedance_exponent"] <= hi_b + 0.05, name
        assert m["row_parity"] <= 2 * max(r["row_parity"] for r in real) + 0.02
