"""Class metrics of a land-use grid, after FRAGSTATS (McGarigal & Marks 1995), for generated
and real land cover alike: calibration (engine.calibrate), tests and benchmarks.

Patches are 8-connected cells of one class (FRAGSTATS' and landscapemetrics' default). Per
class, over the whole grid given (a window):

* ``patch_density``: patches per 100 ha (PD);
* ``mean_patch_ha``: mean patch area, ha (AREA_MN);
* ``edge_density``: m of edge to other classes per ha of grid (ED; the grid's border is not
  edge, FRAGSTATS' default);
* ``largest_patch_index``: the largest patch's share of the grid, % (LPI);
* ``shape_index``: mean over patches of perimeter / the least perimeter of that many cells
  (SHAPE_MN; 1 = as compact as a raster patch can be; the border counts as perimeter).

Every metric is per area or per length, so grids of other cell sizes compare; cell size still
shapes edges and the smallest patches, which is why calibration compares at one cell size.
A class with no cell has NaN metrics. Cells coded 0 (no data) belong to no class and are not
edge, but count in the area: give windows without them.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

METRICS = ("patch_density", "mean_patch_ha", "edge_density", "largest_patch_index", "shape_index")
_EIGHT = np.ones((3, 3), bool)


def min_perimeter(cells: np.ndarray) -> np.ndarray:
    """The least perimeter (in cell sides) of a raster patch of ``cells`` cells (FRAGSTATS)."""
    m = np.asarray(cells, np.int64)
    n = np.floor(np.sqrt(m)).astype(np.int64)
    n += (n + 1) * (n + 1) <= m   # floating-point guard
    n -= n * n > m
    return np.where(m == n * n, 4 * n, np.where(m <= n * (n + 1), 4 * n + 2, 4 * n + 4))


def _exposed_sides(mask: np.ndarray) -> np.ndarray:
    """Per cell of ``mask``: how many of its four sides face a cell outside it or the border."""
    padded = np.pad(mask, 1, constant_values=False)
    rows, cols = mask.shape
    out = np.zeros(mask.shape, np.int8)
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        out += ~padded[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
    return np.where(mask, out, 0)


def class_metrics(grid: np.ndarray, cellsize: float, codes) -> np.ndarray:
    """(len(codes), len(METRICS)) float64: the METRICS of each class code in ``grid``."""
    grid = np.asarray(grid)
    cell_ha = cellsize * cellsize / 1e4
    area_ha = grid.size * cell_ha
    data = grid != 0
    out = np.full((len(codes), len(METRICS)), np.nan)
    for i, code in enumerate(codes):
        mask = grid == code
        if not mask.any():
            continue
        labels, n = ndimage.label(mask, structure=_EIGHT)
        cells = np.bincount(labels.ravel(), minlength=n + 1)[1:]
        perimeter = np.bincount(labels.ravel(), weights=_exposed_sides(mask).ravel(), minlength=n + 1)[1:]
        # edge: sides facing a cell of another class (not the border, not no-data)
        other = data & ~mask
        facing = sum(np.count_nonzero(mask[a] & other[b]) for a, b in _PAIRS)
        out[i] = (n / area_ha * 100.0, cells.mean() * cell_ha, facing * cellsize / area_ha,
                  cells.max() / grid.size * 100.0, float(np.mean(perimeter / min_perimeter(cells))))
    return out


#: Slices of the two cells of every horizontal and vertical pair of neighbours, both ways.
_PAIRS = ((np.s_[:, :-1], np.s_[:, 1:]), (np.s_[:, 1:], np.s_[:, :-1]),
          (np.s_[:-1, :], np.s_[1:, :]), (np.s_[1:, :], np.s_[:-1, :]))


def as_dict(values: np.ndarray, codes, names: dict[int, str] | None = None) -> dict[str, dict[str, float]]:
    """class_metrics' array as {class: {metric: value}} (classes named by ``names``), NaN left out."""
    out = {}
    for code, row in zip(codes, values):
        if not np.isnan(row).all():
            out[(names or {}).get(code, str(code))] = {m: round(float(v), 4) for m, v in zip(METRICS, row)}
    return out


def diagonal_bias(grid: np.ndarray, codes) -> float:
    """Same-class neighbours along the NW-SE diagonal over those along the NE-SW one, for cells
    of ``codes``: 1 where patches have no preferred direction (real land cover: 0.98-1.02 in
    the NLCD windows). A diagnostic of the generator, not one of the calibrated METRICS."""
    grid = np.asarray(grid)
    mine = np.isin(grid, list(codes))
    se = np.count_nonzero(mine[:-1, :-1] & (grid[:-1, :-1] == grid[1:, 1:]))
    sw = np.count_nonzero(mine[:-1, 1:] & (grid[:-1, 1:] == grid[1:, :-1]))
    return se / sw if sw else float("nan")
