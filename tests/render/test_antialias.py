"""Anti-aliasing (on by default): edges take intermediate values about as often as in a 2x
supersampled render of the same view, nothing away from an edge changes, and antialias=false
gives the raw pixels."""
from __future__ import annotations

import numpy as np
import pytest

from benchmarks.edges import edge_shares
from engine.render import ViewParams, camera_for, render_pixels, render_view
from engine.render.pipeline import SCENES
from engine.render.plan import plan_view
from engine.render.styles import STYLES as STYLE

STYLES = ("realistic", "schematic")


@pytest.mark.parametrize("style", STYLES)
def test_edges_are_smoothed_about_as_supersampling_smooths_them(preset, style):
    scenario = preset.policies[-1]
    raw_params = ViewParams(style=style, width=480, height=360, antialias=False)
    raw = render_pixels(preset, scenario, raw_params)[0]
    smoothed = render_pixels(preset, scenario, raw_params.model_copy(update={"antialias": True}))[0]
    supersampled = render_pixels(preset, scenario,
                                 raw_params.model_copy(update={"width": 960, "height": 720}))[0]
    shares = edge_shares(raw, smoothed, supersampled)
    ss, got, before = shares["supersampled_2x"], shares["antialiased"], shares["raw"]
    assert before < 0.6 * ss, f"the measure tells aliased from smooth: {shares}"
    assert got >= 0.65 * ss, f"intermediate values along edges, near the supersampled share: {shares}"
    assert got >= before + 0.5 * (ss - before), f"at least half the gap closed: {shares}"


@pytest.mark.parametrize("style", STYLES)
def test_nothing_away_from_an_edge_changes(landscape, style):
    params = ViewParams(style=style, width=320, height=240, yaw=30, pitch=10, background="#88aacc",
                        format="png", antialias=False)   # a plain sky: flat areas in either style
    raw = render_pixels(landscape, "POLICY", params)[0].astype(int)
    smoothed = render_pixels(landscape, "POLICY",
                             params.model_copy(update={"antialias": True}))[0].astype(int)
    padded = np.pad(raw, ((1, 1), (1, 1), (0, 0)), mode="edge")
    flat = np.ones(raw.shape[:2], bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            flat &= (padded[1 + dy:1 + dy + 240, 1 + dx:1 + dx + 320] == raw).all(-1)
    assert flat.mean() > 0.2, "the view has flat areas to check"
    assert (smoothed[flat] == raw[flat]).all(), "a pixel whose neighbours all match it is left as it is"
    assert (smoothed[~flat] != raw[~flat]).any(-1).mean() > 0.3, "and edges do change"


def test_antialiasing_is_the_default_and_false_gives_the_raw_pixels(landscape):
    params = ViewParams(style="schematic", width=200, height=150, format="png")
    assert params.antialias is True
    default = render_view(landscape, "baseline", params)
    assert default == render_view(landscape, "baseline", params.model_copy(update={"antialias": True}))
    assert default != render_view(landscape, "baseline", params.model_copy(update={"antialias": False}))


@pytest.mark.parametrize("camera", [dict(), dict(yaw=140, pitch=15), dict(roll=25, pitch=18),
                                    dict(yaw=300, pitch=30, roll=-10)])
def test_above_the_ground_bounds_there_is_only_sky(landscape, camera):
    """The realistic pass smooths only below the horizon (plan.ground_bounds): every row above
    it must be bare sky (a plain background here, so that sky is one colour)."""
    params = ViewParams(style="realistic", width=320, height=240, background="#88aacc", antialias=False,
                        **camera)
    cam = camera_for(landscape, params)
    bounds = plan_view(SCENES.get(landscape, "POLICY"), cam, STYLE["realistic"]).ground_bounds
    raw = render_pixels(landscape, "POLICY", params)[0]
    above = raw[:params.height - bounds[3]]        # image rows top first, GL's rows bottom up
    assert (above == raw[0, 0]).all(), f"something drawn above the horizon bound {bounds}"
    if not camera.get("roll"):
        assert bounds[3] < params.height, "a level camera looking down has sky above its bound"
