"""Road network benchmarks: one JSON object per line.

    python -m benchmarks.roads

The road pass (engine.roads: the least-cost network, then laying it into the baseline with
every share paid back) and the whole landscape (DE14 with its two policy cases) at 257² and
1025². Budgets: the whole landscape <= 40 ms at 257², <= 1 s at 1025² (2 cores). The pass is
timed on the generated baseline with its road cells given back to pastures, so that every road
cell must be paid back (the worst case). numba compile time is excluded (warm-up runs).
"""
from __future__ import annotations

import numpy as np

from benchmarks.generator import emit, timed
from engine.landscape import generate
from engine.landuse import CODES, ROAD_CODE
from engine.roads import lay_roads, road_network
from engine.spec import preset_spec
from engine.suitability import slope_degrees


def main() -> None:
    for n, runs in ((8, 15), (10, 3)):
        spec = preset_spec("DE14", n=n)
        ls = generate(spec)
        base = ls.baseline
        road = base.sub == ROAD_CODE
        lu = np.where(road, np.uint8(CODES["pastures"]), base.landuse)
        slope = slope_degrees(ls.dem, ls.cellsize)
        water, town = lu == CODES["water_bodies"], lu == CODES["artificial_surfaces"]
        art = base.realized_cells["artificial_surfaces"]
        pref = np.random.default_rng(0).random(lu.shape, dtype=np.float32)
        side = f"{ls.dem.shape[0]}x{ls.dem.shape[1]}"
        net = road_network(ls.dem, slope, ls.centres, water, town, ls.tree_line, art)
        emit(f"road_network_{side}", timed(lambda: road_network(ls.dem, slope, ls.centres, water, town,
                                                                ls.tree_line, art), runs), runs,
             road_cells=int(net.mask.sum()), artificial_cells=art, centres=len(ls.centres), links=net.links)
        emit(f"lay_roads_{side}", timed(lambda: lay_roads(lu, net.mask, pref, CODES["artificial_surfaces"],
                                                          CODES["water_bodies"]), runs), runs,
             paid_back=int((net.mask & ~town).sum()))
        emit(f"landscape_{side}", timed(lambda: generate(spec), runs), runs,
             budget_ms=40 if n == 8 else 1000)


if __name__ == "__main__":
    main()
