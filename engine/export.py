"""The files of a landscape: one place that names its grid layers, for the CLI and the web.

Layers: ``dem`` (m, two decimals), ``baseline`` and each policy case (land-use codes),
``<policy>-changes`` (0 unchanged, else from * 10 + to), ``<scenario>-sub`` (sub-land-use
codes). Plus ``report.json`` and ``preview.png``.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .errors import NotFoundError
from .grids import Header, atomic_write, to_ascii, write_grid
from .landscape import Landscape


def header(ls: Landscape) -> Header:
    rows, cols = ls.shape
    return Header(cols, rows, ls.xll, ls.yll, ls.cellsize)


def layer_names(ls: Landscape) -> list[str]:
    names = ["dem"]
    for name, sc in ls.scenarios.items():
        names.append(name)
        if sc.changes is not None:
            names.append(f"{name}-changes")
    names += [f"{name}-sub" for name in ls.scenarios]
    return names


def layer(ls: Landscape, name: str) -> tuple[np.ndarray, int | None]:
    """(values, decimals) of a layer; decimals None for integer grids."""
    if name == "dem":
        return ls.dem, 2
    base, _, kind = name.partition("-")
    sc = ls.scenarios.get(base)
    if sc is not None:
        if kind == "":
            return sc.landuse, None
        if kind == "changes" and sc.changes is not None:
            return sc.changes, None
        if kind == "sub":
            return sc.sub, None
    raise NotFoundError(f"layer {name!r}: no such layer; layers are {', '.join(layer_names(ls))}", "layer")


def layer_ascii(ls: Landscape, name: str) -> str:
    values, decimals = layer(ls, name)
    return to_ascii(values, header(ls), decimals)


def report_json(ls: Landscape) -> str:
    return json.dumps(ls.report, indent=1, ensure_ascii=False, sort_keys=False) + "\n"


def write_all(ls: Landscape, out: str | os.PathLike, preview: bool = True) -> list[Path]:
    """Write every layer (with its .prj), report.json and preview.png into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in layer_names(ls):
        values, decimals = layer(ls, name)
        written.append(write_grid(out / f"{name}.asc", values, header(ls), decimals))
    atomic_write(out / "report.json", report_json(ls))
    written.append(out / "report.json")
    if preview:
        from .preview import render_preview
        atomic_write(out / "preview.png", render_preview(ls))
        written.append(out / "preview.png")
    return written
