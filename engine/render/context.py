"""The one OpenGL context of the process and the one thread that owns it.

A moderngl context is current in one thread only: calls from any other thread draw nothing and
raise nothing (black images). So the context is created inside a dedicated daemon thread and
every GL call runs there; callers hand a job to :func:`run` and block until it is done. Jobs run
one at a time, in the order submitted; jobs submitted under :func:`in_background` (the
warm-up) only when no other job waits, so that a request's view never queues behind them.

The context is headless EGL: Mesa's llvmpipe on machines without a GPU, the GPU's driver where
there is one. If EGL cannot start, :class:`engine.errors.RenderUnavailable` says which system
packages provide it.
"""
from __future__ import annotations

import itertools
import queue
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from contextlib import contextmanager
from typing import Any

from ..errors import RenderUnavailable

PACKAGES_HINT = ("install the Debian packages libegl1, libopengl0 and libgl1-mesa-dri "
                 "(glvnd's EGL and OpenGL, Mesa's llvmpipe driver, which renders on the CPU)")

# moderngl's EGL backend (glcontext) opens the unversioned libEGL.so/libGL.so by default, which only
# the -dev packages install. The versioned sonames are what the runtime packages ship: glvnd's
# libOpenGL.so.0 (libopengl0: OpenGL without GLX) first, libGL.so.1 (libgl1) where only that is
# there, the unversioned names last (a machine with the -dev packages, or another libGL layout).
LIBRARY_PAIRS = (("libOpenGL.so.0", "libEGL.so.1"), ("libGL.so.1", "libEGL.so.1"),
                 ("libGL.so", "libEGL.so"))


def create_context():
    """A standalone EGL context from the first loadable pair of versioned GL/EGL libraries."""
    import moderngl

    errors = []
    for libgl, libegl in LIBRARY_PAIRS:
        try:
            return moderngl.create_standalone_context(backend="egl", libgl=libgl, libegl=libegl)
        except Exception as e:
            errors.append(f"{libgl}/{libegl}: {e}")
    raise RuntimeError("; ".join(errors))


#: Queue priorities: requests' jobs, then background ones, then the end of the thread.
URGENT, BACKGROUND, END = 0, 1, 2

_local = threading.local()


@contextmanager
def in_background() -> Iterator[None]:
    """Jobs this thread submits meanwhile wait for every other job (the warm-up's)."""
    _local.background = True
    try:
        yield
    finally:
        _local.background = False


class RenderThread:
    """Owns the context; runs ``job(ctx, state)`` calls one after the other, requests' jobs
    before background ones, each kind in the order submitted.

    ``state`` is a dict private to the thread, where renderers keep their GL objects
    (programs, framebuffers, scenes) between jobs.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._jobs: queue.PriorityQueue = queue.PriorityQueue()
        self._order = itertools.count()
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._failure: str | None = None
        self.info: dict[str, Any] = {}

    def start(self) -> None:
        """Start the thread and its context (idempotent); RenderUnavailable if EGL fails."""
        with self._lock:
            if self._thread is None:
                self._ready.clear()
                self._failure = None
                self._thread = threading.Thread(target=self._main, name="siat-render", daemon=True)
                self._thread.start()
        self._ready.wait()
        if self._failure is not None:
            raise RenderUnavailable(self._failure)

    def run(self, job: Callable[[Any, dict], Any]) -> Any:
        """Run ``job(ctx, state)`` on the render thread and return (or raise) its result."""
        self.start()
        future: Future = Future()
        priority = BACKGROUND if getattr(_local, "background", False) else URGENT
        self._jobs.put((priority, next(self._order), (job, future)))
        return future.result()

    def stop(self) -> None:
        """Release the context and end the thread; a later run() starts a fresh one."""
        with self._lock:
            thread, self._thread = self._thread, None
        if thread is not None and thread.is_alive():
            self._jobs.put((END, next(self._order), None))
            thread.join()

    def _main(self) -> None:
        try:
            ctx = create_context()
            self.info = dict(vendor=ctx.info["GL_VENDOR"], renderer=ctx.info["GL_RENDERER"],
                             version=ctx.info["GL_VERSION"])
        except Exception as e:
            self._failure = f"OpenGL (EGL) could not start: {e}; {PACKAGES_HINT}"
            with self._lock:
                self._thread = None
            self._ready.set()
            return
        self._ready.set()
        state: dict = {}
        while True:
            item = self._jobs.get()[2]
            if item is None:
                break
            job, future = item
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(job(ctx, state))
            except BaseException as e:
                future.set_exception(e)
        for obj in state.values():
            release = getattr(obj, "release", None)
            if release is not None:
                release()
        ctx.release()


_RENDER_THREAD = RenderThread()


def start() -> None:
    """Start the render thread now (e.g. when a server starts), not at the first view."""
    _RENDER_THREAD.start()


def run(job: Callable[[Any, dict], Any]) -> Any:
    return _RENDER_THREAD.run(job)


def stop() -> None:
    _RENDER_THREAD.stop()


def info() -> dict[str, Any]:
    """GL vendor, renderer and version of the running context (empty before start())."""
    return dict(_RENDER_THREAD.info)


def identity() -> str:
    """What decides a view's bytes besides its input and this code: the OpenGL implementation
    and device as GL names them (llvmpipe with its LLVM and vector width, or a GPU and its
    driver), for the cache keys, so that replicas on different renderers never share a key.
    Starts the context (RenderUnavailable without EGL)."""
    _RENDER_THREAD.start()
    found = _RENDER_THREAD.info
    return f"{found['vendor']}; {found['renderer']}; {found['version']}"
