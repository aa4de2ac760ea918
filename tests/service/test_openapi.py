"""openapi/openapi.json is the app's own, and schemathesis finds no server error in it."""
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from schemathesis.checks import not_a_server_error

from app.openapi import DEFAULT, text

PRESETS = ["RO024", "MT00", "DE14", "SE061"]
NAMES = {"/api/v1/landscapes/{ident}/views/{name}":
         [f"{s}.{e}" for s in ("baseline", "CAP209") for e in ("jpg", "png")],
         "/api/v1/landscapes/{ident}/grids/{name}":
         ["dem.asc", "baseline.tif", "CAP219-changes.prj", "baseline-sub.asc"]}


def test_committed_openapi_is_up_to_date():
    assert DEFAULT.read_text(encoding="utf-8") == text(), "run: python -m app.openapi"


def fuzz(op, statuses):
    """The hypothesis test of one operation; the status codes it gets go into statuses."""
    @given(op.as_strategy(), st.integers(0, 3), st.data())
    @settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    def run(case, pick, data):
        params = case.path_parameters or {}
        if "ident" in params and pick:  # most cases on a real landscape and layer
            params["ident"] = data.draw(st.sampled_from(PRESETS))
            if op.path in NAMES:
                params["name"] = data.draw(st.sampled_from(NAMES[op.path]))
            if pick == 2:  # some with none of the fuzzed query: the defaults must render
                case.query = {}
        response = case.call(timeout=120)
        statuses.setdefault(op.path, set()).add(response.status_code)
        case.validate_response(response, checks=[not_a_server_error])

    return run


def test_no_input_gives_a_server_error(live_schema):
    """Every operation fuzzed from its schema (schemathesis, hypothesis underneath); half the
    cases on a real landscape and layer, so the query parameters reach the renderer.
    (Driven by hand: schemathesis' pytest plugin does not run under pytest 9.)"""
    failures, statuses = [], {}
    for result in live_schema.get_all_operations():
        op = result.ok()
        try:
            fuzz(op, statuses)()
        except Exception as e:  # collect every operation's failure, then report them together
            failures.append(f"{op.method.upper()} {op.path}: {e}")
    assert not failures, "\n\n".join(failures)
    assert 200 in statuses["/api/v1/landscapes/{ident}/views/{name}"]  # the fuzzing reached real views
