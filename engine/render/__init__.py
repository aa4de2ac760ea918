"""Perspective views of a landscape: ``render_view(landscape, scenario, params) -> bytes``.

Two styles after the SENSOR report's renderers: ``realistic`` (the role of L-VIS: lit terrain,
fields, individual trees, houses, haze and sky) and ``schematic`` (the role of Lenné3D: an
illustration with flat colours and outlines, so that nobody over-reads invented detail).

The observer follows the OGC perspective-view services (deegree3 WPVS GetView); the camera
conventions are in :mod:`engine.render.camera`. docs/architecture.md maps the modules: what
runs anywhere (the scene and the view's plan, numpy and numba) and what runs on the one render
thread that owns the GL context (GPU resources and drawing).
"""
from __future__ import annotations

from .camera import POI, Camera, ViewParams
from .context import identity as renderer_identity
from .context import start, stop
from .pipeline import camera_for, render_pixels, render_view

#: Part of every view's cache key: bump whenever the same input would give other bytes.
RENDERER_VERSION = "11"

__all__ = ["RENDERER_VERSION", "ViewParams", "POI", "Camera", "camera_for", "render_view", "render_pixels",
           "renderer_identity", "start", "stop"]
