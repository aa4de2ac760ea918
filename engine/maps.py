"""Thematic map images (report 6.4), drawn here rather than fetched from map tiles: a
landscape's land use (the report's colours, hill-shaded) or its change between the baseline
and a policy case (BrBG, classified by engine.colours), and an indicator over Europe's
outlines. Each takes a bounding box and a size, as a WMS GetMap does, so a client zooms and
pans by asking for another box."""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .colours import SCHEMES, classify
from .errors import InputError, NotFoundError
from .europe import EUROPE_BBOX, member_states, outlines
from .landuse import BY_KEY, KEYS, LAND_USES
from .preview import _ascii, _hillshade, scenario_map

MAX_PX = 2048
BLOCKS = (1, 2, 4, 8, 16, 32)
CHANGE_SCHEME = "BrBG9"
CHANGE_RANGE = (-100.0, 100.0)  # net change of a block, % of its area: the potential range
SEA, LAND, EU_LAND, BORDER = (214, 230, 240), (236, 236, 232), (250, 250, 248), (150, 150, 150)


@dataclass(frozen=True)
class Window:
    """What a map image shows: x0, y0, x1, y1 in its CRS's metres, at width x height px."""

    x0: float
    y0: float
    x1: float
    y1: float
    width: int
    height: int

    def pixel_centres(self) -> tuple[np.ndarray, np.ndarray]:
        xs = self.x0 + (np.arange(self.width) + 0.5) * (self.x1 - self.x0) / self.width
        ys = self.y1 - (np.arange(self.height) + 0.5) * (self.y1 - self.y0) / self.height
        return xs, ys

    def to_px(self, x, y, scale: float = 1.0):
        return (
            (np.asarray(x) - self.x0) / (self.x1 - self.x0) * self.width * scale,
            (self.y1 - np.asarray(y)) / (self.y1 - self.y0) * self.height * scale,
        )


def window(bbox: str | None, width: int, height: int, default: tuple[float, float, float, float]) -> Window:
    """A Window from a 'x0,y0,x1,y1' query value (None: the default box)."""
    problems = []
    for name, v in (("width", width), ("height", height)):
        if not 16 <= v <= MAX_PX:
            problems.append((name, f"must be 16..{MAX_PX} px"))
    box = default
    if bbox is not None:
        try:
            box = tuple(float(p) for p in bbox.split(","))
        except ValueError:
            box = ()
        if len(box) != 4 or not all(math.isfinite(b) for b in box):
            problems.append(("bbox", "must be x0,y0,x1,y1: four numbers, metres"))
        elif not (box[0] < box[2] and box[1] < box[3]):
            problems.append(("bbox", "must have x0 < x1 and y0 < y1"))
        elif max(abs(b) for b in box) > 1e8:
            problems.append(("bbox", "must lie within +-100 000 km"))
    if problems:
        raise InputError(problems)
    return Window(*box, width, height)


def _png(pixels: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(pixels).save(out, format="PNG", optimize=False)
    return out.getvalue()


# --- a landscape's land use and its changes -------------------------------------------------


def landscape_extent(ls) -> tuple[float, float, float, float]:
    rows, cols = ls.dem.shape
    return (0.0, 0.0, cols * ls.cellsize, rows * ls.cellsize)


def _sample(ls, win: Window, rgb: np.ndarray) -> np.ndarray:
    """(height, width, 4) RGBA: the cells under each pixel centre (nearest), transparent off the landscape."""
    rows, cols = ls.dem.shape
    xs, ys = win.pixel_centres()
    c = np.floor(xs / ls.cellsize).astype(np.int64)
    r = rows - 1 - np.floor(ys / ls.cellsize).astype(np.int64)
    cin, rin = (c >= 0) & (c < cols), (r >= 0) & (r < rows)
    out = np.zeros((win.height, win.width, 4), np.uint8)
    sub = rgb[np.clip(r, 0, rows - 1)][:, np.clip(c, 0, cols - 1)]
    mask = rin[:, None] & cin[None, :]
    out[..., :3] = sub
    out[..., 3] = np.where(mask, 255, 0)
    out[~mask, :3] = 0
    return out


def change_summary(ls, policy: str) -> dict[str, dict[str, float]]:
    """Per land use: cells gained and lost between the baseline and the policy, and their hectares."""
    base, pol = ls.baseline.landuse, ls.scenarios[policy].landuse
    ha = ls.cellsize**2 / 10_000
    out = {}
    for lu in LAND_USES:
        gained = int(np.count_nonzero((pol == lu.code) & (base != lu.code)))
        lost = int(np.count_nonzero((base == lu.code) & (pol != lu.code)))
        out[lu.key] = {
            "gained_cells": gained,
            "lost_cells": lost,
            "gained_ha": gained * ha,
            "lost_ha": lost * ha,
            "baseline_ha": int(np.count_nonzero(base == lu.code)) * ha,
            "policy_ha": int(np.count_nonzero(pol == lu.code)) * ha,
        }
    return out


def layer_of(ls, name: str) -> tuple[str, str | None]:
    """('landuse', scenario) or ('changes', policy) of a map layer name."""
    if name.endswith("-changes"):
        policy = name.removesuffix("-changes")
        if policy in ls.scenarios and policy != "baseline":
            return "changes", policy
    elif name in ls.scenarios:
        return "landuse", name
    names = [*ls.scenarios, *[f"{p}-changes" for p in ls.scenarios if p != "baseline"]]
    raise NotFoundError(f"map {name!r}: this landscape's maps are {', '.join(names)}", "layer")


def change_grid(ls, policy: str, land_use: str | None, block: int):
    """(land use, per-cell net change of its block in % of the block, the classification of the
    blocks). The default land use is the one with the most cells changed."""
    if block not in BLOCKS:
        raise InputError(("block", f"must be one of {', '.join(map(str, BLOCKS))} (cells per block side)"))
    summary = change_summary(ls, policy)
    if land_use is None:
        land_use = max(
            KEYS, key=lambda k: (summary[k]["gained_cells"] + summary[k]["lost_cells"], -KEYS.index(k))
        )
    elif land_use not in BY_KEY:
        raise InputError(("land_use", f"must be one of {', '.join(KEYS)} (got {land_use!r})"))
    code = BY_KEY[land_use].code
    base, pol = ls.baseline.landuse, ls.scenarios[policy].landuse
    net = ((pol == code) & (base != code)).astype(np.float64) - ((base == code) & (pol != code))
    rows, cols = net.shape
    if block > 1:
        pr, pc = -rows % block, -cols % block
        padded = np.pad(net, ((0, pr), (0, pc)))
        blocks = padded.reshape(padded.shape[0] // block, block, padded.shape[1] // block, block).sum(
            axis=(1, 3)
        )
        counts = (
            np.pad(np.ones_like(net), ((0, pr), (0, pc)))
            .reshape(blocks.shape[0], block, blocks.shape[1], block)
            .sum(axis=(1, 3))
        )
        pct = blocks / counts * 100.0
        net = np.repeat(np.repeat(pct, block, axis=0), block, axis=1)[:rows, :cols]
    else:
        net = net * 100.0
    values = np.unique(net)
    result = classify(values.tolist(), "equal", CHANGE_SCHEME, value_range=CHANGE_RANGE)
    return land_use, net, result, values


def landscape_map(ls, name: str, win: Window, land_use: str | None = None, block: int = 1) -> bytes:
    kind, scenario = layer_of(ls, name)
    if kind == "landuse":
        if land_use is not None or block != 1:
            raise InputError(
                [
                    (f, "only a -changes map takes it")
                    for f, v in (("land_use", land_use), ("block", block != 1))
                    if v
                ]
            )
        return _png(_sample(ls, win, scenario_map(ls, scenario, highlight=False)))
    return _png(_sample(ls, win, change_rgb(ls, scenario, land_use, block)))


def change_rgb(ls, policy: str, land_use: str | None = None, block: int = 1) -> np.ndarray:
    """(rows, cols, 3) uint8 of a change map: a land use's net change per block in BrBG, the
    relief shaded where nothing changed (for this module's maps and the WMS)."""
    _, net, result, values = change_grid(ls, policy, land_use, block)
    lut = {float(v): SCHEMES[CHANGE_SCHEME].rgb(c) for v, c in zip(values, result.class_of)}
    rgb = np.zeros((*net.shape, 3), np.float64)
    for v, colour in lut.items():
        rgb[net == v] = colour
    shade = _hillshade(ls.dem, ls.cellsize)[..., None]
    unchanged = net == 0
    rgb[unchanged] = rgb[unchanged] * (0.72 + 0.28 * shade[unchanged])  # relief where nothing changed
    return np.clip(rgb, 0, 255).astype(np.uint8)


# --- an indicator over Europe ---------------------------------------------------------------


@dataclass(frozen=True)
class Symbol:
    """A region on the indicator map: a member state (its outline filled) or a NUTS region (a
    disc at its location, EPSG:3035 metres)."""

    region: str
    colour: str | None  # None: no value
    x: float | None = None
    y: float | None = None


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:
        return ImageFont.load_default()


def _rgb(hex_colour: str) -> tuple[int, int, int]:
    return tuple(int(hex_colour[i : i + 2], 16) for i in (1, 3, 5))


def europe_map(symbols: list[Symbol], win: Window) -> bytes:
    """Europe's outlines (EU members lighter than the rest, the sea coloured: report 5.2.1), member
    states filled with their class colour, NUTS regions as discs; drawn at twice the size and
    scaled down, for smooth edges."""
    ss = 2
    img = Image.new("RGB", (win.width * ss, win.height * ss), SEA)
    draw = ImageDraw.Draw(img)
    states = member_states()
    fills = {s.region.upper(): s.colour for s in symbols if s.x is None}
    iso_to_code = {row["iso_numeric"]: code for code, row in states.items()}
    for country in outlines():
        code = iso_to_code.get(country["id"])
        if code is None:
            fill = LAND
        elif code in fills:
            fill = _rgb(fills[code]) if fills[code] else EU_LAND
        else:
            fill = EU_LAND
        for ring in country["rings"]:
            px, py = win.to_px(ring[:, 0] * 1000.0, ring[:, 1] * 1000.0, ss)
            if px.max() < 0 or py.max() < 0 or px.min() > win.width * ss or py.min() > win.height * ss:
                continue
            pts = list(zip(np.clip(px, -1e5, 1e5).tolist(), np.clip(py, -1e5, 1e5).tolist()))
            draw.polygon(pts, fill=fill, outline=BORDER if code is None else (90, 90, 90), width=ss)
    font = _font(12 * ss)
    for s in symbols:
        if s.x is None:
            continue
        px, py = win.to_px(s.x, s.y, ss)
        r = 7 * ss
        draw.ellipse(
            [px - r, py - r, px + r, py + r],
            fill=_rgb(s.colour) if s.colour else (200, 200, 200),
            outline=(0, 0, 0),
            width=ss,
        )
        draw.text(
            (px + r + 3 * ss, py - r),
            _ascii(s.region),
            fill=(0, 0, 0),
            font=font,
            stroke_width=ss,
            stroke_fill=(255, 255, 255),
        )
    small = img.resize((win.width, win.height), Image.LANCZOS)
    return _png(np.asarray(small))


def europe_window(bbox: str | None, width: int, height: int) -> Window:
    return window(bbox, width, height, EUROPE_BBOX)


@lru_cache(maxsize=4096)
def lonlat_to_laea(lon: float, lat: float) -> tuple[float, float]:
    from rasterio.warp import transform

    x, y = transform("EPSG:4326", "EPSG:3035", [lon], [lat])
    return float(x[0]), float(y[0])
