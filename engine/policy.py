"""Policy cases from the baseline, by the report's algorithm (section 3):

1. every land use that decreases releases its cells of lowest suitability for it;
2. the land uses that increase take released cells by the most likely conversions
   (CONVERSIONS: abandoned agriculture -> shrubs -> semi-natural vegetation -> forest, as
   SIAT's methodology describes), each growing where it is most suitable;
3. nothing else changes, so the changed cells are exactly the sum of the decreases.

The report's rules on policy changes (RULES) are broken by its own Table 1 (SE061: forest and
artificial surfaces decrease), so a broken rule is a warning, and the requested shares are met.
"""
from __future__ import annotations

import numpy as np

from .distribute import FREE, block_seeds, candidate_cells, grow, patch_quotas, place, seed_noise
from .suitability import neighbour_weight
from .landuse import CODES, KEYS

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


def rule_warnings(name: str, base: dict[str, int], policy: dict[str, int]) -> list[str]:
    out = []
    for key, allowed in RULES:
        delta = policy[key] - base[key]
        if (allowed == 0 and delta != 0) or (allowed < 0 and delta > 0) or (allowed > 0 and delta < 0):
            rule = {0: "stays constant", -1: "never increases", 1: "never decreases"}[allowed]
            out.append(f"{name}: {key} changes by {delta:+d} cells, though the report's rule says it {rule}")
    return out


def conversion_flows(base: dict[str, int], policy: dict[str, int]) -> list[tuple[str, str, int]]:
    """(from, to, cells): decreases matched to increases, most likely conversions first."""
    give = {k: base[k] - policy[k] for k in KEYS if base[k] > policy[k]}
    need = {k: policy[k] - base[k] for k in KEYS if policy[k] > base[k]}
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


def release(base_lu: np.ndarray, key: str, loss: int, static: np.ndarray, plan,
            rng: np.random.Generator) -> np.ndarray:
    """The ``loss`` cells of ``key`` with the lowest suitability for it, as coherent patches
    (grown like land uses, on reversed suitability): whole fields fall idle, not single
    cells."""
    own = base_lu == CODES[key]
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
        got = grow(work, _RELEASED, unsuitable, own, loss - placed, seeds, n_plant, quotas, w_nb, 0, candidates)
        placed += got
        if got == 0:
            break
    return work == _RELEASED


def derive_policy(base_lu: np.ndarray, counts: dict[str, int], suit, plan, rng: np.random.Generator,
                  name: str, notes: list[str]):
    """(policy land-use map, changes grid, transitions {from: {to: cells}})."""
    base_counts = {k: int(np.count_nonzero(base_lu == CODES[k])) for k in KEYS}
    lu = base_lu.copy()
    released_from = np.zeros(base_lu.shape, np.uint8)
    for key in KEYS:
        loss = base_counts[key] - counts[key]
        if loss > 0:
            worst = release(base_lu, key, loss, suit.static(key), plan, rng)
            lu[worst] = FREE
            released_from[worst] = CODES[key]
    transitions: dict[str, dict[str, int]] = {}
    for src, dst, cells in conversion_flows(base_counts, counts):
        pool = released_from == CODES[src]
        got = place(lu, dst, cells, suit.ch, plan, suit.static(dst), rng, restrict=pool & (lu == FREE),
                    notes=notes, what=f"{name}: ")
        transitions.setdefault(src, {})[dst] = got
    assert not (lu == FREE).any(), "every released cell is taken by an increasing land use"
    changes = np.where(lu != base_lu, base_lu * 10 + lu, 0).astype(np.uint8)
    return lu, changes, transitions
