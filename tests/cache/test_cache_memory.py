import threading

from engine.cache import MemoryStore


def test_bound_is_in_bytes_and_eviction_is_lru():
    store = MemoryStore(100)
    store.put("a", b"a" * 40)
    store.put("b", b"b" * 40)
    assert store.get("a") == b"a" * 40          # a is now the most recent
    store.put("c", b"c" * 40)                   # 120 > 100: the least recent (b) goes
    assert store.get("b") is None
    assert store.get("a") is not None and store.get("c") is not None
    store.put("d", b"d" * 90)                   # needs 90: a and c both go
    assert [store.get(k) for k in "acd"] == [None, None, b"d" * 90]
    s = store.stats()
    assert (s["entries"], s["bytes"], s["evictions"]) == (1, 90, 3)


def test_many_small_entries_fill_to_the_byte_bound_not_a_count():
    store = MemoryStore(1000)
    for i in range(1000):
        store.put(f"k{i}", b"x" * 10)
    assert store.stats()["entries"] == 100 and store.stats()["bytes"] == 1000
    assert store.get("k899") is None and store.get("k900") is not None


def test_oversized_entry_is_not_kept_and_replacing_adjusts_bytes():
    store = MemoryStore(100)
    store.put("a", b"1" * 60)
    store.put("a", b"2" * 30)
    assert store.stats()["bytes"] == 30 and store.get("a") == b"2" * 30
    store.put("big", b"x" * 101)
    assert store.get("big") is None and store.get("a") == b"2" * 30
    store.put("a", b"x" * 101)                  # too big: the old value goes too
    assert store.get("a") is None and store.stats()["bytes"] == 0
    store.put("b", b"b")
    store.delete("b")
    store.delete("never")
    assert store.stats()["bytes"] == 0


def test_threads_keep_the_bound_and_the_accounting():
    store = MemoryStore(5000)

    def work(t):
        for i in range(2000):
            key = f"k{(t * 7 + i) % 300}"
            if i % 3:
                store.put(key, bytes([t]) * (10 + i % 90))
            else:
                store.get(key)

    threads = [threading.Thread(target=work, args=(t,)) for t in range(8)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    s = store.stats()
    assert s["bytes"] <= 5000
    assert s["bytes"] == sum(len(store.get(f"k{i}") or b"") for i in range(300))
