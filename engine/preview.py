"""preview.png: the 2D land-use maps of a landscape side by side, with a legend, like the
report's figures 6-9; in the policy panels the changed cells are dark blue (figures 12-13)."""
from __future__ import annotations

import io
import unicodedata

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .landscape import Landscape
from .landuse import CHANGED_RGB, LAND_USES, palette

PANEL = 384        # px per map panel
MARGIN = 12
LEGEND_W = 300
TITLE_H = 24


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow built without FreeType
        return ImageFont.load_default()


#: Latin letters with no decomposition to an ASCII base letter.
_LATIN = str.maketrans({"Ø": "O", "ø": "o", "Đ": "D", "đ": "d", "Ł": "L", "ł": "l", "ß": "ss", "Æ": "AE",
                        "æ": "ae", "Œ": "OE", "œ": "oe", "Þ": "Th", "þ": "th", "ı": "i", "Ħ": "H", "ħ": "h"})


def _ascii(text: str) -> str:
    """Pillow's built-in font has ASCII glyphs only (others print as boxes), and a system font
    would make the preview differ between machines: 'Tübingen' prints as 'Tubingen', what has
    no Latin letters as '?'."""
    folded = unicodedata.normalize("NFKD", text.translate(_LATIN))
    return "".join(c if c.isascii() else ("" if unicodedata.combining(c) else "?") for c in folded)


def _hillshade(dem: np.ndarray, cellsize: float) -> np.ndarray:
    gy, gx = np.gradient(dem.astype(np.float32), cellsize)
    slope = np.arctan(np.hypot(gx, gy))
    aspect = np.arctan2(-gx, gy)
    az, alt = np.radians(315.0), np.radians(45.0)
    shade = np.sin(alt) * np.cos(slope) + np.cos(alt) * np.sin(slope) * np.cos(az - aspect)
    return np.clip(0.55 + 0.45 * shade, 0.0, 1.0)


def scenario_map(ls: Landscape, name: str, highlight: bool = True) -> np.ndarray:
    """(rows, cols, 3) uint8: land-use colours, lightly hill-shaded, changes in dark blue."""
    sc = ls.scenarios[name]
    rgb = palette()[sc.landuse].astype(np.float32)
    rgb *= _hillshade(ls.dem, ls.cellsize)[..., None] * 0.35 + 0.65
    if highlight and sc.changes is not None:
        rgb[sc.changes > 0] = CHANGED_RGB
    return np.clip(rgb, 0, 255).astype(np.uint8)


def render_preview(ls: Landscape) -> bytes:
    names = list(ls.scenarios)
    width = MARGIN + len(names) * (PANEL + MARGIN) + LEGEND_W
    height = TITLE_H + PANEL + 2 * MARGIN + 20
    img = Image.new("RGB", (width, max(height, 360)), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    title, small = _font(15), _font(12)
    for i, name in enumerate(names):
        x = MARGIN + i * (PANEL + MARGIN)
        tile = Image.fromarray(scenario_map(ls, name)).resize((PANEL, PANEL), Image.NEAREST)
        img.paste(tile, (x, TITLE_H + MARGIN))
        sc = ls.scenarios[name]
        label = name if sc.changes is None else f"{name}  ({int(np.count_nonzero(sc.changes))} cells changed)"
        draw.text((x, MARGIN // 2), label, fill=(0, 0, 0), font=title)
    km = ls.dem.shape[1] * ls.cellsize / 1000
    draw.text((MARGIN, TITLE_H + MARGIN + PANEL + 4),
              f"{ls.spec.region} {_ascii(ls.spec.name)}   "
              f"{km:.2f} x {ls.dem.shape[0] * ls.cellsize / 1000:.2f} km, "
              f"{ls.cellsize:g} m cells, seed {ls.spec.seed}", fill=(60, 60, 60), font=small)
    # legend: every land use, with its baseline share
    x0 = MARGIN + len(names) * (PANEL + MARGIN)
    y = TITLE_H + MARGIN
    cells = ls.dem.size
    base = ls.baseline.realized_cells
    for lu in LAND_USES:
        draw.rectangle([x0, y, x0 + 16, y + 14], fill=lu.rgb, outline=(80, 80, 80))
        draw.text((x0 + 24, y), f"{lu.label}  {100 * base[lu.key] / cells:.1f} %", fill=(0, 0, 0), font=small)
        y += 22
    if len(names) > 1:
        draw.rectangle([x0, y, x0 + 16, y + 14], fill=CHANGED_RGB, outline=(80, 80, 80))
        draw.text((x0 + 24, y), "changed against the baseline", fill=(0, 0, 0), font=small)
    out = io.BytesIO()
    img.save(out, format="PNG", optimize=False)
    return out.getvalue()
