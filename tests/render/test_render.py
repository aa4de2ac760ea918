"""Perspective views checked as a viewer would look at them, on a real EGL context."""
from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from engine.errors import InputError, NotFoundError
from engine.render import RENDERER_VERSION, ViewParams, render_pixels, render_view

STYLES = ("realistic", "schematic")


def decode(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


@pytest.mark.parametrize("style", ["realistic"])
def test_view_is_a_landscape_under_a_sky(landscape, style):
    img = decode(render_view(landscape, "baseline", ViewParams(style=style, width=320, height=240)))
    assert img.shape == (240, 320, 3)
    assert img.std() > 10, "not a blank image"
    top, bottom = img[:20].reshape(-1, 3).mean(0), img[-60:].reshape(-1, 3).mean(0)
    assert top[2] > top[0] and top[2] > 150, f"top rows are sky blue, got {top}"
    assert np.abs(top - bottom).sum() > 60, "the bottom shows the terrain, not more sky"


def test_version_is_a_string():
    assert isinstance(RENDERER_VERSION, str) and RENDERER_VERSION
