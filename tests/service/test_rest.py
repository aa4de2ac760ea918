"""REST over a real server: the endpoints, the errors, the caching headers."""
import io
import threading
import time

import httpx
import numpy as np
import pytest
import rasterio
from PIL import Image
from rasterio.io import MemoryFile

from engine.landuse import CODES

SPEC = {"region": "T1", "name": "test", "n": 6, "seed": 4,
        "elevation": {"lowland": 0.3, "hills": 0.7},
        "scenarios": {"baseline": {"arable_land": 40, "forest": 30, "pastures": 20, "artificial_surfaces": 5,
                                   "permanent_crops": 0, "open_spaces": 0, "water_bodies": 5,
                                   "semi_natural_vegetation": 0, "shrubs_herbaceous": 0},
                      "P1": {"arable_land": 30, "forest": 30, "pastures": 20, "artificial_surfaces": 5,
                             "permanent_crops": 0, "open_spaces": 0, "water_bodies": 5,
                             "semi_natural_vegetation": 0, "shrubs_herbaceous": 10}}}


def test_regions_styles_land_uses(client):
    regions = client.get("/api/v1/regions").json()
    assert {r["id"] for r in regions} == {"RO024", "MT00", "DE14", "SE061"}
    assert all(r["scenarios"] == ["baseline", "CAP209", "CAP219"] for r in regions)
    assert {s["id"] for s in client.get("/api/v1/styles").json()} == {"realistic", "schematic"}
    table = client.get("/api/v1/land-uses").json()
    assert {lu["key"]: lu["code"] for lu in table["land_uses"]} == CODES


def test_create_is_idempotent_and_serves_its_report(client):
    r1 = client.post("/api/v1/landscapes", json=SPEC)
    r2 = client.post("/api/v1/landscapes", json=SPEC)
    assert r1.status_code == r2.status_code == 201
    ident = r1.json()["id"]
    assert ident == r2.json()["id"] and r1.headers["location"] == f"/api/v1/landscapes/{ident}"
    assert client.post("/api/v1/landscapes", json={**SPEC, "seed": 5}).json()["id"] != ident
    report = client.get(f"/api/v1/landscapes/{ident}").json()
    assert report["id"] == ident and report["shape"] == [65, 65]
    sc = report["scenarios"]["P1"]
    assert sc["requested_cells"] == sc["realized_cells"]


def test_preset_code_is_an_id(client):
    report = client.get("/api/v1/landscapes/DE14").json()
    assert report["region"] == "DE14" and set(report["scenarios"]) == {"baseline", "CAP209", "CAP219"}


@pytest.mark.parametrize("layer", ["dem", "baseline", "CAP209", "CAP209-changes", "baseline-sub"])
def test_grids_ascii_prj_geotiff(client, layer, tmp_path):
    asc = client.get(f"/api/v1/landscapes/DE14/grids/{layer}.asc")
    assert asc.status_code == 200 and asc.headers["content-type"].startswith("text/plain")
    assert f'filename="DE14-{layer}.asc"' in asc.headers["content-disposition"]
    (tmp_path / "g.asc").write_bytes(asc.content)
    (tmp_path / "g.prj").write_bytes(client.get(f"/api/v1/landscapes/DE14/grids/{layer}.prj").content)
    with rasterio.open(tmp_path / "g.asc") as ds:
        a = ds.read(1)
        assert ds.shape == (257, 257) and ds.crs.to_epsg() == 3035
    tif = client.get(f"/api/v1/landscapes/DE14/grids/{layer}.tif")
    assert tif.headers["content-type"] == "image/tiff"
    with MemoryFile(tif.content) as mem, mem.open() as ds:
        t = ds.read(1)
        assert ds.crs.to_epsg() == 3035 and ds.transform.a == 20
    np.testing.assert_allclose(t, a, atol=0.006)


def test_view_jpeg_and_png(client):
    r = client.get("/api/v1/landscapes/DE14/views/baseline.jpg", params={"width": 320, "height": 240})
    assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
    img = Image.open(io.BytesIO(r.content))
    assert img.format == "JPEG" and img.size == (320, 240)
    assert np.asarray(img).std() > 10  # not blank
    p = client.get("/api/v1/landscapes/DE14/views/CAP209.png",
                   params={"width": 200, "height": 150, "style": "schematic", "highlight": "true"})
    assert p.headers["content-type"] == "image/png" and Image.open(io.BytesIO(p.content)).size == (200, 150)


def test_camera_moves_the_view(client):
    base = {"width": 160, "height": 120}
    a = client.get("/api/v1/landscapes/MT00/views/baseline.png", params=base).content
    b = client.get("/api/v1/landscapes/MT00/views/baseline.png", params={**base, "yaw": 180}).content
    c = client.get("/api/v1/landscapes/MT00/views/baseline.png", params={**base, "poi": "1000,1000"}).content
    assert a != b and a != c


def test_cache_headers_and_304(client):
    params = {"width": 128, "height": 96, "yaw": 33}
    url = "/api/v1/landscapes/RO024/views/baseline.jpg"
    first = client.get(url, params=params)
    second = client.get(url, params=params)
    assert first.headers["x-cache"] == "MISS" and second.headers["x-cache"] == "HIT"
    assert first.content == second.content
    etag = first.headers["etag"]
    assert etag == second.headers["etag"] and "max-age" in first.headers["cache-control"]
    again = client.get(url, params=params, headers={"If-None-Match": etag})
    assert again.status_code == 304 and again.content == b""
    other = client.get(url, params={**params, "yaw": 34}, headers={"If-None-Match": etag})
    assert other.status_code == 200
    g = client.get("/api/v1/landscapes/RO024/grids/dem.asc")
    assert client.get("/api/v1/landscapes/RO024/grids/dem.asc",
                      headers={"If-None-Match": g.headers["etag"]}).status_code == 304


def problems(r):
    return {(p["field"], p["rule"]) for p in r.json()["problems"]}


@pytest.mark.parametrize("path, params, status, field", [
    ("/api/v1/landscapes/NOPE/views/baseline.jpg", {}, 404, None),
    ("/api/v1/landscapes/DE14/views/CAP999.jpg", {}, 404, None),
    ("/api/v1/landscapes/DE14/views/baseline.gif", {}, 404, None),
    ("/api/v1/landscapes/DE14/grids/nope.asc", {}, 404, None),
    ("/api/v1/landscapes/DE14/grids/dem.xyz", {}, 404, None),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"width": 5000}, 422, "width"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"width": "wide"}, 422, "width"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"pitch": 91}, 422, "pitch"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"aov": 180}, 422, "aov"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"distance": -1}, 422, "distance"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"quality": 0}, 422, "quality"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"datetime": "yesterday"}, 422, "datetime"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"poi": "1,2,3,4"}, 422, "poi"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"poi": "99999,1"}, 422, "poi.x"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"style": "oil"}, 422, "style"),
    ("/api/v1/landscapes/DE14/views/baseline.jpg", {"background": "blue"}, 422, "background"),
])
def test_bad_requests_name_field_and_rule(client, path, params, status, field):
    r = client.get(path, params=params)
    assert r.status_code == status, r.text
    body = r.json()
    assert body["status"] == status and body["message"]
    if field:
        assert any(f == field for f, _ in problems(r)), body


@pytest.mark.parametrize("spec, field", [
    ({**SPEC, "n": 11}, "n"),
    ({**SPEC, "n": 4}, "n"),
    ({**SPEC, "scenarios": {"P1": SPEC["scenarios"]["P1"]}}, "scenarios"),
    ({**SPEC, "scenarios": {"baseline": {**SPEC["scenarios"]["baseline"], "forest": 90}}},
     "scenarios.baseline"),
    ({**SPEC, "scenarios": {"baseline": {**SPEC["scenarios"]["baseline"], "vines": 0}}},
     "scenarios.baseline.vines"),
    ({k: v for k, v in SPEC.items() if k != "elevation"}, "elevation"),
])
def test_bad_specs_are_422_with_field(client, spec, field):
    r = client.post("/api/v1/landscapes", json=spec)
    assert r.status_code == 422, r.text
    assert any(f.startswith(field) for f, _ in problems(r)), r.json()


def test_not_json_and_too_large(client):
    r = client.post("/api/v1/landscapes", content=b"{nope", headers={"content-type": "application/json"})
    assert r.status_code == 422
    big = client.post("/api/v1/landscapes", content=b"{" + b" " * (2 << 20) + b"}",
                      headers={"content-type": "application/json"})
    assert big.status_code == 413 and problems(big) == {("body", "must be at most 1048576 bytes")}


def test_healthz_answers_while_a_render_runs(client, server):
    """/healthz never waits for a render: it answers several times while one runs, each within
    0.5 s, or within a third of the render's time where a loaded machine slows both."""
    done = threading.Event()
    took = {}

    def render():
        start = time.perf_counter()
        httpx.get(f"{server.url}/api/v1/landscapes/SE061/views/baseline.jpg",
                  params={"width": 2048, "height": 1536, "yaw": 77}, timeout=120)
        took["render"] = time.perf_counter() - start
        done.set()

    t = threading.Thread(target=render)
    t.start()
    time.sleep(0.15)
    times = []
    while not done.is_set() and len(times) < 20:
        start = time.perf_counter()
        assert client.get("/healthz").json() == {"status": "ok"}
        times.append(time.perf_counter() - start)
    t.join()
    assert len(times) >= 3, (f"/healthz answered only {len(times)} times "
                             f"during a {took['render']:.2f} s render")
    assert max(times) < max(0.5, took["render"] / 3), (times, took)


def test_readyz_and_metrics(client):
    ready = client.get("/readyz").json()
    assert ready["status"] == "ready" and all(ready["checks"].values())
    client.get("/api/v1/landscapes/DE14/grids/dem.asc")
    text = client.get("/metrics").text
    assert ('siat_requests_total{method="GET",'
            'route="/api/v1/landscapes/{ident}/grids/{name}",status="200"}' in text)
    assert "siat_cache_hits_total" in text and "siat_render_seconds_count" in text
    assert "siat_generate_seconds_count" in text


def test_request_id_kept_or_made(client):
    r = client.get("/healthz", headers={"X-Request-ID": "abc123"})
    assert r.headers["x-request-id"] == "abc123"
    assert len(client.get("/healthz").headers["x-request-id"]) == 32


@pytest.mark.parametrize("content, rule", [
    (b"nonsense", "JSON decode error"), (b"[1, 2]", "dictionary"), (b"", "required")])
def test_a_body_that_is_not_a_spec_object_is_422_naming_the_body(client, content, rule):
    r = client.post("/api/v1/landscapes", content=content, headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert any(f == "body" and rule in r_ for f, r_ in problems(r)), r.json()


def test_if_none_match_star_is_304_for_any_existing_view_or_grid(client):
    url = "/api/v1/landscapes/MT00/views/CAP209.jpg?width=96&height=64"
    assert client.get(url).status_code == 200
    for path in (url, url, "/api/v1/landscapes/MT00/grids/dem.asc"):  # the second: a hit from memory
        assert client.get(path, headers={"If-None-Match": "*"}).status_code == 304


def test_head_works_wherever_get_does(client):
    for path in ("/healthz", "/api/v1/regions", "/api/v1/landscapes/MT00/grids/baseline.asc",
                 "/api/v1/landscapes/MT00/views/baseline.png?width=80&height=60",
                 "/wpvs?SERVICE=WPVS&REQUEST=GetCapabilities", "/soap?wsdl"):
        get, head = client.get(path), client.head(path)
        assert head.status_code == get.status_code == 200, path
        assert head.content == b"" and head.headers["content-length"] == str(len(get.content)), path
        assert head.headers["content-type"] == get.headers["content-type"]


def test_a_chunked_body_over_the_limit_is_413_naming_the_body(client):
    def chunks():
        for _ in range(12):
            yield b" " * 100_000

    r = client.post("/api/v1/landscapes", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413 and problems(r) == {("body", "must be at most 1048576 bytes")}


def test_a_body_nested_too_deeply_is_named(client):
    r = client.post("/api/v1/landscapes", content=b"[" * 100_000 + b"]" * 100_000,
                    headers={"content-type": "application/json"})
    assert r.status_code == 400 and {f for f, _ in problems(r)} == {"body"}


@pytest.mark.parametrize("path, field", [
    ("/api/v1/landscapes/" + "x" * 5000, "landscape"),
    ("/api/v1/landscapes/DE14/grids/nope.asc", "layer"),
    ("/api/v1/landscapes/DE14/views/CAP999.jpg", "scenario"),
    ("/api/v1/landscapes/DE14/views/baseline.gif", "format"),
])
def test_not_found_names_what_was_not_found(client, path, field):
    r = client.get(path)
    assert r.status_code == 404 and {f for f, _ in problems(r)} == {field}
    assert len(r.text) < 1000  # a long id is not echoed back whole


def test_one_view_one_etag_however_its_parameters_are_written(client):
    url = "/api/v1/landscapes/MT00/views/baseline"
    same = [client.get(f"{url}.png", params={"width": 64, "height": 48, "background": bg, **extra})
            for bg, extra in (("#FF8800", {}), ("0xff8800", {}), ("ff8800", {"quality": 20}))]
    assert len({r.headers["etag"] for r in same}) == 1 and len({r.content for r in same}) == 1
    jpegs = [client.get(f"{url}.jpg", params={"width": 64, "height": 48, "quality": q}) for q in (20, 90)]
    assert jpegs[0].headers["etag"] != jpegs[1].headers["etag"]
