"""The landscapes a service knows, and everything made from them, behind the caches.

Ids: a posted spec's id is the hash of its normalised JSON and the generator version
(engine.spec.spec_key), so the same spec always gets the same id; a preset's region code is an
id too. Specs are kept in their own small cache (any replica can regenerate a landscape from
its spec: generation is deterministic); generated landscapes in a small in-process LRU; views
and grids in the render cache, keyed by everything that decides their bytes.
"""
from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor, TimeoutError as FutureTimeout

from . import __version__
from .cache import LayeredCache, cache_key
from .errors import Busy, NotFoundError, SpecError
from .export import header, layer, layer_names, report_json
from .flight import SingleFlight
from .grids import PRJ_WKT, to_ascii
from .landscape import Landscape, generate
from .spec import LandscapeSpec, parse_spec, preset_spec, presets, spec_key

#: Formats of a grid layer and their media types.
GRID_FORMATS = {"asc": "text/plain; charset=us-ascii", "prj": "text/plain; charset=us-ascii",
                "tif": "image/tiff"}
VIEW_FORMATS = {"jpeg": "image/jpeg", "png": "image/png"}


class LandscapeStore:
    """create / spec / landscape / report / grid / view: the whole service, without HTTP."""

    def __init__(self, cache: LayeredCache, specs: LayeredCache, *, max_n: int = 10,
                 memo_size: int = 8, render_timeout_s: float = 30.0,
                 on_generate: Callable[[float], None] | None = None,
                 on_render: Callable[[float], None] | None = None):
        self.cache, self.specs = cache, specs
        self.max_n, self.render_timeout_s = max_n, render_timeout_s
        self.on_generate = on_generate or (lambda s: None)
        self.on_render = on_render or (lambda s: None)
        self._memo: OrderedDict[str, Landscape] = OrderedDict()
        self._ids: dict[str, tuple[LandscapeSpec, str]] = {}
        self._memo_size = memo_size
        self._lock = threading.Lock()
        self._generating = SingleFlight()  # landscapes, by spec key
        self._rendering = SingleFlight()  # renders under way, by view key (outliving a request that gave up)
        self._abandoned: set[str] = set()  # renders whose request gave up (Busy): they cache themselves
        self._renders = ThreadPoolExecutor(max_workers=2, thread_name_prefix="view")

    # --- specs and ids ----------------------------------------------------------------------

    def create(self, data) -> str:
        """Validate and keep a spec; its id."""
        spec = data if isinstance(data, LandscapeSpec) else parse_spec(data)
        if spec.n > self.max_n:
            raise SpecError(("n", f"must be <= {self.max_n} through this service (got {spec.n})"))
        from .spec import Plan
        Plan(spec)  # shares and the rest must resolve, or it is refused now, not on first use
        key = spec_key(spec)
        self.specs.put(f"spec-{key}", spec.model_dump_json().encode())
        self._ids.setdefault(key, (spec, key))
        return key

    def known(self) -> list[tuple[str, LandscapeSpec]]:
        """(id, spec) of the presets and of every landscape this process has been given or asked
        for, presets first."""
        out = {code: self.spec(code) for code in presets()}
        out.update({ident: spec for ident, (spec, _) in list(self._ids.items()) if ident not in out})
        return list(out.items())

    def spec(self, ident: str) -> LandscapeSpec:
        return self._known(ident)[0]

    def _known(self, ident: str) -> tuple[LandscapeSpec, str]:
        """(spec, spec_key) of an id; kept once seen (an id's spec never changes), so a cache
        hit costs no validation or hashing of the spec."""
        known = self._ids.get(ident)
        if known is not None:
            return known
        if ident in presets():
            spec = preset_spec(ident)
        else:
            found = self.specs.get(f"spec-{ident}") if _is_key(ident) else None
            if found is None:
                shown = ident if len(ident) <= 64 else ident[:64] + "..."
                raise NotFoundError(f"landscape {shown!r}: no such landscape (POST a spec to "
                                    f"/api/v1/landscapes, or use a region code: {', '.join(presets())})",
                                    "landscape")
            spec = parse_spec(found[0])
        known = self._ids[ident] = (spec, spec_key(spec))
        while len(self._ids) > 4096:  # ids are tiny; the bound only stops a flood of posts
            self._ids.pop(next(iter(self._ids)))
        return known

    def landscape(self, ident: str) -> Landscape:
        """The generated landscape, from the memo or made once however many ask at a time."""
        spec, key = self._known(ident)
        with self._lock:
            if key in self._memo:
                self._memo.move_to_end(key)
                return self._memo[key]
        return self._generating.run(key, lambda: self._generate(key, spec))[0]

    def _generate(self, key: str, spec: LandscapeSpec) -> Landscape:
        t = time.perf_counter()
        ls = generate(spec)
        self.on_generate(time.perf_counter() - t)
        with self._lock:
            self._memo[key] = ls
            while len(self._memo) > self._memo_size:
                self._memo.popitem(last=False)
        return ls

    def scenarios(self, ident: str) -> list[str]:
        return list(self.spec(ident).scenarios)

    # --- products ---------------------------------------------------------------------------

    def report(self, ident: str) -> bytes:
        """report.json, cached like grids and views (a replica that has it need not generate)."""
        key = cache_key("report", self._known(ident)[1], __version__)
        data, _ = self.cache.get_or_create(key, lambda: report_json(self.landscape(ident)).encode())
        return data

    def grid_key(self, ident: str, name: str, fmt: str) -> str:
        if fmt not in GRID_FORMATS:
            raise NotFoundError(f"grid format {fmt!r}: formats are {', '.join(GRID_FORMATS)}", "format")
        return cache_key("grid", self._known(ident)[1], name, fmt, __version__)

    def grid(self, ident: str, name: str, fmt: str) -> tuple[bytes, str, bool]:
        """(bytes, key, hit) of a grid layer as ESRI ASCII, its .prj, or GeoTIFF."""
        key = self.grid_key(ident, name, fmt)

        def make() -> bytes:
            ls = self.landscape(ident)
            if name not in layer_names(ls):
                layer(ls, name)  # raises NotFoundError naming the layers
            if fmt == "prj":
                return (PRJ_WKT + "\n").encode()
            values, decimals = layer(ls, name)
            if fmt == "tif":
                from .grids import to_geotiff
                return to_geotiff(values, header(ls), decimals)
            return to_ascii(values, header(ls), decimals).encode("ascii")

        data, hit = self.cache.get_or_create(key, make)
        return data, key, hit

    def view_key(self, ident: str, scenario: str, params) -> str:
        """Everything that decides a view's bytes: the landscape, scenario and parameters, the
        code's versions and the renderer it runs on (a GPU replica and an llvmpipe one sharing
        Redis draw different bytes, so they must not share keys or ETags)."""
        from .render import RENDERER_VERSION, renderer_identity
        spec, key = self._known(ident)
        if scenario not in spec.scenarios:
            raise NotFoundError(f"scenario {scenario!r}: {ident} has {', '.join(spec.scenarios)}", "scenario")
        decides = params.model_dump(mode="json")
        if params.format != "jpeg":
            decides.pop("quality")  # JPEG's alone: a PNG is the same bytes at any quality
        return cache_key("view", key, scenario, decides, __version__, RENDERER_VERSION, renderer_identity())

    def is_known(self, ident: str) -> bool:
        """Whether ``ident`` resolves without I/O (seen before in this process)."""
        return ident in self._ids

    def view(self, ident: str, scenario: str, params) -> tuple[bytes, str, bool]:
        """(image bytes, key, hit). A render that outlasts render_timeout_s raises Busy; it
        goes on and lands in the cache, so the retry the 503 asks for is a hit."""
        key = self.view_key(ident, scenario, params)
        data, hit = self.cache.get_or_create(key, lambda: self._render(key, ident, scenario, params))
        return data, key, hit

    def _render(self, key: str, ident: str, scenario: str, params) -> bytes:
        from .render import render_view

        def job() -> bytes:
            t = time.perf_counter()
            out = render_view(self.landscape(ident), scenario, params)
            self.on_render(time.perf_counter() - t)
            return out

        # a render that outlasted an earlier request is waited for, not redone
        future, started = self._rendering.join(key, lambda: self._renders.submit(job))
        if started:
            future.add_done_callback(lambda f: self._landed(key, f))
        try:
            return future.result(timeout=self.render_timeout_s)
        except FutureTimeout:
            with self._lock:
                if future.done():  # finished just now: ours after all (its callback won't cache it)
                    return future.result()
                self._abandoned.add(key)
            raise Busy(f"the view is still rendering after {self.render_timeout_s:g} s; "
                       "retry shortly", retry_after_s=max(1, int(self.render_timeout_s / 2))) from None

    def _landed(self, key: str, future: Future) -> None:
        """A render is done. If its request gave up waiting, it goes into the cache here; else
        the request's get_or_create caches it (once: a second write would be wasted I/O)."""
        with self._lock:
            abandoned = key in self._abandoned
            self._abandoned.discard(key)
        if abandoned and not future.cancelled() and future.exception() is None:
            self.cache.put(key, future.result())

    def close(self) -> None:
        self._renders.shutdown(wait=True)


def _is_key(ident: str) -> bool:
    return len(ident) == 24 and all(c in "0123456789abcdef" for c in ident)


def regions() -> list[dict]:
    """The presets as the API lists them."""
    out = []
    for code, r in presets().items():
        out.append({"id": code, "region": code, "name": r.get("name", ""), "location": r.get("location"),
                    "n": r.get("n", 8), "seed": r.get("seed", 0), "scenarios": list(r["scenarios"]),
                    "assumptions": r.get("_assumptions", "")})
    return out
