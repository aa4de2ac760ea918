"""The baseline distribution: land uses placed in priority order onto the cells most suitable
for each, grown as patches by a controlled cellular automaton, each to its exact cell count.

Growth (``grow``): a land use starts from seeds (the best cells of their neighbourhood, or the
developing centres for artificial surfaces) and repeatedly takes the free, eligible cell with
the highest total suitability on its frontier. Total suitability includes the same-use
neighbour term, so a patch fills its bays before it reaches out: patches, not salt and pepper.
A frontier cell with fewer same-use neighbours than the land use's ``min_neighbours`` waits
until no better-connected cell is left (the CA's rule). When a patch is enclosed, the next
seed starts a new one.

Eligibility is the land use's suitability intervals and the hard rules (artificial surfaces
below the tree line and on slopes up to TOWN_MAX_SLOPE). Where they make its share impossible,
they are relaxed in RELAXATION_ORDER and the report lists it; the last land use (the filler)
takes every cell left, so the counts always add up to the grid.

Compactness: a new patch starts only on free eligible ground with room for its minimum mapping
unit (``min_patch_ha``) and grows to it before anything else. Towns grow from the developing
centres only; when their eligible ground is used up, the next town starts on the feasible
ground nearest to them, not anywhere on the grid. Last, ``sieve`` merges every patch under its
land use's minimum mapping unit (the filler's leftover specks above all) into its neighbours,
which give as many cells back at the edges of the land use's larger patches: counts stay exact.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .landuse import CODES, KEYS, SUB_BY_KEY
from .notes import Note
from .spec import BELOW_TREE_LINE, TOWN_MAX_SLOPE
from .suitability import NEAR, Characteristics, Suitability, distance_to, neighbour_weight

#: Priority order of the report's assumptions (section 3): water on the lowest ground;
#: artificial surfaces, the independent land use, at the centres; open spaces above the tree
#: line (or spread uniformly); agriculture near the centres on low slopes; shrubs beyond it;
#: forest anywhere up to the tree line; semi-natural vegetation farther and steeper, near forest
#: (so after it). The largest of FILLER_CANDIDATES moves to the end and takes the cells left
#: over; a land use whose adjacency rule names the filler (DEPENDS) goes just before it.
PRIORITY = ("water_bodies", "artificial_surfaces", "open_spaces", "permanent_crops", "arable_land",
            "pastures", "shrubs_herbaceous", "forest", "semi_natural_vegetation")
FILLER_CANDIDATES = ("forest", "arable_land", "semi_natural_vegetation", "pastures", "shrubs_herbaceous")
#: The adjacency characteristic each land use's placement measures first (suitability.NEAR).
DEPENDS = {"shrubs_herbaceous": "near_agriculture", "semi_natural_vegetation": "near_forest"}
#: Land uses that may stand above the tree line, and take those cells first while forest is
#: still to be placed (alpine pastures, dwarf shrubs, bare rock) ...
ALPINE = ("open_spaces", "pastures", "shrubs_herbaceous")
#: ... and those that take the cells forest cannot when nothing else is left (transitional
#: woodland-shrub belongs below the tree line, near forest).
ALPINE_LAST = ALPINE + ("semi_natural_vegetation",)
#: Intervals given up one after the other when a share cannot be met; "hard" (the rules of
#: TOWN_MAX_SLOPE and the tree line for towns) only when nothing else can hold the share.
RELAXATION_ORDER = ("max_height_difference", "max_distance", "max_slope", "tree_line", "all", "hard")
TIER = np.float32(4.0)        # key step between tiers (larger than any suitability range)
PLANT_BELOW = -1.5 * TIER     # a top key below this (tier >= 2) makes room for a new seed
PATCH_SPREAD = 0.6            # sigma of the log-normal patch sizes around patch_ha
HOLE, BAY = 6, 5              # same-use neighbours of a hole or notch, and of a bay
SEAM = 4                      # same-use neighbours, from two patches, of a gap between them
YOUNG_PATCH = 9               # below this size a patch grows regardless of min_neighbours
SEED_RANDOMNESS = 0.25        # random part of seed ranking: patches spread, not in one heap
SEED_ROOM = 3                 # a seed needs this many free eligible neighbours to grow from
FREE = 0

_OFFS_R = np.array([-1, -1, -1, 0, 0, 1, 1, 1], np.int64)
_OFFS_C = np.array([-1, 0, 1, -1, 1, -1, 0, 1], np.int64)


# --- the growth kernel ----------------------------------------------------------------------
# The frontier is a bucket queue over the key range with lazy deletion: a cell whose key
# changes is pushed again into its new bucket and its old entry is skipped when it comes up.
# A queued cell is re-keyed when a new same-use neighbour moves it across a tier threshold
# (min_neighbours, BAY, HOLE), not on every neighbour: that halves the kernel's time, and
# between thresholds its neighbour term lags by a few hundredths. Keys are quantised to
# 1/BUCKETS_PER_UNIT, well below the suitability jitter; in a bucket, last in is first out.

BUCKETS_PER_UNIT = 256
KEY_MIN = -4.0 * float(TIER)   # tier 3 at suitability 0
KEY_MAX = 3.0                  # tier -1 at the best suitability with eight neighbours
N_BUCKETS = int((KEY_MAX - KEY_MIN) * BUCKETS_PER_UNIT) + 1
PLANT_BUCKET = int((PLANT_BELOW - KEY_MIN) * BUCKETS_PER_UNIT)
NEVER, PLACED, QUEUED = 0, 1, 2  # states of a cell (QUEUED + the bucket it is current in)


@njit(cache=True)
def _key(st, w_nb, m, min_nb, patch_size, quota, young):
    """Bucket of a frontier cell: suitability (with the neighbour term) minus a tier.

    Tier -1: the patch is young (a seed growing out); tier 0: the patch is under its size,
    or the cell is a hole or notch of it (>= HOLE neighbours); tier 1: the cell has fewer
    than min_neighbours (a young patch is exempt); tier 2: a bay of a full patch; tier 3: the
    edge of a full patch. New seeds are planted before tier 2."""
    full = patch_size >= quota
    tier = 0
    if patch_size < young and not full:
        tier = -1  # a new patch first grows out of its seed: no one-cell patches
    elif full and m < HOLE:
        tier = 2 if m >= BAY else 3
    elif m < min_nb and patch_size >= young:
        tier = 1
    k = st + w_nb * m - tier * TIER
    b = int((k - KEY_MIN) * BUCKETS_PER_UNIT)
    return min(max(b, 0), N_BUCKETS - 1)


@njit(cache=True)
def same_neighbours(flat, cell, cols, rows, code):
    """How many of a cell's 8 neighbours (in the flat grid) hold ``code``."""
    r = cell // cols
    c = cell - r * cols
    m = 0
    for k in range(8):
        rr = r + _OFFS_R[k]
        cc = c + _OFFS_C[k]
        if 0 <= rr < rows and 0 <= cc < cols and flat[rr * cols + cc] == code:
            m += 1
    return m


@njit(cache=True)
def _push(pool_cell, pool_next, used, head, bkt, cell, b):
    """Queue ``cell`` in bucket ``b`` (the caller keeps room in the pool); returns the fill.
    No arrays returned: in numba that costs reference counting on every call."""
    pool_cell[used] = cell
    pool_next[used] = head[b]
    head[b] = used
    bkt[cell] = b + QUEUED
    return used + 1


@njit(cache=True)
def _grown(pool, used):
    bigger = np.empty(2 * pool.size, np.int32)
    bigger[:used] = pool[:used]
    return bigger


@njit(cache=True)
def grow(lu, code, static, eligible, target, seeds, n_plant, quotas, w_nb, min_nb, candidates,
         young=YOUNG_PATCH):
    """Place up to ``target`` cells of ``code`` on free (0) eligible cells of ``lu`` in place.

    ``seeds``: flat cell indices in order of preference; the first ``n_plant`` free eligible
    ones start patches at once, the others when every patch has reached its size
    (``quotas[i]`` cells for the i-th seed) or is enclosed. Cells of ``code`` already on the
    map keep growing too, without a quota. ``candidates``, when not empty, lists every cell
    that may be taken (a small pool: then nothing scans the whole grid). A new patch grows to
    ``young`` cells before any other cell is taken (its minimum mapping unit); while some patch
    can still grow, no new one starts with fewer than ``young`` cells left to place.
    Returns the number of cells placed."""
    rows, cols = lu.shape
    n = rows * cols
    flat = lu.ravel()
    st = static.ravel()
    el = eligible.ravel()
    head = np.full(N_BUCKETS, -1, np.int32)
    pool_cell = np.empty(2 * n + 64, np.int32)  # grown (doubled) when short of room
    pool_next = np.empty(pool_cell.size, np.int32)
    used = 0
    bkt = np.zeros(n, np.int32)        # NEVER, PLACED or QUEUED + bucket (zeros: calloc, cheap)
    patch = np.zeros(n, np.int32)      # patch of a placed or queued cell; 0 = what was there
    same = np.zeros(n, np.uint8)       # same-use neighbours, kept up to date
    seam = np.zeros(n, np.bool_)       # a frontier cell two patches share: no quota holds it
    psize = np.zeros(quotas.size + 1, np.int64)
    pquota = np.empty(quotas.size + 1, np.int64)
    pquota[0] = n
    pquota[1:] = quotas
    psize[0] = young  # what was there is established
    top = -1
    queued = 0
    placed = 0
    n_patches = 0

    if candidates.size > 0:  # a small pool: count what is already there around it only
        for i in range(candidates.size):
            cell = candidates[i]
            if flat[cell] != FREE or not el[cell]:
                continue
            m = same_neighbours(flat, cell, cols, rows, code)
            same[cell] = m
            if m > 0:
                if used == pool_cell.size:
                    pool_cell, pool_next = _grown(pool_cell, used), _grown(pool_next, used)
                b = _key(st[cell], w_nb, m, min_nb, psize[0], pquota[0], young)
                used = _push(pool_cell, pool_next, used, head, bkt, cell, b)
                queued += 1
                top = max(top, b)
    else:  # what is already there: its neighbour counts, then its frontier
        existing = False
        for cell in range(n):
            if flat[cell] == code:
                existing = True
                r, c = cell // cols, cell % cols
                for k in range(8):
                    rr = r + _OFFS_R[k]
                    cc = c + _OFFS_C[k]
                    if 0 <= rr < rows and 0 <= cc < cols:
                        same[rr * cols + cc] += 1
        if existing:
            for cell in range(n):
                if same[cell] > 0 and flat[cell] == FREE and el[cell]:
                    if used == pool_cell.size:
                        pool_cell, pool_next = _grown(pool_cell, used), _grown(pool_next, used)
                    b = _key(st[cell], w_nb, same[cell], min_nb, psize[0], pquota[0], young)
                    used = _push(pool_cell, pool_next, used, head, bkt, cell, b)
                    queued += 1
                    top = max(top, b)

    next_seed = 0
    while placed < target:
        if used + 16 > pool_cell.size:  # one step pushes at most 9 entries
            pool_cell, pool_next = _grown(pool_cell, used), _grown(pool_next, used)
        # the best current frontier cell: skip stale entries, re-queue cells whose patch
        # filled up under them (keys only fall that way; neighbours push them up afresh)
        best = -1
        while top >= 0:
            i = head[top]
            if i < 0:
                top -= 1
                continue
            cell = pool_cell[i]
            if bkt[cell] != top + QUEUED:
                head[top] = pool_next[i]  # stale
                continue
            p = patch[cell]
            b = _key(st[cell], w_nb, same[cell], min_nb, psize[p], n if seam[cell] else pquota[p], young)
            if b < top:
                head[top] = pool_next[i]
                if used == pool_cell.size:
                    pool_cell, pool_next = _grown(pool_cell, used), _grown(pool_next, used)
                used = _push(pool_cell, pool_next, used, head, bkt, cell, b)
                continue
            best = i
            break
        cell = -1
        # a new patch when the first ones are to be planted, when nothing else can grow, or
        # when every patch is full and the rest can still make a patch of ``young`` cells
        want_seed = n_patches < n_plant or queued == 0 or (top < PLANT_BUCKET and target - placed >= young)
        if want_seed and n_patches < quotas.size:
            while next_seed < seeds.size:
                s = seeds[next_seed]
                next_seed += 1
                if flat[s] == FREE and el[s]:
                    cell = s
                    break
        if cell >= 0:
            n_patches += 1
            if bkt[cell] >= QUEUED:  # it was on the frontier of another patch
                queued -= 1
            patch[cell] = n_patches
        elif best >= 0:
            cell = pool_cell[best]
            head[top] = pool_next[best]
            queued -= 1
        else:
            break  # nothing eligible is left
        bkt[cell] = PLACED
        flat[cell] = code
        p = patch[cell]
        psize[p] += 1
        placed += 1
        r, c = cell // cols, cell % cols
        for k in range(8):
            rr = r + _OFFS_R[k]
            cc = c + _OFFS_C[k]
            if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                continue
            nb = rr * cols + cc
            same[nb] += 1
            if flat[nb] != FREE or not el[nb]:
                continue
            m = same[nb]
            if bkt[nb] == NEVER:
                patch[nb] = p
                queued += 1
            elif patch[nb] != p and m >= SEAM and not seam[nb]:
                seam[nb] = True  # hemmed in by two patches of this land use: close the gap
            elif m != min_nb and m != BAY and m != HOLE:
                continue  # same tier: its key waits for the next threshold or its turn
            q = patch[nb]
            b = _key(st[nb], w_nb, m, min_nb, psize[q], n if seam[nb] else pquota[q], young)
            used = _push(pool_cell, pool_next, used, head, bkt, nb, b)
            top = max(top, b)
    return placed


@njit(cache=True)
def block_seeds(lu, static, eligible, block, noise, candidates):
    """The best free eligible cell of each ``block`` x ``block`` tile, best tiles first: seeds
    that are both suitable and spread over the grid (``noise`` per tile keeps the best tiles
    from all lying side by side). Cells with room to grow (SEED_ROOM free eligible
    neighbours) come first; in a tile without any, its best cramped cell comes after them,
    as a last resort. ``candidates``, when not empty, are the only cells to look at."""
    rows, cols = lu.shape
    nbr = (rows + block - 1) // block
    nbc = (cols + block - 1) // block
    nb = nbr * nbc
    best = np.full(2 * nb, -1, np.int64)  # [0, nb): with room; [nb, 2 nb): cramped
    score = np.full(2 * nb, -np.inf, np.float32)
    flat = lu.ravel()
    st = static.ravel()
    el = eligible.ravel()
    sparse = candidates.size > 0
    tile_r = np.arange(rows) // block * nbc  # tables, not divisions per cell
    tile_c = np.arange(cols) // block
    r, c = 0, -1
    for i in range(candidates.size if sparse else rows * cols):
        if sparse:
            cell = candidates[i]
            r = cell // cols
            c = cell - r * cols
        else:
            cell = i
            c += 1
            if c == cols:
                r, c = r + 1, 0
        b = tile_r[r] + tile_c[c]
        v = st[cell]
        if v <= score[b] or flat[cell] != FREE or not el[cell]:
            continue  # no better than its tile's best with room, or taken
        room = 0
        for k in range(8):
            rr = r + _OFFS_R[k]
            cc = c + _OFFS_C[k]
            if 0 <= rr < rows and 0 <= cc < cols and flat[rr * cols + cc] == FREE and el[rr * cols + cc]:
                room += 1
        if room >= SEED_ROOM:
            score[b] = v
            best[b] = cell
        elif best[b] < 0 and v > score[b + nb]:
            score[b + nb] = v
            best[b + nb] = cell
    for b in range(2 * nb):
        score[b] += noise[b % noise.size]
    out = np.empty(2 * nb, np.int64)
    m = 0
    for half in range(2):
        part = score[half * nb:(half + 1) * nb]
        for i in np.argsort(-part, kind="mergesort"):
            if best[half * nb + i] >= 0:
                out[m] = best[half * nb + i]
                m += 1
    return out[:m]


NO_CANDIDATES = np.empty(0, np.int64)


def candidate_cells(mask: np.ndarray) -> np.ndarray:
    """The cells of ``mask`` as a list when they are few (grow and block_seeds then skip
    scanning the whole grid), else NO_CANDIDATES."""
    cells = np.flatnonzero(mask)
    return cells if cells.size * 4 < mask.size else NO_CANDIDATES


# --- the baseline ---------------------------------------------------------------------------

def allocation_order(counts: dict[str, int]) -> list[str]:
    """PRIORITY, with the largest filler candidate moved to the end (one with an adjacency
    rule counts half: as the filler it could not keep it), and a land use whose adjacency
    rule names the filler (DEPENDS) just before it."""
    filler = max(FILLER_CANDIDATES, key=lambda k: (counts.get(k, 0) / (2 if k in DEPENDS else 1),
                                                   -FILLER_CANDIDATES.index(k)))
    order = [k for k in PRIORITY if k != filler]
    late = [k for k in order if k in DEPENDS and filler in NEAR[DEPENDS[k]]]
    return [k for k in order if k not in late] + late + [filler]


def min_patch_cells(interval: dict, cellsize: float) -> int:
    """The land use's minimum mapping unit in cells; at least 2 (no one-cell patch)."""
    ha = interval.get("min_patch_ha") or 0.0
    return max(2, int(np.ceil(ha * 1e4 / cellsize ** 2 - 1e-9)))


def eligibility(key: str, ch: Characteristics, interval: dict, tree_line: float,
                relaxed: set[str]) -> np.ndarray:
    """Cells inside the land use's suitability intervals, less those already relaxed, and
    inside the hard rules for towns (below the tree line, up to TOWN_MAX_SLOPE) until the
    step "hard" gives them up."""
    ok = np.ones(ch.elevation.shape, bool)
    if "all" not in relaxed:
        limits = (("max_distance", ch.distance), ("max_height_difference", ch.height_difference),
                  ("max_slope", ch.slope))
        for name, values in limits:
            if interval.get(name) is not None and name not in relaxed:
                ok &= values <= interval[name]
        if _applies("tree_line", key, interval) and "tree_line" not in relaxed:
            ok &= ch.elevation <= tree_line
    if key == "artificial_surfaces" and "hard" not in relaxed:
        ok &= (ch.elevation <= tree_line) & (ch.slope <= TOWN_MAX_SLOPE)
    return ok


def place(lu: np.ndarray, key: str, count: int, ch: Characteristics, plan, static: np.ndarray,
          rng: np.random.Generator, *, seeds: np.ndarray | None = None,
          restrict: np.ndarray | None = None, notes: list[Note], what: str = "") -> int:
    """Grow ``count`` cells of land use ``key`` on the free cells of ``lu``, relaxing its
    intervals in RELAXATION_ORDER when they leave too few cells.

    Baseline (no ``restrict``): patches start only where free eligible ground has room for
    the minimum mapping unit; ``seeds`` (towns: the developing centres) are the only places
    patches start from at first; once growth stalls, the next patch starts on the feasible
    ground nearest to the land use's cells. ``restrict`` limits the cells it may take at all
    (policy cases: the released cells); then seeds go anywhere in it, as they must to take
    every released cell."""
    code = CODES[key]
    interval = plan.intervals[key]
    w_nb = np.float32(neighbour_weight(plan.controllers[key]))
    min_nb = int(interval["min_neighbours"] or 0)
    patch_cells = max(1.0, interval["patch_ha"] * 1e4 / (plan.cellsize ** 2))
    n_plant = max(1, int(round(count / patch_cells)))
    block = max(2, int(np.sqrt(patch_cells)))
    compact = restrict is None
    mmu = min_patch_cells(interval, plan.cellsize) if compact else YOUNG_PATCH
    relaxed: set[str] = set()
    placed = 0
    steps = [None, *RELAXATION_ORDER]
    for step in steps:
        if step is not None:
            if step != "all" and not _applies(step, key, interval):
                continue
            relaxed.add(step)
            notes.append(Note("relaxation", f"{what}{key}: {count - placed} of {count} cells did not fit "
                                            f"its intervals; relaxed {_describe(step, interval, plan)}"))
        eligible = eligibility(key, ch, interval, plan.spec.tree_line, relaxed)
        if restrict is not None:
            eligible &= restrict
        candidates = candidate_cells(eligible) if restrict is not None else NO_CANDIDATES
        while placed < count:  # fresh seeds until the intervals leave no free cell
            left = count - placed
            young = min(mmu, left)
            if not compact:
                order = block_seeds(lu, static, eligible, block, seed_noise(lu.shape, block, rng), candidates)
                n_first = n_plant if placed == 0 else 0
                quotas = patch_quotas(order.size, patch_cells, rng)
            else:
                feasible = roomy(lu, eligible, young)
                if seeds is not None and placed == 0 and step is None:
                    order = seeds.astype(np.int64)
                    order = order[feasible.ravel()[order]]  # towns start at the centres
                    n_first = order.size
                    quotas = np.full(order.size, -(-count // max(1, order.size)), np.int64)
                elif seeds is not None or placed > 0:
                    order = nearest_seeds(lu, code, feasible, static, ch)
                    n_first = 1
                    quotas = np.full(order.size, left, np.int64)
                else:
                    order = block_seeds(lu, static, feasible, block, seed_noise(lu.shape, block, rng),
                                        candidates)
                    n_first = n_plant
                    quotas = patch_quotas(order.size, patch_cells, rng)
            got = grow(lu, np.uint8(code), static, eligible, left, order, n_first, quotas, w_nb,
                       min_nb, candidates, young)
            placed += got
            if got == 0:
                break
        if placed >= count:
            break
    return placed


def roomy(lu: np.ndarray, eligible: np.ndarray, cells: int) -> np.ndarray:
    """Free eligible cells in 8-connected regions of at least ``cells``: where a patch of its
    minimum mapping unit fits."""
    free = eligible & (lu == FREE)
    if cells <= 1:
        return free
    lab, sizes, _ = _components(free.view(np.uint8).ravel(), *free.shape)  # free and taken regions
    return (sizes >= cells)[lab].reshape(free.shape) & free

NEAREST_SEEDS = 64


def nearest_seeds(lu: np.ndarray, code: int, feasible: np.ndarray, static: np.ndarray,
                  ch: Characteristics) -> np.ndarray:
    """Up to NEAREST_SEEDS feasible cells, nearest to the land use's cells first (to the
    developing centres while it has none); suitability breaks ties within a cell's width."""
    cells = np.flatnonzero(feasible)
    if cells.size == 0:
        return cells.astype(np.int64)
    mine = lu == code
    if mine.any():
        dist = distance_to(~mine).ravel()[cells]
    else:
        dist = ch.distance.ravel()[cells] / ch.cellsize
    score = dist - static.ravel()[cells]
    if cells.size > NEAREST_SEEDS:
        part = np.argpartition(score, NEAREST_SEEDS)[:NEAREST_SEEDS]
        cells, score = cells[part], score[part]
    return cells[np.argsort(score, kind="stable")].astype(np.int64)


def seed_noise(shape: tuple[int, int], block: int, rng: np.random.Generator) -> np.ndarray:
    tiles = -(-shape[0] // block) * -(-shape[1] // block)
    return (rng.random(tiles, dtype=np.float32) * np.float32(SEED_RANDOMNESS))


def patch_quotas(count: int, patch_cells: float, rng: np.random.Generator) -> np.ndarray:
    """Sizes of the patches to grow: log-normal around ``patch_cells``; real patches vary."""
    return np.maximum(1, np.round(patch_cells * rng.lognormal(0.0, PATCH_SPREAD, count))).astype(np.int64)


def _applies(step: str, key: str, interval: dict) -> bool:
    if step == "tree_line":
        return key in BELOW_TREE_LINE and key != "artificial_surfaces"
    if step == "hard":
        return key == "artificial_surfaces"
    return interval.get(step) is not None


def _describe(step: str, interval: dict, plan) -> str:
    if step == "tree_line":
        return f"tree line ({plan.spec.tree_line:g} m)"
    if step == "all":
        return "all intervals (any free cell)"
    if step == "hard":
        return (f"the rules for towns (below the tree line, {plan.spec.tree_line:g} m, and on slopes "
                f"up to {TOWN_MAX_SLOPE:g} deg): nothing else could hold the share")
    unit = {"max_slope": " deg", "max_distance": " m", "max_height_difference": " m"}[step]
    return f"{step} ({interval[step]:g}{unit})"


def distribute_baseline(counts: dict[str, int], suit: Suitability, centres: np.ndarray, plan,
                        rng: np.random.Generator, notes: list[Note],
                        water: np.ndarray | None = None) -> np.ndarray:
    """The baseline land-use map (uint8 codes) holding exactly ``counts`` cells per land use.
    ``water``: the water cells already placed (engine.water: rivers and lakes), first; nothing
    else places or moves water."""
    ch = suit.ch
    shape = ch.elevation.shape
    lu = np.zeros(shape, np.uint8)
    if water is not None:
        lu[water] = CODES["water_bodies"]
        counts = {**counts, "water_bodies": 0}
    order = allocation_order(counts)
    filler = order[-1]
    tree_line = plan.spec.tree_line
    above = ch.elevation > tree_line
    centre_cells = (centres[:, 0].astype(np.int64) * shape[1] + centres[:, 1])
    for i, key in enumerate(order):
        count = counts.get(key, 0)
        if count == 0:
            continue
        if key in DEPENDS:  # the adjacency rule, on what stands now (and the filler's ground to be)
            near = DEPENDS[key]
            # forest stops at the tree line
            ground = (lu == FREE) & ~above if filler == "forest" else lu == FREE
            suit.measure_near(lu, near, extra=ground if filler in NEAR[near] else None)
        if i == len(order) - 1:  # the filler takes what is left
            if key == "forest":
                left = _clear_above_tree_line(lu, above, suit)
                if left:
                    notes.append(Note("relaxation", f"forest: {left} cells above the tree line "
                                                    f"({tree_line:g} m): no other land use was left to "
                                                    "take them"))
            lu[lu == FREE] = CODES[key]
            continue
        static = suit.static(key)
        if key in ALPINE and "forest" in order[i + 1:] and above.any():
            static = static + above.astype(np.float32)  # alpine cells first while forest waits
        if key == "open_spaces" and not above.any():
            # no ground above the tree line: no pattern, equal chances everywhere (report)
            static = rng.random(shape, dtype=np.float32)
        place(lu, key, count, ch, plan, static, rng,
              seeds=centre_cells if key == "artificial_surfaces" else None, notes=notes)
    sieve_baseline(lu, suit, plan)
    return lu


def sieve_baseline(lu: np.ndarray, suit: Suitability, plan, fixed: tuple[int, ...] = ()) -> int:
    """The baseline's minimum mapping units: `sieve` with the plan's patch sizes, tree line and
    town slopes; ``fixed``: more grid values that never move (roads laid after placement)."""
    ch = suit.ch
    mmu = {CODES[k]: min_patch_cells(plan.intervals[k], plan.cellsize) for k in KEYS}
    return sieve(lu, mmu, ch.elevation > plan.spec.tree_line, ch.slope > TOWN_MAX_SLOPE, suit.jitter, fixed)


def _clear_above_tree_line(lu: np.ndarray, above: np.ndarray, suit: Suitability) -> int:
    """Before forest fills the rest: free cells above the tree line swap with the least
    suitable cells of the alpine land uses below it (counts stay). Returns what is left."""
    free_above = np.flatnonzero((lu == FREE).ravel() & above.ravel())
    if free_above.size == 0:
        return 0
    flat = lu.ravel()
    below = ~above.ravel()
    for key in ALPINE_LAST:
        if free_above.size == 0:
            break
        cells = np.flatnonzero((flat == CODES[key]) & below)
        take = min(cells.size, free_above.size)
        if take == 0:
            continue
        worst = cells[np.argsort(suit.static(key).ravel()[cells], kind="stable")[:take]]
        flat[worst] = FREE
        flat[free_above[:take]] = CODES[key]
        free_above = free_above[take:]
    return int(free_above.size)


# --- the minimum mapping unit ---------------------------------------------------------------

SIEVE_ROUNDS = 3


def sieve(lu: np.ndarray, mmu: dict[int, int], above: np.ndarray, steep: np.ndarray,
          jitter: np.ndarray, fixed_codes: tuple[int, ...] = ()) -> int:
    """Merge every patch smaller than its land use's minimum mapping unit (``mmu``: code ->
    cells) into the land use it borders most; that land use gives as many cells back where
    the first one's larger patches border it (their bays first), so every count stays exact.
    Water (placed by engine.water) is never moved; towns never go above the tree line or onto
    steep cells, nor does forest above it (arable land's tree line may have been relaxed). A
    land use's largest patch stays, however small. Returns the cells moved."""
    table = np.zeros(256, np.int64)
    for code, cells in mmu.items():
        table[code] = cells
    fixed = np.zeros(256, np.bool_)
    fixed[CODES["water_bodies"]] = True
    fixed[list(fixed_codes)] = True
    below_only = np.zeros(256, np.bool_)
    below_only[[CODES["artificial_surfaces"], CODES["forest"]]] = True  # the others' tree line relaxes
    gentle_only = np.zeros(256, np.bool_)
    gentle_only[CODES["artificial_surfaces"]] = True
    moved = 0
    for _ in range(SIEVE_ROUNDS):
        m = _sieve_round(lu, table, fixed, below_only, gentle_only, above, steep, jitter)
        moved += m
        if m == 0:
            break
    return moved


@njit(cache=True)
def _find(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(cache=True)
def _components(flat, rows, cols):
    """8-connected patches of equal code, numbered by their first cell in raster order: each
    cell's patch, and each patch's size and code. One raster pass of union-find over the
    neighbours already seen (4x faster than a flood fill), then one pass numbering the roots."""
    n = rows * cols
    lab = np.empty(n, np.int32)
    parent = np.empty(n, np.int32)
    m = 0
    for r in range(rows):
        for c in range(cols):
            i = r * cols + c
            v = flat[i]
            if r > 0 and flat[i - cols] == v:
                lab[i] = lab[i - cols]  # N: W, NW and NE touch it, so are joined to it already
                continue
            a = -1
            if c > 0:
                if flat[i - 1] == v:
                    a = lab[i - 1]
                elif r > 0 and flat[i - cols - 1] == v:
                    a = lab[i - cols - 1]
            if r > 0 and c < cols - 1 and flat[i - cols + 1] == v:
                if a < 0:
                    a = lab[i - cols + 1]
                else:  # NE joins W or NW: the smaller root (the earlier label) stays
                    x, y = _find(parent, a), _find(parent, lab[i - cols + 1])
                    parent[max(x, y)] = min(x, y)
            if a < 0:
                a = m
                parent[m] = m
                m += 1
            lab[i] = a
    final = np.empty(m, np.int32)
    k = 0
    for x in range(m):  # a root is the first label of its patch: numbered in raster order
        root = _find(parent, x)
        if root == x:
            final[x] = k
            k += 1
        else:
            final[x] = final[root]
    sizes = np.zeros(k, np.int64)
    codes = np.empty(k, np.uint8)
    for i in range(n):
        p = final[lab[i]]
        lab[i] = p
        sizes[p] += 1
        codes[p] = flat[i]
    return lab, sizes, codes


@njit(cache=True)
def _may_take(code, cell, below_only, gentle_only, above, steep):
    return not (below_only[code] and above[cell]) and not (gentle_only[code] and steep[cell])


@njit(cache=True)
def _uniform(flat, i, cols, v):
    """All 8 neighbours of the inner cell ``i`` hold ``v``."""
    return (flat[i - cols - 1] == v and flat[i - cols] == v and flat[i - cols + 1] == v
            and flat[i - 1] == v and flat[i + 1] == v
            and flat[i + cols - 1] == v and flat[i + cols] == v and flat[i + cols + 1] == v)


@njit(cache=True)
def _mark(mixed, cell, rows, cols):
    """A changed cell and its neighbours may border another code now."""
    r, c = cell // cols, cell % cols
    for rr in range(max(r - 1, 0), min(r + 2, rows)):
        for cc in range(max(c - 1, 0), min(c + 2, cols)):
            mixed[rr * cols + cc] = True


@njit(cache=True)
def _sieve_round(lu, mmu, fixed, below_only, gentle_only, above2, steep2, jitter2):
    rows, cols = lu.shape
    n = rows * cols
    flat = lu.ravel()
    above = above2.ravel()
    steep = steep2.ravel()
    jitter = jitter2.ravel()
    lab, sizes, codes = _components(flat, rows, cols)
    n_p = sizes.size
    largest = np.full(256, -1, np.int64)  # each code's largest patch stays
    for p in range(n_p):
        if largest[codes[p]] < 0 or sizes[p] > sizes[largest[codes[p]]]:
            largest[codes[p]] = p
    small = np.full(n_p, -1, np.int64)  # patch -> row in the tables below
    n_small = 0
    for p in range(n_p):
        if sizes[p] < mmu[codes[p]] and not fixed[codes[p]] and largest[codes[p]] != p:
            small[p] = n_small
            n_small += 1
    if n_small == 0:
        return 0
    nc = int(codes.max()) + 1  # the tables below span the codes on the grid, not all 256
    # what each code can give back to another: its cells bordering that code's larger
    # patches, which that code may take; and which cells border another code at all
    capacity = np.zeros((nc, nc), np.int64)  # [to whom, from whom]
    seen = np.zeros(nc, np.bool_)
    mixed = np.zeros(n, np.bool_)  # a cell with a neighbour of another code (or once had one)
    for r in range(rows):
        inner = 0 < r < rows - 1
        for c in range(cols):
            cell = r * cols + c
            own = flat[cell]
            if inner and 0 < c < cols - 1 and _uniform(flat, cell, cols, own):
                continue
            for k in range(8):
                rr = r + _OFFS_R[k]
                cc = c + _OFFS_C[k]
                if 0 <= rr < rows and 0 <= cc < cols:
                    nb = rr * cols + cc
                    other = flat[nb]
                    if other != own:
                        mixed[cell] = True
                        if not fixed[own] and not seen[other] and small[lab[nb]] < 0:
                            seen[other] = True
                            if _may_take(other, cell, below_only, gentle_only, above, steep):
                                capacity[other, own] += 1
            if mixed[cell]:
                for k in range(8):  # reset
                    rr = r + _OFFS_R[k]
                    cc = c + _OFFS_C[k]
                    if 0 <= rr < rows and 0 <= cc < cols:
                        seen[flat[rr * cols + cc]] = False
    border = np.zeros((n_small, nc), np.int64)
    high = np.zeros(n_small, np.bool_)  # a cell of the patch above the tree line
    rough = np.zeros(n_small, np.bool_)  # a steep cell
    in_small = np.empty(n, np.int64)  # the cells of small patches, in raster order
    n_in = 0
    for cell in range(n):
        i = small[lab[cell]]
        if i < 0:
            continue
        in_small[n_in] = cell
        n_in += 1
        high[i] |= above[cell]
        rough[i] |= steep[cell]
        r, c = cell // cols, cell % cols
        for k in range(8):
            rr = r + _OFFS_R[k]
            cc = c + _OFFS_C[k]
            if 0 <= rr < rows and 0 <= cc < cols:
                other = flat[rr * cols + cc]
                if other != flat[cell]:
                    border[i, other] += 1
    to = np.zeros(n_small, np.int64)
    debt = np.zeros((nc, nc), np.int64)  # [from, to]: cells "to" owes back to "from"
    for p in range(n_p):
        i = small[p]
        if i < 0:
            continue
        best = 0
        for code in range(1, nc):
            barred = (below_only[code] and high[i]) or (gentle_only[code] and rough[i])
            if (border[i, code] > 0 and not fixed[code] and not barred
                    and capacity[codes[p], code] >= sizes[p]):
                if best == 0 or border[i, code] > border[i, best]:
                    best = code
        to[i] = best
        if best > 0:
            debt[codes[p], best] += sizes[p]
            capacity[codes[p], best] -= sizes[p]
    for j in range(n_in):
        cell = in_small[j]
        i = small[lab[cell]]
        if to[i] > 0:
            flat[cell] = to[i]
            _mark(mixed, cell, rows, cols)
    moved = 0
    cand = np.empty(n, np.int64)
    score = np.empty(n, np.float64)
    pick = np.empty(n, np.int64)
    for frm in range(1, nc):
        total = 0
        for code in range(nc):
            total += debt[frm, code]
        if total == 0:
            continue
        # the cells that can go back: of a debtor, bordering ``frm``, which may take them
        n_c = 0
        for cell in range(n):
            if not mixed[cell]:
                continue  # every neighbour holds its own code: none holds ``frm``
            owner = flat[cell]
            if owner == frm or debt[frm, owner] == 0:
                continue
            if not _may_take(frm, cell, below_only, gentle_only, above, steep):
                continue
            m = same_neighbours(flat, cell, cols, rows, frm)
            if m > 0:
                cand[n_c] = cell
                score[n_c] = m + jitter[cell]
                n_c += 1
        for code in range(1, nc):
            owe = debt[frm, code]
            if owe == 0:
                continue
            avail = 0
            for j in range(n_c):
                if flat[cand[j]] == code:
                    pick[avail] = j
                    avail += 1
            if avail < owe:  # not enough room at its edges: the small patches stay
                for t in range(n_in):
                    cell = in_small[t]
                    i = small[lab[cell]]
                    if to[i] == code and codes[lab[cell]] == frm:
                        flat[cell] = frm
                        _mark(mixed, cell, rows, cols)
                continue
            # the ``owe`` best-scored, ties to the earlier cell (what a stable sort takes first)
            cut = -np.partition(-score[pick[:avail]], owe - 1)[owe - 1]
            ties = owe
            for t in range(avail):
                if score[pick[t]] > cut:
                    ties -= 1
            for t in range(avail):
                s = score[pick[t]]
                if s > cut or (s == cut and ties > 0):
                    if s == cut:
                        ties -= 1
                    flat[cand[pick[t]]] = frm
                    _mark(mixed, cand[pick[t]], rows, cols)
            moved += owe
    return moved


# --- sub-land-uses --------------------------------------------------------------------------

#: Field layout for crops: strips FIELD_WIDTH x FIELD_LENGTH cells, oriented per region of
#: about FIELD_REGION_CELLS cells (a Voronoi tessellation with one direction per tile).
FIELD_WIDTH, FIELD_LENGTH, FIELD_REGION_CELLS = 4, 14, 4000


def field_ids(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A random rank per cell that is the same within a field strip: crops fill whole fields."""
    rows, cols = shape
    n_regions = max(1, rows * cols // FIELD_REGION_CELLS)
    pr, pc = rng.random(n_regions) * rows, rng.random(n_regions) * cols
    angle = rng.random(n_regions) * np.pi
    from scipy.spatial import cKDTree
    rr, cc = np.mgrid[0:rows, 0:cols]
    _, region = cKDTree(np.stack([pr, pc], 1)).query(np.stack([rr.ravel(), cc.ravel()], 1))
    region = region.reshape(shape)
    a = angle[region]
    u = np.floor((rr * np.cos(a) + cc * np.sin(a)) / FIELD_WIDTH).astype(np.int64)
    v = np.floor((-rr * np.sin(a) + cc * np.cos(a)) / FIELD_LENGTH).astype(np.int64)
    field = (region.astype(np.int64) * 1_000_003 + u * 7919 + v) & 0x7FFFFFFF
    _, inverse = np.unique(field, return_inverse=True)
    ranks = rng.permutation(inverse.max() + 1)
    return ranks[inverse.reshape(shape)]


def distribute_subs(lu: np.ndarray, weights: dict[str, dict[str, float]], dem: np.ndarray,
                    fields: np.ndarray | None, keep: np.ndarray | None = None) -> np.ndarray:
    """The sub-land-use map (uint16): inside each land use, its sub-land-uses by their weights,
    exact to the cell by largest remainder. Crops fill whole fields in random field order;
    forest types follow height (conifer highest, then mixed, broadleaved lowest).

    ``keep``, a policy case's baseline sub-land-use map: a cell whose land use the policy left
    alone keeps its sub-land-use as far as the policy's sub-shares allow, so the sub-land-uses
    change on the fewest cells (those that changed land use, and a type's surplus)."""
    sub = (lu.astype(np.uint16) * 100)
    flat = sub.ravel()
    for key in KEYS:
        w = weights.get(key) or {key: 1.0}
        if len(w) == 1:
            sub[lu == CODES[key]] = SUB_BY_KEY[next(iter(w))].code
            continue
        cells = np.flatnonzero(lu.ravel() == CODES[key])
        if key == "forest":
            order = cells[np.argsort(-dem.ravel()[cells], kind="stable")]
            names = sorted(w, key=lambda s: _FOREST_HEIGHT_ORDER.get(s, 1))
        else:
            order = cells[np.argsort(fields.ravel()[cells], kind="stable")]
            names = sorted(w, key=lambda s: SUB_BY_KEY[s].code)
        counts = largest_remainder({s: w[s] for s in names}, cells.size)
        free = np.ones(order.size, bool)  # in ``order``: cells not yet given a sub-land-use
        if keep is not None:
            before = keep.ravel()[order]
            for s in names:  # kept where it was, the first in order up to its count
                had = np.flatnonzero(before == SUB_BY_KEY[s].code)[:counts[s]]
                flat[order[had]] = SUB_BY_KEY[s].code
                free[had] = False
                counts[s] -= had.size
        rest = order[free]
        start = 0
        for s in names:
            flat[rest[start:start + counts[s]]] = SUB_BY_KEY[s].code
            start += counts[s]
    return sub


_FOREST_HEIGHT_ORDER = {"conifer": 0, "mixed_forest": 1, "forest": 1, "broadleaved": 2}


def largest_remainder(shares: dict[str, float], total: int) -> dict[str, int]:
    """Integer counts proportional to ``shares`` that sum to ``total`` exactly (Hamilton)."""
    s = sum(shares.values())
    if total == 0 or s <= 0:
        return {k: 0 for k in shares}
    raw = {k: v / s * total for k, v in shares.items()}
    counts = {k: int(np.floor(v)) for k, v in raw.items()}
    left = total - sum(counts.values())
    for k in sorted(raw, key=lambda k: (-(raw[k] - counts[k]), list(shares).index(k)))[:left]:
        counts[k] += 1
    return counts
