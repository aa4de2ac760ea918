"""create_app(settings): the FastAPI application, REST + WPVS + SOAP + ops, over engine.store.

Wiring only: the routers, the exception handlers (app.errors), the middleware (app.middleware
and the views' cache front), and a lifespan that builds the store (app.service) and starts the
warm-up of the kernels and EGL in the background; the SOAP app is made on the store at its first
request or once the warm-up is done (soap_app).
"""
from __future__ import annotations

import logging
import threading
from contextlib import asynccontextmanager

from fastapi import FastAPI
from starlette.middleware.cors import CORSMiddleware

from . import errors
from .api import crossdomain, docs, landscapes, ops, viewer, wcs, wms, wpvs
from .api.front import CacheFront
from .logs import configure
from .metrics import Metrics
from .middleware import BodyLimit, Gzip, HeadAsGet, Later, Ranges, RequestContext, SoapRoute
from .service import build_store, warm_in_background
from .settings import Settings

log = logging.getLogger("siat")
VERSION = "0.2.0"
#: What a page on another origin may send (beyond CORS's simple headers) and read.
CORS_REQUEST_HEADERS = ["Content-Type", "SOAPAction", "Range", "If-Range", "If-None-Match", "X-Request-ID"]
CORS_EXPOSED_HEADERS = ["ETag", "X-Cache", "X-Request-ID", "Content-Range", "Accept-Ranges", "Content-Length",
                        "Content-Disposition", "Location", "Retry-After"]


def soap_app(store, settings: Settings):
    """The SOAP face over WSGI: spyne and a2wsgi, imported here (a third of a second) rather
    than before the server listens, which a first view does not need."""
    from a2wsgi import WSGIMiddleware

    from .soap import make_soap_app
    return WSGIMiddleware(make_soap_app(store, settings))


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
        app.state.soap.build = lambda: soap_app(store, settings)  # made at the first /soap
        # the warm-up runs in the background: grids are answered meanwhile; /readyz waits for it
        app.state.warmed = warm_in_background() if settings.warm else None
        if app.state.warmed is not None:  # once warm, so that a first /soap does not wait for spyne
            threading.Thread(target=lambda: app.state.warmed.wait() and app.state.soap.ensure(),
                             name="siat-soap", daemon=True).start()
        app.state.ready.set()
        yield
        app.state.ready.clear()
        store.close()

    app = FastAPI(title="SIAT landscapes", version=VERSION, lifespan=lifespan,
                  docs_url=None, redoc_url=None, openapi_url=None,  # app.api.docs: local assets, prefix
                  description="Synthetic SIAT landscapes (3DLG): ESRI ASCII grids and perspective views, "
                              "REST, OGC WPVS and SOAP.")
    app.state.settings = settings
    app.state.ready = threading.Event()
    app.state.soap = Later()
    app.include_router(landscapes.router)
    app.include_router(wpvs.router)
    app.include_router(wms.router)
    app.include_router(wcs.router)
    app.include_router(ops.router)
    app.include_router(docs.router)
    app.include_router(crossdomain.router)
    app.include_router(viewer.router)  # schemes, classify, legends, indicators, maps, the pages
    errors.add_handlers(app)
    # the last added is the outermost: a request meets RequestContext first
    app.add_middleware(SoapRoute, soap=app.state.soap)
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    app.add_middleware(CacheFront, state=app.state)
    app.add_middleware(HeadAsGet)
    app.add_middleware(Gzip, enabled=settings.gzip)
    app.add_middleware(Ranges)
    app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins,
                       allow_methods=settings.cors_methods, allow_headers=CORS_REQUEST_HEADERS,
                       expose_headers=CORS_EXPOSED_HEADERS, max_age=86400)
    app.add_middleware(RequestContext, state=app.state)
    return app
