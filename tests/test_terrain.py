"""The ADTM: spatial-network midpoint displacement, conditioned (engine.terrain), and the flow
kernels under it (engine.hydrology): network kept by the MPD, classes met, drained, same bytes."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine import hydrology, terrain
from engine.dem_metrics import depression_stats
from engine.spec import ELEVATION_CLASSES

CLASSES = tuple(ELEVATION_CLASSES)


def test_midpoint_displacement_never_changes_the_network():
    rng = np.random.default_rng(3)
    network = rng.uniform(0, 900, (9, 9))
    for n in (5, 8, 10):
        dem = terrain.midpoint_displacement(network, n, 1.0, np.random.default_rng(1))
        step = 2 ** (n - 3)
        assert dem.shape == (2**n + 1,) * 2
        np.testing.assert_array_equal(dem[::step, ::step], network.astype(np.float32))


def test_artificial_dem_reports_its_network():
    ter = terrain.artificial_dem({"hills": 1.0}, 8, 1.0, np.random.default_rng(0))
    np.testing.assert_array_equal(ter.dem[::32, ::32], ter.network)
    assert ter.dem.dtype == np.float32 and ter.routing.shape == ter.dem.shape


shares_strategy = st.lists(st.floats(0, 1), min_size=5, max_size=5).filter(lambda v: sum(v) > 0.05)


@settings(max_examples=25, deadline=None)
@given(shares_strategy, st.integers(0, 2**32), st.sampled_from([6, 8]))
def test_class_shares_as_asked_and_transitions_as_declared(values, seed, n):
    """Adjacent requested classes within 1.5 points; with empty classes between requested
    ones, the requested classes' proportions within 1.5 points and the empty ones holding the
    transition share the terrain declares."""
    shares = {c: v / sum(values) for c, v in zip(CLASSES, values)}
    shares = {c: v if v >= terrain.MIN_SHARE else 0.0 for c, v in shares.items()}
    shares = {c: v / sum(shares.values()) for c, v in shares.items()}
    ter = terrain.artificial_dem(shares, n, 1.0, np.random.default_rng(seed))
    got = terrain.class_shares(ter.dem)
    _, empty = terrain.class_targets(shares)
    requested = [c for c in CLASSES if shares[c] > 0]
    inside = sum(got[c] for c in requested)
    for c in requested:
        assert abs(got[c] / inside - shares[c]) <= 0.015, (c, got, shares)
    transition = sum(got[c] for c, e in zip(CLASSES, empty) if e)
    assert abs(transition - ter.transition_share) <= 0.015, (transition, ter.transition_share)
    outside = sum(got[c] for c, e in zip(CLASSES, empty) if shares[c] == 0 and not e)
    assert outside <= 0.015, got


@pytest.mark.parametrize("n", [6, 8])
def test_every_cell_drains_to_the_edge(n):
    for seed, shares in enumerate(({"lowland": 0.5, "hills": 0.5}, {"hills": 0.8, "alps": 0.2})):
        ter = terrain.artificial_dem(shares, n, 1.0, np.random.default_rng(seed))
        assert depression_stats(ter.dem)["share"] == 0.0
        assert depression_stats(ter.routing)["share"] == 0.0


def test_same_seed_same_bytes_other_seed_other_terrain():
    a = terrain.artificial_dem({"hills": 1.0}, 8, 1.0, np.random.default_rng(9)).dem
    b = terrain.artificial_dem({"hills": 1.0}, 8, 1.0, np.random.default_rng(9)).dem
    c = terrain.artificial_dem({"hills": 1.0}, 8, 1.0, np.random.default_rng(10)).dem
    assert a.tobytes() == b.tobytes() and a.tobytes() != c.tobytes()


def test_same_bytes_in_another_process():
    code = (
        "import hashlib, numpy as np; from engine.terrain import artificial_dem; "
        "print(hashlib.sha256(artificial_dem({'lowland': 0.3, 'hills': 0.5, 'alps': 0.2}, 7, 1.0, "
        "np.random.default_rng(4)).dem.tobytes()).hexdigest())"
    )
    here = hashlib.sha256(
        terrain.artificial_dem(
            {"lowland": 0.3, "hills": 0.5, "alps": 0.2}, 7, 1.0, np.random.default_rng(4)
        ).dem.tobytes()
    ).hexdigest()
    there = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout.strip()
    assert here == there


def test_roughness_makes_rougher_terrain():
    def mean_slope(r):
        dem = terrain.artificial_dem({"hills": 1.0}, 8, r, np.random.default_rng(4)).dem
        gy, gx = np.gradient(dem.astype(float))
        return np.hypot(gx, gy).mean()

    assert mean_slope(0.6) > mean_slope(1.4)


def test_mountains_cluster():
    """The high network nodes touch each other: one massif, not scattered peaks."""
    from scipy.ndimage import label

    net = terrain.network_elevations({"lowland": 0.7, "hills": 0.3}, np.random.default_rng(5), 8)
    high = net >= 100
    _, groups = label(high)
    assert high.sum() >= 20 and groups <= 3


def test_steep_shares_tilt_the_network_into_one_mountainside():
    """Shares that need steep ground come as one slope across the tile (contours nearly
    straight), not as scattered peaks."""
    gentle = terrain.network_elevations({"lowland": 0.5, "hills": 0.5}, np.random.default_rng(2), 8)
    steep = terrain.network_elevations(
        {"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3}, np.random.default_rng(2), 8
    )
    yy, xx = np.mgrid[0:9, 0:9]

    def fit(z):  # R² of a plane
        residual = np.linalg.lstsq(np.c_[xx.ravel(), yy.ravel(), np.ones(81)], z.ravel(), rcond=None)[1][0]
        return 1 - residual / ((z - z.mean()) ** 2).sum()

    assert fit(steep) > 0.9 and fit(steep) > fit(gentle)


def test_the_report_says_when_shares_cannot_fit():
    """11 % mountains between lowland and high mountains spans 1000 m: at 5 km no slope of
    real land holds it."""
    ter = terrain.artificial_dem(
        {"lowland": 0.35, "mountains": 0.11, "high_mountains": 0.5, "alps": 0.04},
        8,
        1.0,
        np.random.default_rng(1),
    )
    assert any("cannot fit at plausible slopes" in n and "mountains" in n for _, n in ter.notes)
    ok = terrain.artificial_dem({"lowland": 0.5, "hills": 0.5}, 8, 1.0, np.random.default_rng(1))
    assert not ok.notes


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


# --- hydrology kernels ----------------------------------------------------------------------


def _bowl(size=33):
    yy, xx = np.mgrid[0:size, 0:size] - size // 2
    return (np.hypot(yy, xx) * 2.0 + 10.0).astype(np.float32)


def test_priority_flood_fills_a_bowl_to_its_rim():
    z = np.full((9, 9), 10.0, np.float32)
    z[2:7, 2:7] = 3.0
    z[4, 8] = 8.0  # the lowest rim cell: the spill
    z[4, 7] = 9.0
    filled = hydrology.priority_flood(z, False, np.empty((0, 0), bool))
    assert np.allclose(filled[2:7, 2:7], 9.0)
    mask, depth = hydrology.depressions(z)
    assert mask.sum() == 25 and np.isclose(depth.max(), 6.0)


def test_fill_and_breach_leave_every_cell_a_way_down():
    rng = np.random.default_rng(0)
    for _ in range(3):
        z = (rng.random((40, 50)) * 10).astype(np.float32)
        for make in (
            lambda a: hydrology.fill_drained(a),
            lambda a: hydrology.breach_drained(a, np.float32(0.3)),
        ):
            a = z.copy()
            make(a)
            flow = hydrology.Flow(a, 20.0)
            pits = flow.receivers == np.arange(a.size)
            edge = np.zeros(a.shape, bool)
            edge[[0, -1], :] = edge[:, [0, -1]] = True
            assert not (pits & ~edge.ravel()).any()


def test_fill_raises_at_least_what_the_exact_fill_raises_and_leaves_slopes_alone():
    rng = np.random.default_rng(1)
    z = (rng.random((60, 60)) * 50).astype(np.float32)
    exact = hydrology.priority_flood(z, False, np.empty((0, 0), bool))
    a = z.copy()
    hydrology.fill_drained(a)
    assert np.all(a >= exact - 1e-3)
    yy, xx = np.mgrid[0:60, 0:60]
    cone = (np.minimum(np.minimum(yy, 59 - yy), np.minimum(xx, 59 - xx)) * 3.0).astype(np.float32)
    b = cone.copy()
    hydrology.fill_drained(b)
    assert np.array_equal(b, cone)  # drained already: nothing changes


def test_receiver_order_and_area():
    z = _bowl()[::-1].copy() * -1.0  # a cone: everything drains out over the edge
    flow = hydrology.Flow(z.astype(np.float32), 10.0)
    pos = np.empty(z.size, int)
    pos[flow.order] = np.arange(z.size)
    assert (pos[flow.receivers] <= pos).all()  # every cell after its receiver
    roots = flow.receivers == np.arange(z.size)
    assert np.isclose(flow.area[roots].sum(), z.size * 100.0)  # all area leaves at the roots


def test_stream_power_keeps_drainage_and_carves_channels():
    rng = np.random.default_rng(2)
    yy, xx = np.mgrid[0:65, 0:65]
    z = (yy * 2.0 + rng.random((65, 65)) * 3).astype(np.float32)
    before = z.copy()
    flow = hydrology.erode(z, 20.0, 3, 0.5, 0.5, 200.0, np.random.default_rng(0))
    assert (z <= before.max()).all() and z.mean() < before.mean()
    assert depression_stats(z)["share"] == 0.0
    area = flow.area.reshape(z.shape)[30:60]  # upslope, away from the base level
    cut = (before - z)[30:60]
    big, small = area > np.percentile(area, 95), area < np.percentile(area, 50)
    assert cut[big].mean() > cut[small].mean()  # channels cut deepest
