"""Roads (issue 10 item 5): the developing centres joined over low slopes, inside the artificial
share, as sub-land-use road_network (CLC 122), kept by the policy cases, drawn as roads."""
import functools

import numpy as np
import pytest
from landscapes import PRESETS, preset_landscape
from scipy import ndimage

from engine.landscape import generate
from engine.landuse import CODES, KEYS, ROAD_CODE, SUB_BY_CODE
from engine.roads import MAX_SHARE, MAX_SLOPE, lay_roads
from engine.spec import parse_spec
from engine.suitability import slope_degrees

SHARES = dict(artificial_surfaces=0.06, arable_land=0.35, permanent_crops=0.02, pastures=0.2, forest=0.25,
              shrubs_herbaceous=0.04, semi_natural_vegetation=0.03, open_spaces=0.02, water_bodies=0.03)
ALPINE = dict(forest=0.37, open_spaces=0.30, pastures=0.20, shrubs_herbaceous=0.05,
              semi_natural_vegetation=0.03, artificial_surfaces=0.025, arable_land=0.01, water_bodies=0.01,
              permanent_crops=0.005)
TINY = {**SHARES, "artificial_surfaces": 0.005, "arable_land": 0.405}
INVENTED = {
    "lowland": ({"lowland": 1.0}, SHARES, 3),
    "hills": ({"lowland": 0.3, "hills": 0.7}, SHARES, 4),
    "mountains": ({"hills": 0.4, "mountains": 0.6}, SHARES, 5),
    "alpine": ({"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3}, ALPINE, 6),
    "alpine_villages": ({"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3},
                        {**ALPINE, "artificial_surfaces": 0.06, "open_spaces": 0.265}, 3),
    "tiny": ({"lowland": 0.5, "hills": 0.5}, TINY, 7),
    "many_towns": ({"lowland": 0.6, "hills": 0.4},
                   {**SHARES, "artificial_surfaces": 0.15, "arable_land": 0.26}, 8),
}
CASES = list(PRESETS) + list(INVENTED)


@functools.cache
def landscape(name: str):
    if name in PRESETS:
        return preset_landscape(name)
    elevation, shares, seed = INVENTED[name]
    policy = dict(shares)
    policy["artificial_surfaces"] += 0.01   # a growing town
    biggest = max(policy, key=policy.get)
    policy[biggest] -= 0.01
    shrink = {**shares, "artificial_surfaces": shares["artificial_surfaces"] * 0.5}
    shrink["forest"] += shares["artificial_surfaces"] * 0.5
    return generate(parse_spec({"region": name, "n": 8, "seed": seed, "elevation": elevation,
                                "scenarios": {"baseline": shares, "GROW": policy, "SHRINK": shrink}}))


def counts(lu):
    return {k: int(np.count_nonzero(lu == CODES[k])) for k in KEYS}


@pytest.mark.parametrize("name", CASES)
def test_roads_join_every_centre_inside_the_artificial_share(name):
    ls = landscape(name)
    base, roads = ls.baseline, ls.roads
    road = base.sub == ROAD_CODE
    if not road.any():  # a lone mountain town whose way out would climb > 25 deg or the tree line
        assert len(ls.centres) == 1 and any("link to the edge of the tile left out" in n
                                            for n in ls.report["notes"])
        return
    assert SUB_BY_CODE[ROAD_CODE].key == "road_network"
    assert (base.landuse[road] == CODES["artificial_surfaces"]).all(), "roads are artificial surfaces"
    assert np.array_equal(road, roads.mask), "every road cell laid carries the road code"
    assert road.sum() <= MAX_SHARE * base.realized_cells["artificial_surfaces"]
    # one network: the road cells and the bridges between them join every centre's town
    labels, _ = ndimage.label(roads.path, structure=np.ones((3, 3)))
    joined = set(labels[tuple(roads.anchors.T)].tolist())
    if not any("left out, to keep the network" in n for n in ls.report["notes"]):
        assert len(joined) == 1 and 0 not in joined, f"centres in components {joined}"
    # no road on water: a crossing is a bridge and stays water
    water = ls.water.mask
    assert not (road & water).any()
    tunnel = (slope_degrees(ls.dem, ls.cellsize) > MAX_SLOPE) | (ls.dem > ls.tree_line)
    assert np.array_equal(roads.path & ~water & ~tunnel, road)
    # every share exact to the cell, in every scenario
    for sc in ls.scenarios.values():
        assert counts(sc.landuse) == sc.requested_cells == sc.realized_cells
    assert ls.report["scenarios"]["baseline"]["sub_cells"]["road_network"] == road.sum()


@pytest.mark.parametrize("name", CASES)
def test_roads_run_over_low_slopes(name):
    ls = landscape(name)
    road = ls.baseline.sub == ROAD_CODE
    if not road.any():
        pytest.skip("no road (see the test above)")
    slope = slope_degrees(ls.dem, ls.cellsize)
    # 8 deg where the ground allows; on alpine grids (half the ground steeper than 20 deg, towns
    # on 12 deg) far flatter than the ground: at most 0.6 of its median slope
    bound = 8.0 if np.median(slope) <= 20 else 0.6 * float(np.median(slope))
    assert np.median(slope[road]) <= bound, (np.median(slope[road]), bound)
    assert not (slope[road] > MAX_SLOPE).any()
    assert not (ls.dem[road] > ls.tree_line).any()


@pytest.mark.parametrize("name", CASES)
def test_policies_keep_the_roads(name):
    ls = landscape(name)
    road = ls.baseline.sub == ROAD_CODE
    for p in ls.policies:
        sc = ls.scenarios[p]
        if sc.requested_cells["artificial_surfaces"] >= road.sum():
            assert (sc.sub[road] == ROAD_CODE).all(), p
            assert (sc.changes[road] == 0).all(), p
        assert np.array_equal(sc.sub // 100, sc.landuse)


def test_a_tiny_share_keeps_the_shortest_links():
    ls = landscape("tiny")
    art = ls.baseline.realized_cells["artificial_surfaces"]
    assert (ls.baseline.sub == ROAD_CODE).sum() <= MAX_SHARE * art
    assert ls.roads.links >= 1


def test_a_town_leaves_the_tile():
    """A single town still has a road, out of the tile."""
    ls = preset_landscape("SE061")
    assert len(ls.centres) == 1
    road = ls.baseline.sub == ROAD_CODE
    edge = np.zeros_like(road)
    edge[0], edge[-1], edge[:, 0], edge[:, -1] = True, True, True, True
    assert (road & edge).any()


def test_paying_back_keeps_every_share_and_touches_the_payer():
    lu = np.full((20, 20), CODES["arable_land"], np.uint8)
    lu[5:12, 5:12] = CODES["artificial_surfaces"]
    lu[:, 15:] = CODES["forest"]
    road = np.zeros(lu.shape, bool)
    road[8, :] = True                     # through arable, the town and the forest
    pref = np.random.default_rng(1).random(lu.shape)
    out, notes = lay_roads(lu, road, pref, CODES["artificial_surfaces"], CODES["water_bodies"])
    assert counts(out) == counts(lu) and not notes
    assert (out[road] == CODES["artificial_surfaces"]).all()
    for code in (CODES["arable_land"], CODES["forest"]):  # each new cell of X beside X
        new = (out == code) & (lu != code)
        assert new.any()
        nb = ndimage.binary_dilation(out == code, structure=ndimage.generate_binary_structure(2, 1)) & ~new
        grown = ndimage.binary_dilation(new, structure=ndimage.generate_binary_structure(2, 1))
        assert (grown & (out == code) & ~new).any() and nb.any()


def test_external_baseline_gets_no_roads():
    from engine.grids import Header
    from engine.landscape import ExternalGrids
    ls = preset_landscape("DE14")
    grid = np.where(ls.baseline.landuse == 0, 1, ls.baseline.landuse)
    header = Header(ncols=grid.shape[1], nrows=grid.shape[0], xllcorner=ls.xll, yllcorner=ls.yll,
                    cellsize=ls.cellsize, nodata=-9999)
    ext = generate(ls.spec, ExternalGrids(baseline=(grid, header)))
    assert ext.roads is None and not (ext.baseline.sub == ROAD_CODE).any()
    assert np.array_equal(ext.baseline.landuse, grid)
