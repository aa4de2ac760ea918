"""A minimal Debian 12 root (debootstrap --variant=minbase bookworm) to try the project in as a
new user would: a fresh machine (tests/ops/test_fresh_machine.py) and the base of a locally
built image (tests/ops/test_image.py).

The root is made once and kept as a tarball under ~/.cache/siat-tests (rebuilt after a week,
so Debian's updates come in); each test unpacks its own copy. Commands run in it through
`unshare --mount` + `chroot`: /proc, /sys and /dev are mounted in a private mount namespace,
so nothing stays mounted once the command ends, whatever happens to the test.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import shlex
import shutil
import socket
import subprocess
import time
from pathlib import Path
from urllib.parse import urlsplit

from ops_testing import ROOT

MIRROR = os.environ.get("DEBIAN_MIRROR", "http://deb.debian.org/debian")
SUITE = "bookworm"
CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "siat-tests"
MAX_AGE_S = 7 * 24 * 3600
#: The apt sources of a Debian 12 install (debootstrap writes only the first).
SOURCES = f"""deb {MIRROR} {SUITE} main
deb {MIRROR} {SUITE}-updates main
deb http://security.debian.org/debian-security {SUITE}-security main
"""
#: A clean environment, as a login shell on the new machine has it.
ENV = {"PATH": "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin", "HOME": "/root",
       "LANG": "C.UTF-8", "TERM": "dumb"}


def why_not() -> tuple[str | None, bool]:
    """Why debootstrap cannot run here (None: it can), and whether that is a missing tool."""
    if os.geteuid() != 0:
        return "debootstrap and chroot need root", False
    for tool in ("debootstrap", "unshare", "chroot", "git"):
        if shutil.which(tool) is None:
            return f"{tool} not found (scripts/bootstrap.sh test installs debootstrap)", True
    if subprocess.run(["unshare", "--mount", "true"], capture_output=True).returncode != 0:
        return "no mount namespace for the chroot's /proc and /dev (needs CAP_SYS_ADMIN)", False
    host = urlsplit(MIRROR)
    try:
        socket.create_connection((host.hostname, host.port or 80), timeout=10).close()
    except OSError as e:
        return f"no network to the Debian mirror {MIRROR}: {e}", False
    return None, False


@contextlib.contextmanager
def cache_lock():
    """Held while something fills the shared caches (the tarball, apt's packages): test runs of
    several sessions on one machine take turns there instead of racing for apt's locks."""
    CACHE.mkdir(parents=True, exist_ok=True)
    with open(CACHE / ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def pristine_tarball() -> Path:
    """The cached tarball of a fresh minbase root, made with debootstrap when missing or old."""
    with cache_lock():
        return _pristine_tarball()


def _pristine_tarball() -> Path:
    tarball = CACHE / f"debian-{SUITE}-minbase.tar"
    if tarball.exists() and time.time() - tarball.stat().st_mtime < MAX_AGE_S:
        return tarball
    work = CACHE / f"debootstrap-{os.getpid()}"
    shutil.rmtree(work, ignore_errors=True)
    try:
        subprocess.run(["debootstrap", "--variant=minbase", SUITE, str(work), MIRROR], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=900)
        (work / "etc/apt/sources.list").write_text(SOURCES)
        shutil.rmtree(work / "var/cache/apt/archives", ignore_errors=True)
        (work / "var/cache/apt/archives/partial").mkdir(parents=True)
        partial = tarball.with_suffix(".tmp")
        subprocess.run(["tar", "-C", str(work), "--numeric-owner", "-cf", str(partial), "."], check=True)
        partial.rename(tarball)
    except subprocess.CalledProcessError as e:
        raise RuntimeError(f"{e.cmd[0]} failed: {(e.stderr or b'').decode()[-3000:]}") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return tarball


class Root:
    """One unpacked copy of the pristine root; `run`/`popen` execute commands in its chroot."""

    def __init__(self, path: Path, tarball: Path):
        self.path = path
        path.mkdir(parents=True)
        subprocess.run(["tar", "-C", str(path), "--numeric-owner", "-xf", str(tarball)], check=True)
        shutil.copy2("/etc/resolv.conf", path / "etc/resolv.conf")
        #: host folders bind-mounted in, {path in the root: host path}: caches kept between runs
        self.binds: dict[str, Path] = {}

    def copy_host_config(self) -> None:
        """The host's CA certificates and pip configuration, so installs behave as on the host."""
        for src in ("/etc/pip.conf", "/etc/xdg/pip", "/usr/local/share/ca-certificates",
                    "/etc/ssl/certs/ca-certificates.crt"):
            if os.path.exists(src):
                dest = self.path / src.lstrip("/")
                dest.parent.mkdir(parents=True, exist_ok=True)
                if os.path.isdir(src):
                    shutil.copytree(src, dest, dirs_exist_ok=True)
                else:
                    shutil.copy2(src, dest)

    def cache(self, inside: str, name: str) -> None:
        """Keep `inside` (e.g. apt's downloaded packages) in a host folder between runs."""
        host = CACHE / name
        host.mkdir(parents=True, exist_ok=True)
        (self.path / inside.lstrip("/")).mkdir(parents=True, exist_ok=True)
        self.binds[inside] = host

    def clone(self, dest: str) -> Path:
        """A clean clone of the repository's committed HEAD at `dest` in the root."""
        return clone(self.path / dest.lstrip("/"))

    def argv(self, command: list[str], user: str | None = None, cwd: str = "/") -> list[str]:
        r = shlex.quote(str(self.path))
        binds = [f"mount --bind {shlex.quote(str(host))} {r}{shlex.quote(inside)}"
                 for inside, host in self.binds.items()]
        userspec = f"--userspec={user} " if user else ""
        # outer sh: $0 is cwd, "$@" the command; the same two are handed to a sh inside the chroot
        inner = shlex.quote('cd "$0" && exec "$@"') + ' "$0" "$@"'
        return in_mount_namespace([*system_mounts(self.path), *binds,
                                   f"exec chroot {userspec}{r} /bin/sh -c {inner}"], cwd, *command)

    def run(self, command: list[str], *, env: dict | None = None, cwd: str = "/", timeout: float = 900):
        r = subprocess.run(self.argv(command, cwd=cwd), env={**ENV, **(env or {})}, capture_output=True,
                           text=True, timeout=timeout)
        if r.returncode != 0:
            out = (r.stdout + r.stderr)[-4000:]
            raise RuntimeError(f"in the chroot, {command} exited {r.returncode}: {out}")
        return r

    def popen(self, command: list[str], *, log: Path, env: dict | None = None, user: str | None = None,
              cwd: str = "/") -> subprocess.Popen:
        """Started in a session of its own: stop() ends it and every process it started."""
        return subprocess.Popen(self.argv(command, user, cwd), env={**ENV, **(env or {})},
                                stdout=log.open("ab"), stderr=subprocess.STDOUT, start_new_session=True)


def system_mounts(root: Path) -> list[str]:
    """Shell lines mounting /proc, /dev and /sys in `root`, as a container runtime gives them."""
    r = shlex.quote(str(root))
    return [f"mount -t proc proc {r}/proc", f"mount --rbind /dev {r}/dev", f"mount -t sysfs sys {r}/sys"]


def in_mount_namespace(lines: list[str], *args: str) -> list[str]:
    """argv running the shell `lines` (joined by &&; $0 and "$@" are `args`) in a private mount
    namespace: whatever they mount is gone when the last process in it ends."""
    return ["unshare", "--mount", "--propagation", "private", "--fork", "--kill-child",
            "sh", "-c", " && ".join(lines), *args]


def clone(target: Path) -> Path:
    """A clean clone of the repository's committed HEAD (not the working tree) at `target`."""
    target.parent.mkdir(parents=True, exist_ok=True)
    git = ["git", "-c", "advice.detachedHead=false"]
    subprocess.run([*git, "init", "-q", str(target)], check=True)
    subprocess.run([*git, "-C", str(target), "fetch", "-q", "--depth", "1", str(ROOT), "HEAD"], check=True)
    subprocess.run([*git, "-C", str(target), "checkout", "-q", "FETCH_HEAD"], check=True)
    return target


def stop(proc: subprocess.Popen, timeout: float = 40) -> int:
    """SIGTERM to the whole session (siat serve and its workers), SIGKILL after `timeout`."""
    if proc.poll() is None:
        os.killpg(proc.pid, 15)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait()
    return proc.returncode
