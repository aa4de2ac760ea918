"""Real DEMs to measure generated terrain against (the project's shared reference data, see its
README; matplotlib's Jacksboro sample when matplotlib is installed), cut into windows the size
of a generated tile at its 20 m cells.

Big Tujunga (SRTM, 30 m) is resampled bilinearly to 20 m (bilinear adds no new pits or
peaks); Jacksboro (3 arc-seconds, about 74 x 93 m) is kept at its own cells (resampling it 4x
would invent its slopes), so its slopes are not comparable one to one.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def reference_dir() -> Path | None:
    """SIAT_REFERENCE_DATA, else ../shared/data/reference beside the checkout (as CI lays it),
    else /work/shared/data/reference; None when there is none."""
    candidates = [
        os.environ.get("SIAT_REFERENCE_DATA"),
        ROOT.parent / "shared" / "data" / "reference",
        ROOT / "shared" / "data" / "reference",
        Path("/work/shared/data/reference"),
    ]
    for c in candidates:
        if c and (Path(c) / "dem").is_dir():
            return Path(c)
    return None


@functools.lru_cache(maxsize=4)
def bigtujunga(cellsize: float = 20.0) -> np.ndarray:
    import rasterio
    from scipy.ndimage import zoom

    base = reference_dir()
    if base is None:
        raise FileNotFoundError("no reference data (set SIAT_REFERENCE_DATA)")
    with rasterio.open(base / "dem" / "bigtujunga-srtm30.tif") as src:
        dem = src.read(1).astype(np.float64)
        native = float(src.res[0])
    return zoom(dem, native / cellsize, order=1) if native != cellsize else dem


def windows(dem: np.ndarray, size: int = 257, stride: int | None = None) -> list[np.ndarray]:
    stride = stride or size
    return [
        dem[r : r + size, c : c + size]
        for r in range(0, dem.shape[0] - size + 1, stride)
        for c in range(0, dem.shape[1] - size + 1, stride)
    ]


def jacksboro() -> tuple[np.ndarray, float] | None:
    """(DEM m, cell size m) of matplotlib's Jacksboro fault sample, or None without matplotlib.
    Its cells are 3 arc-seconds: about 93 m north-south, 74 m east-west at 36.3 N; the mean
    (83 m) is used."""
    try:
        from matplotlib import cbook
    except ImportError:
        return None
    data = cbook.get_sample_data("jacksboro_fault_dem.npz")  # an NpzFile already
    dem = data["elevation"].astype(np.float64)
    dx = float(data["dx"]) * 111320.0 * np.cos(np.radians(36.3))
    dy = float(data["dy"]) * 111320.0
    return dem, 0.5 * (dx + dy)
