"""Service benchmarks over loopback: one JSON object per line.

    python -m benchmarks.service [--cold-runs 7] [--wrk-rounds 3] [--wrk-seconds 5]

- cold_start_first_view_truly_cold: from starting `siat serve` on an empty cache, with Mesa's
  shader cache empty too (MESA_SHADER_CACHE_DIR a new directory per start), to the first
  view's bytes; beside it cold_start_first_view_warm_mesa, the same with a shader cache that an
  earlier start filled (as the image carries one). Starts of the two kinds take turns. Both keep
  numba's compiled kernels (the image compiles them at build time) and the OS's file cache.
  ``serving_ms``: when /healthz first answered (grids are served from then on);
  ``server_cpu_ms``: the CPU time the server had used by the first view's bytes.
- rest_view_hit: a cached view over REST with the service's default logging (a JSON line per
  request, to a file as a container's log goes to one): p50 latency (keep-alive, one at a time)
  and requests per second with wrk (Debian's `wrk`; 2 threads, 16 connections); beside it
  rest_view_hit_quiet (SIAT_LOG_LEVEL=warning: no request lines), and
- bare_fastapi: a bare FastAPI endpoint returning the same bytes from memory (the peer), same
  wrk; the three take turns, round by round, and each ratio is of medians of one run;
- soap_view_hit: a cached ~200 KB view over SOAP, p50;
- concurrent_identical_renders: bursts of 100 concurrent identical requests for a view not yet
  rendered (a new one per burst): the wall time of a burst, and the renders each burst caused.
Budgets (2 cores): REST hit p50 <= 3 ms and >= 0.85x the bare endpoint's requests/s with the
default logging; SOAP hit p50 <= 6 ms; truly cold start to first view <= 2 s; one render a burst.
"""
from __future__ import annotations

import argparse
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


def spread(values: list[float], unit: str = "ms", digits: int = 1) -> dict:
    return {f"median_{unit}": round(statistics.median(values), digits),
            f"min_{unit}": round(min(values), digits), f"max_{unit}": round(max(values), digits),
            "runs": len(values)}


def emit(name: str, **fields) -> None:
    print(json.dumps({"name": name, **fields}), flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(cache_dir: str, log_path: str, **env) -> tuple[subprocess.Popen, str, float, float]:
    """A `siat serve` on its defaults but for ``env``; (process, url, started, serving after s)."""
    port = free_port()
    log = open(log_path, "ab")
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", str(port)], cwd=ROOT,
                            env={**os.environ, "SIAT_CACHE_DIR": cache_dir,
                                 "SIAT_SPEC_DB_URL": f"sqlite:///{cache_dir}/specs.sqlite3", **env},
                            stdout=subprocess.DEVNULL, stderr=log)
    log.close()
    url = f"http://127.0.0.1:{port}"
    while True:
        try:
            httpx.get(url + "/healthz", timeout=0.5)
            return proc, url, t0, time.perf_counter() - t0
        except httpx.HTTPError:
            if proc.poll() is not None:
                raise RuntimeError(f"server did not start: {Path(log_path).read_text()[-2000:]}") from None
            time.sleep(0.01)


def cpu_ms(pid: int) -> float:
    """CPU time a process has used so far (all its threads), from /proc: a figure that a
    machine shared with other work inflates far less than the wall time."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) * 1e3 / os.sysconf("SC_CLK_TCK")


def stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    proc.wait()


def p50(fn, runs: int) -> float:
    samples = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return statistics.median(samples) * 1e3


WRK_MISSING = "benchmarks/service.py: wrk not found: install Debian's wrk (apt-get install wrk)"


def wrk(url: str, seconds: int) -> float:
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

FIRST_VIEW = "/api/v1/landscapes/DE14/views/baseline.jpg"


def cold_starts(tmp: str, runs: int) -> None:
    """Truly cold and warm-Mesa starts in turns; the warm Mesa cache filled by a start first."""
    warm_mesa = os.path.join(tmp, "mesa-warm")
    proc, url, _, _ = start_server(os.path.join(tmp, "fill"), os.path.join(tmp, "fill.log"),
                                   MESA_SHADER_CACHE_DIR=warm_mesa)
    httpx.get(url + FIRST_VIEW, timeout=120)
    httpx.get(url + FIRST_VIEW + "?style=schematic", timeout=120)
    stop(proc)
    found = {"truly_cold": ([], [], []), "warm_mesa": ([], [], [])}
    for i in range(runs):
        for kind in (("truly_cold", "warm_mesa") if i % 2 else ("warm_mesa", "truly_cold")):
            mesa = os.path.join(tmp, f"mesa-{i}") if kind == "truly_cold" else warm_mesa
            proc, url, t0, serving = start_server(os.path.join(tmp, f"{kind}{i}"),
                                                  os.path.join(tmp, f"{kind}{i}.log"),
                                                  MESA_SHADER_CACHE_DIR=mesa)
            first = httpx.get(url + FIRST_VIEW, timeout=120)
            found[kind][0].append((time.perf_counter() - t0) * 1e3)
            found[kind][1].append(serving * 1e3)
            found[kind][2].append(cpu_ms(proc.pid))
            assert first.status_code == 200, first.text
            stop(proc)
    for kind, (views, serving, cpu) in found.items():
        emit(f"cold_start_first_view_{kind}", **spread(views),
             serving_ms=round(statistics.median(serving), 1),
             server_cpu_ms=round(statistics.median(cpu), 1),
             budget_ms=2000.0 if kind == "truly_cold" else None,
             mesa_shader_cache=("a new directory per start" if kind == "truly_cold"
                                else "filled by an earlier start"))


def hits(tmp: str, rounds: int, seconds: int) -> None:
    view = "/api/v1/landscapes/DE14/views/CAP209.jpg"
    servers = {"default": start_server(os.path.join(tmp, "default"), os.path.join(tmp, "default.log")),
               "quiet": start_server(os.path.join(tmp, "quiet"), os.path.join(tmp, "quiet.log"),
                                     SIAT_LOG_LEVEL="warning")}
    bare = None
    try:
        latency, body = {}, b""
        for label, (_, url, _, _) in servers.items():
            with httpx.Client(base_url=url, timeout=60) as c:
                body = c.get(view).content  # render once; the rest are hits
                latency[label] = p50(lambda: c.get(view), 500)
        path = os.path.join(tmp, "view.jpg")
        Path(path).write_bytes(body)
        port = free_port()
        bare = subprocess.Popen([sys.executable, "-m", "benchmarks.bare_app", path, str(port)], cwd=ROOT)
        for _ in range(200):
            try:
                httpx.get(f"http://127.0.0.1:{port}/bytes")
                break
            except httpx.HTTPError:
                time.sleep(0.05)
        targets = {"default": servers["default"][1] + view, "quiet": servers["quiet"][1] + view,
                   "bare": f"http://127.0.0.1:{port}/bytes"}
        rps = {label: [] for label in targets}
        order = list(targets)
        for i in range(rounds):
            for label in order[i % 3:] + order[:i % 3]:   # each first in turn
                rps[label].append(wrk(targets[label], seconds))
        bare_median = statistics.median(rps["bare"])
        lines = sum(1 for _ in open(os.path.join(tmp, "default.log"), "rb"))
        for label, name in (("default", "rest_view_hit"), ("quiet", "rest_view_hit_quiet")):
            emit(name, p50_ms=round(latency[label], 3), p50_runs=500, bytes=len(body),
                 logging=("a JSON line per request, to a file" if label == "default"
                          else "SIAT_LOG_LEVEL=warning"),
                 **spread(rps[label], "requests_per_s", 0),
                 ratio_to_bare=round(statistics.median(rps[label]) / bare_median, 2),
                 budget_ms=3.0, budget_ratio=0.85 if label == "default" else None,
                 **({"log_lines_written": lines} if label == "default" else {}))
        emit("bare_fastapi", peer=True, **spread(rps["bare"], "requests_per_s", 0), wrk_seconds=seconds)

        url = servers["default"][1]
        headers = {"Content-Type": "text/xml; charset=utf-8", "SOAPAction": '"GetView"'}
        with httpx.Client(base_url=url, timeout=60) as c:
            size = len(c.post("/soap", content=SOAP, headers=headers).content)
            ms = p50(lambda: c.post("/soap", content=SOAP, headers=headers), 300)
        emit("soap_view_hit", p50_ms=round(ms, 3), runs=300, response_bytes=size, budget_ms=6.0)
        concurrent_renders(url, bursts=3)
    finally:
        for proc, *_ in servers.values():
            stop(proc)
        if bare is not None:
            stop(bare)


def concurrent_renders(url: str, bursts: int, requests: int = 100) -> None:
    def renders() -> float:
        text = httpx.get(url + "/metrics").text
        return float(re.search(r"^siat_render_seconds_count (\S+)$", text, re.M).group(1))

    walls, counts, ok = [], [], []
    for b in range(bursts):
        view = f"{url}/api/v1/landscapes/SE061/views/CAP219.jpg?yaw={77 + b}"
        before = renders()
        barrier = threading.Barrier(requests)
        codes = []

        def one():
            barrier.wait()
            codes.append(httpx.get(view, timeout=120).status_code)

        threads = [threading.Thread(target=one) for _ in range(requests)]
        t = time.perf_counter()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        walls.append((time.perf_counter() - t) * 1e3)
        counts.append(int(renders() - before))
        ok.append(codes.count(200))
    emit("concurrent_identical_renders", requests_per_burst=requests, bursts=bursts,
         **{k.replace("ms", "burst_wall_ms"): v for k, v in spread(walls).items() if k != "runs"},
         renders_per_burst=counts, ok_per_burst=ok, budget_renders_per_burst=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold-runs", type=int, default=7, help="starts of each kind")
    ap.add_argument("--wrk-rounds", type=int, default=3, help="wrk runs of each target, in turns")
    ap.add_argument("--wrk-seconds", type=int, default=5)
    ap.add_argument("--no-cold", action="store_true", help="skip the cold starts")
    args = ap.parse_args()
    if not shutil.which("wrk"):  # checked first: the requests/s and the peer's ratio need it
        raise SystemExit(WRK_MISSING)
    tmp = tempfile.mkdtemp(prefix="siat-bench-")
    try:
        if not args.no_cold:
            cold_starts(tmp, args.cold_runs)
        hits(tmp, args.wrk_rounds, args.wrk_seconds)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
