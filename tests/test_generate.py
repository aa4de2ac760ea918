"""Baseline and policy cases: exact shares, only decreases lose cells, patches not pepper."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from landscapes import PRESETS, count_neighbours, preset_landscape

from engine.landscape import generate
from engine.landuse import CODES, KEYS
from engine.spec import parse_spec


def counts(lu):
    return {k: int(np.count_nonzero(lu == CODES[k])) for k in KEYS}


@pytest.mark.parametrize("region", PRESETS)
def test_presets_meet_every_share_to_the_cell(region):
    ls = preset_landscape(region)
    cells = ls.dem.size
    for name, sc in ls.scenarios.items():
        assert counts(sc.landuse) == sc.requested_cells == sc.realized_cells
        assert sum(sc.requested_cells.values()) == cells
        shares = ls.report["scenarios"][name]["requested_shares"]
        # a share printed as in the baseline keeps the baseline's cells; the others share the rest
        printed = ls.spec.scenarios
        held = [k for k in KEYS if name != "baseline" and printed[name][k] == printed["baseline"][k]]
        for k in held:
            assert sc.requested_cells[k] == ls.baseline.requested_cells[k]
        rest = [k for k in KEYS if k not in held]
        left = cells - sum(sc.requested_cells[k] for k in held)
        total = sum(shares[k] for k in rest)
        for k in rest:  # largest remainder: within one cell of share * cells
            assert abs(sc.requested_cells[k] - shares[k] / total * left) < 1


def _policy_checks(ls):
    base = ls.baseline
    minimal = ls.spec.policy_mode == "minimal"
    for name in ls.policies:
        sc = ls.scenarios[name]
        delta = {k: sc.requested_cells[k] - base.requested_cells[k] for k in KEYS}
        changed = sc.landuse != base.landuse
        decrease = sum(-d for d in delta.values() if d < 0)
        # minimal: changed cells = the sum of the decreases; plausible: chains at most double it
        assert changed.sum() == decrease if minimal else decrease <= changed.sum() <= 2 * decrease
        for k in KEYS:
            code = CODES[k]
            lost = np.count_nonzero((base.landuse == code) & changed)
            gained = np.count_nonzero((sc.landuse == code) & changed)
            assert gained - lost == delta[k], k
            if minimal or delta[k] == 0:  # only decreases lose cells, only increases gain
                assert lost == max(0, -delta[k]) and gained == max(0, delta[k]), k
        # the changes grid and the transitions say the same
        assert np.array_equal(sc.changes > 0, changed)
        np.testing.assert_array_equal(sc.changes[changed], base.landuse[changed] * 10 + sc.landuse[changed])
        total = sum(n for to in sc.transitions.values() for n in to.values())
        assert total == changed.sum()


@pytest.mark.parametrize("region", PRESETS)
def test_presets_policy_changes_only_what_the_policy_changes(region):
    _policy_checks(preset_landscape(region))


def test_abandoned_arable_becomes_shrubs_in_de14():
    """The report's figure 12: in DE14's policy case arable land is taken by shrubs."""
    t = preset_landscape("DE14").scenarios["CAP209"].transitions
    assert (t["arable_land"]["shrubs_herbaceous"]
            == preset_landscape("DE14").scenarios["CAP209"].requested_cells["shrubs_herbaceous"])


def test_rule_breaks_are_warnings_and_shares_still_met():
    """SE061's policy shrinks forest and artificial surfaces against the report's rules."""
    ls = preset_landscape("SE061")
    warnings = " ".join(ls.report["warnings"])
    assert "forest" in warnings and "artificial_surfaces" in warnings
    sc = ls.scenarios["CAP209"]
    assert sc.realized_cells == sc.requested_cells


@pytest.mark.parametrize("region", PRESETS)
def test_patches_not_salt_and_pepper(region):
    lu = preset_landscape(region).baseline.landuse
    for code in np.unique(lu):
        mine = lu == code
        lonely = mine & (count_neighbours(lu, code) == 0)
        assert lonely.sum() <= max(2, 0.01 * mine.sum()), (code, int(lonely.sum()))
    # most cells sit inside their patch
    same = np.zeros(lu.shape, bool)
    for code in np.unique(lu):
        same |= (lu == code) & (count_neighbours(lu, code) >= 5)
    assert same.mean() > 0.8


def test_water_on_low_ground_forest_below_tree_line():
    ls = preset_landscape("SE061")
    lu, dem = ls.baseline.landuse, ls.dem
    assert dem[lu == CODES["water_bodies"]].mean() < np.percentile(dem, 30)
    assert dem[lu == CODES["forest"]].max() <= ls.tree_line


def test_open_spaces_above_tree_line():
    data = {"region": "ALP", "n": 7, "seed": 3, "tree_line": 2000,
            "elevation": {"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3},
            "scenarios": {"baseline": {"forest": 30, "open_spaces": 25, "pastures": 25,
                                       "shrubs_herbaceous": 10, "artificial_surfaces": 3, "arable_land": 4,
                                       "water_bodies": 1, "permanent_crops": 0,
                                       "semi_natural_vegetation": 2}}}
    ls = generate(parse_spec(data))
    lu, dem = ls.baseline.landuse, ls.dem
    open_z = dem[lu == CODES["open_spaces"]]
    assert (open_z > 2000).mean() > 0.9
    assert dem[lu == CODES["forest"]].max() <= 2000


def test_same_spec_same_bytes_two_policies_same_map():
    a = generate(parse_spec(_spec([0.3] + [0.7 / 8] * 8, seed=5)))
    b = generate(parse_spec(_spec([0.3] + [0.7 / 8] * 8, seed=5)))
    assert a.dem.tobytes() == b.dem.tobytes()
    for name in a.scenarios:
        assert a.scenarios[name].landuse.tobytes() == b.scenarios[name].landuse.tobytes()
    ro = preset_landscape("RO024")  # CAP209 and CAP219 ask the same
    assert np.array_equal(ro.scenarios["CAP209"].landuse, ro.scenarios["CAP219"].landuse)


def _spec(base, policy=None, seed=0, n=6, mode="plausible"):
    sc = {"baseline": dict(zip(KEYS, base))}
    if policy is not None:
        sc["P1"] = dict(zip(KEYS, policy))
    return {"region": "T", "n": n, "seed": seed, "elevation": {"lowland": 0.4, "hills": 0.6},
            "scenarios": sc, "policy_mode": mode}


share_vectors = st.lists(st.floats(0, 1), min_size=9, max_size=9).filter(lambda v: sum(v) > 0.1).map(
    lambda v: [x / sum(v) for x in v])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(share_vectors, share_vectors, st.integers(0, 10**6), st.sampled_from([5, 6, 7]),
       st.sampled_from(["plausible", "minimal"]))
def test_any_valid_spec_meets_shares_exactly(base, policy, seed, n, mode):
    ls = generate(parse_spec(_spec(base, policy, seed, n, mode)))
    for sc in ls.scenarios.values():
        assert counts(sc.landuse) == sc.requested_cells
    _policy_checks(ls)


def test_sub_land_uses_inside_their_land_use():
    ha = {"soft_wheat": 900, "barley": 300, "grain_maize": 300, "gras_and_grazings": 600, "wine": 100,
          "conifer": 800, "broadleaved": 400, "mixed_forest": 200, "artificial_surfaces": 200,
          "water_bodies": 50}
    data = {"region": "HA", "n": 7, "seed": 2, "elevation": {"hills": 1.0},
            "scenarios": {"baseline": ha}}
    ls = generate(parse_spec(data))
    sc = ls.baseline
    assert np.array_equal(sc.sub // 100, sc.landuse)  # every sub code is inside its parent
    subs = ls.report["scenarios"]["baseline"]["sub_cells"]
    arable = sc.realized_cells["arable_land"]
    assert subs["soft_wheat"] + subs["barley"] + subs["grain_maize"] == arable
    assert abs(subs["soft_wheat"] - arable * 900 / 1500) <= 1
    forest = sc.landuse == CODES["forest"]
    conifer = sc.sub == 502
    assert ls.dem[conifer].mean() > ls.dem[forest & (sc.sub == 501)].mean()  # conifers higher


@pytest.mark.parametrize("policy", [
    {"soft_wheat": 700, "conifer": 1000},                              # land use changes: wheat to conifer
    {"soft_wheat": 1100, "grain_maize": 100, "conifer": 400, "broadleaved": 800},  # only the mix changes
])
def test_a_policy_changes_sub_land_uses_on_the_fewest_cells(policy):
    """A cell the policy leaves in its land use keeps its crop or forest type unless the policy's
    sub-shares leave no room for it: no assignment could keep more (per land use and type, at
    most min(cells that had it, cells the policy gives it))."""
    ha = {"soft_wheat": 900, "barley": 300, "grain_maize": 300, "gras_and_grazings": 600,
          "conifer": 800, "broadleaved": 400, "mixed_forest": 200, "artificial_surfaces": 200,
          "water_bodies": 50}
    data = {"region": "HA", "n": 7, "seed": 5, "elevation": {"hills": 1.0},
            "scenarios": {"baseline": ha, "P": {**ha, **policy}}}
    ls = generate(parse_spec(data))
    base, pol = ls.baseline, ls.scenarios["P"]
    stay = base.landuse == pol.landuse
    wanted = ls.report["scenarios"]["P"]["sub_cells"]
    from engine.landuse import SUB_BY_KEY
    keepable = 0
    for key in KEYS:
        staying = stay & (pol.landuse == CODES[key])
        for sub_key, cells in wanted.items():
            code = SUB_BY_KEY[sub_key].code
            if code // 100 == CODES[key]:
                keepable += min(int(np.count_nonzero(staying & (base.sub == code))), cells)
    kept = int(np.count_nonzero(stay & (base.sub == pol.sub)))
    assert kept == keepable
    assert kept < int(np.count_nonzero(stay))  # the case does move some types (else it tests nothing)


def test_first_by_key_is_what_a_stable_sort_puts_first():
    """The river's cells (engine.water.first_by_key): the set a stable sort of -key puts
    first, ties (zeros, lakes' -1, equal keys) to the lower index."""
    from engine.water import first_by_key
    rng = np.random.default_rng(8)
    for _ in range(200):
        n = int(rng.integers(1, 500))
        key = np.round(rng.normal(size=n), 1) * (rng.random(n) < 0.7)
        key[rng.random(n) < 0.1] = -1.0
        for count in (0, 1, int(rng.integers(0, n + 1)), n, n + 3):
            ref = np.zeros(n, bool)
            ref[np.argsort(-key, kind="stable")[:count]] = True
            got = np.zeros(n, bool)
            got[first_by_key(key, count)] = True
            assert np.array_equal(got, ref)
