"""LandscapeStore's view path: each render is written to the cache once, also when the request
that asked for it gave up waiting (Busy), so the retry is a hit."""
import time

import pytest

from engine.cache import LayeredCache, MemoryStore
from engine.errors import Busy
from engine.render import ViewParams
from engine.store import LandscapeStore


class CountingStore(MemoryStore):
    """A real memory store that also counts the puts of each key."""

    def __init__(self):
        super().__init__(64 << 20)
        self.puts: dict[str, int] = {}

    def put(self, key, data):
        self.puts[key] = self.puts.get(key, 0) + 1
        super().put(key, data)


def store_with(views: CountingStore, render_timeout_s: float) -> LandscapeStore:
    return LandscapeStore(LayeredCache([views]), None, render_timeout_s=render_timeout_s)  # presets only


def test_a_render_is_cached_once_and_then_hit():
    views = CountingStore()
    store = store_with(views, 60)
    try:
        params = ViewParams.parse({"width": 64, "height": 48, "yaw": 10})
        data, key, hit = store.view("MT00", "baseline", params)
        time.sleep(0.2)  # a late second write, if there were one, would land by now
        assert not hit and views.puts[key] == 1
        again, key2, hit2 = store.view("MT00", "baseline", params)
        assert hit2 and key2 == key and again == data and views.puts[key] == 1
    finally:
        store.close()


def test_a_render_outlasting_its_request_still_lands_in_the_cache():
    views = CountingStore()
    store = store_with(views, 0.001)
    try:
        store.landscape("MT00")  # generated now, so the timeout is the render's
        params = ViewParams.parse({"width": 640, "height": 480, "yaw": 20})
        with pytest.raises(Busy):
            store.view("MT00", "CAP209", params)
        key = store.view_key("MT00", "CAP209", params)
        for _ in range(600):
            if key in views.puts:
                break
            time.sleep(0.05)
        assert views.puts.get(key) == 1
        _, _, hit = store.view("MT00", "CAP209", params)
        assert hit
    finally:
        store.close()
