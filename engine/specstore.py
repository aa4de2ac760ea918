"""Durable storage of the specs users POST, apart from the caches: an id handed out must resolve
for good, while the caches (memory, disk, Redis with LRU eviction) may drop anything at any time.

One interface, two backends, chosen by URL (`open_spec_store`):

- ``sqlite:///relative/path.sqlite3``, ``sqlite:////absolute/path.sqlite3`` or a plain path: an
  embedded SQLite file (the default on one machine; every process on that disk shares it). WAL
  journal, ``synchronous=FULL``: a put that returned is on disk, whatever kills the process or
  the machine afterwards; readers never wait for writers; writers wait for each other (busy
  timeout), never fail for it.
- ``postgresql://user:password@host:5432/db`` (or ``postgres://``): PostgreSQL through psycopg
  3, for several machines (compose, Kubernetes). A put returns once the server has committed it.
  A dropped connection (server restarted) is reopened by the next call.

Specs are content-addressed (the id is the hash of the spec), so a put is "insert if absent":
putting an id again with the same bytes is a no-op, with other bytes it is refused
(`SpecConflict`) and the stored bytes stay. Nothing is ever updated or deleted here.
"""
from __future__ import annotations

import logging
import re
import sqlite3
import threading
from pathlib import Path
from typing import Protocol
from urllib.parse import urlsplit

from .errors import EngineError

#: ids as the store hands them out (hex hashes), region codes, and room to spare
ID_RULE = re.compile(r"[A-Za-z0-9_-]{1,128}")
#: far above any spec the service admits (its request bodies are <= a few MiB)
MAX_SPEC_BYTES = 16 << 20
TABLE = "siat_specs"

log = logging.getLogger("engine.specstore")


class SpecStoreError(EngineError):
    """Base of this module's errors."""


class SpecStoreUnavailable(SpecStoreError):
    """The database cannot be reached or used now (a 503 to a client: try again later)."""

    retry_after_s = 5


class SpecConflict(SpecStoreError, ValueError):
    """An id already stored with other bytes: refused, the stored bytes kept."""


class SpecStore(Protocol):
    def put(self, ident: str, spec: bytes) -> None:
        """Store `spec` under `ident` durably before returning (insert if absent)."""

    def get(self, ident: str) -> bytes | None:
        """The bytes stored under `ident`, or None."""

    def names(self, prefix: str, limit: int) -> list[str]:
        """Up to ``limit`` ids starting with ``prefix``, newest first (what every replica lists)."""
        ...

    def close(self) -> None: ...


def _check(ident: str, spec: bytes | None = None) -> None:
    if not isinstance(ident, str) or not ID_RULE.fullmatch(ident):
        raise ValueError(f"id: must be 1 to 128 letters, digits, '_' or '-' (got {ident!r:.60})")
    if spec is not None:
        if not isinstance(spec, bytes | bytearray | memoryview):
            raise ValueError(f"spec: must be bytes (got {type(spec).__name__})")
        if not 0 < len(spec) <= MAX_SPEC_BYTES:
            raise ValueError(f"spec: must be 1 to {MAX_SPEC_BYTES} bytes (got {len(spec)})")


def _conflict(ident: str, stored: bytes, spec: bytes) -> None:
    if stored != spec:
        raise SpecConflict(f"id {ident!r}: already stored with other bytes ({len(stored)} bytes, "
                           f"not these {len(spec)}); the stored spec is kept")


class SQLiteSpecStore:
    """Specs in one SQLite file; one connection per store, shared by its threads under a lock."""

    def __init__(self, path: str | Path, *, busy_timeout_s: float = 30.0):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, timeout=busy_timeout_s, isolation_level=None,
                                       check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute(f"CREATE TABLE IF NOT EXISTS {TABLE} (id TEXT PRIMARY KEY, spec BLOB NOT NULL, "
                             "created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')))")
        except (OSError, sqlite3.Error) as e:
            raise SpecStoreUnavailable(f"spec store {self.path}: {e}") from None
        self._lock = threading.Lock()

    def put(self, ident: str, spec: bytes) -> None:
        _check(ident, spec)
        spec = bytes(spec)
        with self._lock:
            try:
                self._db.execute("BEGIN IMMEDIATE")  # the write lock first: no race between check and insert
                try:
                    row = self._db.execute(f"SELECT spec FROM {TABLE} WHERE id = ?", (ident,)).fetchone()
                    if row is None:
                        self._db.execute(f"INSERT INTO {TABLE} (id, spec) VALUES (?, ?)", (ident, spec))
                    self._db.execute("COMMIT")
                except BaseException:
                    self._db.execute("ROLLBACK")
                    raise
            except sqlite3.Error as e:
                raise SpecStoreUnavailable(f"spec store {self.path}: {e}") from None
        if row is not None:
            _conflict(ident, row[0], spec)

    def get(self, ident: str) -> bytes | None:
        _check(ident)
        with self._lock:
            try:
                row = self._db.execute(f"SELECT spec FROM {TABLE} WHERE id = ?", (ident,)).fetchone()
            except sqlite3.Error as e:
                raise SpecStoreUnavailable(f"spec store {self.path}: {e}") from None
        return None if row is None else bytes(row[0])

    def names(self, prefix: str, limit: int) -> list[str]:
        with self._lock:
            try:
                rows = self._db.execute(f"SELECT id FROM {TABLE} WHERE id LIKE ? ESCAPE '\\' "
                                        "ORDER BY created_at DESC, id LIMIT ?",
                                        (_like(prefix), limit)).fetchall()
            except sqlite3.Error as e:
                raise SpecStoreUnavailable(f"spec store {self.path}: {e}") from None
        return [r[0] for r in rows]

    def close(self) -> None:
        with self._lock:
            self._db.close()


class PostgresSpecStore:
    """Specs in a PostgreSQL table; one connection per store, shared by its threads under a lock,
    reopened once when it was lost (a restarted server), then the call fails as unavailable.
    A server that is not up yet does not stop the store from being made: its first call that
    reaches the server creates the table (a service starts, and is not ready until then)."""

    def __init__(self, url: str, *, connect_timeout_s: float = 5.0):
        import psycopg  # imported only where PostgreSQL is configured
        self._psycopg = psycopg
        self.url = url
        self.shown = _without_password(url)
        self._timeout = connect_timeout_s
        self._lock = threading.Lock()
        self._conn = None
        self._created = False
        with self._lock:
            try:
                self._call(lambda conn: None)
            except SpecStoreUnavailable as e:
                log.warning("%s; the service is not ready until it answers", e)

    def _connect(self):
        try:
            conn = self._psycopg.connect(self.url, autocommit=True, application_name="siat-landscapes",
                                         connect_timeout=max(1, round(self._timeout)))
        except self._psycopg.Error as e:
            raise SpecStoreUnavailable(f"spec store {self.shown}: {str(e).strip()}") from None
        if not self._created:
            try:
                self._create(conn)
            except self._psycopg.Error as e:
                conn.close()
                raise SpecStoreUnavailable(f"spec store {self.shown}: {str(e).strip()}") from None
            self._created = True
        return conn

    def _call(self, fn, *args):
        """fn(connection, *args) on the open connection; on a lost one, once more on a new one."""
        for attempt in (1, 2):
            if self._conn is None or self._conn.closed:
                self._conn = self._connect()
            try:
                return fn(self._conn, *args)
            except self._psycopg.OperationalError as e:
                self._conn.close()
                self._conn = None
                if attempt == 2:
                    raise SpecStoreUnavailable(f"spec store {self.shown}: {str(e).strip()}") from None

    @staticmethod
    def _create(conn) -> None:
        with conn.transaction():  # one creator at a time: CREATE TABLE IF NOT EXISTS races otherwise
            conn.execute("SELECT pg_advisory_xact_lock(hashtext(%s))", (TABLE,))
            conn.execute(f"CREATE TABLE IF NOT EXISTS {TABLE} (id text PRIMARY KEY, spec bytea NOT NULL, "
                         "created_at timestamptz NOT NULL DEFAULT now())")

    @staticmethod
    def _put(conn, ident: str, spec: bytes) -> bytes | None:
        """None if inserted now; else the bytes stored before."""
        row = conn.execute(f"INSERT INTO {TABLE} (id, spec) VALUES (%s, %s) ON CONFLICT (id) DO NOTHING "
                           "RETURNING id", (ident, spec)).fetchone()
        if row is not None:
            return None
        return bytes(conn.execute(f"SELECT spec FROM {TABLE} WHERE id = %s", (ident,)).fetchone()[0])

    @staticmethod
    def _get(conn, ident: str) -> bytes | None:
        row = conn.execute(f"SELECT spec FROM {TABLE} WHERE id = %s", (ident,)).fetchone()
        return None if row is None else bytes(row[0])

    @staticmethod
    def _names(conn, prefix: str, limit: int) -> list[str]:
        rows = conn.execute(f"SELECT id FROM {TABLE} WHERE id LIKE %s ESCAPE '\\' "
                            "ORDER BY created_at DESC, id LIMIT %s", (_like(prefix), limit)).fetchall()
        return [r[0] for r in rows]

    def put(self, ident: str, spec: bytes) -> None:
        _check(ident, spec)
        spec = bytes(spec)
        with self._lock:
            stored = self._call(self._put, ident, spec)
        if stored is not None:
            _conflict(ident, stored, spec)

    def get(self, ident: str) -> bytes | None:
        _check(ident)
        with self._lock:
            return self._call(self._get, ident)

    def names(self, prefix: str, limit: int) -> list[str]:
        with self._lock:
            return self._call(self._names, prefix, limit)

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None


def _like(prefix: str) -> str:
    """A LIKE pattern matching ids that start with ``prefix`` literally (ESCAPE '\\')."""
    return prefix.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_") + "%"


def _without_password(url: str) -> str:
    parts = urlsplit(url)
    if parts.password is None:
        return url
    return parts._replace(netloc=parts.netloc.replace(f":{parts.password}@", ":***@")).geturl()


def parse_url(url: str) -> tuple[str, str]:
    """("sqlite", path) or ("postgresql", url) of a store URL: sqlite:///relative,
    sqlite:////absolute, a plain path (SQLite), or postgresql://... Anything else is a
    ValueError naming the URL (without its password) and the rule."""
    scheme = urlsplit(url).scheme if "://" in url else ""
    if scheme in ("postgresql", "postgres"):
        return "postgresql", url
    if scheme == "sqlite":
        path = url[len("sqlite:///"):] if url.startswith("sqlite:///") else ""
        if not path:
            raise ValueError(f"spec store URL {url!r}: sqlite:///relative/path or sqlite:////absolute/path")
        return "sqlite", path
    if scheme or not url:
        raise ValueError(f"spec store URL {_without_password(url)!r}: must be sqlite:///<path>, "
                         "postgresql://... or a file path")
    return "sqlite", url


def open_spec_store(url: str) -> SpecStore:
    """The store a URL names (see parse_url)."""
    kind, where = parse_url(url)
    return PostgresSpecStore(where) if kind == "postgresql" else SQLiteSpecStore(where)
