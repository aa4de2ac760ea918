"""Fixtures of the ops tests: a real redis-server of our own on a free loopback port; a fresh
Debian 12 root (debootstrap) shared by the fresh-machine and image tests.

CI (.ci/run) installs Debian's redis-server and debootstrap; where one is missing, these tests
skip, except under CI=true, where that is a broken install step and fails. Where debootstrap
cannot run at all (not root, no network to the Debian mirror) they skip, saying why.
"""
from __future__ import annotations

import os
import time

import debian_root
import pytest
from ops_testing import REDIS_SERVER, ROOT, Redis

#: (test, phase, seconds) of the slow tests, printed at the end of the run
TIMINGS: list[tuple[str, str, float]] = []


@pytest.fixture
def redis(tmp_path):
    if REDIS_SERVER is None:
        message = "redis-server not found on PATH (apt-get install redis-server)"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    server = Redis(tmp_path / "redis").start()
    yield server
    server.stop()


@pytest.fixture(scope="session")
def debian_tarball():
    """A pristine debootstrap --variant=minbase bookworm root, as a tarball (cached)."""
    reason, missing_tool = debian_root.why_not()
    if reason:
        if missing_tool and os.environ.get("CI") == "true":
            pytest.fail(reason)
        pytest.skip(reason)
    t = time.monotonic()
    tarball = debian_root.pristine_tarball()
    TIMINGS.append(("debian_tarball", "debootstrap (or the cached tarball)", time.monotonic() - t))
    return tarball


@pytest.fixture
def timing(request):
    """timing(phase, seconds): reported in the run's summary (the fresh-machine and image tests)."""
    return lambda phase, seconds: TIMINGS.append((request.node.name, phase, seconds))


def pytest_terminal_summary(terminalreporter):
    if TIMINGS:
        terminalreporter.section("ops timings")
        for test, phase, seconds in TIMINGS:
            terminalreporter.write_line(f"{test}: {phase}: {seconds:.1f} s")


@pytest.fixture(scope="module")
def postgres():
    """A PostgreSQL server of our own (tests/specstore/specstore_testing.py), for the spec store."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "siat_specstore_testing", ROOT / "tests" / "specstore" / "specstore_testing.py")
    testing = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(testing)
    if testing.PG_BIN is None:
        message = "PostgreSQL's server not found (apt-get install postgresql)"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    server = testing.Postgres().start()
    yield server
    server.stop()
