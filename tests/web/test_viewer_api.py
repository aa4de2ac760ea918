"""The viewer's REST routes over a real server: classify, schemes, legends, indicators (upload
and built-in), scenes, member states and the map images, read back with Pillow and lxml."""

import io

import numpy as np
import pytest
from lxml import etree
from PIL import Image

from engine.colours import SCHEMES

CSV = (
    "region,indicator,name,dimension,unit,baseline,policy,scenario,threshold,fact_sheet\n"
    "DE14,SOC1,Unemployment rate,Social,%,5.2,4.9,CAP209,6,https://example.org/soc1\n"
    "RO024,SOC1,Unemployment rate,Social,%,7.0,8.0,CAP209,6,\n"
    "DE,ECO2,Gross value added (agriculture),Economy,M EUR,1200,1150,CAP209,,\n"
    "FR,ECO2,Gross value added (agriculture),Economy,M EUR,3000,3300,CAP209,,\n"
    "DE14,ENV7,Protected area,Environment,ha,500,520,CAP209,,\n"
)


def png(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))


def problems(r):
    return {p["field"]: p["rule"] for p in r.json()["problems"]}


def test_classify_equal_classes_centred_at_zero(api):
    r = api.post(
        "/api/v1/classify", json={"values": [-4.5, -1, 0, 2, None], "method": "equal", "scheme": "PuOr9"}
    )
    assert r.status_code == 200
    body = r.json()
    assert body["class_of"] == [0, 3, 4, 6, None]
    assert body["colour_of"][2] == SCHEMES["PuOr9"].colours[4]
    assert body["breaks"][:4] == [-3.5, -2.5, -1.5, -0.5]
    assert "ColorBrewer" in body["credit"] and body["legend"]["svg"].startswith("/api/v1/legends/PuOr9.svg?")


def test_classify_refuses_bad_input_naming_the_field(api):
    r = api.post("/api/v1/classify", json={"values": [1, "x"], "method": "clamped", "scheme": "PuOr9"})
    assert r.status_code == 422 and "values.1" in problems(r)
    r = api.post("/api/v1/classify", json={"values": [1, 2], "method": "clamped"})
    assert r.status_code == 422 and problems(r) == {
        "range": "required for clamped: the range divided into equal classes"
    }
    r = api.post("/api/v1/classify", json={"values": [1, 2], "method": "damage", "function": "x.__class__"})
    assert r.status_code == 422 and "function" in problems(r)
    r = api.post(
        "/api/v1/classify", content=b'{"values": [NaN]}', headers={"content-type": "application/json"}
    )
    assert r.status_code == 422 and "values.0" in problems(r)
    r = api.post("/api/v1/classify", json={"values": [1], "scheme": "jet"})
    assert r.status_code == 422 and problems(r)["scheme"].startswith("must be one of PuOr9")
    r = api.post("/api/v1/classify", json={"values": [1], "colour": "red"})
    assert r.status_code == 422 and "colour" in problems(r)


def test_schemes_list(api):
    body = api.get("/api/v1/schemes").json()
    assert {s["id"] for s in body} == set(SCHEMES)
    assert next(s for s in body if s["id"] == "traffic_light")["labels"] == ["weak", "moderate", "good"]


def test_legend_svg_and_png_show_the_classes_units_and_credit(api):
    c = api.post(
        "/api/v1/classify",
        json={
            "values": [-9, 0, 3],
            "method": "clamped",
            "range": [-7, 7],
            "scheme": "BrBG9",
            "units": "kg/ha",
            "title": "ENV3",
        },
    ).json()
    svg = api.get(c["legend"]["svg"])
    assert svg.status_code == 200 and svg.headers["content-type"].startswith("image/svg+xml")
    doc = etree.fromstring(svg.content)
    ns = {"s": "http://www.w3.org/2000/svg"}
    texts = [t.text for t in doc.findall(".//s:text", ns)]
    assert "ENV3" in texts and "(kg/ha)" in texts
    assert "< \u22127" in texts and "\u22121 to 1" in texts
    assert any("ColorBrewer" in t for t in texts)
    fills = [r.get("fill") for r in doc.findall(".//s:rect", ns)][1:]
    assert fills == [SCHEMES["BrBG9"].colours[c_["class"]] for c_ in reversed(c["classes"])]
    p = api.get(c["legend"]["png"])
    assert p.headers["content-type"] == "image/png"
    pixels = png(p.content)
    for colour in {k["colour"] for k in c["classes"]}:
        rgb = tuple(int(colour[i : i + 2], 16) for i in (1, 3, 5))
        assert (np.all(pixels[..., :3] == rgb, axis=-1)).sum() > 100, colour
    assert api.get(c["legend"]["svg"], headers={"If-None-Match": svg.headers["etag"]}).status_code == 304


def test_legend_errors(api):
    assert api.get("/api/v1/legends/PuOr9.gif").status_code == 404
    assert api.get("/api/v1/legends/viridis.svg").status_code == 404
    r = api.get("/api/v1/legends/PuOr9.svg", params={"edges": "1,2,x"})
    assert r.status_code == 422 and "edges" in problems(r)
    r = api.get("/api/v1/legends/PuOr9.svg", params={"edges": "1,2,3", "classes": "4"})
    assert r.status_code == 422 and "classes" in problems(r)
    r = api.get("/api/v1/legends/PuOr9.svg", params={"edges": "1,2,3", "classes": "4,9"})
    assert r.status_code == 422 and problems(r)["classes"] == "colour indices of PuOr9 are 0..8"
    assert api.get("/api/v1/legends/traffic_light.svg").status_code == 200  # the whole scheme, named


def test_builtin_indicators_are_the_land_use_shares_of_every_landscape(api):
    doc = api.get("/api/v1/indicators").json()
    assert [i["id"] for i in doc["indicators"]] == [f"LU{i}" for i in range(1, 10)]
    assert {i["dimension"] for i in doc["indicators"]} == {"Environment"}
    regions = {r["region"] for r in doc["regions"]}
    assert {"DE14", "MT00", "RO024", "SE061"} <= regions
    forest = next(
        v
        for v in doc["values"]
        if v["region"] == "DE14" and v["indicator"] == "LU5" and v["scenario"] == "CAP209"
    )
    assert forest["baseline"] == pytest.approx(33.2 / 99.9 * 100, abs=1e-3)  # Table 1, normalised
    assert forest["relative"] == pytest.approx(
        (forest["policy"] - forest["baseline"]) / forest["baseline"] * 100
    )


def test_a_posted_landscape_becomes_a_scene_and_its_shares_indicators(api):
    none = dict.fromkeys(
        (
            "permanent_crops",
            "pastures",
            "shrubs_herbaceous",
            "semi_natural_vegetation",
            "open_spaces",
            "water_bodies",
        ),
        0,
    )
    spec = {
        "region": "AT13",
        "name": "Wien test",
        "n": 6,
        "seed": 2,
        "location": {"lat": 48.2, "lon": 16.4},
        "elevation": {"lowland": 0, "hills": 1, "mountains": 0, "high_mountains": 0, "alps": 0},
        "scenarios": {
            "baseline": {"artificial_surfaces": 50, "arable_land": 30, "forest": 20, **none},
            "CAP209": {"artificial_surfaces": 52, "arable_land": 26, "forest": 22, **none},
        },
    }
    ident = api.post("/api/v1/landscapes", json=spec).json()["id"]
    scenes = api.get("/api/v1/scenes").json()
    mine = next(s for s in scenes["scenes"] if s["id"] == ident)
    assert mine["region"] == "AT13" and mine["shares"]["CAP209"]["LU1"] == pytest.approx(52)
    doc = api.get("/api/v1/indicators").json()
    region = next(r for r in doc["regions"] if r["region"] == "AT13")
    assert region["landscapes"] == [ident] and region["country"] == "AT"
    assert 4_000_000 < region["x"] < 5_000_000 and 2_500_000 < region["y"] < 3_000_000  # Vienna in EPSG:3035
    lu1 = next(v for v in doc["values"] if v["region"] == "AT13" and v["indicator"] == "LU1")
    assert lu1["relative"] == pytest.approx(4.0)


def test_upload_csv_then_read_it_back_with_the_builtin_shares(api):
    r = api.post("/api/v1/indicators", content=CSV.encode(), headers={"content-type": "text/csv"})
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["indicators"] == ["ECO2", "ENV7", "SOC1"] and body["rows"] == 5
    again = api.post("/api/v1/indicators", content=CSV.encode(), headers={"content-type": "text/csv"})
    assert again.json()["id"] == body["id"]  # the same table, the same id
    doc = api.get(body["href"]).json()
    ids = [i["id"] for i in doc["indicators"]]
    assert ids[:1] == ["SOC1"] and "LU5" in ids and ids[-1] == "ECO2"  # Social, Environment, Economy
    soc = next(v for v in doc["values"] if v["indicator"] == "SOC1" and v["region"] == "DE14")
    assert soc["fact_sheet"] == "https://example.org/soc1" and soc["relative"] == pytest.approx(
        -0.3 / 5.2 * 100
    )
    de = next(r for r in doc["regions"] if r["region"] == "DE")
    assert de["name"] == "Germany" and de["x"] is not None


def test_upload_json_and_semicolon_csv_with_decimal_commas(api):
    rows = [
        {
            "region": "SE061",
            "indicator": "ENV9",
            "name": "N surplus",
            "dimension": "ENV",
            "unit": "kg/ha",
            "baseline": 50,
            "policy": 45,
            "scenario": "CAP219",
        }
    ]
    r = api.post("/api/v1/indicators", json={"rows": rows})
    assert r.status_code == 201 and r.json()["scenarios"] == ["CAP219"]
    text = "region;indicator;name;dimension;baseline;policy\nMT00;X1;Water use;Environment;1,5;2,25\n"
    r = api.post(
        "/api/v1/indicators", content=text.encode(), headers={"content-type": "text/csv; charset=utf-8"}
    )
    assert r.status_code == 201
    v = api.get(r.json()["href"]).json()["values"]
    assert next(x for x in v if x["indicator"] == "X1")["policy"] == 2.25


@pytest.mark.parametrize(
    "body, ctype, field",
    [
        ("region,indicator,name,dimension,baseline\n", "text/csv", "header"),
        ("region,indicator,name,dimension,baseline,policy,colour\n", "text/csv", "header"),
        (
            "region,indicator,name,dimension,baseline,policy\nDE14,S1,x,Social,abc,1\n",
            "text/csv",
            "line 2.baseline",
        ),
        (
            "region,indicator,name,dimension,baseline,policy\nDE14,S1,x,Cultural,1,1\n",
            "text/csv",
            "line 2.dimension",
        ),
        (
            "region,indicator,name,dimension,baseline,policy\nDE14,LU5,x,Social,1,1\n",
            "text/csv",
            "line 2.indicator",
        ),
        (
            "region,indicator,name,dimension,baseline,policy\nDE14,S1,x,Social,1,1\nDE14,S1,x,Social,2,2\n",
            "text/csv",
            "line 3",
        ),
        (
            "region,indicator,name,dimension,baseline,policy\nDE14,S1,x,Social,1,1\nRO024,S1,y,Social,2,2\n",
            "text/csv",
            "line 3.name",
        ),
        (
            "region,indicator,name,dimension,baseline,policy,fact_sheet\nDE14,S1,x,Social,1,1,javascript:alert(1)\n",
            "text/csv",
            "line 2.fact_sheet",
        ),
        ('[{"region": "DE14"}]', "application/json", "rows.0.indicator"),
        (
            '{"rows": [{"region": "DE14", "indicator": "A", "name": "a", "dimension": "Social", '
            '"baseline": 1, '
            '"policy": "1e999"}]}',
            "application/json",
            "rows.0.policy",
        ),
        ("[1, 2", "application/json", "body"),
        ("", "text/csv", "body"),
        ("x", "application/xml", "content-type"),
    ],
)
def test_upload_errors_name_the_row_and_field(api, body, ctype, field):
    r = api.post("/api/v1/indicators", content=body.encode(), headers={"content-type": ctype})
    assert r.status_code == 422, r.text
    assert field in problems(r), r.json()


def test_unknown_table_is_404_naming_it(api):
    r = api.get("/api/v1/indicators/0123456789abcdef0123456789abcdef")
    assert r.status_code == 404 and r.json()["problems"][0]["field"] == "table"


def test_member_states_table(api):
    body = api.get("/api/v1/member-states").json()
    states = {s["code"]: s for s in body["states"]}
    assert len(states) == 28 and states["HR"]["joined"] == 2013 and states["UK"]["left"] == 2020
    assert states["FI"]["centroid_y"] > states["DE"]["centroid_y"] > states["MT"]["centroid_y"]
    assert states["PT"]["centroid_x"] < states["DE"]["centroid_x"] < states["RO"]["centroid_x"]
    assert body["orders"] == ["alphabetical", "eu_entry", "north_south", "west_east", "population", "area"]
    assert "Eurostat" in body["source"]


def test_land_use_map_zooms_into_its_box(api):
    whole = api.get("/api/v1/landscapes/DE14/maps/baseline.png", params={"width": 257, "height": 257})
    assert whole.status_code == 200 and whole.headers["x-cache"] in ("HIT", "MISS")
    a = png(whole.content)
    assert a.shape == (257, 257, 4) and (a[..., 3] == 255).all()
    part = png(
        api.get(
            "/api/v1/landscapes/DE14/maps/baseline.png",
            params={"bbox": "0,0,2570,2570", "width": 257, "height": 257},
        ).content
    )
    # the south-west quarter at twice the scale: its pixel (r, c) is the whole map's (128 + r // 2, c // 2)
    assert np.abs(part[::2, ::2, :3].astype(int) - a[128:, :129, :3].astype(int)).mean() < 3
    off = png(
        api.get(
            "/api/v1/landscapes/DE14/maps/baseline.png",
            params={"bbox": "-5140,0,0,5140", "width": 64, "height": 64},
        ).content
    )
    assert (off[..., 3] == 0).all()  # west of the landscape: nothing, transparent


def test_change_map_is_brbg_and_its_json_says_what_it_shows(api):
    info = api.get("/api/v1/landscapes/DE14/maps/CAP209-changes.json").json()
    assert info["kind"] == "changes" and info["land_use"] in {lu["key"] for lu in info["land_uses"]}
    s = info["summary"][info["land_use"]]
    assert s["policy_ha"] - s["baseline_ha"] == pytest.approx(s["gained_ha"] - s["lost_ha"])
    img = png(
        api.get(
            "/api/v1/landscapes/DE14/maps/CAP209-changes.png",
            params={"land_use": info["land_use"], "width": 257, "height": 257},
        ).content
    )
    brbg = {tuple(int(c[i : i + 2], 16) for i in (1, 3, 5)) for c in SCHEMES["BrBG9"].colours}
    found = {tuple(p) for p in img[..., :3].reshape(-1, 3)} & brbg
    assert found and found <= brbg
    assert info["legend"].startswith("/api/v1/legends/BrBG9.svg")
    blocks = api.get("/api/v1/landscapes/DE14/maps/CAP209-changes.json", params={"block": 8}).json()
    assert len(blocks["classification"]["classes"]) >= len(info["classification"]["classes"])


def test_map_errors_name_the_field(api):
    r = api.get("/api/v1/landscapes/DE14/maps/CAP999.png")
    assert r.status_code == 404 and r.json()["problems"][0]["field"] == "layer"
    r = api.get("/api/v1/landscapes/DE14/maps/baseline.png", params={"bbox": "1,2,3"})
    assert r.status_code == 422 and "bbox" in problems(r)
    r = api.get("/api/v1/landscapes/DE14/maps/baseline.png", params={"width": 9000})
    assert r.status_code == 422 and "width" in problems(r)
    r = api.get("/api/v1/landscapes/DE14/maps/CAP209-changes.png", params={"block": 3})
    assert r.status_code == 422 and "block" in problems(r)
    r = api.get("/api/v1/landscapes/DE14/maps/baseline.png", params={"land_use": "forest"})
    assert r.status_code == 422 and "land_use" in problems(r)
    r = api.get("/api/v1/indicator-maps/NOPE.png")
    assert r.status_code == 404 and r.json()["problems"][0]["field"] == "indicator"
    r = api.get("/api/v1/indicator-maps/LU5.png", params={"method": "clamped"})
    assert r.status_code == 422 and "range" in problems(r)


def test_indicator_map_colours_member_states_and_regions_as_classify_does(api):
    t = api.post("/api/v1/indicators", content=CSV.encode(), headers={"content-type": "text/csv"}).json()
    q = {"table": t["id"], "scenario": "CAP209", "value": "relative", "width": 400, "height": 380}
    info = api.get("/api/v1/indicator-maps/ECO2.json", params=q).json()
    de = next(r for r in info["regions"] if r["region"] == "DE")
    same = api.post(
        "/api/v1/classify", json={"values": [r["value"] for r in info["regions"]], "scheme": "PuOr9"}
    ).json()
    assert [r["colour"] for r in info["regions"]] == same["colour_of"]
    img = png(api.get("/api/v1/indicator-maps/ECO2.png", params=q).content)
    x0, y0, x1, y1 = info["bbox"]
    # Germany's centroid pixel has Germany's class colour
    px = int((de["x"] - x0) / (x1 - x0) * 400)
    py = int((y1 - de["y"]) / (y1 - y0) * 380)
    want = tuple(int(de["colour"][i : i + 2], 16) for i in (1, 3, 5))
    assert tuple(img[py, px, :3]) == want
    zoomed = api.get(
        "/api/v1/indicator-maps/ECO2.png", params={**q, "bbox": "4000000,2800000,4600000,3400000"}
    )
    assert zoomed.status_code == 200 and not np.array_equal(png(zoomed.content), img)


def test_classify_with_every_value_missing_draws_nothing_rather_than_failing(api):
    for method in ("equal", "sd", "percentile"):
        r = api.post("/api/v1/classify", json={"values": [None, None], "method": method})
        assert r.status_code == 200, r.text
        assert r.json()["classes"] == [] and r.json()["class_of"] == [None, None]
        assert r.json()["legend"] == {"svg": None, "png": None}
    r = api.post("/api/v1/classify", json={"values": [None], "method": "clamped", "range": [-1, 1]})
    assert [c["class"] for c in r.json()["classes"]] == [1, 2, 3, 4, 5, 6, 7]  # the range's classes
