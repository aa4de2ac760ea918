"""The GLSL sources (``shaders/``) and the programs made of them.

A source may ``#include other.glsl`` (a file of the same folder), expanded in place; an
include cycle is an error naming it, not a recursion without end. Each program's ``View``
block is bound to 0 and each sampler to its unit of TEXTURE_UNITS, the same in every program.
"""
from __future__ import annotations

import re
from collections.abc import Callable
from functools import cache
from importlib import resources

#: The folder of the .glsl files, beside this module.
FOLDER = "shaders"
#: The texture unit of each sampler, the same in every program.
TEXTURE_UNITS = {"u_heights": 0, "u_cells": 1, "u_surface": 2, "u_colour": 3, "u_aux": 4}

_INCLUDE = re.compile(r"^#include\s+(\S+)\s*$", re.M)


@cache
def shader_source(name: str, defines: tuple[str, ...] = ()) -> str:
    """A .glsl file of shaders/, its ``#include`` lines expanded, and a ``#define`` for each
    of ``defines`` after the ``#version`` line."""
    text = expand_includes(name, _read)
    if defines:
        lines = "".join(f"#define {d}\n" for d in defines)
        text = re.sub(r"^(#version[^\n]*\n)", lambda m: m.group(1) + lines, text, count=1, flags=re.M)
    return text


def expand_includes(name: str, read: Callable[[str], str], including: tuple[str, ...] = ()) -> str:
    """The source ``read(name)`` with each ``#include other`` line replaced by other's source,
    expanded in turn; ValueError naming the chain if a file includes itself, however deep."""
    if name in including:
        raise ValueError(f"shader include cycle: {' -> '.join((*including, name))}")
    return _INCLUDE.sub(lambda m: expand_includes(m.group(1), read, (*including, name)), read(name))


def _read(name: str) -> str:
    return resources.files(__package__).joinpath(FOLDER, name).read_text(encoding="utf-8")


def program(ctx, vertex: str, fragment: str, defines: tuple[str, ...] = ()):
    prog = ctx.program(vertex_shader=shader_source(vertex, defines),
                       fragment_shader=shader_source(fragment, defines))
    if "View" in prog:
        prog["View"].binding = 0
    for name, unit in TEXTURE_UNITS.items():
        if name in prog:
            prog[name].value = unit
    return prog
