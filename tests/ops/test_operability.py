"""What the people who run the service rely on, end to end through a real server: a request id
in every response and log line, metrics per worker, and a graceful stop on SIGTERM."""
import os
import re
import subprocess
import threading
import time

import httpx
import pytest
from ops_testing import ROOT, SIAT, App, cached_views, decodes


def big_spec(seed: int) -> dict:
    """A landscape of 1025 x 1025 cells (the service's largest): seconds to generate and draw."""
    return {"region": f"BIG{seed}", "n": 10, "seed": seed, "elevation": {"hills": 0.6, "mountains": 0.4},
            "scenarios": {"baseline": {"arable_land": 30, "forest": 40, "pastures": 20,
                                       "artificial_surfaces": 5, "permanent_crops": 0, "open_spaces": 0,
                                       "water_bodies": 5, "semi_natural_vegetation": 0,
                                       "shrubs_herbaceous": 0}}}


@pytest.mark.parametrize("workers", [1, 2])
def test_sigterm_lets_in_flight_renders_finish(tmp_path, workers):
    server = App(tmp_path, workers=workers).start()
    ids = [httpx.post(f"{server.url}/api/v1/landscapes", json=big_spec(s)).json()["id"] for s in (1, 2)]
    got, done_at = {}, {}

    def fetch(ident):
        try:
            got[ident] = httpx.get(f"{server.url}/api/v1/landscapes/{ident}/views/baseline.jpg",
                                   params={"width": 4096, "height": 3072, "yaw": 30}, timeout=90)
        except httpx.HTTPError as e:  # what a dropped connection looks like: the test fails below
            got[ident] = e
        done_at[ident] = time.monotonic()

    threads = [threading.Thread(target=fetch, args=(i,)) for i in ids]
    for t in threads:
        t.start()
    time.sleep(1.0)  # generation alone takes longer than this
    assert not done_at, "the renders ended before the signal: the test proves nothing"
    signalled = time.monotonic()
    status = server.stop()
    for t in threads:
        t.join(60)
    for ident in ids:
        r = got[ident]
        assert isinstance(r, httpx.Response) and r.status_code == 200, r
        assert decodes(r.content, (4096, 3072))
        assert done_at[ident] > signalled  # answered after the SIGTERM, while shutting down
    assert status == 0
    views = cached_views(server.cache_dir)
    assert views and all(v is not None for v in views.values())  # nothing half-written
    assert not list(server.cache_dir.rglob(".*.tmp"))
    messages = [line["msg"] for line in server.lines()]
    assert "Application shutdown complete." in messages


def test_a_new_connection_during_shutdown_is_refused_not_hung(tmp_path):
    server = App(tmp_path).start()
    ident = httpx.post(f"{server.url}/api/v1/landscapes", json=big_spec(3)).json()["id"]
    slow = threading.Thread(target=lambda: httpx.get(
        f"{server.url}/api/v1/landscapes/{ident}/views/baseline.jpg", params={"width": 2048, "height": 1536},
        timeout=90))
    slow.start()
    time.sleep(0.5)
    server.proc.terminate()
    time.sleep(0.3)
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"{server.url}/healthz", timeout=5)
    slow.join(60)
    assert server.stop() == 0


def test_request_id_in_every_response_and_log_line(tmp_path):
    server = App(tmp_path).start()
    try:
        with httpx.Client(base_url=server.url, timeout=60) as c:
            mine = c.get("/api/v1/regions", headers={"X-Request-ID": "ops-test-42"})
            made = c.get("/api/v1/landscapes/MT00/views/baseline.jpg", params={"width": 64, "height": 48})
            bad = c.get("/api/v1/landscapes/NOPE")
            soap = c.post("/soap", content=b"not xml", headers={"Content-Type": "text/xml"})
        assert mine.headers["x-request-id"] == "ops-test-42"
        for r in (made, bad, soap):
            assert re.fullmatch(r"[0-9a-f]{32}", r.headers["x-request-id"])
        assert len({r.headers["x-request-id"] for r in (mine, made, bad, soap)}) == 4
    finally:
        assert server.stop() == 0
    requests = {line["request_id"]: line for line in server.lines() if line["msg"] == "request"}
    assert requests["ops-test-42"]["route"] == "/api/v1/regions" and requests["ops-test-42"]["status"] == 200
    line = requests[made.headers["x-request-id"]]
    assert line["route"] == "/api/v1/landscapes/{ident}/views/{name}" and line["cache"] == "MISS"
    assert line["status"] == 200 and line["ms"] > 0 and line["level"] == "info"
    assert requests[bad.headers["x-request-id"]]["status"] == 404
    assert requests[soap.headers["x-request-id"]]["route"] == "/soap"
    assert requests[soap.headers["x-request-id"]]["status"] in (400, 500)


def test_metrics_are_per_worker(tmp_path):
    """Each worker counts its own requests (a scrape sees the worker that answers it): summed
    over the workers, the counts are all the requests."""
    server = App(tmp_path, workers=2).start()
    scrapes = []
    try:
        with httpx.Client(base_url=server.url, timeout=30, headers={"Connection": "close"}) as c:
            for _ in range(40):
                assert c.get("/api/v1/styles").status_code == 200
            deadline = time.monotonic() + 60  # the second worker may still be warming up
            while time.monotonic() < deadline:  # new connections: both workers answer some
                scrapes += [c.get("/metrics") for _ in range(20)]
                answered = {line["pid"] for line in server.lines()
                            if line["msg"] == "request" and line["route"] == "/metrics"}
                if len(answered) == 2:
                    break
    finally:
        assert server.stop() == 0
    pid_of = {line["request_id"]: line["pid"] for line in server.lines() if line["msg"] == "request"}
    last = {}
    for r in scrapes:  # each worker's latest scrape holds its full count
        m = re.search(r'^siat_requests_total\{method="GET",route="/api/v1/styles",status="200"\} (\S+)$',
                      r.text, re.M)
        last[pid_of[r.headers["x-request-id"]]] = float(m.group(1)) if m else 0.0
    assert len(last) == 2, "one worker answered every scrape"
    logged = {pid: 0 for pid in last}
    for line in server.lines():
        if line.get("route") == "/api/v1/styles":
            logged[line["pid"]] += 1
    assert last == logged and sum(last.values()) == 40


@pytest.mark.parametrize("env, words", [
    ({"SIAT_PORT": "eighty"}, "error: SIAT_PORT: Input should be a valid integer"),
    ({"SIAT_RENDER_TIMEOUT_S": "0"}, "error: SIAT_RENDER_TIMEOUT_S: Input should be greater than 0"),
    ({"SIAT_WORKERS": "two"}, "Invalid value for '--workers' (env var: 'SIAT_WORKERS')"),
    ({"SIAT_SPEC_DB_URL": "redis://x/0"}, "error: SIAT_SPEC_DB_URL: spec store URL 'redis://x/0': must be "
                                          "sqlite:///<path>, postgresql://... or a file path"),
])
def test_a_bad_setting_stops_serve_with_one_clear_error(tmp_path, env, words):
    r = subprocess.run([*SIAT, "serve"], cwd=ROOT, capture_output=True, text=True, timeout=60,
                       env={**os.environ, "SIAT_CACHE_DIR": str(tmp_path), **env})
    assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr
