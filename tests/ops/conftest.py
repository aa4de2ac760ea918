"""Fixtures of the ops tests: a real redis-server of our own on a free loopback port.

CI (.ci/run) installs Debian's redis-server; where it is missing, these tests skip, except
under CI=true, where that is a broken install step and fails.
"""
from __future__ import annotations

import os

import pytest

from ops_testing import REDIS_SERVER, Redis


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
