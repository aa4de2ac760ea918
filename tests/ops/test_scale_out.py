"""Two replicas (two `siat serve` processes, each with its own disk cache) sharing one real Redis:
what one renders the other serves; Redis gone, both go on from their local layers and say so
in the log; Redis back, they share again."""
import re
import threading
import time

import httpx
import pytest
from ops_testing import App, decodes

VIEW = "/api/v1/landscapes/{id}/views/{scenario}.jpg"


def view(c: httpx.Client, yaw: float, ident="MT00", scenario="baseline", **params) -> httpx.Response:
    r = c.get(VIEW.format(id=ident, scenario=scenario),
              params={"width": 160, "height": 120, "yaw": yaw, **params})
    assert r.status_code == 200, r.text
    return r


def metric(text: str, name: str) -> float:
    m = re.search(rf"^{re.escape(name)} (\S+)$", text, re.M)
    assert m, f"{name} not in /metrics"
    return float(m.group(1))


@pytest.fixture
def replicas(tmp_path, redis):
    a = App(tmp_path, redis_url=redis.url).launch()
    b = App(tmp_path, redis_url=redis.url).launch()
    a.ready(), b.ready()
    with httpx.Client(base_url=a.url, timeout=60) as ca, httpx.Client(base_url=b.url, timeout=60) as cb:
        yield a, b, ca, cb
    assert a.stop() == 0 and b.stop() == 0


def test_a_view_rendered_by_one_replica_is_a_hit_on_the_other(replicas):
    a, b, ca, cb = replicas
    first = view(ca, 10, scenario="CAP209", style="schematic")
    assert first.headers["x-cache"] == "MISS"
    second = view(cb, 10, scenario="CAP209", style="schematic")
    assert second.headers["x-cache"] == "HIT" and second.content == first.content
    assert second.headers["etag"] == first.headers["etag"]
    grid = ca.get("/api/v1/landscapes/RO024/grids/CAP219-changes.asc")
    again = cb.get("/api/v1/landscapes/RO024/grids/CAP219-changes.asc")
    assert grid.headers["x-cache"] == "MISS" and again.headers["x-cache"] == "HIT" and again.text == grid.text
    # a spec posted to one replica is known to the other (they share the spec store)
    spec = {"region": "X9", "n": 6, "elevation": {"lowland": 1},
            "scenarios": {"baseline": {"arable_land": 70, "forest": 30, "pastures": 0,
                                       "artificial_surfaces": 0, "permanent_crops": 0, "open_spaces": 0,
                                       "water_bodies": 0, "semi_natural_vegetation": 0,
                                       "shrubs_herbaceous": 0}}}
    ident = ca.post("/api/v1/landscapes", json=spec).json()["id"]
    # ... and listed by the other's capabilities before it was ever asked for it there
    caps = cb.get("/wpvs", params={"SERVICE": "WPVS", "REQUEST": "GetCapabilities"}).text
    assert f"<wpvs:Name>{ident}:baseline</wpvs:Name>" in caps
    layer = f"{'L' if ident[0].isdigit() else ''}{ident}.baseline"  # a WMS name starts with no digit
    wms = cb.get("/wms", params={"SERVICE": "WMS", "REQUEST": "GetCapabilities"}).text
    assert f"<Name>{layer}</Name>" in wms
    assert view(cb, 0, ident=ident).headers["x-cache"] == "MISS"
    assert view(ca, 0, ident=ident).headers["x-cache"] == "HIT"
    assert metric(cb.get("/metrics").text, 'siat_cache_hits_total{layer="redis"}') >= 2


def test_redis_down_mid_load_then_back(replicas, redis):
    a, b, ca, cb = replicas
    seen = [view(ca, yaw) for yaw in (0, 60, 120)]  # rendered by A, read by B from Redis
    assert all(view(cb, yaw).headers["x-cache"] == "HIT" for yaw in (0, 60, 120))

    failures, answers, stop = [], [], threading.Event()

    def load(url):
        with httpx.Client(base_url=url, timeout=60) as c:
            i = 0
            while not stop.is_set():
                i += 1
                try:
                    r = c.get(VIEW.format(id="MT00", scenario="baseline"),
                              params={"width": 160, "height": 120, "yaw": (0, 60, 120)[i % 3]})
                    answers.append(r.headers.get("x-cache"))
                    if r.status_code != 200 or not decodes(r.content, (160, 120)):
                        failures.append((url, r.status_code))
                except httpx.HTTPError as e:
                    failures.append((url, repr(e)))

    threads = [threading.Thread(target=load, args=(s.url,)) for s in (a, b) for _ in range(2)]
    for t in threads:
        t.start()
    time.sleep(0.5)
    redis.stop()  # Redis gone mid-load
    outage = len(answers)
    time.sleep(2.0)
    # both replicas go on answering from their local layers, rendering what they lack
    assert view(ca, 200).headers["x-cache"] == "MISS" and view(cb, 200).headers["x-cache"] == "MISS"
    assert view(ca, 200).headers["x-cache"] == "HIT"  # kept locally meanwhile
    time.sleep(0.5)
    stop.set()
    for t in threads:
        t.join(30)
    assert not failures
    assert len(answers) - outage > 20 and set(answers[outage:]) == {"HIT"}
    for s in (a, b):
        warnings = [line for line in s.lines() if line["level"] == "warning"]
        assert any(f"Redis cache at {redis.url} failed" in w["msg"]
                   for w in warnings), s.log.read_text()[-2000:]
        # once per Redis layer (views; specs of the old cache, read for one release), not per request
        assert 1 <= sum("Redis cache at" in w["msg"] for w in warnings) <= 2
        assert metric(httpx.get(f"{s.url}/metrics").text, "siat_cache_errors_total") >= 1

    redis.start()  # back, empty, on the same port: the replicas pick it up again
    deadline, yaw = time.monotonic() + 20, 300.0
    while True:
        made = view(ca, yaw)
        if view(cb, yaw).headers["x-cache"] == "HIT":
            assert made.headers["x-cache"] == "MISS"
            break
        assert time.monotonic() < deadline, "B never saw A's view through the restarted Redis"
        yaw += 1
        time.sleep(0.3)
    assert redis.client().dbsize() > 0
    for s in (a, b):
        assert any(f"Redis cache at {redis.url} is back" in line["msg"] for line in s.lines())
    assert seen[0].content == view(cb, 0).content
