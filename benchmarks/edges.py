"""How anti-aliased a view is: the share of pixels along strong edges that take an intermediate
value, measured against a 2x supersampled render of the same view (the reference: each of its
pixels the mean of four samples). Used by benchmarks/render.py and tests/render/test_antialias.py.

* Strong edges are found in the reference: pixels whose 3 x 3 neighbourhood spans at least
  ``EDGE_SPAN`` luma levels (of 255): the horizon, roofs, tree crowns, ink lines.
* A pixel there takes an intermediate value when its luma lies inside its own neighbourhood's
  range, at least ``MARGIN`` of that range away from both ends (an aliased pixel is one side's
  colour or the other's; a smoothed one is in between).
"""
from __future__ import annotations

import numpy as np

EDGE_SPAN = 64.0
MARGIN = 0.2


def luma(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img, float)
    return img[..., 0] * 0.299 + img[..., 1] * 0.587 + img[..., 2] * 0.114


def downsample(img: np.ndarray, factor: int = 2) -> np.ndarray:
    """The mean of each factor x factor block (a supersampled render brought to its size)."""
    h, w = img.shape[0] // factor, img.shape[1] // factor
    return np.asarray(img, float)[:h * factor, :w * factor].reshape(h, factor, w, factor, -1).mean((1, 3))


def _neighbourhood_range(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    padded = np.pad(values, 1, mode="edge")
    h, w = values.shape
    stack = np.stack([padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    return stack.min(0), stack.max(0)


def strong_edges(reference: np.ndarray) -> np.ndarray:
    """Pixels (bool mask) whose 3 x 3 neighbourhood in the reference spans EDGE_SPAN or more."""
    lo, hi = _neighbourhood_range(luma(reference))
    return hi - lo >= EDGE_SPAN


def intermediate_share(img: np.ndarray, edges: np.ndarray) -> float:
    """Share of the ``edges`` pixels whose luma is between their neighbours' (see above)."""
    values = luma(img)
    lo, hi = _neighbourhood_range(values)
    span = hi - lo
    between = (values > lo + MARGIN * span) & (values < hi - MARGIN * span) & (span > EDGE_SPAN / 4)
    return float(between[edges].mean())


def edge_shares(raw: np.ndarray, smoothed: np.ndarray, supersampled: np.ndarray) -> dict[str, float]:
    """Intermediate shares of a view without and with anti-aliasing and of its 2x supersampled
    render (twice the width and height), on the reference's strong edges."""
    reference = downsample(supersampled)
    edges = strong_edges(reference)
    return {"edge_pixels": round(float(edges.mean()), 4), "raw": round(intermediate_share(raw, edges), 3),
            "antialiased": round(intermediate_share(smoothed, edges), 3),
            "supersampled_2x": round(intermediate_share(reference, edges), 3)}
