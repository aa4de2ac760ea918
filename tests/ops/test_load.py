"""Load and faults, bounded and on loopback: `siat serve --workers 2` over a real Redis and one
shared disk cache. The heaviest ops tests, in one module so that its time shows on its own.

- 1,000 mixed requests (REST views and grids, SOAP GetView/GetGrid/ListRegions) 32 at a time:
  no errors; p50, p95 and requests/s are printed.
- Redis killed and restarted under that load: no client errors.
- A worker SIGKILLed mid-render: the other goes on serving, uvicorn replaces the dead one, and
  no torn entry is in any cache or served afterwards.
"""
import asyncio
import base64
import os
import random
import re
import signal
import threading
import time

import httpx
import pytest
from ops_testing import App, cached_views, cpu_ticks, decodes, wait_for

W, H = 256, 192
SOAP_HEADERS = {"Content-Type": "text/xml; charset=utf-8"}
ENVELOPE = ('<?xml version="1.0" encoding="utf-8"?><SOAP-ENV:Envelope '
            'xmlns:SOAP-ENV="http://schemas.xmlsoap.org/soap/envelope/"><SOAP-ENV:Body>'
            '<tns:{op} xmlns:tns="urn:siat:landscapes">{args}</tns:{op}></SOAP-ENV:Body></SOAP-ENV:Envelope>')
REGIONS = {"RO024": ("baseline", "CAP209", "CAP219"), "MT00": ("baseline", "CAP209", "CAP219"),
           "DE14": ("baseline", "CAP209", "CAP219"), "SE061": ("baseline", "CAP209", "CAP219")}


def soap(op: str, **args) -> bytes:
    return ENVELOPE.format(op=op, args="".join(f"<tns:{k}>{v}</tns:{k}>" for k, v in args.items())).encode()


def mixed_requests(n: int, seed: int, yaws=(0, 90, 180, 270)) -> list[tuple]:
    """(kind, method, path, params or body, check) in a fixed random order: views most, as SIAT
    users ask for them, then grids, SOAP and the small JSON answers."""
    rnd = random.Random(seed)
    out = []
    for _ in range(n):
        region = rnd.choice(list(REGIONS))
        scenario = rnd.choice(REGIONS[region])
        style, yaw = rnd.choice(("realistic", "schematic")), rnd.choice(yaws)
        p = rnd.random()
        if p < 0.5:
            out.append(("view", "GET", f"/api/v1/landscapes/{region}/views/{scenario}.jpg",
                        {"style": style, "yaw": yaw, "width": W, "height": H}))
        elif p < 0.7:
            layer = rnd.choice(("dem", "baseline", "CAP209", "CAP209-changes", "baseline-sub"))
            out.append(("grid", "GET", f"/api/v1/landscapes/{region}/grids/{layer}.asc", None))
        elif p < 0.82:
            out.append(("soap-view", "POST", "/soap", soap("GetView", landscape=region, scenario=scenario,
                                                           style=style, yaw=yaw, width=W, height=H)))
        elif p < 0.87:
            out.append(("soap-grid", "POST", "/soap", soap("GetGrid", landscape=region, layer="baseline")))
        elif p < 0.92:
            out.append(("soap-regions", "POST", "/soap", soap("ListRegions")))
        else:
            out.append(("report", "GET", f"/api/v1/landscapes/{region}", None))
    return out


def valid(kind: str, r: httpx.Response) -> bool:
    if r.status_code != 200:
        return False
    if kind == "view":
        return decodes(r.content, (W, H))
    if kind == "grid":
        return r.content.startswith(b"ncols 257\nnrows 257\n")
    if kind == "soap-view":
        m = re.search(rb"<tns:GetViewResult>([^<]+)</tns:GetViewResult>", r.content)
        return bool(m) and decodes(base64.b64decode(m.group(1)), (W, H))
    if kind == "soap-grid":
        return b"<tns:GetGridResult>ncols 257" in r.content
    if kind == "soap-regions":
        return r.content.count(b"<tns:Region>") == 4
    return r.json()["shape"] == [257, 257]


async def drive(url: str, requests: list[tuple], concurrency: int, on_done=None) -> dict:
    """Send the requests `concurrency` at a time; latencies, failures, wall time."""
    queue = asyncio.Queue()
    for item in requests:
        queue.put_nowait(item)
    latencies, by_kind, failures, done = [], {}, [], 0
    limits = httpx.Limits(max_connections=concurrency, max_keepalive_connections=concurrency)

    async def worker(client):
        nonlocal done
        while not queue.empty():
            kind, method, path, data = queue.get_nowait()
            t = time.perf_counter()
            try:
                if method == "GET":
                    r = await client.get(path, params=data)
                else:
                    r = await client.post(path, content=data, headers=SOAP_HEADERS)
                ok = valid(kind, r)
                if not ok:
                    failures.append((kind, path, r.status_code, r.text[:200]))
            except httpx.HTTPError as e:
                failures.append((kind, path, repr(e)))
            latencies.append(time.perf_counter() - t)
            by_kind.setdefault(kind, []).append(latencies[-1])
            done += 1
            if on_done is not None:
                await on_done(done)

    start = time.perf_counter()
    async with httpx.AsyncClient(base_url=url, timeout=120, limits=limits) as client:
        await asyncio.gather(*(worker(client) for _ in range(concurrency)))
    wall = time.perf_counter() - start
    return {"n": len(latencies), "failures": failures, "wall_s": wall, "rps": len(latencies) / wall,
            **percentiles(latencies), "kinds": {k: percentiles(v) for k, v in sorted(by_kind.items())}}


def percentiles(seconds: list[float]) -> dict:
    s = sorted(seconds)
    return {"p50_ms": 1e3 * s[len(s) // 2], "p95_ms": 1e3 * s[int(len(s) * 0.95)]}


def figures(title: str, stats: dict) -> str:
    kinds = ", ".join(f"{k} {v['p50_ms']:.0f}/{v['p95_ms']:.0f}" for k, v in stats["kinds"].items())
    return (f"{title}: {stats['n']} requests in {stats['wall_s']:.1f} s, {stats['rps']:.0f} requests/s, "
            f"p50 {stats['p50_ms']:.0f} ms, p95 {stats['p95_ms']:.0f} ms (p50/p95 ms: {kinds})")


@pytest.fixture
def two_workers(tmp_path, redis):
    server = App(tmp_path, workers=2, redis_url=redis.url).start()
    yield server
    assert server.stop() == 0
    # no worker was replaced (uvicorn's supervisor kills one that misses its health pings): a
    # replaced worker drops the connections it held, which the client sees as resets
    assert not [line["msg"] for line in server.lines() if "died" in line["msg"]]
    entries = cached_views(server.cache_dir, redis.url)
    assert entries and all(v is not None for v in entries.values())  # no torn or corrupt entry anywhere


def test_thousand_mixed_requests_32_at_a_time(two_workers, capsys):
    requests = mixed_requests(1000, seed=1)
    cold = asyncio.run(drive(two_workers.url, requests, concurrency=32))  # every landscape, scene, view new
    assert cold["n"] == 1000 and not cold["failures"], cold["failures"][:5]
    warm = asyncio.run(drive(two_workers.url, requests, concurrency=32))  # the same again: all cached
    assert warm["n"] == 1000 and not warm["failures"], warm["failures"][:5]
    with capsys.disabled():
        print(f"\n{figures('load, cold caches', cold)}\n{figures('load, warm caches', warm)}")


def test_redis_killed_and_restarted_mid_load(two_workers, redis):
    events = {}

    async def fault(done):
        if done == 100:
            redis.stop(signal.SIGKILL)
            events["killed"] = time.monotonic()
        elif done == 300:
            await asyncio.to_thread(redis.start)
            events["back"] = time.monotonic()

    # yaws not cached yet: renders go on through the outage, on each worker's own
    stats = asyncio.run(drive(two_workers.url, mixed_requests(500, seed=2, yaws=(10, 100, 190, 280, 45)),
                              concurrency=32, on_done=fault))
    assert set(events) == {"killed", "back"}
    assert stats["n"] == 500 and not stats["failures"], stats["failures"][:5]
    warned = [line for line in two_workers.lines() if line["level"] == "warning"]
    assert any("Redis cache at" in line["msg"] and "failed" in line["msg"] for line in warned)


def test_worker_sigkilled_mid_render(tmp_path, redis):
    # a short render timeout: the dead worker's Redis render locks expire in 2 x 10 s
    # (and nothing waits on them longer)
    server = App(tmp_path, workers=2, redis_url=redis.url, render_timeout_s=10).start()
    workers = server.workers()
    assert len(workers) == 2
    big = [httpx.post(f"{server.url}/api/v1/landscapes", json=big_spec(s)).json()["id"] for s in (11, 12)]
    wanted = [(ident, yaw) for ident in big for yaw in (0, 180)]
    outcome = {}

    def fetch(ident, yaw):
        try:
            outcome[ident, yaw] = get_view(server.url, ident, yaw)
        except httpx.HTTPError as e:  # on the worker that gets killed
            outcome[ident, yaw] = e

    threads = [threading.Thread(target=fetch, args=w) for w in wanted]
    for t in threads:
        t.start()
    before = {pid: cpu_ticks(pid) for pid in workers}
    time.sleep(1.0)
    busy = {pid: cpu_ticks(pid) - before[pid] for pid in workers}
    victim = max(busy, key=busy.get)
    assert busy[victim] > 0
    os.kill(victim, signal.SIGKILL)
    # the other worker serves on at once: small views, new and known, all whole
    stats = asyncio.run(drive(server.url, mixed_requests(150, seed=3), concurrency=8))
    assert not stats["failures"], stats["failures"][:5]
    for t in threads:
        t.join(120)
    lost = [w for w, r in outcome.items() if not isinstance(r, httpx.Response)]
    assert lost, "no request died with the worker: the kill came too late to prove anything"
    etags = set()
    for w in wanted:  # a client whose request died asks again and gets the whole image
        r = outcome[w] if w not in lost else get_view(server.url, *w)
        assert r.status_code == 200 and decodes(r.content, (2048, 1536)), w
        etags.add(r.headers["etag"].strip('"'))
    wait_for(lambda: len(server.workers()) == 2 and victim not in server.workers(), 30, "a new worker")
    assert server.stop() == 0
    entries = cached_views(server.cache_dir, redis.url)
    assert all(v is not None for v in entries.values())  # no torn or corrupt entry, on disk or in Redis
    for key in etags:
        assert (decodes(entries[f"disk:{key}"], (2048, 1536))
                and decodes(entries[f"redis:{key}"], (2048, 1536)))
    images = [v for v in entries.values() if v[:2] == b"\xff\xd8"]
    assert len(images) > 2 * len(etags) and all(decodes(v) for v in images)


def big_spec(seed: int) -> dict:
    return {"region": f"K{seed}", "n": 10, "seed": seed, "elevation": {"hills": 0.5, "mountains": 0.5},
            "scenarios": {"baseline": {"arable_land": 30, "forest": 45, "pastures": 15,
                                       "artificial_surfaces": 5, "permanent_crops": 0, "open_spaces": 0,
                                       "water_bodies": 5, "semi_natural_vegetation": 0,
                                       "shrubs_herbaceous": 0}}}


def get_view(url: str, ident: str, yaw: float) -> httpx.Response:
    """A 2048 x 1536 view, asked again after a 503's Retry-After, as a client does."""
    for _ in range(20):
        r = httpx.get(f"{url}/api/v1/landscapes/{ident}/views/baseline.jpg",
                      params={"width": 2048, "height": 1536, "yaw": yaw}, timeout=120)
        if r.status_code != 503:
            return r
        time.sleep(float(r.headers.get("retry-after", 1)))
    return r
