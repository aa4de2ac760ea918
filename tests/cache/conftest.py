"""Fixtures for the cache tests: a real redis-server of our own on a free loopback port."""
from __future__ import annotations

import pytest
from cache_testing import REDIS_SERVER, RedisServer


@pytest.fixture
def redis_server(tmp_path):
    if REDIS_SERVER is None:
        pytest.skip("redis-server binary not found on PATH (apt-get install redis-server)")
    server = RedisServer(tmp_path / "redis")
    server.start()
    yield server
    server.kill()
