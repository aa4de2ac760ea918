"""app.middleware on its own: an unexpected error is a 500 in the error body, with its request id."""
import asyncio
import logging

import httpx
from starlette.datastructures import State

from app.middleware import HeadAsGet, RequestContext


async def _broken(scope, receive, send):
    raise RuntimeError("a bug")


def _get(app, method="GET", headers=None):
    async def go():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as client:
            return await client.request(method, "/x", headers=headers)
    return asyncio.run(go())


def test_an_unexpected_error_is_a_500_with_the_request_id(caplog):
    with caplog.at_level(logging.INFO, logger="siat"):
        r = _get(RequestContext(_broken, state=State()), headers={"X-Request-ID": "bug-1"})
    assert r.status_code == 500 and r.headers["x-request-id"] == "bug-1"
    assert r.json() == {"error": "InternalError", "status": 500, "message": "internal error", "problems": []}
    assert "a bug" not in r.text, "no internals in the answer"
    lines = [rec for rec in caplog.records if rec.name == "siat"]
    assert any(rec.getMessage() == "unexpected error" and rec.exc_info for rec in lines)
    request = [rec.fields for rec in lines if rec.getMessage() == "request"]
    assert request and request[0]["status"] == 500 and request[0]["request_id"] == "bug-1"


async def _hello(scope, receive, send):
    body = b"hello " + scope["method"].encode()
    await send({"type": "http.response.start", "status": 200,
                "headers": [(b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


def test_head_is_the_get_without_its_body():
    r = _get(HeadAsGet(_hello), "HEAD")
    assert r.status_code == 200 and r.content == b"" and r.headers["content-length"] == "9"


def test_the_request_line_is_the_json_formatters_line(monkeypatch):
    """The request line written straight to the stream (app.logs.request) is the line the
    JSON formatter writes for the same record, but for the instant in its timestamp."""
    import io
    import json
    import re

    from app import logs
    stream = io.StringIO()
    monkeypatch.setattr("sys.stderr", stream)
    saved = logging.root.handlers[:], logging.root.level
    try:
        logs.configure(True, "info")
        fields = {"request_id": "r-1", "method": "GET", "path": "/api/v1/x\u00e9\"y", "route": "unmatched",
                  "status": 404, "ms": 0.5, "cache": None, "pid": 7}
        logs.request(fields)
        record = logging.getLogger("siat").makeRecord("siat", logging.INFO, __file__, 1, "request",
                                                      None, None, extra={"fields": fields})
        fast, slow = json.loads(stream.getvalue()), json.loads(logs.JsonFormatter().format(record))
        assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", fast["ts"])
        assert {**fast, "ts": None} == {**slow, "ts": None}
        assert list(fast) == list(slow), "the same keys in the same order"
    finally:
        logging.root.handlers[:], _ = saved
        logging.root.setLevel(saved[1])
