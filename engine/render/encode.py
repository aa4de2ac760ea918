"""Pixels to JPEG or PNG, with the optional legend of the land uses in view.

Runs in the caller's thread (Pillow releases the GIL while it encodes), so the render thread
is free for the next view. Encoder settings are fixed, so the same pixels give the same bytes.
"""
from __future__ import annotations

import io
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

PNG_COMPRESS_LEVEL = 3   # level 6 (Pillow's default) costs several times the time for ~10 % less


@dataclass(frozen=True)
class LegendEntry:
    label: str
    rgb: tuple[int, int, int]


@lru_cache(maxsize=4)
def _font(size: int):
    try:
        return ImageFont.load_default(size=size)      # Pillow's bundled FreeType font
    except (TypeError, OSError):
        return ImageFont.load_default()


def draw_legend(img: Image.Image, entries: list[LegendEntry]) -> None:
    """A small box of swatches and labels in the lower-left corner, scaled to the image."""
    if not entries:
        return
    w, h = img.size
    size = max(9, min(18, round(min(w, h) / 48)))
    font = _font(size)
    draw = ImageDraw.Draw(img, "RGBA")
    pad, gap, swatch = size // 2, max(2, size // 4), size
    widths = [draw.textlength(e.label, font=font) for e in entries]
    box_w = int(pad * 3 + swatch + max(widths))
    box_h = int(pad * 2 + len(entries) * (swatch + gap) - gap)
    x0, y0 = pad, h - pad - box_h
    if x0 + box_w > w or y0 < 0:
        return  # too small an image for a legend
    draw.rectangle([x0, y0, x0 + box_w, y0 + box_h], fill=(255, 255, 255, 210), outline=(60, 60, 60, 255))
    for i, e in enumerate(entries):
        y = y0 + pad + i * (swatch + gap)
        draw.rectangle([x0 + pad, y, x0 + pad + swatch, y + swatch], fill=e.rgb + (255,),
                       outline=(40, 40, 40, 255))
        draw.text((x0 + 2 * pad + swatch, y + swatch / 2), e.label, fill=(20, 20, 20, 255), font=font,
                  anchor="lm")


def _image(pixels: np.ndarray) -> Image.Image:
    """An image of (h, w, 3) RGB or (h, w, 4) RGBX uint8 pixels (the fourth channel ignored);
    read-back pixels (a bottom-up buffer seen top row first) are wrapped without a copy."""
    h, w, channels = pixels.shape
    mode = "RGB" if channels == 3 else "RGBX"
    bottom_up = pixels[::-1]
    if bottom_up.flags.c_contiguous:
        return Image.frombuffer(mode, (w, h), bottom_up, "raw", mode, 0, -1)
    return Image.fromarray(np.ascontiguousarray(pixels[..., :3]), "RGB")


def encode(pixels: np.ndarray, fmt: str, quality: int, legend: list[LegendEntry] | None = None) -> bytes:
    """(h, w, 3) RGB or (h, w, 4) RGBX uint8 -> JPEG or PNG bytes (the same for both forms)."""
    img = _image(pixels)
    if img.mode != "RGB" and (legend or fmt == "png"):
        img = img.convert("RGB")      # the JPEG encoder takes RGBX as it is; PNG and drawing do not
    if legend:
        draw_legend(img, legend)
    out = io.BytesIO()
    if fmt == "png":
        img.save(out, "PNG", compress_level=PNG_COMPRESS_LEVEL)
    else:
        img.save(out, "JPEG", quality=quality, subsampling=0 if quality >= 90 else 2)
    return out.getvalue()
