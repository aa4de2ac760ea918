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
    return Suitability(ch, plan.controllers, DIRECTIONS, np.zeros(ls.dem.shape, np.float32)), plan


@pytest.mark.parametrize("key", ["arable_land", "forest", "water_bodies", "shrubs_herbaceous"])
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
