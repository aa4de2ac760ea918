"""Fields, plots, paddocks and street blocks: the parcels the terrain shaders draw, as groups of
cells with their crop, boundaries, row direction and shade."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..landuse import CODES
from .hashing import chain, seed_hash, unit

#: Parcel layout per land use: (strip widths, lengths) in cells. Fields are strips in blocks
#: of 24 x 24 cells, each block with its own direction; town blocks are street blocks.
PARCELS = {CODES["arable_land"]: ((3, 8), (6, 16)), CODES["permanent_crops"]: ((2, 4), (3, 8)),
           CODES["pastures"]: ((4, 10), (5, 12)), CODES["artificial_surfaces"]: ((2, 3), (2, 4))}
PARCEL_BLOCK = 24
#: Crops drawn for arable cells without a sub-land-use: soft wheat, barley, maize, rape,
#: sugar beet, fallow.
GENERIC_CROPS = np.array([1, 4, 6, 9, 15, 28])
W_EDGE, E_EDGE, S_EDGE, N_EDGE, ROWS_ALONG_Y = 1, 2, 4, 8, 16


@njit(cache=True, nogil=True)
def _parcel_kernel(landuse, sub_index, start, wmin, wspan, lmin, lspan, is_parcel, arable, generic_crops):
    rows, cols = landuse.shape
    B = PARCEL_BLOCK
    nbr, nbc = (rows - 1) // B + 1, (cols - 1) // B + 1
    # the draws of each block (and of each strip of a block)
    along_x_b = np.empty((nbr, nbc), np.bool_)
    u_w, u_l = np.empty((nbr, nbc)), np.empty((nbr, nbc))
    u_shift = np.empty((nbr, nbc, B))
    for b0 in range(nbr):
        for b1 in range(nbc):
            h = chain(chain(start, b0), b1)
            along_x_b[b0, b1] = unit(chain(h, 11)) < 0.5
            u_w[b0, b1], u_l[b0, b1] = unit(chain(h, 12)), unit(chain(h, 13))
            for k in range(B):
                u_shift[b0, b1, k] = unit(chain(chain(h, k), 14))
    field = np.empty((rows, cols), np.int64)
    mid_r, mid_c = np.empty((rows, cols), np.int64), np.empty((rows, cols), np.int64)
    for r in range(rows):
        br = r // B
        for c in range(cols):
            bc = c // B
            lu = landuse[r, c]
            along_x = along_x_b[br, bc]
            width = wmin[lu] + np.int64(u_w[br, bc] * wspan[lu])
            length = lmin[lu] + np.int64(u_l[br, bc] * lspan[lu])
            across = r - br * B if along_x else c - bc * B
            along = c - bc * B if along_x else r - br * B
            strip = across // width
            shift = np.int64(u_shift[br, bc, strip] * length)
            segment = (along + shift) // length
            f = ((br * 4099 + bc) * 64 + strip) * 64 + segment
            field[r, c] = f * 16 + lu if is_parcel[lu] else -1 - np.int64(lu)
            # the middle cell of the field
            mid_across = min(strip * width + width // 2, B - 1)
            mid_along = min(max(segment * length - shift + length // 2, 0), B - 1)
            mid_r[r, c] = min(max(br * B + (mid_across if along_x else mid_along), 0), rows - 1)
            mid_c[r, c] = min(max(bc * B + (mid_along if along_x else mid_across), 0), cols - 1)
    shown = np.empty((rows, cols), np.uint8)
    bits = np.empty((rows, cols), np.uint8)
    for r in range(rows):
        br = r // B
        for c in range(cols):
            f = field[r, c]
            mr, mc = mid_r[r, c], mid_c[r, c]
            sh = np.uint8(sub_index[mr, mc] if field[mr, mc] == f else sub_index[r, c])
            fh = chain(start, f)
            if landuse[r, c] == arable and sh == 0:
                sh = np.uint8(generic_crops[np.int64(unit(chain(fh, 15)) * len(generic_crops))])
            shown[r, c] = sh
            b = 0
            if c > 0 and field[r, c - 1] != f:
                b |= W_EDGE
            if c < cols - 1 and field[r, c + 1] != f:
                b |= E_EDGE
            if r < rows - 1 and field[r + 1, c] != f:
                b |= S_EDGE
            if r > 0 and field[r - 1, c] != f:
                b |= N_EDGE
            if not along_x_b[br, c // B]:
                b |= ROWS_ALONG_Y
            b |= np.int64(unit(chain(fh, 16)) * 8) << 5
            bits[r, c] = b
    return shown, bits


def _parcel_tables():
    """Per land use code: strip width min and span, length min and span, whether it has parcels."""
    wmin, wspan = np.ones(256, np.int64), np.ones(256, np.int64)
    lmin, lspan = np.full(256, 4, np.int64), np.full(256, 9, np.int64)
    is_parcel = np.zeros(256, np.bool_)
    for code, ((w0, w1), (l0, l1)) in PARCELS.items():
        wmin[code], wspan[code], lmin[code], lspan[code] = w0, w1 - w0 + 1, l0, l1 - l0 + 1
        is_parcel[code] = True
    return wmin, wspan, lmin, lspan, is_parcel


_PARCEL_TABLES = _parcel_tables()


def parcels(landuse: np.ndarray, sub_index: np.ndarray, seed: int):
    """Fields, plots, paddocks and street blocks as groups of cells.

    Returns the sub-land-use index each cell shows (a field takes the crop of its middle cell,
    so a field is one crop however the crops were allocated), and per cell the bits of the
    cell sides on a parcel boundary, the row direction and a shade (bits 5-7).

    Fields are strips in blocks of PARCEL_BLOCK x PARCEL_BLOCK cells, each block with its own
    direction (draw 11), strip width (12) and length (13) within the land use's ranges, each
    strip shifted along its length (14); a generic crop (15) and a shade (16) per field.
    """
    return _parcel_kernel(np.ascontiguousarray(landuse, np.uint8), np.ascontiguousarray(sub_index, np.int64),
                          seed_hash(seed), *_PARCEL_TABLES, CODES["arable_land"], GENERIC_CROPS)
