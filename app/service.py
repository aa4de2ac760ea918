"""The store the settings describe, and its warm-up: for the app's lifespan and `siat warm`."""
from __future__ import annotations

import logging
import threading
import time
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


def warm(store: LandscapeStore | None = None) -> None:
    """Start EGL, load the compiled kernels and compile the shaders (a tiny view of each style,
    the default style first), so that the first view pays for none of it. EGL first: the
    render thread then compiles while this one loads the kernels (Mesa's compiler runs without
    the GIL)."""
    from engine import render
    from engine.landscape import generate
    from engine.spec import preset_spec

    try:
        render.start()
    except EngineError as e:  # no EGL here: grids still work; /readyz says so
        log.warning("render unavailable: %s", e)
        generate(preset_spec("MT00", n=5))
        return
    tiny = generate(preset_spec("MT00", n=5))
    for style in ("realistic", "schematic"):
        render.render_view(tiny, "baseline", render.ViewParams(style=style, width=32, height=24))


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
        except Exception:  # noqa: BLE001 - a failed warm-up leaves the first view to do it
            log.exception("warm-up failed")
        log.info("warm", extra={"fields": {"ms": round((time.perf_counter() - t) * 1e3, 1)}})
        done.set()

    threading.Thread(target=run, name="siat-warm", daemon=True).start()
    return done
