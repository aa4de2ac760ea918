"""LandscapeStore and what users POST: a spec is in the durable store before its id is handed
out, resolves from there in any other store (process) on it, with the generator version beside
it; an unreachable store hands out no id; ids of the old caches are copied in on first use. And
the bounds on its work: the landscape memo by bytes, generations waited for at most wait_s and
a bounded queue of them."""
import json

import pytest

from engine import __version__
from engine.cache import DiskStore, LayeredCache, MemoryStore
from engine.errors import Busy, NotFoundError, SpecError
from engine.indicators import parse
from engine.spec import preset_spec, spec_key
from engine.specstore import PostgresSpecStore, SpecStoreUnavailable, SQLiteSpecStore
from engine.store import MAX_PENDING_GENERATIONS, LandscapeStore, read_record


def spec(seed: int, n: int = 5, scenarios: int = 2) -> dict:
    base = preset_spec("MT00").model_dump(mode="json")
    shares = list(base["scenarios"].values())
    return {**base, "n": n, "seed": seed,
            "scenarios": {"baseline": shares[0], **{f"P{i}": shares[1] for i in range(scenarios - 1)}}}


def store_on(path, **kw) -> LandscapeStore:
    return LandscapeStore(LayeredCache([MemoryStore(64 << 20)]), SQLiteSpecStore(path), **kw)


def test_an_id_handed_out_is_stored_and_resolves_in_another_store(tmp_path):
    first = store_on(tmp_path / "s.sqlite3")
    ident = first.create(spec(1))
    first.close()  # nothing kept in memory survives this
    record = SQLiteSpecStore(tmp_path / "s.sqlite3").get(f"spec-{ident}")
    stored, generator = read_record(record)
    assert generator == __version__ and spec_key(stored) == ident
    assert json.loads(record)["spec"] == stored.model_dump(mode="json")
    other = store_on(tmp_path / "s.sqlite3")
    try:
        assert other.spec(ident).seed == 1 and other.create(spec(1)) == ident  # the same id, no conflict
        with pytest.raises(NotFoundError):
            other.spec("0" * 24)
    finally:
        other.close()


def test_a_refused_spec_stores_nothing(tmp_path):
    store = store_on(tmp_path / "s.sqlite3")
    try:
        with pytest.raises(SpecError):
            store.create(spec(1, scenarios=17))
        with pytest.raises(SpecError):
            store.create({**spec(1), "n": 11})  # over this store's max_n
    finally:
        store.close()
    import sqlite3
    with sqlite3.connect(tmp_path / "s.sqlite3") as db:
        assert db.execute("SELECT count(*) FROM siat_specs").fetchone() == (0,)


def test_an_unreachable_spec_store_hands_out_no_id():
    store = LandscapeStore(LayeredCache([MemoryStore(1 << 20)]),
                           PostgresSpecStore("postgresql://siat@127.0.0.1:9/x", connect_timeout_s=1))
    try:
        with pytest.raises(SpecStoreUnavailable) as e:
            store.create(spec(1))
        assert e.value.retry_after_s > 0
        from engine.spec import parse_spec
        assert not store.is_known(spec_key(parse_spec(spec(1))))  # nor remembered as known here
        assert store.spec("MT00").region == "MT00"  # presets need no store
    finally:
        store.close()


def test_ids_of_the_old_caches_are_copied_into_the_store_on_first_use(tmp_path):
    """0.2.0 kept specs in SIAT_CACHE_DIR/specs (and Redis) as bare spec JSON; tables too."""
    from engine.spec import parse_spec
    old = DiskStore(tmp_path / "cache" / "specs", 1 << 20)
    legacy_spec = parse_spec(spec(7))
    ident = spec_key(legacy_spec)
    old.put(f"spec-{ident}", legacy_spec.model_dump_json().encode())
    table = parse(b"region,indicator,name,dimension,baseline,policy\nDE14,X1,X,Social,1,2\n", "text/csv")
    old.put(f"indicators-{table.key()}", table.to_json())
    store = LandscapeStore(LayeredCache([MemoryStore(1 << 20)]), SQLiteSpecStore(tmp_path / "s.sqlite3"),
                           legacy=LayeredCache([DiskStore(tmp_path / "cache" / "specs", 1 << 20)]))
    try:
        assert store.spec(ident) == legacy_spec
        assert store.kept(f"indicators-{table.key()}") == table.to_json()
    finally:
        store.close()
    import shutil
    shutil.rmtree(tmp_path / "cache")  # the old cache gone: the ids stay
    again = store_on(tmp_path / "s.sqlite3")
    try:
        assert again.spec(ident) == legacy_spec
        assert again.create(spec(7)) == ident  # stored as create stores it: no conflict
        assert again.kept(f"indicators-{table.key()}") == table.to_json()
    finally:
        again.close()


def test_the_landscape_memo_is_bounded_by_bytes(tmp_path):
    probe = store_on(tmp_path / "p.sqlite3")
    one = probe.landscape(probe.create(spec(1, n=7))).nbytes
    probe.close()
    store = store_on(tmp_path / "s.sqlite3", landscapes_bytes=int(2.5 * one))
    try:
        ids = [store.create(spec(seed, n=7)) for seed in range(1, 6)]
        for ident in ids:
            store.landscape(ident)
        stats = store.memo_stats()
        assert stats["landscapes"] == 2 and stats["bytes"] <= stats["max_bytes"]
        big = store.create(spec(9, n=9, scenarios=3))  # alone larger than the bound: served, not kept
        assert store.landscape(big).nbytes > stats["max_bytes"]
        assert store.memo_stats()["bytes"] <= stats["max_bytes"]
    finally:
        store.close()


def test_a_generation_is_waited_for_at_most_wait_s_then_busy_and_made_once(tmp_path):
    made = []
    store = store_on(tmp_path / "s.sqlite3", on_generate=made.append, render_timeout_s=0.01)
    try:
        ident = store.create(spec(3, n=10))
        with pytest.raises(Busy, match="still generating after 0.01 s"):
            store.landscape(ident, wait_s=0.01)
        with pytest.raises(Busy):  # a grid waits as long as a view may: render_timeout_s
            store.grid(ident, "baseline", "asc")
        assert store.landscape(ident).shape == (1025, 1025)  # the same generation, waited for
        assert len(made) == 1
    finally:
        store.close()


def test_generations_beyond_the_queue_are_busy_at_once(tmp_path):
    store = store_on(tmp_path / "s.sqlite3")
    try:
        ids = [store.create(spec(seed, n=10)) for seed in range(MAX_PENDING_GENERATIONS + 1)]
        for ident in ids[:-1]:
            with pytest.raises(Busy, match="still generating"):
                store.landscape(ident, wait_s=0.001)
        with pytest.raises(Busy, match=f"generating {MAX_PENDING_GENERATIONS} landscapes"):
            store.landscape(ids[-1], wait_s=60)
    finally:
        store.close()  # the queued ones are cancelled, the running ones finish
