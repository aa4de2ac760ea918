"""Perspective views of a landscape: ``render_view(landscape, scenario, params) -> bytes``.

Two styles after the SENSOR report's renderers: ``realistic`` (the role of L-VIS: lit terrain,
fields, individual trees, houses, haze and sky) and ``schematic`` (the role of Lenné3D: an
illustration with flat colours and outlines, so that nobody over-reads invented detail).

The observer follows the OGC perspective-view services (deegree3 WPVS GetView); the camera
conventions are in :mod:`engine.render.camera`. All GL work runs on one render thread
(:mod:`engine.render.context`); scenes are built once per (landscape, scenario) and cached.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError, NotFoundError, RenderUnavailable
from ..landuse import BY_CODE, CHANGED_RGB
from . import context
from .camera import POI, Camera, ViewParams, make_camera, parse_hex_colour
from .encode import LegendEntry, encode

__all__ = ["RENDERER_VERSION", "ViewParams", "POI", "render_view", "render_pixels", "start", "stop"]

#: Part of every view's cache key: bump whenever the same input would give other bytes.
RENDERER_VERSION = "1"

#: Land uses covering less than this share of the cells in view stay out of the legend.
LEGEND_MIN_SHARE = 0.005

start = context.start
stop = context.stop


def _poi(landscape, params: ViewParams) -> np.ndarray | None:
    """The POI as given (z may be None -> resolved on the terrain), validated against the extent."""
    rows, cols = landscape.dem.shape
    width, height = cols * landscape.cellsize, rows * landscape.cellsize
    if params.poi is None:
        return np.array([width / 2, height / 2, np.nan])
    problems = []
    if not 0 <= params.poi.x <= width:
        problems.append(("poi.x", f"must be within 0..{width:g} m (landscape-local, from the western edge)"))
    if not 0 <= params.poi.y <= height:
        problems.append(("poi.y", f"must be within 0..{height:g} m (landscape-local, from the southern edge)"))
    if problems:
        raise InputError(problems)
    return np.array([params.poi.x, params.poi.y, np.nan if params.poi.z is None else params.poi.z])


def _legend(data, cam: Camera, highlight: bool, palette: dict[int, tuple]) -> list[LegendEntry]:
    """Land uses whose cells lie in view (occlusion ignored), largest share first."""
    step = max(1, int(np.ceil(np.sqrt(data.rows * data.cols / 65536))))
    r, c = np.mgrid[0:data.rows:step, 0:data.cols:step]
    x, y = (c + 0.5) * data.cellsize, (data.rows - r - 0.5) * data.cellsize
    px, py, depth = cam.project(np.c_[x.ravel(), y.ravel(), data.heights[r, c].ravel()])
    inside = (depth > 0) & (px >= 0) & (px < cam.width) & (py >= 0) & (py < cam.height)
    if not inside.any():
        return []
    codes = data.landuse[r, c].ravel()[inside]
    counts = np.bincount(codes, minlength=256)
    order = [int(k) for k in np.argsort(-counts, kind="stable") if counts[k] >= LEGEND_MIN_SHARE * inside.sum()]
    entries = [LegendEntry(BY_CODE[k].label, palette[k]) for k in order if k in BY_CODE]
    if highlight and data.changed[r, c].ravel()[inside].any():
        entries.append(LegendEntry("Changed from baseline", CHANGED_RGB))
    return entries


def render_pixels(landscape, scenario: str, params: ViewParams | dict) -> tuple[np.ndarray, list[LegendEntry]]:
    """The view as (height, width, 3) uint8 pixels, top row first, and its legend entries."""
    from . import realistic, schematic
    from .draw import Stage, lighting
    from .scene import build_scene

    params = ViewParams.parse(params)
    if scenario not in landscape.scenarios:
        raise NotFoundError(f"scenario {scenario!r} not found; this landscape has "
                            f"{', '.join(landscape.scenarios)}")
    poi = _poi(landscape, params)
    background = parse_hex_colour(params.background) if params.background else None
    style = realistic if params.style == "realistic" else schematic
    rows, cols = landscape.dem.shape
    extent = max(rows, cols) * landscape.cellsize

    def job(ctx, state):
        stage = state.get("stage")
        if stage is None:
            stage = state["stage"] = Stage(ctx)
        staged = stage.scene((landscape.key, scenario), lambda: build_scene(landscape, scenario))
        data = staged.data
        target = poi.copy()
        if np.isnan(target[2]):
            target[2] = data.height_at(target[0], target[1])
        cam = make_camera(params, target, extent, data.ground_at)
        light = lighting(params.datetime, landscape.lat, landscape.lon)
        pixels = style.render(stage, staged, cam, light, highlight=params.highlight, background=background)
        legend = _legend(data, cam, params.highlight, style.LEGEND_RGB) if params.legend else []
        return pixels, legend

    pixels, legend = context.run(job)
    if not pixels[::7, ::7].any():
        raise RenderUnavailable("OpenGL drew nothing (an all-black image); " + context.PACKAGES_HINT)
    return pixels, legend


def render_view(landscape, scenario: str, params: ViewParams | dict) -> bytes:
    """One perspective view, encoded as JPEG or PNG (``params.format``).

    NotFoundError for an unknown scenario, InputError (field, rule) for bad parameters,
    RenderUnavailable when OpenGL cannot start on this machine.
    """
    params = ViewParams.parse(params)
    pixels, legend = render_pixels(landscape, scenario, params)
    return encode(pixels, params.format, params.quality, legend if params.legend else None)
