"""Shared test helpers: the preset landscapes, generated once per session (deterministic)."""
import functools

import numpy as np

from engine.landscape import generate
from engine.spec import preset_spec

PRESETS = ("RO024", "MT00", "DE14", "SE061")


@functools.cache
def preset_landscape(region: str, seed: int = 1, n: int = 8):
    return generate(preset_spec(region, seed=seed, n=n))


def count_neighbours(landuse: np.ndarray, code: int) -> np.ndarray:
    """Range-one Moore neighbours of each cell holding ``code`` (the report's ch_4)."""
    mine = np.pad(landuse == code, 1).astype(np.uint8)
    rows, cols = landuse.shape
    return sum(mine[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
               for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc)
