"""The container image, built and run as a container runtime would run it, without a Docker engine.

A local Debian 12 base (the debootstrap root with Debian's python3 and python3-venv: registry
images cannot be pulled here) stands in for python:3.11-slim through the Dockerfile's BASE
argument; `podman build --isolation=chroot` builds docker/Dockerfile from a clean clone; the
image's ENTRYPOINT and CMD then run with its Env, WorkingDir and User in a chroot of the image
(`podman image mount`, with a writable overlay on top, as a container's layer), and its
HEALTHCHECK command runs inside that running "container" (nsenter into its mount namespace and
root, as `docker exec` does). Every podman call and every mount lives in a private mount
namespace (unshare), so nothing stays mounted after the test.
"""
import json
import os
import re
import shlex
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import httpx
import pytest
from debian_root import ENV, Root, cache_lock, clone, in_mount_namespace, stop, system_mounts
from ops_testing import a_view, children, free_port, wait_for

BASE = "localhost/siat-test-base:bookworm"
IMAGE = "localhost/siat-landscapes:test"


class Podman:
    """podman with storage of its own (under the test's folder), each call in a private mount
    namespace."""

    def __init__(self, directory: Path):
        self.directory = directory
        self.args = ["podman", "--root", str(directory / "root"), "--runroot", str(directory / "run"),
                     "--storage-driver", "overlay", "--events-backend", "none",
                     "--cgroup-manager", "cgroupfs"]

    def command(self, *args: str) -> str:
        return shlex.join([*self.args, *args])

    def __call__(self, *args: str, timeout: float = 900) -> str:
        r = subprocess.run(["unshare", "--mount", "--propagation", "private", *self.args, *args],
                           capture_output=True, text=True, timeout=timeout)
        if r.returncode != 0:
            out = (r.stdout + r.stderr)[-5000:]
            raise RuntimeError(f"podman {' '.join(args)} exited {r.returncode}: {out}")
        return r.stdout


@pytest.fixture
def podman():
    if shutil.which("podman") is None:
        message = "podman not found (scripts/bootstrap.sh test installs it)"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    p = Podman(Path(tempfile.mkdtemp(prefix="siat-podman-")))  # short: podman's runroot is <= 50 chars
    yield p
    shutil.rmtree(p.directory, ignore_errors=True)  # a built image is ~1.5 GB; nothing is mounted


def local_base(tarball: Path, work: Path, podman: Podman) -> None:
    """A Debian 12 base with Python 3.11 and its venv module: what the Dockerfile asks of BASE."""
    root = Root(work / "base", tarball)
    root.copy_host_config()  # CA bundle and pip configuration: the build's pip behaves as the host's
    root.cache("/var/cache/apt/archives", "apt-archives")
    apt = {"DEBIAN_FRONTEND": "noninteractive", "DEBCONF_NOWARNINGS": "yes"}
    with cache_lock():  # apt's packages are a cache shared with other test runs here
        root.run(["apt-get", "update", "-qq"], env=apt)
        root.run(["apt-get", "install", "-y", "-qq", "--no-install-recommends", "python3", "python3-venv",
                  "ca-certificates"], env=apt)
    shutil.rmtree(root.path / "var/lib/apt/lists")
    (root.path / "var/lib/apt/lists/partial").mkdir(parents=True)
    tar = work / "base.tar"
    subprocess.run(["tar", "-C", str(root.path), "--numeric-owner", "-cf", str(tar), "."], check=True)
    shutil.rmtree(root.path)
    podman("import", "--change", 'CMD ["python3"]', str(tar), BASE)
    tar.unlink()


def test_image_builds_and_serves_as_its_non_root_user(debian_tarball, tmp_path, podman, timing):
    t = time.monotonic()
    local_base(debian_tarball, tmp_path, podman)
    timing("a local Debian 12 base (debootstrap root + python3)", time.monotonic() - t)

    t = time.monotonic()
    context = clone(tmp_path / "context")
    podman("build", "--isolation=chroot", "--format", "docker", "--build-arg", f"BASE={BASE}",
           "--ignorefile", str(context / "docker/Dockerfile.dockerignore"),
           "-f", str(context / "docker/Dockerfile"), "-t", IMAGE, str(context), timeout=1500)
    timing("podman build docker/Dockerfile", time.monotonic() - t)
    image = json.loads(podman("image", "inspect", IMAGE))[0]
    config = image["Config"]

    # as the image says to run it: its user, environment, working directory, entrypoint, command
    user = config["User"]
    uid, _, gid = user.partition(":")
    assert uid.isdigit() and int(uid) != 0 and gid.isdigit(), user
    port = free_port()  # the image's 8000 may be taken here: the "container" shares the host's network
    env = dict(e.split("=", 1) for e in config["Env"]) | {"SIAT_PORT": str(port), "SIAT_HOST": "127.0.0.1"}
    command = config["Entrypoint"] + config["Cmd"]
    assert command == ["siat-entrypoint", "serve"]

    layer = tmp_path / "layer"
    for d in ("upper", "work", "rootfs"):
        (layer / d).mkdir(parents=True)
    rootfs = layer / "rootfs"
    settings = " ".join(shlex.quote(f"{k}={v}") for k, v in env.items())
    argv = in_mount_namespace([
        f"lower=$({podman.command('image', 'mount', IMAGE)})",
        f"mount -t overlay overlay -o lowerdir=$lower,upperdir={layer}/upper,workdir={layer}/work {rootfs}",
        *system_mounts(rootfs),
        f"exec chroot --userspec={user} {rootfs} env -i -C {shlex.quote(config['WorkingDir'])} {settings} "
        + shlex.join(command),
    ])
    log = tmp_path / "container.log"
    url = f"http://127.0.0.1:{port}"
    t = time.monotonic()
    proc = subprocess.Popen(argv, env=ENV, stdout=log.open("ab"), stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        wait_for(lambda: httpx.get(f"{url}/readyz", timeout=5).status_code == 200, 300, "the image's /readyz",
                 proc, log)
        timing("the image's entrypoint: start to ready", time.monotonic() - t)
        t = time.monotonic()
        with httpx.Client(base_url=url, timeout=120) as client:
            assert client.get("/healthz").status_code == 200
            r = client.get("/api/v1/landscapes/MT00/grids/baseline.asc")
            assert r.status_code == 200 and r.text.startswith("ncols 257\nnrows 257\n"), r.text[:200]
            r = client.get("/api/v1/landscapes/DE14/views/CAP219.jpg", params={"width": 320, "height": 240})
            assert r.status_code == 200, r.text
            assert a_view(r.content, "JPEG", (320, 240)) is None, a_view(r.content, "JPEG", (320, 240))
            workers = {line["pid"] for line in map(json.loads, re.findall(r"^\{.*\}$", log.read_text(), re.M))
                       if line.get("msg") == "request"}

        # every process of the service runs as the image's user
        server = children(proc.pid)[0]
        for pid in {server, *children(server), *workers}:
            uids = re.search(r"^Uid:\s+(.+)$", Path(f"/proc/{pid}/status").read_text(), re.M).group(1).split()
            assert set(uids) == {uid}, (pid, uids)

        # the HEALTHCHECK, inside the running container: passes; against a port nobody serves: fails
        health = image["Healthcheck"]["Test"]  # kept in the docker-format config; podman shows it here
        assert health[0] == "CMD", health

        def healthcheck(**extra) -> subprocess.CompletedProcess:
            exec_env = [f"{k}={v}" for k, v in (env | extra).items()]
            argv = ["nsenter", "-t", str(server), "-m", "-r", "-w", "-S", uid, "-G", gid,
                    "env", "-i", *exec_env, *health[1:]]
            return subprocess.run(argv, capture_output=True, text=True, timeout=30)

        r = healthcheck()
        assert r.returncode == 0, r.stdout + r.stderr
        r = healthcheck(SIAT_PORT=str(free_port()))
        assert r.returncode == 1 and "healthz" in r.stderr, r.stdout + r.stderr
        timing("healthz, readyz, a grid, a view, the healthcheck", time.monotonic() - t)
    finally:
        status = stop(proc)
    assert status == 0, log.read_text()[-3000:]
    shutil.rmtree(layer, ignore_errors=True)
