"""Stage 1: loading and validating FORMAT.md input."""

import copy
import hashlib
import json
import math

import numpy as np
import pytest
from builders import SCHEMA, demonstrations, keyframe, scene, stacking_document, toy

import kfsem_csp
from kfsem_csp import InputFormatError, KfsemError, load_demonstrations, load_scene
from kfsem_csp.loading import DEFAULT_EXTENT, demonstrations_from_dict, scene_from_dict


def write(tmp_path, document, name="file.json"):
    path = tmp_path / name
    path.write_text(json.dumps(document))
    return path


def test_loads_demonstrations_as_arrays(tmp_path):
    demos = load_demonstrations(write(tmp_path, stacking_document()))
    assert [d.name for d in demos.demonstrations] == ["demo 1", "demo 2", "demo 3"]
    assert [d.n_keyframes for d in demos.demonstrations] == [3, 4, 5]
    first = demos.demonstrations[0]
    assert first.object_ids == ("A", "B")
    assert first.positions.shape == (3, 2, 3)
    assert first.discrete["color"][0].tolist() == ["red", "red"]
    assert first.continuous["size"][0].tolist() == [0.04, 0.03]
    assert first.held is None  # no object says held: derived from the gripper later
    assert demos.attributes == SCHEMA


def test_accepts_str_and_path(tmp_path):
    path = write(tmp_path, stacking_document())
    assert load_demonstrations(str(path)).demonstrations[0].n_objects == 2


def test_loading_never_modifies_the_file(tmp_path):
    path = write(tmp_path, stacking_document())
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    load_demonstrations(path)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before


def test_errors_are_kfsem_and_value_errors():
    assert issubclass(InputFormatError, KfsemError)
    assert issubclass(KfsemError, ValueError)


def _broken(mutate):
    document = stacking_document()
    mutate(document)
    return document


def _first_object(document):
    return document["demonstrations"][0]["keyframes"][1]["objects"][0]


@pytest.mark.parametrize("mutate, expected", [
    (lambda d: d.update(format="kfsem.demonstrations/2"), "format is 'kfsem.demonstrations/2'"),
    (lambda d: d.pop("attributes"), "attributes is missing"),
    (lambda d: d["attributes"].update(size="real"), "attribute 'size' has kind 'real'"),
    (lambda d: d.update(demonstrations=[]), "demonstrations is missing or empty"),
    (lambda d: d.update(extra=1), "unknown key(s) ['extra']"),
    (lambda d: _first_object(d)["attributes"].update(weight=3), "attribute 'weight' is not declared"),
    (lambda d: _first_object(d)["attributes"].update(color=True), "discrete attribute 'color' is True"),
    (lambda d: _first_object(d)["attributes"].update(size="big"), "attribute 'size' is 'big'"),
    (lambda d: _first_object(d)["pose"]["orientation"].update(w=0.5), "orientation has length"),
    (lambda d: _first_object(d)["pose"]["position"].update(x=math.nan), "pose.position.x is nan"),
    (lambda d: _first_object(d)["pose"]["position"].pop("z"), "lacks ['z']"),
    (lambda d: _first_object(d).update(held="yes"), "held is 'yes'"),
    (lambda d: _first_object(d).update(extent={"x": 0, "y": 1, "z": 1}), "extent is"),
    (lambda d: _first_object(d).update(colour="red"), "unknown key(s) ['colour']"),
    (lambda d: d["demonstrations"][0]["keyframes"][1].update(gripper="half"), "gripper is 'half'"),
    (lambda d: d["demonstrations"][0]["keyframes"][1]["objects"].pop(), "objects differ"),
    (lambda d: d["demonstrations"][0]["keyframes"][1]["objects"].append(
        copy.deepcopy(_first_object(d))), "appears twice"),
    (lambda d: d["demonstrations"][1].update(name="demo 1"), "appear more than once"),
    (lambda d: d["demonstrations"][0].update(keyframes=[]), "keyframes is empty"),
])
def test_bad_input_names_what_and_where(mutate, expected):
    with pytest.raises(InputFormatError) as error:
        demonstrations_from_dict(_broken(mutate), source="demos.json")
    message = str(error.value)
    assert expected in message
    assert "demos.json" in message


def test_object_errors_name_demonstration_keyframe_and_object():
    def mutate(d):
        _first_object(d)["pose"]["orientation"].update(w=0.5)
    with pytest.raises(InputFormatError, match=r"demonstration 'demo 1', keyframe 2, object 'A'"):
        demonstrations_from_dict(_broken(mutate), source="demos.json")


def test_end_effector_errors_name_the_keyframe():
    def mutate(d):
        d["demonstrations"][2]["keyframes"][0]["end_effector"]["orientation"]["x"] = 3.0
    with pytest.raises(InputFormatError, match=r"demonstration 'demo 3', keyframe 1: end_effector"):
        demonstrations_from_dict(_broken(mutate))


def test_missing_and_invalid_files(tmp_path):
    with pytest.raises(InputFormatError, match="does not exist"):
        load_demonstrations(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(InputFormatError, match="line 1"):
        load_demonstrations(bad)


def test_quaternion_within_tolerance_is_normalised():
    document = stacking_document()
    _first_object(document)["pose"]["orientation"] = {"x": 0, "y": 0, "z": 0, "w": 1.0005}
    demos = demonstrations_from_dict(document)
    assert np.linalg.norm(demos.demonstrations[0].orientations[1, 0]) == pytest.approx(1.0)


def test_extent_defaults_to_size_cube_then_documented_default():
    objects = [toy("A", 0, 0, color="red", shape="cube", size=0.04),
               {"id": "B", "pose": {"position": {"x": 1, "y": 0, "z": 0},
                                    "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                "attributes": {"color": "red"}},
               toy("C", 0, 1, color="red", shape="cube", size=0.04, extent=(0.1, 0.2, 0.3))]
    demos = demonstrations_from_dict(demonstrations([keyframe((0, 0, 1), "open", objects)]))
    extents = demos.demonstrations[0].extents[0]
    assert extents.tolist() == [[0.04] * 3, [DEFAULT_EXTENT] * 3, [0.1, 0.2, 0.3]]


def test_declared_attribute_may_be_missing():
    objects = [{"id": "B", "pose": {"position": {"x": 1, "y": 0, "z": 0},
                                    "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}}]
    demo = demonstrations_from_dict(demonstrations([keyframe((0, 0, 1), "open", objects)])
                                    ).demonstrations[0]
    assert demo.discrete["color"][0, 0] is None
    assert math.isnan(demo.continuous["size"][0, 0])


def test_scene_is_sorted_by_id_and_ignores_held(tmp_path):
    objects = [toy("O10", 0, 0, color="red", shape="cube", size=0.04, held=True),
               toy("O2", 1, 0, color="blue", shape="cube", size=0.05)]
    loaded = load_scene(write(tmp_path, scene(objects)))
    assert loaded.object_ids == ("O2", "O10")
    assert loaded.attributes["color"] == ("blue", "red")
    assert loaded.positions[1].tolist() == [0, 0, 0.02]


@pytest.mark.parametrize("mutate, expected", [
    (lambda d: d.update(format="kfsem.scene/0"), "format is 'kfsem.scene/0'"),
    (lambda d: d.update(objects={}), "objects is not a list"),
    (lambda d: d["objects"][0].update(id=None), "object id is None"),
    (lambda d: d["objects"][0]["attributes"].update(color=[1]), "attribute 'color' is [1]"),
    (lambda d: d.update(frame=""), "frame is ''"),
])
def test_bad_scene_input(mutate, expected):
    document = scene([toy("O1", 0, 0, color="red", shape="cube", size=0.04)])
    mutate(document)
    with pytest.raises(InputFormatError) as error:
        scene_from_dict(document, source="scene.json")
    assert expected in str(error.value) and "scene.json" in str(error.value)


def test_public_api_is_explicit():
    for name in ["load_demonstrations", "learn", "LearningConfig", "TaskModel", "save_model",
                 "load_model", "KfsemError", "load_scene"]:
        assert name in kfsem_csp.__all__
