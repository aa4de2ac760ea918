"""Helpers of the ops tests: real `siat serve` processes and a real redis-server on loopback
ports, their JSON logs, and a check that every cached view is whole."""
from __future__ import annotations

import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
SIAT = [sys.executable, "-m", "app.cli"]
REDIS_SERVER = shutil.which("redis-server")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(check, timeout: float, what: str, proc: subprocess.Popen | None = None, log: Path | None = None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"{what}: process exited with {proc.returncode}: "
                               f"{log.read_text()[-3000:] if log else ''}")
        try:
            if check():
                return
        except (httpx.HTTPError, OSError):
            pass
        time.sleep(0.05)
    raise RuntimeError(f"{what}: not within {timeout:g} s")


class Redis:
    """A redis-server of our own, no persistence; stop/kill it and start it again on its port."""

    def __init__(self, directory: Path):
        self.directory = directory
        self.port = free_port()
        self.url = f"redis://127.0.0.1:{self.port}/0"
        self.proc: subprocess.Popen | None = None

    def start(self) -> Redis:
        self.directory.mkdir(parents=True, exist_ok=True)
        self.proc = subprocess.Popen(
            [REDIS_SERVER, "--port", str(self.port), "--bind", "127.0.0.1", "--dir", str(self.directory),
             "--save", "", "--appendonly", "no", "--loglevel", "warning"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_for(self.ping, 10, "redis-server", self.proc)
        return self

    def ping(self) -> bool:
        with socket.create_connection(("127.0.0.1", self.port), timeout=0.5) as s:
            s.sendall(b"PING\r\n")
            return s.recv(16).startswith(b"+PONG")

    def client(self):
        import redis
        return redis.Redis.from_url(self.url)

    def stop(self, sig=signal.SIGKILL) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(sig)
            self.proc.wait(10)


class App:
    """`siat serve` (or any command line) in its own process, JSON logs to a file."""

    def __init__(self, tmp: Path, *, workers: int = 1, cache_dir: Path | None = None, args=(), **env):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = tmp / f"serve-{self.port}.log"
        self.cache_dir = cache_dir or tmp / f"cache-{self.port}"
        self.args = [*SIAT, "serve", "--port", str(self.port), "--workers", str(workers), *args]
        self.env = {**os.environ, "SIAT_CACHE_DIR": str(self.cache_dir), "SIAT_LOG_JSON": "true",
                    # one spec store per test folder, as one per machine: its replicas share it
                    "SIAT_SPEC_DB_URL": f"sqlite:///{tmp}/specs.sqlite3",
                    **{f"SIAT_{k.upper()}": str(v) for k, v in env.items()}}
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 90) -> App:
        return self.launch().ready(timeout)

    def launch(self) -> App:
        self.proc = subprocess.Popen(self.args, cwd=ROOT, env=self.env, stdout=self.log.open("ab"),
                                     stderr=subprocess.STDOUT)
        return self

    def ready(self, timeout: float = 90) -> App:
        wait_for(lambda: httpx.get(f"{self.url}/readyz", timeout=2).status_code == 200, timeout,
                 f"siat serve on {self.port}", self.proc, self.log)
        return self

    def stop(self, timeout: float = 40) -> int:
        """SIGTERM, as docker stop and systemd send it; the exit status."""
        if self.proc is None:
            return 0
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode

    def workers(self) -> list[int]:
        """Pids of the uvicorn worker processes (children of the supervisor, not its helpers)."""
        out = []
        for pid in children(self.proc.pid):
            try:
                cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
            except FileNotFoundError:
                continue
            if b"spawn_main" in cmdline:
                out.append(pid)
        return out

    def lines(self) -> list[dict]:
        """The log, every line parsed as JSON (a line that isn't fails the test), but for
        the one plain banner `siat serve` prints for people at a terminal."""
        out = []
        for line in self.log.read_text().splitlines():
            if line.strip() and not line.startswith("siat: serving on "):
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError:
                    raise AssertionError(f"not a JSON log line: {line!r}") from None
        return out


def children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            found += [int(p) for p in (task / "children").read_text().split()]
        except FileNotFoundError:
            pass
    return found


def cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def decodes(data: bytes, size: tuple[int, int] | None = None) -> bool:
    """True if the bytes are a whole image (of `size`, if given)."""
    try:
        img = Image.open(io.BytesIO(data))
        img.load()
    except Exception:
        return False
    return size is None or img.size == size


def a_view(data: bytes, fmt: str, size: tuple[int, int]) -> str | None:
    """None if the bytes are a whole `fmt` image of `size` showing something (a landscape, not
    one flat colour or a blank frame); else what is wrong with them."""
    from PIL import ImageStat
    try:
        img = Image.open(io.BytesIO(data))
        img.load()
    except Exception as e:
        return f"not an image: {e}"
    if (img.format, img.size) != (fmt, size):
        return f"{img.format} {img.size}, not {fmt} {size}"
    grey = img.convert("L")
    spread = ImageStat.Stat(grey).stddev[0]
    colours = len(img.convert("RGB").quantize(64).getcolors())
    if spread < 8 or colours < 12:
        return f"a nearly flat image (grey std {spread:.1f}, {colours} of 64 colours)"
    return None


def cached_views(cache_dir: Path, redis_url: str | None = None) -> dict[str, bytes]:
    """Every entry of the disk view cache (and of Redis), read as the service reads it: an entry
    whose length or checksum is wrong comes back as None here (the service never serves it)."""
    from engine.cache import DiskStore, RedisStore
    entries: dict[str, bytes | None] = {}
    views = cache_dir / "views"
    if views.is_dir():
        disk = DiskStore(views, 1 << 40)
        for shard in views.iterdir():
            for f in shard.iterdir() if shard.is_dir() else ():
                if not f.name.startswith("."):
                    entries[f"disk:{f.name}"] = disk.get(f.name)
    if redis_url:
        store = RedisStore(redis_url)
        for raw in store._client.scan_iter(match=store.prefix + "*"):
            key = raw.decode().removeprefix(store.prefix)
            if not key.startswith("lock:"):
                entries[f"redis:{key}"] = store.get(key)
    return entries


#: Meanings of the settings whose Field has no description (app/settings.py).
_MEANINGS = {"port": "port siat serve binds", "log_level": "debug, info, warning or error"}


def settings_table() -> str:
    """The README's settings table, made from app.settings.Settings (so it cannot drift from it),
    plus SIAT_WORKERS, which `siat serve` reads. Print it: python tests/ops/ops_testing.py"""
    from app.settings import Settings
    rows = ["| variable | default | valid | meaning |", "|---|---|---|---|"]
    for name, field in Settings.model_fields.items():
        default = ("none" if field.default is None
                   else str(field.default).lower() if isinstance(field.default, bool)
                   else ",".join(field.default) if isinstance(field.default, list)
                   else str(field.default))
        bounds = []
        for m in field.metadata:
            for attr, sign in (("ge", ">="), ("gt", ">"), ("le", "<=")):
                if getattr(m, attr, None) is not None:
                    bounds.append(f"{sign} {getattr(m, attr)}")
        meaning = field.description or _MEANINGS.get(name, "(no description in app/settings.py)")
        rows.append(f"| `SIAT_{name.upper()}` | `{default}` | {', '.join(bounds)} | {meaning} |")
    rows.append("| `SIAT_WORKERS` | `1` (image: `2`) | >= 1 | "
                "worker processes of `siat serve` (its `--workers`) |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(settings_table())
