"""Run as a separate process by test_cache_disk.py: works a DiskStore that others share.

    python _disk_worker.py churn DIR MAX_BYTES SEED ITERATIONS   put/get/delete a fixed key set;
                                                                   exit 1 on a wrong byte
    python _disk_worker.py flood DIR MAX_BYTES                     put large entries until killed
"""
from __future__ import annotations

import hashlib
import json
import random
import sys

from engine.cache import DiskStore, cache_key


def payload(key: str) -> bytes:
    """The only bytes `key` may ever hold, so any reader can check what it got."""
    size = 1000 + int(key[:4], 16) % 20000
    block = hashlib.sha256(key.encode()).digest()
    return (block * (size // len(block) + 1))[:size]


def churn(directory: str, max_bytes: int, seed: int, iterations: int) -> int:
    store = DiskStore(directory, max_bytes)
    rng = random.Random(seed)
    keys = [cache_key("churn", i) for i in range(200)]
    for _ in range(iterations):
        key = rng.choice(keys)
        if rng.random() < 0.5:
            store.put(key, payload(key))
        else:
            got = store.get(key)
            if got is not None and got != payload(key):
                print(f"wrong bytes for {key}", file=sys.stderr)
                return 1
        if rng.random() < 0.05:
            store.delete(rng.choice(keys))
    print(json.dumps(store.stats()))
    return 0


def flood(directory: str, max_bytes: int) -> int:
    store = DiskStore(directory, max_bytes)
    big = b"\x5a" * (4 << 20)
    i = 0
    while True:
        store.put(cache_key("flood", i), big)
        if i == 0:
            print("ready", flush=True)
        i += 1


if __name__ == "__main__":
    mode, directory, max_bytes = sys.argv[1], sys.argv[2], int(sys.argv[3])
    if mode == "churn":
        sys.exit(churn(directory, max_bytes, int(sys.argv[4]), int(sys.argv[5])))
    sys.exit(flood(directory, max_bytes))
