"""kfsem_csp.plot.draw: PNG and SVG pictures of a model, and of a scene solved or explained."""

import os
import re
import struct
import sys
from html import escape

import pytest

from kfsem_csp import KfsemError

matplotlib = pytest.importorskip("matplotlib")
from kfsem_csp.plot import EDGE_STYLES, draw  # noqa: E402  (only once matplotlib is known to be there)

SCENES = {"model only": None, "solved": "case2", "unsolvable": "case1"}


def svg_text(model, scene, path):
    """The SVG with its words kept as text (matplotlib draws them as curves by default)."""
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        draw(model, path, scene=scene)
    return path.read_text(encoding="utf-8")


@pytest.mark.parametrize("case", SCENES)
def test_draw_writes_a_png(case, tmp_path, stacking, bundled_scene):
    scene = None if SCENES[case] is None else bundled_scene("stacking", SCENES[case])
    path = tmp_path / "picture.png"
    draw(stacking, path, scene=scene)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert height > 0 and width > height * (1.5 if scene is not None else 0.9)  # two panels: wide
    assert os.listdir(tmp_path) == ["picture.png"]


@pytest.mark.parametrize("task", ["stacking", "serving"])
def test_the_svg_of_a_model_shows_its_groups_and_constraints(tmp_path, bundled_models, task):
    model = bundled_models[task]
    text = svg_text(model, None, tmp_path / "model.svg")
    assert text.startswith("<?xml") and "</svg>" in text
    assert f"task model: {len(model.groups)} groups" in text
    for name in model.groups:
        assert re.search(rf">{name}\b", text), name
        for domain in model.group(name).domains:
            assert escape(domain.label(), quote=False) in text
    pairs = [c for c in model.constraints() if len(c.groups) == 2]
    drawn = [c for c in pairs if EDGE_STYLES.get(c.tag, ()) is not None]
    assert drawn  # both models have constraints drawn as edges
    for constraint in drawn:
        for line in constraint.label().splitlines():
            assert escape(line, quote=False) in text, line
    if len(drawn) < len(pairs):
        assert "(not drawn)" in text
    assert "scene from above" not in text


def test_the_svg_of_a_solved_scene_marks_the_chosen_objects(tmp_path, stacking, bundled_scene):
    scene = bundled_scene("stacking", "case2")
    text = svg_text(stacking, scene, tmp_path / "solved.svg")
    assert "chosen objects (group names)" in text
    assert "O1 [c2]" in text and "O4 [c3]" in text  # the grouping `kfsem solve` prints


def test_the_svg_of_an_unsolvable_scene_shows_why(tmp_path, stacking, bundled_scene):
    text = svg_text(stacking, bundled_scene("stacking", "case1"), tmp_path / "unsolvable.svg")
    assert "no grouping; the closest candidate per group and why" in text
    assert "[c2]" not in text and "[c3]" not in text


def test_only_png_and_svg_are_drawn(tmp_path, stacking):
    with pytest.raises(KfsemError, match=r"ending in \.png or \.svg"):
        draw(stacking, tmp_path / "picture.gif")
    assert os.listdir(tmp_path) == []


def test_a_picture_that_cannot_be_written_leaves_the_old_file(tmp_path, monkeypatch, stacking):
    output = tmp_path / "picture.png"
    output.write_bytes(b"old picture")

    def failing_replace(source, target):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(KfsemError, match="cannot write .*No space left on device"):
        draw(stacking, output)
    monkeypatch.undo()
    assert output.read_bytes() == b"old picture"
    assert os.listdir(tmp_path) == ["picture.png"]  # no temporary file left behind


def test_without_matplotlib_the_error_says_how_to_install_it(tmp_path, monkeypatch, stacking):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # `import matplotlib` fails
    with pytest.raises(KfsemError, match=r"pip install 'kfsem-csp\[plot\]'"):
        draw(stacking, tmp_path / "picture.png")
    assert os.listdir(tmp_path) == []


def test_a_repaired_scene_outlines_the_changed_objects_with_their_notes(tmp_path, bundled_models,
                                                                         bundled_scene):
    from kfsem_csp import repairs

    model, scene = bundled_models["stacking"], bundled_scene("stacking", "case1")
    repair = repairs(model, scene).items[0]
    path = tmp_path / "repair.svg"
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        draw(model, path, scene=repair.applied(scene), highlights={"O1": "color: green -> blue"})
    text = path.read_text(encoding="utf-8")
    assert "changed objects outlined" in text and "color: green -&gt; blue" in text
    assert "O2 [c2]" in text and "O1 [c3]" in text


def test_any_grouping_can_be_drawn_and_objects_have_their_colours(bundled_models, bundled_scene,
                                                                 tmp_path):
    from kfsem_csp import KfsemError
    from kfsem_csp.plot import _face, draw

    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    draw(model, tmp_path / "second.png", scene=scene, grouping=2)
    assert (tmp_path / "second.png").read_bytes().startswith(b"\x89PNG")
    with pytest.raises(KfsemError, match="no grouping 3; give one from 1 to 2"):
        draw(model, tmp_path / "third.png", scene=scene, grouping=3)
    assert not (tmp_path / "third.png").exists()
    assert [_face(scene, i) for i in range(scene.n_objects)] == [
        c.lower() for c in scene.attributes["color"]]
    serving = bundled_scene("serving", "scene1")
    faces = {_face(serving, i) for i in range(serving.n_objects)}
    assert "#c8a27a" in faces and "lightgrey" not in faces  # "light brown" is known
