"""Service benchmarks over loopback: one JSON object per line.

    python -m benchmarks.service

- rest_view_hit: a cached view over REST, p50 latency (keep-alive, one at a time) and requests
  per second with wrk (Debian's `wrk`; 2 threads, 16 connections, 5 s), beside
- bare_fastapi: a bare FastAPI endpoint returning the same bytes from memory (the peer), same wrk;
- soap_view_hit: a cached ~200 KB view over SOAP, p50;
- cold_start_first_view: from starting a server on an empty cache to the first view's bytes;
- concurrent_identical_renders: renders counted for 100 concurrent identical uncached requests.
Budgets (2 cores): REST hit p50 <= 3 ms and >= 0.5x the bare endpoint's requests/s; SOAP hit
p50 <= 6 ms; cold start to first view <= 2 s; exactly one render.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
COLD_RUNS = 5


def emit(name: str, median_ms: float, runs: int, **extra) -> None:
    print(json.dumps({"name": name, "median_ms": round(median_ms, 3), "runs": runs, **extra}), flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(cache_dir: str, **env) -> tuple[subprocess.Popen, str, float]:
    port = free_port()
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", str(port)], cwd=ROOT,
                            env={**os.environ, "SIAT_CACHE_DIR": cache_dir, "SIAT_LOG_JSON": "false",
                                 "SIAT_SPEC_DB_URL": f"sqlite:///{cache_dir}/specs.sqlite3",
                                 "SIAT_LOG_LEVEL": "warning", **env},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    while True:
        try:
            httpx.get(url + "/healthz", timeout=0.5)
            return proc, url, t0
        except httpx.HTTPError:
            if proc.poll() is not None:
                raise RuntimeError("server did not start")
            time.sleep(0.02)


def p50(fn, runs: int) -> float:
    samples = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return statistics.median(samples) * 1e3


WRK_MISSING = "benchmarks/service.py: wrk not found: install Debian's wrk (apt-get install wrk)"


def wrk(url: str, seconds: int = 5) -> float:
    """Requests per second that wrk measured; its own message where it measured nothing."""
    r = subprocess.run(["wrk", "-t2", "-c16", f"-d{seconds}s", url], capture_output=True, text=True)
    found = re.search(r"Requests/sec:\s+([\d.]+)", r.stdout)
    if r.returncode != 0 or not found:
        raise SystemExit(f"benchmarks/service.py: wrk {url} failed ({r.returncode}): {r.stderr or r.stdout}")
    return float(found.group(1))


SOAP = """<?xml version="1.0" encoding="utf-8"?><SOAP-ENV:Envelope xmlns:SOAP-ENV="http://schemas.xmlsoap.org/soap/envelope/">
<SOAP-ENV:Body><tns:GetView xmlns:tns="urn:siat:landscapes"><tns:landscape>DE14</tns:landscape>
<tns:scenario>CAP209</tns:scenario><tns:width>1024</tns:width><tns:height>768</tns:height></tns:GetView>
</SOAP-ENV:Body></SOAP-ENV:Envelope>"""


def main() -> None:
    if not shutil.which("wrk"):  # checked first: the requests/s and the peer's ratio need it
        raise SystemExit(WRK_MISSING)
    tmp = tempfile.mkdtemp(prefix="siat-bench-")
    # cold start: a fresh process on an empty cache, to the first view's bytes; the median of
    # a few, since one start on a shared 2-core VM varies by +-0.3 s (disk cache, neighbours)
    colds = []
    for i in range(COLD_RUNS):
        proc, url, t0 = start_server(os.path.join(tmp, f"cold{i}"))
        first = httpx.get(url + "/api/v1/landscapes/DE14/views/baseline.jpg", timeout=60)
        colds.append((time.perf_counter() - t0) * 1e3)
        assert first.status_code == 200
        proc.terminate()
        proc.wait()
    emit("cold_start_first_view", statistics.median(colds), COLD_RUNS, min_ms=round(min(colds), 1),
         max_ms=round(max(colds), 1), budget_ms=2000.0)

    proc, url, _ = start_server(os.path.join(tmp, "warm"))
    try:
        view = "/api/v1/landscapes/DE14/views/CAP209.jpg"
        with httpx.Client(base_url=url, timeout=60) as c:
            body = c.get(view).content  # render once; the rest are hits
            ms = p50(lambda: c.get(view), 500)
        rps = wrk(url + view)
        emit("rest_view_hit", ms, 500, requests_per_s=round(rps), bytes=len(body), budget_ms=3.0)
        path = os.path.join(tmp, "view.jpg")
        Path(path).write_bytes(body)
        port = free_port()
        bare = subprocess.Popen([sys.executable, "-m", "benchmarks.bare_app", path, str(port)], cwd=ROOT)
        try:
            for _ in range(100):
                try:
                    httpx.get(f"http://127.0.0.1:{port}/bytes")
                    break
                except httpx.HTTPError:
                    time.sleep(0.05)
            bare_rps = wrk(f"http://127.0.0.1:{port}/bytes")
        finally:
            bare.terminate()
            bare.wait()
        emit("bare_fastapi", 0.0, 1, peer=True, requests_per_s=round(bare_rps),
             ratio=round(rps / bare_rps, 2), budget_ratio=0.5)

        headers = {"Content-Type": "text/xml; charset=utf-8", "SOAPAction": '"GetView"'}
        with httpx.Client(base_url=url, timeout=60) as c:
            size = len(c.post("/soap", content=SOAP, headers=headers).content)
            ms = p50(lambda: c.post("/soap", content=SOAP, headers=headers), 300)
        emit("soap_view_hit", ms, 300, response_bytes=size, budget_ms=6.0)

        def renders() -> float:
            text = httpx.get(url + "/metrics").text
            return float(re.search(r"^siat_render_seconds_count (\S+)$", text, re.M).group(1))

        before = renders()
        barrier = threading.Barrier(100)
        codes = []

        def one():
            barrier.wait()
            codes.append(httpx.get(url + "/api/v1/landscapes/SE061/views/CAP219.jpg?yaw=77", timeout=120).status_code)

        threads = [threading.Thread(target=one) for _ in range(100)]
        t = time.perf_counter()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        emit("concurrent_identical_renders", (time.perf_counter() - t) * 1e3, 100,
             renders=int(renders() - before), ok=codes.count(200), budget_renders=1)
    finally:
        proc.terminate()
        proc.wait()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
