"""Suitability as the report defines it (Definitions 1-4, Axioms 1-3)."""
import numpy as np
import pytest
from landscapes import preset_landscape

from engine.spec import CHARACTERISTICS, DIRECTIONS, Plan, preset_spec
from engine.suitability import K, Suitability, characteristics, developing_centres, slope_degrees


def axiom_1(values, direction):
    """The linear map of a characteristic over all cells onto [0, 1/k] (min -> 1/k where less
    is better, max -> 1/k where more is better)."""
    lo, hi = values.min(), values.max()
    t = (values - lo) / (hi - lo) / K if hi > lo else np.full(values.shape, 1 / K)
    return t if direction > 0 or hi <= lo else 1 / K - t


@pytest.fixture(scope="module")
def suit():
    ls = preset_landscape("DE14")
    plan = Plan(preset_spec("DE14"))
    slope = slope_degrees(ls.dem, ls.cellsize)
    ch = characteristics(ls.dem, slope, ls.centres, ls.cellsize, np.random.default_rng(0))
    s = Suitability(ch, plan.controllers, DIRECTIONS, np.zeros(ls.dem.shape, np.float32))
    s.measure_near(ls.baseline.landuse, "near_agriculture")
    s.measure_near(ls.baseline.landuse, "near_forest")
    return s, plan


@pytest.mark.parametrize("key", ["arable_land", "forest", "water_bodies", "shrubs_herbaceous",
                                 "semi_natural_vegetation"])
def test_static_suitability_is_definition_4_over_axiom_1(suit, key):
    s, plan = suit
    w = plan.controllers[key]
    assert sum(w.values()) == pytest.approx(K)  # weights sum to k
    expected = sum(w[c] * axiom_1(s.ch.get(c, key).astype(float), DIRECTIONS[key][c])
                   for c in CHARACTERISTICS if c != "neighbours")
    got = s.static(key)
    np.testing.assert_allclose(got, expected, atol=2e-5)
    # with the best neighbour term (eight of the same use) total suitability stays in [0, 1]
    assert got.min() >= -1e-6 and got.max() + w["neighbours"] / K <= 1 + 1e-5


def test_adjacency_distances_are_measured_and_capped(suit):
    """Distance to agriculture and to forest (the report's adjacency rules), saturated at NEAR_CAP."""
    from engine.landuse import CODES
    from engine.suitability import NEAR_CAP
    s, _ = suit
    lu = preset_landscape("DE14").baseline.landuse
    forest = lu == CODES["forest"]
    assert (s.ch.near_forest[forest] == 0).all() and s.ch.near_forest.max() <= NEAR_CAP
    rr, cc = np.nonzero(forest)
    r, c = np.argwhere(~forest)[len(rr) // 3]  # one cell off forest: its distance by brute force
    d = np.hypot(rr - r, cc - c).min() * ls_cellsize()
    assert s.ch.near_forest[r, c] == pytest.approx(min(d, NEAR_CAP), rel=1e-5)


def ls_cellsize():
    return preset_landscape("DE14").cellsize


def test_distance_saturates_in_the_hinterland_and_at_the_edge(suit):
    """Suitability sees the distance to a centre capped at DISTANCE_CAP and at the distance to
    the window's edge plus EDGE_TOWN (towns lie beyond the window too)."""
    from engine.suitability import DISTANCE_CAP, EDGE_TOWN
    s, _ = suit
    seen = s.ch.get("distance", "forest")
    assert seen.max() <= DISTANCE_CAP and (seen <= s.ch.distance + 1e-3).all()
    assert (seen[0, :] <= 0.5 * ls_cellsize() + EDGE_TOWN + 1e-3).all()


def test_characteristics_are_measured_as_defined(suit):
    s, _ = suit
    ls = preset_landscape("DE14")
    r, c = ls.centres[0]
    assert s.ch.distance[r, c] == 0 and s.ch.height_difference[r, c] == 0
    # distance to the nearest centre, in metres
    rr, cc = np.mgrid[0:ls.shape[0], 0:ls.shape[1]]
    d = np.min([np.hypot(rr - cr, cc - ccc) for cr, ccc in ls.centres], axis=0) * ls.cellsize
    np.testing.assert_allclose(s.ch.distance, d, rtol=1e-5, atol=1e-3)
    assert 0 <= s.ch.slope.min() and s.ch.slope.max() < 90


def test_slope_of_a_plane():
    x = np.arange(20, dtype=np.float32)
    dem = np.tile(x * 20 * np.tan(np.radians(30)), (20, 1))  # 30 degrees towards the east
    assert slope_degrees(dem, 20.0)[5:15, 5:15] == pytest.approx(30, abs=1e-3)


def test_centres_inside_the_isoline_range_and_apart():
    ls = preset_landscape("DE14")
    slope = slope_degrees(ls.dem, 20.0)
    lo, hi = 400.0, 600.0
    centres, notes = developing_centres(ls.dem, slope, 4, (lo, hi), np.random.default_rng(3))
    assert not notes and len(centres) == 4
    z = ls.dem[centres[:, 0], centres[:, 1]]
    assert ((z >= lo) & (z <= hi)).all()
    gaps = [np.hypot(*(a - b)) for i, a in enumerate(centres) for b in centres[i + 1:]]
    assert min(gaps) > 20


@pytest.mark.parametrize("sampling", [1.0, 20.0, 25.0, 12.5])
def test_distance_to_is_scipys_edt_bit_for_bit(sampling):
    """The numba distance transform replaces scipy's in the placement: same float64 bytes, on
    scattered, sparse, striped and patchy masks (12.5 m goes to scipy itself)."""
    from scipy.ndimage import distance_transform_edt, gaussian_filter

    from engine.suitability import distance_to
    rng = np.random.default_rng(4)
    masks = [rng.random((rows, cols)) > frac
             for rows, cols in ((1, 1), (1, 40), (40, 1), (33, 57), (129, 129)) for frac in (0.5, 0.02)]
    few = np.ones((97, 61), bool)
    few[[3, 50, 90], [60, 0, 30]] = False
    stripe = np.ones((40, 70), bool)
    stripe[:, 20] = False
    f = gaussian_filter(rng.random((257, 257)), 6)
    for bg in masks + [few, stripe, f < np.quantile(f, 0.6)]:
        ref = distance_transform_edt(bg, sampling=None if sampling == 1.0 else sampling)
        assert distance_to(bg, sampling).tobytes() == ref.tobytes()
