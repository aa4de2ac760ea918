"""Responses shared by the routes: cached bytes with ETag, Cache-Control and X-Cache."""
from __future__ import annotations

from fastapi import Request, Response

CACHE_CONTROL = "public, max-age=86400"


def etag_of(key: str) -> str:
    return f'"{key}"'


def not_modified(request: Request, key: str) -> Response | None:
    """304 when the client already holds these bytes (If-None-Match)."""
    sent = request.headers.get("if-none-match")
    if sent and (sent.strip() == "*" or etag_of(key) in [t.strip().removeprefix("W/") for t in sent.split(",")]):
        return Response(status_code=304, headers={"ETag": etag_of(key), "Cache-Control": CACHE_CONTROL})
    return None


def cached(data: bytes, key: str, hit: bool, media_type: str, filename: str | None = None) -> Response:
    headers = {"ETag": etag_of(key), "Cache-Control": CACHE_CONTROL, "X-Cache": "HIT" if hit else "MISS"}
    if filename:
        headers["Content-Disposition"] = f'attachment; filename="{filename}"'
    return Response(content=data, media_type=media_type, headers=headers)


def store(request: Request):
    return request.app.state.store
