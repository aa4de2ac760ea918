"""The render cache through a real server: single flight, and no torn entry ever served."""
import io
import re
import threading

import httpx
import pytest
from PIL import Image
from servers import Server


@pytest.fixture(scope="module")
def disk_only(tmp_path_factory):
    """No memory layer: every hit is read back from disk."""
    tmp = tmp_path_factory.mktemp("disk")
    s = Server(tmp, cache_memory_mb=0).start()
    s.cache_dir = tmp / "cache" / "views"
    yield s
    s.stop()


def renders(url: str) -> float:
    text = httpx.get(f"{url}/metrics").text
    return float(re.search(r"^siat_render_seconds_count (\S+)$", text, re.M).group(1))


def test_concurrent_identical_requests_render_once(disk_only):
    before = renders(disk_only.url)
    url = f"{disk_only.url}/api/v1/landscapes/DE14/views/CAP219.jpg?width=640&height=480&yaw=123"
    results = [None] * 40
    barrier = threading.Barrier(len(results))

    def get(i):
        barrier.wait()
        results[i] = httpx.get(url, timeout=120)

    threads = [threading.Thread(target=get, args=(i,)) for i in range(len(results))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(r.status_code == 200 for r in results)
    assert len({r.content for r in results}) == 1
    assert renders(disk_only.url) - before == 1


def test_cut_short_entry_is_never_served(disk_only):
    url = f"{disk_only.url}/api/v1/landscapes/MT00/views/baseline.jpg?width=300&height=200&pitch=40"
    first = httpx.get(url, timeout=120)
    key = first.headers["etag"].strip('"')
    path = disk_only.cache_dir / key[:2] / key
    assert path.exists()
    whole = path.read_bytes()
    path.write_bytes(whole[: len(whole) // 2])  # a crash mid-write, or a disk fault
    again = httpx.get(url, timeout=120)
    assert again.status_code == 200 and again.headers["x-cache"] == "MISS"  # re-rendered, not served torn
    assert again.content == first.content
    Image.open(io.BytesIO(again.content)).load()
    third = httpx.get(url, timeout=120)
    assert third.headers["x-cache"] == "HIT" and third.content == first.content


def test_disk_cache_survives_a_restart(disk_only, tmp_path):
    url = "/api/v1/landscapes/RO024/views/CAP209.png?width=200&height=100"
    first = httpx.get(disk_only.url + url, timeout=120)
    disk_only.stop()
    disk_only.start()
    again = httpx.get(disk_only.url + url, timeout=120)
    assert again.headers["x-cache"] == "HIT" and again.content == first.content


def test_render_timeout_is_503_with_retry_after_then_a_hit(tmp_path):
    s = Server(tmp_path, render_timeout_s=0.05).start()
    try:
        url = f"{s.url}/api/v1/landscapes/SE061/views/CAP209.jpg?width=1600&height=1200&yaw=321"
        r = httpx.get(url, timeout=60)
        assert r.status_code == 503 and int(r.headers["retry-after"]) >= 1
        assert r.json()["error"] == "Busy"
        for _ in range(100):  # the render went on and lands in the cache
            again = httpx.get(url, timeout=60)
            if again.status_code == 200:
                break
            import time
            time.sleep(0.2)
        assert again.status_code == 200  # the very render the 503 was about, waited for or cached
        Image.open(io.BytesIO(again.content)).load()
        assert httpx.get(url, timeout=60).headers["x-cache"] == "HIT"
    finally:
        s.stop()


def test_a_soap_view_still_rendering_is_a_server_fault_with_retry_after(tmp_path):
    s = Server(tmp_path, render_timeout_s=0.05).start()
    try:
        body = ('<?xml version="1.0" encoding="utf-8"?><soapenv:Envelope '
                'xmlns:soapenv="http://schemas.xmlsoap.org/soap/envelope/"><soapenv:Body>'
                '<tns:GetView xmlns:tns="urn:siat:landscapes"><tns:landscape>SE061</tns:landscape>'
                '<tns:yaw>123</tns:yaw><tns:width>1600</tns:width><tns:height>1200</tns:height>'
                '</tns:GetView></soapenv:Body></soapenv:Envelope>')
        r = httpx.post(f"{s.url}/soap", content=body.encode(), headers={"Content-Type": "text/xml"},
                       timeout=60)
        assert r.status_code == 500 and b"soap11env:Server" in r.content and b"still rendering" in r.content
        assert int(r.headers["retry-after"]) >= 1
    finally:
        s.stop()
