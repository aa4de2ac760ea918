"""Fixtures shared by every test folder (helpers to import live in tests/landscapes.py)."""
import pytest
from landscapes import PRESETS, preset_landscape


@pytest.fixture(params=PRESETS)
def preset(request):
    """Each preset landscape in turn, generated once per session."""
    return preset_landscape(request.param)
