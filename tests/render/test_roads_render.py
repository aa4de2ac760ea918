"""Roads are drawn as roads: a carriageway in the road colour of each style, and no building,
tree or parcel on a road cell (issue 10 item 5)."""
from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from test_render import decode

from engine.landscape import generate
from engine.landuse import CODES, ROAD_CODE
from engine.render import ViewParams, render_view
from engine.render.instances import BLOCK, FLAT_HOUSE, HOUSE
from engine.render.scene import build_scene
from engine.spec import parse_spec

BUILDING_KINDS = (HOUSE, BLOCK, FLAT_HOUSE)
SHARES = dict(artificial_surfaces=0.06, arable_land=0.35, permanent_crops=0.02, pastures=0.2, forest=0.25,
              shrubs_herbaceous=0.04, semi_natural_vegetation=0.03, open_spaces=0.02, water_bodies=0.03)


@functools.cache
def lowland():
    return generate(parse_spec({"region": "ROADS", "n": 8, "seed": 3,
                                "elevation": {"lowland": 0.6, "hills": 0.4},
                                "scenarios": {"baseline": SHARES}}))


def without_roads(ls):
    """The same landscape with its road cells as plain artificial surfaces (the renderer's
    view before roads)."""
    sc = ls.baseline
    sub = np.where(sc.sub == ROAD_CODE, np.uint16(CODES["artificial_surfaces"] * 100), sc.sub)
    return dataclasses.replace(ls, key=ls.key + "-no-roads",
                               scenarios={"baseline": dataclasses.replace(sc, sub=sub)})


def as_pasture(ls):
    """The same landscape with its road cells as pasture, the open country a road crosses."""
    sc = ls.baseline
    road = sc.sub == ROAD_CODE
    lu = np.where(road, np.uint8(CODES["pastures"]), sc.landuse)
    sub = np.where(road, np.uint16(CODES["pastures"] * 100), sc.sub)
    return dataclasses.replace(ls, key=ls.key + "-pasture",
                               scenarios={"baseline": dataclasses.replace(sc, landuse=lu, sub=sub)})


def open_road_cell(ls) -> tuple[int, int]:
    """A road cell in open country (no town, water or forest within 3 cells), nearest the middle."""
    lu, road = ls.baseline.landuse, ls.baseline.sub == ROAD_CODE
    rows, cols = lu.shape
    best = None
    for r, c in np.argwhere(road):
        if not (4 <= r < rows - 4 and 4 <= c < cols - 4):
            continue
        win, rwin = lu[r - 3:r + 4, c - 3:c + 4], road[r - 3:r + 4, c - 3:c + 4]
        if ((win[~rwin] == CODES["artificial_surfaces"]).any()
                or np.isin(win, (CODES["water_bodies"], CODES["forest"])).any()):
            continue
        d = (r - rows / 2) ** 2 + (c - cols / 2) ** 2
        if best is None or d < best[0]:
            best = (d, (int(r), int(c)))
    assert best is not None, "the lowland spec has a road in open country"
    return best[1]


def view_of(ls, cell, style):
    r, c = cell
    x, y = (c + 0.5) * ls.cellsize, (ls.dem.shape[0] - r - 0.5) * ls.cellsize
    return decode(render_view(ls, "baseline", ViewParams(style=style, poi={"x": x, "y": y}, pitch=90,
                                                         distance=150, width=256, height=192,
                                                         format="png")))


@pytest.mark.parametrize("style", ("realistic", "schematic"))
def test_a_road_is_drawn_in_the_road_colour(style):
    ls = lowland()
    cell = open_road_cell(ls)
    centre = view_of(ls, cell, style)[93:99, 125:131].reshape(-1, 3)   # the cell's centre: on the carriageway
    before = view_of(as_pasture(ls), cell, style)[93:99, 125:131].reshape(-1, 3)
    grey = lambda px: np.median(px.max(1) - px.min(1))
    if style == "realistic":   # asphalt: grey and dark
        assert grey(centre) < 14 and np.median(centre.mean(1)) < 120, centre
        assert not (grey(before) < 14 and np.median(before.mean(1)) < 120), "the test can fail"
    else:                      # the schematic carriageway: white, nearly the paper
        assert np.median(centre.min(1)) > 200, centre
        assert not np.median(before.min(1)) > 200, "the test can fail"


def test_no_building_tree_or_parcel_on_a_road_cell():
    ls = lowland()
    data = build_scene(ls, "baseline")
    road = ls.baseline.sub == ROAD_CODE
    x, y, kind = data.instances[:, 0], data.instances[:, 1], data.instances[:, 7]
    c = np.clip((x // ls.cellsize).astype(int), 0, data.cols - 1)
    r = np.clip((data.rows - 1 - y // ls.cellsize).astype(int), 0, data.rows - 1)
    on_road = road[r, c]
    assert np.isin(kind, BUILDING_KINDS).any(), "the town has houses"
    assert not (on_road & np.isin(kind, BUILDING_KINDS)).any(), "no house stands on a road cell"
    assert on_road.mean() < 0.01, "next to nothing stands on roads (a crown may lean over one)"
    # the roads' cells: their own land use in the cell texture, with links to their neighbours
    assert (data.cells[..., 0][road] & 127 == 10).all() and (data.cells[..., 2][road] != 0).all()
    # the houses are not gone: the same landscape without roads has them on those cells
    plain = build_scene(without_roads(ls), "baseline")
    px, py, pk = plain.instances[:, 0], plain.instances[:, 1], plain.instances[:, 7]
    pc = np.clip((px // ls.cellsize).astype(int), 0, data.cols - 1)
    pr = np.clip((data.rows - 1 - py // ls.cellsize).astype(int), 0, data.rows - 1)
    assert (road[pr, pc] & np.isin(pk, BUILDING_KINDS)).any(), "the test can fail"
