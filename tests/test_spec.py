"""The spec: shapes a user writes by hand, and every bad input refused by field and rule."""
import json

import pytest

from engine.errors import SpecError
from engine.landuse import KEYS
from engine.spec import Plan, parse_spec, preset_spec, presets, spec_key

BASE = {"arable_land": 0.319, "artificial_surfaces": 0.068, "forest": 0.332, "open_spaces": 0.0,
        "pastures": 0.255, "permanent_crops": 0.013, "semi_natural_vegetation": 0.005,
        "shrubs_herbaceous": 0.0, "water_bodies": 0.008}


def spec(**over):
    data = {"region": "DE14", "name": "Tübingen", "n": 8, "seed": 7,
            "elevation": {"lowland": 0.1, "hills": 0.7, "mountains": 0.2, "high_mountains": 0.0, "alps": 0.0},
            "scenarios": {"baseline": dict(BASE)}}
    data.update(over)
    return data


def problems(data):
    with pytest.raises(SpecError) as e:
        Plan(parse_spec(data))
    return e.value.problems


def test_issue_example_parses_and_resolves():
    plan = Plan(parse_spec(spec()))
    assert abs(sum(plan.shares["baseline"].values()) - 1) < 1e-12
    assert plan.spec.n == 8 and plan.spec.seed == 7
    # Definition 4: sum = k (eight characteristics)
    assert sum(plan.controllers["forest"].values()) == pytest.approx(8)


def test_percentages_are_fractions_times_100():
    pct = {k: v * 100 for k, v in BASE.items()}
    a = Plan(parse_spec(spec())).shares["baseline"]
    b = Plan(parse_spec(spec(scenarios={"baseline": pct}))).shares["baseline"]
    assert a == pytest.approx(b)


def test_rounded_table_is_normalised_and_said_so():
    rounded = dict(BASE, water_bodies=0.005)  # sums to 0.997
    plan = Plan(parse_spec(spec(scenarios={"baseline": rounded})))
    assert sum(plan.shares["baseline"].values()) == pytest.approx(1)
    assert any(kind == "normalisation" and "normalised" in text and "scenarios.baseline" in text
               for kind, text in plan.notes)


@pytest.mark.parametrize("data, field, words", [
    (spec(scenarios={"baseline": dict(BASE, forest=0.2)}), "scenarios.baseline", "sum to"),
    (spec(scenarios={"baseline": dict(BASE, forest=-0.1, arable_land=0.751)}),
     "scenarios.baseline.forest", ">= 0"),
    (spec(scenarios={"baseline": dict(BASE, vineyards=0.0)}),
     "scenarios.baseline.vineyards", "unknown land use"),
    (spec(scenarios={"baseline": {k: v for k, v in BASE.items() if k != "forest"}}),
     "scenarios.baseline", "missing land use(s) forest"),
    (spec(scenarios={"CAP209": dict(BASE)}), "scenarios", "'baseline' scenario is required"),
    (spec(n=4), "n", "greater than or equal to 5"),
    (spec(n=12), "n", "less than or equal to 11"),
    (spec(elevation={"lowland": 0.5}), "elevation", "sum to"),
    (spec(elevation={"lowland": 1.0, "plains": 0.0}), "elevation.plains", "Extra inputs"),
    (spec(controllers={"orchards": {"slope": 1}}), "controllers", "unknown land use"),
    (spec(intervals={"forest": {"max_slope": 120}}),
     "intervals.forest.max_slope", "less than or equal to 90"),
    (spec(intervals={"forest": {"isoline": [0, 100]}}), "", "only artificial_surfaces has an isoline"),
    (spec(scenarios={"baseline": dict(BASE), "bad-name": dict(BASE)}),
     "scenarios.bad-name", "a scenario name is a letter"),
    (spec(scenarios={"baseline": dict(BASE), "../x": dict(BASE)}),
     "scenarios.../x", "a scenario name is a letter"),
    (spec(region="DE 14"), "region", "1 to 16 letters, digits or _"),
    (spec(scenarios={"baseline": dict(BASE, soft_wheat=0.1)}), "scenarios.baseline", "read as shares"),
    (spec(scenarios={"baseline": {k: v * 5000 for k, v in BASE.items()}}), "scenarios.baseline",
     "hectares are read only with SIAT sub-land-uses"),
    (spec(seed=-1), "seed", "greater than or equal to 0"),
])
def test_bad_input_names_field_and_rule(data, field, words):
    got = problems(data)
    assert any(f.startswith(field) and words in rule for f, rule in got), got


def test_error_message_is_one_line_per_problem():
    with pytest.raises(SpecError) as e:
        Plan(parse_spec(spec(n=3, scenarios={"baseline": dict(BASE, forest=2.0)})))
    text = str(e.value)
    assert "n:" in text and "Traceback" not in text


def test_hectares_of_sub_land_uses_map_onto_the_nine():
    ha = {"soft_wheat": 300, "barley": 100, "grain_maize": 0, "wine": 50, "gras_and_grazings": 250,
          "conifer": 200, "broadleaved": 100, "artificial_surfaces": 0, "water_bodies": 0}
    plan = Plan(parse_spec(spec(scenarios={"baseline": ha})))
    s = plan.shares["baseline"]
    assert s["arable_land"] == pytest.approx(400 / 1000)
    assert s["permanent_crops"] == pytest.approx(50 / 1000)
    assert s["pastures"] == pytest.approx(250 / 1000)
    assert s["forest"] == pytest.approx(300 / 1000)
    assert plan.sub_weights["baseline"]["arable_land"] == pytest.approx({"soft_wheat": 0.75, "barley": 0.25})
    assert plan.sub_weights["baseline"]["forest"] == pytest.approx({"conifer": 2 / 3, "broadleaved": 1 / 3})


def test_presets_are_table_1():
    table = presets()
    assert set(table) == {"RO024", "MT00", "DE14", "SE061"}
    de = Plan(preset_spec("DE14"))
    assert de.shares["baseline"]["forest"] == pytest.approx(33.2 / 99.9)
    assert de.shares["CAP209"]["shrubs_herbaceous"] == pytest.approx(1.6 / 99.9)
    for code in table:
        plan = Plan(preset_spec(code))
        assert set(plan.shares) == {"baseline", "CAP209", "CAP219"}
        assert set(plan.shares["baseline"]) == set(KEYS)


def test_unknown_preset():
    with pytest.raises(SpecError, match="unknown preset"):
        preset_spec("XX99")


def test_spec_key_is_stable_and_sensitive():
    a, b = parse_spec(spec()), parse_spec(json.dumps(spec()))
    assert spec_key(a) == spec_key(b)
    assert spec_key(a) != spec_key(parse_spec(spec(seed=8)))


def test_a_plan_is_frozen_and_its_notes_typed():
    """The generator reads a plan and returns what it finds; it writes nothing back into it."""
    rounded = {**spec()["scenarios"]["baseline"], "forest": 0.3335}
    plan = Plan(parse_spec(spec(scenarios={"baseline": rounded})))
    with pytest.raises(AttributeError, match="Plan is frozen: cellsize"):
        plan.cellsize = 25.0
    assert plan.notes and all(note.kind == "normalisation" for note in plan.notes)
