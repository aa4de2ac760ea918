"""One table from engine exceptions to HTTP status codes and SOAP fault codes; one error body.

Every 4xx body names the field and the rule: {"error": ..., "message": ..., "problems":
[{"field": ..., "rule": ...}]}. Nothing a client sends can produce a 500.
"""
from __future__ import annotations

from engine.errors import Busy, EngineError, GridError, InputError, NotFoundError, RenderUnavailable, SpecError

STATUS: tuple[tuple[type[EngineError], int], ...] = (
    (SpecError, 422),
    (GridError, 422),
    (InputError, 422),
    (NotFoundError, 404),
    (Busy, 503),
    (RenderUnavailable, 503),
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
    return {"Retry-After": str(exc.retry_after_s)} if isinstance(exc, Busy) else {}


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
