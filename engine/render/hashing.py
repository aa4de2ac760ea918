"""Counter-based hashing (splitmix64), so that a cell's trees, fields and houses depend on
nothing but the seed and the cell: a cell that did not change between scenarios gets the very
same ones, and baseline and policy views differ only where the land use did.

The numpy functions and the one-value kernels (for inside numba loops) give the same numbers.
"""
from __future__ import annotations

import numpy as np
from numba import njit

_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
#: The golden-ratio increment of splitmix64, added before each key.
GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def splitmix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser, elementwise on uint64."""
    with np.errstate(over="ignore"):
        x = x ^ (x >> np.uint64(30))
        x = x * _M1
        x = x ^ (x >> np.uint64(27))
        x = x * _M2
        return x ^ (x >> np.uint64(31))


@njit(cache=True)
def splitmix1(x):
    """splitmix64 finaliser on one uint64 (inside kernels); the same as splitmix."""
    x = x ^ (x >> np.uint64(30))
    x = x * _M1
    x = x ^ (x >> np.uint64(27))
    x = x * _M2
    return x ^ (x >> np.uint64(31))


def seed_hash(seed: int) -> np.uint64:
    """The start of every hash chain of a seed."""
    return splitmix(np.uint64(seed & 0xFFFFFFFFFFFFFFFF) + GOLDEN)


def uniform(seed: int, *keys: np.ndarray) -> np.ndarray:
    """Deterministic uniform [0, 1) floats, one per element of the broadcast keys."""
    with np.errstate(over="ignore"):
        h = seed_hash(seed)
        for k in keys:
            h = splitmix(h ^ (np.asarray(k).astype(np.uint64) + GOLDEN))
    return (h >> np.uint64(40)).astype(np.float64) / float(1 << 24)


@njit(cache=True)
def unit(h):
    """A hash as a uniform float in [0, 1), as :func:`uniform` makes it."""
    return float(h >> np.uint64(40)) / 16777216.0


@njit(cache=True)
def chain(h, k):
    """One key step of :func:`uniform`'s hash chain (negative keys wrap, as numpy casts them)."""
    return splitmix1(h ^ (np.uint64(k) + GOLDEN))
