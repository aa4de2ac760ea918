"""The nine land uses of the SENSOR report, their grid codes, and the SIAT sub-land-uses.

One table for everything that names a land use, so that grids, reports, previews and renders
agree. Codes 1..9 keep a land-use grid in uint8 and make a change code ``from * 10 + to``
readable (23 = arable land became permanent crops).

CORINE Land Cover (CLC) correspondence, level 3 codes, as a GIS user would reclassify:

=========================  ====  ===============================================
key                        code  CLC classes
=========================  ====  ===============================================
artificial_surfaces        1     1.x (111-142) artificial surfaces
arable_land                2     2.1 (211-213) arable land
permanent_crops            3     2.2 (221-223) vineyards, fruit, olive groves
pastures                   4     2.3 (231) pastures
forest                     5     3.1 (311-313) broad-leaved, coniferous, mixed
shrubs_herbaceous          6     3.2 (321-323) grassland, moors, sclerophyllous
semi_natural_vegetation    7     3.2.4 (324) transitional woodland-shrub
open_spaces                8     3.3 (331-335) little or no vegetation
water_bodies               9     4.x, 5.x (411-523) wetlands and water
=========================  ====  ===============================================

CLC 2.4 (heterogeneous agriculture) has no land use of its own in the report; reclassify it
to arable land. Semi-natural vegetation is the stage before forest in SIAT's succession
(abandoned agriculture -> shrubs -> semi-natural -> forest), hence CLC 324.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NODATA = -9999


@dataclass(frozen=True)
class LandUse:
    key: str
    code: int
    label: str
    clc: str
    rgb: tuple[int, int, int]  # map colour, after the CLC legend


LAND_USES: tuple[LandUse, ...] = (
    LandUse("artificial_surfaces", 1, "Artificial surfaces", "111-142", (230, 0, 77)),
    LandUse("arable_land", 2, "Arable land", "211-213", (255, 255, 168)),
    LandUse("permanent_crops", 3, "Permanent crops", "221-223", (230, 128, 0)),
    LandUse("pastures", 4, "Pastures", "231", (200, 220, 80)),
    LandUse("forest", 5, "Forest", "311-313", (40, 150, 40)),
    LandUse("shrubs_herbaceous", 6, "Shrubs & herbaceous vegetation", "321-323", (166, 230, 77)),
    LandUse("semi_natural_vegetation", 7, "Semi-natural vegetation", "324", (120, 200, 120)),
    LandUse("open_spaces", 8, "Open spaces, little or no vegetation", "331-335", (204, 204, 204)),
    LandUse("water_bodies", 9, "Water bodies", "411-523", (0, 180, 240)),
)

KEYS: tuple[str, ...] = tuple(lu.key for lu in LAND_USES)
BY_KEY: dict[str, LandUse] = {lu.key: lu for lu in LAND_USES}
BY_CODE: dict[int, LandUse] = {lu.code: lu for lu in LAND_USES}
CODES: dict[str, int] = {lu.key: lu.code for lu in LAND_USES}

#: Colour of cells that changed between baseline and policy case (the report's dark blue).
CHANGED_RGB = (20, 30, 140)


def palette() -> np.ndarray:
    """(256, 3) uint8 lookup: code -> RGB, black for unknown codes."""
    lut = np.zeros((256, 3), np.uint8)
    for lu in LAND_USES:
        lut[lu.code] = lu.rgb
    return lut


# --- SIAT sub-land-uses ---------------------------------------------------------------------
# The CAPRI crop acreages and EFISCEN forest types of the report's section 3, each mapped to the
# land use it belongs to (Eurostat crop classification: fodder crops, set-aside and fallow are
# arable land; orchards, vineyards, olives and nurseries are permanent crops; grass and grazings
# are pastures). A sub-land-use code is ``parent_code * 100 + i``; ``parent_code * 100`` is the
# land use itself when no sub-land-use is known (all of artificial surfaces, water, ...).

@dataclass(frozen=True)
class SubLandUse:
    key: str
    parent: str
    code: int
    label: str


_SUBS: dict[str, list[tuple[str, str]]] = {
    "arable_land": [
        ("soft_wheat", "Soft wheat"),
        ("durum_wheat", "Durum wheat"),
        ("rye_and_meslin", "Rye and meslin"),
        ("barley", "Barley"),
        ("oats_and_summer_cereal_mixes", "Oats and summer cereal mixes without triticale"),
        ("grain_maize", "Grain maize"),
        ("other_cereals", "Other cereals including triticale"),
        ("paddy_rice", "Paddy rice"),
        ("rape", "Rape"),
        ("sunflower", "Sunflower"),
        ("soya", "Soya"),
        ("other_oils", "Other oils"),
        ("pulses", "Pulses"),
        ("potatoes", "Potatoes"),
        ("sugar_beet", "Sugar beet"),
        ("flax_and_hemp", "Flax and hemp"),
        ("tobacco", "Tobacco"),
        ("other_industrial_crops", "Other industrial crops"),
        ("tomatoes", "Tomatoes"),
        ("other_vegetables", "Other vegetables"),
        ("flowers", "Flowers"),
        ("other_crops", "Other crops"),
        ("fodder_maize", "Fodder maize"),
        ("fodder_root_crops", "Fodder root crops"),
        ("fodder_other_on_arable_land", "Fodder other on arable land"),
        ("set_aside_idling", "Set aside idling"),
        ("non_food_production_on_set_aside", "Non food production on set aside"),
        ("fallow_land", "Fallow land"),
    ],
    "permanent_crops": [
        ("olives_for_oil", "Olives for oil"),
        ("apples_pears_and_peaches", "Apples, pears and peaches"),
        ("other_fruits", "Other fruits"),
        ("citrus_fruits", "Citrus fruits"),
        ("table_grapes", "Table grapes"),
        ("table_olives", "Table olives"),
        ("wine", "Wine"),
        ("other_wine", "Other wine"),
        ("nurseries", "Nurseries"),
    ],
    "pastures": [
        ("gras_and_grazings", "Gras and grazings"),
    ],
    "forest": [
        ("broadleaved", "Broadleaved dominated forest (EFISCEN)"),
        ("conifer", "Conifer dominated forest (EFISCEN)"),
        ("mixed_forest", "Mixed forest (EFISCEN)"),
    ],
}


#: Sub-land-uses the generator makes itself, first of their land use (never in a spec's shares):
#: the road network (engine.roads) inside the artificial surfaces.
_GENERATED_SUBS: dict[str, list[tuple[str, str]]] = {
    "artificial_surfaces": [("road_network", "Road and rail networks (CLC 122)")],
}


def _build_subs() -> tuple[SubLandUse, ...]:
    out = []
    for lu in LAND_USES:
        out.append(SubLandUse(lu.key, lu.key, lu.code * 100, lu.label))
        for i, (key, label) in enumerate(_GENERATED_SUBS.get(lu.key, []) + _SUBS.get(lu.key, []), start=1):
            out.append(SubLandUse(key, lu.key, lu.code * 100 + i, label))
    return tuple(out)


#: Every sub-land-use, the nine generic ones (code ``parent * 100``) included: the report's "up
#: to 46 land uses", and the road network.
SUB_LAND_USES: tuple[SubLandUse, ...] = _build_subs()
SUB_BY_KEY: dict[str, SubLandUse] = {s.key: s for s in SUB_LAND_USES}
SUB_BY_CODE: dict[int, SubLandUse] = {s.code: s for s in SUB_LAND_USES}
#: Sub-land-use code of road cells (artificial surfaces' first: 101): baseline and policy
#: cases keep them.
ROAD_CODE: int = SUB_BY_KEY["road_network"].code
#: The 41 named SIAT sub-land-uses (not the generic ones) -> parent land use.
SIAT_SUB_PARENT: dict[str, str] = {k: p for p, subs in _SUBS.items() for k, _ in subs}
