"""YAML demonstrations and scenes (io/yaml_text.py): the same content as JSON, safely read."""

from __future__ import annotations

import builtins
import io
import json

import pytest

import kfsem_csp as kf
from kfsem_csp import InputFormatError

pytest.importorskip("ruamel.yaml")
from ruamel.yaml import YAML  # noqa: E402


def as_yaml(document) -> str:
    stream = io.StringIO()
    writer = YAML(typ="safe", pure=True)
    writer.default_flow_style = False
    writer.dump(document, stream)
    return stream.getvalue()


def test_yaml_files_learn_and_solve_as_their_json_does(root, tmp_path):
    demos_json = root / "instances" / "stacking" / "demonstrations.json"
    scene_json = root / "instances" / "stacking" / "scenes" / "two_pairs.json"
    demos_yaml, scene_yaml = tmp_path / "demos.yaml", tmp_path / "scene.yml"
    demos_yaml.write_text(as_yaml(json.loads(demos_json.read_text())), encoding="utf-8")
    scene_yaml.write_text(as_yaml(json.loads(scene_json.read_text())), encoding="utf-8")
    model = kf.learn(kf.load_demonstrations(demos_yaml))
    assert model == kf.learn(kf.load_demonstrations(demos_json))
    assert kf.solve(model, kf.load_scene(scene_yaml)).assignment == \
        kf.solve(model, kf.load_scene(scene_json)).assignment


SCENE = """\
format: kfsem.scene/1
objects:
  - id: "O1"
    pose:
      position: {x: 0.4, y: -0.2, z: 5e-2}
      orientation: {x: 0, y: 0, z: 0, w: 1}
    attributes: {category: toy, instance: geometric, color: "on", shape: no, size: 4e-2}
"""


def test_yaml_1_2_keeps_on_and_no_as_text_and_reads_5e_2_as_a_number(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE, encoding="utf-8")
    scene = kf.load_scene(path)
    assert scene.attributes["shape"] == ("no",) and scene.attributes["color"] == ("on",)
    assert scene.positions[0, 2] == pytest.approx(0.05)
    assert scene.attributes["size"] == (0.04,)


@pytest.mark.parametrize("text, message", [
    (SCENE.replace("size: 4e-2", "size: 4e-2, made: 2024-01-01"),
     r"'made' holds datetime.date\(2024, 1, 1\).*Quote it"),
    (SCENE.replace("    pose:", "    id: O2\n    pose:"), r"not valid YAML at line 4.*repeated key"),
    (SCENE.replace("{x: 0.4,", "{x: 0.4"), r"not valid YAML at line \d+, column \d+"),
    (SCENE.replace('id: "O1"', "id: !!binary aGVsbG8="), r"holds b'hello'"),
    (SCENE.replace("format:", "1: 2\nformat:"), r"has the key 1, which is not a string"),
])
def test_what_json_could_not_hold_is_refused_with_where(tmp_path, text, message):
    path = tmp_path / "scene.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputFormatError, match=message):
        kf.load_scene(path)


def test_without_ruamel_a_yaml_file_says_what_to_install(tmp_path, monkeypatch):
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE, encoding="utf-8")
    real_import = builtins.__import__

    def no_ruamel(name, *args, **kwargs):
        if name.startswith("ruamel"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ruamel)
    with pytest.raises(InputFormatError, match=r'pip install "kfsem-csp\[yaml\]"'):
        kf.load_scene(path)


def test_the_file_is_only_read(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE, encoding="utf-8")
    kf.load_scene(path)
    assert path.read_text(encoding="utf-8") == SCENE


def test_content_errors_name_the_line_of_the_object_or_keyframe(tmp_path, root):
    bad = SCENE + """  - id: O2
    pose:
      position: {x: 0.6, y: 0, z: 0.02}
      orientation: {x: 0, y: 0, z: 0, w: 3}
"""
    path = tmp_path / "scene.yaml"
    path.write_text(bad, encoding="utf-8")
    with pytest.raises(InputFormatError, match=r"object 'O2': pose.orientation .*\(line 8 of "
                                               r"the YAML file\)"):
        kf.load_scene(path)
    document = json.loads((root / "instances" / "stacking" / "demonstrations.json").read_text())
    second = document["demonstrations"][1]
    second["keyframes"][1]["gripper"] = "half"
    text = as_yaml(document)
    path = tmp_path / "demos.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputFormatError, match=r"keyframe 2: gripper is 'half'") as raised:
        kf.load_demonstrations(path)
    line = int(str(raised.value).rsplit("line ", 1)[1].split()[0])
    lines = text.splitlines()
    (bad_line,) = [i for i, t in enumerate(lines, start=1) if "gripper: half" in t]
    assert line <= bad_line < line + 12  # the keyframe that holds it starts there
