"""The store the settings describe, and its warm-up: for the app's lifespan and `siat warm`."""
from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .settings import Settings

if TYPE_CHECKING:   # imported where used: `siat serve` imports this module to start the warm-up
    from engine.cache import LayeredCache  # before anything heavy
    from engine.store import LandscapeStore

    from .metrics import Metrics

log = logging.getLogger("siat")


def build_store(settings: Settings, metrics: Metrics | None = None, *, specs: bool = True) -> LandscapeStore:
    """The store the settings describe; specs=False leaves out the spec store (presets only:
    `siat warm`, which has no use for users' landscapes)."""
    from engine.cache import build_cache
    from engine.specstore import open_spec_store
    from engine.store import LandscapeStore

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
    from engine.cache import DiskStore, LayeredCache, RedisStore

    old = Path(settings.cache_dir) / "specs"
    layers = [DiskStore(old, 256 << 20)] if old.is_dir() else []
    if settings.redis_url:
        layers.append(RedisStore(settings.redis_url))
    return LayeredCache(layers) if layers else None


#: The warm-up's views: tiny landscapes with and without water (the terrain shader's variants)
#: from the default camera, and a close-up where the near trees are meshes.
WARM_VIEWS = (("MT00", {}), ("DE14", {}), ("MT00", {"pitch": 8, "distance": 120, "width": 64, "height": 48}))


def warm(store: LandscapeStore | None = None) -> None:
    """Start EGL, load the compiled kernels and compile the shaders (tiny views of each style,
    the default style first), so that a first view pays for little of it. In the background
    on the render thread (engine.render.context.in_background): a request's view that arrives
    meanwhile goes first, and compiles what it draws with itself."""
    from engine import render
    from engine.errors import EngineError
    from engine.landscape import generate
    from engine.render import context
    from engine.spec import preset_spec

    try:
        render.start()
    except EngineError as e:  # no EGL here: grids still work; /readyz says so
        log.warning("render unavailable: %s", e)
        generate(preset_spec("MT00", n=5))
        return
    tiny = {region: generate(preset_spec(region, n=5)) for region in ("MT00", "DE14")}
    with context.in_background():
        for style in ("realistic", "schematic"):
            for region, camera in WARM_VIEWS:
                params = {"style": style, "width": 32, "height": 24, **camera}
                render.render_view(tiny[region], "baseline", render.ViewParams(**params))


_warming: threading.Event | None = None
_warming_lock = threading.Lock()


def warm_in_background() -> threading.Event:
    """The warm-up on a thread of its own, started once per process (by `siat serve` before it
    imports the app, so that compiling shaders overlaps the imports; else by the app's
    lifespan); the event is set when it is done. Requests are served meanwhile: grids at once,
    a view once the render thread has compiled what it draws with."""
    global _warming
    with _warming_lock:
        if _warming is not None:
            return _warming
        done = _warming = threading.Event()

    def run() -> None:
        t = time.perf_counter()
        try:
            warm()
        except Exception:
            log.exception("warm-up failed")
        log.info("warm", extra={"fields": {"ms": round((time.perf_counter() - t) * 1e3, 1)}})
        done.set()

    threading.Thread(target=run, name="siat-warm", daemon=True).start()
    return done
