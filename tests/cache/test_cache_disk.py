import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from engine.cache import DiskStore, cache_key

HERE = Path(__file__).parent
ROOT = HERE.parents[1]
WORKER = HERE / "_disk_worker.py"
sys.path.insert(0, str(HERE))
from _disk_worker import payload  # noqa: E402

HEADER = 28  # bytes of framing per entry on disk


def entry_files(directory):
    return sorted(p for p in Path(directory).glob("*/*") if not p.name.startswith("."))


def temp_files(directory):
    return sorted(Path(directory).glob("*/.*.tmp"))


def worker(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, str(WORKER), *map(str, args)], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_round_trip_sharded_by_key_prefix(tmp_path):
    store = DiskStore(tmp_path, 1 << 20)
    key = cache_key("view", 1)
    assert store.get(key) is None
    store.put(key, b"jpeg bytes")
    assert (tmp_path / key[:2] / key).stat().st_size == HEADER + len(b"jpeg bytes")
    assert store.get(key) == b"jpeg bytes"
    assert DiskStore(tmp_path, 1 << 20).get(key) == b"jpeg bytes"   # survives a restart
    store.delete(key)
    store.delete(key)
    assert store.get(key) is None
    s = store.stats()
    assert (s["hits"], s["misses"], s["entries"], s["bytes"]) == (1, 2, 0, 0)


def test_keys_that_are_not_file_safe_are_refused(tmp_path):
    store = DiskStore(tmp_path, 1 << 20)
    for bad in ["../etc", "a/b", "", ".hidden", "x" * 129]:
        with pytest.raises(ValueError):
            store.get(bad)


@pytest.mark.parametrize("damage", ["truncate", "flip", "header_only", "empty", "append"])
def test_a_damaged_entry_is_never_served_and_is_removed(tmp_path, caplog, damage):
    store = DiskStore(tmp_path, 1 << 20)
    key = cache_key("damaged", damage)
    data = os.urandom(5000)
    store.put(key, data)
    path = tmp_path / key[:2] / key
    raw = path.read_bytes()
    path.write_bytes({"truncate": raw[:-1000], "flip": raw[:3000] + bytes([raw[3000] ^ 1]) + raw[3001:],
                      "header_only": raw[:HEADER], "empty": b"", "append": raw + b"\0"}[damage])
    with caplog.at_level(logging.WARNING, logger="engine.cache"):
        assert store.get(key) is None
    assert not path.exists()
    assert "corrupt" in caplog.text
    assert store.stats()["corrupt"] == 1
    store.put(key, data)                      # and it can be cached again
    assert store.get(key) == data


def test_an_entry_under_another_keys_name_is_not_served(tmp_path):
    store = DiskStore(tmp_path, 1 << 20)
    a, b = cache_key("a"), cache_key("b")
    store.put(a, b"A")
    (tmp_path / b[:2]).mkdir(exist_ok=True)
    os.replace(tmp_path / a[:2] / a, tmp_path / b[:2] / b)
    assert store.get(b) is None


def test_lru_eviction_in_bytes_with_use_refreshing_an_entry(tmp_path):
    size = HEADER + 100
    store = DiskStore(tmp_path, 4 * size)
    keys = [cache_key("lru", i) for i in range(6)]
    for k in keys[:4]:
        store.put(k, b"x" * 100)
    assert store.get(keys[0]) is not None     # 0 is now the most recently used
    store.put(keys[4], b"x" * 100)            # 5 entries > bound: evict oldest to 90 % (3 entries)
    assert [store.get(k) is not None for k in keys[:5]] == [True, False, False, True, True]
    s = store.stats()
    assert s["bytes"] == 3 * size and s["entries"] == 3 and s["evictions"] == 2
    assert sum(p.stat().st_size for p in entry_files(tmp_path)) == 3 * size


def test_oversized_entry_is_not_written(tmp_path):
    store = DiskStore(tmp_path, 1000)
    store.put(cache_key("big"), b"x" * 1000)  # 1000 + header > 1000
    assert entry_files(tmp_path) == [] and store.stats()["bytes"] == 0


def test_bound_holds_across_reopen(tmp_path):
    store = DiskStore(tmp_path, 100_000)
    keys = [cache_key("reopen", i) for i in range(50)]
    for k in keys:
        store.put(k, payload(k)[:1000])       # about 51 KB in all
    first = store.stats()["bytes"]
    again = DiskStore(tmp_path, 100_000)      # same bound: everything stays
    assert again.stats()["bytes"] == first and all(again.get(k) for k in keys)
    for k in keys[:10]:                       # make the first ten the most recently used
        again.get(k)
    small = DiskStore(tmp_path, 20_000)       # smaller bound: the least recently used go
    on_disk = sum(p.stat().st_size for p in entry_files(tmp_path))
    assert on_disk == small.stats()["bytes"] <= 18_000
    assert all(small.get(k) == payload(k)[:1000] for k in keys[:10])
    assert small.get(keys[10]) is None


def test_temp_files_of_a_dead_writer_are_removed_at_start(tmp_path):
    key = cache_key("left")
    (tmp_path / key[:2]).mkdir()
    leftover = tmp_path / key[:2] / f".{key}.abc123.tmp"
    leftover.write_bytes(b"half an ima")
    store = DiskStore(tmp_path, 1 << 20)
    assert not leftover.exists() and store.get(key) is None


def test_a_writer_killed_mid_write_leaves_nothing_torn(tmp_path):
    proc = worker("flood", tmp_path, 64 << 20)
    assert proc.stdout.readline() == "ready\n"
    for _ in range(1000):                     # stop it while a temp file is being written ...
        proc.send_signal(signal.SIGSTOP)
        if temp_files(tmp_path):
            break
        proc.send_signal(signal.SIGCONT)
        time.sleep(0.001)
    assert temp_files(tmp_path), "never caught the writer mid-write"
    proc.send_signal(signal.SIGKILL)          # ... and kill it there
    proc.communicate()
    store = DiskStore(tmp_path, 64 << 20)
    assert temp_files(tmp_path) == []
    files = entry_files(tmp_path)
    assert files and all(store.get(p.name) == b"\x5a" * (4 << 20) for p in files)
    assert store.stats()["corrupt"] == 0


def test_two_processes_sharing_a_directory_never_corrupt_it(tmp_path):
    bound = 300_000                           # the key set holds about 2.2 MB: constant eviction
    procs = [worker("churn", tmp_path, bound, seed, 800) for seed in (1, 2)]
    outs = [p.communicate(timeout=60) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    on_disk = sum(p.stat().st_size for p in entry_files(tmp_path))
    assert on_disk <= bound * 1.25            # each process overshoots by at most a tenth, roughly
    store = DiskStore(tmp_path, bound)
    for p in entry_files(tmp_path):
        assert store.get(p.name) == payload(p.name)
    assert store.stats()["corrupt"] == 0 and temp_files(tmp_path) == []


def test_files_vanishing_under_a_store_are_misses_not_errors(tmp_path):
    a, b = DiskStore(tmp_path, 1 << 20), DiskStore(tmp_path, 1 << 20)
    keys = [cache_key("gone", i) for i in range(5)]
    for k in keys:
        a.put(k, b"data")
    for k in keys:
        b.delete(k)                           # another process evicts
    assert all(a.get(k) is None for k in keys)
    a.delete(keys[0])
    a.put(keys[0], b"again")
    assert b.get(keys[0]) == b"again"
    assert a.stats()["errors"] == 0


def test_io_faults_are_logged_counted_and_never_raised(tmp_path, caplog):
    store = DiskStore(tmp_path, 1 << 20)
    key = cache_key("fault")
    (tmp_path / key[:2]).write_bytes(b"a file where the shard directory should be")
    with caplog.at_level(logging.WARNING, logger="engine.cache"):
        store.put(key, b"data")
        assert store.get(key) is None
        store.put(key, b"data")
    assert store.stats()["errors"] == 3
    assert len([r for r in caplog.records if r.name == "engine.cache"]) == 1   # one a minute
