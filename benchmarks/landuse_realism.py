"""Land-use realism (issue 10, items 1-3): the counts the issue quotes, one JSON object per line.

    python -m benchmarks.landuse_realism [--specs 40] [--no-timing]

- ``spec``: per named spec (the four presets, the issue's alpine mix, lowland, hills, low
  mountains, tiny shares), at n = 8, baseline: town patches and single cells, town cells above
  the tree line or on > 25 deg, water patches and single cells, the p90 of water's height above
  the lowest cell within 500 m, forest patches and single cells, the adjacency fractions and
  forest's outer-band ratio.
- ``rules``: over ``--specs`` random specs (random elevation mixes and shares), the % failing
  each rule of the issue's "How it is checked".
- ``landscape_257`` / ``landscape_1025``: the full landscape (DE14, baseline and two policy
  cases), median ms (budgets 40 ms and 1 s; numba compile time excluded).

The measures (``measures``) are the ones tests/test_landuse_realism.py checks.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from scipy.ndimage import distance_transform_edt, label, minimum_filter

from engine.landscape import generate
from engine.landuse import CODES, ROAD_CODE
from engine.spec import parse_spec, preset_spec
from engine.suitability import slope_degrees

PRESETS = ("RO024", "MT00", "DE14", "SE061")
EIGHT = np.ones((3, 3), int)
AGRICULTURE = ("arable_land", "permanent_crops", "pastures")
MMU_CELLS = 25          # 1 ha at 20 m: the smallest town or pond
NEAR_M = 100.0          # "near" another land use
BAND_M = 500.0          # the outer band
LOW_GROUND_M = 500.0    # water's height above the lowest cell within this radius ...
LOW_GROUND_P90 = 30.0   # ... p90 at most this
MAX_TOWN_SLOPE = 25.0


def _lu(**kw) -> dict[str, float]:
    keys = ("forest", "open_spaces", "pastures", "shrubs_herbaceous", "semi_natural_vegetation",
            "artificial_surfaces", "arable_land", "water_bodies", "permanent_crops")
    return {k: float(kw.get(k, 0.0)) for k in keys}


#: Named specs (besides the presets): elevation mix, land-use percentages.
NAMED = {
    "alpine": ({"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3},
               _lu(forest=37, open_spaces=30, pastures=20, shrubs_herbaceous=5, semi_natural_vegetation=3,
                   artificial_surfaces=2.5, arable_land=1, water_bodies=1, permanent_crops=0.5)),
    "lowland": ({"lowland": 0.9, "hills": 0.1},
                _lu(arable_land=55, pastures=15, forest=12, artificial_surfaces=8, water_bodies=3,
                    shrubs_herbaceous=3, semi_natural_vegetation=2, permanent_crops=2)),
    "hills": ({"lowland": 0.1, "hills": 0.8, "mountains": 0.1},
              _lu(forest=35, arable_land=25, pastures=20, artificial_surfaces=6, shrubs_herbaceous=5,
                  semi_natural_vegetation=4, permanent_crops=3, water_bodies=2)),
    "low_mountains": ({"hills": 0.3, "mountains": 0.7},
                      _lu(forest=50, pastures=22, arable_land=10, shrubs_herbaceous=6,
                          semi_natural_vegetation=5, artificial_surfaces=4, water_bodies=1.5,
                          open_spaces=1.5)),
    "tiny": ({"hills": 0.5, "mountains": 0.5},
             _lu(forest=60, arable_land=20, pastures=12.5, artificial_surfaces=2, water_bodies=1.5,
                 shrubs_herbaceous=1, semi_natural_vegetation=1, permanent_crops=1, open_spaces=1)),
    "tiny_alpine": ({"mountains": 0.4, "high_mountains": 0.4, "alps": 0.2},
                    _lu(forest=45, open_spaces=25, pastures=24, artificial_surfaces=0.5, water_bodies=0.5,
                        shrubs_herbaceous=2, semi_natural_vegetation=1.5, arable_land=1,
                        permanent_crops=0.5)),
}


def named_spec(name: str, seed: int = 1, n: int = 8):
    if name in PRESETS:
        return preset_spec(name, seed=seed, n=n)
    elevation, shares = NAMED[name]
    return parse_spec({"region": name[:16], "n": n, "seed": seed, "elevation": elevation,
                       "scenarios": {"baseline": shares}})


def random_spec(i: int, n: int = 8):
    """Random elevation mixes (each class with probability 0.5) and random shares (each land
    use with probability 0.7, some of them tiny)."""
    r = np.random.default_rng(9100 + i)
    classes = ("lowland", "hills", "mountains", "high_mountains", "alps")
    v = r.random(5) * (r.random(5) < 0.5)
    if v.sum() == 0:
        v[r.integers(5)] = 1.0
    keys = list(_lu())
    s = r.gamma(0.8, size=9) * (r.random(9) < 0.7)
    s[keys.index("forest")] += 0.5
    s = s / s.sum() * 100
    return parse_spec({"region": f"R{i}", "n": n, "seed": int(r.integers(1000)),
                       "elevation": {c: float(x / v.sum()) for c, x in zip(classes, v)},
                       "scenarios": {"baseline": {k: round(float(x), 2) for k, x in zip(keys, s)}}})


def measures(lu: np.ndarray, dem: np.ndarray, tree_line: float, cellsize: float = 20.0) -> dict:
    """The issue's checks on one land-use map."""
    out: dict = {}
    slope = slope_degrees(dem.astype(np.float32), cellsize)
    for key, short in (("artificial_surfaces", "town"), ("water_bodies", "water"), ("forest", "forest")):
        mine = lu == CODES[key]
        labels, count = label(mine, EIGHT)
        sizes = np.bincount(labels.ravel())[1:]
        out[f"{short}_cells"] = int(mine.sum())
        out[f"{short}_patches"] = int(count)
        out[f"{short}_single_cells"] = int((sizes == 1).sum())
        out[f"{short}_patches_under_1ha"] = int((sizes < MMU_CELLS).sum())
    town = lu == CODES["artificial_surfaces"]
    out["town_above_tree_line"] = int((town & (dem > tree_line)).sum())
    out["town_steep"] = int((town & (slope > MAX_TOWN_SLOPE)).sum())
    non_alpine = np.isin(lu, [CODES[k] for k in ("artificial_surfaces", "arable_land", "permanent_crops",
                                                 "forest")])
    out["non_alpine_above_tree_line"] = int((non_alpine & (dem > tree_line)).sum())
    water = lu == CODES["water_bodies"]
    radius = int(LOW_GROUND_M / cellsize)
    yy, xx = np.mgrid[-radius:radius + 1, -radius:radius + 1]
    lowest = minimum_filter(dem, footprint=(yy ** 2 + xx ** 2) <= radius ** 2, mode="nearest")
    above = (dem - lowest)[water]
    out["water_above_low_p90_m"] = round(float(np.percentile(above, 90)), 1) if above.size else 0.0
    ag = np.isin(lu, [CODES[k] for k in AGRICULTURE])
    forest = lu == CODES["forest"]
    near = NEAR_M / cellsize
    cells = lu.size
    for key, other, name in (("shrubs_herbaceous", ag, "shrubs_near_agriculture"),
                             ("semi_natural_vegetation", forest, "semi_natural_near_forest")):
        mine = lu == CODES[key]
        if mine.sum() >= 0.01 * cells and other.sum() >= 0.01 * cells:
            d = distance_transform_edt(~other)
            out[name] = round(float((d[mine] <= near).mean()), 3)
        else:
            out[name] = None
    band = int(BAND_M / cellsize)
    edge = np.ones(lu.shape, bool)
    edge[band:-band, band:-band] = False
    if forest.mean() > 0:
        out["forest_band_ratio"] = round(float(forest[edge].mean() / forest.mean()), 3)
    else:
        out["forest_band_ratio"] = None
    shrubs, semi = lu == CODES["shrubs_herbaceous"], lu == CODES["semi_natural_vegetation"]
    if shrubs.sum() >= 0.01 * cells and semi.sum() >= 0.01 * cells:
        out["semi_steeper_than_shrubs"] = bool(slope[semi].mean() > slope[shrubs].mean())
    else:
        out["semi_steeper_than_shrubs"] = None
    return out


def failures(m: dict) -> dict[str, bool]:
    """Which of the issue's rules a map breaks (None: the rule does not apply)."""
    return {
        "town_specks": m["town_single_cells"] > 0 or m["town_patches_under_1ha"] > 0,
        "water_specks": m["water_single_cells"] > 0 or m["water_patches_under_1ha"] > 0,
        "any_single_cell": None,  # filled by the caller (needs every land use)
        "town_above_tree_line": m["town_above_tree_line"] > 0,
        "town_steep": m["town_steep"] > 0,
        "non_alpine_above_tree_line": m["non_alpine_above_tree_line"] > 0,
        "water_not_low": m["water_above_low_p90_m"] > LOW_GROUND_P90,
        "shrubs_not_near_agriculture": (None if m["shrubs_near_agriculture"] is None
                                        else m["shrubs_near_agriculture"] < 0.5),
        "semi_not_near_forest": (None if m["semi_natural_near_forest"] is None
                                 else m["semi_natural_near_forest"] < 0.5),
        "semi_not_steeper": (None if m["semi_steeper_than_shrubs"] is None
                             else not m["semi_steeper_than_shrubs"]),
        "forest_at_edge": None if m["forest_band_ratio"] is None else m["forest_band_ratio"] > 1.5,
    }


#: Roads (CLC 122) in `cover`: a class apart from towns, as on a land-cover map.
ROAD_CLASS = 10


def cover(scenario) -> np.ndarray:
    """A scenario's land use as a land-cover map shows it: road cells (sub-land-use ROAD_CODE)
    as their own class, so a road is neither part of a town nor a speck of one."""
    return np.where(scenario.sub == ROAD_CODE, np.uint8(ROAD_CLASS), scenario.landuse)


def single_cells(lu: np.ndarray) -> int:
    """Cells with no Moore neighbour of their own land use, over every land use (roads, one
    cell wide, aside)."""
    pad = np.pad(lu, 1, constant_values=0)
    rows, cols = lu.shape
    same = np.zeros(lu.shape, np.int32)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                same += pad[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols] == lu
    return int(((same == 0) & (lu != ROAD_CLASS)).sum())


def evaluate(spec) -> tuple[dict, dict]:
    ls = generate(spec)
    lu = cover(ls.baseline)
    m = measures(lu, ls.dem, ls.tree_line, ls.cellsize)
    m["single_cells_all"] = single_cells(lu)
    f = failures(m)
    f["any_single_cell"] = m["single_cells_all"] > 0
    return m, f


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--specs", type=int, default=40)
    ap.add_argument("--no-timing", action="store_true")
    args = ap.parse_args()
    for name in (*PRESETS, *NAMED):
        m, _ = evaluate(named_spec(name))
        print(json.dumps({"name": "spec", "spec": name, **m}), flush=True)
    tally: dict[str, list[bool]] = {}
    for i in range(args.specs):
        _, f = evaluate(random_spec(i))
        for k, v in f.items():
            if v is not None:
                tally.setdefault(k, []).append(v)
    print(json.dumps({"name": "rules", "specs": args.specs,
                      **{f"{k}_pct": round(100 * float(np.mean(v)), 1) for k, v in tally.items()},
                      "applies": {k: len(v) for k, v in tally.items()}}), flush=True)
    if args.no_timing:
        return
    for n, runs in ((8, 20), (10, 3)):
        spec = preset_spec("DE14", n=n)
        generate(spec)
        samples = []
        for _ in range(runs):
            t = time.perf_counter()
            generate(spec)
            samples.append(time.perf_counter() - t)
        print(json.dumps({"name": f"landscape_{2 ** n + 1}",
                          "median_ms": round(statistics.median(samples) * 1e3, 1), "runs": runs,
                          "budget_ms": 40.0 if n == 8 else 1000.0}), flush=True)


if __name__ == "__main__":
    main()
