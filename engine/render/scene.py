"""The CPU half of a scene: what the GPU needs to draw one scenario of a landscape, as numpy
arrays, built once (on any thread) and reused by every view of it.

* Terrain: the heights with lakes flat and rivers down their valleys, a normal map (relief per
  pixel whatever the mesh detail), and one cell texture (land use, the sub-land-use shown,
  parcel boundaries, changed flag, distance to the patch edge): :mod:`.surface`,
  :mod:`.parcels`.
* Instances: every tree, bush and building, sorted for per-tile draws: :mod:`.instances`.
* Per tile of TILE x TILE cells, a box around its terrain and instances, for culling.

The numba kernels behind it are written for speed but give exactly what the numpy they replaced
gave (the scene, and so the images, are the same byte for byte).
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..flight import SingleFlight
from ..landuse import CODES, ROAD_CODE
from .instances import FLAT_ROOFS_SOUTH_OF, ROAD_CELL, TILE, place_instances
from .meshes import TerrainMesh, apron_mesh, terrain_mesh
from .parcels import parcels
from .surface import edge_distance, level_water, normal_map, sun_shadows

#: ROAD_CELL (instances.py): the cell texture's land use of a road cell (sub-land-use
#: ROAD_CODE); the shaders draw its carriageway (realistic_terrain, schematic_terrain), no
#: parcel, tree or house stands on it.
#: Directions of a road cell's links to its neighbours, bit i for (row, col) offset ROAD_DIRS[i]:
#: E, NE, N, NW, W, SW, S, SE (row 0 is north), as the shaders read them.
ROAD_DIRS = ((0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1))

#: Terrain chunk variants (bits): a chunk with water, one reaching the tree line.
TERRAIN_WATER, TERRAIN_ALPINE = 1, 2
#: Shadow maps (one per sun direction) kept per scene, on the CPU and on the GPU.
SHADOW_CACHE = 4
#: Scenes (landscape, scenario) kept prepared, on the CPU and on the GPU.
SCENE_CACHE = 4


@dataclass
class SceneData:
    """CPU side of a scene: everything numpy, nothing GL."""
    rows: int
    cols: int
    cellsize: float
    heights: np.ndarray      # float32 (rows, cols), water levelled
    normals: np.ndarray      # uint8 (rows, cols, 4): normal x, y (see normal_map)
    cells: np.ndarray        # uint8 (rows, cols, 4): land use | changed << 7, sub-land-use shown,
                             # parcel bits (see parcels()), distance to the patch edge (at most
                             # 15) | road corners << 4 (see road_corners); a road cell: ROAD_CELL,
                             # its verge's land use, its links (see road_cells), the same
    instances: np.ndarray    # float32 (n, INSTANCE_FLOATS), sorted by (group, tile, rank)
    ranges: np.ndarray       # int64 (groups, tiles, 2): first instance and count
    tile_max_height: np.ndarray  # float32 (groups, tiles): tallest instance (LOD choice)
    tile_boxes: np.ndarray   # float32 (tiles, 6): xmin, ymin, zmin, xmax, ymax, zmax
    landuse: np.ndarray      # uint8 (rows, cols), as given
    roads: np.ndarray        # bool (rows, cols): road cells
    changed: np.ndarray      # bool (rows, cols)
    tree_line: float


def build_scene(landscape, scenario: str) -> SceneData:
    """Everything a view of this scenario needs, as numpy arrays (no GL)."""
    sc = landscape.scenarios[scenario]
    landuse = np.ascontiguousarray(sc.landuse, np.uint8)
    sub = np.ascontiguousarray(sc.sub, np.uint16)
    rows, cols = landuse.shape
    cs = float(landscape.cellsize)
    seed = int(landscape.spec.seed)
    water = getattr(landscape, "water", None)   # the generator's lakes lie level already
    heights = level_water(np.asarray(landscape.dem, np.float32), landuse, cs,
                          None if water is None else water.lakes > 0)
    changed = np.zeros((rows, cols), bool) if sc.changes is None else np.asarray(sc.changes) != 0
    roads = sub == ROAD_CODE
    drawn = np.where(roads, np.uint8(ROAD_CELL), landuse)   # roads apart: no parcels, trees, houses
    edge = edge_distance(drawn)

    cells = np.empty((rows, cols, 4), np.uint8)
    shown, bits = parcels(drawn, np.where(sub // 100 == landuse, sub % 100, 0), seed)
    corners = np.zeros((rows, cols), np.uint8)
    if roads.any():
        verge, links = road_cells(drawn, roads)
        shown, bits = np.where(roads, verge, shown), np.where(roads, links, bits)
        corners = road_corners(links)
    cells[..., 0] = drawn | (changed.astype(np.uint8) << 7)
    cells[..., 1] = shown
    cells[..., 2] = bits
    cells[..., 3] = np.minimum(edge, 15) | (corners << 4)

    instances, ranges, tallest = place_instances(
        drawn, sub, edge, heights, changed, seed=seed, cellsize=cs, tree_line=float(landscape.tree_line),
        flat_roofs=landscape.lat < FLAT_ROOFS_SOUTH_OF)

    # tile boxes: terrain range plus the tallest instance
    tr, tc = (rows + TILE - 1) // TILE, (cols + TILE - 1) // TILE
    pad_r, pad_c = tr * TILE - rows, tc * TILE - cols
    hp = np.pad(heights, ((0, pad_r), (0, pad_c)), mode="edge").reshape(tr, TILE, tc, TILE)
    zmin, zmax = hp.min(axis=(1, 3)).ravel(), hp.max(axis=(1, 3)).ravel() + 40.0
    ti, tj = np.divmod(np.arange(tr * tc), tc)
    boxes = np.stack([tj * TILE * cs, (rows - np.minimum((ti + 1) * TILE, rows)) * cs, zmin,
                      np.minimum((tj + 1) * TILE, cols) * cs, (rows - ti * TILE) * cs, zmax], -1)

    return SceneData(rows=rows, cols=cols, cellsize=cs, heights=heights,
                     normals=normal_map(heights, cs), cells=cells,
                     instances=instances, ranges=ranges,
                     tile_max_height=tallest, tile_boxes=boxes.astype(np.float32),
                     landuse=landuse, roads=roads, changed=changed,
                     tree_line=float(landscape.tree_line))


def road_cells(drawn: np.ndarray, roads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per road cell, the land use its verge shows (the commonest land use among its
    neighbours, water and roads aside; pastures if none) and its links (bits of ROAD_DIRS): to
    each road neighbour beside it, and diagonally only where no road cell beside both turns the
    corner (a staircase of cells is drawn as one diagonal road)."""
    pad = np.pad(drawn, 1, mode="edge")
    road = np.pad(roads, 1)
    r, c = np.nonzero(roads)
    r, c = r + 1, c + 1
    votes = np.zeros((r.size, 16), np.int64)
    links = np.zeros(r.size, np.uint8)
    rows = np.arange(r.size)
    for i, (dr, dc) in enumerate(ROAD_DIRS):
        nb = pad[r + dr, c + dc]
        ok = (nb != ROAD_CELL) & (nb != CODES["water_bodies"])
        votes[rows[ok], nb[ok]] += 1
        joined = road[r + dr, c + dc]
        if dr and dc:
            joined &= ~road[r + dr, c] & ~road[r, c + dc]
        links |= joined.astype(np.uint8) << i
    # a road's end on the edge of the landscape leaves it
    rows_n, cols_n = drawn.shape
    end = (np.bitwise_count(links) == 1 if hasattr(np, "bitwise_count")
           else np.unpackbits(links[:, None], axis=1).sum(1) == 1)
    for i, out in ((2, r == 1), (6, r == rows_n), (4, c == 1), (0, c == cols_n)):
        links |= ((end & out).astype(np.uint8) << i)
    verge = np.where(votes.max(axis=1) > 0, np.argmax(votes, axis=1), CODES["pastures"]).astype(np.uint8)
    out_verge, out_links = np.zeros(drawn.shape, np.uint8), np.zeros(drawn.shape, np.uint8)
    out_verge[roads], out_links[roads] = verge, links
    return out_verge, out_links


def road_corners(links: np.ndarray) -> np.ndarray:
    """Per cell, the corners (bits NE, NW, SW, SE) that a diagonal road link passes through:
    the carriageway spills over them into the two cells beside the link, which draw it too."""
    rows, cols = links.shape
    out = np.zeros((rows + 2, cols + 2), np.uint8)
    ne = np.pad((links >> 1) & 1, 1).astype(bool)   # a link to (r - 1, c + 1)
    nw = np.pad((links >> 3) & 1, 1).astype(bool)   # a link to (r - 1, c - 1)
    NE, NW, SW, SE = 1, 2, 4, 8
    out[:-1, :] |= np.where(ne[1:, :], SE, 0).astype(np.uint8)     # the cell north: its SE corner
    out[:, 1:] |= np.where(ne[:, :-1], NW, 0).astype(np.uint8)     # the cell east: its NW corner
    out[:-1, :] |= np.where(nw[1:, :], SW, 0).astype(np.uint8)     # the cell north: its SW corner
    out[:, :-1] |= np.where(nw[:, 1:], NE, 0).astype(np.uint8)     # the cell west: its NE corner
    return out[1:-1, 1:-1]


def chunk_boxes(data: SceneData, mesh: TerrainMesh) -> tuple[np.ndarray, np.ndarray]:
    """Terrain chunk boxes with their height range (for culling), and each chunk's variant:
    whether it has water, whether it reaches the tree line. A chunk without is drawn by a
    shader compiled without that part, which a CPU rasteriser would otherwise run regardless."""
    boxes = np.empty((len(mesh.boxes), 6), np.float32)
    variants = np.zeros(len(mesh.boxes), np.int64)
    for i, (r0, r1, c0, c1) in enumerate(mesh.chunk_cells):
        h = data.heights[r0:r1 + 1, c0:c1 + 1]
        boxes[i] = (mesh.boxes[i, 0], mesh.boxes[i, 1], h.min() - 4 * data.cellsize,
                    mesh.boxes[i, 2], mesh.boxes[i, 3], h.max())
        near = data.landuse[max(r0 - 1, 0):r1 + 2, max(c0 - 1, 0):c1 + 2]
        variants[i] = ((TERRAIN_WATER if (near == CODES["water_bodies"]).any() else 0)
                       | (TERRAIN_ALPINE if h.max() > data.tree_line - 120 else 0))
    return boxes, variants


class Scene:
    """A scenario's scene prepared for every view of it: its SceneData, the terrain mesh and
    its chunks' boxes and variants, the apron, and the shadows of each sun direction (a few
    kept). Numpy only: made and used on any thread."""

    def __init__(self, key: tuple, data: SceneData):
        self.key, self.data = key, data
        self.mesh: TerrainMesh = terrain_mesh(data.rows, data.cols, data.cellsize)
        self.chunk_boxes, self.chunk_variants = chunk_boxes(data, self.mesh)
        self.apron_vertices, self.apron_indices = apron_mesh(data.heights, data.cellsize)
        self._shadows: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self._lock = threading.Lock()

    def surface(self, sun: np.ndarray) -> tuple[tuple, np.ndarray]:
        """(key, shadows) of this sun direction: with the normals, the scene's surface texture
        for it (gpu.StagedScene.surface_texture)."""
        key = tuple(np.round(sun, 3))
        with self._lock:
            if key in self._shadows:
                self._shadows.move_to_end(key)
                return key, self._shadows[key]
        shadows = sun_shadows(self.data, sun)
        with self._lock:
            self._shadows[key] = shadows
            while len(self._shadows) > SHADOW_CACHE:
                self._shadows.popitem(last=False)
        return key, shadows


class SceneCache:
    """The prepared scenes of the last few (landscape, scenario)s; a scene is built once
    however many views of it ask at a time (the others wait for it), and beside other
    threads' work: its numba kernels release the GIL."""

    def __init__(self, size: int = SCENE_CACHE):
        self.size = size
        self._scenes: OrderedDict[tuple, Scene] = OrderedDict()
        self._lock = threading.Lock()
        self._building = SingleFlight()

    def get(self, landscape, scenario: str) -> Scene:
        key = (landscape.key, scenario)
        with self._lock:
            if key in self._scenes:
                self._scenes.move_to_end(key)
                return self._scenes[key]
        return self._building.run(key, lambda: self._build(key, landscape, scenario))[0]

    def _build(self, key: tuple, landscape, scenario: str) -> Scene:
        scene = Scene(key, build_scene(landscape, scenario))
        with self._lock:
            self._scenes[key] = scene
            while len(self._scenes) > self.size:
                self._scenes.popitem(last=False)
        return scene

    def clear(self) -> None:
        with self._lock:
            self._scenes.clear()
