"""For the people who run it: liveness, readiness, metrics."""
from __future__ import annotations

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

router = APIRouter(tags=["ops"])


@router.get("/healthz", summary="Alive (answers while renders run)")
async def healthz() -> dict:
    return {"status": "ok"}


@router.get("/readyz", summary="Ready: EGL context up, the cache usable, the spec store answering")
def readyz(request: Request) -> JSONResponse:
    state = request.app.state
    warmed = getattr(state, "warmed", None)
    checks = {"warm": state.ready.is_set() and (warmed is None or warmed.is_set()), "render": _render_ok(),
              "cache": _cache_ok(state.store.cache), "specs": _specs_ok(state.store.specs)}
    ok = all(checks.values())
    return JSONResponse({"status": "ready" if ok else "not ready", "checks": checks},
                        status_code=200 if ok else 503)


def _render_ok() -> bool:
    try:
        from engine.render import context
        return bool(context.info().get("renderer"))
    except Exception:
        return False


def _cache_ok(cache) -> bool:
    probe = "readyz-probe"
    try:
        cache.put(probe, b"ok")
        found = cache.get(probe)
        return found is not None and found[0] == b"ok"
    except Exception:
        return False


def _specs_ok(specs) -> bool:
    """The spec store answers a read: without it no new landscape can be given an id."""
    try:
        if specs is not None:
            specs.get("readyz-probe")
        return True
    except Exception:
        return False


@router.get("/metrics", summary="Prometheus metrics of this worker", response_class=Response)
def metrics(request: Request) -> Response:
    return Response(generate_latest(request.app.state.metrics.registry), media_type=CONTENT_TYPE_LATEST)
