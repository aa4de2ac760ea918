"""The service's ASGI middleware, each added in app.main with ``add_middleware``.

Pure ASGI classes (a BaseHTTPMiddleware costs a task group per request), each given the app
it wraps and its options as keywords, so a new one (CORS, Range, ...) is one more class here and
one more line in create_app. From the outside in: RequestContext, CORS (Starlette's),
Ranges, Gzip, HeadAsGet, the views' cache front (app.api.front), BodyLimit, SoapRoute.
"""
from __future__ import annotations

import functools
import gzip
import os
import re
import threading
import time
import uuid
from collections import OrderedDict

import anyio
from fastapi.responses import JSONResponse

from engine.errors import InputError

from . import errors, logs


class RequestContext:
    """Request id (X-Request-ID, kept if the client sent one), one log line and the metrics
    per request. An unexpected error is answered here (errors.unexpected), so that its 500
    carries the request id too."""

    def __init__(self, app, state):
        self.app, self.state = app, state

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope["headers"])
        rid = headers.get(b"x-request-id", b"").decode("latin-1")[:64] or uuid.uuid4().hex
        start = time.perf_counter()
        status = {"code": 500, "cache": None, "started": False}

        async def send_with_id(message):
            if message["type"] == "http.response.start":
                status["code"], status["started"] = message["status"], True
                hdrs = list(message.get("headers", []))
                for k, v in hdrs:
                    if k == b"x-cache":
                        status["cache"] = v.decode()
                hdrs.append((b"x-request-id", rid.encode("latin-1")))
                message = {**message, "headers": hdrs}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        except Exception as exc:
            if status["started"]:
                raise
            await (await errors.unexpected(None, exc))(scope, receive, send_with_id)
        finally:
            self._record(scope, rid, status, (time.perf_counter() - start) * 1e3)

    def _record(self, scope, rid: str, status: dict, ms: float) -> None:
        template = getattr(scope.get("route"), "path", None) or "unmatched"
        metrics = getattr(self.state, "metrics", None)
        if metrics is not None:
            metrics.observe_request(template, scope["method"], status["code"], ms / 1e3)
        logs.request({"request_id": rid, "method": scope["method"], "path": scope["path"], "route": template,
                      "status": status["code"], "ms": round(ms, 2), "cache": status["cache"],
                      "pid": os.getpid()})


class HeadAsGet:
    """HEAD wherever GET works (FastAPI routes declare GET only): the GET's status and headers,
    Content-Length included, without its body."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] != "HEAD":
            return await self.app(scope, receive, send)

        async def headers_only(message):
            if message["type"] == "http.response.body":
                if message.get("more_body"):
                    return
                message = {"type": "http.response.body", "body": b""}
            await send(message)

        inner = {**scope, "method": "GET"}
        try:
            await self.app(inner, receive, headers_only)
        finally:
            if "route" in inner:  # the route that answered, for RequestContext's line and metrics
                scope["route"] = inner["route"]


async def _buffered(app, scope, receive) -> tuple[dict | None, bytes, list]:
    """Run ``app`` and hold its answer: (start message, whole body, the messages as sent)."""
    start, chunks, messages = None, [], []

    async def hold(message):
        nonlocal start
        messages.append(message)
        if message["type"] == "http.response.start":
            start = message
        elif message["type"] == "http.response.body":
            chunks.append(message.get("body", b""))

    await app(scope, receive, hold)
    return start, b"".join(chunks), messages


def _header(headers, name: bytes) -> bytes | None:
    return next((v for k, v in headers if k.lower() == name), None)


def _replace_headers(headers, drop: set[bytes], add: list[tuple[bytes, bytes]]) -> list:
    return [(k, v) for k, v in headers if k.lower() not in drop] + add


class Ranges:
    """Byte ranges (RFC 9110 section 14) on every 200 answer with a strong ETag (grids, views,
    maps: bytes that never change under their tag), as GDAL's /vsicurl/ and QGIS need to read
    a grid over HTTP: Accept-Ranges on GET and HEAD; a GET with Range gets 206 with one range
    or multipart/byteranges with several, 416 when none can be met, and the whole answer when
    If-Range names other bytes. HEAD ignores Range (range handling is defined for GET only)."""

    MAX_RANGES = 32  # more parts than that: the whole answer (RFC 9110 allows ignoring Range)

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] not in ("GET", "HEAD"):
            return await self.app(scope, receive, send)
        asked = _header(scope["headers"], b"range") if scope["method"] == "GET" else None
        if asked is None:
            async def advertise(message):
                if message["type"] == "http.response.start" and self._rangeable(message):
                    message = {**message, "headers": [*message["headers"], (b"accept-ranges", b"bytes")]}
                await send(message)
            return await self.app(scope, receive, advertise)
        start, body, messages = await _buffered(self.app, scope, receive)
        rangeable = start is not None and self._rangeable(start)
        spans = byte_ranges(asked.decode("latin-1"), len(body)) if rangeable else None
        if spans is None or len(spans) > self.MAX_RANGES or not self._if_range(scope, start):
            for message in messages:  # the whole answer, as it was
                if message["type"] == "http.response.start" and rangeable:
                    message = {**message, "headers": [*message["headers"], (b"accept-ranges", b"bytes")]}
                await send(message)
            return
        size = len(body)
        if not spans:
            drop = {b"content-type", b"etag", b"cache-control", b"content-disposition"}
            unsatisfied = [(b"content-range", f"bytes */{size}".encode())]
            return await self._send(send, start, 416, drop, unsatisfied, b"")
        if len(spans) == 1:
            (a, b), = spans
            add = [(b"content-range", f"bytes {a}-{b}/{size}".encode())]
            return await self._send(send, start, 206, set(), add, body[a:b + 1])
        boundary = uuid.uuid4().hex.encode()
        kind = _header(start["headers"], b"content-type") or b"application/octet-stream"
        parts = b"".join(b"\r\n--%s\r\ncontent-type: %s\r\ncontent-range: bytes %d-%d/%d\r\n\r\n%s"
                         % (boundary, kind, a, b, size, body[a:b + 1]) for a, b in spans)
        parts += b"\r\n--%s--\r\n" % boundary
        add = [(b"content-type", b"multipart/byteranges; boundary=" + boundary)]
        return await self._send(send, start, 206, {b"content-type"}, add, parts)

    @staticmethod
    def _rangeable(start: dict) -> bool:
        etag = _header(start.get("headers", []), b"etag")
        return (start["status"] == 200 and etag is not None and not etag.startswith(b"W/")
                and _header(start["headers"], b"content-encoding") is None)

    @staticmethod
    def _if_range(scope, start) -> bool:
        """No If-Range, or it names these bytes (strong comparison; a date never matches: the
        answers carry no Last-Modified)."""
        sent = _header(scope["headers"], b"if-range")
        return sent is None or sent.strip() == _header(start["headers"], b"etag")

    @staticmethod
    async def _send(send, start, status: int, drop: set, add: list, body: bytes):
        add = [*add, (b"accept-ranges", b"bytes"), (b"content-length", str(len(body)).encode())]
        headers = _replace_headers(start["headers"], drop | {b"content-length", b"accept-ranges"}, add)
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})


_RANGE = re.compile(r"^\s*(\d*)\s*-\s*(\d*)\s*$")


def byte_ranges(value: str, size: int) -> list[tuple[int, int]] | None:
    """The satisfiable (first, last) spans of a Range value for ``size`` bytes, in the order
    asked; [] when none is satisfiable; None when it is not a valid bytes range set (then
    the header is ignored)."""
    unit, _, spec = value.partition("=")
    if unit.strip().lower() != "bytes" or not spec.strip():
        return None
    spans = []
    for part in spec.split(","):
        m = _RANGE.match(part)
        if not m or not (m.group(1) or m.group(2)):
            return None
        first, last = m.group(1), m.group(2)
        if first:
            a = int(first)
            b = min(int(last), size - 1) if last else size - 1
            if last and int(last) < a:
                return None
            if a < size:
                spans.append((a, b))
        else:  # a suffix: the last N bytes
            n = int(last)
            if n > 0 and size > 0:
                spans.append((max(0, size - n), size - 1))
    return spans


class Gzip:
    """gzip for text answers (ESRI ASCII grids compress about 5x; XML, JSON) to a GET whose
    client accepts it, when no proxy in front does it (SIAT_GZIP). Not for a Range request, a
    HEAD or an image: GDAL's /vsicurl/ reads sizes and byte offsets of the bytes themselves.
    The ETag turns weak (the same content, other bytes), as nginx's gzip does, so If-None-Match
    still matches and If-Range no longer does."""

    TYPES = (b"text/", b"application/json", b"application/xml", b"application/vnd.ogc.se_xml",
             b"application/gml+xml", b"application/vnd.oai.openapi")
    MIN_BYTES = 1024

    KEEP_BYTES = 32 << 20  # gzipped answers kept by ETag, so a hit is not compressed again

    def __init__(self, app, enabled: bool = True):
        self.app, self.enabled = app, enabled
        self._done: OrderedDict[bytes, bytes] = OrderedDict()
        self._done_bytes = 0

    async def __call__(self, scope, receive, send):
        if (not self.enabled or scope["type"] != "http" or scope["method"] != "GET"
                or _header(scope["headers"], b"range") is not None or not _accepts_gzip(scope["headers"])):
            return await self.app(scope, receive, send)
        start, body, messages = await _buffered(self.app, scope, receive)
        headers = start["headers"] if start else []
        kind = _header(headers, b"content-type") or b""
        if (start is None or start["status"] != 200 or len(body) < self.MIN_BYTES
                or _header(headers, b"content-encoding") is not None or not kind.startswith(self.TYPES)):
            for message in messages:
                await send(message)
            return
        etag = _header(headers, b"etag")
        packed = await self._packed(body, etag)
        add = [(b"content-encoding", b"gzip"), (b"content-length", str(len(packed)).encode()),
               (b"vary", b"Accept-Encoding")]
        if etag is not None:
            add.append((b"etag", etag if etag.startswith(b"W/") else b"W/" + etag))
        headers = _replace_headers(headers, {b"content-length", b"etag", b"vary", b"accept-ranges"}, add)
        await send({"type": "http.response.start", "status": 200, "headers": headers})
        await send({"type": "http.response.body", "body": packed})


    async def _packed(self, body: bytes, etag: bytes | None) -> bytes:
        """The gzipped body: the one made before for the same strong ETag (the same bytes), else
        compressed, off the event loop when large (an n = 10 grid is 7 MB)."""
        strong = etag is not None and not etag.startswith(b"W/")
        if strong and etag in self._done:
            self._done.move_to_end(etag)
            return self._done[etag]
        pack = functools.partial(gzip.compress, body, compresslevel=5, mtime=0)
        packed = await anyio.to_thread.run_sync(pack) if len(body) > 256 << 10 else pack()
        if strong:
            self._done[etag] = packed
            self._done_bytes += len(packed)
            while self._done_bytes > self.KEEP_BYTES:
                self._done_bytes -= len(self._done.popitem(last=False)[1])
        return packed


def _accepts_gzip(headers) -> bool:
    """Accept-Encoding names gzip (or *) without q=0."""
    value = (_header(headers, b"accept-encoding") or b"").decode("latin-1").lower()
    for item in value.split(","):
        name, _, params = item.partition(";")
        if name.strip() in ("gzip", "*"):
            q = params.strip().removeprefix("q=")
            try:
                return not params.strip().startswith("q=") or float(q) > 0
            except ValueError:
                return False
    return False


class BodyLimit:
    """413 for a REST body over the limit (SOAP has its own guard and limit)."""

    def __init__(self, app, limit: int):
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["path"].startswith("/soap"):
            return await self.app(scope, receive, send)
        length = dict(scope["headers"]).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.limit:
            return await self._refuse(scope, receive, send)
        seen, too_large = 0, False

        async def limited():
            nonlocal seen, too_large
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.limit:
                too_large = True
                raise _TooLarge
            return message

        async def unless_refused(message):  # FastAPI answers a failed body read with its own 400
            if not too_large:
                await send(message)

        try:
            await self.app(scope, limited, unless_refused)
        except _TooLarge:
            pass
        if too_large:
            await self._refuse(scope, receive, send)

    async def _refuse(self, scope, receive, send):
        problem = InputError(("body", f"must be at most {self.limit} bytes"))
        await JSONResponse(errors.body(problem, 413), status_code=413)(scope, receive, send)


class _TooLarge(Exception):
    pass


class Later:
    """An ASGI app that the lifespan provides (the SOAP app needs the store): 503 until then.
    The lifespan hands over ``build`` rather than the app: spyne and the WSGI bridge are imported
    and the app made at the first request (or by :meth:`ensure`), not before the server listens."""

    app = None
    build = None

    def __init__(self):
        self._lock = threading.Lock()

    def ensure(self):
        """The app, made by ``build`` once (None before the lifespan has set it)."""
        with self._lock:
            if self.app is None and self.build is not None:
                self.app = self.build()
            return self.app

    async def __call__(self, scope, receive, send):
        app = self.app
        if app is None and self.build is not None:
            app = await anyio.to_thread.run_sync(self.ensure)
        if app is None:
            body = {"error": "NotReady", "status": 503, "message": "starting", "problems": []}
            return await JSONResponse(body, 503)(scope, receive, send)
        await app(scope, receive, send)


class SoapRoute:
    """/soap (and /soap/...) to the SOAP app, without the redirect to /soap/ that a Starlette
    mount answers: the Flex client posts to the address in the WSDL, exactly."""

    def __init__(self, app, soap):
        self.app, self.soap = app, soap

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and (scope["path"] == "/soap" or scope["path"].startswith("/soap/")):
            scope["route"] = _SOAP_ROUTE  # for the request line and metrics
            root = scope.get("root_path", "") + "/soap"
            return await self.soap({**scope, "root_path": root}, receive, send)
        await self.app(scope, receive, send)


class Route:
    """What RequestContext reads of ``scope["route"]`` (the route template of the request line
    and the metrics), for requests answered before FastAPI's router."""

    def __init__(self, path: str):
        self.path = path


_SOAP_ROUTE = Route("/soap")
