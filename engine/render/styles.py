"""What each style decides before drawing, on any thread: how far its view plan thins sprites
and how many trees it draws as meshes, its haze, its legend's swatches. The drawing itself is
engine.render.realistic and .schematic, on the GL thread."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Style:
    name: str
    thin_px: float               # sprites smaller than this (px) are thinned: fewer, larger, same cover
    density: float               # the cover thinned sprites keep: the ground beneath is painted like a canopy
    mesh_budget: dict[str, int]  # at most this many instances of each group are meshes in a view
    visibility: float            # haze: metres at which the view fades to the horizon (or paper)
    legend_rgb: dict[int, tuple[int, int, int]]  # the colour each land use mostly shows (10: roads)


#: The realistic style's triangle budget: instances of each group drawn as meshes in one view.
MESH_BUDGET = {"conifer": 4000, "broadleaf": 3000, "house": 3000, "block": 1500}

#: The role of L-VIS: lit terrain, individual trees, buildings, haze.
REALISTIC = Style(
    "realistic", thin_px=10.0, density=0.5, mesh_budget=MESH_BUDGET, visibility=18000.0,
    legend_rgb={1: (168, 120, 100), 2: (204, 186, 110), 3: (112, 128, 60), 4: (112, 148, 60),
                5: (38, 66, 26), 6: (120, 126, 70), 7: (96, 128, 62), 8: (150, 146, 138), 9: (40, 80, 100),
                10: (77, 77, 79)})

#: The role of Lenné3D: an illustration. Fewer, larger symbols than the realistic style (an
#: illustration does not count trees), and a quarter of its mesh trees (buildings keep theirs:
#: a house as a sprite loses its outline): tree symbols need no more, and with the observer
#: among trees the meshes cost llvmpipe most of the view. Swatches: schematic_common.glsl.
SCHEMATIC = Style(
    "schematic", thin_px=11.0, density=0.35,
    mesh_budget={name: n // 4 if name in ("conifer", "broadleaf") else n
                 for name, n in MESH_BUDGET.items()},
    visibility=20000.0,
    legend_rgb={1: (204, 133, 122), 2: (245, 232, 158), 3: (232, 179, 107), 4: (204, 224, 122),
                5: (97, 158, 92), 6: (184, 194, 143), 7: (143, 194, 158), 8: (214, 212, 204),
                9: (140, 194, 230), 10: (238, 235, 226)})

STYLES = {style.name: style for style in (REALISTIC, SCHEMATIC)}
