"""Policy growth at existing edges (issue 10 item 4), measured over random specs, one JSON line
per policy case, then a summary line and the policy derivation time at 257² and 1025²:

- touch: share of the new cells of growing land uses (with cells in the baseline) that touch
  their baseline patches (8-neighbourhood); joined: share of them in a policy patch (8-connected)
  that holds baseline cells of their land use (the patch grew, however far);
- art_median_m, art_within_200m: distance of new artificial cells to the nearest baseline town cell;
- changed_per_decrease: changed cells / sum of the decreases;
- held_moved: cells moved of land uses whose printed share is the baseline's;
- art_bad: new artificial cells above the tree line or on > 25 deg;
- water_p90_m: new water's height above the lowest cell within 500 m, 90th percentile.

Timing is the best of three, wall and CPU seconds (a shared machine inflates the wall time).
Runs against any checkout (``PYTHONPATH=<checkout> python benchmarks/policy_growth.py``), so
the code before a change can be measured too. Options: --specs N (40), --seed S, --mode
plausible|minimal (where the generator has policy_mode), --no-timing.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.ndimage import binary_dilation, distance_transform_edt, label, minimum_filter

import engine
import engine.landscape as L
from engine.landuse import CODES, KEYS
from engine.spec import LandscapeSpec, parse_spec, preset_spec
from engine.suitability import slope_degrees

PROFILES = {  # elevation mixes of the specs drawn
    "lowland": {"lowland": 0.7, "hills": 0.3},
    "hills": {"lowland": 0.1, "hills": 0.7, "mountains": 0.2},
    "low_mountains": {"hills": 0.4, "mountains": 0.6},
    "alpine": {"mountains": 0.3, "high_mountains": 0.4, "alps": 0.3},
}


def random_spec(rng: np.random.Generator, n: int = 8, mode: str | None = None) -> dict:
    """A spec with printed shares (0.1 %), one policy case changing three to six land uses (as
    the report's Table 1 does) by 0.2-1.5 points, some of them tiny (0.5-2 %), artificial
    surfaces, forest or arable among them."""
    profile = rng.choice(list(PROFILES))
    w = rng.dirichlet(np.full(len(KEYS), 0.8)) * 100
    tiny = rng.choice(len(KEYS), size=rng.integers(1, 4), replace=False)
    w[tiny] = rng.uniform(0.5, 2.0, tiny.size)
    base = np.round(w / w.sum() * 1000) / 10
    changed = set(rng.choice(len(KEYS), size=rng.integers(3, 7), replace=False).tolist())
    changed.add(int(rng.choice([KEYS.index("artificial_surfaces"), KEYS.index("forest"),
                                KEYS.index("arable_land")])))
    idx = sorted(changed)
    delta = rng.choice([-1, 1], len(idx)) * rng.uniform(0.2, 1.5, len(idx))
    delta -= delta.mean()  # the policy moves land, it does not make any
    pol = base.copy()
    pol[idx] = np.maximum(0.0, np.round(base[idx] + delta, 1))
    big = idx[int(np.argmax(pol[idx]))]  # what clipping and rounding left over, within print
    pol[big] = round(max(0.0, pol[big] - (pol.sum() - base.sum())), 1)
    spec = {"region": f"R{profile[:3]}", "n": n, "seed": int(rng.integers(0, 10**6)),
            "elevation": PROFILES[profile],
            "scenarios": {"baseline": dict(zip(KEYS, base.tolist())), "P": dict(zip(KEYS, pol.tolist()))}}
    if profile == "alpine":
        spec["tree_line"] = 2000
    if mode and "policy_mode" in LandscapeSpec.model_fields:
        spec["policy_mode"] = mode
    return spec


def measure(ls) -> list[dict]:
    """The figures above for each policy case of a landscape."""
    base = ls.baseline.landuse
    slope = slope_degrees(ls.dem, ls.cellsize)
    town = base == CODES["artificial_surfaces"]
    town_d = distance_transform_edt(~town) * ls.cellsize if town.any() else None
    radius = int(round(500 / ls.cellsize))
    low = ls.dem - minimum_filter(ls.dem, size=2 * radius + 1, mode="nearest")
    spec_sc = ls.spec.scenarios
    out = []
    for name in ls.policies:
        sc = ls.scenarios[name]
        lu = sc.landuse
        b, p = ls.baseline.realized_cells, sc.realized_cells
        dec = sum(max(0, b[k] - p[k]) for k in KEYS)
        changed = int(np.count_nonzero(lu != base))
        new_total = new_touch = new_joined = 0
        for k in KEYS:
            code = CODES[k]
            if p[k] > b[k] and b[k] > 0:
                new = (lu == code) & (base != code)
                near = binary_dilation(base == code, np.ones((3, 3), bool))
                new_total += int(new.sum())
                new_touch += int((new & near).sum())
                labels, _ = label(lu == code, np.ones((3, 3), bool))
                old_patches = np.unique(labels[base == code])
                new_joined += int(np.isin(labels[new], old_patches).sum())
        new_art = (lu == CODES["artificial_surfaces"]) & ~town
        d = town_d[new_art] if town_d is not None and new_art.any() else np.empty(0)
        held = [k for k in KEYS if spec_sc["baseline"].get(k) == spec_sc[name].get(k)]
        moved = sum(int(np.count_nonzero((base == CODES[k]) != (lu == CODES[k]))) for k in held)
        new_water = (lu == CODES["water_bodies"]) & (base != CODES["water_bodies"])
        out.append({
            "spec": ls.spec.region, "seed": ls.spec.seed, "policy": name,
            "changed": changed, "decrease": dec,
            "changed_per_decrease": round(changed / dec, 3) if dec else None,
            "new_cells": new_total, "touch": round(new_touch / new_total, 3) if new_total else None,
            "joined": round(new_joined / new_total, 3) if new_total else None,
            "new_art": int(new_art.sum()),
            "art_median_m": round(float(np.median(d)), 1) if d.size else None,
            "art_within_200m": round(float((d <= 200).mean()), 3) if d.size else None,
            "art_bad": int((new_art & ((ls.dem > ls.tree_line) | (slope > 25))).sum()),
            "held_moved": moved,
            "water_p90_m": round(float(np.percentile(low[new_water], 90)), 1) if new_water.any() else None,
        })
    return out


def summary(rows: list[dict]) -> dict:
    def med(key):
        v = [r[key] for r in rows if r[key] is not None]
        return round(float(np.median(v)), 3) if v else None
    total = sum(r["new_cells"] for r in rows)
    touched = sum(r["touch"] * r["new_cells"] for r in rows if r["touch"] is not None)
    return {"summary": True, "version": engine.__version__, "cases": len(rows),
            "touch_pooled": round(touched / total, 3) if total else None, "touch_median": med("touch"),
            "joined_median": med("joined"),
            "art_median_m": med("art_median_m"), "art_within_200m_median": med("art_within_200m"),
            "changed_per_decrease_median": med("changed_per_decrease"),
            "changed_per_decrease_max": max((r["changed_per_decrease"] or 0) for r in rows),
            "held_moved_total": sum(r["held_moved"] for r in rows),
            "art_bad_total": sum(r["art_bad"] for r in rows),
            "water_p90_m_median": med("water_p90_m")}


def policy_time(n: int, region: str = "DE14", repeat: int = 3) -> tuple[float, float]:
    """(wall, CPU) seconds of one derive_policy call for a preset's policy case at (2^n+1)²,
    the best of ``repeat`` landscapes (CPU time: what a shared machine inflates least)."""
    spent = []
    inner = L.derive_policy

    def timed(*a, **k):
        t, c = time.perf_counter(), time.process_time()
        r = inner(*a, **k)
        spent.append((time.perf_counter() - t, time.process_time() - c))
        return r

    L.derive_policy = timed
    try:
        for _ in range(repeat):
            L.generate(preset_spec(region, seed=1, n=n))
    finally:
        L.derive_policy = inner
    return min(w for w, _ in spent), min(c for _, c in spent)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--specs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=10)
    ap.add_argument("--mode", default=None)
    ap.add_argument("--no-timing", action="store_true")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    for _ in range(args.specs):
        spec = parse_spec(random_spec(rng, mode=args.mode))
        for row in measure(L.generate(spec)):
            rows.append(row)
            print(json.dumps(row), flush=True)
    print(json.dumps(summary(rows)), flush=True)
    if not args.no_timing:
        policy_time(8)  # compile first
        for n in (8, 10):
            wall, cpu = policy_time(n)
            print(json.dumps({"timing": True, "cells": f"{2 ** n + 1}^2", "case": "DE14 CAP209",
                              "derive_policy_s": round(wall, 4), "derive_policy_cpu_s": round(cpu, 4)}),
              flush=True)


if __name__ == "__main__":
    main()
