"""Fixtures of the spec-store tests: both backends; PostgreSQL a real server of our own.

CI (.ci/run, through scripts/bootstrap.sh test) installs Debian's postgresql; where it is
missing the PostgreSQL cases skip, except under CI=true, where that is a broken install step.
"""
from __future__ import annotations

import os
import uuid

import pytest
from specstore_testing import PG_BIN, Postgres


@pytest.fixture(scope="module")
def postgres():
    if PG_BIN is None:
        message = "PostgreSQL's server not found (apt-get install postgresql)"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    server = Postgres().start()
    yield server
    server.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def store_url(request, tmp_path):
    """A URL of an empty store of each kind."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path}/specs.sqlite3"
    return request.getfixturevalue("postgres").create_db(f"t_{uuid.uuid4().hex[:12]}")
