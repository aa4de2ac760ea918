"""What the faces share: cached bytes with ETag, Cache-Control and X-Cache, the public base URL
(WSDL address, WPVS capabilities), and the app's store."""
from __future__ import annotations

import re
from collections.abc import Callable
from urllib.parse import urlsplit

from fastapi import Request, Response

CACHE_CONTROL = "public, max-age=86400"


def etag_of(key: str) -> str:
    return f'"{key}"'


def etag_matches(sent: str | None, key: str) -> bool:
    """If-None-Match names these bytes: '*' (any current representation), or one of its
    entity tags, weak or strong (a GET compares weakly)."""
    if not sent:
        return False
    return sent.strip() == "*" or etag_of(key) in [t.strip().removeprefix("W/") for t in sent.split(",")]


def not_modified(request: Request, key: str) -> Response | None:
    """304 when the client already holds these bytes (If-None-Match)."""
    if etag_matches(request.headers.get("if-none-match"), key):
        return Response(status_code=304, headers={"ETag": etag_of(key), "Cache-Control": CACHE_CONTROL})
    return None


_HOST = re.compile(r"[A-Za-z0-9.\-_]+(:\d{1,5})?|\[[0-9A-Fa-f:.]+\](:\d{1,5})?")
_PREFIX = re.compile(r"(/[A-Za-z0-9._~\-]+)*/?")


def public_base(public_url: str | None, header: Callable[[str], str | None], scheme: str,
                host: str | None) -> str:
    """The base URL clients should use (WSDL address, WPVS capabilities): settings.public_url,
    else what the proxy says (Forwarded, else X-Forwarded-Proto/-Host/-Prefix), else the
    request's own scheme and Host. A header value that is no scheme, host or path is ignored."""
    if public_url:
        return public_url.rstrip("/")
    forwarded = _forwarded(header("forwarded"))

    def first(name: str) -> str:
        return (header(name) or "").split(",")[0].strip()

    proto = (forwarded.get("proto") or first("x-forwarded-proto")).lower()
    proto = proto if proto in ("http", "https") else scheme
    fhost = forwarded.get("host") or first("x-forwarded-host")
    host = fhost if _HOST.fullmatch(fhost) else (host if host and _HOST.fullmatch(host) else "localhost")
    prefix = first("x-forwarded-prefix")
    prefix = prefix.rstrip("/") if _PREFIX.fullmatch(prefix) else ""
    return f"{proto}://{host}{prefix}"


def base_of(request: Request) -> str:
    """public_base for a FastAPI request, with the app's settings."""
    return public_base(request.app.state.settings.public_url, request.headers.get, request.url.scheme,
                       request.headers.get("host"))


def prefix_of(request: Request) -> str:
    """The path the service lives under as clients see it ('' or '/siat'): SIAT_PUBLIC_URL's
    path, else X-Forwarded-Prefix; for the Location headers and /docs."""
    return urlsplit(base_of(request)).path.rstrip("/")


def _forwarded(value: str | None) -> dict[str, str]:
    """proto and host of the first (client-side) element of an RFC 7239 Forwarded header."""
    out = {}
    for pair in (value or "").split(",")[0].split(";"):
        name, _, val = pair.strip().partition("=")
        if name.lower() in ("proto", "host") and val:
            out[name.lower()] = val.strip().strip('"')
    return out


def cached(data: bytes, key: str, hit: bool, media_type: str, filename: str | None = None) -> Response:
    headers = {"ETag": etag_of(key), "Cache-Control": CACHE_CONTROL, "X-Cache": "HIT" if hit else "MISS"}
    if filename:
        headers["Content-Disposition"] = f'attachment; filename="{filename}"'
    return Response(content=data, media_type=media_type, headers=headers)


def store_of(request: Request):
    """The LandscapeStore of the request's app (built in its lifespan)."""
    return request.app.state.store
