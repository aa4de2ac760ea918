"""Fixtures of the renderer tests: the synthetic landscape and the generated presets."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest
from render_landscapes import make_landscape

from engine.landscape import Landscape

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # tests/: the shared presets helper
from landscapes import PRESETS, preset_landscape


@pytest.fixture(scope="session")
def landscape() -> Landscape:
    return make_landscape()


@pytest.fixture(params=PRESETS)
def preset(request) -> Landscape:
    return preset_landscape(request.param)
