"""The render and landscape cache: keys, memory / disk / Redis layers, and their layering (one
producer per key at a time: engine.flight; across replicas: a Redis lock).

Values are opaque bytes (JPEG, PNG, grid text, serialised landscapes). Whatever decides the bytes
goes into the key, so an entry never goes stale and needs no invalidation, only eviction.
A cache is never allowed to break a request: store faults are logged, counted and answered as a
miss (reads) or dropped (writes); bytes that fail their checksum are never served.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import secrets
import struct
import tempfile
import threading
import time
import urllib.parse
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Protocol

from .flight import SingleFlight

log = logging.getLogger("engine.cache")

# ---------------------------------------------------------------------------------------------
# keys


def cache_key(*parts: str | bytes | int | float | dict | list | None) -> str:
    """Hash of everything that decides the bytes (the caller passes normalised inputs and versions).

    Each part is typed and length-prefixed, so ("ab", "c") and ("a", "bc") differ, and 1 differs
    from "1"; dicts and lists go in as canonical JSON (sorted keys), so key order doesn't matter.
    """
    h = hashlib.sha256()
    for part in parts:
        tag, raw = _encode_part(part)
        h.update(tag + len(raw).to_bytes(8, "big") + raw)
    return h.hexdigest()[:32]


def _encode_part(part) -> tuple[bytes, bytes]:
    if part is None:
        return b"n", b""
    if isinstance(part, bool):  # before int: bool is an int
        return b"?", b"1" if part else b"0"
    if isinstance(part, int):
        return b"i", str(part).encode()
    if isinstance(part, float):
        return b"f", repr(part).encode()
    if isinstance(part, str):
        return b"s", part.encode()
    if isinstance(part, (bytes, bytearray, memoryview)):
        return b"b", bytes(part)
    if isinstance(part, (dict, list, tuple)):
        text = json.dumps(part, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
        return b"j", text.encode()
    raise TypeError(f"cache_key: unsupported part type {type(part).__name__}")


# ---------------------------------------------------------------------------------------------
# framing: what disk and Redis hold, so a short or corrupted entry is detected, never served

_MAGIC = b"SIC\x01"
_HEADER = struct.Struct(">4sQ16s")  # magic, payload length, blake2b-128 of key and payload


def _digest(key: str, data: bytes | memoryview) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    h.update(key.encode())
    h.update(b"\0")
    h.update(data)
    return h.digest()


def _header(key: str, data: bytes) -> bytes:
    return _HEADER.pack(_MAGIC, len(data), _digest(key, data))


def _valid(key: str, header: bytes, data: bytes | memoryview) -> bool:
    if len(header) != _HEADER.size:
        return False
    magic, length, digest = _HEADER.unpack(header)
    return magic == _MAGIC and length == len(data) and digest == _digest(key, data)


# ---------------------------------------------------------------------------------------------
# stores


class CacheLayer(Protocol):
    """What LayeredCache needs of a layer (MemoryStore, DiskStore, RedisStore)."""

    name: str

    def get(self, key: str) -> bytes | None: ...
    def put(self, key: str, data: bytes) -> None: ...
    def delete(self, key: str) -> None: ...
    def stats(self) -> dict: ...


class MemoryStore:
    """Thread-safe LRU bounded by the payload bytes it holds (entry count says nothing of memory)."""

    name = "memory"

    def __init__(self, max_bytes: int):
        self.max_bytes = int(max_bytes)
        self._items: OrderedDict[str, bytes] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self._hits = self._misses = self._evictions = 0

    def get(self, key: str) -> bytes | None:
        with self._lock:
            data = self._items.get(key)
            if data is None:
                self._misses += 1
                return None
            self._items.move_to_end(key)
            self._hits += 1
            return data

    def put(self, key: str, data: bytes) -> None:
        data = bytes(data)
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self._bytes -= len(old)
            if len(data) > self.max_bytes:
                return  # would evict everything and still not fit
            self._items[key] = data
            self._bytes += len(data)
            while self._bytes > self.max_bytes:
                _, evicted = self._items.popitem(last=False)
                self._bytes -= len(evicted)
                self._evictions += 1

    def delete(self, key: str) -> None:
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self._bytes -= len(old)

    def stats(self) -> dict:
        with self._lock:
            return {"entries": len(self._items), "bytes": self._bytes, "max_bytes": self.max_bytes,
                    "hits": self._hits, "misses": self._misses, "evictions": self._evictions}


_KEY_RE = re.compile(r"[0-9A-Za-z_-]{1,128}")


class DiskStore:
    """Files under `directory`, sharded by key prefix, bounded in bytes on disk (headers included).

    Several processes may share the directory. Writes are atomic (temp file in the same directory,
    fsync, os.replace), so a reader sees a whole entry or none; the framing catches anything else.
    The file's mtime is its last use: set on write and on every hit, so eviction (oldest first)
    is LRU across all processes. Each process keeps only an estimate of the total; the directory
    is rescanned (the truth) when the estimate goes over the bound or this process has written
    a tenth of it since its last scan, and then evicted down to 90 % of the bound. So scans are
    rare, and P processes sharing the directory overshoot it by at most about P tenths.
    """

    name = "disk"
    _SLACK = 0.1
    _TMP_SUFFIX = ".tmp"

    def __init__(self, directory: str | os.PathLike, max_bytes: int):
        self.directory = os.fspath(directory)
        self.max_bytes = int(max_bytes)
        os.makedirs(self.directory, exist_ok=True)  # a bad directory fails loudly, at start
        self._lock = threading.Lock()  # counters and the estimate
        self._evict_lock = threading.Lock()  # one rescan at a time; gets never wait for it
        self._hits = self._misses = self._evictions = self._corrupt = self._errors = 0
        self._quiet_until = 0.0
        self._bytes = self._entries = self._written = 0  # _written: bytes put since the last scan
        self._remove_temp_files()
        self._evict()

    # -- paths and scanning

    def _path(self, key: str) -> str:
        if not _KEY_RE.fullmatch(key):
            raise ValueError(f"DiskStore: key {key!r} is not a file-safe cache key")
        return os.path.join(self.directory, key[:2], key)

    def _shards(self):
        with os.scandir(self.directory) as it:
            for entry in it:
                if entry.is_dir(follow_symlinks=False) and _KEY_RE.fullmatch(entry.name):
                    yield entry.path

    def _remove_temp_files(self) -> None:
        """Temp files of a process killed mid-write. A live writer whose temp file goes only
        drops that one put (its os.replace fails), it never publishes a torn entry."""
        for shard in self._shards():
            with os.scandir(shard) as it:
                for entry in it:
                    if entry.name.startswith(".") and entry.name.endswith(self._TMP_SUFFIX):
                        _unlink_quietly(entry.path)

    def _scan(self) -> list[tuple[int, str, str, int]]:
        """(mtime_ns, key, path, size) of every entry now on disk; vanished files are skipped."""
        found = []
        for shard in self._shards():
            with os.scandir(shard) as it:
                for entry in it:
                    if not _KEY_RE.fullmatch(entry.name):
                        continue
                    try:
                        st = entry.stat(follow_symlinks=False)
                    except FileNotFoundError:
                        continue
                    found.append((st.st_mtime_ns, entry.name, entry.path, st.st_size))
        return found

    def _evict(self) -> None:
        """Rescan; if over the bound, remove the least recently used down to 90 % of it."""
        entries = self._scan()
        total = sum(e[3] for e in entries)
        count = len(entries)
        evicted = 0
        if total > self.max_bytes:
            target = int(self.max_bytes * (1 - self._SLACK))
            for _, _, path, size in sorted(entries):
                if total <= target:
                    break
                evicted += _unlink_quietly(path)
                total -= size  # gone either way: evicted here or by another process
                count -= 1
        with self._lock:
            self._bytes, self._entries, self._written = total, count, 0
            self._evictions += evicted

    # -- the store interface

    def get(self, key: str) -> bytes | None:
        path = self._path(key)
        try:
            with open(path, "rb") as f:
                header = f.read(_HEADER.size)
                data = f.read()
                if not _valid(key, header, data):
                    self._drop_corrupt(path, os.fstat(f.fileno()).st_ino)
                    return None
        except FileNotFoundError:
            with self._lock:
                self._misses += 1
            return None
        except OSError as exc:
            self._fault("read", exc)
            return None
        now = time.time_ns()
        try:
            os.utime(path, ns=(now, now))  # its last use, for LRU across processes
        except OSError:
            pass  # evicted meanwhile: the bytes read are still whole and valid
        with self._lock:
            self._hits += 1
        return data

    def _drop_corrupt(self, path: str, inode: int) -> None:
        log.warning("disk cache: corrupt entry %s removed (bad length or checksum)", path)
        try:
            if os.stat(path).st_ino == inode:  # not a good copy another process just put there
                os.unlink(path)
        except FileNotFoundError:
            pass
        with self._lock:
            self._corrupt += 1
            self._misses += 1

    def put(self, key: str, data: bytes) -> None:
        path = self._path(key)
        header = _header(key, data)
        size = len(header) + len(data)
        if size > self.max_bytes:
            return
        shard = os.path.dirname(path)
        try:
            os.makedirs(shard, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{key}.", suffix=self._TMP_SUFFIX, dir=shard)
            try:
                with os.fdopen(fd, "wb") as f:
                    f.write(header)
                    f.write(data)
                    f.flush()
                    os.fsync(f.fileno())
                now = time.time_ns()
                os.utime(tmp, ns=(now, now))
                old = _size_or_zero(path)
                os.replace(tmp, path)
            except BaseException:
                _unlink_quietly(tmp)
                raise
        except OSError as exc:
            self._fault("write", exc)
            return
        with self._lock:
            self._bytes += size - old
            self._entries += old == 0
            self._written += size
            rescan = self._bytes > self.max_bytes or self._written > self.max_bytes * self._SLACK
        if rescan and self._evict_lock.acquire(blocking=False):
            try:
                self._evict()
            finally:
                self._evict_lock.release()

    def delete(self, key: str) -> None:
        path = self._path(key)
        old = _size_or_zero(path)
        if _unlink_quietly(path):
            with self._lock:
                self._bytes -= old
                self._entries -= 1

    def stats(self) -> dict:
        with self._lock:
            return {"entries": self._entries, "bytes": self._bytes, "max_bytes": self.max_bytes,
                    "hits": self._hits, "misses": self._misses, "evictions": self._evictions,
                    "corrupt": self._corrupt, "errors": self._errors}

    def _fault(self, op: str, exc: OSError) -> None:
        """Count every fault, log at most one a minute (a full disk must not flood the log)."""
        with self._lock:
            self._errors += 1
            self._misses += op == "read"
            now = time.monotonic()
            loud = now >= self._quiet_until
            if loud:
                self._quiet_until = now + 60.0
        if loud:
            log.warning("disk cache: %s failed in %s: %s", op, self.directory, exc)


def _unlink_quietly(path: str) -> bool:
    try:
        os.unlink(path)
        return True
    except FileNotFoundError:
        return False


def _size_or_zero(path: str) -> int:
    try:
        return os.stat(path).st_size
    except FileNotFoundError:
        return 0


_DOWN = object()  # what RedisStore._call answers while Redis is unreachable

_UNLOCK = "if redis.call('get', KEYS[1]) == ARGV[1] then return redis.call('del', KEYS[1]) end return 0"


class RedisStore:
    """A Redis shared by replicas, with the disk framing. Never raises, never stalls a request.

    Short socket timeouts and no client retries; on a fault it logs once, turns unhealthy, and
    for `backoff_s` answers misses and drops puts without touching the network, then tries again,
    so it picks Redis up when it returns. redis-py is imported here, not at module import: it
    costs about 0.4 s of start-up that the embedded default doesn't need.
    """

    name = "redis"

    def __init__(self, url: str, ttl_s: float | None = None, *, prefix: str = "siat:cache:",
                 timeout_s: float = 0.5, backoff_s: float = 2.0, replay: int = 0):
        import redis
        from redis.backoff import NoBackoff
        from redis.retry import Retry

        self._errors_caught = (redis.RedisError, OSError)
        self._client = redis.Redis.from_url(
            url, socket_timeout=timeout_s, socket_connect_timeout=timeout_s,
            retry=Retry(NoBackoff(), 0), retry_on_timeout=False)
        self._unlock = self._client.register_script(_UNLOCK)
        parts = urllib.parse.urlsplit(url)
        self.where = parts._replace(netloc=parts.netloc.rpartition("@")[2]).geturl()  # no password
        self.ttl_ms = None if ttl_s is None else max(1, int(ttl_s * 1000))
        self.prefix = prefix
        self.backoff_s = backoff_s
        self._lock = threading.Lock()
        self._healthy = True
        self._down_until = 0.0
        self._hits = self._misses = self._corrupt = self._errors = 0
        # puts dropped while Redis was down, written when it is back (the last `replay` of them):
        # for what cannot be made again, such as the specs clients POSTed to one replica
        self._replay: OrderedDict[str, bytes] = OrderedDict()
        self._replay_max = replay

    @property
    def healthy(self) -> bool:
        return self._healthy

    def _call(self, fn, *args, **kwargs):
        if time.monotonic() < self._down_until:
            return _DOWN
        try:
            result = fn(*args, **kwargs)
        except self._errors_caught as exc:
            with self._lock:
                self._errors += 1
                self._down_until = time.monotonic() + self.backoff_s
                was_healthy, self._healthy = self._healthy, False
            if was_healthy:
                log.warning("Redis cache at %s failed (%s: %s); serving from local layers, "
                            "retrying every %.1f s", self.where, type(exc).__name__, exc,
                            self.backoff_s)
            return _DOWN
        if not self._healthy:
            with self._lock:
                was_down, self._healthy = not self._healthy, True
                pending, self._replay = self._replay, OrderedDict()
            if was_down:
                log.info("Redis cache at %s is back%s", self.where,
                         f"; writing the {len(pending)} entries put meanwhile" if pending else "")
                for key, blob in pending.items():
                    self._call(self._client.set, key, blob, px=self.ttl_ms)
        return result

    def get(self, key: str) -> bytes | None:
        blob = self._call(self._client.get, self.prefix + key)
        if blob is _DOWN or blob is None:
            with self._lock:
                self._misses += 1
            return None
        view = memoryview(blob)
        if not _valid(key, view[:_HEADER.size], view[_HEADER.size:]):
            log.warning("Redis cache: corrupt entry %s%s removed", self.prefix, key)
            self._call(self._client.delete, self.prefix + key)
            with self._lock:
                self._corrupt += 1
                self._misses += 1
            return None
        with self._lock:
            self._hits += 1
        return bytes(view[_HEADER.size:])

    def put(self, key: str, data: bytes) -> None:
        blob = _header(key, data) + bytes(data)
        written = self._call(self._client.set, self.prefix + key, blob, px=self.ttl_ms)
        if written is _DOWN and self._replay_max:
            with self._lock:
                self._replay[self.prefix + key] = blob
                self._replay.move_to_end(self.prefix + key)
                while len(self._replay) > self._replay_max:
                    self._replay.popitem(last=False)

    def delete(self, key: str) -> None:
        self._call(self._client.delete, self.prefix + key)

    def try_lock(self, key: str, ttl_s: float) -> str | None:
        """A token if this process now holds the render lock of `key`, else None (held by another
        replica, or Redis is down: check `healthy`). The lock expires by itself after ttl_s."""
        token = secrets.token_hex(8)
        ok = self._call(self._client.set, self.prefix + "lock:" + key, token, nx=True,
                        px=max(1, int(ttl_s * 1000)))
        return token if ok is True else None

    def unlock(self, key: str, token: str) -> None:
        """Release only our own lock (compare-and-delete), never one a later holder took."""
        self._call(self._unlock, keys=[self.prefix + "lock:" + key], args=[token])

    def stats(self) -> dict:
        with self._lock:
            return {"healthy": self._healthy, "hits": self._hits, "misses": self._misses,
                    "corrupt": self._corrupt, "errors": self._errors}


# ---------------------------------------------------------------------------------------------
# layering and single flight


class LayeredCache:
    """Layers in lookup order (memory, disk, redis): a lower hit fills the upper layers, a put
    writes through to all. `get_or_create` runs one producer per key at a time in this process,
    and, with a Redis layer, best-effort one across replicas (a lock that expires by itself).
    lock_ttl_s should exceed a render; it is also the longest a replica waits for another's."""

    def __init__(self, layers: Sequence[CacheLayer], *, lock_ttl_s: float = 30.0, poll_s: float = 0.02):
        self.layers = list(layers)
        names = [layer.name for layer in self.layers]
        if len(set(names)) != len(names):
            raise ValueError(f"LayeredCache: layer names must be unique, got {names}")
        self._lock_layer = next((layer for layer in self.layers if hasattr(layer, "try_lock")), None)
        self.lock_ttl_s = lock_ttl_s
        self.poll_s = poll_s
        self._flights = SingleFlight()
        self._counts_lock = threading.Lock()
        self._hits = dict.fromkeys(names, 0)
        self._misses = self._produced = 0

    def _lookup(self, key: str) -> tuple[bytes, str] | None:
        for i, layer in enumerate(self.layers):
            data = layer.get(key)
            if data is not None:
                for upper in self.layers[:i]:
                    upper.put(key, data)
                return data, layer.name
        return None

    def _count(self, found: tuple[bytes, str] | None) -> None:
        with self._counts_lock:
            if found is None:
                self._misses += 1
            else:
                self._hits[found[1]] += 1

    def get(self, key: str) -> tuple[bytes, str] | None:
        """(bytes, name of the layer that had them), or None on a miss."""
        found = self._lookup(key)
        self._count(found)
        return found

    def get_local(self, key: str) -> bytes | None:
        """The bytes if the memory layer holds them, else None: no I/O, never blocks on a
        store, so an event loop may call it. Counts a hit; a None counts nothing (the caller
        goes on to get_or_create, which counts)."""
        first = self.layers[0] if self.layers else None
        if first is None or first.name != "memory":
            return None
        data = first.get(key)
        if data is not None:
            self._count((data, first.name))
        return data

    def put(self, key: str, data: bytes) -> None:
        data = bytes(data)
        for layer in self.layers:
            layer.put(key, data)

    def delete(self, key: str) -> None:
        for layer in self.layers:
            layer.delete(key)

    def get_or_create(self, key: str, producer: Callable[[], bytes]) -> tuple[bytes, bool]:
        """(bytes, hit). Concurrent callers of one key share one producer run and its outcome
        (its bytes and hit flag, or its exception; a failure caches nothing). hit is True only
        when the bytes came from a layer."""
        found = self._lookup(key)
        if found is not None:
            self._count(found)
            return found[0], True
        return self._flights.run(key, lambda: self._lookup_or_create(key, producer))[0]

    def _lookup_or_create(self, key: str, producer: Callable[[], bytes]) -> tuple[bytes, bool]:
        found = self._lookup(key)  # a flight that ended just before ours may have filled it
        if found is not None:
            self._count(found)
            return found[0], True
        return self._create(key, producer)

    def _create(self, key: str, producer: Callable[[], bytes]) -> tuple[bytes, bool]:
        lock, token = self._lock_layer, None
        if lock is not None:
            data, token = self._claim(key)
            if data is not None:  # another replica rendered it
                for upper in self.layers[:self.layers.index(lock)]:
                    upper.put(key, data)
                self._count((data, lock.name))
                return data, True
        self._count(None)
        try:
            data = producer()
            if not isinstance(data, (bytes, bytearray, memoryview)):
                raise TypeError(f"cache producer returned {type(data).__name__}, not bytes")
            data = bytes(data)
            with self._counts_lock:
                self._produced += 1
            self.put(key, data)
            return data, False
        finally:
            if token is not None:
                lock.unlock(key, token)

    def _claim(self, key: str) -> tuple[bytes | None, str | None]:
        """Take the cross-replica render lock of `key`, or wait for the replica that holds it.
        (bytes that replica cached, None), or (None, our token or None): render here."""
        lock = self._lock_layer
        deadline = time.monotonic() + self.lock_ttl_s
        while True:
            token = lock.try_lock(key, self.lock_ttl_s)
            data = lock.get(key)  # cached by another replica, before we locked or while we waited
            if data is not None:
                if token is not None:
                    lock.unlock(key, token)
                return data, None
            if token is not None or not lock.healthy or time.monotonic() >= deadline:
                return None, token  # ours, or no working lock, or waited long enough
            time.sleep(self.poll_s)

    def stats(self) -> dict:
        """Request-level counters and each layer's own. Every call counts once: in hits (by the
        layer that had the bytes), in misses, or in coalesced (it waited for another caller's
        producer). produced counts producer runs that returned; errors sums the layers' faults."""
        layers = {layer.name: layer.stats() for layer in self.layers}
        with self._counts_lock:
            return {"hits": dict(self._hits), "misses": self._misses, "produced": self._produced,
                    "coalesced": self._flights.joined,
                    "errors": sum(s.get("errors", 0) for s in layers.values()), "layers": layers}


def build_cache(memory_bytes: int, disk_dir: str | None, disk_bytes: int, redis_url: str | None,
                *, redis_ttl_s: float | None = None, lock_ttl_s: float = 30.0,
                redis_replay: int = 0) -> LayeredCache:
    """The cache the settings describe. The embedded default (memory + disk) needs no server;
    a layer with a zero size or no location is left out. redis_replay: see RedisStore."""
    layers: list[CacheLayer] = []
    if memory_bytes > 0:
        layers.append(MemoryStore(memory_bytes))
    if disk_dir and disk_bytes > 0:
        layers.append(DiskStore(disk_dir, disk_bytes))
    if redis_url:
        layers.append(RedisStore(redis_url, ttl_s=redis_ttl_s, replay=redis_replay))
    return LayeredCache(layers, lock_ttl_s=lock_ttl_s)
