"""Helpers of the spec-store tests: a real PostgreSQL server of our own (Debian's postgresql
package: initdb + postgres on a free loopback port, in a temporary folder), and writer
processes to kill."""
from __future__ import annotations

import glob
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _bindir() -> Path | None:
    """The newest installed server's programs (Debian keeps them off PATH, per major version)."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/postgres"), key=lambda p: int(p.split("/")[4]))
    if found:
        return Path(found[-1]).parent
    on_path = shutil.which("postgres")
    return Path(on_path).parent if on_path else None


PG_BIN = _bindir()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Postgres:
    """initdb + postgres in a folder of its own, trust authentication on loopback only. As root
    it runs as the `postgres` user (PostgreSQL refuses to run as root)."""

    def __init__(self):
        self.directory = Path(tempfile.mkdtemp(prefix="siat-pg-"))  # not under pytest's 0700 root tmp
        self.data = self.directory / "data"
        self.port = free_port()
        self.user = pwd.getpwnam("postgres") if os.geteuid() == 0 else None
        if self.user:
            os.chown(self.directory, self.user.pw_uid, self.user.pw_gid)
        self.proc: subprocess.Popen | None = None
        self._run([str(PG_BIN / "initdb"), "-D", str(self.data), "-U", "siat", "--auth=trust", "--no-sync",
                   "-E", "UTF8", "--locale=C"])

    def url(self, db: str = "postgres") -> str:
        return f"postgresql://siat@127.0.0.1:{self.port}/{db}"

    def _run(self, argv):
        subprocess.run(argv, check=True, capture_output=True, **self._as_user())

    def _as_user(self) -> dict:
        return {"user": self.user.pw_uid, "group": self.user.pw_gid, "extra_groups": []} if self.user else {}

    def start(self) -> Postgres:
        log = (self.directory / "postgres.log").open("ab")
        self.proc = subprocess.Popen(
            [str(PG_BIN / "postgres"), "-D", str(self.data), "-p", str(self.port), "-k", str(self.directory),
             "-c", "listen_addresses=127.0.0.1"],
            stdout=log, stderr=subprocess.STDOUT, **self._as_user())
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"postgres exited {self.proc.returncode}: "
                                   f"{(self.directory / 'postgres.log').read_text()[-2000:]}")
            try:
                import psycopg
                psycopg.connect(self.url(), connect_timeout=1).close()
                return self
            except Exception:
                time.sleep(0.1)
        raise RuntimeError("postgres: not ready within 30 s")

    def create_db(self, name: str) -> str:
        import psycopg
        with psycopg.connect(self.url(), autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def kill(self) -> None:
        """SIGKILL the postmaster and every backend at once, as an OOM kill or a lost pod does;
        start() again recovers from the WAL."""
        if self.proc is None or self.proc.poll() is not None:
            return
        pids = [self.proc.pid, *children(self.proc.pid)]
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait(30)
        deadline = time.monotonic() + 30
        while any(alive(pid) for pid in pids) and time.monotonic() < deadline:
            time.sleep(0.05)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # fast shutdown
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        shutil.rmtree(self.directory, ignore_errors=True)


def children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        out += [int(c) for c in task.read_text().split()]
    return out


def alive(pid: int) -> bool:
    """Running (a zombie nobody reaped yet counts as gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z"
    except FileNotFoundError:
        return False


def writer(url: str, prefix: str, count: int, *, go: Path | None = None) -> subprocess.Popen:
    """A process putting `count` specs (ids prefix-0 ...) into the store at `url`, printing each
    id once its put has returned; it waits for the file `go` first, if given."""
    argv = [sys.executable, str(HERE / "_writer.py"), url, prefix, str(count), str(go or "")]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def spec_bytes(ident: str) -> bytes:
    """The bytes a writer stores under `ident`: its own, varying in length, not valid UTF-8."""
    seed = sum(ident.encode()) % 251
    return ident.encode() + b"\x00\xff" + bytes((seed + i) % 256 for i in range(200 + seed * 13))
