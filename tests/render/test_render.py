"""Perspective views checked as a viewer would look at them, on a real EGL context.

Images are small (a few hundred pixels wide) to keep the file fast; the synthetic landscape of
render_landscapes.py puts known land uses in known places, so that where things appear can be
checked.
"""
from __future__ import annotations

import dataclasses
import io
import os
import subprocess
import sys
import threading

import numpy as np
import pytest
from PIL import Image

from engine.errors import InputError, NotFoundError
from engine.landuse import CODES, ROAD_CODE
from engine.render import ViewParams, camera_for, render_pixels, render_view
from engine.render.camera import sun_position, sun_vector
from engine.render.scene import ROAD_CELL, build_scene
from engine.render.styles import SCHEMATIC
from engine.render.surface import sun_shadows

STYLES = ("realistic", "schematic")
SMALL = dict(width=320, height=240)


def decode(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


def ground_cells(landscape, params) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) of the cell each pixel of the view shows (-1 where it shows no terrain)."""
    cam = camera_for(landscape, params)
    py, px = np.mgrid[0:cam.height, 0:cam.width] + 0.5
    d = (cam.forward[None, None] + cam.right * ((px - cam.width / 2) / cam.focal_px)[..., None]
         + cam.up * ((cam.height / 2 - py) / cam.focal_px)[..., None])
    rows, cols = landscape.dem.shape
    cs = landscape.cellsize
    z = np.full(px.shape, float(landscape.dem.mean()))
    for _ in range(6):   # walk the ray onto the terrain (fine for views from above)
        t = (z - cam.eye[2]) / d[..., 2]
        x, y = cam.eye[0] + t * d[..., 0], cam.eye[1] + t * d[..., 1]
        c = np.clip((x // cs).astype(int), 0, cols - 1)
        r = np.clip((rows - 1 - y // cs).astype(int), 0, rows - 1)
        z = landscape.dem[r, c]
    outside = (x < 0) | (y < 0) | (x >= cols * cs) | (y >= rows * cs)
    return np.where(outside, -1, r), np.where(outside, -1, c)


#: classify()'s code of a tree or building symbol (whatever land use it stands on).
SYMBOL = 11   # (10 is the roads, SCHEMATIC.legend_rgb)
PAPER_RGB = np.array((245, 242, 232))
#: The schematic symbols' colours (sprite.vert.glsl, schematic_instance.frag.glsl): conifer and
#: broadleaf crowns, trunks, pitched and flat roofs, walls.
SYMBOL_RGB = np.array([(0.24, 0.48, 0.30), (0.44, 0.66, 0.32), (0.50, 0.38, 0.28), (0.74, 0.38, 0.30),
                       (0.90, 0.84, 0.70), (0.95, 0.92, 0.85)]) * 255


def classify(img: np.ndarray) -> np.ndarray:
    """Land-use code of each pixel of a schematic view by its nearest palette colour (lit in
    any of its bands, faded by distance towards the paper); SYMBOL for trees and buildings, 0
    for ink, paper and sky."""
    refs, codes = [], []
    for colours, bands, code_of in ((list(SCHEMATIC.legend_rgb.items()), (0.74, 0.87, 1.0), None),
                                    ([(SYMBOL, rgb) for rgb in SYMBOL_RGB], (0.74, 0.82, 0.87, 1.0), SYMBOL)):
        for code, rgb in colours:
            for band in bands:
                for fade in (0.0, 0.12):   # distance fades colours towards the paper
                    refs.append(np.array(rgb) * band * (1 - fade) + PAPER_RGB * fade)
                    codes.append(code_of or code)
    refs += [PAPER_RGB, np.array((41, 38, 36))]   # paper and ink
    codes += [0, 0]
    refs, codes = np.array(refs, float), np.array(codes)
    dist = ((img[..., None, :] - refs) ** 2).sum(-1)
    return codes[dist.argmin(-1)]


def assert_shares_as_cells(landscape, scenario: str, params: ViewParams, rel: float = 0.05) -> None:
    """Each land use's share of the ground a view from above shows (trees, buildings, ink and
    paper aside) is its share of the cells under those pixels, within ``rel`` of that share
    (and a few pixels): a land use of 0.5 % is held as closely as one of 50 %, and one that
    vanished fails."""
    classes = classify(decode(render_view(landscape, scenario, params)))
    r, c = ground_cells(landscape, params)
    sc = landscape.scenarios[scenario]
    ground = np.where(r >= 0, sc.landuse[np.maximum(r, 0), np.maximum(c, 0)], 0)
    # road cells are drawn as roads (carriageway and verge), not in their land use's colour
    on_road = np.where(r >= 0, sc.sub[np.maximum(r, 0), np.maximum(c, 0)] == ROAD_CODE, False)
    use = (r >= 0) & (classes > 0) & (classes != SYMBOL) & (classes != ROAD_CELL) & ~on_road
    n = use.sum()
    assert n > 0.5 * (r >= 0).sum(), "most of the ground is land-use colour"
    for code in np.unique(ground[use]):
        expected, got = np.mean(ground[use] == code), np.mean(classes[use] == code)
        if expected * n >= 4:
            assert got > 0, f"land use {code} ({expected:.4f} of the cells in view) is missing"
        assert abs(got - expected) <= rel * expected + 4 / n, \
            f"land use {code}: {got:.4f} of the image, {expected:.4f} of the cells"


@pytest.mark.parametrize("style", STYLES)
def test_view_is_a_landscape_under_a_sky(landscape, style):
    img = decode(render_view(landscape, "baseline", ViewParams(style=style, **SMALL)))
    assert img.shape == (240, 320, 3)
    assert img.std() > 10, "not a blank image"
    top, bottom = img[:15].reshape(-1, 3).mean(0), img[-40:].reshape(-1, 3).mean(0)
    # a blue sky (realistic) or the paper of an illustration (schematic)
    sky = top[2] >= top[0] if style == "realistic" else top.min() > 215
    assert sky and top.mean() > 170, f"the top rows are sky, got {top}"
    assert np.abs(top - bottom).sum() > 60, "the bottom shows the terrain, not more sky"
    assert img[-40:].std() > 8, "the terrain has detail"


def test_land_uses_appear_in_their_proportions(landscape):
    """Raw pixels (antialias=false, for clients that classify them): each the colour of its cell."""
    params = ViewParams(style="schematic", pitch=90, width=400, height=400, format="png", antialias=False)
    assert_shares_as_cells(landscape, "baseline", params)
    assert_shares_as_cells(landscape, "POLICY", params)


@pytest.mark.parametrize("style", STYLES)
def test_highlight_marks_only_changed_cells(landscape, style):
    params = ViewParams(style=style, pitch=90, format="png", width=360, height=360)
    plain = decode(render_view(landscape, "POLICY", params))
    marked = decode(render_view(landscape, "POLICY", params.model_copy(update={"highlight": True})))
    differs = np.abs(plain - marked).sum(-1) > 30
    r, c = ground_cells(landscape, params)
    changed = landscape.scenarios["POLICY"].changes != 0
    near_changed = np.zeros_like(changed)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near_changed |= np.roll(np.roll(changed, dr, 0), dc, 1)
    on_changed = np.where(r >= 0, near_changed[r, c], False)
    assert differs.sum() > 0.5 * np.where(r >= 0, changed[r, c], False).sum(), "changed cells are marked"
    assert on_changed[differs].mean() > 0.98, "nothing else is"
    blue = marked[differs & np.where(r >= 0, changed[r, c], False)].mean(0)
    assert blue[2] > blue[0] + 40 and blue[2] > blue[1] + 30, f"marked dark blue, got {blue}"


def test_baseline_has_nothing_to_highlight(landscape):
    params = ViewParams(style="schematic", format="png", **SMALL)
    assert render_view(landscape, "baseline", params) == render_view(
        landscape, "baseline", params.model_copy(update={"highlight": True}))


def _centroid_x(mask: np.ndarray) -> float:
    return float(np.nonzero(mask)[1].mean()) / mask.shape[1]


def test_yaw_180_looks_from_the_other_side(landscape):
    """The town lies east of the centre: on the right looking north, on the left looking south."""
    town = CODES["artificial_surfaces"]
    views = {}
    for yaw in (0, 180):
        img = decode(render_view(landscape, "baseline", ViewParams(style="schematic", yaw=yaw, pitch=40,
                                                                     format="png", **SMALL)))
        views[yaw] = classify(img) == town
    assert _centroid_x(views[0]) > 0.6 and _centroid_x(views[180]) < 0.4


def test_a_larger_distance_shows_more_of_the_landscape(landscape):
    def land_uses(distance):
        params = ViewParams(style="schematic", pitch=45, distance=distance, format="png", **SMALL)
        classes = classify(decode(render_view(landscape, "baseline", params)))
        counts = np.bincount(classes.ravel(), minlength=10)[1:]
        return {code for code in range(1, 10) if counts[code - 1] > 0.003 * classes.size}
    near, far = land_uses(500), land_uses(4000)
    assert near < far and len(far) == 9, (near, far)


def test_pitch_and_aov_follow_the_conventions(landscape):
    """Pitch 90 looks straight down with north up; a wider AOV takes in more."""
    cam = camera_for(landscape, ViewParams(pitch=90, **SMALL))
    assert cam.eye[2] > cam.poi[2] and np.allclose(cam.forward, [0, 0, -1], atol=1e-9)
    assert np.allclose(cam.up, [0, 1, 0], atol=1e-9)
    narrow, wide = (camera_for(landscape, ViewParams(pitch=90, distance=2000, aov=a, **SMALL))
                    for a in (30, 60))
    corner = np.array([[0.0, 0.0, float(landscape.dem[-1, 0])]])
    assert not 0 <= narrow.project(corner)[0][0] <= 320 and 0 <= wide.project(corner)[0][0] <= 320


def test_same_input_same_bytes(landscape):
    for style in STYLES:
        params = ViewParams(style=style, yaw=33, highlight=True, **SMALL)
        assert render_view(landscape, "POLICY", params) == render_view(landscape, "POLICY", params)


def test_views_from_several_threads(landscape):
    params = [ViewParams(style=s, yaw=y, format="png", width=200, height=150)
              for s in STYLES for y in (0, 90, 200)]
    expected = [render_view(landscape, "POLICY", p) for p in params]
    results: dict[int, bytes] = {}

    def work(i):
        results[i] = render_view(landscape, "POLICY", params[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(params))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [results[i] for i in range(len(params))] == expected
    assert all(decode(b).mean() > 40 for b in expected), "none black"


def test_sun_follows_the_datetime(landscape):
    def mean(when):
        return decode(render_view(landscape, "baseline",
                                  ViewParams(datetime=when, format="png", **SMALL))).mean()
    noon, evening, night = (mean("2025-06-21T12:00:00"), mean("2025-06-21T20:30:00"),
                            mean("2025-12-21T23:00:00"))
    assert noon > evening > night > 30, (noon, evening, night)


def test_background_replaces_the_sky(landscape):
    img = decode(render_view(landscape, "baseline", ViewParams(background="#ff0000", format="png", **SMALL)))
    assert np.allclose(img[:5].reshape(-1, 3).mean(0), (255, 0, 0), atol=3)


def test_roll_turns_the_horizon(landscape):
    img = decode(render_view(landscape, "baseline", ViewParams(roll=90, pitch=10, format="png", **SMALL)))
    blue = img[..., 2] - img[..., 0]
    # rolled clockwise a quarter turn, the sky is on the left
    assert blue[:, :20].mean() > blue[:, -20:].mean() + 20


def test_legend_lists_the_land_uses_in_view(landscape):
    params = ViewParams(style="schematic", format="png", highlight=True, **SMALL)
    pixels, legend = render_pixels(landscape, "POLICY", params.model_copy(update={"legend": True}))
    labels = [e.label for e in legend]
    assert "Water bodies" in labels and labels[-1] == "Changed from baseline"
    with_legend = decode(render_view(landscape, "POLICY", params.model_copy(update={"legend": True})))
    without = decode(render_view(landscape, "POLICY", params))
    differs = np.abs(with_legend - without).sum(-1) > 0
    rows, cols = np.nonzero(differs)
    assert rows.min() > 240 / 3 and cols.max() < 320 * 2 / 3, "the legend sits in the lower-left corner"


@pytest.mark.parametrize("fmt,magic", [("jpeg", b"\xff\xd8\xff"), ("png", b"\x89PNG")])
def test_formats(landscape, fmt, magic):
    assert render_view(landscape, "baseline", ViewParams(format=fmt, width=64, height=48)).startswith(magic)


def test_jpeg_quality_changes_the_size(landscape):
    low, high = (render_view(landscape, "baseline", ViewParams(quality=q, **SMALL)) for q in (20, 95))
    assert len(low) < len(high)


@pytest.mark.parametrize("field,value", [
    ("pitch", 91), ("pitch", -90.5), ("aov", 0), ("aov", 180), ("distance", 0), ("distance", -5),
    ("width", 15), ("height", 4097), ("quality", 0), ("quality", 101), ("format", "gif"),
    ("style", "cartoon"), ("background", "#12345"), ("background", "blue"), ("datetime", "noon"),
    ("yaw", float("nan")), ("roll", float("inf")), ("poi", "1,2,3,4"), ("colour", 1),
])
def test_bad_params_name_the_field(field, value):
    with pytest.raises(InputError) as e:
        ViewParams.parse({field: value})
    assert e.value.field.split(".")[0] == field, e.value.problems


def test_constructing_bad_params_is_an_input_error_too():
    with pytest.raises(InputError) as e:
        ViewParams(width=5000)
    assert e.value.field == "width"


def test_poi_outside_the_landscape(landscape):
    with pytest.raises(InputError) as e:
        render_view(landscape, "baseline", {"poi": {"x": -10, "y": 5}})
    assert e.value.field == "poi.x"


def test_unknown_scenario(landscape):
    with pytest.raises(NotFoundError):
        render_view(landscape, "CAP999", ViewParams(**SMALL))


def test_params_accept_the_kvp_forms():
    p = ViewParams.parse({"poi": "100,200", "format": "image/jpg", "background": "0x87CEEB", "yaw": 400})
    assert (p.poi.x, p.poi.y, p.poi.z) == (100, 200, None) and p.format == "jpeg"


def test_no_egl_is_a_clear_error():
    """Without an EGL driver the renderer names the packages to install, and does not crash."""
    code = ("import sys; sys.path[:0] = ['.', 'tests/render']\n"
            "from render_landscapes import make_landscape\n"
            "from engine.errors import RenderUnavailable\n"
            "from engine.render import render_view\n"
            "try:\n"
            "    render_view(make_landscape(33), 'baseline', {'width': 32, 'height': 32})\n"
            "except RenderUnavailable as e:\n"
            "    print('UNAVAILABLE', e)\n")
    env = dict(os.environ, __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent.json", EGL_PLATFORM="surfaceless")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert ("UNAVAILABLE" in out.stdout
            and all(p in out.stdout for p in ("libegl1", "libopengl0", "libgl1-mesa-dri")))


# --- the generated presets ------------------------------------------------------------------

@pytest.mark.parametrize("style", STYLES)
def test_presets_render_under_a_sky(preset, style):
    for scenario in ("baseline", preset.policies[-1]):
        img = decode(render_view(preset, scenario, ViewParams(style=style, **SMALL)))
        top = img[:10].reshape(-1, 3).mean(0)
        assert img[-60:].std() > 8 and top.mean() > 170, (preset.spec.region, scenario)
        assert np.abs(top - img[-40:].reshape(-1, 3).mean(0)).sum() > 60


def test_presets_land_use_shares_from_above(preset):
    params = ViewParams(style="schematic", pitch=90, format="png", width=360, height=360, antialias=False)
    for scenario in ("baseline", preset.policies[-1]):
        assert_shares_as_cells(preset, scenario, params)


def test_presets_highlight_only_changes(preset):
    scenario = preset.policies[-1]
    params = ViewParams(style="realistic", pitch=90, format="png", width=300, height=300)
    plain = decode(render_view(preset, scenario, params))
    marked = decode(render_view(preset, scenario, params.model_copy(update={"highlight": True})))
    differs = np.abs(plain - marked).sum(-1) > 30
    changed = preset.scenarios[scenario].changes != 0
    if not changed.any():
        assert not differs.any()
        return
    r, c = ground_cells(preset, params)
    near = np.zeros_like(changed)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near |= np.roll(np.roll(changed, dr, 0), dc, 1)
    assert differs.any() and np.where(r >= 0, near[r, c], False)[differs].mean() > 0.97


def test_sun_position_is_where_the_sun_is():
    az, el = sun_position("2025-03-20T12:00:00", 48.0, 9.0)        # equinox, local solar noon
    assert abs(el - 42.0) < 1.5 and abs(az - 180.0) < 3.0
    az, el = sun_position("2025-06-21T12:00:00+00:00", 51.5, 0.0)  # London, midsummer noon UTC
    assert abs(el - 62.0) < 1.0 and abs(az - 180.0) < 3.0
    az, el = sun_position("2025-06-21T18:00:00", 48.0, 9.0)
    assert 270 < az < 300 and 5 < el < 25                             # evening: west, low


def test_forest_casts_a_shadow_away_from_a_low_sun(landscape):
    data = build_scene(landscape, "baseline")
    rows, cols = data.rows, data.cols
    flat = dataclasses.replace(data, heights=np.full((rows, cols), 400.0, np.float32),
                               landuse=np.full((rows, cols), CODES["pastures"], np.uint8))
    flat.landuse[60:70, 60:70] = CODES["forest"]
    low_west = sun_vector(270.0, 10.0)      # 18 m of canopy cast ~100 m = 5 cells eastwards
    lit = sun_shadows(flat, low_west)
    assert ((lit[60:70, 71:74] == 0).all() and (lit[60:70, 78:] == 255).all()
            and (lit[60:70, :59] == 255).all())
    assert (sun_shadows(flat, sun_vector(270.0, 80.0))[:, 71:] == 255).all()


@pytest.mark.parametrize("pitch, distance", [(-30, None), (-5, 3000), (2, 2500), (-89, 50)])
def test_the_observer_never_stands_under_the_ground(landscape, pitch, distance):
    """An eye that the camera parameters would put under the terrain is lifted above it, and
    still looks at the POI: the view shows the landscape from the ground, not from inside."""
    params = ViewParams(pitch=pitch, distance=distance, **SMALL)
    cam = camera_for(landscape, params)
    rows, cols = landscape.dem.shape
    cs = landscape.cellsize
    c = int(np.clip(cam.eye[0] // cs, 0, cols - 1))
    r = int(np.clip(rows - 1 - cam.eye[1] // cs, 0, rows - 1))
    assert cam.eye[2] >= landscape.dem[r, c] + 1.9
    to_poi = (cam.poi - cam.eye) / np.linalg.norm(cam.poi - cam.eye)
    assert np.allclose(cam.forward, to_poi, atol=1e-9)
    img = decode(render_view(landscape, "baseline", ViewParams(pitch=pitch, distance=distance, format="png",
                                                               **SMALL)))
    assert classify(img).mean() > 0 and img.std() > 10  # a view of something, not one colour


def test_a_distant_or_telephoto_observer_still_sees_the_landscape(landscape):
    """Haze is a depth cue, not a wall: the landscape stands out of it however far away."""
    for params in (ViewParams(distance=100_000, pitch=20, format="png", **SMALL),
                   ViewParams(aov=5, format="png", **SMALL)):
        img = decode(render_view(landscape, "baseline", params)).astype(float)
        cam = camera_for(landscape, params)
        px, py, _ = cam.project(cam.poi[None, :])
        x, y = int(px[0]), int(py[0])
        patch = img[y - 2:y + 3, x - 8:x + 9]
        assert img.std(axis=(0, 1)).max() > 15 and patch.std(axis=(0, 1)).max() > 3


def test_no_sun_in_the_night_sky(landscape):
    """Below the horizon the sun lights the view as dusk, but draws no disc or halo."""
    def sky_peak(when):
        img = decode(render_view(landscape, "baseline", ViewParams(datetime=when, pitch=5, yaw=0, aov=90,
                                                                   format="png", **SMALL))).astype(float)
        return img[:40].sum(axis=2).max()
    dusk_sun = sky_peak("2025-06-21T20:40:00")   # low in the north-west, in view at aov 90
    night = sky_peak("2025-06-21T23:30:00")
    assert night < 0.8 * dusk_sun, (night, dusk_sun)
