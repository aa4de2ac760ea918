"""One table from engine exceptions to HTTP status codes and SOAP fault codes; one error body;
the app's exception handlers, which answer with them (add_handlers).

Every 4xx body names the field and the rule: {"error": ..., "message": ..., "problems":
[{"field": ..., "rule": ...}]}. Nothing a client sends can produce a 500.
"""
from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException

from engine.errors import (
    Busy,
    EngineError,
    GridError,
    InputError,
    NotFoundError,
    RenderUnavailable,
    SpecError,
    TooLarge,
)
from engine.specstore import SpecConflict, SpecStoreUnavailable

log = logging.getLogger("siat")

STATUS: tuple[tuple[type[EngineError], int], ...] = (
    (TooLarge, 413),
    (SpecError, 422),
    (GridError, 422),
    (InputError, 422),
    (NotFoundError, 404),
    (Busy, 503),
    (RenderUnavailable, 503),
    (SpecStoreUnavailable, 503),  # the database: try again shortly (Retry-After)
    (SpecConflict, 500),  # an id stored with other bytes: ours to look into, never the client's
    (EngineError, 500),
)


def status_for(exc: EngineError) -> int:
    return next(code for cls, code in STATUS if isinstance(exc, cls))


def soap_faultcode(exc: EngineError) -> str:
    """SOAP 1.1: Client for what the request got wrong, Server for our side."""
    return "Client" if status_for(exc) < 500 else "Server"


def body(exc: Exception, status: int) -> dict:
    problems = [{"field": f, "rule": r} for f, r in getattr(exc, "problems", [])]
    return {"error": type(exc).__name__, "status": status, "message": str(exc), "problems": problems}


def headers_for(exc: EngineError) -> dict[str, str]:
    """Retry-After for what passes (Busy, SpecStoreUnavailable: their retry_after_s)."""
    retry = getattr(exc, "retry_after_s", None)
    return {"Retry-After": str(retry)} if retry else {}


def validation_problems(errors: list[dict]) -> list[tuple[str, str]]:
    """FastAPI/pydantic request errors as (field, rule), the field named as the client wrote it
    ('width', 'style'), as the engine's own errors name it; the request body is 'body'."""
    out = []
    for err in errors:
        loc = [str(p) for p in err.get("loc", ())]
        if err.get("type") == "json_invalid":
            loc = ["body"]  # its second part is a character position, not a field
        elif len(loc) > 1 and loc[0] in ("query", "path", "header", "cookie", "body"):
            loc = loc[1:]
        rule = str(err.get("msg", "invalid")).removeprefix("Value error, ")
        detail = (err.get("ctx") or {}).get("error")
        if err.get("type") == "json_invalid" and detail:
            rule = f"{rule}: {detail}"
        out.append((".".join(loc) or "request", rule))
    return out


# --- the app's exception handlers -----------------------------------------------------------

def add_handlers(app: FastAPI) -> None:
    """Engine errors by the table above, FastAPI's request and HTTP errors in the same body,
    anything else a logged 500 that says no more than "internal error"."""
    app.add_exception_handler(EngineError, engine_error)
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(HTTPException, http_error)
    app.add_exception_handler(Exception, unexpected)


async def engine_error(request: Request, exc: EngineError) -> JSONResponse:
    status = status_for(exc)
    if isinstance(exc, (Busy, SpecStoreUnavailable)):
        log.warning("%s: %s", type(exc).__name__, exc)
    elif status >= 500:
        log.error("engine error", exc_info=exc)
    return JSONResponse(body(exc, status), status_code=status, headers=headers_for(exc))


async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    problem = InputError(validation_problems(exc.errors()))
    return JSONResponse(body(problem, 422), status_code=422)


async def http_error(request: Request, exc: HTTPException) -> JSONResponse:
    message = str(exc.detail)
    problems = []
    if exc.status_code == 400 and "body" in message:  # FastAPI: nested too deeply, bad charset...
        message = "request body: could not be parsed (not JSON in the declared charset, or nested too deeply)"
        problems = [{"field": "body", "rule": message}]
    return JSONResponse({"error": "HTTPException", "status": exc.status_code, "message": message,
                         "problems": problems}, status_code=exc.status_code, headers=exc.headers)


async def unexpected(request: Request | None, exc: Exception) -> JSONResponse:
    log.error("unexpected error", exc_info=exc)
    return JSONResponse({"error": "InternalError", "status": 500, "message": "internal error",
                         "problems": []}, status_code=500)
