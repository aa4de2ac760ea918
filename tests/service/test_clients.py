"""Clients no one here wrote, on the wire: GDAL's /vsicurl/ reading the grids of an n = 10
landscape over HTTP (byte ranges), CORS from another origin, Flash's crossdomain.xml, gzip, the
proxy's prefix in Location and /docs, HEAD in the metrics, and the small messages clients trip
on."""

import gzip
import re
import xml.etree.ElementTree as ET

import httpx
import numpy as np
import pytest
import rasterio
from rasterio.io import MemoryFile
from servers import Server

from engine.spec import preset_spec

#: GDAL's HTTP reader as QGIS uses it; no directory listing (the API has none).
VSICURL = {
    "GDAL_DISABLE_READDIR_ON_OPEN": "EMPTY_DIR",
    "CPL_VSIL_CURL_CHUNK_SIZE": "65536",
    "GDAL_HTTP_MAX_RETRY": "0",
    "VSI_CACHE": "FALSE",
    "CPL_VSIL_CURL_NON_CACHED": "/vsicurl/",
}


@pytest.fixture(scope="module")
def big(client):
    """An n = 10 landscape (1025 x 1025 cells) posted through the API: its id."""
    spec = preset_spec("SE061", n=10).model_dump(mode="json", exclude_none=True)
    spec["region"] = "BIG10"
    r = client.post("/api/v1/landscapes", json=spec)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _read_bytes(data: bytes):
    with MemoryFile(data) as mem, mem.open() as ds:
        return ds.read(1), ds.profile


def test_gdal_vsicurl_reads_every_grid_of_an_n10_landscape(client, server, big):
    layers = ["dem", "baseline", "CAP209", "CAP209-changes", "CAP219-sub", "baseline-sub"]
    with rasterio.Env(**VSICURL):
        for layer in layers:
            for fmt in ("asc", "tif"):
                url = f"{server.url}/api/v1/landscapes/{big}/grids/{layer}.{fmt}"
                with rasterio.open(f"/vsicurl/{url}") as ds:
                    assert ds.shape == (1025, 1025) and ds.crs.to_epsg() == 3035, url
                    remote = ds.read(1)
                    nodata = ds.nodata
                whole, profile = _read_bytes(client.get(url.removeprefix(server.url)).content)
                assert np.array_equal(remote, whole), url
                assert nodata == profile["nodata"] == -9999, url
            # the .asc and the .tif hold the same values (item 6), read over HTTP as QGIS would
            with (
                rasterio.open(f"/vsicurl/{server.url}/api/v1/landscapes/{big}/grids/{layer}.asc") as a,
                rasterio.open(f"/vsicurl/{server.url}/api/v1/landscapes/{big}/grids/{layer}.tif") as t,
            ):
                assert np.array_equal(a.read(1), t.read(1)) and a.dtypes == t.dtypes, layer


def test_vsicurl_reads_a_window_by_ranges(client, server, big):
    """A window of the GeoTIFF: GDAL fetches the parts it needs with Range requests (206)."""
    url = f"/api/v1/landscapes/{big}/grids/dem.tif"
    size = int(client.head(url).headers["content-length"])
    with rasterio.Env(**VSICURL), rasterio.open(f"/vsicurl/{server.url}{url}") as ds:
        window = ds.read(1, window=((500, 520), (600, 640)))
    whole, _ = _read_bytes(client.get(url).content)
    assert np.array_equal(window, whole[500:520, 600:640]) and size > 100_000


@pytest.fixture(scope="module")
def grid(client):
    url = "/api/v1/landscapes/DE14/grids/dem.asc"
    r = client.get(url, headers={"Accept-Encoding": "identity"})  # (a gzipped answer has no byte ranges)
    assert r.status_code == 200 and r.headers["accept-ranges"] == "bytes"
    return url, r.content, r.headers["etag"]


def test_single_and_suffix_and_open_ranges(client, grid):
    url, body, etag = grid
    n = len(body)
    for spec, (a, b) in (
        ("bytes=0-99", (0, 99)),
        ("bytes=-50", (n - 50, n - 1)),
        ("bytes=1000-", (1000, n - 1)),
        (f"bytes=10-{n + 500}", (10, n - 1)),
    ):
        r = client.get(url, headers={"Range": spec})
        assert r.status_code == 206 and r.content == body[a : b + 1], spec
        assert r.headers["content-range"] == f"bytes {a}-{b}/{n}"
        assert r.headers["etag"] == etag and int(r.headers["content-length"]) == b + 1 - a


def test_multiple_ranges_are_multipart_byteranges(client, grid):
    url, body, _ = grid
    r = client.get(url, headers={"Range": "bytes=0-9, 100-109, -5"})
    assert r.status_code == 206
    boundary = re.search(r"boundary=(\S+)", r.headers["content-type"]).group(1).encode()
    assert r.content.endswith(b"--" + boundary + b"--\r\n")
    got = []
    for part in r.content.split(b"\r\n--" + boundary)[
        1:-1
    ]:  # each: CRLF, its headers, a blank line, the bytes
        head, _, data = part.removeprefix(b"\r\n").partition(b"\r\n\r\n")
        m = re.search(rb"content-range: bytes (\d+)-(\d+)/(\d+)", head)
        a, b = int(m.group(1)), int(m.group(2))
        assert (
            data == body[a : b + 1] and int(m.group(3)) == len(body) and b"content-type: text/plain" in head
        )
        got.append((a, b))
    assert got == [(0, 9), (100, 109), (len(body) - 5, len(body) - 1)]


def test_unsatisfiable_range_is_416(client, grid):
    url, body, _ = grid
    r = client.get(url, headers={"Range": f"bytes={len(body)}-"})
    assert r.status_code == 416 and r.headers["content-range"] == f"bytes */{len(body)}"


@pytest.mark.parametrize("header", ["items=0-5", "bytes=5-2", "bytes=abc"])
def test_a_range_that_is_not_a_byte_range_set_is_ignored(client, grid, header):
    url, body, _ = grid
    r = client.get(url, headers={"Range": header})
    assert r.status_code == 200 and r.content == body


def test_if_range(client, grid):
    url, body, etag = grid
    r = client.get(url, headers={"Range": "bytes=0-9", "If-Range": etag})
    assert r.status_code == 206 and r.content == body[:10]
    for other in ('"0123"', "Tue, 15 Nov 1994 08:12:31 GMT"):
        r = client.get(url, headers={"Range": "bytes=0-9", "If-Range": other, "Accept-Encoding": "identity"})
        assert r.status_code == 200 and r.content == body


def test_head_advertises_ranges_and_ignores_range(client, grid):
    url, body, _ = grid
    r = client.head(url, headers={"Range": "bytes=0-9"})
    assert r.status_code == 200 and r.headers["accept-ranges"] == "bytes"
    assert int(r.headers["content-length"]) == len(body) and not r.content


def test_ranges_on_views_answered_by_the_cache_front(client):
    url = "/api/v1/landscapes/MT00/views/baseline.png?width=64&height=48"
    whole = client.get(url).content
    hit = client.get(url, headers={"Range": "bytes=8-23"})
    assert hit.headers["x-cache"] == "HIT" and hit.status_code == 206 and hit.content == whole[8:24]
    assert client.head(url).headers["accept-ranges"] == "bytes"


# --- CORS, Flash ----------------------------------------------------------------------------


def test_cors_preflight_from_another_origin(client):
    r = client.options(
        "/api/v1/landscapes/DE14/grids/dem.tif",
        headers={
            "Origin": "https://gis.example.org",
            "Access-Control-Request-Method": "GET",
            "Access-Control-Request-Headers": "range, if-none-match",
        },
    )
    assert r.status_code == 200
    assert r.headers["access-control-allow-origin"] == "*"
    assert "GET" in r.headers["access-control-allow-methods"]
    allowed = r.headers["access-control-allow-headers"].lower()
    assert "range" in allowed and "if-none-match" in allowed


def test_cors_headers_on_answers_and_cache_hits(client):
    url = "/api/v1/landscapes/MT00/views/baseline.png?width=64&height=48"
    client.get(url)
    r = client.get(url, headers={"Origin": "https://gis.example.org"})
    assert r.headers["x-cache"] == "HIT" and r.headers["access-control-allow-origin"] == "*"
    exposed = r.headers["access-control-expose-headers"].lower()
    assert "etag" in exposed and "content-range" in exposed
    wms = client.get(
        "/wms",
        params={"SERVICE": "WMS", "REQUEST": "GetCapabilities"},
        headers={"Origin": "https://gis.example.org"},
    )
    assert wms.headers["access-control-allow-origin"] == "*"


def test_by_default_another_origin_may_read_but_not_post(client):
    r = client.options(
        "/soap",
        headers={
            "Origin": "https://flex.example.org",
            "Access-Control-Request-Method": "POST",
            "Access-Control-Request-Headers": "soapaction, content-type",
        },
    )
    assert r.status_code == 400 and "POST" not in r.headers["access-control-allow-methods"]


def test_crossdomain_xml_lets_a_flex_client_call_soap(client):
    r = client.get("/crossdomain.xml")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/x-cross-domain-policy")
    root = ET.fromstring(r.content)
    assert root.tag == "cross-domain-policy"
    assert [e.get("domain") for e in root.iter("allow-access-from")] == ["*"]
    headers = root.find("allow-http-request-headers-from")
    assert headers.get("domain") == "*" and "SOAPAction" in headers.get("headers").split(",")
    assert root.find("site-control").get("permitted-cross-domain-policies") == "master-only"


@pytest.fixture(scope="module")
def configured(tmp_path_factory):
    """A server with its clients' settings changed: CORS for two origins with POST, Flash for one
    domain, no gzip (a proxy compresses)."""
    s = Server(
        tmp_path_factory.mktemp("configured"),
        cors_origins="https://flex.example.org,https://b.example.org",
        cors_methods="GET,HEAD,POST",
        crossdomain_domains="flex.example.org",
        gzip="false",
    ).start()
    yield s
    s.stop()


def test_configured_cors_lets_the_listed_origin_post_soap(configured):
    with httpx.Client(base_url=configured.url, timeout=60) as c:
        r = c.options(
            "/soap",
            headers={
                "Origin": "https://flex.example.org",
                "Access-Control-Request-Method": "POST",
                "Access-Control-Request-Headers": "soapaction, content-type",
            },
        )
        assert r.status_code == 200 and r.headers["access-control-allow-origin"] == "https://flex.example.org"
        assert "POST" in r.headers["access-control-allow-methods"]
        other = c.options(
            "/soap", headers={"Origin": "https://evil.example.org", "Access-Control-Request-Method": "POST"}
        )
        assert other.status_code == 400 and "access-control-allow-origin" not in other.headers
        body = (
            '<?xml version="1.0"?><s:Envelope xmlns:s="http://schemas.xmlsoap.org/soap/envelope/"><s:Body>'
            '<tns:ListRegions xmlns:tns="urn:siat:landscapes"/></s:Body></s:Envelope>'
        )
        post = c.post(
            "/soap",
            content=body,
            headers={
                "Origin": "https://flex.example.org",
                "Content-Type": "text/xml",
                "SOAPAction": '"ListRegions"',
            },
        )
        assert (
            post.status_code == 200
            and post.headers["access-control-allow-origin"] == "https://flex.example.org"
        )


def test_configured_crossdomain_and_no_gzip(configured):
    with httpx.Client(base_url=configured.url, timeout=60) as c:
        root = ET.fromstring(c.get("/crossdomain.xml").content)
        assert [e.get("domain") for e in root.iter("allow-access-from")] == ["flex.example.org"]
        r = c.get("/api/v1/landscapes/MT00/grids/baseline.asc", headers={"Accept-Encoding": "gzip"})
        assert "content-encoding" not in r.headers and r.headers["accept-ranges"] == "bytes"


def test_no_crossdomain_file_when_configured_off(tmp_path):
    s = Server(tmp_path, crossdomain_domains="none", cors_origins="none").start()
    try:
        assert httpx.get(f"{s.url}/crossdomain.xml").status_code == 404
        r = httpx.get(f"{s.url}/api/v1/regions", headers={"Origin": "https://gis.example.org"})
        assert r.status_code == 200 and "access-control-allow-origin" not in r.headers
    finally:
        s.stop()


# --- gzip, the prefix, /docs, metrics -------------------------------------------------------


def test_gzip_for_grids_when_asked(client, grid):
    url, body, etag = grid
    with httpx.stream("GET", f"{client.base_url}{url}", headers={"Accept-Encoding": "gzip"}) as r:
        raw = b"".join(r.iter_raw())
        assert r.headers["content-encoding"] == "gzip" and "accept-encoding" in r.headers["vary"].lower()
        assert (
            r.headers["etag"] == "W/" + etag and int(r.headers["content-length"]) == len(raw) < len(body) / 2
        )
    assert gzip.decompress(raw) == body
    assert client.get(url, headers={"If-None-Match": "W/" + etag}).status_code == 304
    plain = client.get(url, headers={"Accept-Encoding": "identity"})
    assert "content-encoding" not in plain.headers and plain.content == body
    ranged = client.get(url, headers={"Accept-Encoding": "gzip", "Range": "bytes=0-9"})
    assert (
        ranged.status_code == 206 and "content-encoding" not in ranged.headers
    )  # ranges of the bytes themselves
    image = client.get(
        "/api/v1/landscapes/MT00/views/baseline.png?width=64&height=48", headers={"Accept-Encoding": "gzip"}
    )
    assert "content-encoding" not in image.headers


PREFIX = {"X-Forwarded-Prefix": "/siat", "X-Forwarded-Proto": "https", "X-Forwarded-Host": "maps.example.org"}


def test_location_honours_the_forwarded_prefix(client):
    spec = preset_spec("MT00", n=5).model_dump(mode="json", exclude_none=True)
    r = client.post("/api/v1/landscapes", json=spec, headers={"X-Forwarded-Prefix": "/siat"})
    ident = r.json()["id"]
    assert r.status_code == 201 and r.headers["location"] == f"/siat/api/v1/landscapes/{ident}"
    assert r.json()["href"] == r.headers["location"]
    assert client.post("/api/v1/landscapes", json=spec).headers["location"] == f"/api/v1/landscapes/{ident}"


def test_docs_behind_a_prefix_and_without_a_cdn(client):
    page = client.get("/docs", headers=PREFIX).text
    sources = re.findall(r'(?:src|href)="([^"]+)"', page)
    assert sources and all(s.startswith("/siat/docs/assets/") for s in sources), sources
    assert 'url: "/siat/openapi.json"' in page and "cdn" not in page.lower()
    for src in sources:
        asset = client.get(src.removeprefix("/siat"))
        assert asset.status_code == 200 and len(asset.content) > 500, src
    doc = client.get("/openapi.json", headers=PREFIX).json()
    assert doc["servers"] == [{"url": "/siat"}] and "/api/v1/landscapes" in doc["paths"]
    assert "servers" not in client.get("/openapi.json").json()


def test_head_is_counted_under_its_route(client):
    client.head("/api/v1/landscapes/RO024/grids/baseline.prj")
    metrics = client.get("/metrics").text
    line = [
        m
        for m in metrics.splitlines()
        if m.startswith("siat_requests_total") and 'method="HEAD"' in m and "/grids/" in m
    ]
    assert line, [m for m in metrics.splitlines() if 'method="HEAD"' in m]
    assert not [m for m in metrics.splitlines() if 'method="HEAD"' in m and 'route="unmatched"' in m]


# --- small things ---------------------------------------------------------------------------


@pytest.mark.parametrize("key", ["pitch", "aov", "distance", "yaw", "roll"])
@pytest.mark.parametrize("value", ["nan", "inf", "-Infinity"])
def test_nan_or_infinity_must_be_a_finite_number(client, key, value):
    r = client.get(
        "/api/v1/landscapes/DE14/views/baseline.jpg", params={key: value, "width": 32, "height": 32}
    )
    assert r.status_code == 422
    assert {"field": key, "rule": "must be a finite number"} in r.json()["problems"], r.json()


def test_n_over_the_service_limit_names_the_service_limit(client):
    for n in (11, 12, 40):
        spec = preset_spec("MT00", n=5).model_dump(mode="json", exclude_none=True) | {"n": n}
        r = client.post("/api/v1/landscapes", json=spec)
        assert r.status_code == 422 and r.json()["problems"] == [
            {"field": "n", "rule": f"must be <= 10 through this service (got {n})"}
        ], r.json()
