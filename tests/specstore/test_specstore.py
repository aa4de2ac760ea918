"""engine.specstore: the same bytes back by id, refusal of a changed spec, concurrent writer
processes, and no acknowledged put lost when its writer (or the PostgreSQL server) is SIGKILLed."""
import signal
import sqlite3
import subprocess
import sys
import threading
import time

import pytest
from specstore_testing import spec_bytes, writer

from engine.specstore import (
    PostgresSpecStore,
    SpecConflict,
    SpecStoreUnavailable,
    SQLiteSpecStore,
    open_spec_store,
)


def test_put_get_same_bytes_back(store_url):
    store = open_spec_store(store_url)
    specs = {"a1": b'{"region": "X"}', "b2": bytes(range(256)) * 40, "c3": "Tübingen".encode(),
             "d4": b"\x00", "e" * 128: b"x" * (1 << 20)}
    for ident, data in specs.items():
        store.put(ident, data)
    assert store.get("nope") is None
    for ident, data in specs.items():
        got = store.get(ident)
        assert got == data and type(got) is bytes
    store.put("a1", b'{"region": "X"}')  # the same again: a no-op
    store.close()
    again = open_spec_store(store_url)  # another store on the same database: all of it there
    assert {i: again.get(i) for i in specs} == specs
    again.close()


def test_a_changed_spec_under_a_stored_id_is_refused_and_the_stored_one_kept(store_url):
    store = open_spec_store(store_url)
    store.put("k", b"first")
    with pytest.raises(SpecConflict, match="'k': already stored with other bytes"):
        store.put("k", b"second")
    assert store.get("k") == b"first"
    store.close()


def test_names_by_prefix_newest_first(store_url):
    """What the capabilities list: ids by prefix, newest first, bounded; LIKE's wildcards in a
    prefix match only themselves."""
    store = open_spec_store(store_url)
    for ident in ("spec-a", "spec-b", "indicators-a", "spec_x", "spec-c"):
        store.put(ident, b"x")
        time.sleep(0.01)  # distinct creation times
    assert store.names("spec-", 10) == ["spec-c", "spec-b", "spec-a"]
    assert store.names("spec-", 2) == ["spec-c", "spec-b"]
    assert store.names("spec_", 10) == ["spec_x"]
    assert store.names("%", 10) == [] and store.names("nothing-", 10) == []
    store.close()


@pytest.mark.parametrize("ident, spec, words", [
    ("", b"x", "id: must be 1 to 128"), ("a/b", b"x", "id: must be"), ("x" * 129, b"x", "id: must be"),
    (7, b"x", "id: must be"), ("ok", b"", "spec: must be 1 to"), ("ok", "text", "spec: must be bytes"),
])
def test_bad_input_names_the_field(tmp_path, ident, spec, words):
    store = SQLiteSpecStore(tmp_path / "s.sqlite3")
    with pytest.raises(ValueError, match=words):
        store.put(ident, spec)
    assert store.get("ok") is None


@pytest.mark.parametrize("url, words", [
    ("redis://x/0", "must be sqlite:///<path>, postgresql://"), ("sqlite://", "sqlite:///relative/path"),
    ("mysql://u:secret@h/db", "'mysql://u:\\*\\*\\*@h/db'"),
])
def test_bad_urls_are_clear(url, words):
    with pytest.raises(ValueError, match=words):
        open_spec_store(url)


def test_urls_pick_the_backend(tmp_path):
    for url in (f"sqlite:///{tmp_path}/a.sqlite3", str(tmp_path / "b.sqlite3")):
        store = open_spec_store(url)
        assert isinstance(store, SQLiteSpecStore)
        store.close()
    assert (tmp_path / "a.sqlite3").exists() and (tmp_path / "b.sqlite3").exists()


def test_unusable_places_are_unavailable_not_tracebacks(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(SpecStoreUnavailable, match="spec store .*file/specs.sqlite3"):
        SQLiteSpecStore(tmp_path / "file" / "specs.sqlite3")  # its folder is a file
    nobody = PostgresSpecStore("postgresql://siat:pw@127.0.0.1:9/x", connect_timeout_s=1)  # nobody on port 9
    for call in (lambda: nobody.get("a"), lambda: nobody.put("a", b"x")):
        with pytest.raises(SpecStoreUnavailable, match=r"spec store postgresql://siat:\*\*\*@127.0.0.1:9/x"):
            call()


def test_a_postgres_store_made_before_its_server_is_up_works_once_it_is():
    """A service may start before its database (Kubernetes has no start order): the store is
    made, its calls are unavailable, then the first call that reaches the server creates the
    table and works."""
    from specstore_testing import Postgres
    server = Postgres()  # initdb'd, not started
    try:
        store = PostgresSpecStore(server.url(), connect_timeout_s=1)
        with pytest.raises(SpecStoreUnavailable):
            store.get("a")
        server.start()
        store.put("a", b"x")
        assert store.get("a") == b"x"
        store.close()
    finally:
        server.stop()


def test_concurrent_writer_processes(store_url, tmp_path):
    """Four processes start putting at the same instant, 150 specs each, half of the ids shared
    with another writer; then every id holds its bytes, none missing, none torn."""
    go = tmp_path / "go"
    prefixes = ["p0", "p1", "p0", "p1"]  # two writers per id range: the same puts race
    procs = [writer(store_url, p, 150, go=go) for p in prefixes]
    for p in procs:
        assert p.stdout.readline().strip() == "ready", p.stderr.read()
    go.touch()
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        assert len(out.split()) == 150
    store = open_spec_store(store_url)
    for prefix in set(prefixes):
        for i in range(150):
            ident = f"{prefix}-{i}"
            assert store.get(ident) == spec_bytes(ident), ident
    store.close()


def test_concurrent_threads_share_one_store(store_url):
    store = open_spec_store(store_url)
    errors = []

    def put_many(k):
        try:
            for i in range(60):
                ident = f"t{i % 30}-{k % 2}"
                store.put(ident, spec_bytes(ident))
                assert store.get(ident) == spec_bytes(ident)
        except Exception as e:
            errors.append(e)

    threads = [threading.Thread(target=put_many, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    store.close()


@pytest.mark.parametrize("after", [1, 40, 200])
def test_no_acknowledged_put_lost_when_the_writer_is_sigkilled(store_url, after):
    """SIGKILL the writer at some moment while it puts (after `after` acknowledged puts): every
    id it had printed (its put had returned) is there with its bytes; the store is whole."""
    proc = writer(store_url, f"k{after}", 100000)
    assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
    acked = [proc.stdout.readline().strip() for _ in range(after)]
    time.sleep(0.01 * (after % 7))  # and somewhere in the middle of a later put
    proc.send_signal(signal.SIGKILL)
    rest = proc.communicate(timeout=30)[0].split()
    assert proc.returncode == -signal.SIGKILL
    acked += rest
    assert len(acked) >= after
    store = open_spec_store(store_url)
    for ident in acked:
        assert store.get(ident) == spec_bytes(ident), ident
    store.put("after-kill", b"writable")  # not locked by the dead writer
    assert store.get("after-kill") == b"writable"
    store.close()
    if store_url.startswith("sqlite"):
        with sqlite3.connect(store_url.removeprefix("sqlite:///")) as db:
            assert db.execute("PRAGMA integrity_check").fetchone() == ("ok",)


def test_postgres_server_sigkilled_mid_writes_loses_nothing_and_the_store_reconnects(tmp_path):
    """The whole server SIGKILLed while a writer puts: every acknowledged put survives the
    restart (WAL recovery), and a store opened before the crash works again by itself."""
    from specstore_testing import Postgres
    server = Postgres().start()
    try:
        url = server.create_db("crash")
        survivor = open_spec_store(url)
        survivor.put("before", b"1")
        proc = writer(url, "w", 100000)
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        acked = [proc.stdout.readline().strip() for _ in range(50)]
        server.kill()
        out, err = proc.communicate(timeout=60)
        acked += [line for line in out.split() if line]
        assert proc.returncode != 0 and "SpecStoreUnavailable" in err  # told, not hung
        with pytest.raises(SpecStoreUnavailable):
            survivor.get("before")  # the server is down: unavailable, not a psycopg traceback
        server.start()
        for ident in acked:
            assert survivor.get(ident) == spec_bytes(ident), ident
        assert survivor.get("before") == b"1"
        survivor.close()
    finally:
        server.stop()


def test_sqlite_readers_are_not_blocked_by_a_writer_holding_its_lock(tmp_path):
    path = tmp_path / "s.sqlite3"
    store = SQLiteSpecStore(path)
    store.put("r", b"readable")
    holder = subprocess.Popen([sys.executable, "-c", f"""
import sqlite3, time
db = sqlite3.connect({str(path)!r}, isolation_level=None)
db.execute("BEGIN IMMEDIATE"); db.execute("INSERT INTO siat_specs (id, spec) VALUES ('held', x'00')")
print("holding", flush=True); time.sleep(3)
db.execute("COMMIT")
"""], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "holding"
        t = time.monotonic()
        assert store.get("r") == b"readable"  # WAL: a reader goes on while a writer holds the lock
        assert time.monotonic() - t < 1
        store.put("w", b"waits")  # a writer waits for the lock (busy timeout), then goes on
        assert store.get("held") == b"\x00" and store.get("w") == b"waits"
    finally:
        holder.wait(10)
    store.close()
