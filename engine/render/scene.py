"""What the GPU needs to draw one scenario of a landscape, built once and reused by every view.

Two halves: :func:`build_scene` is numpy only (any thread) and makes a :class:`SceneData`;
:func:`upload` turns it into textures and buffers on the render thread (:class:`GpuScene`).

* Terrain: the DEM as a float texture (the vertex shader reads heights by vertex id), a normal
  map (relief per pixel whatever the mesh detail) and one cell texture (land use, the sub-land-
  use shown, parcel boundaries, changed flag, distance to the patch edge). Water patches are
  levelled to their lowest cell, so lakes lie flat.
* Instances: every tree, bush and building with its own size, colour variation and a random
  rank (for thinning far away), placed by a counter-based hash of (seed, cell, slot): a cell
  that did not change between scenarios gets the very same trees, so baseline and policy views
  differ only where the land use did.
* Instances are sorted by mesh group and then by tile (16 x 16 cells), so that a view can pick,
  per tile, meshes near the observer and sprites far away with one indirect draw per group.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage

from ..landuse import CODES

TILE = 16          # cells per instance tile side
CHUNK = 32         # quads per terrain chunk side
LODS = (1, 2, 4, 8)   # terrain vertex strides
SKIRT = 1 << 30    # vertex ids at or above this are skirt copies of id - SKIRT

# instance kinds (the shaders switch on them) and the mesh group each is drawn with
CONIFER, BROADLEAF, BUSH, ORCHARD, HOUSE, BLOCK = range(6)
GROUP_OF_KIND = np.array([0, 1, 1, 1, 2, 3])
GROUPS = ("conifer", "broadleaf", "house", "block")
INSTANCE_FLOATS = 12   # pos_h (x, y, z, height), shape (radius, half length, yaw, kind), look (tint, changed, rank, 0)

LU = CODES


@dataclass
class SceneData:
    """CPU side of a scene: everything numpy, nothing GL."""
    rows: int
    cols: int
    cellsize: float
    heights: np.ndarray      # float32 (rows, cols), water levelled
    normals: np.ndarray      # uint8 (rows, cols, 4): normal x, y (see normal_map)
    cells: np.ndarray        # uint8 (rows, cols, 4): land use | changed << 7, sub-land-use shown,
                             # parcel bits (see parcels()), distance to the patch edge
    ground_max: np.ndarray   # float32 (rows, cols): highest terrain within ~150 m (near plane)
    instances: np.ndarray    # float32 (n, INSTANCE_FLOATS), sorted by (group, tile)
    ranges: np.ndarray       # int64 (groups, tiles, 2): first instance and count
    tile_max_height: np.ndarray  # float32 (groups, tiles): tallest instance (LOD choice)
    tile_boxes: np.ndarray   # float32 (tiles, 6): xmin, ymin, zmin, xmax, ymax, zmax
    tiles_shape: tuple[int, int]
    landuse: np.ndarray      # uint8 (rows, cols), as given
    changed: np.ndarray      # bool (rows, cols)
    tree_line: float

    @property
    def extent(self) -> tuple[float, float]:
        return self.cols * self.cellsize, self.rows * self.cellsize

    def ground_at(self, x: float, y: float) -> float:
        """Highest terrain near (x, y); the highest of all outside the landscape."""
        c, r = int(x // self.cellsize), int(self.rows - 1 - y // self.cellsize)
        if 0 <= r < self.rows and 0 <= c < self.cols:
            return float(self.ground_max[r, c])
        return float(self.heights.max())

    def height_at(self, x: float, y: float) -> float:
        return float(bilinear(self.heights, np.array([x]), np.array([y]), self.cellsize)[0])


# --- hashing: counter-based, so a cell's trees depend on nothing but the cell ---------------

_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser."""
    x = x ^ (x >> np.uint64(30))
    x = x * _M1
    x = x ^ (x >> np.uint64(27))
    x = x * _M2
    return x ^ (x >> np.uint64(31))


def uniform(seed: int, *keys: np.ndarray) -> np.ndarray:
    """Deterministic uniform [0, 1) floats, one per element of the broadcast keys."""
    with np.errstate(over="ignore"):
        h = _mix(np.uint64(seed & 0xFFFFFFFFFFFFFFFF) + np.uint64(0x9E3779B97F4A7C15))
        for k in keys:
            h = _mix(h ^ (np.asarray(k).astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15)))
    return (h >> np.uint64(40)).astype(np.float64) / float(1 << 24)


def bilinear(grid: np.ndarray, x: np.ndarray, y: np.ndarray, cellsize: float) -> np.ndarray:
    """Grid value at landscape-local (x, y), interpolated between cell centres."""
    rows, cols = grid.shape
    fc = np.clip(x / cellsize - 0.5, 0, cols - 1)
    fr = np.clip(rows - y / cellsize - 0.5, 0, rows - 1)
    c0 = np.minimum(fc.astype(np.int64), cols - 2) if cols > 1 else np.zeros_like(fc, np.int64)
    r0 = np.minimum(fr.astype(np.int64), rows - 2) if rows > 1 else np.zeros_like(fr, np.int64)
    tc, tr = fc - c0, fr - r0
    c1, r1 = np.minimum(c0 + 1, cols - 1), np.minimum(r0 + 1, rows - 1)
    top = grid[r0, c0] * (1 - tc) + grid[r0, c1] * tc
    bottom = grid[r1, c0] * (1 - tc) + grid[r1, c1] * tc
    return top * (1 - tr) + bottom * tr


# --- terrain --------------------------------------------------------------------------------

def level_water(dem: np.ndarray, landuse: np.ndarray, cellsize: float) -> np.ndarray:
    """The DEM with each water patch at the height of its lowest cell and gentle banks.

    Land next to a lake is lowered (never raised) to rise from the water at 12 %, so that a
    lake never ends in a wall of water-coloured slope.
    """
    water = landuse == LU["water_bodies"]
    out = dem.astype(np.float32, copy=True)
    if not water.any():
        return out
    labels, n = ndimage.label(water, structure=np.ones((3, 3)))
    lowest = ndimage.minimum(dem, labels, index=np.arange(1, n + 1))
    out[water] = np.asarray(lowest, np.float32)[labels[water] - 1]
    dist, (ir, ic) = ndimage.distance_transform_edt(~water, return_indices=True)
    bank = (dist > 0) & (dist <= 6)
    level = out[ir[bank], ic[bank]]
    out[bank] = np.minimum(out[bank], level + 1.5 + dist[bank] * cellsize * 0.12)
    return out


def normal_map(heights: np.ndarray, cellsize: float) -> np.ndarray:
    """uint8 (rows, cols, 4): the terrain normal's x and y (east, north) as 0..255."""
    gy, gx = np.gradient(heights.astype(np.float64), cellsize)
    n = np.stack([-gx, gy, np.ones_like(gx)], -1)      # row index grows southwards: dz/dy = -gy
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    out = np.zeros(heights.shape + (4,), np.uint8)
    out[..., :2] = np.round((n[..., :2] * 0.5 + 0.5) * 255)
    return out


def _edge_distance(landuse: np.ndarray) -> np.ndarray:
    """Cells to the nearest cell of another land use (0 on a patch's rim), capped at 255."""
    edge = np.zeros(landuse.shape, bool)
    edge[:-1] |= landuse[:-1] != landuse[1:]
    edge[1:] |= landuse[1:] != landuse[:-1]
    edge[:, :-1] |= landuse[:, :-1] != landuse[:, 1:]
    edge[:, 1:] |= landuse[:, 1:] != landuse[:, :-1]
    if not edge.any():
        return np.full(landuse.shape, 255, np.uint8)
    d = ndimage.distance_transform_cdt(~edge, metric="chessboard")
    return np.minimum(d, 255).astype(np.uint8)


#: Parcel layout per land use: (strip widths, lengths) in cells. Fields are strips in blocks
#: of 12 x 12 cells, each block with its own direction; town blocks are street blocks.
PARCELS = {LU["arable_land"]: ((1, 3), (4, 12)), LU["permanent_crops"]: ((1, 3), (2, 6)),
           LU["pastures"]: ((3, 6), (3, 8)), LU["artificial_surfaces"]: ((2, 3), (2, 4))}
PARCEL_BLOCK = 12
#: Crops drawn for arable cells without a sub-land-use: soft wheat, barley, maize, rape,
#: sugar beet, fallow.
GENERIC_CROPS = np.array([1, 4, 6, 9, 15, 28])
W_EDGE, E_EDGE, S_EDGE, N_EDGE, ROWS_ALONG_Y = 1, 2, 4, 8, 16


def parcels(landuse: np.ndarray, sub_index: np.ndarray, seed: int):
    """Fields, plots, paddocks and street blocks as groups of cells.

    Returns the sub-land-use index each cell shows (a field takes the crop of its middle cell,
    so a field is one crop however the crops were allocated), and per cell the bits of the
    cell sides on a parcel boundary, the row direction and a shade (bits 5-7).
    """
    rows, cols = landuse.shape
    r, c = np.indices((rows, cols))
    br, bc = r // PARCEL_BLOCK, c // PARCEL_BLOCK
    along_x = uniform(seed, br, bc, 11) < 0.5           # long side east-west
    u_w, u_l = uniform(seed, br, bc, 12), uniform(seed, br, bc, 13)
    wmin = np.zeros((rows, cols), np.int64) + 1
    wspan, lmin, lspan = wmin.copy(), wmin + 3, wmin * 9
    for code, ((w0, w1), (l0, l1)) in PARCELS.items():
        m = landuse == code
        wmin[m], wspan[m], lmin[m], lspan[m] = w0, w1 - w0 + 1, l0, l1 - l0 + 1
    width = wmin + (u_w * wspan).astype(np.int64)
    length = lmin + (u_l * lspan).astype(np.int64)
    across = np.where(along_x, r - br * PARCEL_BLOCK, c - bc * PARCEL_BLOCK)
    along = np.where(along_x, c - bc * PARCEL_BLOCK, r - br * PARCEL_BLOCK)
    strip = across // width
    shift = (uniform(seed, br, bc, strip, 14) * length).astype(np.int64)
    segment = (along + shift) // length
    field = ((br * 4099 + bc) * 64 + strip) * 64 + segment
    field = np.where(np.isin(landuse, list(PARCELS)), field * 16 + landuse, -1 - landuse.astype(np.int64))
    # the middle cell of each field
    mid_across = np.minimum(strip * width + width // 2, PARCEL_BLOCK - 1)
    mid_along = np.clip(segment * length - shift + length // 2, 0, PARCEL_BLOCK - 1)
    mr = np.clip(br * PARCEL_BLOCK + np.where(along_x, mid_across, mid_along), 0, rows - 1)
    mc = np.clip(bc * PARCEL_BLOCK + np.where(along_x, mid_along, mid_across), 0, cols - 1)
    same = field[mr, mc] == field
    shown = np.where(same, sub_index[mr, mc], sub_index).astype(np.uint8)
    arable = landuse == LU["arable_land"]
    generic = arable & (shown == 0)
    shown[generic] = GENERIC_CROPS[(uniform(seed, field[generic], 15) * len(GENERIC_CROPS)).astype(np.int64)]

    bits = np.zeros((rows, cols), np.uint8)
    bits[:, 1:] |= np.where(field[:, 1:] != field[:, :-1], W_EDGE, 0).astype(np.uint8)
    bits[:, :-1] |= np.where(field[:, :-1] != field[:, 1:], E_EDGE, 0).astype(np.uint8)
    bits[:-1] |= np.where(field[:-1] != field[1:], S_EDGE, 0).astype(np.uint8)
    bits[1:] |= np.where(field[1:] != field[:-1], N_EDGE, 0).astype(np.uint8)
    bits[~along_x] |= ROWS_ALONG_Y
    bits |= ((uniform(seed, field, 16) * 8).astype(np.uint8) << 5)
    return shown, bits


@dataclass(frozen=True)
class TerrainMesh:
    """Index lists of the terrain chunks at each LOD (triangle strips, restart index -1),
    each chunk with its skirt; the vertex shader makes positions from vertex ids."""
    indices: np.ndarray      # int32
    commands: np.ndarray     # int64 (chunks, lods, 2): first index, index count
    boxes: np.ndarray        # float32 (chunks, 4): xmin, ymin, xmax, ymax
    chunk_cells: np.ndarray  # int64 (chunks, 4): r0, r1, c0, c1 (vertex rows / cols, inclusive)


def _steps(a: int, b: int, stride: int) -> np.ndarray:
    s = list(range(a, b, stride))
    return np.array(s + [b], np.int64)


@lru_cache(maxsize=8)
def terrain_mesh(rows: int, cols: int, cellsize: float) -> TerrainMesh:
    pieces: list[np.ndarray] = []
    commands, boxes, cells = [], [], []
    offset = 0
    restart = np.array([-1], np.int64)
    for r0 in range(0, max(rows - 1, 1), CHUNK):
        r1 = min(r0 + CHUNK, rows - 1)
        for c0 in range(0, max(cols - 1, 1), CHUNK):
            c1 = min(c0 + CHUNK, cols - 1)
            per_lod = []
            for stride in LODS:
                rs, cs = _steps(r0, r1, stride), _steps(c0, c1, stride)
                grid = rs[:, None] * cols + cs[None, :]
                strips = []
                for i in range(len(rs) - 1):
                    s = np.empty(2 * len(cs), np.int64)
                    s[0::2], s[1::2] = grid[i + 1], grid[i]
                    strips += [s, restart]
                for edge in (grid[0], grid[-1], grid[:, 0], grid[:, -1]):
                    s = np.empty(2 * len(edge), np.int64)
                    s[0::2], s[1::2] = edge, edge + SKIRT
                    strips += [s, restart]
                idx = np.concatenate(strips)
                pieces.append(idx)
                per_lod.append((offset, len(idx)))
                offset += len(idx)
            commands.append(per_lod)
            boxes.append((c0 * cellsize, (rows - 1 - r1) * cellsize, (c1 + 1) * cellsize, (rows - r0) * cellsize))
            cells.append((r0, r1, c0, c1))
    return TerrainMesh(np.concatenate(pieces).astype(np.int32), np.array(commands, np.int64),
                       np.array(boxes, np.float32), np.array(cells, np.int64))


# --- instances ------------------------------------------------------------------------------

def _slots(mask: np.ndarray, n: int, seed: int, salt: int, occupancy, cellsize: float,
           jitter: float = 0.7):
    """Jittered n x n sub-cell slots of the masked cells, each kept with its occupancy.

    Returns rows, cols, x, y and the slot id of the kept slots (for further hashing).
    ``occupancy`` is a number or an array over the masked cells.
    """
    r, c = np.nonzero(mask)
    if len(r) == 0:
        e = np.zeros(0, np.int64)
        return e, e, e.astype(float), e.astype(float), e
    k = np.arange(n * n)
    rr, cc, kk = np.repeat(r, n * n), np.repeat(c, n * n), np.tile(k, len(r))
    occ = np.repeat(np.broadcast_to(np.asarray(occupancy, float), r.shape), n * n)
    keep = uniform(seed, rr, cc, kk, salt) < occ
    rr, cc, kk = rr[keep], cc[keep], kk[keep]
    ju = uniform(seed, rr, cc, kk, salt + 1)
    jv = uniform(seed, rr, cc, kk, salt + 2)
    fx = ((kk % n) + 0.5 + (ju - 0.5) * jitter) / n
    fy = ((kk // n) + 0.5 + (jv - 0.5) * jitter) / n
    rows = mask.shape[0]
    return rr, cc, (cc + fx) * cellsize, (rows - 1 - rr + fy) * cellsize, kk


class _Instances:
    """Accumulates instance columns for the final sort."""

    def __init__(self):
        self.parts: list[dict[str, np.ndarray]] = []

    def add(self, r, c, x, y, kind, height, radius, half_length=None, yaw=None, tint=None,
            rank=None):
        n = len(r)
        if n == 0:
            return
        z = np.zeros(n)
        self.parts.append(dict(
            r=r, c=c, x=x, y=y, kind=np.broadcast_to(np.asarray(kind, float), (n,)),
            height=height, radius=radius,
            half_length=radius if half_length is None else half_length,
            yaw=z if yaw is None else yaw, tint=tint, rank=rank))

    def concat(self) -> dict[str, np.ndarray]:
        keys = ("r", "c", "x", "y", "kind", "height", "radius", "half_length", "yaw", "tint", "rank")
        if not self.parts:
            return {k: np.zeros(0) for k in keys}
        return {k: np.concatenate([np.asarray(p[k], float) for p in self.parts]) for k in keys}


def _vegetation(out: _Instances, landuse, sub, edge, dem, seed, cellsize, tree_line):
    """Trees and bushes: forests by their sub-land-use, shrubs, orchards, solitary trees."""
    def u(salt, r, c, k):
        return uniform(seed, r, c, k, salt)

    # tree growth fades out towards the tree line
    vigour = np.clip((tree_line - dem) / 250.0, 0.35, 1.0)

    forest = landuse == LU["forest"]
    forest_type = np.where(forest, sub % 100, 0)
    # conifer share of a forest cell: broadleaved 501, conifer 502, mixed 503 / generic 500
    conifer_share = np.select([forest_type == 1, forest_type == 2], [0.1, 0.92], 0.5)
    r, c, x, y, k = _slots(forest, 3, seed, 100, 0.72, cellsize)
    is_conifer = u(110, r, c, k) < conifer_share[r, c]
    t1, t2, t3 = u(111, r, c, k), u(112, r, c, k), u(113, r, c, k)
    v = vigour[r, c]
    # a broadleaf crown is wider: thin broadleaf slots so crowns do not all overlap
    keep = is_conifer | (u(114, r, c, k) < 0.55)
    con_h = (15.0 + 13.0 * t1) * v
    brd_h = (12.0 + 10.0 * t1) * v
    h = np.where(is_conifer, con_h, brd_h)
    rad = np.where(is_conifer, con_h * (0.15 + 0.07 * t2), brd_h * (0.30 + 0.12 * t2))
    out.add(r[keep], c[keep], x[keep], y[keep], np.where(is_conifer, CONIFER, BROADLEAF)[keep],
            h[keep], rad[keep], tint=t3[keep], rank=u(115, r, c, k)[keep])

    # transitional woodland-shrub: young trees among bushes
    semi = landuse == LU["semi_natural_vegetation"]
    r, c, x, y, k = _slots(semi, 3, seed, 200, 0.5, cellsize)
    young = u(210, r, c, k) < 0.3
    t1, t2 = u(211, r, c, k), u(212, r, c, k)
    con = u(213, r, c, k) < 0.4
    h = np.where(young, 5.0 + 7.0 * t1, 1.2 + 2.3 * t1) * vigour[r, c]
    rad = np.where(young, h * (0.25 + 0.1 * t2), 0.9 + 1.4 * t2)
    kind = np.where(young, np.where(con, CONIFER, BROADLEAF), BUSH)
    out.add(r, c, x, y, kind, h, rad, tint=u(214, r, c, k), rank=u(215, r, c, k))

    # shrubs and herbaceous vegetation: scattered bushes
    shrub = landuse == LU["shrubs_herbaceous"]
    r, c, x, y, k = _slots(shrub, 3, seed, 300, 0.35, cellsize)
    t1 = u(311, r, c, k)
    out.add(r, c, x, y, BUSH, (0.8 + 2.2 * t1) * vigour[r, c], 0.8 + 1.6 * u(312, r, c, k),
            tint=u(313, r, c, k), rank=u(314, r, c, k))

    # orchards, olive and citrus groves: trees in rows (vineyards and nurseries are drawn by
    # the terrain shader)
    pc = landuse == LU["permanent_crops"]
    pc_type = np.where(pc, sub % 100, 0)
    orchard = pc & np.isin(pc_type, (0, 1, 2, 3, 4, 6))
    olive = np.isin(pc_type, (1, 6))
    r, c, x, y, k = _slots(orchard, 3, seed, 400, 0.93, cellsize, jitter=0.08)
    t1 = u(411, r, c, k)
    ol = olive[r, c]
    out.add(r, c, x, y, ORCHARD, np.where(ol, 3.0 + 2.0 * t1, 3.5 + 1.5 * t1),
            np.where(ol, 2.2, 1.7) + 0.6 * u(412, r, c, k), tint=u(413, r, c, k),
            rank=u(414, r, c, k))

    # solitary trees: hedgerows on pasture rims, a few in pastures and at field edges
    pasture = landuse == LU["pastures"]
    arable = landuse == LU["arable_land"]
    occ = np.where(edge == 0, 0.16, 0.012)
    lone = (pasture | arable) & (vigour > 0.5)
    occ = np.where(arable, occ * 0.3, occ)
    r, c, x, y, k = _slots(lone, 2, seed, 500, occ[lone], cellsize)
    t1 = u(511, r, c, k)
    con = u(513, r, c, k) < 0.2
    h = (9.0 + 9.0 * t1) * vigour[r, c]
    out.add(r, c, x, y, np.where(con, CONIFER, BROADLEAF), h,
            np.where(con, h * 0.2, h * (0.32 + 0.1 * u(512, r, c, k))),
            tint=u(514, r, c, k), rank=u(515, r, c, k))


def _buildings(out: _Instances, landuse, seed, cellsize):
    """Houses on artificial surfaces, denser and taller towards the core of larger towns."""
    art = landuse == LU["artificial_surfaces"]
    if not art.any():
        return
    depth = ndimage.distance_transform_cdt(art, metric="chessboard")   # 1 on the rim
    labels, n = ndimage.label(art)
    size = np.bincount(labels.ravel())[labels]                          # patch cells
    core = art & (depth >= 3) & (size >= 80)
    # a street grid per town quarter: buildings face the streets (0 or 90 degrees)
    qr, qc = np.indices(art.shape) // 6
    quarter_yaw = np.where(uniform(seed, qr, qc, 7) < 0.5, 0.0, np.pi / 2)

    def u(salt, r, c, k):
        return uniform(seed, r, c, k, salt)

    houses = art & ~core
    occ = np.clip(0.35 + 0.17 * (depth - 1), 0.35, 0.85)
    r, c, x, y, k = _slots(houses, 2, seed, 600, occ[houses], cellsize, jitter=0.25)
    t1, t2, t3 = u(611, r, c, k), u(612, r, c, k), u(613, r, c, k)
    yaw = quarter_yaw[r, c] + (u(614, r, c, k) - 0.5) * 0.12
    out.add(r, c, x, y, HOUSE, 4.5 + 3.5 * t1 + 1.5 * (depth[r, c] > 2), 3.2 + 1.6 * t2,
            half_length=4.0 + 2.5 * t3, yaw=yaw, tint=u(615, r, c, k), rank=u(616, r, c, k))

    r, c, x, y, k = _slots(core, 1, seed, 700, 0.9, cellsize, jitter=0.1)
    t1, t2, t3 = u(711, r, c, k), u(712, r, c, k), u(713, r, c, k)
    storeys = 3 + np.floor(t1 * (2 + np.minimum(depth[r, c], 8) * 0.6))
    yaw = quarter_yaw[r, c]
    out.add(r, c, x, y, BLOCK, storeys * 3.0, 5.0 + 2.0 * t2, half_length=6.5 + 2.0 * t3,
            yaw=yaw, tint=u(714, r, c, k), rank=u(715, r, c, k))
    # gardens: a tree now and then among the houses
    r, c, x, y, k = _slots(houses, 2, seed, 800, 0.06, cellsize)
    h = 7.0 + 7.0 * u(811, r, c, k)
    out.add(r, c, x, y, BROADLEAF, h, h * 0.33, tint=u(812, r, c, k), rank=u(813, r, c, k))


def build_scene(landscape, scenario: str) -> SceneData:
    """Everything a view of this scenario needs, as numpy arrays (no GL)."""
    sc = landscape.scenarios[scenario]
    landuse = np.ascontiguousarray(sc.landuse, np.uint8)
    sub = np.ascontiguousarray(sc.sub, np.uint16)
    rows, cols = landuse.shape
    cs = float(landscape.cellsize)
    seed = int(landscape.spec.seed)
    heights = level_water(np.asarray(landscape.dem, np.float32), landuse, cs)
    changed = np.zeros((rows, cols), bool) if sc.changes is None else np.asarray(sc.changes) != 0
    edge = _edge_distance(landuse)

    cells = np.empty((rows, cols, 4), np.uint8)
    shown, bits = parcels(landuse, np.where(sub // 100 == landuse, sub % 100, 0), seed)
    cells[..., 0] = landuse | (changed.astype(np.uint8) << 7)
    cells[..., 1] = shown
    cells[..., 2] = bits
    cells[..., 3] = edge

    found = _Instances()
    _vegetation(found, landuse, sub, edge, heights, seed, cs, float(landscape.tree_line))
    _buildings(found, landuse, seed, cs)
    inst = found.concat()

    tr, tc = (rows + TILE - 1) // TILE, (cols + TILE - 1) // TILE
    tile = (inst["r"].astype(np.int64) // TILE) * tc + inst["c"].astype(np.int64) // TILE
    group = GROUP_OF_KIND[inst["kind"].astype(np.int64)]
    order = np.argsort(group * (tr * tc) + tile, kind="stable")
    n = len(order)
    data = np.zeros((n, INSTANCE_FLOATS), np.float32)
    x, y = inst["x"][order], inst["y"][order]
    data[:, 0], data[:, 1] = x, y
    data[:, 2] = bilinear(heights, x, y, cs)
    data[:, 3] = inst["height"][order]
    data[:, 4] = inst["radius"][order]
    data[:, 5] = inst["half_length"][order]
    data[:, 6] = inst["yaw"][order]
    data[:, 7] = inst["kind"][order]
    data[:, 8] = inst["tint"][order]
    data[:, 9] = changed[inst["r"][order].astype(np.int64), inst["c"][order].astype(np.int64)]
    data[:, 10] = inst["rank"][order]

    counts = np.bincount(group[order] * (tr * tc) + tile[order], minlength=len(GROUPS) * tr * tc)
    counts = counts.reshape(len(GROUPS), tr * tc)
    starts = np.concatenate([[0], np.cumsum(counts.ravel())[:-1]]).reshape(counts.shape)
    ranges = np.stack([starts, counts], axis=-1)
    tallest = np.zeros(len(GROUPS) * tr * tc, np.float32)
    np.maximum.at(tallest, group[order] * (tr * tc) + tile[order], data[:, 3] + data[:, 4])

    # tile boxes: terrain range plus the tallest instance
    pad_r, pad_c = tr * TILE - rows, tc * TILE - cols
    hp = np.pad(heights, ((0, pad_r), (0, pad_c)), mode="edge").reshape(tr, TILE, tc, TILE)
    zmin, zmax = hp.min(axis=(1, 3)).ravel(), hp.max(axis=(1, 3)).ravel() + 40.0
    ti, tj = np.divmod(np.arange(tr * tc), tc)
    boxes = np.stack([tj * TILE * cs, (rows - np.minimum((ti + 1) * TILE, rows)) * cs, zmin,
                      np.minimum((tj + 1) * TILE, cols) * cs, (rows - ti * TILE) * cs, zmax], -1)

    return SceneData(rows=rows, cols=cols, cellsize=cs, heights=heights,
                     normals=normal_map(heights, cs), cells=cells,
                     ground_max=ndimage.maximum_filter(heights, size=15),
                     instances=data, ranges=ranges,
                     tile_max_height=tallest.reshape(len(GROUPS), tr * tc), tile_boxes=boxes.astype(np.float32),
                     tiles_shape=(tr, tc), landuse=landuse, changed=changed,
                     tree_line=float(landscape.tree_line))


# --- the GPU half ---------------------------------------------------------------------------

class GpuScene:
    """Textures and buffers of one SceneData; lives on (and is used by) the render thread."""

    def __init__(self, ctx, data: SceneData):
        import moderngl
        self.data = data
        self.heights = ctx.texture((data.cols, data.rows), 1, data.heights.tobytes(), dtype="f4")
        self.heights.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.heights.repeat_x = self.heights.repeat_y = False
        self.normals = ctx.texture((data.cols, data.rows), 4, data.normals.tobytes())
        self.normals.repeat_x = self.normals.repeat_y = False
        self.cells = ctx.texture((data.cols, data.rows), 4, data.cells.tobytes(), dtype="u1")
        self.cells.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.cells.repeat_x = self.cells.repeat_y = False
        payload = data.instances.tobytes() if len(data.instances) else np.zeros(INSTANCE_FLOATS, "f4").tobytes()
        self.instances = ctx.buffer(payload)
        self.nbytes = self.heights.size[0] * self.heights.size[1] * 8 + len(payload)

    def release(self):
        for obj in (self.heights, self.normals, self.cells, self.instances):
            obj.release()
