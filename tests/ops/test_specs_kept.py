"""No landscape is ever lost (issue 11, item 8), as users and operators meet it, with the spec
store on SQLite (the default) and on a real PostgreSQL: ids handed out over REST and SOAP (and an
indicator table's) are seen by a second replica (another process, its own caches) with Redis
down; then every process is SIGKILLed (the database server too), every cache wiped, and after
a restart every id resolves to the same bytes: report, grids, a view, the table."""
import json
import os
import shutil
import signal
import time
import uuid
from pathlib import Path

import httpx
import pytest
import zeep
from ops_testing import App

SHARES = {"arable_land": 50, "forest": 30, "pastures": 10, "artificial_surfaces": 5, "permanent_crops": 0,
          "open_spaces": 0, "water_bodies": 5, "semi_natural_vegetation": 0, "shrubs_herbaceous": 0}
POLICY = {**SHARES, "arable_land": 40, "forest": 40}
TABLE = ("region,indicator,name,dimension,unit,baseline,policy,scenario\n"
         "DE14,ENV3.1,Nitrogen surplus,Environment,kg/ha,62,55,CAP209\n")


def spec(seed: int) -> dict:
    return {"region": "KEPT", "n": 6, "seed": seed, "elevation": {"hills": 0.6, "lowland": 0.4},
            "scenarios": {"baseline": SHARES, "POL": POLICY}}


def products(c: httpx.Client, ident: str) -> dict[str, bytes]:
    """What a user fetches by id: its report, grids and a view; each must be a 200."""
    paths = [f"/api/v1/landscapes/{ident}", f"/api/v1/landscapes/{ident}/grids/baseline.asc",
             f"/api/v1/landscapes/{ident}/grids/POL-changes.asc",
             f"/api/v1/landscapes/{ident}/views/POL.png?width=96&height=72&yaw=30"]
    out = {}
    for path in paths:
        r = c.get(path)
        assert r.status_code == 200, (path, r.status_code, r.text[:300])
        out[path] = r.content
    return out


def uploaded_of(r: httpx.Response) -> tuple[list, list]:
    """The uploaded table's own indicators and values (the document adds the land-use shares of
    the landscapes the answering process knows, which differ by process)."""
    assert r.status_code == 200, r.text
    doc = r.json()
    return ([i for i in doc["indicators"] if i["source"] == "upload"],
            [v for v in doc["values"] if v["indicator"] == "ENV3.1"])


def descendants(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        for child in map(int, task.read_text().split()):
            found += [child, *descendants(child)]
    return found


def sigkill(app: App) -> None:
    """SIGKILL the server and every process under it at once (an OOM kill, a lost node)."""
    pids = [app.proc.pid, *descendants(app.proc.pid)]
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    app.proc.wait(30)
    deadline = time.monotonic() + 30
    while any(map(alive, pids)) and time.monotonic() < deadline:
        time.sleep(0.05)


def alive(pid: int) -> bool:
    """Running (a zombie nobody reaped yet counts as gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.fixture(params=["sqlite", "postgresql"])
def store_url(request, tmp_path):
    if request.param == "sqlite":  # apart from the caches, as the default is
        return f"sqlite:///{tmp_path}/data/specs.sqlite3"
    return request.getfixturevalue("postgres").create_db(f"kept_{uuid.uuid4().hex[:10]}")


def test_every_id_survives_sigkill_and_wiped_caches_and_replicas_share_them_with_redis_down(
        tmp_path, redis, store_url, request):
    a = App(tmp_path, workers=2, redis_url=redis.url, spec_db_url=store_url).launch()
    b = App(tmp_path, redis_url=redis.url, spec_db_url=store_url).launch()
    a.ready(), b.ready()
    redis.stop()  # from here on Redis is down: the replicas share nothing but the spec store
    with httpx.Client(base_url=a.url, timeout=120) as ca, httpx.Client(base_url=b.url, timeout=120) as cb:
        rest = [ca.post("/api/v1/landscapes", json=spec(seed)) for seed in (1, 2)]
        assert [r.status_code for r in rest] == [201, 201], [r.text for r in rest]
        soap_id = zeep.Client(f"{b.url}/soap?wsdl").service.CreateLandscape(spec=json.dumps(spec(3)))
        ids = [r.json()["id"] for r in rest] + [soap_id]
        table = ca.post("/api/v1/indicators", content=TABLE, headers={"Content-Type": "text/csv"})
        assert table.status_code == 201, table.text
        table_path = table.json()["href"]

        # each replica serves what the other was given, the same bytes
        before = {ident: products(cb if ident != soap_id else ca, ident) for ident in ids}
        for ident in ids:
            assert products(ca if ident != soap_id else cb, ident) == before[ident]
        uploaded = uploaded_of(ca.get(table_path))
        assert uploaded_of(cb.get(table_path)) == uploaded and uploaded[1]
        last = ca.post("/api/v1/landscapes", json=spec(4)).json()["id"]  # killed right after its 201

    for app in (a, b):
        sigkill(app)
    if store_url.startswith("postgresql"):
        request.getfixturevalue("postgres").kill()  # the database server too: WAL recovery on start
        request.getfixturevalue("postgres").start()
    for app in (a, b):
        shutil.rmtree(app.cache_dir)  # every cache wiped (Redis, down, was empty anyway)

    again = App(tmp_path, cache_dir=a.cache_dir, redis_url=redis.url, spec_db_url=store_url).start()
    try:
        with httpx.Client(base_url=again.url, timeout=120) as c:
            for ident in ids:
                assert products(c, ident) == before[ident], ident
            assert uploaded_of(c.get(table_path)) == uploaded
            report = c.get(f"/api/v1/landscapes/{last}")
            assert report.status_code == 200 and report.json()["id"] == last
            assert c.get("/readyz").json()["checks"]["specs"] is True
    finally:
        assert again.stop() == 0


def test_a_spec_store_that_cannot_be_reached_is_a_503_with_retry_after_and_no_id(tmp_path, postgres):
    """The database gone: a POST gets 503 + Retry-After (a SOAP Server fault), never an id that
    was not stored; /readyz says not ready; the database back, the same POST gets its id."""
    url = postgres.create_db(f"down_{uuid.uuid4().hex[:10]}")
    app = App(tmp_path, spec_db_url=url).start()
    try:
        with httpx.Client(base_url=app.url, timeout=60) as c:
            postgres.kill()
            r = c.post("/api/v1/landscapes", json=spec(5))
            assert r.status_code == 503 and int(r.headers["retry-after"]) > 0, r.text
            assert r.json()["error"] == "SpecStoreUnavailable" and "spec store" in r.json()["message"]
            assert "password" not in r.text
            ready = c.get("/readyz")
            assert ready.status_code == 503 and ready.json()["checks"]["specs"] is False
            with pytest.raises(zeep.exceptions.Fault) as fault:
                zeep.Client(f"{app.url}/soap?wsdl").service.CreateLandscape(spec=json.dumps(spec(5)))
            assert fault.value.code.endswith("Server") and "spec store" in fault.value.message
            postgres.start()
            r = c.post("/api/v1/landscapes", json=spec(5))
            assert r.status_code == 201
            assert c.get(f"/api/v1/landscapes/{r.json()['id']}").status_code == 200
            assert c.get("/readyz").status_code == 200
    finally:
        assert app.stop() == 0
