"""The benchmark scripts fail with a sentence a user can act on, not a traceback."""
import os
import subprocess
import sys

from ops_testing import ROOT


def test_service_benchmark_says_install_wrk_where_it_is_missing(tmp_path):
    env = {**os.environ, "PATH": str(tmp_path)}  # an empty PATH: no wrk on it
    r = subprocess.run([sys.executable, "-m", "benchmarks.service"], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode != 0
    assert "install Debian's wrk" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not r.stdout  # before any server was started
