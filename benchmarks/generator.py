"""Generator benchmarks: one JSON object per line, each with its median, min and max.

    python -m benchmarks.generator [--quick]

Terrain (the ADTM) and the full landscape (DEM + baseline + two policy cases, DE14) at n = 8
(257²) and n = 10 (1025²); NLMpy's ``mpd`` at the same sizes in the same run (the peer, with
the ratio of medians; ours and the peer's runs take turns, so that both meet the same machine);
a fresh process's first 257² landscape with a warm numba cache; peak memory at 1025².
Budgets (2 cores): terrain <= 1 ms / 10 ms and >= 200x NLMpy; landscape <= 25 ms / 600 ms;
fresh process <= 1.5 s; peak <= 400 MB. numba compile time is excluded (warm-up runs).
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np


def timed(fn, runs: int, warmup: int = 2) -> list[float]:
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t) * 1e3)
    return samples


def in_turns(ours, peer, runs: int, peer_runs: int) -> tuple[list[float], list[float]]:
    """Both warmed, then ``peer_runs`` rounds of one peer run and runs // peer_runs of ours."""
    ours(), ours(), peer()
    mine, theirs = [], []
    for _ in range(peer_runs):
        theirs += timed(peer, 1, warmup=0)
        mine += timed(ours, max(1, runs // peer_runs), warmup=0)
    return mine, theirs


def emit(name: str, samples: list[float], **extra) -> float:
    median = statistics.median(samples)
    print(json.dumps({"name": name, "median_ms": round(median, 3), "min_ms": round(min(samples), 3),
                      "max_ms": round(max(samples), 3), "runs": len(samples), **extra}), flush=True)
    return median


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
    for n, runs, peer_runs in ((8, 300, 30), (10, 35, 7)):
        if args.quick:
            runs, peer_runs = max(10, runs // 10), max(3, peer_runs // 5)
        size = 2 ** n + 1
        rng = np.random.default_rng(1)
        np.random.seed(1)
        mine, theirs = in_turns(lambda: artificial_dem(shares, n, 1.0, rng), lambda: nlmpy.mpd(size, size, 0.5),
                                runs, peer_runs)
        ours = emit(f"terrain_{size}", mine, budget_ms=1.0 if n == 8 else 10.0)
        emit(f"nlmpy_mpd_{size}", theirs, peer=True, ratio=round(statistics.median(theirs) / ours, 1),
             budget_ratio=200)
    for n, runs in ((8, 60), (10, 11)):
        if args.quick:
            runs = max(3, runs // 5)
        spec = preset_spec("DE14", n=n)
        emit(f"landscape_{2 ** n + 1}", timed(lambda: generate(spec), runs, warmup=1),
             budget_ms=25.0 if n == 8 else 600.0, scenarios=3)
    subprocess.run([sys.executable, "-c", FRESH, str(time.time())], check=True, capture_output=True)  # warm cache
    starts = []
    for _ in range(3 if args.quick else 9):
        out = subprocess.run([sys.executable, "-c", FRESH, str(time.time())], check=True,
                             capture_output=True, text=True).stdout
        starts.append(float(out.strip()) * 1e3)
    emit("fresh_process_first_landscape_257", starts, budget_ms=1500.0)
    out = subprocess.run([sys.executable, "-c", PEAK], check=True, capture_output=True, text=True).stdout
    print(json.dumps({"name": "peak_memory_1025", "peak_mb": round(float(out.strip()), 1), "runs": 1,
                      "budget_mb": 400.0}), flush=True)


if __name__ == "__main__":
    main()
