"""The dialogues in a real Chromium against a real server: each page loads with no console
error and no request leaving the service; the switches change the image; orbiting asks for new
views; the matrix has one cell per indicator and region and reorders; the overlay opens and
closes; the map zooms and pans by asking for other boxes. Screenshots go to artefacts/web/."""

import io
import re
from urllib.parse import parse_qs, urlsplit

import numpy as np
import pytest
from PIL import Image
from web_testing import DESKTOP, PHONE, watch

CSV = (
    "region,indicator,name,dimension,unit,baseline,policy,scenario,threshold\n"
    "DE14,SOC1,Unemployment rate of the region,Social,%,5.2,4.9,CAP209,6\n"
    "RO024,SOC1,Unemployment rate of the region,Social,%,7.0,8.0,CAP209,6\n"
    "MT00,ECO2,Gross value added in agriculture,Economy,M EUR,120,150,CAP209,\n"
    "DE14,ENV7,Protected area,Environment,ha,500,520,CAP209,\n"
)


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def view_loaded(w, timeout=90_000):
    """The view image shows a full render (not the low-resolution one)."""
    w.page.wait_for_function(
        "() => { const i = document.getElementById('view-img'); return i.complete && i.naturalWidth >= 512 "
        "&& !document.getElementById('view-status').textContent.includes('rendering'); }",
        timeout=timeout,
    )
    return w.page.locator("#view-img").get_attribute("src")


def view_with(w, fragment: str, min_width: int = 512) -> str:
    """The view image's address once it holds `fragment` and its image has loaded."""
    js = (
        "f => { const i = document.getElementById('view-img'); const s = i.getAttribute('src') || ''; "
        f"return s.includes(f) && i.complete && i.naturalWidth >= {min_width} && s; }}"
    )
    return w.page.wait_for_function(js, arg=fragment, timeout=90_000).json_value()


def matrix_loaded(w):
    w.page.wait_for_selector("td.cell", timeout=30_000)


def map_loaded(w, timeout=60_000):
    w.page.wait_for_function(
        "() => { const i = document.getElementById('map-img'); "
        "return i.dataset.src && i.complete && i.naturalWidth > 0; }",
        timeout=timeout,
    )
    return w.page.locator("#map-img").get_attribute("src")


@pytest.fixture
def page(browser, web_server):
    w = watch(browser.context, web_server.url)
    yield w
    w.page.close()


@pytest.mark.parametrize(
    "path, ready, name",
    [("/", matrix_loaded, "matrix"), ("/scene", view_loaded, "scene"), ("/map", map_loaded, "map")],
)
@pytest.mark.parametrize("viewport, size", [(DESKTOP, "1280x800"), (PHONE, "phone")])
def test_page_loads_clean_and_offline(browser, web_server, path, ready, name, viewport, size):
    w = watch(browser.context, web_server.url, viewport)
    try:
        w.page.goto(web_server.url + path)
        ready(w)
        w.page.wait_for_load_state("networkidle")
        w.shot(f"{name}-{size}")
        w.clean()
        assert not w.failed, w.failed
        # readable on a phone too: nothing wider than the window but the scrolling matrix and map
        overflow = w.page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 1, f"{path} is {overflow} px wider than the window"
    finally:
        w.page.close()


def test_matrix_has_one_cell_per_indicator_and_region_and_reorders(page, web_server, api):
    page.page.goto(web_server.url + "/")
    matrix_loaded(page)
    doc = api.get("/api/v1/indicators").json()
    cells = page.page.locator("td.cell")
    assert cells.count() == len(doc["indicators"]) * len(doc["regions"])
    pairs = set(
        page.page.eval_on_selector_all(
            "td.cell", "els => els.map(e => e.dataset.indicator + '|' + e.dataset.region)"
        )
    )
    assert pairs == {f"{i['id']}|{r['region']}" for i in doc["indicators"] for r in doc["regions"]}
    heads = lambda: page.page.eval_on_selector_all("th.col-head", "els => els.map(e => e.dataset.region)")
    assert heads() == sorted(r["region"] for r in doc["regions"])  # alphabetical: DE, MT, RO, SE
    page.page.select_option("#order", "north_south")
    north_south = sorted(doc["regions"], key=lambda r: (-r["y"], r["region"]))
    assert heads() == [r["region"] for r in north_south]
    assert heads()[0] == "SE061" and heads()[-1] == "MT00"
    page.page.select_option("#order", "west_east")
    assert heads() == [r["region"] for r in sorted(doc["regions"], key=lambda r: (r["x"], r["region"]))]
    page.page.select_option("#order", "eu_entry")  # DE 1958, SE 1995, MT 2004, RO 2007
    assert heads()[:4] == ["DE14", "SE061", "MT00", "RO024"]
    # the cells moved with their columns: each row's first cell is the first region's
    first = page.page.locator("tr[data-indicator='LU5'] td.cell").first
    assert first.get_attribute("data-region") == "DE14"
    page.clean()


def test_matrix_cell_inspector_ramp_and_keyboard(page, web_server, api):
    page.page.goto(web_server.url + "/")
    matrix_loaded(page)
    cell = page.page.locator("td.cell[data-indicator='LU5'][data-region='DE14']")
    colour = cell.evaluate("e => getComputedStyle(e).backgroundColor")
    value = next(
        v
        for v in api.get("/api/v1/indicators").json()["values"]
        if v["indicator"] == "LU5" and v["region"] == "DE14" and v["scenario"] == "CAP209"
    )
    cell.hover()
    text = page.page.locator("#inspector").inner_text()
    assert "LU5" in text and f"{value['policy']:.3g}"[:4] in text.replace(",", "")
    assert page.page.locator("#ramp img").get_attribute("src").startswith("/api/v1/legends/BrBG9.svg")
    assert colour != "rgba(0, 0, 0, 0)"
    # keyboard: Tab reaches the cells; focus shows the inspector; Enter pins it
    page.page.locator("td.cell").first.focus()
    page.page.keyboard.press("Tab")
    focused = page.page.evaluate("() => document.activeElement.dataset.region")
    assert focused
    page.page.keyboard.press("Enter")
    assert page.page.locator("td.cell.hot").count() == 1
    page.clean()


def test_matrix_loads_an_indicator_table(page, web_server, tmp_path):
    page.page.goto(web_server.url + "/")
    matrix_loaded(page)
    before = page.page.locator("td.cell").count()
    good = tmp_path / "indicators.csv"
    good.write_text(CSV)
    page.page.set_input_files("#upload", str(good))
    page.page.wait_for_selector("tr[data-indicator='SOC1']")
    regions = page.page.locator("th.col-head").count()
    assert page.page.locator("td.cell").count() == before + 3 * regions
    assert "table=" in page.page.url
    # the slide-out of the label names the indicator in full, inside the window
    label = page.page.locator("tr[data-indicator='SOC1'] .slide-host")
    label.hover()
    slide = label.locator(".slide")
    assert slide.is_visible() and "Unemployment rate of the region" in slide.inner_text()
    box = slide.bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= DESKTOP["width"]
    page.shot("matrix-uploaded-1280x800")
    bad = tmp_path / "bad.csv"
    bad.write_text("region,indicator,name,dimension,baseline,policy\nDE14,S2,x,Cultural,1,two\n")
    page.page.set_input_files("#upload", str(bad))
    page.page.wait_for_selector("#error:not([hidden])")
    alert = page.page.locator("#error").inner_text()
    assert "line 2.dimension" in alert and "line 2.policy" in alert
    # the refused upload's 422 is the only error the console saw; nothing left the service
    assert not page.page_errors and not page.outside()
    assert all("422" in e for e in page.console_errors) and len(page.console_errors) == 1, page.console_errors


def test_scene_switches_change_the_image(page, web_server):
    page.page.goto(web_server.url + "/scene?landscape=DE14")
    first = view_loaded(page)
    assert "/landscapes/DE14/views/baseline.jpg" in first and "style=realistic" in first
    shot = lambda: pixels(page.page.locator("#view-img").screenshot())
    realistic = shot()
    page.page.click("#style-switch")
    schematic_url = view_with(page, "style=schematic")
    assert "/views/baseline.jpg" in schematic_url
    assert any("style=schematic" in u and "/views/baseline.jpg" in u for u in page.views())
    schematic = shot()
    assert np.abs(schematic - realistic).mean() > 10
    page.page.click("#case-switch")
    policy_url = view_with(page, "/views/CAP209.jpg")
    assert "style=schematic" in policy_url
    page.page.check("#highlight")
    view_with(page, "highlight=true")
    highlighted = shot()
    assert np.abs(highlighted - schematic).max() > 50  # the changed cells in dark blue
    assert page.page.locator("#case-switch").get_attribute("aria-checked") == "true"
    page.shot("scene-policy-schematic-1280x800")
    page.clean()


def test_orbiting_requests_new_views(page, web_server):
    page.page.goto(web_server.url + "/scene?landscape=MT00")
    view_loaded(page)
    before = len(page.views())
    box = page.page.locator("#view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.page.mouse.move(x, y)
    page.page.mouse.down()
    for i in range(1, 11):
        page.page.mouse.move(x - 20 * i, y + 3 * i)
        page.page.wait_for_timeout(40)
    page.page.mouse.up()
    final = view_loaded(page)
    asked = page.views()[before:]
    yaws = {parse_qs(urlsplit(u).query)["yaw"][0] for u in asked}
    assert len(yaws) >= 2, asked
    assert any(parse_qs(urlsplit(u).query)["width"] == ["256"] for u in asked)  # quick while moving
    q = parse_qs(urlsplit(final).query)
    assert q["width"] == ["1024"] and float(q["yaw"][0]) == pytest.approx(80, abs=1)  # 200 px * 0.4 deg
    assert float(q["pitch"][0]) == pytest.approx(27.5, abs=0.5)
    # scroll zooms: a distance is asked for
    page.page.mouse.move(x, y)
    page.page.mouse.wheel(0, -400)
    zoomed = view_with(page, "distance=")
    assert float(parse_qs(urlsplit(zoomed).query)["distance"][0]) > 0
    # the keyboard orbits too
    page.page.focus("#view")
    page.page.keyboard.press("0")
    page.page.keyboard.press("ArrowRight")
    page.page.wait_for_function(
        "() => document.getElementById('view-img').getAttribute('src').includes('yaw=345')", timeout=90_000
    )
    page.clean()


def test_scene_widgets_slide_out_inside_the_window_and_inspect(page, web_server):
    page.page.goto(web_server.url + "/scene?landscape=SE061")
    view_loaded(page)
    page.page.wait_for_selector("#widgets-used .widget")
    widgets = page.page.locator("#widgets-used .slide-host")
    assert widgets.count() == 9
    for i in (0, widgets.count() - 1):
        widgets.nth(i).hover()
        slide = widgets.nth(i).locator(".slide")
        assert slide.is_visible()
        b = slide.bounding_box()
        assert b["x"] >= 0 and b["x"] + b["width"] <= DESKTOP["width"], b
    widgets.nth(4).locator("button").hover()
    assert "LU5" in page.page.locator("#inspector").inner_text()
    legend = page.page.locator("#legend li")
    assert legend.count() == 9
    page.clean()


@pytest.mark.parametrize("path", ["/", "/scene", "/map"])
def test_overlay_opens_and_closes(page, web_server, path):
    page.page.goto(web_server.url + path)
    page.page.wait_for_load_state("networkidle")
    overlay = page.page.locator("#overlay")
    assert overlay.is_hidden()
    page.page.click("#help")
    assert overlay.is_visible()
    notes = overlay.locator(".note")
    helped = page.page.evaluate(
        "() => [...document.querySelectorAll('[data-help]')].filter(e => { "
        "const r = e.getBoundingClientRect(); return r.width && r.height; }).length"
    )
    assert notes.count() == helped >= 4
    bg = overlay.evaluate("e => getComputedStyle(e).backgroundColor")
    assert re.fullmatch(r"rgba\(255, 255, 255, 0\.\d+\)", bg), bg  # semi-transparent white
    name = {"/": "matrix", "/scene": "scene", "/map": "map"}[path]
    page.shot(f"{name}-overlay-1280x800")
    page.page.keyboard.press("Escape")
    assert overlay.is_hidden()
    page.page.click("#help")
    assert overlay.is_visible()
    page.page.click("#overlay-close")
    assert overlay.is_hidden()
    assert page.page.evaluate("() => document.activeElement.id") == "help"
    page.clean()


def test_map_zooms_and_pans_with_new_boxes_from_the_service(page, web_server):
    page.page.goto(web_server.url + "/map?indicator=LU5&scenario=CAP209")
    first = map_loaded(page)
    assert "/api/v1/indicator-maps/LU5.png" in first
    box0 = [float(v) for v in parse_qs(urlsplit(first).query)["bbox"][0].split(",")]
    page.page.click("#zoom-in")
    page.page.wait_for_function(f"() => document.getElementById('map-img').dataset.src !== {first!r}")
    zoomed = map_loaded(page)
    box1 = [float(v) for v in parse_qs(urlsplit(zoomed).query)["bbox"][0].split(",")]
    assert (box1[2] - box1[0]) == pytest.approx((box0[2] - box0[0]) / 1.4, rel=1e-3)
    m = page.page.locator("#map").bounding_box()
    page.page.mouse.move(m["x"] + 300, m["y"] + 300)
    page.page.mouse.down()
    page.page.mouse.move(m["x"] + 400, m["y"] + 250, steps=5)
    page.page.mouse.up()
    page.page.wait_for_function(f"() => document.getElementById('map-img').dataset.src !== {zoomed!r}")
    panned = map_loaded(page)
    box2 = [float(v) for v in parse_qs(urlsplit(panned).query)["bbox"][0].split(",")]
    mpp = (box1[2] - box1[0]) / m["width"]
    assert box2[0] == pytest.approx(
        box1[0] - 100 * mpp, abs=2 * mpp
    )  # dragged 100 px east: the box went west
    assert box2[1] == pytest.approx(box1[1] - 50 * mpp, abs=2 * mpp)
    page.clean()


def test_landscape_map_layers_and_the_spatial_comparator(page, web_server):
    page.page.goto(web_server.url + "/map?landscape=DE14&layer=baseline")
    first = map_loaded(page)
    assert "/api/v1/landscapes/DE14/maps/baseline.png" in first
    shot = lambda: pixels(page.page.locator("#map").screenshot())
    land_use = shot()
    page.page.select_option("#layer", "CAP209-changes")
    page.page.wait_for_function(
        "() => (document.getElementById('map-img').dataset.src || '').includes('CAP209-changes')"
    )
    map_loaded(page)
    assert np.abs(shot() - land_use).mean() > 10
    assert page.page.locator("#legend img").get_attribute("src").startswith("/api/v1/legends/BrBG9.svg")
    # drag the square of a land use's change onto the map: it is that many hectares at the map's scale
    row = page.page.locator("#data tr[data-land-use] .handle:not([disabled])").first
    row.scroll_into_view_if_needed()
    hb = row.bounding_box()
    mb = page.page.locator("#map").bounding_box()
    page.page.mouse.move(hb["x"] + 5, hb["y"] + 5)
    page.page.mouse.down()
    page.page.mouse.move(mb["x"] + mb["width"] / 2, mb["y"] + mb["height"] / 2, steps=8)
    page.page.mouse.up()
    square = page.page.locator(".map .comparator")
    assert square.count() == 1
    label = square.inner_text()
    ha = float(re.search(r"([\d.,]+) ha", label).group(1).replace(",", ""))
    box = page.page.evaluate(
        "() => { const i = document.getElementById('map-img'); "
        "return new URLSearchParams(i.dataset.src.split('?')[1]).get('bbox'); }"
    )
    x0, _, x1, _ = (float(v) for v in box.split(","))
    side_px = square.evaluate("e => e.getBoundingClientRect().width")
    metres_per_px = (x1 - x0) / mb["width"]
    assert side_px * metres_per_px == pytest.approx((ha * 1e4) ** 0.5, rel=0.05, abs=2 * metres_per_px)
    page.page.click("#zoom-in")
    bigger = square.evaluate("e => e.getBoundingClientRect().width")
    assert bigger == pytest.approx(side_px * 1.4, rel=0.05)  # it keeps its area at the new scale
    page.shot("map-landscape-comparator-1280x800")
    page.clean()


def test_map_data_area_switches_between_absolute_and_relative_numbers(page, web_server):
    page.page.goto(web_server.url + "/map?indicator=LU2&scenario=CAP209")
    map_loaded(page)
    page.page.wait_for_selector("#data button.value")
    head = page.page.locator("#data thead th").nth(2)
    assert head.inner_text() == "relative change"
    assert page.page.locator("#data button.value").first.inner_text().endswith("%")
    page.page.locator("#data button.value").first.click()
    assert head.inner_text() == "policy value"
    assert page.page.locator("#data button.value").first.inner_text().endswith("% of landscape")
    page.clean()
