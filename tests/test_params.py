"""app.params is the one view-parameter module: every face maps its spelling onto ViewParams
through it, and no face imports another."""
import ast
import json
from pathlib import Path

import pytest
import typer

from app.params import IMAGE_SUFFIXES, VIEW_QUERY, view_params, view_request
from engine.errors import InputError, NotFoundError
from engine.render import ViewParams

ROOT = Path(__file__).resolve().parent.parent
FACES = {"app.api.landscapes": "app/api/landscapes.py", "app.api.wpvs": "app/api/wpvs.py",
         "app.api.front": "app/api/front.py", "app.api.ops": "app/api/ops.py", "app.soap": "app/soap.py",
         "app.cli": "app/cli.py"}


def _imports(path: Path, package: str) -> set[str]:
    """Modules a file imports, relative imports resolved against its package."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            found.add(base)
            found |= {f"{base}.{a.name}" for a in node.names}
    return found


@pytest.mark.parametrize("face", FACES)
def test_no_face_imports_another(face):
    package = face.rpartition(".")[0]
    others = set(FACES) - {face}
    assert not _imports(ROOT / FACES[face], package) & others


def test_the_rest_route_declares_exactly_the_view_fields():
    """The route's declared parameters document the query (openapi.json, itself held to the
    app by test_openapi); they are ViewParams' fields, the format being the file's suffix."""
    doc = json.loads((ROOT / "openapi/openapi.json").read_text(encoding="utf-8"))
    route = doc["paths"]["/api/v1/landscapes/{ident}/views/{name}"]["get"]
    declared = [p["name"] for p in route["parameters"] if p["in"] == "query"]
    assert sorted(declared) == sorted(VIEW_QUERY)
    assert set(VIEW_QUERY) | {"format"} == set(ViewParams.model_fields)


def test_the_cli_has_an_option_for_every_view_field():
    from app.cli import app
    render = typer.main.get_command(app).commands["render"]
    options = {opt.removeprefix("--") for p in render.params for opt in p.opts}
    assert set(VIEW_QUERY) <= options


def test_soap_and_wpvs_name_only_view_fields():
    from app.api.wpvs import VIEW_KVP
    from app.settings import Settings
    from app.soap import make_service
    get_view = make_service(None, Settings()).public_methods["GetView"]
    elements = set(get_view.in_message._type_info) - {"landscape", "scenario"}
    assert elements <= set(ViewParams.model_fields)
    assert set(VIEW_KVP.values()) <= set(ViewParams.model_fields)


def test_every_spelling_of_one_view_is_one_view():
    rest = view_request("CAP209.JPG", {"yaw": "30", "poi": "100,200", "background": "AABBCC", "width": "640",
                                       "height": "480", "highlight": "true", "unknown": "x"}, 4096)
    typed = view_params({"yaw": 30.0, "poi": [100, 200], "background": "0xaabbcc", "width": 640,
                         "height": 480, "highlight": True, "legend": None, "format": "jpeg"}, 4096)
    assert rest == ("CAP209", typed)
    assert typed.poi.z is None and typed.background == "#aabbcc"


def test_the_service_limit():
    assert view_params({}, 512).width == 512, "a default size over the limit is shrunk to fit"
    assert view_params({}, 512).height == 384
    with pytest.raises(InputError) as e:
        view_params({"width": 1024, "height": 300}, 512)
    assert e.value.problems == [("width", "must be <= 512 px on this service")]
    assert view_params({"width": 4096, "height": 16}).width == 4096, "no limit: the renderer's own"


def test_bad_names_and_values_name_the_field():
    with pytest.raises(NotFoundError) as e:
        view_request("baseline.gif", {}, 4096)
    assert e.value.field == "format" and ".jpg, .jpeg, .png" in str(e.value)
    with pytest.raises(InputError) as e:
        view_request("baseline.png", {"poi": "1,2,3,4", "yaw": "north"}, 4096)
    assert dict(e.value.problems).keys() == {"poi", "yaw"}
    assert dict(e.value.problems)["poi"] == "must be x,y or x,y,z in metres"
    assert IMAGE_SUFFIXES == {"jpg": "jpeg", "jpeg": "jpeg", "png": "png"}
