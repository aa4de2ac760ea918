"""The README's first command on a fresh Debian 12 machine: a debootstrap --variant=minbase root
with nothing else installed, a clean clone of the committed HEAD in it, `./scripts/run` in its
chroot; then a grid (read with GDAL), a REST view and a SOAP view (zeep) from the URL it prints.

Slow (a first install: apt and pip in the root; apt's packages and pip's downloads are kept in
~/.cache/siat-tests between runs); its phases are printed in the run's "ops timings" summary.
"""
import re
import shutil
import time

import httpx
import numpy as np
import rasterio
import zeep
from debian_root import Root, cache_lock, stop
from ops_testing import ROOT, a_view, free_port, wait_for

README = (ROOT / "README.md").read_text()
CLONE = "/root/siat"


def first_command() -> list[str]:
    block = re.search(r"^```\n(.+?)\n```", README, re.M | re.S).group(1)
    return block.splitlines()[0].split()


def test_readme_first_command_on_a_fresh_debian_12(debian_tarball, tmp_path, timing):
    command = first_command()
    assert command == ["./scripts/run"]
    t = time.monotonic()
    root = Root(tmp_path / "root", debian_tarball)
    root.copy_host_config()
    root.cache("/var/cache/apt/archives", "apt-archives")
    root.cache("/root/.cache/pip", "pip")
    root.clone(CLONE)
    timing("unpack the root and clone", time.monotonic() - t)

    log = tmp_path / "run.log"
    port = free_port()  # the README's 8000 may be taken on this host; the chroot shares its network
    t = time.monotonic()
    with cache_lock():  # apt's packages are a cache shared with other test runs here
        proc = root.popen(command, log=log, env={"SIAT_PORT": str(port)}, cwd=CLONE)
        try:
            wait_for(lambda: "siat: serving on " in log.read_text(), 900, "./scripts/run's URL", proc, log)
        except BaseException:
            stop(proc)
            raise
    timing("./scripts/run: install to its URL", time.monotonic() - t)
    try:
        t = time.monotonic()
        url = re.search(r"siat: serving on (http://\S+)", log.read_text()).group(1)
        assert url == f"http://127.0.0.1:{port}"
        wait_for(lambda: httpx.get(f"{url}/readyz", timeout=5).status_code == 200, 300, "/readyz", proc, log)
        timing("./scripts/run: URL to ready (warm-up)", time.monotonic() - t)

        t = time.monotonic()
        with httpx.Client(base_url=url, timeout=120) as client:
            for ext in ("asc", "prj"):
                r = client.get(f"/api/v1/landscapes/DE14/grids/baseline.{ext}")
                assert r.status_code == 200, r.text
                (tmp_path / f"baseline.{ext}").write_bytes(r.content)
            with rasterio.open(tmp_path / "baseline.asc") as grid:
                assert grid.shape == (257, 257) and grid.crs.to_epsg() == 3035
                codes = np.unique(grid.read(1))
            assert set(codes) <= set(range(1, 10)) and len(codes) >= 4, codes

            r = client.get("/api/v1/landscapes/DE14/views/CAP209.jpg", params={"width": 480, "height": 360})
            assert r.status_code == 200, r.text
            assert r.headers["content-type"] == "image/jpeg"
            assert a_view(r.content, "JPEG", (480, 360)) is None, a_view(r.content, "JPEG", (480, 360))

        soap = zeep.Client(f"{url}/soap?wsdl")
        data = soap.service.GetView(landscape="SE061", scenario="baseline", style="schematic", width=400,
                                    height=300)
        assert a_view(data, "JPEG", (400, 300)) is None, a_view(data, "JPEG", (400, 300))
        timing("a grid, a REST view and a SOAP view", time.monotonic() - t)
    finally:
        status = stop(proc)
    assert status == 0, log.read_text()[-3000:]  # SIGTERM: a clean stop

    # a quiet first install: nothing before the URL but bootstrap's own progress line (no
    # setuptools deprecations, no debconf notes); pip's retries on a bad network are let pass
    before = log.read_text().split("siat: serving on ")[0].splitlines()
    noise = [line for line in before if not line.startswith("bootstrap: installing ")
             and not re.match(r"WARNING: Retrying \(", line)]
    assert noise == [], "\n".join(noise)
    shutil.rmtree(root.path)  # ~1 GB with its virtualenv; kept only where the test failed
