"""The store the settings describe, and its warm-up: for the app's lifespan and `siat warm`."""
from __future__ import annotations

import logging
from pathlib import Path

from engine.cache import build_cache
from engine.errors import EngineError
from engine.store import LandscapeStore

from .metrics import Metrics
from .settings import Settings

log = logging.getLogger("siat")


def build_store(settings: Settings, metrics: Metrics | None = None) -> LandscapeStore:
    cache_dir = Path(settings.cache_dir)
    mb = 1 << 20
    cache = build_cache(settings.cache_memory_mb * mb, str(cache_dir / "views"), settings.cache_disk_mb * mb,
                        settings.redis_url, redis_ttl_s=settings.redis_ttl_s,
                        # another replica's render lock: waited for no longer than a render may take
                        lock_ttl_s=settings.render_timeout_s)
    # specs are what clients POSTed, not made again: the ones put while Redis is down are
    # written to it when it returns, so every replica knows their ids
    specs = build_cache(16 * mb, str(cache_dir / "specs"), 256 * mb, settings.redis_url, redis_replay=10_000)
    return LandscapeStore(cache, specs, max_n=settings.max_n, memo_size=settings.landscapes_in_memory,
                          render_timeout_s=settings.render_timeout_s,
                          on_generate=metrics.generate.observe if metrics else None,
                          on_render=metrics.render.observe if metrics else None)


def warm(store: LandscapeStore) -> None:
    """Load the compiled kernels, start EGL and compile both styles' shaders (a tiny view
    each), so that the first request pays for none of it. One after the other: both hold the
    GIL, and a thread for the GL side made the warm-up slower, not faster."""
    from engine.landscape import generate
    from engine.spec import preset_spec

    tiny = generate(preset_spec("MT00", n=5))
    try:
        from engine import render
        render.start()
        for style in ("realistic", "schematic"):
            render.render_view(tiny, "baseline", render.ViewParams(style=style, width=32, height=24))
    except EngineError as e:  # no EGL here: grids still work; /readyz says so
        log.warning("render unavailable: %s", e)
