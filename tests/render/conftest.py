"""Fixtures of the renderer tests."""
from __future__ import annotations

import pytest
from render_landscapes import make_landscape

from engine.landscape import Landscape


@pytest.fixture(scope="session")
def landscape() -> Landscape:
    return make_landscape()
