"""LandscapeStore's view path: each render is written to the cache once, also when the request
that asked for it gave up waiting (Busy), so the retry is a hit."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from engine.cache import LayeredCache, MemoryStore
from engine.errors import Busy
from engine.render import ViewParams
from engine.store import LandscapeStore

ROOT = Path(__file__).resolve().parent.parent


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


#: One replica: a store on the shared disk cache asks for a view; prints its key, hit, renderer.
REPLICA = """
import json, sys
from engine.cache import DiskStore, LayeredCache, MemoryStore
from engine.render import ViewParams, renderer_identity
from engine.store import LandscapeStore
store = LandscapeStore(LayeredCache([DiskStore(sys.argv[1], 64 << 20)]), None)
_, key, hit = store.view("MT00", "CAP209", ViewParams(width=96, height=72, yaw=15))
store.close()
print(json.dumps({"key": key, "hit": hit, "renderer": renderer_identity()}))
"""


def test_replicas_on_different_renderers_never_share_a_view_key(tmp_path):
    """Replicas sharing a cache (here its disk layer, as they share Redis) on different
    renderers each render their own bytes under their own key and ETag; one on the same
    renderer finds the first one's. llvmpipe with 128-bit vectors is another renderer than
    with 256 (its GL_RENDERER says so), as a GPU is; it gets a shader cache of its own, as on
    another machine (Mesa 22.3 keys its cache by the CPU, not by LP_NATIVE_VECTOR_WIDTH, and
    code compiled for 256 bits crashes a 128-bit process)."""
    def replica(**env):
        out = subprocess.run([sys.executable, "-c", REPLICA, str(tmp_path / "shared")], cwd=ROOT,
                             env={**os.environ, **env}, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)

    first = replica(LP_NATIVE_VECTOR_WIDTH="256")
    other = replica(LP_NATIVE_VECTOR_WIDTH="128", MESA_SHADER_CACHE_DIR=str(tmp_path / "mesa-128"))
    same = replica(LP_NATIVE_VECTOR_WIDTH="256")
    assert first["renderer"] != other["renderer"] and "128 bits" in other["renderer"]
    assert not first["hit"] and not other["hit"] and other["key"] != first["key"]
    assert same["hit"] and same["key"] == first["key"]
