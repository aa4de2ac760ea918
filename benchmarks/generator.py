"""Generator benchmarks: one JSON object per line.

    python -m benchmarks.generator [--quick]

Terrain (the ADTM) and the full landscape (DEM + baseline + two policy cases, DE14) at n = 8
(257²) and n = 10 (1025²); NLMpy's ``mpd`` at the same sizes in the same run (the peer, with
the ratio); a fresh process's first 257² landscape with a warm numba cache; peak memory at
1025². Budgets (2 cores): terrain <= 1 ms / 10 ms and >= 200x NLMpy; landscape <= 25 ms /
600 ms; fresh process <= 1.5 s; peak <= 400 MB. numba compile time is excluded (warm-up runs).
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
import resource
from engine.landscape import generate
from engine.spec import preset_spec
generate(preset_spec("DE14", n=10))
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer runs")
    args = ap.parse_args()
    from engine.landscape import generate
    from engine.spec import preset_spec
    from engine.terrain import artificial_dem
    from nlmpy import nlmpy

    shares = {"lowland": 0.1, "hills": 0.7, "mountains": 0.2}
    for n, runs, peer_runs in ((8, 200, 5), (10, 30, 2)):
        if args.quick:
            runs, peer_runs = max(5, runs // 10), 1
        size = 2 ** n + 1
        rng = np.random.default_rng(1)
        ours = timed(lambda: artificial_dem(shares, n, 1.0, rng), runs)
        np.random.seed(1)
        peer = timed(lambda: nlmpy.mpd(size, size, 0.5), peer_runs, warmup=1)
        emit(f"terrain_{size}", ours, runs, budget_ms=1.0 if n == 8 else 10.0)
        emit(f"nlmpy_mpd_{size}", peer, peer_runs, peer=True, ratio=round(peer / ours, 1), budget_ratio=200)
    for n, runs in ((8, 40), (10, 5)):
        if args.quick:
            runs = max(3, runs // 5)
        spec = preset_spec("DE14", n=n)
        emit(f"landscape_{2 ** n + 1}", timed(lambda: generate(spec), runs, warmup=1), runs,
             budget_ms=25.0 if n == 8 else 600.0, scenarios=3)
    subprocess.run([sys.executable, "-c", FRESH, str(time.time())], check=True, capture_output=True)  # warm cache
    starts = []
    for _ in range(3):
        out = subprocess.run([sys.executable, "-c", FRESH, str(time.time())], check=True,
                             capture_output=True, text=True).stdout
        starts.append(float(out.strip()) * 1e3)
    emit("fresh_process_first_landscape_257", statistics.median(starts), len(starts), budget_ms=1500.0)
    out = subprocess.run([sys.executable, "-c", PEAK], check=True, capture_output=True, text=True).stdout
    emit("peak_memory_1025", 0.0, 1, peak_mb=round(float(out.strip()), 1), budget_mb=400.0)


if __name__ == "__main__":
    main()
