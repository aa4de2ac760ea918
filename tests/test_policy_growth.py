"""Policy growth at existing edges (issue 10 item 4): a growing land use extends its own patches,
by conversion chains where needed, within twice the sum of the decreases; minimal mode changes
exactly the decreases; a share printed as in the baseline moves no cell; new towns stay near
towns, below the tree line and off steep ground; new water lies low; roads never change."""
import functools

import numpy as np
import pytest
from landscapes import PRESETS
from scipy.ndimage import binary_dilation, distance_transform_edt, label, minimum_filter

from engine.landscape import generate
from engine.landuse import CODES, KEYS
from engine.policy import derive_policy
from engine.spec import DIRECTIONS, Plan, parse_spec, preset_spec
from engine.suitability import Suitability, characteristics, slope_degrees

ALPINE = {"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3}
ORDER = ("artificial_surfaces", "arable_land", "permanent_crops", "pastures", "forest",
         "shrubs_herbaceous", "semi_natural_vegetation", "open_spaces", "water_bodies")


def _shares(*values):
    return dict(zip(ORDER, values))


#: Invented specs (percentages as a table prints them): name -> (elevation, baseline, policy).
INVENTED = {
    # towns grow into the arable land around them, which gives way
    "lowland_towns_grow": ({"lowland": 0.7, "hills": 0.3},
                           _shares(4.0, 45.0, 2.0, 15.0, 20.0, 5.0, 3.0, 1.0, 5.0),
                           _shares(5.0, 44.2, 2.0, 14.6, 20.4, 5.0, 3.0, 0.8, 5.0)),
    # pastures decrease, arable grows a little: towns and forest reach it by chains
    "hills_forest_and_towns_grow": ({"lowland": 0.1, "hills": 0.7, "mountains": 0.2},
                                    _shares(3.0, 30.0, 1.5, 25.0, 30.0, 5.0, 2.0, 0.5, 3.0),
                                    _shares(3.5, 30.4, 1.5, 23.0, 31.1, 5.0, 2.0, 0.5, 3.0)),
    # the alpine composition: towns shrink, forest and shrubs grow
    "alpine_towns_shrink": (ALPINE,
                            _shares(2.5, 1.0, 0.0, 20.0, 37.0, 5.0, 3.0, 30.0, 1.5),
                            _shares(2.0, 1.0, 0.0, 19.0, 38.0, 5.5, 3.0, 30.0, 1.5)),
    # tiny shares (0.5-2 %): towns and permanent crops grow from very little, water shrinks
    "tiny_shares": ({"lowland": 0.5, "hills": 0.5},
                    _shares(1.0, 40.0, 0.5, 20.0, 30.0, 2.0, 1.5, 0.5, 4.5),
                    _shares(1.8, 39.0, 1.2, 19.6, 30.4, 2.0, 1.5, 0.5, 4.0)),
    # more water: it widens the rivers, on low ground
    "lowland_water_grows": ({"lowland": 0.6, "hills": 0.4},
                            _shares(5.0, 52.0, 1.0, 20.0, 15.0, 3.0, 2.0, 0.0, 2.0),
                            _shares(5.0, 50.5, 1.0, 20.0, 15.5, 3.0, 2.0, 0.0, 3.0)),
}
CASES = [f"preset:{p}" for p in PRESETS] + sorted(INVENTED)


def _spec(case: str, mode: str):
    if case.startswith("preset:"):
        data = preset_spec(case.split(":")[1], seed=1, n=8).model_dump(mode="json", exclude_none=True)
    else:
        elevation, base, policy = INVENTED[case]
        data = {"region": "T", "n": 8, "seed": 4, "elevation": elevation, "tree_line": 2000,
                "scenarios": {"baseline": base, "P": policy}}
    return parse_spec({**data, "policy_mode": mode})


@functools.cache
def landscape(case: str, mode: str = "plausible"):
    return generate(_spec(case, mode))


def _held(ls, name):
    printed = ls.spec.scenarios
    return [k for k in KEYS if printed[name][k] == printed["baseline"][k]]


#: Growth the touching ring can hold: a land use growing by more than this share of its cells
#: (a town doubling) must grow beyond the cells touching its patches; its new cells are then
#: checked to join those patches (8-connected) instead.
MODEST = 0.15


def _growth(ls, name):
    """(new cells of land uses growing modestly from baseline patches, those touching their
    baseline patches (8-neighbourhood), new cells of every land use growing from baseline
    patches, those 8-connected to them, new artificial cells' distances (m) to the nearest
    baseline town cell)."""
    base, lu = ls.baseline.landuse, ls.scenarios[name].landuse
    modest = touching = grown = joined = 0
    eight = np.ones((3, 3), bool)
    for k in KEYS:
        code = CODES[k]
        mine = base == code
        gain = int((lu == code).sum() - mine.sum())
        if gain > 0 and mine.any():
            new = (lu == code) & ~mine
            grown += int(new.sum())
            patches, _ = label(lu == code, eight)
            joined += int(np.isin(patches[new], np.unique(patches[mine])).sum())
            if gain <= MODEST * mine.sum():
                modest += int(new.sum())
                touching += int((new & binary_dilation(mine, eight)).sum())
    town = base == CODES["artificial_surfaces"]
    new_art = (lu == CODES["artificial_surfaces"]) & ~town
    dist = distance_transform_edt(~town)[new_art] * ls.cellsize if town.any() else np.empty(0)
    return modest, touching, grown, joined, dist


@pytest.mark.parametrize("case", CASES)
def test_growing_land_uses_extend_their_own_patches(case):
    ls = landscape(case)
    checked = 0
    for name in ls.policies:
        modest, touching, grown, joined, dist = _growth(ls, name)
        if modest:
            checked += 1
            assert touching >= 0.8 * modest, (name, touching, modest)
        assert joined >= 0.8 * grown, (name, joined, grown)
        assert (dist <= 200).all(), (name, np.percentile(dist, [50, 90, 100]) if dist.size else None)
    if case in ("lowland_towns_grow", "hills_forest_and_towns_grow", "lowland_water_grows", "preset:DE14"):
        assert checked, "the case is meant to grow land uses modestly from their patches"


@pytest.mark.parametrize("mode", ["plausible", "minimal"])
@pytest.mark.parametrize("case", CASES)
def test_changes_bounded_shares_exact_printed_shares_held(case, mode):
    ls = landscape(case, mode)
    base = ls.baseline
    for name in ls.policies:
        sc = ls.scenarios[name]
        assert sc.realized_cells == sc.requested_cells
        decrease = sum(max(0, base.realized_cells[k] - sc.realized_cells[k]) for k in KEYS)
        changed = int(np.count_nonzero(sc.landuse != base.landuse))
        if mode == "minimal":
            assert changed == decrease
        else:
            assert decrease <= changed <= 2 * decrease
        for k in _held(ls, name):  # printed as in the baseline: not a cell moves
            assert np.array_equal(base.landuse == CODES[k], sc.landuse == CODES[k]), k
        # the transitions are the changed cells
        assert sum(n for to in sc.transitions.values() for n in to.values()) == changed


def test_chains_do_happen_and_are_recorded():
    """Pastures give way, towns and forest grow at their edges through arable land, which
    regrows on released pasture: arable loses and gains cells, and the transitions say so."""
    sc = landscape("hills_forest_and_towns_grow").scenarios["P"]
    t = sc.transitions
    assert sum(t.get("arable_land", {}).values()) > 0 and sum(v.get("arable_land", 0) for v in t.values()) > 0
    assert t["pastures"].get("arable_land", 0) > 0


@pytest.mark.parametrize("mode", ["plausible", "minimal"])
@pytest.mark.parametrize("case", CASES)
def test_new_towns_on_buildable_ground_new_water_low(case, mode):
    ls = landscape(case, mode)
    base = ls.baseline.landuse
    slope = slope_degrees(ls.dem, ls.cellsize)
    low = ls.dem - minimum_filter(ls.dem, size=51, mode="nearest")  # above the lowest within 500 m
    for name in ls.policies:
        lu = ls.scenarios[name].landuse
        art = CODES["artificial_surfaces"]
        new_art = (lu == art) & (base != art)
        assert not (new_art & (ls.dem > ls.tree_line)).any()
        assert not (new_art & (slope > 25)).any()
        new_water = (lu == CODES["water_bodies"]) & (base != CODES["water_bodies"])
        if new_water.any():
            assert np.percentile(low[new_water], 90) <= 30
    if case == "lowland_water_grows":
        assert new_water.sum() > 500


def test_roads_never_change():
    """Cells the baseline holds as roads stay as they are, even where towns shrink."""
    ls = landscape("alpine_towns_shrink")
    spec = ls.spec
    plan = Plan(spec, cellsize=ls.cellsize)
    slope = slope_degrees(ls.dem, ls.cellsize)
    ch = characteristics(ls.dem, slope, ls.centres, ls.cellsize, np.random.default_rng(0))
    suit = Suitability(ch, plan.controllers, DIRECTIONS, np.zeros(ls.dem.shape, np.float32))
    base = ls.baseline.landuse
    town = base == CODES["artificial_surfaces"]
    keep = town & (np.arange(base.size).reshape(base.shape) % 3 == 0)  # a third of the town: "roads"
    counts = ls.scenarios["P"].requested_cells
    for mode in ("plausible", "minimal"):
        lu, _, _ = derive_policy(base, counts, suit, plan, np.random.default_rng(1), "P", [], mode=mode,
                                 keep=keep)
        assert (lu[keep] == base[keep]).all()
        assert {k: int((lu == CODES[k]).sum()) for k in KEYS} == counts
        lost = town & (lu != base)
        assert lost.sum() == town.sum() - counts["artificial_surfaces"] > 0
