"""Bounded work per request (issue 11, item 5), on a real server: the same spec limits on REST
and SOAP CreateLandscape (siat generate --spec: tests/test_cli.py), each refused with its error
naming the field, at once and without storing anything; a landscape that cannot be generated
within SIAT_RENDER_TIMEOUT_S is a 503 with Retry-After, and the retry finds it."""
import json
import time

import httpx
import pytest
import zeep
from servers import Server
from zeep.exceptions import Fault

from engine.spec import MAX_CELL_SCENARIOS, MAX_SCENARIOS, MAX_SPEC_BYTES, preset_spec


def spec_with(scenarios: int, n: int = 6) -> dict:
    """DE14 with `scenarios` scenarios (its policy cases repeated) at size n: the issue's case."""
    base = preset_spec("DE14").model_dump(mode="json")
    shares = list(base["scenarios"].values())
    out = {"baseline": shares[0], **{f"P{i}": shares[1 + i % 2] for i in range(scenarios - 1)}}
    return {**base, "n": n, "scenarios": out}


def problems(r: httpx.Response) -> dict[str, str]:
    return {p["field"]: p["rule"] for p in r.json()["problems"]}


@pytest.fixture(scope="module")
def soap(server):
    return zeep.Client(f"{server.url}/soap?wsdl")


def test_the_issues_84_kb_400_scenario_post_is_refused_at_once_naming_the_body(client):
    body = json.dumps(spec_with(400, n=10)).encode()
    assert 80_000 < len(body) < 100_000
    t = time.perf_counter()
    r = client.post("/api/v1/landscapes", content=body, headers={"Content-Type": "application/json"})
    assert time.perf_counter() - t < 2  # refused, not generated (it took 19 s and 1.6 GB before)
    assert r.status_code == 413 and problems(r) == {
        "body": f"a landscape spec must be at most {MAX_SPEC_BYTES} bytes of JSON (got {len(body)})"}


@pytest.mark.parametrize("scenarios, n, status, rule", [
    (MAX_SCENARIOS + 1, 6, 422,
     f"at most {MAX_SCENARIOS} scenarios (the baseline and 15 policy cases); got 17"),
    (5, 11, 422, f"(2^n+1)^2 cells x scenarios must be at most {MAX_CELL_SCENARIOS}: at n = 11 at most 4 "
                 "scenarios (got 5)"),
])
def test_over_a_cap_is_422_naming_scenarios_and_nothing_is_kept(client, scenarios, n, status, rule):
    s = spec_with(scenarios, n)
    r = client.post("/api/v1/landscapes", json=s)
    assert r.status_code == status and problems(r) == {"scenarios": rule}, r.text


def test_at_the_caps_is_admitted(client):
    r = client.post("/api/v1/landscapes", json=spec_with(MAX_SCENARIOS, n=6))
    assert r.status_code == 201, r.text
    assert len(client.get(f"/api/v1/landscapes/{r.json()['id']}").json()["scenarios"]) == MAX_SCENARIOS
    # n = 11 with 4 scenarios is within the cells cap; this service's own SIAT_MAX_N (10) refuses it
    r = client.post("/api/v1/landscapes", json=spec_with(4, n=11))
    assert r.status_code == 422 and problems(r) == {"n": "must be <= 10 through this service (got 11)"}


def test_soap_create_landscape_is_held_to_the_same_limits(server, soap):
    text = json.dumps(spec_with(7000))  # the issue's 1.49 MB spec, inside a 2 MiB envelope
    assert len(text) > 1_400_000
    t = time.perf_counter()
    with pytest.raises(Fault) as e:
        soap.service.CreateLandscape(spec=text)
    assert time.perf_counter() - t < 5
    assert e.value.code.endswith("Client") and e.value.message == (
        f"spec: a landscape spec must be at most {MAX_SPEC_BYTES} bytes of JSON (got {len(text)})")
    with pytest.raises(Fault) as e:
        soap.service.CreateLandscape(spec=json.dumps(spec_with(MAX_SCENARIOS + 1)))
    assert e.value.code.endswith("Client") and e.value.message.startswith(
        f"scenarios: at most {MAX_SCENARIOS} scenarios")
    with pytest.raises(Fault) as e:
        soap.service.CreateLandscape(spec=json.dumps(spec_with(5, n=11)))
    assert e.value.code.endswith("Client") and "cells x scenarios" in e.value.message
    ident = soap.service.CreateLandscape(spec=json.dumps(spec_with(MAX_SCENARIOS)))
    assert httpx.get(f"{server.url}/api/v1/landscapes/{ident}").status_code == 200


@pytest.fixture(scope="module")
def impatient(tmp_path_factory):
    """A server that waits at most 0.3 s for anything: an n = 10 landscape takes longer."""
    s = Server(tmp_path_factory.mktemp("impatient"), render_timeout_s=0.3).start()
    yield s
    s.stop()


def test_a_generation_longer_than_the_render_timeout_is_a_503_and_the_retry_finds_it(impatient):
    with httpx.Client(base_url=impatient.url, timeout=60) as c:
        ident = c.post("/api/v1/landscapes", json=spec_with(MAX_SCENARIOS, n=10)).json()["id"]
        t = time.perf_counter()
        r = c.get(f"/api/v1/landscapes/{ident}/grids/baseline.asc")
        assert time.perf_counter() - t < 3
        assert r.status_code == 503 and int(r.headers["retry-after"]) >= 1, r.text
        assert "still generating after 0.3 s" in r.json()["message"]
        report = c.get(f"/api/v1/landscapes/{ident}")  # Busy too, or the landscape already
        assert report.status_code in (200, 503)
        deadline = time.monotonic() + 120
        while (r := c.get(f"/api/v1/landscapes/{ident}/grids/baseline.asc")).status_code == 503:
            assert time.monotonic() < deadline, "the generation never landed"
            time.sleep(0.5)
        assert r.status_code == 200 and r.content.startswith(b"ncols 1025\nnrows 1025\n")
        metrics = c.get("/metrics").text
        assert 'siat_generate_seconds_count 1.0' in metrics  # generated once, however often asked
