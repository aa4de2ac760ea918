"""Synthetic landscapes for the renderer tests: known land uses in known places.

Built straight through the Landscape dataclass so that the renderer can be tested without the
generator: a smooth DEM (a valley with a lake, hills, a peak above the tree line) and blocks of
every land use, plus a policy case that turns known blocks into other land uses.
"""
from __future__ import annotations

import numpy as np

from engine.landscape import Landscape, Scenario
from engine.landuse import CODES
from engine.spec import parse_spec

N = 129  # cells per side: 2.58 km, quick to build and to draw

#: land use blocks (row0, row1, col0, col1) on the 129 grid (scaled for other sizes); row 0 is
#: the north edge
BLOCKS = {
    "forest_conifer": (0, 40, 0, 64),
    "forest_broad": (0, 40, 64, 100),
    "open_spaces": (0, 40, 100, 129),
    "pastures": (40, 70, 0, 85),
    "water_bodies": (45, 65, 50, 80),
    "artificial_surfaces": (40, 75, 85, 129),
    "arable_land": (70, 129, 0, 85),
    "permanent_crops": (75, 105, 80, 129),
    "semi_natural_vegetation": (105, 129, 80, 105),
    "shrubs_herbaceous": (105, 129, 105, 129),
}

#: cells that change in the policy case: arable to forest, pasture to arable
POLICY_CHANGES = {
    (100, 129, 0, 30): ("arable_land", "forest"),
    (40, 55, 0, 20): ("pastures", "arable_land"),
}


def _dem(n: int) -> np.ndarray:
    r, c = np.mgrid[0:n, 0:n] / (n - 1)
    dem = 420 + 120 * (1 - r) + 30 * np.sin(6 * c) * np.cos(5 * r)
    dem += 380 * np.exp(-(((r - 0.1) / 0.12) ** 2 + ((c - 0.88) / 0.12) ** 2))   # the peak (NE)
    dem -= 60 * np.exp(-(((r - 0.43) / 0.1) ** 2 + ((c - 0.5) / 0.14) ** 2))     # the lake basin
    return dem.astype(np.float32)


def scaled(block, n: int):
    return tuple(int(round(v * n / N)) for v in block)


def _grids(n: int):
    landuse = np.zeros((n, n), np.uint8)
    sub = np.zeros((n, n), np.uint16)
    for key, block in BLOCKS.items():   # later blocks overlay earlier ones
        r0, r1, c0, c1 = scaled(block, n)
        code = CODES["forest" if key.startswith("forest") else key]
        landuse[r0:r1, c0:c1] = code
        sub[r0:r1, c0:c1] = code * 100
    r0, r1, c0, c1 = scaled(BLOCKS["forest_conifer"], n)
    sub[r0:r1, c0:c1] = 502
    r0, r1, c0, c1 = scaled(BLOCKS["forest_broad"], n)
    sub[r0:r1, c0:c1] = 501
    # arable land in bands of different crops
    r0, r1, c0, c1 = scaled(BLOCKS["arable_land"], n)
    crops = (201, 204, 206, 209, 215, 214, 228)
    for i, crop in enumerate(crops):
        sub[r0:r1, c0 + (c1 - c0) * i // len(crops):c0 + (c1 - c0) * (i + 1) // len(crops)] = crop
    r0, r1, c0, c1 = scaled(BLOCKS["permanent_crops"], n)
    sub[r0:r1, c0:(c0 + c1) // 2] = 307   # wine
    sub[r0:r1, (c0 + c1) // 2:c1] = 302   # apples
    return landuse, sub


def make_landscape(n: int = N, seed: int = 3) -> Landscape:
    landuse, sub = _grids(n)
    policy_lu, policy_sub = landuse.copy(), sub.copy()
    for rect, (src, dst) in POLICY_CHANGES.items():
        r0, r1, c0, c1 = scaled(rect, n)
        block = policy_lu[r0:r1, c0:c1]
        hit = block == CODES[src]
        block[hit] = CODES[dst]
        policy_sub[r0:r1, c0:c1][hit] = CODES[dst] * 100 + (3 if dst == "forest" else 4)
    changes = np.where(policy_lu != landuse, landuse * 10 + policy_lu, 0).astype(np.uint8)
    shares = {k: 1 / 9 for k in CODES}
    spec = parse_spec({"region": "TEST", "n": 7, "seed": seed,
                       "elevation": {"hills": 1.0}, "tree_line": 700.0,
                       "scenarios": {"baseline": shares, "POLICY": shares}})
    baseline = Scenario("baseline", landuse, sub, None)
    policy = Scenario("POLICY", policy_lu, policy_sub, changes)
    return Landscape(spec=spec, key=f"synthetic-{n}-{seed}", dem=_dem(n),
                     scenarios={"baseline": baseline, "POLICY": policy},
                     centres=np.array([[57 * n // N, 107 * n // N]], np.int32), xll=4321000.0, yll=2987000.0,
                     lat=48.5, lon=9.05, tree_line=700.0)
