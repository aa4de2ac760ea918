"""The member states (engine/data/member_states.json) and Europe's outlines
(engine/data/europe.json, made by scripts/make_europe.py), for the Visualisation Matrix's
country order selector and the thematic map. Coordinates are EPSG:3035 (ETRS89-LAEA), the
grids' CRS; outlines in km."""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

import numpy as np

#: The map's default extent, EPSG:3035 metres (x0, y0, x1, y1): the EU from the Azores'
#: longitude to Cyprus, Crete to the North Cape.
EUROPE_BBOX = (2_400_000.0, 1_300_000.0, 6_600_000.0, 5_450_000.0)

#: The orders the country order selector offers (report 6.2.1), each a sort key of a state.
ORDERS = {
    "alphabetical": ("name", False),
    "eu_entry": ("joined", False),
    "north_south": ("centroid_y", True),
    "west_east": ("centroid_x", False),
    "population": ("population", True),
    "area": ("area_km2", True),
}


def _load(name: str) -> dict:
    return json.loads(resources.files("engine").joinpath(f"data/{name}").read_text(encoding="utf-8"))


@lru_cache(maxsize=1)
def outlines() -> list[dict]:
    """[{id (ISO numeric), name, rings: [(n, 2) km arrays]}]"""
    return [
        {"id": c["id"], "name": c["name"], "rings": [np.asarray(r, np.float64) for r in c["rings"]]}
        for c in _load("europe.json")["countries"]
    ]


def _centroid(rings: list[np.ndarray]) -> tuple[float, float]:
    """Area-weighted centroid (shoelace) of the outer rings, metres."""
    a_sum, cx, cy = 0.0, 0.0, 0.0
    for r in rings:
        x, y = r[:, 0], r[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        a = cross.sum() / 2
        if a == 0:
            continue
        a_sum += a
        cx += ((x + xn) * cross).sum() / 6
        cy += ((y + yn) * cross).sum() / 6
    return (cx / a_sum * 1000.0, cy / a_sum * 1000.0) if a_sum else (float("nan"), float("nan"))


@lru_cache(maxsize=1)
def member_states() -> dict[str, dict]:
    """code (NUTS: DE, EL, UK) -> the table's row, with centroid_x / centroid_y (EPSG:3035 m)."""
    by_id = {c["id"]: c for c in outlines()}
    out = {}
    for s in _load("member_states.json")["states"]:
        row = dict(s)
        shape = by_id.get(s["iso_numeric"])
        row["centroid_x"], row["centroid_y"] = (
            (round(v) for v in _centroid(shape["rings"])) if shape else (None, None)
        )
        out[s["code"]] = row
    return out


def country_of(region: str) -> str | None:
    """The member state of a NUTS code (its first two letters), or None."""
    code = region[:2].upper()
    return code if code in member_states() else None


def source() -> str:
    return _load("member_states.json")["_source"]
