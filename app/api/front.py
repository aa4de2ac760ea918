"""A cache front for views: a GET whose view the memory layer holds is answered here, before
FastAPI's routing and parameter machinery (which costs more than the hit itself); anything
else (a miss, a new id, an error to explain) goes on to the routes, which say it properly.

The query is read by the same app.params.view_request the route uses, so both see the same view.
"""
from __future__ import annotations

import re
from urllib.parse import parse_qsl

from engine.errors import EngineError
from engine.store import VIEW_FORMATS

from ..middleware import Route
from ..params import view_request
from .common import CACHE_CONTROL, etag_matches, etag_of

VIEW_PATH = re.compile(r"^/api/v1/landscapes/([^/]+)/views/([^/]+)$")


class CacheFront:
    """ASGI middleware; ``state``: the app's (its store and settings)."""

    def __init__(self, app, state):
        self.app, self.state = app, state

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["method"] == "GET":
            match = VIEW_PATH.match(scope["path"])
            if match and await self._answer(scope, send, *match.groups()):
                return
        await self.app(scope, receive, send)

    async def _answer(self, scope, send, ident: str, name: str) -> bool:
        store = getattr(self.state, "store", None)
        if store is None or not store.is_known(ident):
            return False
        try:
            query = dict(parse_qsl(scope["query_string"].decode("latin-1"), keep_blank_values=True))
            scenario, params = view_request(name, query, self.state.settings.max_size)
            key = store.view_key(ident, scenario, params)
        except EngineError:
            return False  # the route explains it
        etag = etag_of(key).encode()
        headers = [(b"etag", etag), (b"cache-control", CACHE_CONTROL.encode())]
        sent = dict(scope["headers"]).get(b"if-none-match")
        if sent is not None and etag_matches(sent.decode("latin-1"), key):
            scope["route"] = _VIEW_ROUTE
            await send({"type": "http.response.start", "status": 304, "headers": headers})
            await send({"type": "http.response.body", "body": b""})
            return True
        data = store.cache.get_local(key)
        if data is None:
            return False
        headers += [(b"x-cache", b"HIT"), (b"content-type", VIEW_FORMATS[params.format].encode()),
                    (b"content-length", str(len(data)).encode())]
        scope["route"] = _VIEW_ROUTE  # for the request line and the metrics
        await send({"type": "http.response.start", "status": 200, "headers": headers})
        await send({"type": "http.response.body", "body": data})
        return True


_VIEW_ROUTE = Route("/api/v1/landscapes/{ident}/views/{name}")
