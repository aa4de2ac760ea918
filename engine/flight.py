"""Single flight: one run per key at a time; whoever asks for a key while it runs shares that
run's outcome (its result or its exception) instead of starting another.

The one mechanism behind the cache's get_or_create, the store's landscapes and renders, and the
renderer's CPU scenes. A run is forgotten as soon as it ends, so nothing is kept: what should be
kept is the caller's to cache.
"""
from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from concurrent.futures import Future
from typing import Any


class SingleFlight:
    def __init__(self):
        self._lock = threading.Lock()
        self._runs: dict[Hashable, Future] = {}
        self.joined = 0  # calls that shared a run another call started


    def join(self, key: Hashable, start: Callable[[], Future]) -> tuple[Future, bool]:
        """(the future of key's run, whether this call started it): the run in flight, else
        ``start()``'s future (an executor's submit, say), which is in flight until it is done."""
        with self._lock:
            run = self._runs.get(key)
            if run is not None:
                self.joined += 1
                return run, False
            run = self._runs[key] = start()
        run.add_done_callback(lambda done: self._end(key, done))
        return run, True

    def run(self, key: Hashable, fn: Callable[[], Any]) -> tuple[Any, bool]:
        """(fn's result, whether this call ran fn): fn runs here unless a run of key is in
        flight, which is waited for instead; its exception is raised in every caller."""
        run, leader = self.join(key, Future)
        if not leader:
            return run.result(), False
        try:
            result = fn()
        except BaseException as e:
            run.set_exception(e)
            raise
        run.set_result(result)
        return result, True

    def __contains__(self, key: Hashable) -> bool:
        """Whether a run of key is in flight now."""
        with self._lock:
            return key in self._runs

    def __len__(self) -> int:
        """Runs in flight now."""
        with self._lock:
            return len(self._runs)

    def _end(self, key: Hashable, done: Future) -> None:
        with self._lock:
            if self._runs.get(key) is done:
                del self._runs[key]
