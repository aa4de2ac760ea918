"""The drawn surface under water: lakes flat, rivers down their valleys, no trench, no wall.

Generated landscapes of invented specs (a mountain valley, a lowland plain, the issue's alpine
mix) and the presets' largest lake: what a user of a mountain spec sees in every view.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from engine.landscape import generate
from engine.landuse import CODES
from engine.render.scene import build_scene
from engine.spec import parse_spec, preset_spec
from engine.suitability import slope_degrees


def _spec(region: str, elevation: dict, shares: dict, seed: int):
    keys = ("arable_land", "permanent_crops", "pastures", "forest", "artificial_surfaces", "water_bodies",
            "shrubs_herbaceous", "semi_natural_vegetation", "open_spaces")
    return parse_spec({"region": region, "seed": seed, "n": 8, "elevation": elevation,
                       "scenarios": {"baseline": {k: shares.get(k, 0.0) for k in keys}}})


SPECS = {
    "mountain_valley": _spec("MountainValley", {"mountains": 0.35, "high_mountains": 0.45, "alps": 0.2},
                             {"forest": 40, "open_spaces": 22, "pastures": 22, "shrubs_herbaceous": 6,
                              "semi_natural_vegetation": 4, "artificial_surfaces": 3, "arable_land": 1.5,
                              "water_bodies": 1.5}, seed=3),
    "alpine": _spec("Alpine", {"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3},
                    {"forest": 37, "open_spaces": 30, "pastures": 20, "shrubs_herbaceous": 5,
                     "semi_natural_vegetation": 3, "artificial_surfaces": 2.5, "arable_land": 1,
                     "water_bodies": 1, "permanent_crops": 0.5}, seed=1),
    "lowland_plain": _spec("LowlandPlain", {"lowland": 0.85, "hills": 0.15},
                           {"arable_land": 58, "permanent_crops": 6, "pastures": 10, "forest": 9,
                            "artificial_surfaces": 10, "water_bodies": 3, "shrubs_herbaceous": 2,
                            "semi_natural_vegetation": 2}, seed=5),
    "SE061": preset_spec("SE061"),
}


@pytest.fixture(scope="module", params=list(SPECS))
def drawn(request):
    ls = generate(SPECS[request.param])
    return ls, build_scene(ls, "baseline").heights


def test_water_is_never_cut_into_a_trench(drawn):
    """A river's drawn surface stays within a few metres of its bed: levelled as one patch, a
    mountain river lay at the height where it leaves the grid, hundreds of metres down."""
    ls, heights = drawn
    water = ls.baseline.landuse == CODES["water_bodies"]
    assert water.any()
    assert float((ls.dem - heights)[water].max()) <= 5.0


def test_the_drawn_surface_has_no_walls_the_dem_lacks(drawn):
    """Nowhere (but a handful of lake-bank cells) is the drawn surface more than 5 degrees
    steeper than the DEM: the old trenches stood in walls of 80 degrees and more."""
    ls, heights = drawn
    steeper = slope_degrees(heights, ls.cellsize) > slope_degrees(ls.dem, ls.cellsize) + 5.0
    assert np.count_nonzero(steeper) <= 0.001 * heights.size


def test_lakes_lie_flat(drawn):
    """Each of the generator's lakes is one level in the drawn surface, as in the grid."""
    ls, heights = drawn
    for number in range(1, int(ls.water.lakes.max()) + 1):
        level = heights[ls.water.lakes == number]
        assert float(level.max() - level.min()) <= 0.01, number


def test_rivers_fall_downstream_in_the_drawn_surface(drawn):
    """A river still falls along its length: its drawn surface spans most of its bed's fall."""
    ls, heights = drawn
    river = ls.water.river & (ls.water.lakes == 0)
    if not river.any():
        pytest.skip("no river")
    labels, n = ndimage.label(river, np.ones((3, 3)))
    biggest = labels == 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    bed, drawn_fall = np.ptp(ls.dem[biggest]), np.ptp(heights[biggest])
    assert drawn_fall >= 0.9 * bed - 6.0


def test_a_lake_painted_on_a_slope_still_lies_flat(landscape):
    """A compact water patch on a DEM that is not level under it (an external land-use grid)
    is a lake: flat at its lowest cell, as before rivers were told apart."""
    water = landscape.baseline.landuse == CODES["water_bodies"]
    assert np.ptp(landscape.dem[water]) > 10.0   # the synthetic valley is not level under it
    heights = build_scene(landscape, "baseline").heights
    assert np.ptp(heights[water]) == 0.0
