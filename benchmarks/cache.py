"""Cache hit latency per layer, one JSON object per line (bounded loops, loopback only).

    python -m benchmarks.cache [--redis-url redis://127.0.0.1:6379/0] [--size 200000] [--n 2000]

A hit through get_or_create is what a cached view costs the web layer before it sends the bytes.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

from engine.cache import DiskStore, LayeredCache, MemoryStore, RedisStore, cache_key


def measure(name: str, call, n: int, size: int) -> None:
    times = []
    for _ in range(n):
        t = time.perf_counter()
        call()
        times.append(time.perf_counter() - t)
    times.sort()
    print(json.dumps({"bench": name, "bytes": size, "n": n,
                      "p50_us": round(statistics.median(times) * 1e6, 1),
                      "p99_us": round(times[int(n * 0.99) - 1] * 1e6, 1)}), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--redis-url")
    ap.add_argument("--size", type=int, default=200_000)
    ap.add_argument("--n", type=int, default=2000)
    args = ap.parse_args()
    data = os.urandom(args.size)
    key = cache_key("bench", args.size)
    with tempfile.TemporaryDirectory() as directory:
        layers = {"memory": MemoryStore(64 << 20), "disk": DiskStore(directory, 256 << 20)}
        if args.redis_url:
            layers["redis"] = RedisStore(args.redis_url)
        for name, store in layers.items():
            store.put(key, data)
            measure(f"{name}_get", lambda store=store: store.get(key), args.n, args.size)
        layered = LayeredCache(list(layers.values()))
        measure("layered_get_or_create_hit", lambda: layered.get_or_create(key, lambda: data),
                args.n, args.size)
        measure("disk_put", lambda: layers["disk"].put(key, data), min(args.n, 200), args.size)


if __name__ == "__main__":
    main()
