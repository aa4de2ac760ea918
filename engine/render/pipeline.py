"""The path of one view: ``render_view(landscape, scenario, params) -> bytes``.

On the caller's thread: the observer resolved against the landscape (camera_for), the
scenario's scene (engine.render.scene, built once and kept), the view's plan (.plan), light and
uniform block (.lighting) and legend. Then one job on the render thread (.context): the style's
passes (.realistic, .schematic) upload what the GPU lacks, draw and read the pixels back. Then,
on the caller's thread again, the encoding (.encode).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, NotFoundError, RenderUnavailable
from ..landuse import BY_CODE, CHANGED_RGB
from . import context
from .camera import Camera, ViewParams, make_camera, parse_hex_colour
from .encode import LegendEntry, encode
from .lighting import lighting, view_block
from .meshes import APRON_LEVELLING_M
from .plan import View, plan_view
from .scene import ROAD_CELL, SceneCache
from .styles import STYLES
from .surface import bilinear

#: The legend's entry for roads (sub-land-use road_network).
ROAD_LABEL = "Roads"
#: Land uses covering less than this share of the cells in view stay out of the legend.
LEGEND_MIN_SHARE = 0.005

#: The prepared scenes of this process, shared by every thread that renders.
SCENES = SceneCache()


def _poi(landscape, params: ViewParams) -> np.ndarray:
    """The POI in landscape-local metres, validated against the extent; z on the terrain if not given."""
    rows, cols = landscape.dem.shape
    cs = landscape.cellsize
    width, height = cols * cs, rows * cs
    if params.poi is None:
        x, y, z = width / 2, height / 2, None
    else:
        x, y, z = params.poi.x, params.poi.y, params.poi.z
        problems = []
        if not 0 <= x <= width:
            problems.append(("poi.x", f"must be within 0..{width:g} m "
                                      "(landscape-local, from the western edge)"))
        if not 0 <= y <= height:
            problems.append(("poi.y", f"must be within 0..{height:g} m "
                                      "(landscape-local, from the southern edge)"))
        if problems:
            raise InputError(problems)
    if z is None:
        z = float(bilinear(landscape.dem, np.array([x]), np.array([y]), cs)[0])
    return np.array([x, y, z], float)


def camera_for(landscape, params: ViewParams | dict) -> Camera:
    """The observer of a view, resolved (no GL): for mapping pixels to the ground and back."""
    params = ViewParams.parse(params)
    dem = np.asarray(landscape.dem, np.float32)
    rows, cols = dem.shape
    cs = landscape.cellsize

    def ground_at(x: float, y: float) -> float:
        """Highest terrain within ~150 m of (x, y): the near plane must stay above it."""
        c, r = int(x // cs), int(rows - 1 - y // cs)
        if not (0 <= r < rows and 0 <= c < cols):
            return float(dem.max())
        return float(dem[max(r - 7, 0):r + 8, max(c - 7, 0):c + 8].max())

    mean = float(dem.mean())

    def terrain_at(x: float, y: float) -> float:
        """The terrain under (x, y): the highest of the cells around, so the eye clears a slope
        too; outside the landscape the apron's (scene.apron_mesh: the edge levelling off)."""
        c = int(np.clip(x // cs, 0, cols - 1))
        r = int(np.clip(rows - 1 - y // cs, 0, rows - 1))
        z = float(dem[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2].max())
        beyond = math.hypot(max(0.0, -x, x - cols * cs), max(0.0, -y, y - rows * cs))
        level = math.exp(-beyond / APRON_LEVELLING_M)
        return z * level + mean * (1 - level)

    return make_camera(params, _poi(landscape, params), max(rows, cols) * cs, ground_at, terrain_at)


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
    least = LEGEND_MIN_SHARE * inside.sum()
    order = [int(k) for k in np.argsort(-counts, kind="stable") if counts[k] >= least]
    entries = [LegendEntry(BY_CODE[k].label, palette[k]) for k in order if k in BY_CODE]
    if data.roads[r, c].ravel()[inside].any():  # thin, so listed whatever their share
        entries.append(LegendEntry(ROAD_LABEL, palette[ROAD_CELL]))
    if highlight and data.changed[r, c].ravel()[inside].any():
        entries.append(LegendEntry("Changed from baseline", CHANGED_RGB))
    return entries


def render_pixels(landscape, scenario: str,
                  params: ViewParams | dict) -> tuple[np.ndarray, list[LegendEntry]]:
    """The view as (height, width, 3) uint8 pixels, top row first, and its legend entries."""
    rgba, legend = _render_rgba(landscape, scenario, params)
    return rgba[..., :3], legend


def _render_rgba(landscape, scenario: str,
                 params: ViewParams | dict) -> tuple[np.ndarray, list[LegendEntry]]:
    """The view as read back: (height, width, 4) uint8, top row first, alpha unused.

    Everything up to the draw runs here, on the caller's thread (the store's render workers),
    beside the render thread: the observer, the scene (built once, numba without the GIL),
    the plan, the light and the legend. The render thread only uploads and draws."""
    params = ViewParams.parse(params)
    if scenario not in landscape.scenarios:
        raise NotFoundError(f"scenario {scenario!r} not found; this landscape has "
                            f"{', '.join(landscape.scenarios)}", "scenario")
    cam = camera_for(landscape, params)  # bad input is named first, EGL or not
    context.start()  # no EGL: RenderUnavailable now, before the scene's work (a no-op once it runs)
    style = STYLES[params.style]
    scene = SCENES.get(landscape, scenario)
    light = lighting(params.datetime, landscape.lat, landscape.lon)
    background = parse_hex_colour(params.background) if params.background else None
    block = view_block(cam, light, scene.data, highlight=params.highlight, background=background,
                       visibility=style.visibility)
    view = View(scene=scene, plan=plan_view(scene, cam, style), block=block,
                surface=scene.surface(light.sun), width=cam.width, height=cam.height, background=background,
                antialias=params.antialias)
    legend = _legend(scene.data, cam, params.highlight, style.legend_rgb) if params.legend else []
    draw = passes(params.style)

    def job(ctx, state):
        stage = state.get("stage")
        if stage is None:
            from .gpu import Stage
            stage = state["stage"] = Stage(ctx)
        return draw(stage, view)

    pixels = context.run(job)
    if not pixels[::7, ::7, :3].any():
        raise RenderUnavailable("OpenGL drew nothing (an all-black image); " + context.PACKAGES_HINT)
    return pixels, legend


def passes(style: str):
    """The style's ``render(stage, view)`` (GL thread), imported on first use: nothing before
    the first draw needs moderngl."""
    from . import realistic, schematic
    return realistic.render if style == "realistic" else schematic.render


def render_view(landscape, scenario: str, params: ViewParams | dict) -> bytes:
    """One perspective view, encoded as JPEG or PNG (``params.format``).

    NotFoundError for an unknown scenario, InputError (field, rule) for bad parameters,
    RenderUnavailable when OpenGL cannot start on this machine.
    """
    params = ViewParams.parse(params)
    pixels, legend = _render_rgba(landscape, scenario, params)
    return encode(pixels, params.format, params.quality, legend if params.legend else None)
