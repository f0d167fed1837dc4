"""kfsem_csp.io.inputs: loading and validating the demonstration and scene formats of docs/formats.md."""

import copy
import hashlib
import json
import math
import random
from pathlib import Path

import numpy as np
import pytest
from builders import SCHEMA, demonstrations, keyframe, scene, stacking_document, toy

from kfsem_csp import (
    InputFormatError,
    demonstrations_from_dict,
    load_demonstrations,
    load_scene,
    scene_from_dict,
    solve,
)
from kfsem_csp.io import inputs
from kfsem_csp.io.inputs import (
    CONTINUOUS_LIMIT,
    COORDINATE_LIMIT,
    DEFAULT_EXTENT,
    DISCRETE_INTEGER_LIMIT,
)

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = sorted((ROOT / "instances").glob("*/demonstrations.json")) + sorted(
    (ROOT / "instances").glob("*/scenes/*.json"))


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


# --------------------------------------------------------------------------- ids and order


def test_scene_order_is_total_so_shuffling_never_changes_it():
    objects = [toy(oid, i, 0, color="red", shape="cube", size=0.04)
               for i, oid in enumerate(["O1", "O01", "A1", "A01", "O2", "O10"])]
    first = scene_from_dict(scene(objects))
    assert first.object_ids == ("A01", "A1", "O01", "O1", "O2", "O10")
    for seed in range(10):
        shuffled = random.Random(seed).sample(objects, len(objects))
        again = scene_from_dict(scene(shuffled))
        assert again.object_ids == first.object_ids
        assert np.array_equal(again.positions, first.positions)
        assert again.attributes == first.attributes


def test_ids_with_unicode_digits_load():
    objects = [toy(oid, i, 0, color="red", shape="cube", size=0.04)
               for i, oid in enumerate(["O²", "O2", "O١٠"])]
    assert scene_from_dict(scene(objects)).object_ids == ("O2", "O²", "O١٠")


def test_demonstration_objects_are_sorted_the_same_way():
    objects = [toy(oid, i, 0, color="red", shape="cube", size=0.04)
               for i, oid in enumerate(["O10", "O01", "O1"])]
    demo = demonstrations_from_dict(demonstrations([keyframe((0, 0, 1), "open", objects)]))
    first = demo.demonstrations[0]
    assert first.object_ids == ("O01", "O1", "O10")
    assert first.positions[0, :, 0].tolist() == [1, 2, 0]


def test_integer_ids_are_read_as_strings():
    objects = [toy(10, 0, 0, color="red", shape="cube", size=0.04),
               toy(2, 1, 0, color="red", shape="cube", size=0.04)]
    assert scene_from_dict(scene(objects)).object_ids == ("2", "10")


def test_a_duplicate_id_in_a_later_keyframe_is_named():
    document = stacking_document()
    objects = document["demonstrations"][0]["keyframes"][2]["objects"]
    objects.append(copy.deepcopy(objects[0]))
    with pytest.raises(InputFormatError, match=r"demonstration 'demo 1', keyframe 3: object id "
                                               r"'A' appears twice"):
        demonstrations_from_dict(document)


# --------------------------------------------------------------------------- numbers


def _scene_object(**changes):
    obj = toy("O1", 0.1, 0.2, color="red", shape="cube", size=0.04)
    for path, value in changes.items():
        target = obj
        *parents, leaf = path.split("__")
        for key in parents:
            target = target[key]
        target[leaf] = value
    return obj


@pytest.mark.parametrize("changes, expected", [
    ({"pose__position__x": 10**400}, r"object 'O1': pose.position.x is an integer of about 401 "
                                     r"digits, beyond \+-1e\+06"),
    ({"pose__position__y": 2e6}, r"object 'O1': pose.position.y is 2000000.0, beyond \+-1e\+06"),
    ({"pose__position__z": 1e308}, r"pose.position.z is 1e\+308, beyond"),
    ({"pose__orientation__w": 10**400}, r"object 'O1': pose.orientation.w is an integer"),
    ({"pose__orientation__w": -math.inf}, r"pose.orientation.w is -inf.*finite"),
    ({"pose__orientation": {"x": 0, "y": 0, "z": 0, "w": 0}}, r"orientation has length 0,"),
    ({"pose__orientation": {"x": 0.0, "y": 0.0}}, r"pose.orientation lacks \['w', 'z'\]"),
    ({"extent": {"x": 1, "y": 1, "z": 10**400}}, r"object 'O1': extent.z is an integer"),
    ({"extent": {"x": 1, "y": 1, "z": 1.5e6}}, r"object 'O1': extent.z is 1500000.0, beyond"),
    ({"extent": {"x": 1, "y": -1, "z": 1}}, r"object 'O1': extent is \[1.0, -1.0, 1.0\]"),
    ({"attributes__size": 2e6}, r"object 'O1': attribute 'size' is 2e\+06 and stands for the "
                                r"missing extent"),
    ({"attributes__size": 10**400}, r"object 'O1': attribute 'size' is an integer of about 401"),
    ({"attributes__size": math.nan}, r"object 'O1': attribute 'size' is nan"),
    ({"attributes__size": 2 * CONTINUOUS_LIMIT}, r"attribute 'size' is 2000000000000.0"),
    ({"attributes__code": DISCRETE_INTEGER_LIMIT + 1}, r"attribute 'code' is 9007199254740992"),
    ({"attributes__code": True}, r"attribute 'code' is True"),
    ({"attributes__code": None}, r"attribute 'code' is None"),
    ({"held": 1}, r"object 'O1': held is 1"),
])
def test_scene_numbers_beyond_the_limits_are_named(changes, expected):
    with pytest.raises(InputFormatError, match=expected) as error:
        scene_from_dict(scene([_scene_object(**changes)]), source="scene.json")
    assert str(error.value).startswith("file 'scene.json', object 'O1': ") or \
        "file 'scene.json'" in str(error.value)


def test_limits_are_the_documented_ones():
    assert (COORDINATE_LIMIT, CONTINUOUS_LIMIT, DISCRETE_INTEGER_LIMIT) == (1e6, 1e12, 2**53 - 1)
    docs = (ROOT / "docs" / "formats.md").read_text(encoding="utf-8")
    for text in ("10^6", "10^12", "2^53 - 1", "0.05", "1e-3"):
        assert text in docs


def test_numbers_at_the_limits_load():
    obj = _scene_object(pose__position__x=-COORDINATE_LIMIT, attributes__size=0.04,
                        attributes__code=DISCRETE_INTEGER_LIMIT,
                        extent={"x": COORDINATE_LIMIT, "y": 1, "z": 1})
    loaded = scene_from_dict(scene([obj]))
    assert loaded.positions[0, 0] == -COORDINATE_LIMIT
    assert loaded.attributes["code"] == (DISCRETE_INTEGER_LIMIT,)


def test_nan_continuous_value_is_an_error_not_a_missing_value():
    document = stacking_document()
    _first_object(document)["attributes"]["size"] = math.nan
    with pytest.raises(InputFormatError, match=r"keyframe 2, object 'A': attribute 'size' is nan"):
        demonstrations_from_dict(document)


def test_demonstration_values_beyond_the_limits_are_named():
    document = stacking_document()
    document["demonstrations"][1]["keyframes"][0]["end_effector"]["position"]["z"] = 10**400
    with pytest.raises(InputFormatError, match=r"demonstration 'demo 2', keyframe 1: "
                                               r"end_effector.position.z is an integer"):
        demonstrations_from_dict(document)
    document = stacking_document()
    _first_object(document)["attributes"]["size"] = -2 * CONTINUOUS_LIMIT
    with pytest.raises(InputFormatError, match=r"object 'A': attribute 'size' is -2000000000000"):
        demonstrations_from_dict(document)


# --------------------------------------------------------------------------- text


SURROGATE = "\ud800"


@pytest.mark.parametrize("mutate, expected", [
    (lambda d: _first_object(d).update(id="A" + SURROGATE), r"object id 'A\\ud800' contains a lone"),
    (lambda d: _first_object(d)["attributes"].update(color=SURROGATE), r"object 'A': attribute "
                                                                       r"'color' '\\ud800'"),
    (lambda d: _first_object(d)["attributes"].update({SURROGATE: 1}), r"an attribute name "
                                                                      r"'\\ud800'"),
    (lambda d: d["attributes"].update({SURROGATE: "discrete"}), r"declared attribute name"),
    (lambda d: d["demonstrations"][0].update(name=SURROGATE), r"demonstration '#1': name "
                                                              r"'\\ud800'"),
    (lambda d: d.update(frame=SURROGATE), r"frame '\\ud800' contains a lone surrogate"),
    (lambda d: d.update({SURROGATE: 1}), r"unknown key\(s\) \['\\ud800'\]"),
    (lambda d: d.update(format=SURROGATE), r"format is '\\ud800'"),
])
def test_lone_surrogates_are_named_and_the_message_is_printable(mutate, expected):
    with pytest.raises(InputFormatError, match=expected) as error:
        demonstrations_from_dict(_broken(mutate), source="demos.json")
    str(error.value).encode("utf-8")  # would raise UnicodeEncodeError if the text leaked


def test_a_lone_surrogate_escaped_in_a_file_is_named(tmp_path):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene([toy("O1", 0, 0, color="red", shape="cube", size=0.04)]))
                    .replace('"red"', '"\\ud800"'))
    with pytest.raises(InputFormatError, match=r"object 'O1': attribute 'color' '\\ud800'"):
        load_scene(path)


def test_empty_and_non_string_names_are_rejected():
    for mutate, expected in [
        (lambda d: d["demonstrations"][0].update(name=""), r"demonstration '#1': name is ''"),
        (lambda d: d["demonstrations"][0].update(name=["x"]), r"name is \['x'\]"),
        (lambda d: _first_object(d).update(id=""), r"keyframe 2: object id is ''"),
    ]:
        with pytest.raises(InputFormatError, match=expected):
            demonstrations_from_dict(_broken(mutate))


def test_non_string_keys_in_a_parsed_document_are_named():
    document = stacking_document()
    _first_object(document)["pose"][1] = 2
    with pytest.raises(InputFormatError, match=r"object 'A': pose has the non-string key 1"):
        demonstrations_from_dict(document)


# --------------------------------------------------------------------------- files


def test_non_utf8_bytes_are_named(tmp_path):
    path = tmp_path / "scene.json"
    path.write_bytes(b'{"format": "kfsem.scene/1",\n "objects": [\xff]}')
    with pytest.raises(InputFormatError, match=r"file '.*scene.json' is not UTF-8 text: byte 0xff "
                                               r"at line 2, column 14"):
        load_scene(path)


def test_byte_order_mark_is_named(tmp_path):
    path = tmp_path / "scene.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(scene([])).encode())
    with pytest.raises(InputFormatError, match=r"starts with a byte-order mark"):
        load_scene(path)


def test_too_many_digits_are_named_with_their_place(tmp_path):
    path = tmp_path / "scene.json"
    path.write_text('{"format": "kfsem.scene/1",\n  "objects": [' + "9" * 5000 + "]}")
    with pytest.raises(InputFormatError, match=r"has a number with too many digits at line 2, "
                                               r"column 15"):
        load_scene(path)


@pytest.mark.parametrize("depth", [2000, 100_000])
def test_deep_json_is_named(tmp_path, depth):
    path = tmp_path / "demos.json"
    path.write_text('{"format": "kfsem.demonstrations/1", "attributes": ' + "[" * depth
                    + "]" * depth + "}")
    with pytest.raises(InputFormatError, match=r"demos.json' nests JSON arrays or objects too "
                                               r"deeply"):
        load_demonstrations(path)


def test_deep_structures_in_a_parsed_document_are_named():
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    document = scene([toy("O1", 0, 0, color="red", shape="cube", size=0.04)])
    document["objects"][0]["attributes"]["color"] = deep
    with pytest.raises(InputFormatError, match=r"object 'O1': attribute 'color' is \[\[\[...\]\]\]"):
        scene_from_dict(document)


def test_a_path_that_is_not_a_path_is_named(tmp_path):
    with pytest.raises(InputFormatError, match=r"expected a file path .* got dict"):
        load_scene({"format": "kfsem.scene/1"})
    with pytest.raises(InputFormatError, match=r"cannot be read"):
        load_scene(tmp_path)  # a directory
    with pytest.raises(InputFormatError, match=r"cannot be read"):
        load_scene("nul\0byte.json")


def test_a_scene_needs_its_objects_list():
    with pytest.raises(InputFormatError, match=r"lacks 'objects'.*\"objects\": \[\]"):
        scene_from_dict({"format": "kfsem.scene/1"})


def test_a_file_of_the_other_kind_says_what_it_is():
    with pytest.raises(InputFormatError, match=r"This is a scene file \(load_scene\)"):
        demonstrations_from_dict(scene([]))


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: str(p.relative_to(ROOT)))
def test_bundled_files_load_and_are_never_modified(path):
    before = (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mtime_ns)
    kind = json.loads(path.read_text(encoding="utf-8"))["format"]
    (load_demonstrations if kind == inputs.DEMONSTRATIONS_FORMAT else load_scene)(path)
    assert (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mtime_ns) == before


# --------------------------------------------------------------------------- empty and big


def test_an_empty_scene_loads_with_read_only_float_arrays(tmp_path):
    empty = load_scene(write(tmp_path, scene([])))
    assert empty.n_objects == 0 and empty.object_ids == () and empty.attributes == {}
    for array, width in ((empty.positions, 3), (empty.orientations, 4), (empty.extents, 3)):
        assert array.shape == (0, width) and array.dtype == np.float64
        assert array.flags.c_contiguous and not array.flags.writeable and array.flags.owndata


def test_an_empty_scene_can_be_solved(tmp_path, stacking):
    solution = solve(stacking, load_scene(write(tmp_path, scene([]))))
    assert not solution.feasible


def test_a_keyframe_may_list_no_objects():
    demo = demonstrations_from_dict(demonstrations([keyframe((0, 0, 1), "open", [])]))
    assert demo.demonstrations[0].positions.shape == (1, 0, 3)


def test_loaded_arrays_are_read_only_c_contiguous_copies():
    demo = demonstrations_from_dict(stacking_document()).demonstrations[0]
    for array in (demo.positions, demo.orientations, demo.extents, demo.ee_positions,
                  demo.discrete["color"], demo.continuous["size"]):
        assert array.flags.c_contiguous and not array.flags.writeable


def _big_scene(n):
    rng = random.Random(0)
    objects = [toy(f"O{i}", rng.random(), rng.random(), color=rng.choice("rgb"), shape="cube",
                   size=0.04) for i in range(n)]
    rng.shuffle(objects)
    return {"format": "kfsem.scene/1", "frame": "world", "objects": objects}  # no deep copy


def test_bulk_and_object_by_object_readings_agree():
    document = _big_scene(300)
    document["objects"][5]["extent"] = {"x": 0.1, "y": 0.2, "z": 0.3}
    document["objects"][7]["attributes"].pop("size")
    document["objects"][9]["attributes"]["count"] = 3
    where = inputs._at("<memory>")
    bulk = inputs._bulk_objects(document["objects"], None)
    checked = inputs._checked_objects(document["objects"], where, None)
    assert bulk is not None
    assert bulk.ids == checked.ids and bulk.held == checked.held
    assert bulk.attributes == checked.attributes
    for name in ("positions", "orientations", "extents"):
        assert np.array_equal(getattr(bulk, name), getattr(checked, name))


def test_a_big_scene_loads_sorted_and_whole():
    """Load time is measured by benchmarks/bench_loading.py, not asserted here."""
    loaded = scene_from_dict(_big_scene(40_000))
    assert loaded.n_objects == 40_000 and loaded.object_ids[:3] == ("O0", "O1", "O2")
    assert loaded.positions.shape == (40_000, 3) and not loaded.positions.flags.writeable


def test_a_key_written_twice_is_an_error(tmp_path):
    path = tmp_path / "scene.json"
    path.write_text('{"format": "kfsem.scene/1", "objects": [{"id": "O1", "id": "O2", '
                    '"pose": {}}]}')
    with pytest.raises(InputFormatError, match=r"file '.*scene.json' has the key 'id' twice in "
                                               r"one JSON object \(keys \['id', 'pose'\]\)"):
        load_scene(path)


def test_an_empty_string_is_a_discrete_value():
    obj = toy("O1", 0, 0, color="", shape="cube", size=0.04)
    assert scene_from_dict(scene([obj])).attributes["color"] == ("",)
    with loading_object_by_object():
        assert scene_from_dict(scene([obj])).attributes["color"] == ("",)


class loading_object_by_object:
    """Force the per-object reading, as the fuzz tests do."""

    def __enter__(self):
        self.bulk = inputs._bulk_objects
        inputs._bulk_objects = lambda value, schema: None

    def __exit__(self, *exc):
        inputs._bulk_objects = self.bulk


def test_a_scene_s_bytes_read_as_its_file_is_read(tmp_path):
    """scene_from_bytes (what a batch worker is sent) reads JSON or YAML by the name it is
    given, and names that file in its errors."""
    from kfsem_csp.io.inputs import scene_from_bytes

    pytest.importorskip("ruamel.yaml")
    text = ("format: kfsem.scene/1\nobjects:\n- id: O1\n  pose: {position: {x: 0, y: 0, z: 0}, "
            "orientation: {x: 0, y: 0, z: 0, w: 1}}\n")
    (tmp_path / "s.yaml").write_text(text)
    from_file = load_scene(tmp_path / "s.yaml")
    from_bytes = scene_from_bytes(text.encode(), source="elsewhere/s.yaml")
    assert from_bytes.object_ids == from_file.object_ids == ("O1",)
    assert from_bytes.source == "elsewhere/s.yaml"
    with pytest.raises(InputFormatError, match="file 'elsewhere/s.json' is not UTF-8"):
        scene_from_bytes(b"\xff{}", source="elsewhere/s.json")


def test_a_size_standing_for_a_missing_extent_must_be_plausible():
    from kfsem_csp import scene_from_dict

    entry = {"id": "O1", "pose": {"position": {"x": 0, "y": 0, "z": 0},
                                  "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
             "attributes": {"size": 2e6}}
    with pytest.raises(InputFormatError, match="'size' is 2e\\+06 and stands for the missing "
                                               "extent, beyond 1e\\+06 m"):
        scene_from_dict({"format": "kfsem.scene/1", "objects": [entry]})
    entry["attributes"]["size"] = "large"
    assert scene_from_dict({"format": "kfsem.scene/1", "objects": [entry]}).extents[0].tolist() \
        == [0.05] * 3
