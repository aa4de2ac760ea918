"""Calibration benchmark: one JSON object per line.

    python -m benchmarks.calibrate [--quick] [--seed S]

- ``calibrate``: the wall and CPU time of a full default ``siat calibrate`` on the shared NLCD
  grid (../shared/data/reference/landcover/), as a user runs it (a fresh process, numba's cache
  warm); budget 10 minutes on 2 cores. ``--quick``: the test's small budget instead.
- ``held_out``: the median relative error of the class metrics (engine.landmetrics) on the
  held-out windows (the grid's southern half), the defaults' and the calibrated generator's,
  over all metrics and per metric; the issue's check is calibrated <= default / 2.
- ``tuning``: the same on the tuning windows (how much of the gain carries over).
- ``diagonal_bias``: engine.landmetrics.diagonal_bias of the tuned land uses on the held-out
  windows, real, default and calibrated (1 = no preferred direction): a look the five metrics
  cannot see (the generator's small patches grow as NW-SE streaks).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NLCD = ROOT.parent / "shared" / "data" / "reference" / "landcover" / "augusta-nlcd2011-west.tif"
QUICK = ["--windows", "3", "--popsize", "1", "--maxiter", "8"]   # the test's


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="the test's small budget")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    grid = NLCD if NLCD.exists() else Path("/work/shared/data/reference/landcover/augusta-nlcd2011-west.tif")
    if not grid.exists():
        print(json.dumps({"name": "calibrate", "skipped": "no reference land cover"}))
        return
    with tempfile.TemporaryDirectory() as tmp:
        fit = Path(tmp) / "fit.json"
        cmd = [sys.executable, "-m", "app.cli", "calibrate", "--landcover", str(grid),
               "--seed", str(args.seed), "--out", str(Path(tmp) / "controllers.json"),
               "--report", str(fit), *(QUICK if args.quick else [])]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if r.returncode != 0:
            sys.exit(r.stderr)
        report = json.loads(fit.read_text())
        overrides = json.loads((Path(tmp) / "controllers.json").read_text())
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    print(json.dumps({"name": "calibrate", "budget": "quick" if args.quick else "default",
                      "wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "budget_s": 600,
                      "candidates": report["evaluations"], "tuned": report["tuned_land_uses"],
                      "load_avg_1m": round(os.getloadavg()[0], 2)}), flush=True)
    for part in ("held_out", "tuning"):
        d, c = report[part]["default"], report[part]["calibrated"]
        windows = report["windows"]["held_out" if part == "held_out" else "tuning"]
        print(json.dumps({"name": part, "windows": len(windows),
                          "default": d, "calibrated": c,
                          "ratio": round(d["median"] / c["median"], 2) if c["median"] else None}), flush=True)
    print(json.dumps({"name": "diagonal_bias", **bias(grid, report, overrides)}), flush=True)


def bias(path: Path, report: dict, overrides: dict) -> dict:
    """Median diagonal bias of the tuned land uses over the held-out windows."""
    import numpy as np

    from engine import calibrate as cal
    from engine.landmetrics import diagonal_bias
    from engine.landuse import CODES
    grid, cellsize = cal.read_landcover(path, cal.load_classes())
    _, test = cal.windows(grid, cellsize)
    codes = [CODES[k] for k in report["tuned_land_uses"]]
    out = {"real": [], "default": [], "calibrated": []}
    for i, w in enumerate(test):
        out["real"].append(diagonal_bias(w.grid, codes))
        for name, o in (("default", {}), ("calibrated", overrides)):
            out[name].append(diagonal_bias(cal.generated_window(o, w, cellsize, 8, cal.DEFAULT_ELEVATION,
                                                                100 + i),
                                           codes))
    return {k: round(float(np.median(v)), 3) for k, v in out.items()}


if __name__ == "__main__":
    main()
