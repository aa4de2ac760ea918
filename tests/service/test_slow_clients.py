"""Slow and stalled clients against a real `siat serve` over real sockets (issue 11, item 6): a
request head or body that is not complete within its timeout gets 408 and a closed connection,
however it trickles; 40 half-sent heads do not keep the service from answering, and are all
closed; what arrives in time, or takes long to answer, is untouched. An idle kept-alive connection
is not a slow head: it stays open for SIAT_KEEP_ALIVE_S (longer than a proxy's or client's own
idle limit, so that they never send on a connection the service is just closing) and is then
closed without a word."""
import socket
import time

import httpx
import pytest
from servers import Server

TIMEOUT = 2.0  # SIAT_HEADER_TIMEOUT_S and SIAT_BODY_TIMEOUT_S of this server
HEAD = b"GET /api/v1/regions HTTP/1.1\r\nHost: test\r\n\r\n"


@pytest.fixture(scope="module")
def slow_server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("slow"), header_timeout_s=TIMEOUT, body_timeout_s=TIMEOUT).start()
    yield s
    s.stop()


def connect(server) -> socket.socket:
    return socket.create_connection(("127.0.0.1", server.port), timeout=10)


def answer(s: socket.socket) -> bytes:
    """Everything the server sends until it closes the connection."""
    out = b""
    while chunk := s.recv(65536):
        out += chunk
    return out


def trickle(s: socket.socket, data: bytes, every_s: float) -> float:
    """Send data a byte at a time until the server answers or closes; when that happened."""
    t = time.monotonic()
    s.settimeout(every_s)
    for i in range(len(data)):
        try:
            s.sendall(data[i:i + 1])
        except OSError:
            break
        try:
            s.recv(1, socket.MSG_PEEK)  # returns once the server has answered or closed
            break
        except TimeoutError:
            continue
    return time.monotonic() - t


def is_408(data: bytes, field: str) -> bool:
    return (data.startswith(b"HTTP/1.1 408 Request Timeout\r\n") and b"connection: close" in data
            and f'"field": "{field}"'.encode() in data)


def test_a_head_sent_a_byte_a_second_gets_408_at_the_timeout(slow_server):
    s = connect(slow_server)
    took = trickle(s, HEAD.replace(b"\r\n\r\n", b"\r\nX-Pad: " + b"a" * 100 + b"\r\n\r\n"), 0.5)
    got = answer(s)
    assert TIMEOUT - 0.2 < took < TIMEOUT + 1.5 and is_408(got, "head"), (took, got)


def test_forty_half_sent_heads_do_not_starve_the_service_and_are_all_closed(slow_server):
    socks = [connect(slow_server) for _ in range(40)]
    for s in socks:
        s.sendall(b"GET /api/v1/regions HTTP/1.1\r\nHost: test\r\nX-Half: ")
    t = time.monotonic()
    r = httpx.get(f"{slow_server.url}/api/v1/regions", timeout=5)  # meanwhile: answered at once
    assert r.status_code == 200 and time.monotonic() - t < 1.5
    answers = [answer(s) for s in socks]  # each closed by the server, none left open
    assert time.monotonic() - t < TIMEOUT + 3
    assert all(is_408(a, "head") for a in answers), {a[:40] for a in answers}


@pytest.mark.parametrize("path, content_type", [("/api/v1/landscapes", "application/json"),
                                                 ("/soap", "text/xml; charset=utf-8")])
def test_a_body_that_stops_halfway_gets_408_and_the_service_goes_on(slow_server, path, content_type):
    s = connect(slow_server)
    s.sendall(f"POST {path} HTTP/1.1\r\nHost: test\r\nContent-Type: {content_type}\r\n"
              f"Content-Length: 5000\r\n\r\n".encode() + b"{" * 10)
    t = time.monotonic()
    trickle(s, b" " * 100, 0.5)  # a byte every half second does not reset the deadline
    got = answer(s)
    took = time.monotonic() - t
    assert is_408(got, "body") and TIMEOUT - 0.2 < took < TIMEOUT + 1.5, (took, got)
    # the worker thread that read the SOAP body is free again; REST answers as before
    soap = httpx.post(f"{slow_server.url}/soap", headers={"Content-Type": "text/xml"}, timeout=10, content=(
        "<soapenv:Envelope xmlns:soapenv='http://schemas.xmlsoap.org/soap/envelope/' "
        "xmlns:tns='urn:siat:landscapes'><soapenv:Body><tns:ListRegions/></soapenv:Body></soapenv:Envelope>"))
    assert soap.status_code == 200 and b"DE14" in soap.content
    assert httpx.get(f"{slow_server.url}/api/v1/styles", timeout=5).status_code == 200


def test_the_next_head_on_a_kept_alive_connection_has_its_deadline_too(slow_server):
    s = connect(slow_server)
    s.sendall(HEAD)
    first = s.recv(65536)
    assert first.startswith(b"HTTP/1.1 200 ")
    while b"DE14" not in first or not first.rstrip().endswith(b"]"):
        first += s.recv(65536)
    t = time.monotonic()
    s.sendall(b"GET /api/v1/regions HTTP/1.1\r\n")  # a second request, never finished
    got = answer(s)
    assert is_408(got, "head") and time.monotonic() - t < TIMEOUT + 1.5, got


def one_answer(s: socket.socket) -> bytes:
    """One whole response (head and Content-Length body) off a kept-alive connection."""
    data = b""
    while b"\r\n\r\n" not in data:
        data += s.recv(65536)
    head, _, body = data.partition(b"\r\n\r\n")
    length = int(next(line.split(b":")[1] for line in head.split(b"\r\n")
                      if line.lower().startswith(b"content-length:")))
    while len(body) < length:
        body += s.recv(65536)
    return head


def test_an_idle_kept_alive_connection_outlives_the_head_timeout_and_uvicorns_5_s(slow_server):
    s = connect(slow_server)
    s.sendall(HEAD)
    assert one_answer(s).startswith(b"HTTP/1.1 200 ")
    time.sleep(6.0)  # idle: past the 2 s head timeout and uvicorn's own keep-alive default (5 s)
    s.sendall(HEAD)
    assert one_answer(s).startswith(b"HTTP/1.1 200 ")


def test_an_idle_connection_is_closed_without_a_word_after_keep_alive_s(tmp_path):
    server = Server(tmp_path, keep_alive_s=1.5).start()
    try:
        s = connect(server)
        s.sendall(HEAD)
        assert one_answer(s).startswith(b"HTTP/1.1 200 ")
        t = time.monotonic()
        assert answer(s) == b""  # closed, no 408: nothing was asked
        assert 1.3 < time.monotonic() - t < 3.5
    finally:
        server.stop()


def test_what_arrives_in_time_is_served_however_it_was_split(slow_server):
    s = connect(slow_server)
    for part in (HEAD[:10], HEAD[10:30], HEAD[30:]):
        s.sendall(part)
        time.sleep(TIMEOUT / 4)  # the whole head inside the timeout, in pieces
    got = s.recv(65536)
    assert got.startswith(b"HTTP/1.1 200 "), got[:200]
    body = b'{"region": "X"}'
    r = httpx.post(f"{slow_server.url}/api/v1/landscapes", content=body, timeout=10,
                   headers={"Content-Type": "application/json"})
    assert r.status_code == 422  # read whole, then refused for what it says, not for time


def test_an_answer_that_takes_longer_than_the_timeouts_is_not_cut(slow_server):
    """The deadlines are the client's: once the request has arrived, the answer may take its
    time (a generation, a render: they have SIAT_RENDER_TIMEOUT_S)."""
    spec = {"region": "SLOW", "n": 10, "seed": 11, "elevation": {"hills": 1},
            "scenarios": {"baseline": {"arable_land": 60, "forest": 40, "pastures": 0,
                                       "artificial_surfaces": 0, "permanent_crops": 0, "open_spaces": 0,
                                       "water_bodies": 0, "semi_natural_vegetation": 0,
                                       "shrubs_herbaceous": 0}}}
    ident = httpx.post(f"{slow_server.url}/api/v1/landscapes", json=spec, timeout=10).json()["id"]
    # generating 1025 x 1025 cells and writing 7 MB of ESRI ASCII: longer than 2 s on 2 cores
    r = httpx.get(f"{slow_server.url}/api/v1/landscapes/{ident}/grids/dem.asc", timeout=60)
    assert r.status_code == 200 and r.content.startswith(b"ncols 1025\n") and len(r.content) > 1_000_000
