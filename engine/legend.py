"""Legends of a colour scheme, as SVG (text a browser or Flex draws) and PNG (Pillow): the
classes, highest at the top, each a swatch and its range; the title and unit above; the
ColorBrewer credit line below wherever a ColorBrewer scheme is shown (report 5.3.6)."""

from __future__ import annotations

import io
import textwrap
from dataclasses import dataclass
from xml.sax.saxutils import escape

from PIL import Image, ImageDraw, ImageFont

from .colours import Scheme, fmt, label
from .errors import InputError
from .preview import _ascii

WIDTH = 260
PAD = 10
ROW = 22
SWATCH = (26, 16)
MAX_CLASSES = 32


@dataclass(frozen=True)
class Row:
    colour: str
    text: str


def rows(
    palette: Scheme,
    edges: list[float | None] | None = None,
    classes: list[int] | None = None,
    reverse: bool = False,
) -> list[Row]:
    """The legend's rows, lowest class first. Without edges, every colour of the scheme with
    its name (binary and traffic-light schemes) or its class score (-4 .. +4)."""
    colours = palette.colours[::-1] if reverse else palette.colours
    k = len(colours)
    if edges is None:
        if classes is not None:
            raise InputError(("classes", "needs edges: the classes' bounds"))
        if palette.labels:
            names = palette.labels[::-1] if reverse else palette.labels
        else:
            names = tuple(f"{i - k // 2:+d}" if i != k // 2 else "0" for i in range(k))
        return [Row(c, n) for c, n in zip(colours, names)]
    n = len(edges) - 1
    problems = []
    if n < 1 or n > MAX_CLASSES:
        problems.append(("edges", f"must be 2 to {MAX_CLASSES + 1} class edges (got {len(edges)})"))
    inner = [e for e in edges[1:-1]]
    if any(e is None for e in inner):
        problems.append(("edges", "only the first and the last edge may be empty (an open end class)"))
    finite = [e for e in edges if e is not None]
    if any(not b >= a for a, b in zip(finite, finite[1:])):
        problems.append(("edges", "must be ascending"))
    if classes is None:
        if n == k:
            classes = list(range(k))
        elif 1 <= n <= MAX_CLASSES:
            problems.append(
                (
                    "classes",
                    f"required unless there are {k} classes: the colour index (0..{k - 1}) "
                    "of each class, as classify gives them",
                )
            )
    if classes is not None:
        if len(classes) != n:
            problems.append(("classes", f"must give one colour index per class: {n} (got {len(classes)})"))
        if any(not 0 <= c < k for c in classes):
            problems.append(("classes", f"colour indices of {palette.id} are 0..{k - 1}"))
    if problems:
        raise InputError(problems)
    return [Row(colours[c], label(lo, hi)) for c, lo, hi in zip(classes, edges[:-1], edges[1:])]


def _lines(palette: Scheme, title: str | None, units: str | None) -> tuple[list[str], list[str]]:
    head = [t for t in (title, f"({units})" if units else None) if t]
    foot = textwrap.wrap(palette.credit, 44) if palette.credit else []
    return head, foot


def svg(palette: Scheme, legend_rows: list[Row], title: str | None = None, units: str | None = None) -> bytes:
    head, foot = _lines(palette, title, units)
    y = PAD
    parts = []
    for i, text in enumerate(head):
        y += 16
        weight = ' font-weight="bold"' if i == 0 and title else ""
        parts.append(f'<text x="{PAD}" y="{y}" font-size="13"{weight}>{escape(text)}</text>')
    y += 8 if head else 0
    for r in reversed(legend_rows):  # the highest class on top
        parts.append(
            f'<rect x="{PAD}" y="{y + 3}" width="{SWATCH[0]}" height="{SWATCH[1]}" fill="{r.colour}" '
            'stroke="#666666" stroke-width="1"/>'
        )
        parts.append(
            f'<text x="{PAD + SWATCH[0] + 8}" y="{y + 16}" font-size="13">'
            f"{escape(r.text.replace('-', chr(0x2212)))}</text>"
        )
        y += ROW
    y += 4
    for text in foot:
        y += 12
        parts.append(f'<text x="{PAD}" y="{y}" font-size="10" fill="#444444">{escape(text)}</text>')
    height = y + PAD
    body = "\n".join(parts)
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" '
        f'viewBox="0 0 {WIDTH} {height}" font-family="DejaVu Sans, Arial, sans-serif" role="img">\n'
        f'<rect width="{WIDTH}" height="{height}" fill="#ffffff"/>\n{body}\n</svg>\n'
    ).encode()


#: Pillow's built-in font has ASCII glyphs only: the signs a unit or label may hold, in ASCII.
_SIGNS = str.maketrans(
    {
        "€": "EUR",
        "²": "2",
        "³": "3",
        "−": "-",
        "≥": ">=",
        "≤": "<=",
        "µ": "u",
        "°": " deg",
        "×": "x",
        "‰": " per mille",
        "–": "-",
    }
)


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType
        return ImageFont.load_default()


def png(palette: Scheme, legend_rows: list[Row], title: str | None = None, units: str | None = None) -> bytes:
    head, foot = _lines(palette, title, units)
    height = PAD + 16 * len(head) + (8 if head else 0) + ROW * len(legend_rows) + 4 + 12 * len(foot) + PAD + 4
    img = Image.new("RGB", (WIDTH, height), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    big, small = _font(13), _font(10)
    y = PAD
    for text in head:
        draw.text((PAD, y + 2), _ascii(text.translate(_SIGNS)), fill=(0, 0, 0), font=big)
        y += 16
    y += 8 if head else 0
    for r in reversed(legend_rows):
        rgb = tuple(int(r.colour[i : i + 2], 16) for i in (1, 3, 5))
        draw.rectangle([PAD, y + 3, PAD + SWATCH[0], y + 3 + SWATCH[1]], fill=rgb, outline=(102, 102, 102))
        draw.text((PAD + SWATCH[0] + 8, y + 4), _ascii(r.text.translate(_SIGNS)), fill=(0, 0, 0), font=big)
        y += ROW
    y += 4
    for text in foot:
        draw.text((PAD, y + 2), text, fill=(68, 68, 68), font=small)
        y += 12
    out = io.BytesIO()
    img.save(out, format="PNG", optimize=False)
    return out.getvalue()


def edge_text(x: float | None) -> str:
    """An edge as the legend URL writes it (empty: open)."""
    return "" if x is None else fmt(x) if float(fmt(x)) == x else repr(float(x))
