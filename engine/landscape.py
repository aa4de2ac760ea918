"""generate(spec) -> Landscape: the one entry point that ties terrain, suitability,
distribution and policy together.

Data flow: spec -> terrain (DEM) -> developing centres and characteristics -> baseline
distribution -> policy cases -> report. Grids and views are made from the Landscape.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .spec import CELLSIZE, LandscapeSpec


@dataclass
class Scenario:
    """One land-use map of a landscape: the baseline or a policy case."""
    name: str
    landuse: np.ndarray          # uint8 (rows, cols), codes of engine.landuse (1..9)
    sub: np.ndarray              # uint16 (rows, cols), sub-land-use codes (parent * 100 + i)
    changes: np.ndarray | None   # uint8, 0 unchanged else from * 10 + to; None for the baseline
    requested_cells: dict[str, int] = field(default_factory=dict)
    realized_cells: dict[str, int] = field(default_factory=dict)
    transitions: dict[str, dict[str, int]] | None = None


@dataclass
class Landscape:
    """A generated (or imported) landscape. Row 0 is the northern edge, column 0 the western.

    Cell (r, c) has its centre at x = xll + (c + 0.5) * cellsize,
    y = yll + (rows - r - 0.5) * cellsize, in ETRS89-LAEA (EPSG:3035) metres.
    """
    spec: LandscapeSpec
    key: str                     # stable id: hash of the normalised spec and the version
    dem: np.ndarray              # float32 (rows, cols), metres above sea level
    scenarios: dict[str, Scenario]   # "baseline" first, then the policy cases in spec order
    centres: np.ndarray          # int32 (k, 2): (row, col) of the developing centres
    xll: float
    yll: float
    lat: float                   # centre of the landscape, WGS84 degrees (for the sun)
    lon: float
    tree_line: float             # m
    cellsize: float = CELLSIZE
    report: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.dem.shape

    @property
    def baseline(self) -> Scenario:
        return self.scenarios["baseline"]

    @property
    def policies(self) -> list[str]:
        return [s for s in self.scenarios if s != "baseline"]
