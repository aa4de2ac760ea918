"""The landscapes a service knows, and everything made from them, behind the caches.

Ids: a posted spec's id is the hash of its normalised JSON and the generator version
(engine.spec.spec_key), so the same spec always gets the same id; a preset's region code is an
id too. What users POST (specs, indicator tables) is kept in the durable spec store
(engine.specstore) before its id is handed out, so an id resolves for good, on any replica,
whatever the caches drop: generation is deterministic, so the spec is all a replica needs.
Generated landscapes are kept in a small in-process LRU bounded by their bytes; views and grids
in the render cache, keyed by everything that decides their bytes.
"""
from __future__ import annotations

import json
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout

from . import __version__
from .cache import LayeredCache, cache_key
from .errors import Busy, EngineError, NotFoundError, SpecError
from .export import header, layer, layer_names, report_json
from .flight import SingleFlight
from .grids import GRIDS_VERSION, PRJ_WKT, to_ascii
from .landscape import Landscape, generate
from .spec import LandscapeSpec, parse_spec, preset_spec, presets, spec_key
from .specstore import SpecStore, SpecStoreUnavailable

log = logging.getLogger("engine.store")

#: Formats of a grid layer and their media types.
GRID_FORMATS = {"asc": "text/plain; charset=us-ascii", "prj": "text/plain; charset=us-ascii",
                "tif": "image/tiff"}
VIEW_FORMATS = {"jpeg": "image/jpeg", "png": "image/png"}
#: Generations queued or running at once; beyond it a request for a new landscape is Busy (503)
#: at once rather than queued behind work that may outlast every request waiting for it.
#: How many POSTed landscapes the capabilities list (newest first), so that a GetCapabilities
#: stays small however many specs a service has kept; each is still served by its id.
KNOWN_LIMIT = 256
MAX_PENDING_GENERATIONS = 8


class LandscapeStore:
    """create / spec / landscape / report / grid / view: the whole service, without HTTP."""

    def __init__(self, cache: LayeredCache, specs: SpecStore | None, *, legacy: LayeredCache | None = None,
                 max_n: int = 10, landscapes_bytes: int = 256 << 20, render_timeout_s: float = 30.0,
                 on_generate: Callable[[float], None] | None = None,
                 on_render: Callable[[float], None] | None = None):
        """specs: the durable store (None: presets only, as `siat warm` needs); legacy: the caches
        that held specs before it (read on a miss, for one release)."""
        self.cache, self.specs, self.legacy = cache, specs, legacy
        self.max_n, self.render_timeout_s = max_n, render_timeout_s
        self.on_generate = on_generate or (lambda s: None)
        self.on_render = on_render or (lambda s: None)
        self._memo: OrderedDict[str, Landscape] = OrderedDict()
        self._memo_bytes, self._memo_max = 0, landscapes_bytes
        self._ids: dict[str, tuple[LandscapeSpec, str]] = {}
        self._lock = threading.Lock()
        self._generating = SingleFlight()  # landscapes, by spec key (outliving a request that gave up)
        self._generations = ThreadPoolExecutor(max_workers=2, thread_name_prefix="generate")
        self._rendering = SingleFlight()  # renders under way, by view key (outliving a request that gave up)
        self._abandoned: set[str] = set()  # renders whose request gave up (Busy): they cache themselves
        self._renders = ThreadPoolExecutor(max_workers=2, thread_name_prefix="view")

    # --- what users POST, kept for good ------------------------------------------------------

    def keep(self, name: str, data: bytes) -> None:
        """Store a user's document (``spec-<id>``, ``indicators-<id>``) durably; returns once it
        is stored (SpecStoreUnavailable if it cannot be: no id is handed out then)."""
        if self.specs is None:
            raise EngineError("this process has no spec store (SIAT_SPEC_DB_URL)")
        self.specs.put(name, data)

    def kept(self, name: str) -> bytes | None:
        """A document by name from the spec store; else from the caches that held specs before
        it (for one release), copied into the store when found there."""
        data = self.specs.get(name) if self.specs is not None else None
        if data is None and self.legacy is not None and self.specs is not None:
            found = self.legacy.get(name)
            if found is not None:
                data = _migrated(name, found[0])
                self.specs.put(name, data)
                log.info("spec store: %s copied in from the old cache", name)
        return data

    # --- specs and ids ----------------------------------------------------------------------

    def create(self, data) -> str:
        """Validate a spec and store it durably; its id (an id handed out is stored)."""
        limit = f"must be <= {self.max_n} through this service"
        try:
            spec = data if isinstance(data, LandscapeSpec) else parse_spec(data)
        except SpecError as e:  # an n over the spec's own bound: this service's limit is the rule to tell
            n = data.get("n") if isinstance(data, dict) else None
            if not (isinstance(n, int) and n > self.max_n):
                raise
            raise SpecError([(f, f"{limit} (got {n})" if f == "n" else r) for f, r in e.problems]) from None
        if spec.n > self.max_n:
            raise SpecError(("n", f"{limit} (got {spec.n})"))
        from .spec import Plan
        Plan(spec)  # shares and the rest must resolve, or it is refused now, not on first use
        key = spec_key(spec)
        if key not in self._ids:  # known here: stored already (put here, or read from the store)
            self.keep(f"spec-{key}", spec_record(spec))
            self._remember(key, (spec, key))
        return key

    def known(self) -> list[tuple[str, LandscapeSpec]]:
        """(id, spec) of the presets, of the newest landscapes POSTed to any replica (up to
        KNOWN_LIMIT, from the durable spec store) and of every one this process has been given
        or asked for, presets first. Without the spec store (down, or none), this process's."""
        out = {code: self.spec(code) for code in presets()}
        stored: list[str] = []
        if self.specs is not None:
            try:
                stored = [name.removeprefix("spec-") for name in self.specs.names("spec-", KNOWN_LIMIT)]
            except SpecStoreUnavailable as e:
                log.warning("listing landscapes: %s; only this process's are listed", e)
        for ident in stored:
            if ident not in out and _is_key(ident):
                try:
                    out[ident] = self.spec(ident)
                except EngineError:
                    continue  # unreadable now (or of an older generator): not listed, not an error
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
            found = self.kept(f"spec-{ident}") if _is_key(ident) else None
            if found is None:
                shown = ident if len(ident) <= 64 else ident[:64] + "..."
                raise NotFoundError(f"landscape {shown!r}: no such landscape (POST a spec to "
                                    f"/api/v1/landscapes, or use a region code: {', '.join(presets())})",
                                    "landscape")
            spec, generator = read_record(found)
            if generator == __version__ and spec_key(spec) != ident:
                raise EngineError(f"spec store: the spec stored as {ident} has another id; not served")
        return self._remember(ident, (spec, spec_key(spec)))

    def _remember(self, ident: str, known: tuple[LandscapeSpec, str]) -> tuple[LandscapeSpec, str]:
        self._ids[ident] = known
        while len(self._ids) > 4096:  # ids are tiny; the bound only stops a flood of posts
            self._ids.pop(next(iter(self._ids)))
        return known

    def landscape(self, ident: str, wait_s: float | None = None) -> Landscape:
        """The generated landscape, from the memo or made once however many ask at a time (on
        the store's generation workers). Waited for at most wait_s: then Busy, and the
        generation goes on into the memo, so the retry the 503 asks for finds it."""
        spec, key = self._known(ident)
        with self._lock:
            if key in self._memo:
                self._memo.move_to_end(key)
                return self._memo[key]
            if len(self._generating) >= MAX_PENDING_GENERATIONS and key not in self._generating:
                raise Busy(f"the service is generating {MAX_PENDING_GENERATIONS} landscapes; retry shortly",
                           retry_after_s=5)
        future, _ = self._generating.join(key, lambda: self._generations.submit(self._generate, key, spec))
        try:
            return future.result(timeout=wait_s)
        except FutureTimeout:
            raise Busy(f"the landscape is still generating after {wait_s:g} s; retry shortly",
                       retry_after_s=max(1, int(wait_s / 2))) from None

    def _generate(self, key: str, spec: LandscapeSpec) -> Landscape:
        t = time.perf_counter()
        ls = generate(spec)
        self.on_generate(time.perf_counter() - t)
        with self._lock:
            self._memo[key] = ls
            self._memo_bytes += ls.nbytes
            while self._memo_bytes > self._memo_max:  # one larger than the bound is not kept
                self._memo_bytes -= self._memo.popitem(last=False)[1].nbytes
        return ls

    def memo_stats(self) -> dict:
        with self._lock:
            return {"landscapes": len(self._memo), "bytes": self._memo_bytes, "max_bytes": self._memo_max}

    def scenarios(self, ident: str) -> list[str]:
        return list(self.spec(ident).scenarios)

    # --- products ---------------------------------------------------------------------------

    def report(self, ident: str) -> bytes:
        """report.json, cached like grids and views (a replica that has it need not generate)."""
        key = cache_key("report", self._known(ident)[1], __version__)
        data, _ = self.cache.get_or_create(
            key, lambda: report_json(self.landscape(ident, self.render_timeout_s)).encode())
        return data

    def grid_key(self, ident: str, name: str, fmt: str) -> str:
        if fmt not in GRID_FORMATS:
            raise NotFoundError(f"grid format {fmt!r}: formats are {', '.join(GRID_FORMATS)}", "format")
        return cache_key("grid", self._known(ident)[1], name, fmt, __version__, GRIDS_VERSION)

    def grid(self, ident: str, name: str, fmt: str) -> tuple[bytes, str, bool]:
        """(bytes, key, hit) of a grid layer as ESRI ASCII, its .prj, or GeoTIFF."""
        key = self.grid_key(ident, name, fmt)

        def make() -> bytes:
            ls = self.landscape(ident, self.render_timeout_s)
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
        self._generations.shutdown(wait=True, cancel_futures=True)
        if self.specs is not None:
            self.specs.close()


def _is_key(ident: str) -> bool:
    return len(ident) == 24 and all(c in "0123456789abcdef" for c in ident)


def spec_record(spec: LandscapeSpec, generator: str | None = __version__) -> bytes:
    """What the spec store keeps of a spec: its canonical JSON (as spec_key hashes it) and the
    generator version its id was made with. The same id always gives the same bytes."""
    doc = {"generator": generator, "spec": spec.model_dump(mode="json")}
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()


def read_record(data: bytes) -> tuple[LandscapeSpec, str | None]:
    """(spec, generator version or None) of a stored spec; a bare spec (the old caches') too."""
    doc = json.loads(data)
    if isinstance(doc, dict) and set(doc) == {"generator", "spec"}:
        return parse_spec(doc["spec"]), doc["generator"]
    return parse_spec(doc), None


def _migrated(name: str, data: bytes) -> bytes:
    """An old cache's entry as the spec store keeps it: a bare spec becomes a record, with the
    current generator version if its id is the current hash of it (else unknown)."""
    if not name.startswith("spec-"):
        return data  # indicator tables: the same canonical bytes
    spec, generator = read_record(data)
    if generator is None and spec_key(spec) == name.removeprefix("spec-"):
        generator = __version__
    return spec_record(spec, generator)


def regions() -> list[dict]:
    """The presets as the API lists them."""
    out = []
    for code, r in presets().items():
        out.append({"id": code, "region": code, "name": r.get("name", ""), "location": r.get("location"),
                    "n": r.get("n", 8), "seed": r.get("seed", 0), "scenarios": list(r["scenarios"]),
                    "assumptions": r.get("_assumptions", "")})
    return out
