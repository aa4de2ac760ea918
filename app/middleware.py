"""The service's ASGI middleware, each added in app.main with ``add_middleware``.

Pure ASGI classes (a BaseHTTPMiddleware costs a task group per request), each given the app
it wraps and its options as keywords, so a new one (CORS, Range, ...) is one more class here and
one more line in create_app. From the outside in: RequestContext, HeadAsGet, the views' cache
front (app.api.front), BodyLimit, SoapRoute.
"""
from __future__ import annotations

import os
import time
import uuid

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
                      "status": status["code"], "ms": round(ms, 2), "cache": status["cache"], "pid": os.getpid()})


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

        await self.app({**scope, "method": "GET"}, receive, headers_only)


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
    """An ASGI app that the lifespan builds (the SOAP app needs the store): 503 until then."""

    app = None

    async def __call__(self, scope, receive, send):
        if self.app is None:
            body = {"error": "NotReady", "status": 503, "message": "starting", "problems": []}
            return await JSONResponse(body, 503)(scope, receive, send)
        await self.app(scope, receive, send)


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
