"""Shared test helpers: the preset landscapes, generated once per session (deterministic)."""
import functools

from engine.landscape import generate
from engine.spec import preset_spec

PRESETS = ("RO024", "MT00", "DE14", "SE061")


@functools.lru_cache(maxsize=None)
def preset_landscape(region: str, seed: int = 1, n: int = 8):
    return generate(preset_spec(region, seed=seed, n=n))
