import time

import pytest
from cache_testing import Producer, run_threads

from engine.cache import DiskStore, LayeredCache, MemoryStore, build_cache, cache_key


def test_lookup_in_order_fills_upper_layers(tmp_path):
    disk = DiskStore(tmp_path, 1 << 20)
    key = cache_key("view")
    LayeredCache([MemoryStore(1 << 20), disk]).put(key, b"img")
    fresh = LayeredCache([MemoryStore(1 << 20), disk])      # a restarted process: memory is empty
    assert fresh.get(key) == (b"img", "disk")
    assert fresh.get(key) == (b"img", "memory")
    assert fresh.get(cache_key("other")) is None
    s = fresh.stats()
    assert s["hits"] == {"memory": 1, "disk": 1} and s["misses"] == 1
    assert s["layers"]["disk"]["hits"] == 1 and s["errors"] == 0


def test_put_writes_through_and_delete_removes_everywhere(tmp_path):
    memory, disk = MemoryStore(1 << 20), DiskStore(tmp_path, 1 << 20)
    cache = LayeredCache([memory, disk])
    cache.put("k1", bytearray(b"abc"))
    assert memory.get("k1") == b"abc" and disk.get("k1") == b"abc"
    cache.delete("k1")
    assert memory.get("k1") is None and disk.get("k1") is None


def test_layer_names_must_be_unique():
    with pytest.raises(ValueError):
        LayeredCache([MemoryStore(10), MemoryStore(10)])


def test_single_flight_runs_the_producer_once_for_50_threads(tmp_path):
    cache = LayeredCache([MemoryStore(1 << 20), DiskStore(tmp_path, 1 << 20)])
    produce = Producer(data=bytes(range(256)) * 100)
    results = run_threads(50, lambda i: cache.get_or_create(cache_key("hot"), produce))
    assert produce.runs == 1
    assert all(r == (produce.data, False) for r in results)
    s = cache.stats()
    assert s["produced"] == 1 and s["misses"] == 1 and s["coalesced"] == 49
    assert cache.get_or_create(cache_key("hot"), produce) == (produce.data, True)
    assert produce.runs == 1


def test_a_failing_producer_fails_every_waiter_and_caches_nothing():
    cache = LayeredCache([MemoryStore(1 << 20)])
    produce = Producer(error=RuntimeError("renderer crashed"))
    results = run_threads(20, lambda i: cache.get_or_create("k", produce))
    assert produce.runs == 1
    assert all(isinstance(r, RuntimeError) and str(r) == "renderer crashed" for r in results)
    assert cache.get("k") is None
    ok = Producer()
    assert cache.get_or_create("k", ok) == (b"rendered", False) and ok.runs == 1   # tried afresh


def test_a_producer_that_returns_no_bytes_is_an_error_and_not_cached():
    cache = LayeredCache([MemoryStore(1 << 20)])
    with pytest.raises(TypeError):
        cache.get_or_create("k", lambda: "text, not bytes")
    assert cache.get("k") is None and cache.stats()["produced"] == 0


def test_different_keys_are_produced_in_parallel():
    cache = LayeredCache([MemoryStore(1 << 20)])
    produce = Producer(delay=0.3)
    start = time.monotonic()
    results = run_threads(4, lambda i: cache.get_or_create(f"key{i}", produce))
    assert time.monotonic() - start < 0.9 and produce.runs == 4
    assert all(r == (b"rendered", False) for r in results)




def test_build_cache_embedded_default_needs_no_server(tmp_path):
    cache = build_cache(64 << 20, str(tmp_path / "cache"), 1 << 30, None)
    assert [layer.name for layer in cache.layers] == ["memory", "disk"]
    assert cache.get_or_create("k", lambda: b"x") == (b"x", False)
    assert build_cache(64 << 20, str(tmp_path / "cache"), 1 << 30, None).get("k") == (b"x", "disk")
    assert [layer.name for layer in build_cache(0, None, 0, None).layers] == []
    assert [layer.name for layer in build_cache(1, None, 1 << 30, None).layers] == ["memory"]
