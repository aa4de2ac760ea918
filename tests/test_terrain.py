"""The spatial-network midpoint displacement: network kept, classes met, no spikes."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from engine import terrain
from engine.spec import ELEVATION_CLASSES

CLASSES = tuple(ELEVATION_CLASSES)


def test_midpoint_displacement_never_changes_the_network():
    rng = np.random.default_rng(3)
    network = rng.uniform(0, 900, (9, 9))
    for n in (5, 8, 10):
        dem = terrain.midpoint_displacement(network, n, 1.0, np.random.default_rng(1))
        step = 2 ** (n - 3)
        assert dem.shape == (2 ** n + 1,) * 2
        np.testing.assert_array_equal(dem[::step, ::step], network.astype(np.float32))


def test_artificial_dem_reports_its_network():
    dem, net = terrain.artificial_dem({"hills": 1.0}, 8, 1.0, np.random.default_rng(0))
    np.testing.assert_array_equal(dem[::32, ::32], net)
    assert dem.dtype == np.float32


shares_strategy = st.lists(st.floats(0, 1), min_size=5, max_size=5).filter(lambda v: sum(v) > 0.05)


@settings(max_examples=40, deadline=None)
@given(shares_strategy, st.integers(0, 2**32), st.sampled_from([6, 8]))
def test_class_shares_within_two_points(values, seed, n):
    shares = {c: v / sum(values) for c, v in zip(CLASSES, values)}
    dem, _ = terrain.artificial_dem(shares, n, 1.0, np.random.default_rng(seed))
    got = terrain.class_shares(dem)
    for c in CLASSES:
        assert abs(got[c] - shares[c]) <= 0.02, (c, got, shares)


def _residual(dem, rows, cols):
    out = []
    for r in rows:
        for c in cols:
            win = dem[r - 1:r + 2, c - 1:c + 2].astype(float)
            out.append(abs(win[1, 1] - (win.sum() - win[1, 1]) / 8))
    return np.mean(out)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_network_nodes_are_no_spikes_or_pits(seed):
    """A node stands out from its 8 neighbours no more than other coarse-lattice cells do."""
    dem, _ = terrain.artificial_dem({"lowland": 0.2, "hills": 0.5, "mountains": 0.3}, 8, 1.0,
                                    np.random.default_rng(seed))
    nodes = _residual(dem, range(32, 225, 32), range(32, 225, 32))
    lattice = _residual(dem, range(16, 241, 32), range(16, 241, 32))
    assert nodes < 1.6 * lattice + 0.5


def test_mountains_cluster():
    """The high network nodes touch each other: one massif, not scattered peaks."""
    from scipy.ndimage import label
    net = terrain.network_elevations({"lowland": 0.7, "mountains": 0.3}, np.random.default_rng(5))
    high = net >= 500
    _, groups = label(high)
    assert high.sum() >= 20 and groups <= 3


def test_same_seed_same_bytes_other_seed_other_terrain():
    a, _ = terrain.artificial_dem({"hills": 1.0}, 8, 1.0, np.random.default_rng(9))
    b, _ = terrain.artificial_dem({"hills": 1.0}, 8, 1.0, np.random.default_rng(9))
    c, _ = terrain.artificial_dem({"hills": 1.0}, 8, 1.0, np.random.default_rng(10))
    assert a.tobytes() == b.tobytes() and a.tobytes() != c.tobytes()


def test_roughness_makes_rougher_terrain():
    def mean_slope(r):
        dem, _ = terrain.artificial_dem({"hills": 1.0}, 8, r, np.random.default_rng(4))
        gy, gx = np.gradient(dem.astype(float))
        return np.hypot(gx, gy).mean()
    assert mean_slope(0.6) > mean_slope(1.4)


def test_fbm_is_a_unit_field():
    f = terrain.fbm((100, 120), 0.8, np.random.default_rng(0))
    assert f.shape == (100, 120) and f.min() == 0 and f.max() == 1


def test_report_holds_the_network_as_it_stands_in_the_dem():
    from engine.landscape import generate
    from engine.spec import preset_spec
    ls = generate(preset_spec("DE14", n=7))
    net = np.array(ls.report["elevation"]["network"])
    step = ls.report["elevation"]["network_step"]
    assert net.shape == (9, 9) and step == 16
    np.testing.assert_allclose(ls.dem[::step, ::step], net, atol=0.006)
