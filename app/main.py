"""create_app(settings): the FastAPI application, REST + WPVS + SOAP + ops, over engine.store.

The lifespan builds the caches and the store, starts the render thread and warms the numba
kernels before the first request. Middleware is plain ASGI (no per-request task groups): a
request id and one log line per request, a body-size limit, and the metrics.
"""
from __future__ import annotations

import logging
import os
import threading
import time
import uuid
from contextlib import asynccontextmanager
from pathlib import Path

from a2wsgi import WSGIMiddleware
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException

from engine.cache import build_cache
from engine.errors import Busy, EngineError, InputError
from engine.store import LandscapeStore

from . import errors
from .api import landscapes, ops, viewer, wpvs
from .api.front import CacheFront
from .logs import configure
from .metrics import Metrics
from .settings import Settings
from .soap import make_soap_app

log = logging.getLogger("siat")
VERSION = "0.2.0"


def build_store(settings: Settings, metrics: Metrics | None = None) -> LandscapeStore:
    cache_dir = Path(settings.cache_dir)
    mb = 1 << 20
    cache = build_cache(settings.cache_memory_mb * mb, str(cache_dir / "views"), settings.cache_disk_mb * mb,
                        settings.redis_url, redis_ttl_s=settings.redis_ttl_s,
                        # another replica's render lock: waited for no longer than a render may take
                        lock_ttl_s=settings.render_timeout_s)
    # specs are what clients POSTed, not made again: the ones put while Redis is down are
    # written to it when it returns, so every replica knows their ids
    specs = build_cache(16 * mb, str(cache_dir / "specs"), 256 * mb, settings.redis_url, redis_replay=10_000)
    return LandscapeStore(cache, specs, max_n=settings.max_n, memo_size=settings.landscapes_in_memory,
                          render_timeout_s=settings.render_timeout_s,
                          on_generate=metrics.generate.observe if metrics else None,
                          on_render=metrics.render.observe if metrics else None)


def warm(store: LandscapeStore) -> None:
    """Load the compiled kernels, start EGL and compile both styles' shaders (a tiny view
    each), so that the first request pays for none of it. One after the other: both hold the
    GIL, and a thread for the GL side made the warm-up slower, not faster."""
    from engine.landscape import generate
    from engine.spec import preset_spec

    tiny = generate(preset_spec("MT00", n=5))
    try:
        from engine import render
        render.start()
        for style in ("realistic", "schematic"):
            render.render_view(tiny, "baseline", render.ViewParams.parse({"style": style, "width": 32, "height": 24}))
    except EngineError as e:  # no EGL here: grids still work; /readyz says so
        log.warning("render unavailable: %s", e)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    if not logging.getLogger().handlers:  # a worker `siat serve --workers N` spawned: log as its parent
        configure(settings.log_json, settings.log_level)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        metrics = Metrics()
        store = build_store(settings, metrics)
        metrics.watch(store.cache)
        app.state.metrics, app.state.store = metrics, store
        app.state.soap.app = WSGIMiddleware(make_soap_app(store, settings))
        if settings.warm:
            t = time.perf_counter()
            warm(store)
            log.info("warm", extra={"fields": {"ms": round((time.perf_counter() - t) * 1e3, 1)}})
        app.state.ready.set()
        yield
        app.state.ready.clear()
        store.close()

    app = FastAPI(title="SIAT landscapes", version=VERSION, lifespan=lifespan,
                  description="Synthetic SIAT landscapes (3DLG): ESRI ASCII grids and perspective views, "
                              "REST, OGC WPVS and SOAP.")
    app.state.settings = settings
    app.state.ready = threading.Event()
    app.state.soap = _Deferred()
    app.include_router(landscapes.router)
    app.include_router(wpvs.router)
    app.include_router(ops.router)
    app.include_router(viewer.router)  # schemes, classify, legends, indicators, maps, the pages

    @app.exception_handler(EngineError)
    async def engine_error(request: Request, exc: EngineError):
        status = errors.status_for(exc)
        if isinstance(exc, Busy):
            log.warning("busy: %s", exc)
        elif status >= 500:
            log.error("engine error", exc_info=exc)
        return JSONResponse(errors.body(exc, status), status_code=status, headers=errors.headers_for(exc))

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, exc: RequestValidationError):
        problem = InputError(errors.validation_problems(exc.errors()))
        return JSONResponse(errors.body(problem, 422), status_code=422)

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, exc: HTTPException):
        message = str(exc.detail)
        problems = []
        if exc.status_code == 400 and "body" in message:  # FastAPI: nested too deeply, bad charset...
            message = "request body: could not be parsed (not JSON in the declared charset, or nested too deeply)"
            problems = [{"field": "body", "rule": message}]
        return JSONResponse({"error": "HTTPException", "status": exc.status_code, "message": message,
                             "problems": problems}, status_code=exc.status_code, headers=exc.headers)

    @app.exception_handler(Exception)
    async def unexpected(request: Request, exc: Exception):
        log.error("unexpected error", exc_info=exc)
        return JSONResponse({"error": "InternalError", "status": 500, "message": "internal error", "problems": []},
                            status_code=500)

    return RequestContext(HeadAsGet(CacheFront(BodyLimit(SoapRoute(app, app.state.soap), settings.max_body_bytes),
                                               app)), app)


class _Deferred:
    """The SOAP app, built in the lifespan (it needs the store)."""
    app = None

    async def __call__(self, scope, receive, send):
        if self.app is None:
            resp = JSONResponse({"error": "NotReady", "status": 503, "message": "starting", "problems": []}, 503)
            return await resp(scope, receive, send)
        await self.app(scope, receive, send)


class SoapRoute:
    """/soap (and /soap/...) to the SOAP app, without the redirect to /soap/ that a Starlette
    mount answers: the Flex client posts to the address in the WSDL, exactly."""

    def __init__(self, app, soap):
        self.app, self.soap = app, soap

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and (scope["path"] == "/soap" or scope["path"].startswith("/soap/")):
            scope["route"] = _SOAP_ROUTE  # for the request line and metrics
            return await self.soap({**scope, "root_path": scope.get("root_path", "") + "/soap"}, receive, send)
        await self.app(scope, receive, send)


class _SoapRoute:
    path = "/soap"


_SOAP_ROUTE = _SoapRoute()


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


class RequestContext:
    """Request id (X-Request-ID, kept if the client sent one), one log line and the metrics
    per request. Pure ASGI: a BaseHTTPMiddleware costs a task group per request."""

    def __init__(self, app, fastapi_app: FastAPI):
        self.app, self.fastapi_app = app, fastapi_app

    def __getattr__(self, name):  # uvicorn and tests look at .state, .router, ...
        return getattr(self.fastapi_app, name)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope["headers"])
        rid = headers.get(b"x-request-id", b"").decode("latin-1")[:64] or uuid.uuid4().hex
        start = time.perf_counter()
        status = {"code": 500, "cache": None}

        async def send_with_id(message):
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
                hdrs = list(message.get("headers", []))
                for k, v in hdrs:
                    if k == b"x-cache":
                        status["cache"] = v.decode()
                hdrs.append((b"x-request-id", rid.encode("latin-1")))
                message = {**message, "headers": hdrs}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            ms = (time.perf_counter() - start) * 1e3
            route = scope.get("route")
            template = getattr(route, "path", None) or "unmatched"
            state = getattr(self.fastapi_app.state, "metrics", None)
            if state is not None:
                state.requests.labels(template, scope["method"], str(status["code"])).inc()
                state.latency.labels(template).observe(ms / 1e3)
            log.info("request", extra={"fields": {
                "request_id": rid, "method": scope["method"], "path": scope["path"], "route": template,
                "status": status["code"], "ms": round(ms, 2), "cache": status["cache"], "pid": os.getpid()}})
