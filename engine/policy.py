"""Policy cases from the baseline (the report's section 3), in one of two modes (the spec's
``policy_mode``):

``plausible`` (the default): a growing land use extends its own patches. It grows at the edges
of its baseline patches (cells touching them first, then the most suitable of its frontier)
onto cells of the land uses that decrease, each giving up its least suitable cells first.
Where its edges hold no such cell it may take a cell of another changing land use, which then
regrows at its own edges: a conversion chain (arable next to a town becomes artificial, and
released pasture becomes arable). Chains are bounded: the changed cells are at most
CHAIN_BUDGET + 1 times the sum of the decreases. Whatever the edges cannot take goes to the
nearest cells of a decreasing land use, and a land use with no cell in the baseline starts as
in minimal mode.

``minimal``: the report's algorithm as written, the fewest changes:

1. every land use that decreases releases its cells of lowest suitability for it;
2. the land uses that increase take released cells by the most likely conversions
   (CONVERSIONS: abandoned agriculture -> shrubs -> semi-natural vegetation -> forest, as
   SIAT's methodology describes), each growing where it is most suitable;
3. nothing else changes, so the changed cells are exactly the sum of the decreases.

In both modes: water a policy adds follows the flow network (engine.water's river key: the
widest trunk widens first, then its tributaries), on low slopes only; a land use whose share is
printed as in the baseline keeps every cell (``hold_printed``); the cells in ``keep``
(the roads engine.landscape keeps) never change; new artificial surfaces stay below the tree line and on
slopes up to ARTIFICIAL_MAX_SLOPE. The transitions are counted from the maps.

The report's rules on policy changes (RULES) are broken by its own Table 1 (SE061: forest and
artificial surfaces decrease), so a broken rule is a warning, and the requested shares are met.
"""
from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit
from scipy.ndimage import minimum_filter

from . import hydrology
from .distribute import (
    FREE,
    block_seeds,
    candidate_cells,
    eligibility,
    grow,
    largest_remainder,
    patch_quotas,
    place,
    same_neighbours,
    seed_noise,
)
from .landuse import CODES, KEYS
from .notes import Note
from .suitability import distance_to, neighbour_weight
from .water import CHANNEL_KM2, HEAD_FRACTION, MAX_HALF_WIDTH, river_keys

#: For each land use that loses cells, where they most likely go, most likely first.
CONVERSIONS: dict[str, tuple[str, ...]] = {
    "arable_land": ("shrubs_herbaceous", "pastures", "permanent_crops", "semi_natural_vegetation",
                    "forest", "open_spaces", "artificial_surfaces", "water_bodies"),
    "permanent_crops": ("shrubs_herbaceous", "arable_land", "pastures", "semi_natural_vegetation",
                        "forest", "open_spaces", "artificial_surfaces", "water_bodies"),
    "pastures": ("shrubs_herbaceous", "arable_land", "permanent_crops", "semi_natural_vegetation",
                 "forest", "open_spaces", "artificial_surfaces", "water_bodies"),
    "shrubs_herbaceous": ("semi_natural_vegetation", "forest", "pastures", "arable_land",
                          "permanent_crops", "open_spaces", "artificial_surfaces", "water_bodies"),
    "semi_natural_vegetation": ("forest", "shrubs_herbaceous", "pastures", "arable_land",
                                "permanent_crops", "open_spaces", "artificial_surfaces", "water_bodies"),
    # forest lost to clearing or storm regrows as shrubs and transitional woodland first
    "forest": ("shrubs_herbaceous", "semi_natural_vegetation", "pastures", "arable_land",
               "permanent_crops", "open_spaces", "artificial_surfaces", "water_bodies"),
    "open_spaces": ("shrubs_herbaceous", "semi_natural_vegetation", "pastures", "forest",
                    "arable_land", "permanent_crops", "artificial_surfaces", "water_bodies"),
    # derelict built land: bare ground first, then spontaneous vegetation
    "artificial_surfaces": ("open_spaces", "shrubs_herbaceous", "semi_natural_vegetation", "pastures",
                            "arable_land", "permanent_crops", "forest", "water_bodies"),
    "water_bodies": ("open_spaces", "shrubs_herbaceous", "semi_natural_vegetation", "pastures",
                     "forest", "arable_land", "permanent_crops", "artificial_surfaces"),
}

#: The report's rules: (land use, allowed direction of change). 0: constant, -1: never
#: increases, +1: never decreases.
RULES = (("water_bodies", 0), ("artificial_surfaces", 0), ("arable_land", -1), ("forest", +1),
         ("semi_natural_vegetation", +1), ("shrubs_herbaceous", +1))

MODES = ("plausible", "minimal")
#: Extra cells a conversion chain may change, as a multiple of the sum of the decreases.
CHAIN_BUDGET = 1.0
#: New artificial surfaces never stand on steeper ground (degrees), nor above the tree line.
ARTIFICIAL_MAX_SLOPE = 25.0
#: ... and grow within this distance (m) of the baseline's towns, where it has any (farther
#: only where nothing nearer is left to take).
TOWN_REACH = 200.0
#: Key terms of edge growth, against suitability in [0, 1]: a cell touching the baseline patch
#: comes first (the patch grows out, not on); a cell of a decreasing land use before one that
#: starts a chain; a decreasing land use gives up its least suitable cells first; the most
#: likely conversions (CONVERSIONS) are preferred ...
TOUCH_BONUS = 0.6
CHAIN_PENALTY = 0.3
RELEASE_WEIGHT = 0.5
CONVERSION_BONUS = 0.1
#: ... and each ring farther from the baseline patch costs this: patches grow ring by ring,
#: compact, not out along a seam of good ground.
RING_PENALTY = 0.05
MAX_RING = 255.0
#: New water lies low: river cells at most this far (m) above the lowest ground within 500 m.
WATER_MAX_ABOVE = 30.0
#: Rounds of edge growth: each lets a displaced land use regrow at its edges.
ROUNDS = 4

_N = 256  # per-code arrays, indexed by land-use code


def rule_warnings(name: str, base: dict[str, int], policy: dict[str, int]) -> list[str]:
    out = []
    for key, allowed in RULES:
        delta = policy[key] - base[key]
        if (allowed == 0 and delta != 0) or (allowed < 0 and delta > 0) or (allowed > 0 and delta < 0):
            rule = {0: "stays constant", -1: "never increases", 1: "never decreases"}[allowed]
            out.append(f"{name}: {key} changes by {delta:+d} cells, though the report's rule says it {rule}")
    return out


def hold_printed(base_values: dict[str, float], values: dict[str, float], base_counts: dict[str, int],
                 counts: dict[str, int], shares: dict[str, float], name: str,
                 notes: list[Note]) -> dict[str, int]:
    """The policy's cell counts with every land use whose share is printed as in the baseline
    held at its baseline cells; the others share the cells left by their shares (largest
    remainder). Without this, normalising rounded shares (a policy summing to 99.9 %) moves
    cells of land uses the policy does not touch. Hectare scenarios have no printed shares."""
    if (any(k not in KEYS for k in (*base_values, *values))
            or not all(k in values and k in base_values for k in KEYS)):
        return counts
    scale_b = 100.0 if sum(base_values.values()) > 1.5 else 1.0
    scale_p = 100.0 if sum(values.values()) > 1.5 else 1.0
    held = [k for k in KEYS if math.isclose(base_values[k] / scale_b, values[k] / scale_p,
                                            rel_tol=1e-9, abs_tol=1e-12)]
    rest = [k for k in KEYS if k not in held]
    left = sum(base_counts.values()) - sum(base_counts[k] for k in held)
    if not held or (sum(shares[k] for k in rest) <= 0 and left > 0):
        return counts
    out = {k: base_counts[k] for k in held}
    out.update(largest_remainder({k: shares[k] for k in rest}, left) if rest else {})
    out = {k: out[k] for k in KEYS}
    if out != counts:
        notes.append(Note("normalisation", f"{name}: {', '.join(held)} printed as in the baseline, so kept "
                                           f"cell for cell; the other land uses share the {left} cells left "
                                           "(not the normalised shares)"))
    return out


def conversion_flows(base: dict[str, int], policy: dict[str, int]) -> list[tuple[str, str, int]]:
    """(from, to, cells): decreases matched to increases, most likely conversions first."""
    give = {k: base[k] - policy[k] for k in KEYS if base[k] > policy[k]}
    need = {k: policy[k] - base[k] for k in KEYS if policy[k] > base[k]}
    return _flows(give, need)


def _flows(give: dict[str, int], need: dict[str, int]) -> list[tuple[str, str, int]]:
    give, need = dict(give), dict(need)
    flows = []
    for rank in range(len(KEYS) - 1):
        for src in KEYS:
            if give.get(src, 0) == 0:
                continue
            dst = CONVERSIONS[src][rank]
            f = min(give[src], need.get(dst, 0))
            if f > 0:
                flows.append((src, dst, f))
                give[src] -= f
                need[dst] -= f
    return flows


_RELEASED = np.uint8(254)
_OTHER = np.uint8(255)


def release(own: np.ndarray, key: str, loss: int, static: np.ndarray, plan,
            rng: np.random.Generator) -> np.ndarray:
    """``loss`` cells of ``own`` (cells of ``key`` that may change) with the lowest
    suitability for it, as coherent patches (grown like land uses, on reversed suitability):
    whole fields fall idle, not single cells."""
    work = np.where(own, FREE, _OTHER).astype(np.uint8)
    unsuitable = (-static).astype(np.float32)
    patch_cells = max(1.0, plan.intervals[key]["patch_ha"] * 1e4 / plan.cellsize ** 2 / 4)
    block = max(2, int(np.sqrt(patch_cells)))
    w_nb = np.float32(neighbour_weight(plan.controllers[key]))
    candidates = candidate_cells(own)
    placed = 0
    while placed < loss:
        seeds = block_seeds(work, unsuitable, own, block, seed_noise(work.shape, block, rng), candidates)
        quotas = patch_quotas(seeds.size, patch_cells, rng)
        n_plant = max(1, int(round((loss - placed) / patch_cells)))
        got = grow(work, _RELEASED, unsuitable, own, loss - placed, seeds, n_plant, quotas, w_nb, 0,
                   candidates)
        placed += got
        if got == 0:
            break
    return work == _RELEASED


def river_order(dem: np.ndarray, routing: np.ndarray | None, cellsize: float, slope: np.ndarray,
                max_slope: float, water: np.ndarray | None = None) -> np.ndarray:
    """Cells in the order a policy's new water takes them: the channels of trunks and main
    tributaries (as engine.water starts its rivers) where they lie low (at most
    WATER_MAX_ABOVE above the lowest ground within 500 m), ring by ring out from the baseline's
    ``water`` (rivers widen), each ring by engine.water's river key (the widest trunk first);
    then every other cell by its height above that ground; never a slope above ``max_slope``."""
    if routing is None:
        routing = hydrology.priority_flood(dem.astype(np.float32), True, np.empty((0, 0), np.bool_))
    flow = hydrology.Flow(routing.astype(np.float32), cellsize)
    area = flow.area.reshape(dem.shape)
    head = max(CHANNEL_KM2 * 1e6, float(area.max()) * HEAD_FRACTION)
    key = river_keys(area, flow.receivers, head, MAX_HALF_WIDTH).ravel()
    radius = max(1, int(round(500.0 / cellsize)))
    above = (dem - minimum_filter(dem, size=2 * radius + 1, mode="nearest")).ravel()
    flat = (slope <= max_slope).ravel()
    channel = np.flatnonzero(flat & (key > 0) & (above <= WATER_MAX_ABOVE))
    ring = _rings(water.astype(np.uint8), np.uint8(1)).ravel() if water is not None and water.any() \
        else np.zeros(dem.size, np.float32)
    channel = channel[np.lexsort((-key[channel], ring[channel]))]
    rest = np.flatnonzero(flat & ~((key > 0) & (above <= WATER_MAX_ABOVE)))
    rest = rest[np.argsort(above[rest], kind="stable")]
    return np.concatenate([channel, rest]).astype(np.int64)


def derive_policy(base_lu: np.ndarray, counts: dict[str, int], suit, plan, rng: np.random.Generator,
                  name: str, notes: list[Note], *, mode: str = "plausible", keep: np.ndarray | None = None,
                  water_order=None, cache: dict | None = None):
    """(policy land-use map, changes grid, transitions {from: {to: cells}}).

    ``keep``: cells that never change (roads); ``water_order``: a callable giving the cells in
    the order new water takes them (``river_order``), called only when water grows; ``cache``:
    a dict kept across the policy cases of one baseline (what depends on the baseline only)."""
    cache = {} if cache is None else cache
    base_counts = np.bincount(base_lu.ravel(), minlength=_N).astype(np.int64)
    need = np.zeros(_N, np.int64)  # cells each land use (by code) still has to gain (< 0: lose)
    for k in KEYS:
        need[CODES[k]] = counts[k] - base_counts[CODES[k]]
    frozen = need == 0
    fixed = frozen[base_lu]
    if keep is not None:
        fixed |= keep
    decrease = int(need[need > 0].sum())
    extra = int(CHAIN_BUDGET * decrease) if mode == "plausible" else 0
    movable = ~frozen
    movable[[CODES["artificial_surfaces"], CODES["water_bodies"]]] = False  # towns and water stay put
    lu = base_lu.copy()

    water = CODES["water_bodies"]
    if need[water] > 0 and water_order is not None:  # 1. water along the flow network
        room = np.where(movable, np.int64(base_lu.size), np.int64(0))
        extra = _take_ranked(lu, base_lu, fixed, water_order(), np.uint8(water), need, room, extra)
    if decrease:
        # 2. a land use the baseline lacks starts by the most likely conversions
        absent = [k for k in KEYS if need[CODES[k]] > 0 and not (lu == CODES[k]).any()]
        if absent and mode == "plausible":
            _release_and_place(lu, base_lu, fixed, need, suit, plan, rng, name, notes, only=absent)
        if mode == "plausible":
            extra = _grow_edges(lu, base_lu, fixed, need, movable, suit, plan, extra, cache)  # 3. edges
            _nearest(lu, base_lu, fixed, need, suit, plan, name, notes, cache)  # 4. the nearest cells left
        _release_and_place(lu, base_lu, fixed, need, suit, plan, rng, name, notes)  # 5. the rest
    assert not need.any() and not (lu == FREE).any(), "every requested cell is placed"
    changes = np.where(lu != base_lu, base_lu * 10 + lu, 0).astype(np.uint8)
    return lu, changes, transitions_of(base_lu, lu)


def transitions_of(base_lu: np.ndarray, lu: np.ndarray) -> dict[str, dict[str, int]]:
    """{from: {to: cells}} of the changed cells, in land-use order."""
    changed = lu != base_lu
    pairs = np.bincount(base_lu[changed].astype(np.int64) * _N + lu[changed], minlength=_N * _N)
    out: dict[str, dict[str, int]] = {}
    for src in KEYS:
        for dst in KEYS:
            n = int(pairs[CODES[src] * _N + CODES[dst]])
            if n:
                out.setdefault(src, {})[dst] = n
    return out


def _hard_limits(key: str, ch, plan, base_lu: np.ndarray | None = None,
                 cache: dict | None = None) -> np.ndarray:
    """Cells a land use may never take: artificial surfaces above the tree line, on steep
    ground, or (given the baseline, where it has towns) beyond TOWN_REACH of its towns;
    forest above the tree line. ``cache``: as derive_policy's."""
    if key == "artificial_surfaces":
        out = (ch.elevation > plan.spec.tree_line) | (ch.slope > ARTIFICIAL_MAX_SLOPE)
        if base_lu is not None:
            town = np.uint8(CODES[key])
            if (base_lu == town).any():
                out |= _town_reach(base_lu, town, plan.cellsize, {} if cache is None else cache)
        return out
    if key == "forest":
        return ch.elevation > plan.spec.tree_line
    return np.zeros(ch.elevation.shape, bool)


def _grow_edges(lu, base_lu, fixed, need, movable, suit, plan, extra: int, cache: dict) -> int:
    """Each growing land use (artificial surfaces first, then the largest gains) extends its
    patches at their edges, in phases: onto the cells touching its baseline patches that
    decreasing land uses give up; then, where that left it short, by chains: onto a touching
    cell of a land use that can itself regrow at its edges (as many cells as its frontier holds
    of decreasing land uses), which it does in the next phase; and so on for ROUNDS; then
    outwards from the new edges, the same way. Returns the chain budget left."""
    ch = suit.ch
    if "own" not in cache:  # suitability of each cell for its baseline use
        own = np.zeros(base_lu.shape, np.float32)
        for k in KEYS:
            m = base_lu == CODES[k]
            own[m] = suit.static(k)[m]
        cache["own"] = own
    own = cache["own"]
    keys: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    allowed: dict[str, np.ndarray] = {}
    free = ~fixed
    for key in KEYS:
        if need[CODES[key]] != 0 or movable[CODES[key]]:
            if ("allowed", key) not in cache:
                interval = plan.intervals[key]
                cache["allowed", key] = (eligibility(key, ch, interval, plan.spec.tree_line,
                                                     {"max_distance", "max_height_difference"})
                                         & ~_hard_limits(key, ch, plan, base_lu, cache))
            allowed[key] = cache["allowed", key] & free
    none = np.zeros(_N, np.int64)
    regrow = [k for k in allowed if movable[CODES[k]]]  # what chains may displace, in one stack
    regrow_codes = np.array([CODES[k] for k in regrow], np.uint8)
    regrow_ok = np.stack([allowed[k] for k in regrow]) if regrow else np.zeros((0, *lu.shape), bool)
    phases = ([(True, chains) for _ in range(ROUNDS) for chains in (False, True)]
              + [(False, False), (False, True), (False, False)])
    stalled = False  # a chain phase at the patches displaced nothing: later rounds would not either
    for touching, chains in phases:
        if not need.any():
            break
        if touching and stalled:
            continue
        if chains:
            lim = _regrow_room(lu, base_lu, need, regrow_codes, regrow_ok) if extra > 0 else none
            if not lim.any():
                stalled = touching
                continue
        before = extra
        growers = [k for k in KEYS if need[CODES[k]] > 0 and k != "water_bodies" and (lu == CODES[k]).any()]
        growers.sort(key=lambda k: (k != "artificial_surfaces", -need[CODES[k]], KEYS.index(k)))
        for key in growers:
            code = CODES[key]
            if key not in keys:
                if ("key", key) not in cache:
                    cache["key", key] = _edge_key(key, base_lu, own, suit)
                grow_key, touch = cache["key", key]
                near = allowed[key] & touch
                cells = np.flatnonzero(near.ravel())
                keys[key] = (grow_key, near, *_without_own(cells[_descending(grow_key.ravel()[cells])],
                                                           base_lu, code, grow_key))
            grow_key, near, near_cells, near_next = keys[key]
            room = none
            if chains:
                room = lim
                saved, lim[code] = lim[code], 0  # never displaces itself
            ok, cand, nxt = (near, near_cells, near_next) if touching else (allowed[key], NO_CELLS, NO_KEYS)
            w_nb = float(neighbour_weight(plan.controllers[key]))
            if cand.size or not touching:
                batch = FRONTIER_FACTOR * int(need[code]) + 256
                _, extra = _edge_grow(lu, base_lu, np.uint8(code), grow_key, ok, cand, nxt, batch, need,
                                      room, extra, w_nb, CHAIN_PENALTY)
            if chains:
                lim[code] = saved
        if chains and extra == before:
            stalled = touching
    return extra


NO_CELLS = np.empty(0, np.int64)
NO_KEYS = np.empty(0, np.float32)


def _without_own(order: np.ndarray, base_lu: np.ndarray, code: int, key: np.ndarray):
    """``order`` less the land use's own baseline cells (edge growth always passes over them:
    most of the cells touching its patches), and for each cell left the key of the cell that
    followed the previous one left in ``order``: what the batch test compared (same choices)."""
    kept = np.flatnonzero(base_lu.ravel()[order] != code)
    after = np.concatenate(([0], kept[:-1] + 1)) if kept.size else kept
    return order[kept], key.ravel()[order[after]]


def _descending(values: np.ndarray) -> np.ndarray:
    """Order of ``values``, largest first, to 1/65535 of their range: a radix sort of 16-bit
    keys (numpy's stable sort of uint16), several times faster than sorting floats."""
    if values.size == 0:
        return np.empty(0, np.int64)
    lo, hi = float(values.min()), float(values.max())
    q = ((hi - values) * (65535.0 / max(hi - lo, 1e-9))).astype(np.uint16)
    return np.argsort(q, kind="stable")
#: Edge growth queues its frontier cells (best static key first) in batches of
#: FRONTIER_FACTOR x need, the next when the queue's best falls below them: heaps stay small.
FRONTIER_FACTOR = 4


def _regrow_room(lu, base_lu, need, codes: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Per code: how many cells a chain may take from a movable land use (``codes``, each
    with the cells it may take, ``ok``), the cells of decreasing land uses on its own frontier
    that it could regrow on."""
    losing = (need < 0)[lu] & (lu == base_lu)
    lim = np.zeros(_N, np.int64)
    lim[codes] = np.minimum(_frontier_counts(lu, losing, ok, codes), int(-need[need < 0].sum()))
    return lim


def _edge_key(key: str, base_lu: np.ndarray, own: np.ndarray, suit) -> tuple[np.ndarray, np.ndarray]:
    """Static part of a cell's edge-growth key for ``key`` (see TOUCH_BONUS), and the cells
    touching its baseline patches."""
    code = CODES[key]
    rings = _rings(base_lu, np.uint8(code))  # once per land use: its key is kept in the cache
    touch = rings < 1.5
    conv = np.zeros(_N, np.float32)
    for src in KEYS:
        if src != key:
            conv[CODES[src]] = CONVERSION_BONUS * (1.0 - CONVERSIONS[src].index(key) / (len(KEYS) - 1))
    grow_key = _edge_sum(suit.static(key), own, rings, touch, base_lu, conv, np.float32(RELEASE_WEIGHT),
                         np.float32(TOUCH_BONUS), np.float32(RING_PENALTY))
    return grow_key, touch


@njit(cache=True)
def _edge_sum(st, own, rings, touch, base, conv, rw, tb, rp):
    """st - rw own + tb touch - rp rings + conv[base] in float32, term by term as numpy
    would, in one pass instead of six."""
    rows, cols = st.shape
    out = np.empty((rows, cols), np.float32)
    for r in range(rows):
        for c in range(cols):
            out[r, c] = (st[r, c] - rw * own[r, c] + tb * np.float32(touch[r, c])
                         - rp * rings[r, c] + conv[base[r, c]])
    return out


def _town_reach(base_lu: np.ndarray, town, cellsize: float, cache: dict) -> np.ndarray:
    """Cells beyond TOWN_REACH of the baseline's towns, once for all the policy cases (a mask,
    not the rings: a quarter of their memory)."""
    if "beyond_reach" not in cache:
        cache["beyond_reach"] = _rings(base_lu, town) > TOWN_REACH / cellsize
    return cache["beyond_reach"]


@njit(cache=True)
def _rings(lu, code):
    """Distance (cells) of every cell to the nearest cell of ``code``: a two-pass chamfer with
    steps 1 and sqrt 2 (never under the Euclidean distance, at most 8 % over), capped at
    MAX_RING. In float32 throughout (rounding each step is monotone: the same minima as in
    double), inner cells without bounds tests."""
    rows, cols = lu.shape
    flat = lu.ravel()
    one = np.float32(1.0)
    diag = np.float32(np.sqrt(2.0))
    d = np.full(rows * cols, np.float32(MAX_RING), np.float32)
    for r in range(rows):
        row = r * cols
        for c in range(cols):
            i = row + c
            if flat[i] == code:
                d[i] = 0.0
                continue
            v = d[i]
            if c > 0:
                v = min(v, d[i - 1] + one)
            if r > 0:
                u = i - cols
                v = min(v, d[u] + one)
                if c > 0:
                    v = min(v, d[u - 1] + diag)
                if c < cols - 1:
                    v = min(v, d[u + 1] + diag)
            d[i] = v
    for r in range(rows - 1, -1, -1):
        row = r * cols
        for c in range(cols - 1, -1, -1):
            i = row + c
            v = d[i]
            if c < cols - 1:
                v = min(v, d[i + 1] + one)
            if r < rows - 1:
                w = i + cols
                v = min(v, d[w] + one)
                if c > 0:
                    v = min(v, d[w - 1] + diag)
                if c < cols - 1:
                    v = min(v, d[w + 1] + diag)
            d[i] = v
    return d.reshape(rows, cols)


def _nearest(lu, base_lu, fixed, need, suit, plan, name: str, notes: list[Note], cache: dict) -> None:
    """What edge growth could not take: the unchanged cells of decreasing land uses nearest to
    each growing land use's patches, the most suitable first at equal distance; beyond the
    hard limits (tree line, slope) only where the decreasing land uses hold nothing else."""
    ch = suit.ch
    for key in KEYS:
        code = CODES[key]
        if need[code] <= 0 or key == "water_bodies" or not (lu == code).any():
            continue
        terrain = _hard_limits(key, ch, plan)
        for limits, beyond in ((_hard_limits(key, ch, plan, base_lu, cache), None),
                               (terrain, "the reach of the towns"),
                               (np.zeros_like(terrain), "its hard limits (tree line, slope)")):
            if need[code] <= 0:
                break
            cand = np.flatnonzero(((need < 0)[lu] & (lu == base_lu) & ~fixed & ~limits).ravel())
            if cand.size == 0:
                continue
            if beyond and key in ("artificial_surfaces", "forest"):
                notes.append(Note("note", f"{name}: {key}: {int(need[code])} cells beyond {beyond}: the "
                                          "land uses that decrease hold no other cells"))
            dist = distance_to(lu != code).ravel()[cand]
            order = cand[np.lexsort((-suit.static(key).ravel()[cand], np.round(dist)))]
            _take_ranked(lu, base_lu, fixed, order, np.uint8(code), need, np.zeros(_N, np.int64), 0)


def _release_and_place(lu, base_lu, fixed, need, suit, plan, rng, name, notes, only=None) -> None:
    """The report's algorithm on what is still to move: decreasing land uses release their
    least suitable cells, increasing ones take them by the most likely conversions (``only``:
    just the flows to these land uses)."""
    give = {k: int(-need[CODES[k]]) for k in KEYS if need[CODES[k]] < 0}
    want = {k: int(need[CODES[k]]) for k in KEYS if need[CODES[k]] > 0}
    flows = [f for f in _flows(give, want) if only is None or f[1] in only]
    if not flows:
        return
    released_from = np.zeros(base_lu.shape, np.uint8)
    for src in KEYS:
        loss = sum(n for s, _, n in flows if s == src)
        if loss:
            code = CODES[src]
            mine = (lu == code) & (lu == base_lu) & ~fixed
            worst = release(mine, src, loss, suit.static(src), plan, rng)
            lu[worst] = FREE
            released_from[worst] = code
    for src, dst, cells in flows:
        pool = (released_from == CODES[src]) & (lu == FREE)
        limits = _hard_limits(dst, suit.ch, plan)
        got = place(lu, dst, cells, suit.ch, plan, suit.static(dst), rng, restrict=pool & ~limits,
                    notes=notes, what=f"{name}: ")
        if got < cells:  # the released cells allow no better
            notes.append(Note("relaxation", f"{name}: {dst}: {cells - got} cells placed beyond its hard "
                                            "limits (tree line, slope)"))
            got += place(lu, dst, cells - got, suit.ch, plan, suit.static(dst), rng, restrict=pool,
                         notes=notes, what=f"{name}: ")
        need[CODES[src]] += cells
        need[CODES[dst]] -= got


@njit(cache=True)
def _take_ranked(lu, base, fixed, order, code, need, room, extra):
    """Take cells in ``order`` for ``code`` while it needs them: cells of decreasing land uses,
    or (chain budget ``extra`` permitting) of those with ``room`` (per code, as in
    ``_edge_grow``); unchanged, unfixed cells only.
    Updates ``need``; returns the budget left."""
    flat = lu.ravel()
    bf = base.ravel()
    fx = fixed.ravel()
    for i in range(order.size):
        if need[code] <= 0:
            break
        cell = order[i]
        src = flat[cell]
        if src == code or src != bf[cell] or fx[cell]:
            continue
        if need[src] >= 0:
            if room[src] <= 0 or extra <= 0:
                continue
            extra -= 1
            room[src] -= 1
        flat[cell] = code
        need[code] -= 1
        need[src] += 1
    return extra


@njit(cache=True)
def _edge_grow(lu, base, code, key, eligible, cand, cand_next, batch, need, room, extra, w_nb, penalty):
    """Grow ``code`` from its cells on the map into eligible, unchanged neighbouring cells,
    the best key first (``key`` + ``w_nb`` per same-use neighbour, less ``penalty`` for a
    cell that starts a chain), while it needs cells. ``cand``: the cells its frontier starts
    among, best static key first, queued ``batch`` at a time (empty: every cell next to its
    cells, at once); the next batch is queued when the queue's best falls below
    ``cand_next[i]``, i the next of ``cand`` (see ``_without_own``). A cell of a decreasing
    land use is taken outright; one of another land use with ``room`` left (per code) costs a
    cell of it and of the chain budget ``extra`` and leaves its land use a cell to regrow.
    Returns (cells taken, budget left)."""
    rows, cols = lu.shape
    flat = lu.ravel()
    bf = base.ravel()
    kf = key.ravel()
    el = eligible.ravel()
    same = np.full(flat.size, -1, np.int8)  # same-use neighbours, counted when first needed
    heap = [(np.float64(0.0), np.int64(0))]
    heap.pop()
    nxt = 0  # next of ``cand`` to queue
    if cand.size == 0:  # the whole frontier of its cells
        for cell in range(flat.size):
            if flat[cell] != code:
                continue
            r = cell // cols
            c = cell - r * cols
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    rr = r + dr
                    cc = c + dc
                    if (dr or dc) and 0 <= rr < rows and 0 <= cc < cols:
                        nb = rr * cols + cc
                        src = flat[nb]
                        if same[nb] >= 0 or src == code or src != bf[nb] or not el[nb] \
                                or (need[src] >= 0 and room[src] <= 0):
                            continue
                        m = same_neighbours(flat, nb, cols, rows, code)
                        same[nb] = m
                        heapq.heappush(heap, (-(kf[nb] + w_nb * m), np.int64(nb)))
    placed = 0
    while need[code] > 0:
        if nxt < cand.size and (len(heap) == 0 or -heap[0][0] < cand_next[nxt]):
            queued = 0
            while nxt < cand.size and queued < batch:
                cell = cand[nxt]
                nxt += 1
                src = flat[cell]
                if same[cell] >= 0 or src == code or src != bf[cell] or not el[cell] \
                        or (need[src] >= 0 and room[src] <= 0):
                    continue
                m = same_neighbours(flat, cell, cols, rows, code)
                same[cell] = m
                if m > 0:
                    heapq.heappush(heap, (-(kf[cell] + w_nb * m), np.int64(cell)))
                    queued += 1
            continue
        if len(heap) == 0:
            break
        negk, cell = heapq.heappop(heap)
        src = flat[cell]
        if src == code or src != bf[cell]:
            continue
        direct = need[src] < 0
        if not direct and (room[src] <= 0 or extra <= 0):
            continue  # quotas only shrink: it never becomes takeable in this call
        k = kf[cell] + w_nb * same[cell] - (0.0 if direct else penalty)
        if k < -negk - 1e-6:  # it now starts a chain: back in the queue at its lower key
            heapq.heappush(heap, (-k, cell))
            continue
        flat[cell] = code
        need[code] -= 1
        need[src] += 1
        if not direct:
            extra -= 1
            room[src] -= 1
        placed += 1
        r = cell // cols
        c = cell - r * cols
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                rr = r + dr
                cc = c + dc
                if (dr or dc) and 0 <= rr < rows and 0 <= cc < cols:
                    nb = rr * cols + cc
                    if same[nb] >= 0:
                        same[nb] += 1
                    else:
                        same[nb] = same_neighbours(flat, nb, cols, rows, code)
                    if el[nb] and flat[nb] != code and flat[nb] == bf[nb]:
                        heapq.heappush(heap, (-(kf[nb] + w_nb * same[nb]), np.int64(nb)))
    return placed, extra


@njit(cache=True)
def _frontier_counts(lu, losing, ok, codes):
    """For each of ``codes`` (< 64): the cells of ``losing`` and its ``ok`` layer with a
    neighbour of that code; one pass over the grid for all of them."""
    rows, cols = lu.shape
    flat = lu.ravel()
    lo = losing.ravel()
    counts = np.zeros(codes.size, np.int64)
    for r in range(rows):
        for c in range(cols):
            i = r * cols + c
            if not lo[i]:
                continue
            seen = np.uint64(0)  # the codes among its eight neighbours, as bits
            for rr in range(max(r - 1, 0), min(r + 2, rows)):
                for cc in range(max(c - 1, 0), min(c + 2, cols)):
                    if rr != r or cc != c:
                        seen |= np.uint64(1) << np.uint64(flat[rr * cols + cc])
            for j in range(codes.size):
                if (seen >> np.uint64(codes[j])) & np.uint64(1) and ok[j, r, c]:
                    counts[j] += 1
    return counts
