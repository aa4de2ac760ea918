"""The SIAT landscape engine: generator (3DLG), grids, renderer and cache. No web imports."""

#: Generator version: part of every landscape id and cache key. Bump when output bytes change.
__version__ = "0.5.0"
