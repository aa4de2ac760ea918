"""A cache front for views: a GET whose view the memory layer holds is answered here, before
FastAPI's routing and parameter machinery (which costs more than the hit itself); anything
else (a miss, a new id, an error to explain) goes on to the routes, which say it properly.

The query is read by the same app.params.view_request the route uses, so both see the same view.
A request's view key is kept by its path and query string (the same ones always name the same
view on one renderer): reading and validating the parameters and hashing the key cost a hit
more than its logging and metrics together.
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
#: View keys kept by path and query string (forgotten all at once when full).
KEYS_KEPT = 4096


class CacheFront:
    """ASGI middleware; ``state``: the app's (its store and settings)."""

    def __init__(self, app, state):
        self.app, self.state = app, state
        self._keys: dict[tuple, tuple[str, str]] = {}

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
        known = self._keys.get((ident, name, scope["query_string"]))
        if known is None:
            try:
                query = dict(parse_qsl(scope["query_string"].decode("latin-1"), keep_blank_values=True))
                scenario, params = view_request(name, query, self.state.settings.max_size)
                known = (store.view_key(ident, scenario, params), VIEW_FORMATS[params.format])
            except EngineError:
                return False  # the route explains it
            if len(self._keys) >= KEYS_KEPT:
                self._keys.clear()
            self._keys[(ident, name, scope["query_string"])] = known
        key, media_type = known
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
        headers += [(b"x-cache", b"HIT"), (b"content-type", media_type.encode()),
                    (b"content-length", str(len(data)).encode())]
        scope["route"] = _VIEW_ROUTE  # for the request line and the metrics
        await send({"type": "http.response.start", "status": 200, "headers": headers})
        await send({"type": "http.response.body", "body": data})
        return True


_VIEW_ROUTE = Route("/api/v1/landscapes/{ident}/views/{name}")
