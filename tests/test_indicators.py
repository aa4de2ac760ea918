"""engine.indicators: tables from CSV and JSON as people write them, and the built-in land-use
shares of the known landscapes."""

import pytest

from engine.errors import InputError
from engine.indicators import Value, land_use_table, parse, parse_csv, parse_json
from engine.spec import parse_spec, preset_spec


def test_csv_with_bom_tabs_decimal_commas_and_aliases():
    text = (
        "\ufeffRegion\tIndicator ID\tName\tDimension\tUnits\tBaseline\tPolicy\tFact sheet URL\n"
        "DE14\tSOC1\tUnemployment\tsoc\t%\t5,2\t\u22121,5\thttps://example.org/x\n\n"
    )
    t = parse_csv(text)
    v = t.values[0]
    assert (v.region, v.indicator, v.baseline, v.policy, v.scenario) == ("DE14", "SOC1", 5.2, -1.5, "policy")
    assert t.indicators["SOC1"].dimension == "Social" and t.indicators["SOC1"].unit == "%"
    assert v.fact_sheet == "https://example.org/x"


def test_a_comma_separated_csv_keeps_commas_out_of_numbers():
    with pytest.raises(InputError) as e:
        parse_csv('region,indicator,name,dimension,baseline,policy\nDE14,A,a,Social,"1,5",2\n')
    assert e.value.problems == [("line 2.baseline", "must be a number (got '1,5')")]


def test_every_problem_is_named_at_once():
    text = (
        "region,indicator,name,dimension,baseline,policy,threshold\n"
        "DE14,A,a,Social,1,2,\n"
        "DE14,A,a,Social,3,4,\n"  # the same region, indicator and scenario again
        "RO024,A,a,Economy,1,2,\n"  # another dimension for A
        "toolongregioncode123,B,b,Social,1,2,x\n"
    )
    with pytest.raises(InputError) as e:
        parse_csv(text)
    fields = [f for f, _ in e.value.problems]
    assert fields == ["line 3", "line 4.dimension", "line 5.region", "line 5.threshold"]


def test_json_rows_and_media_types():
    rows = [
        {
            "region": "MT00",
            "indicator": "E1",
            "name": "e",
            "dimension": "Environment",
            "baseline": 0,
            "policy": 2,
            "scenario": "CAP219",
        }
    ]
    t = parse_json({"rows": rows})
    assert t.values[0].relative is None and t.values[0].change == 2  # from 0: no relative change
    assert (
        parse(
            b'[{"region": "MT00", "indicator": "E1", "name": "e", "dimension": "ENV", "baseline": 4, '
            b'"policy": 3}]',
            "application/json; charset=utf-8",
        )
        .values[0]
        .relative
        == -25
    )
    with pytest.raises(InputError, match="content-type"):
        parse(b"x", "text/html")
    with pytest.raises(InputError, match="charset"):
        parse("région".encode("latin-1"), "text/csv; charset=utf-8")


def test_relative_change_of_a_negative_baseline_keeps_its_direction():
    assert Value("R", "I", "p", -10.0, -5.0).relative == 50.0
    assert Value("R", "I", "p", -10.0, -15.0).relative == -50.0


def test_the_same_table_has_the_same_id_whatever_the_row_order():
    a = "region,indicator,name,dimension,baseline,policy\nDE14,A,a,Social,1,2\nMT00,A,a,Social,3,4\n"
    b = "region,indicator,name,dimension,baseline,policy\nMT00,A,a,Social,3,4\nDE14,A,a,Social,1,2\n"
    assert parse_csv(a).key() == parse_csv(b).key()
    assert parse_csv(a).key() != parse_csv(a.replace("3,4", "3,5")).key()


def test_land_use_table_takes_a_regions_preset_before_other_landscapes():
    other = preset_spec("DE14").model_dump()
    other["scenarios"]["baseline"] = {**other["scenarios"]["baseline"], "forest": 50.0, "arable_land": 15.1}
    posted = parse_spec(other)
    t = land_use_table([("aaaa", posted), ("DE14", preset_spec("DE14")), ("MT00", preset_spec("MT00"))])
    forest = [v for v in t.values if v.region == "DE14" and v.indicator == "LU5" and v.scenario == "CAP209"]
    assert len(forest) == 1 and forest[0].baseline == pytest.approx(33.2 / 99.9 * 100, abs=1e-4)
    only_posted = land_use_table([("aaaa", posted)])
    assert next(v for v in only_posted.values if v.indicator == "LU5").baseline != forest[0].baseline
    assert {v.scenario for v in t.values} == {"CAP209", "CAP219"}
    assert len(t.values) == 2 * 2 * 9  # two regions, two policies, nine land uses
