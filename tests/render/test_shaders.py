"""The shader loader: every source of shaders/ expands, and an include cycle is an error."""
from importlib import resources

import pytest

from engine.render.shaders import FOLDER, expand_includes, shader_source


def test_an_include_cycle_is_named_not_recursed():
    files = {"a.glsl": "#version 330\n#include b.glsl\n", "b.glsl": "#include c.glsl\n",
             "c.glsl": "  // c\n#include a.glsl\n"}
    with pytest.raises(ValueError, match=r"include cycle: a.glsl -> b.glsl -> c.glsl -> a.glsl"):
        expand_includes("a.glsl", files.__getitem__)
    with pytest.raises(ValueError, match=r"include cycle: s.glsl -> s.glsl"):
        expand_includes("s.glsl", {"s.glsl": "#include s.glsl"}.__getitem__)


def test_includes_expand_in_place_and_twice_is_no_cycle():
    files = {"main.glsl": "#version 330\n#include a.glsl\n#include a.glsl\nvoid main() {}\n",
             "a.glsl": "float a;\n"}
    expanded = expand_includes("main.glsl", files.__getitem__)  # the directive's line break stays
    assert expanded == "#version 330\nfloat a;\n\nfloat a;\n\nvoid main() {}\n"


def test_every_shader_of_the_folder_expands_with_its_defines():
    names = [f.name for f in resources.files("engine.render").joinpath(FOLDER).iterdir()
             if f.name.endswith(".glsl")]
    assert len(names) > 10, f"the folder's shaders are found: {names}"
    for name in names:
        assert "#include" not in shader_source(name)
    text = shader_source("sprite.vert.glsl", ("SHAPE_CONE", "REALISTIC"))
    assert text.index("#define SHAPE_CONE") > text.index("#version")
