"""RedisStore against a real redis-server (conftest's redis_server), and two caches as two replicas."""
import logging
import threading
import time

import pytest
from cache_testing import Producer, free_port, run_threads

from engine.cache import DiskStore, LayeredCache, MemoryStore, RedisStore, build_cache, cache_key


def replica(server, tmp_path, name, backoff_s=2.0):
    """One app process's cache: its own memory and disk, the shared Redis."""
    return LayeredCache([MemoryStore(1 << 20), DiskStore(tmp_path / name, 1 << 20),
                         RedisStore(server.url, backoff_s=backoff_s)])


def raw_client(server):
    import redis
    return redis.Redis.from_url(server.url)


def test_a_view_cached_by_one_replica_is_a_hit_on_another(redis_server, tmp_path):
    a, b = replica(redis_server, tmp_path, "a"), replica(redis_server, tmp_path, "b")
    key = cache_key("view", {"yaw": 30})
    assert a.get_or_create(key, lambda: b"jpeg") == (b"jpeg", False)
    assert b.get(key) == (b"jpeg", "redis")
    assert b.get(key) == (b"jpeg", "memory")               # filled on the way up ...
    assert b.layers[1].get(key) == b"jpeg"                  # ... disk included
    b.delete(key)
    assert a.layers[2].get(key) is None


def test_build_cache_with_redis_and_ttl(redis_server, tmp_path):
    cache = build_cache(1 << 20, str(tmp_path / "d"), 1 << 20, redis_server.url, redis_ttl_s=60)
    assert [layer.name for layer in cache.layers] == ["memory", "disk", "redis"]
    cache.put("k", b"v")
    assert 0 < raw_client(redis_server).pttl("siat:cache:k") <= 60_000
    RedisStore(redis_server.url).put("forever", b"v")
    assert raw_client(redis_server).pttl("siat:cache:forever") == -1


def test_a_corrupt_redis_value_is_never_served(redis_server, caplog):
    store = RedisStore(redis_server.url)
    store.put("k", b"x" * 1000)
    client = raw_client(redis_server)
    good = client.get("siat:cache:k")
    for bad in (good[:-1], good[:-1] + b"y", b"garbage", b""):
        client.set("siat:cache:k", bad)
        with caplog.at_level(logging.WARNING, logger="engine.cache"):
            assert store.get("k") is None
        assert client.exists("siat:cache:k") == 0
    assert store.stats()["corrupt"] == 4 and store.stats()["healthy"]


def test_redis_down_is_a_logged_miss_and_up_again_is_picked_up(redis_server, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="engine.cache")
    a = replica(redis_server, tmp_path, "a", backoff_s=0.2)
    redis_a = a.layers[2]
    a.put("before", b"1")
    redis_server.kill()

    start = time.monotonic()
    assert a.get("before") == (b"1", "memory")              # local layers keep serving
    assert a.get("missing") is None
    a.put("during", b"2")                                   # dropped by Redis, kept locally
    assert a.get_or_create("made", lambda: b"3") == (b"3", False)
    time.sleep(0.25)
    assert a.get("missing-too") is None                     # a retry after the backoff, failing
    assert time.monotonic() - start < 1.5                   # a dead Redis never stalls a call
    assert a.get("during") == (b"2", "memory")
    assert not redis_a.healthy and redis_a.stats()["errors"] >= 2
    warnings = [r for r in caplog.records if r.name == "engine.cache" and r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "127.0.0.1" in warnings[0].getMessage()

    redis_server.start()                                    # same port, empty
    time.sleep(0.25)
    a.put("after", b"4")
    assert redis_a.healthy
    assert any("is back" in r.getMessage() for r in caplog.records)
    b = replica(redis_server, tmp_path, "b")
    assert b.get("after") == (b"4", "redis")


def test_a_redis_that_never_was_costs_nothing(tmp_path):
    store = RedisStore(f"redis://127.0.0.1:{free_port()}/0")
    cache = LayeredCache([MemoryStore(1 << 20), store])
    start = time.monotonic()
    assert cache.get_or_create("k", lambda: b"v") == (b"v", False)
    for _ in range(100):
        assert cache.get("other") is None
    assert time.monotonic() - start < 1.0 and not store.healthy


def test_the_password_never_reaches_the_log():
    store = RedisStore("redis://user:s3cret@127.0.0.1:1/0")
    assert "s3cret" not in store.where and "127.0.0.1:1" in store.where


def test_replicas_render_a_key_once_between_them(redis_server, tmp_path):
    a, b = replica(redis_server, tmp_path, "a"), replica(redis_server, tmp_path, "b")
    produce = Producer(data=b"one render", delay=0.3)
    results = run_threads(20, lambda i: (a if i % 2 else b).get_or_create(cache_key("shared"), produce))
    assert produce.runs == 1
    assert all(r[0] == b"one render" for r in results)
    assert sorted(r[1] for r in results) == [False] * 10 + [True] * 10  # the other replica: a hit
    assert raw_client(redis_server).keys("siat:cache:lock:*") == []     # the lock is released


def test_a_lock_left_by_a_dead_replica_expires(redis_server):
    RedisStore(redis_server.url).try_lock("k", ttl_s=0.3)   # taken, never released
    cache = LayeredCache([MemoryStore(1 << 20), RedisStore(redis_server.url)], lock_ttl_s=5)
    start = time.monotonic()
    assert cache.get_or_create("k", lambda: b"v") == (b"v", False)
    assert 0.25 < time.monotonic() - start < 2.0


def test_waiting_on_a_lock_is_bounded_by_lock_ttl(redis_server):
    RedisStore(redis_server.url).try_lock("k", ttl_s=30)    # a replica stuck rendering
    cache = LayeredCache([RedisStore(redis_server.url)], lock_ttl_s=0.3)
    start = time.monotonic()
    assert cache.get_or_create("k", lambda: b"v") == (b"v", False)
    assert 0.25 < time.monotonic() - start < 2.0


def test_unlock_releases_only_its_own_lock(redis_server):
    store = RedisStore(redis_server.url)
    token = store.try_lock("k", ttl_s=10)
    assert token and store.try_lock("k", ttl_s=10) is None
    store.unlock("k", "not-the-token")
    assert store.try_lock("k", ttl_s=10) is None
    store.unlock("k", token)
    assert store.try_lock("k", ttl_s=10)


def test_a_failed_render_releases_the_lock(redis_server):
    cache = LayeredCache([RedisStore(redis_server.url)])
    with pytest.raises(RuntimeError):
        cache.get_or_create("k", Producer(error=RuntimeError("boom"), delay=0))
    assert raw_client(redis_server).keys("siat:cache:lock:*") == []


def test_many_threads_through_one_store(redis_server):
    store = RedisStore(redis_server.url)
    errors = []

    def work(i):
        for j in range(50):
            key = f"t{i}-{j % 5}"
            store.put(key, key.encode() * 100)
            got = store.get(key)
            if got != key.encode() * 100:
                errors.append((key, got))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and store.stats()["errors"] == 0


def test_puts_made_while_redis_was_down_are_written_when_it_returns(redis_server, tmp_path):
    """For the specs clients POSTed to one replica: the other replicas must learn their ids."""
    specs = LayeredCache([MemoryStore(1 << 20), RedisStore(redis_server.url, backoff_s=0.1, replay=2)])
    redis_server.kill()
    for key in ("s1", "s2", "s3"):
        specs.put(key, key.encode())        # Redis down: kept locally, the last two for Redis
    redis_server.start()
    time.sleep(0.15)
    specs.get("anything")                   # the first call that reaches Redis again
    other = RedisStore(redis_server.url)
    assert other.get("s2") == b"s2" and other.get("s3") == b"s3"
    assert other.get("s1") is None          # over the bound: only the most recent are kept
    assert not specs.layers[1]._replay
