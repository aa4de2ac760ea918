"""Make engine/data/europe.json, the country outlines the thematic map draws under indicators.

Source: Natural Earth 1:50m admin-0 countries (public domain), as the TopoJSON that the npm
package world-atlas 2.0.2 ships (countries-50m.json; `npm pack world-atlas@2.0.2`). Europe
is clipped in longitude/latitude, projected to ETRS89-LAEA (EPSG:3035, the grids' CRS) with
GDAL (rasterio), rounded to whole kilometres and simplified (Douglas-Peucker, 1.5 km), which
keeps the file small (the map never shows the outlines finer than that).

    python scripts/make_europe.py path/to/countries-50m.json   # writes engine/data/europe.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from rasterio.warp import transform

LON, LAT = (-32.0, 46.0), (27.0, 72.0)
TOLERANCE_KM = 1.5
OUT = Path(__file__).resolve().parents[1] / "engine" / "data" / "europe.json"


def arcs_of(topo: dict) -> list[np.ndarray]:
    sx, sy = topo["transform"]["scale"]
    tx, ty = topo["transform"]["translate"]
    out = []
    for arc in topo["arcs"]:
        q = np.cumsum(np.array(arc, dtype=np.float64), axis=0)
        out.append(np.column_stack([q[:, 0] * sx + tx, q[:, 1] * sy + ty]))
    return out


def ring(arcs: list[np.ndarray], refs: list[int]) -> np.ndarray:
    parts = []
    for r in refs:
        a = arcs[r] if r >= 0 else arcs[~r][::-1]
        parts.append(a if not parts else a[1:])
    return np.concatenate(parts)


def clip(points: np.ndarray, lo: tuple[float, float], hi: tuple[float, float]) -> np.ndarray:
    """Sutherland-Hodgman against an axis-aligned box."""
    out = list(map(tuple, points))
    for axis, bound, keep_above in ((0, lo[0], True), (0, hi[0], False), (1, lo[1], True), (1, hi[1], False)):
        src, out = out, []
        if not src:
            break
        inside = (lambda p: p[axis] >= bound) if keep_above else (lambda p: p[axis] <= bound)
        prev = src[-1]
        for p in src:
            if inside(p) != inside(prev):
                t = (bound - prev[axis]) / (p[axis] - prev[axis])
                out.append(tuple(prev[i] + t * (p[i] - prev[i]) for i in range(2)))
            if inside(p):
                out.append(p)
            prev = p
    return np.array(out)


def simplify(points: np.ndarray, tol: float) -> np.ndarray:
    """Douglas-Peucker, iterative."""
    if len(points) < 4:
        return points
    keep = np.zeros(len(points), bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(points) - 1)]
    while stack:
        a, b = stack.pop()
        if b <= a + 1:
            continue
        seg = points[b] - points[a]
        rel = points[a + 1 : b] - points[a]
        norm = np.hypot(*seg)
        d = np.abs(seg[0] * rel[:, 1] - seg[1] * rel[:, 0]) / norm if norm else np.hypot(rel[:, 0], rel[:, 1])
        i = int(np.argmax(d))
        if d[i] > tol:
            keep[a + 1 + i] = True
            stack += [(a, a + 1 + i), (a + 1 + i, b)]
    return points[keep]


def main(path: str) -> None:
    topo = json.loads(Path(path).read_text())
    arcs = arcs_of(topo)
    countries = []
    for g in topo["objects"]["countries"]["geometries"]:
        polys = g["arcs"] if g["type"] == "MultiPolygon" else [g["arcs"]] if g["type"] == "Polygon" else []
        rings = []
        for poly in polys:
            for refs in poly[:1]:  # the outer ring: holes (lakes, enclaves) are not drawn
                pts = clip(ring(arcs, refs), (LON[0], LAT[0]), (LON[1], LAT[1]))
                if len(pts) < 3:
                    continue
                x, y = transform("EPSG:4326", "EPSG:3035", pts[:, 0].tolist(), pts[:, 1].tolist())
                km = np.round(np.column_stack([x, y]) / 1000.0)
                km = km[np.r_[True, np.any(np.diff(km, axis=0) != 0, axis=1)]]
                km = simplify(km, TOLERANCE_KM)
                if len(km) >= 3:
                    rings.append(km.astype(int).tolist())
        if rings:
            countries.append({"id": g.get("id"), "name": g["properties"]["name"], "rings": rings})
    doc = {
        "_source": "Natural Earth 1:50m admin-0 countries (public domain) via world-atlas 2.0.2; "
        "made by scripts/make_europe.py",
        "crs": "EPSG:3035",
        "unit": "km",
        "countries": sorted(countries, key=lambda c: c["name"]),
    }
    OUT.write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")
    print(f"wrote {OUT}: {len(countries)} countries, {OUT.stat().st_size // 1024} KB")


if __name__ == "__main__":
    main(sys.argv[1])
