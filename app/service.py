"""The store the settings describe, and its warm-up: for the app's lifespan and `siat warm`."""
from __future__ import annotations

import logging
from pathlib import Path

from engine.cache import DiskStore, LayeredCache, RedisStore, build_cache
from engine.errors import EngineError
from engine.specstore import open_spec_store
from engine.store import LandscapeStore

from .metrics import Metrics
from .settings import Settings

log = logging.getLogger("siat")


def build_store(settings: Settings, metrics: Metrics | None = None, *, specs: bool = True) -> LandscapeStore:
    """The store the settings describe; specs=False leaves out the spec store (presets only:
    `siat warm`, which has no use for users' landscapes)."""
    cache_dir = Path(settings.cache_dir)
    mb = 1 << 20
    cache = build_cache(settings.cache_memory_mb * mb, str(cache_dir / "views"), settings.cache_disk_mb * mb,
                        settings.redis_url, redis_ttl_s=settings.redis_ttl_s,
                        # another replica's render lock: waited for no longer than a render may take
                        lock_ttl_s=settings.render_timeout_s)
    spec_store = open_spec_store(settings.spec_db_url) if specs else None
    return LandscapeStore(cache, spec_store, legacy=legacy_specs(settings) if specs else None,
                          max_n=settings.max_n, landscapes_bytes=settings.landscapes_memory_mb * mb,
                          render_timeout_s=settings.render_timeout_s,
                          on_generate=metrics.generate.observe if metrics else None,
                          on_render=metrics.render.observe if metrics else None)


def legacy_specs(settings: Settings) -> LayeredCache | None:
    """Where specs lived before the spec store (SIAT_CACHE_DIR/specs, Redis `spec-<id>`), read on
    a miss so that ids handed out then keep working; for one release (0.2.x), then dropped."""
    old = Path(settings.cache_dir) / "specs"
    layers = [DiskStore(old, 256 << 20)] if old.is_dir() else []
    if settings.redis_url:
        layers.append(RedisStore(settings.redis_url))
    return LayeredCache(layers) if layers else None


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
