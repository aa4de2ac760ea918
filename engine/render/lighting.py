"""The light of a view and the ``View`` uniform block every shader reads (common.glsl): made on
the caller's thread, handed to the GL thread as bytes."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..landuse import CHANGED_RGB
from .camera import MIN_SUN_ELEVATION, Camera, sun_position, sun_vector

#: Haze never hides the POI: the visibility (m) is at least this many times the view's distance.
HAZE_VIEW_DISTANCES = 3.0

#: Size of the View uniform block: two mat4 and fifteen vec4.
VIEW_BLOCK_BYTES = 4 * (2 * 16 + 15 * 4)


@dataclass(frozen=True)
class Lighting:
    sun: np.ndarray        # towards the sun, lighting elevation clamped
    strength: float        # 1 by day, less at dusk
    sun_rgb: tuple
    zenith: tuple
    horizon: tuple
    glow: float = 1.0      # the sun's disc and halo in the sky: 1 by day, 0 once it has set


def lerp(a: tuple, b: tuple, t: float) -> tuple:
    """a + (b - a) t, componentwise."""
    return tuple(float(x + (y - x) * t) for x, y in zip(a, b, strict=True))


def lighting(when: str, lat: float, lon: float) -> Lighting:
    """Sun and sky colours for the date, time and place: warmer and dimmer as the sun sinks."""
    azimuth, elevation = sun_position(when, lat, lon)
    low = float(np.clip((elevation - MIN_SUN_ELEVATION) / 20.0, 0.0, 1.0))   # 0 at dusk .. 1 high
    dusk = float(np.clip((MIN_SUN_ELEVATION - elevation) / 12.0, 0.0, 1.0))  # 0 day .. 1 night
    sun_rgb = lerp((1.0, 0.72, 0.48), (1.0, 0.96, 0.89), low)
    zenith = lerp(lerp((0.22, 0.33, 0.58), (0.27, 0.47, 0.78), low), (0.08, 0.11, 0.24), dusk)
    horizon = lerp(lerp((0.90, 0.74, 0.60), (0.74, 0.82, 0.90), low), (0.42, 0.36, 0.42), dusk)
    return Lighting(sun=sun_vector(azimuth, max(elevation, MIN_SUN_ELEVATION)),
                    strength=1.0 - 0.6 * dusk, sun_rgb=sun_rgb, zenith=zenith, horizon=horizon,
                    glow=float(np.clip(1.0 + elevation / 2.0, 0.0, 1.0)))  # gone 2 degrees below


def view_block(cam: Camera, light: Lighting, data, *, highlight: bool,
               background: tuple | None, visibility: float = 18000.0, ambient: float = 0.42) -> bytes:
    """The std140 ``View`` block of common.glsl: two mat4, then vec4s in its order."""
    vp = cam.view_projection
    values = [
        *vp.T.ravel(), *np.linalg.inv(vp).T.ravel(),
        *cam.eye, cam.focal_px,
        *light.sun, light.strength,
        *light.sun_rgb, ambient,
        *light.zenith, light.glow,
        # haze relative to the view as well: a distant or telephoto observer still sees the
        # landscape (through haze), not a wall of it
        *light.horizon, max(visibility, HAZE_VIEW_DISTANCES * float(np.linalg.norm(cam.poi - cam.eye))),
        data.rows, data.cols, data.cellsize, data.tree_line,
        cam.width, cam.height, 1 / cam.width, 1 / cam.height,
        *cam.right, 1.0 if highlight else 0.0,
        *cam.up, cam.near,
        *cam.forward, 1.0 if background is not None else 0.0,
        *(background or (0.0, 0.0, 0.0)), 1.0,
        *(v / 255 for v in CHANGED_RGB), 1.0,
        *(np.array(light.sun_rgb) * light.strength), 0.0,
        *((np.array(light.horizon) + np.array(light.zenith)) * 0.5 * ambient), 0.0,
        float(cam.right @ light.sun), float(cam.up @ light.sun), float(cam.forward @ light.sun), 0.0,
    ]
    block = np.array(values, np.float32).tobytes()
    assert len(block) == VIEW_BLOCK_BYTES
    return block
