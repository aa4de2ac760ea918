"""The browser dialogues (report section 6), served from app/web/ with no external asset: the
Visualisation Matrix at /, the 3D Scene Dialogue at /scene, the thematic map at /map.

Pages are revalidated on every load (ETag); their scripts and styles are addressed with their
content hash (?v=...), so a browser keeps them until they change."""

from __future__ import annotations

import hashlib
import re
from functools import lru_cache
from importlib import resources

from fastapi import APIRouter, Request, Response

from engine.errors import NotFoundError

from .common import etag_matches

router = APIRouter(include_in_schema=False)

PAGES = {"/": "matrix.html", "/scene": "scene.html", "/map": "map.html"}
TYPES = {
    "css": "text/css; charset=utf-8",
    "js": "text/javascript; charset=utf-8",
    "svg": "image/svg+xml",
    "html": "text/html; charset=utf-8",
    "png": "image/png",
}
_ASSET = re.compile(r"^[a-z0-9_\-]+\.(css|js|svg|png)$")
_REF = re.compile(r'(/static/([a-z0-9_\-]+\.(?:css|js|svg|png)))"')


@lru_cache(maxsize=64)
def _file(name: str) -> bytes:
    return resources.files("app").joinpath("web", name).read_bytes()


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


@lru_cache(maxsize=8)
def _page(name: str) -> bytes:
    """The page with its assets' hashes in their addresses."""
    text = _file(name).decode("utf-8")
    return _REF.sub(lambda m: f'{m.group(1)}?v={_digest(_file(m.group(2)))}"', text).encode("utf-8")


def _answer(request: Request, data: bytes, media: str, cache_control: str) -> Response:
    tag = f'"{_digest(data)}"'
    headers = {"ETag": tag, "Cache-Control": cache_control}
    if etag_matches(request.headers.get("if-none-match"), tag.strip('"')):
        return Response(status_code=304, headers=headers)
    return Response(data, media_type=media, headers=headers)


def _page_route(path: str, name: str):
    async def page(request: Request) -> Response:
        return _answer(request, _page(name), TYPES["html"], "no-cache")

    page.__name__ = f"page_{name.split('.')[0]}"
    router.add_api_route(path, page, methods=["GET"])


for _path, _name in PAGES.items():
    _page_route(_path, _name)


@router.get("/static/{name}")
async def static(request: Request, name: str) -> Response:
    if not _ASSET.match(name):
        raise NotFoundError(f"asset {name[:64]!r}: no such file", "asset")
    try:
        data = _file(name)
    except (FileNotFoundError, IsADirectoryError):
        raise NotFoundError(f"asset {name!r}: no such file", "asset") from None
    versioned = request.query_params.get("v") == _digest(data)
    return _answer(
        request,
        data,
        TYPES[name.rsplit(".", 1)[1]],
        "public, max-age=31536000, immutable" if versioned else "no-cache",
    )
