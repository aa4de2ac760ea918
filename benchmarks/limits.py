"""Bounded work per request and slow clients, against a real server: one JSON object per line.

    python -m benchmarks.limits            # every case (about 2 minutes: the slow clients wait out
                                           # the 30 s default timeouts)
    python -m benchmarks.limits --only spec

- spec_400_rest: the issue's 84 KB spec (400 scenarios at n = 10) POSTed over REST: the status,
  the time to the answer, and if it was taken, the time to its report (the generation) and the
  server's peak resident memory (VmHWM) after it;
- spec_7000_soap: a 1.5 MB, 7,000-scenario spec in SOAP CreateLandscape: the status and time;
- largest_admitted: the largest spec the caps admit (engine.spec.MAX_SCENARIOS at n = 10), its
  generation time and the peak memory after it, beside the render timeout it must fit in;
- slow_head / slow_body: a client sending its request head (or its body) at one byte a second:
  seconds until the server answered or closed (capped at 60 s: "open" means still open then);
- half_heads_40: 40 connections each with half a request head sent: how many were still open
  after the header timeout (SIAT_HEADER_TIMEOUT_S, else 30 s) plus 5 s, and whether a normal
  request was answered meanwhile.

Budgets: a spec over a cap is refused (413/422, a SOAP Client fault) in well under a second
and costs the server no memory; the largest admitted landscape generates inside
SIAT_RENDER_TIMEOUT_S; no slow or half-sent request holds a connection past its timeout.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from xml.sax.saxutils import escape

import httpx

ROOT = Path(__file__).resolve().parents[1]
CAP = 60.0  # longest a slow client is watched


def emit(name: str, **fields) -> None:
    print(json.dumps({"name": name, **fields}), flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(tmp: str, **env) -> tuple[subprocess.Popen, str]:
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--port", str(port)], cwd=ROOT,
                            env={**os.environ, "SIAT_CACHE_DIR": f"{tmp}/cache", "SIAT_LOG_LEVEL": "warning",
                                 "SIAT_SPEC_DB_URL": f"sqlite:///{tmp}/specs.sqlite3", "SIAT_WARM": "false",
                                 **env},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    while True:
        try:
            httpx.get(url + "/healthz", timeout=0.5)
            return proc, url
        except httpx.HTTPError:
            if proc.poll() is not None:
                raise SystemExit("benchmarks/limits.py: the server did not start") from None
            time.sleep(0.05)


def peak_mb(proc: subprocess.Popen) -> float:
    for line in Path(f"/proc/{proc.pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return round(int(line.split()[1]) / 1024, 1)
    return float("nan")


def spec_with(scenarios: int, n: int = 10) -> dict:
    """The DE14 preset with `scenarios` scenarios (its policy cases repeated) at size n."""
    from engine.spec import preset_spec
    base = preset_spec("DE14").model_dump(mode="json")
    shares = list(base["scenarios"].values())
    out = {"baseline": shares[0]}
    for i in range(scenarios - 1):
        out[f"P{i}"] = shares[1 + i % (len(shares) - 1)]
    return {**base, "n": n, "scenarios": out}


def soap_create(spec_text: str) -> bytes:
    return ("<?xml version='1.0' encoding='utf-8'?><soapenv:Envelope "
            "xmlns:soapenv='http://schemas.xmlsoap.org/soap/envelope/' xmlns:tns='urn:siat:landscapes'>"
            f"<soapenv:Body><tns:CreateLandscape><tns:spec>{escape(spec_text)}</tns:spec>"
            "</tns:CreateLandscape></soapenv:Body></soapenv:Envelope>").encode()


def spec_cases(proc, url) -> None:
    with httpx.Client(base_url=url, timeout=600) as c:
        body = json.dumps(spec_with(400)).encode()
        t = time.perf_counter()
        r = c.post("/api/v1/landscapes", content=body, headers={"Content-Type": "application/json"})
        answered = time.perf_counter() - t
        fields = {"bytes": len(body), "status": r.status_code, "answer_s": round(answered, 3)}
        if r.status_code == 201:
            t = time.perf_counter()
            report = c.get(f"/api/v1/landscapes/{r.json()['id']}")
            fields.update(report_status=report.status_code, report_s=round(time.perf_counter() - t, 2))
        else:
            fields["problems"] = r.json().get("problems")
        emit("spec_400_rest", **fields, server_peak_mb=peak_mb(proc))

        text = json.dumps(spec_with(7000))
        envelope = soap_create(text)
        t = time.perf_counter()
        r = c.post("/soap", content=envelope, headers={"Content-Type": "text/xml; charset=utf-8"})
        fault = r.text.partition("<faultstring>")[2].partition("</faultstring>")[0][:160]
        emit("spec_7000_soap", spec_bytes=len(text), envelope_bytes=len(envelope), status=r.status_code,
             answer_s=round(time.perf_counter() - t, 3), fault=fault or None, server_peak_mb=peak_mb(proc))

        try:
            from engine.spec import MAX_SCENARIOS
        except ImportError:  # before the caps
            MAX_SCENARIOS = 16
        largest = spec_with(MAX_SCENARIOS)
        r = c.post("/api/v1/landscapes", json=largest)
        t = time.perf_counter()
        report = c.get(f"/api/v1/landscapes/{r.json()['id']}") if r.status_code == 201 else r
        emit("largest_admitted", scenarios=MAX_SCENARIOS, n=10, status=report.status_code,
             generate_s=round(time.perf_counter() - t, 2), server_peak_mb=peak_mb(proc))


def trickle(url: str, head: bytes, body: bytes = b"", *, slow_body: bool) -> tuple[float, bytes]:
    """Send `head` (then `body`) one byte a second; seconds until the server answered or closed
    the connection (CAP if neither), and what it answered."""
    port = int(url.rsplit(":", 1)[1])
    s = socket.create_connection(("127.0.0.1", port))
    s.settimeout(1.0)
    t = time.monotonic()
    data = head if not slow_body else body
    if slow_body:
        s.sendall(head)
    got = b""
    i = 0
    try:
        while time.monotonic() - t < CAP:
            if i < len(data):
                try:
                    s.sendall(data[i:i + 1])
                except OSError:
                    break
                i += 1
            try:
                chunk = s.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                break
            if not chunk:
                break
            got += chunk
            if b"\r\n\r\n" in got:
                break
        return time.monotonic() - t, got
    finally:
        s.close()


def slow_cases(url: str) -> None:
    head = b"GET /api/v1/regions HTTP/1.1\r\nHost: x\r\n" + b"X-Pad: " + b"a" * 200 + b"\r\n\r\n"
    took, got = trickle(url, head, slow_body=False)
    emit("slow_head", seconds=round(took, 1), answer=got.split(b"\r\n", 1)[0].decode() or "closed",
         open=took >= CAP)
    body = b'{"region": "X"}' + b" " * 200
    head = (b"POST /api/v1/landscapes HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Content-Length: %d\r\n\r\n" % len(body))
    took, got = trickle(url, head, body, slow_body=True)
    emit("slow_body", seconds=round(took, 1), answer=got.split(b"\r\n", 1)[0].decode() or "closed",
         open=took >= CAP)

    port = int(url.rsplit(":", 1)[1])
    wait = float(os.environ.get("SIAT_HEADER_TIMEOUT_S", 30)) + 5
    socks = []
    for _ in range(40):
        s = socket.create_connection(("127.0.0.1", port))
        s.sendall(b"GET /api/v1/regions HTTP/1.1\r\nHost: x\r\nX-Half: ")
        socks.append(s)
    time.sleep(1)
    t = time.perf_counter()
    normal = httpx.get(url + "/api/v1/regions", timeout=10).status_code
    normal_ms = (time.perf_counter() - t) * 1e3
    time.sleep(wait - 1)
    still_open = 0
    for s in socks:
        s.setblocking(False)
        try:
            s.recv(65536)  # b"": closed; bytes: answered (a 408)
        except BlockingIOError:
            still_open += 1  # nothing to read, and not closed
        except OSError:
            pass  # reset: closed
        s.close()
    emit("half_heads_40", waited_s=wait, still_open=still_open, normal_request=normal,
         normal_ms=round(normal_ms, 1))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--only", choices=["spec", "slow"])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="siat-limits-") as tmp:
        proc, url = start(tmp)
        try:
            if args.only in (None, "spec"):
                spec_cases(proc, url)
            if args.only in (None, "slow"):
                slow_cases(url)
        finally:
            proc.terminate()
            proc.wait(30)


if __name__ == "__main__":
    main()
