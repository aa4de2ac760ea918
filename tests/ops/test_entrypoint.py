"""docker/entrypoint.sh run directly on this machine, as the image runs it (its `python` first on
PATH, the repository as the installed package)."""
import os
import signal
import subprocess
import sys
from pathlib import Path

import httpx
from ops_testing import ROOT, free_port, wait_for

ENTRYPOINT = str(ROOT / "docker" / "entrypoint.sh")


def env(tmp: Path, **more) -> dict:
    return {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}",
            "SIAT_CACHE_DIR": str(tmp / "cache"), "SIAT_SPEC_DB_URL": f"sqlite:///{tmp}/specs.sqlite3",
            "SIAT_LOG_JSON": "true", **more}


def run(tmp, *args, **more):
    return subprocess.run([ENTRYPOINT, *args], cwd=ROOT, env=env(tmp, **more), capture_output=True, text=True,
                          timeout=300)


def test_serve_healthcheck_and_sigterm(tmp_path):
    port = free_port()
    log = tmp_path / "serve.log"
    proc = subprocess.Popen([ENTRYPOINT, "serve"], cwd=ROOT, stdout=log.open("wb"), stderr=subprocess.STDOUT,
                            env=env(tmp_path, SIAT_PORT=str(port), SIAT_WORKERS="2", SIAT_HOST="127.0.0.1"))
    try:
        wait_for(lambda: httpx.get(f"http://127.0.0.1:{port}/readyz").status_code == 200,
                 90, "serve", proc, log)
        assert b"app.cli" in Path(f"/proc/{proc.pid}/cmdline").read_bytes()  # exec'd: siat gets the signals
        assert run(tmp_path, "healthcheck", SIAT_PORT=str(port)).returncode == 0
        assert (tmp_path / "cache" / "views").is_dir()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(40) == 0
    down = run(tmp_path, "healthcheck", SIAT_PORT=str(port))
    assert (down.returncode == 1 and f"127.0.0.1:{port}/healthz" in down.stderr
            and "Traceback" not in down.stderr)


def test_warm_as_a_one_off(tmp_path):
    r = run(tmp_path, "warm", "--regions", "MT00", "--scenarios", "baseline", "--styles", "schematic",
            "--yaws", "0", "--sizes", "64x48")
    assert r.returncode == 0, r.stderr
    assert "warm: 1 views (1 rendered, 0 already cached)" in r.stdout


def test_unwritable_cache_dir_is_one_clear_line(tmp_path):
    (tmp_path / "file").write_text("not a directory")
    for cmd in ("serve", "warm"):
        r = run(tmp_path, cmd, SIAT_CACHE_DIR=str(tmp_path / "file" / "cache"))
        assert r.returncode == 73
        assert r.stderr.strip() == (f"siat-entrypoint: SIAT_CACHE_DIR={tmp_path}/file/cache is not writable "
                                    f"by uid {os.getuid()}: mount a volume it may write, "
                                    "or set SIAT_CACHE_DIR")


def test_options_go_to_serve_other_commands_through(tmp_path):
    help_ = run(tmp_path, "--help")
    assert help_.returncode == 0 and "Usage:" in help_.stdout and "serve" in help_.stdout
    gen = run(tmp_path, "generate", "--region", "MT00", "--n", "5", "--out", str(tmp_path / "out"))
    assert gen.returncode == 0 and (tmp_path / "out" / "baseline.asc").exists()
    bad = run(tmp_path, "generate", "--region", "NOPE", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "unknown preset 'NOPE'" in bad.stderr and "Traceback" not in bad.stderr
    other = run(tmp_path, "sh", "-c", "echo $SIAT_CACHE_DIR")
    assert other.returncode == 0 and other.stdout.strip() == str(tmp_path / "cache")
