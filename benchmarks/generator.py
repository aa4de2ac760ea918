"""Generator benchmarks: one JSON object per line.

    python -m benchmarks.generator [--quick] [--no-table]

- terrain: the conditioned ADTM (engine.terrain.artificial_dem) at n = 8 (257²) and n = 10
  (1025²); budgets 10 ms and 150 ms (2 cores).
- peer: landlab's FlowAccumulator (D8) + FastscapeEroder doing the same erosion steps on the
  same grid, in the same run: (a) ``erosion_*``: three steps on the full grid against
  engine.hydrology.erode's three (Rho8 receivers, drainage area, stream power, diffusion:
  ours does more per step); (b) ``terrain_vs_landlab_*``: as many landlab steps on the full
  grid as the conditioning takes over all its levels, against the whole conditioned terrain.
  Budget: ours >= 20x faster.
- the plain midpoint displacement against NLMpy's ``mpd`` (the report's method alone).
- landscape: DEM + water + baseline + two policy cases (DE14); budgets 40 ms and 1 s.
- a fresh process's first 257² landscape with a warm numba cache (<= 1.5 s); peak memory at
  1025² (<= 400 MB).
- the realism table: the same measures (engine.dem_metrics) on generated tiles and on real
  DEMs (Big Tujunga windows of 257 x 20 m; matplotlib's Jacksboro sample at its own ~83 m
  cells), side by side.
numba compile time is excluded (warm-up runs).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np


def timed(fn, runs: int, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return statistics.median(samples) * 1e3


def emit(name: str, median_ms: float, runs: int, **extra) -> None:
    print(json.dumps({"name": name, "median_ms": round(median_ms, 3), "runs": runs, **extra}), flush=True)


FRESH = """
import time, sys
t0 = float(sys.argv[1])
from engine.landscape import generate
from engine.spec import preset_spec
generate(preset_spec("DE14"))
print(time.time() - t0)
"""

PEAK = """
from engine.landscape import generate
from engine.spec import preset_spec
generate(preset_spec("DE14", n=10))
# VmHWM: this process image's peak (ru_maxrss would carry the forking parent's over exec)
print(next(int(x.split()[1]) for x in open("/proc/self/status") if x.startswith("VmHWM")) / 1024)
"""

SHARES = {"lowland": 0.1, "hills": 0.7, "mountains": 0.2}


def erosion_steps(n: int) -> int:
    """Erosion steps the conditioning takes at n: EROSION_STEPS per level down to 40 m."""
    from engine import terrain

    step, levels = terrain.network_step(n), 0
    last = max(1, int(terrain.LAST_EROSION_SPACING // terrain.CELLSIZE))
    while step > last:
        step //= 2
        levels += 1
    return terrain.EROSION_STEPS * levels


def landlab_erosion(z0: np.ndarray, steps: int):
    """A callable: landlab D8 FlowAccumulator + FastscapeEroder (K, m, n as ours) ``steps``
    times on a raster of z0 (20 m), edges open."""
    from landlab import RasterModelGrid
    from landlab.components import FastscapeEroder, FlowAccumulator

    from engine import terrain

    def run():
        grid = RasterModelGrid(z0.shape, xy_spacing=terrain.CELLSIZE)
        z = grid.add_field("topographic__elevation", z0.astype(float).ravel().copy(), at="node")
        fa = FlowAccumulator(grid, flow_director="D8")
        fe = FastscapeEroder(grid, K_sp=terrain.EROSION_K_DT, m_sp=terrain.EROSION_M, n_sp=1.0)
        for _ in range(steps):
            fa.run_one_step()
            fe.run_one_step(1.0)
        return z

    return run


def speed(args) -> None:
    from engine import hydrology, terrain
    from engine.landscape import generate
    from engine.spec import preset_spec

    for n, runs, peer_runs in ((8, 100, 3), (10, 10, 1)):
        if args.quick:
            runs, peer_runs = max(3, runs // 10), 1
        size = 2**n + 1
        rng = np.random.default_rng(1)
        ours = timed(lambda: terrain.artificial_dem(SHARES, n, 1.0, rng), runs)
        emit(f"terrain_{size}", ours, runs, budget_ms=10.0 if n == 8 else 150.0)
        raw = terrain.midpoint_displacement(
            terrain.network_elevations(SHARES, np.random.default_rng(2), n), n, 1.0, np.random.default_rng(3)
        )
        ours_e = timed(
            lambda: hydrology.erode(
                raw.copy(),
                terrain.CELLSIZE,
                terrain.EROSION_STEPS,
                terrain.EROSION_K_DT,
                terrain.EROSION_M,
                terrain.EROSION_DIFFUSION,
                np.random.default_rng(0),
            ),
            max(3, runs // 4),
        )
        emit(f"erosion_{size}_ours", ours_e, max(3, runs // 4), steps=terrain.EROSION_STEPS)
        try:
            peer = landlab_erosion(raw, terrain.EROSION_STEPS)
        except ImportError:
            emit(
                f"erosion_{size}_landlab",
                0.0,
                0,
                peer=True,
                skipped="landlab not installed (the bench extra)",
            )
        else:
            t = timed(peer, peer_runs, warmup=1)
            emit(
                f"erosion_{size}_landlab",
                t,
                peer_runs,
                peer=True,
                steps=terrain.EROSION_STEPS,
                ratio=round(t / ours_e, 1),
                budget_ratio=20,
            )
            k = erosion_steps(n)
            t = timed(landlab_erosion(raw, k), peer_runs, warmup=0)
            emit(
                f"terrain_vs_landlab_{size}",
                t,
                peer_runs,
                peer=True,
                steps=k,
                ratio=round(t / ours, 1),
                budget_ratio=20,
            )
        mpd = timed(
            lambda: terrain.midpoint_displacement(
                raw[:: 2 ** (n - 3), :: 2 ** (n - 3)], n, 1.0, np.random.default_rng(1)
            ),
            runs,
        )
        emit(f"mpd_{size}", mpd, runs)
        try:
            from nlmpy import nlmpy
        except ImportError:
            continue
        np.random.seed(1)
        t = timed(lambda: nlmpy.mpd(size, size, 0.5), peer_runs, warmup=1)
        emit(f"nlmpy_mpd_{size}", t, peer_runs, peer=True, ratio=round(t / mpd, 1))
    for n, runs in ((8, 30), (10, 3)):
        if args.quick:
            runs = max(3, runs // 5)
        spec = preset_spec("DE14", n=n)
        emit(
            f"landscape_{2**n + 1}",
            timed(lambda: generate(spec), runs, warmup=1),
            runs,
            budget_ms=40.0 if n == 8 else 1000.0,
            scenarios=3,
        )
    subprocess.run(
        [sys.executable, "-c", FRESH, str(time.time())], check=True, capture_output=True
    )  # warm cache
    starts = []
    for _ in range(3):
        out = subprocess.run(
            [sys.executable, "-c", FRESH, str(time.time())], check=True, capture_output=True, text=True
        ).stdout
        starts.append(float(out.strip()) * 1e3)
    emit("fresh_process_first_landscape_257", statistics.median(starts), len(starts), budget_ms=1500.0)
    out = subprocess.run([sys.executable, "-c", PEAK], check=True, capture_output=True, text=True).stdout
    emit("peak_memory_1025", 0.0, 1, peak_mb=round(float(out.strip()), 1), budget_mb=400.0)


KEYS = (
    "slope_median",
    "slope_p90",
    "slope_over_60",
    "depression_share",
    "depression_depth",
    "exceedance_exponent",
    "relief",
    "row_parity",
    "node_roughness",
    "grain",
)


def table_row(source: str, ms: list[dict], **extra) -> None:
    row = {"name": "realism", "source": source, "tiles": len(ms)}
    for k in KEYS:
        vals = [m[k] for m in ms if k in m]
        if vals:
            row[k] = round(float(np.median(vals)), 3) if len(vals) > 1 else round(float(vals[0]), 3)
            if len(vals) > 1:
                row[k + "_range"] = [round(float(min(vals)), 3), round(float(max(vals)), 3)]
    print(json.dumps({**row, **extra}), flush=True)


def table(args) -> None:
    """The same measures on generated and real terrain, side by side."""
    from benchmarks.reference_dems import bigtujunga, jacksboro, reference_dir, windows
    from engine import dem_metrics
    from engine.landscape import generate
    from engine.landuse import CODES
    from engine.spec import parse_spec, preset_spec

    base = {
        "arable_land": 0.3,
        "artificial_surfaces": 0.05,
        "forest": 0.38,
        "open_spaces": 0.02,
        "pastures": 0.2,
        "permanent_crops": 0.0,
        "semi_natural_vegetation": 0.03,
        "shrubs_herbaceous": 0.0,
        "water_bodies": 0.02,
    }
    mixes = {
        "hills+alps": {"hills": 0.87, "alps": 0.13},
        "lowland+high": {"lowland": 0.6, "high_mountains": 0.4},
        "alpine": {"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3},
        "DE14-like": {"lowland": 0.1, "hills": 0.7, "mountains": 0.2},
    }
    seeds = (1,) if args.quick else (1, 2, 3)
    for name in ("RO024", "MT00", "DE14", "SE061", *mixes):
        ms = []
        for seed in seeds:
            if name in mixes:
                el = {
                    c: mixes[name].get(c, 0.0)
                    for c in ("lowland", "hills", "mountains", "high_mountains", "alps")
                }
                spec = parse_spec(
                    {"region": "X", "n": 8, "seed": seed, "elevation": el, "scenarios": {"baseline": base}}
                )
            else:
                spec = preset_spec(name, seed=seed)
            ls = generate(spec)
            water = ls.baseline.landuse == CODES["water_bodies"]
            ms.append(
                dem_metrics.terrain_metrics(
                    ls.dem, ls.cellsize, water=water, step=32, lakes=ls.water.lakes > 0
                )
            )
        table_row(f"generated {name} n8", ms)
    if reference_dir() is not None:
        table_row(
            "Big Tujunga (SRTM 30 m -> 20 m), 257-cell windows",
            [dem_metrics.terrain_metrics(w, 20.0, step=32) for w in windows(bigtujunga(20.0))],
        )
    else:
        print(
            json.dumps({"name": "realism", "source": "Big Tujunga", "skipped": "no reference data"}),
            flush=True,
        )
    jb = jacksboro()
    if jb is not None:
        dem, cell = jb
        table_row(
            f"Jacksboro (USGS, {cell:.0f} m cells, whole sample)",
            [dem_metrics.terrain_metrics(dem, cell, step=32)],
            note="coarser cells: slopes and areas not one to one",
        )
    else:
        print(
            json.dumps({"name": "realism", "source": "Jacksboro", "skipped": "matplotlib not installed"}),
            flush=True,
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer runs")
    ap.add_argument("--no-table", action="store_true", help="timings only")
    ap.add_argument("--table-only", action="store_true", help="the realism table only")
    args = ap.parse_args()
    if not args.table_only:
        speed(args)
    if not args.no_table:
        table(args)


if __name__ == "__main__":
    main()
