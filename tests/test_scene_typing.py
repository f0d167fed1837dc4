"""Compilation pass 1: a scene's values typed by the model's schema (reproduce/scene_typing.py)."""

import dataclasses

import numpy as np
import pytest
from builders import cube, cylinder, scene, scene_of, toy

from kfsem_csp import KfsemError, SceneError, scene_from_dict
from kfsem_csp.reproduce.scene_typing import SceneColumns, scene_columns


def four_objects():
    return scene_of(toy("O1", 0.0, 0.0, color="yellow", shape="cube", size=0.04),
                    toy("O2", 0.3, 0.0, color="green", shape="cube", size=0.04),
                    toy("O3", 0.0, 0.3, color="yellow", shape="cylinder", size=0.03),
                    toy("O4", 0.3, 0.3, color="blue", shape="cylinder", size=0.03))


def test_discrete_values_get_codes_in_order_of_first_appearance(stacking):
    columns = scene_columns(stacking, four_objects())
    assert columns.codes["color"].tolist() == [0, 1, 0, 2]
    assert columns.codes["shape"].tolist() == [0, 0, 1, 1]
    assert columns.code_of("color", "yellow") == 0 and columns.code_of("color", "blue") == 2
    assert np.allclose(columns.numbers["size"], [0.04, 0.04, 0.03, 0.03])
    assert set(columns.codes) | set(columns.numbers) == set(stacking.attributes)


def test_a_value_no_object_has_codes_to_one_no_object_has(stacking):
    columns = scene_columns(stacking, four_objects())
    assert columns.code_of("color", "red") == -2
    assert not (columns.codes["color"] == columns.code_of("color", "red")).any()


def test_codes_keep_python_types_apart(stacking):
    pair = scene_of(cube("O1", "red"), cylinder("O2", "red"), cube("O3", "red"))
    pair = dataclasses.replace(pair, attributes={**pair.attributes, "color": ("1", 1, True)})
    columns = scene_columns(stacking, pair)
    assert len(set(columns.codes["color"].tolist())) == 3  # "1", 1 and True are three values
    assert columns.code_of("color", 1) == columns.codes["color"][1]
    assert columns.code_of("color", 1.0) == -2  # a float is not the int 1


def test_a_missing_discrete_value_is_minus_one_and_a_missing_number_nan(stacking):
    colourless, sizeless = cube("O1", "red"), cylinder("O2", "red")
    del colourless["attributes"]["color"]
    del sizeless["attributes"]["size"]
    sizeless["extent"] = {"x": 0.03, "y": 0.03, "z": 0.03}
    columns = scene_columns(stacking, scene_of(colourless, sizeless))
    assert columns.codes["color"].tolist() == [-1, 0]
    assert columns.numbers["size"][0] == 0.04 and np.isnan(columns.numbers["size"][1])


def test_an_attribute_no_object_has_is_all_missing(stacking):
    pair = scene_of(cube("O1", "red"), cylinder("O2", "red"))
    pair = dataclasses.replace(pair, attributes={k: v for k, v in pair.attributes.items()
                                                 if k not in ("color", "size")})
    columns = scene_columns(stacking, pair)
    assert columns.codes["color"].tolist() == [-1, -1]
    assert np.isnan(columns.numbers["size"]).all()


@pytest.mark.parametrize("value", ["big", True])
def test_a_non_number_for_a_continuous_attribute_is_refused_when_strict(stacking, value):
    pair = scene_of(cube("O1", "red"), cylinder("O2", "red"))
    pair = dataclasses.replace(pair, attributes={**pair.attributes, "size": (0.04, value)},
                               source="s.json")
    with pytest.raises(SceneError, match=rf"scene 's.json', object 'O2': attribute 'size' is "
                                         rf"{value!r}.*continuous"):
        scene_columns(stacking, pair)
    lenient = scene_columns(stacking, pair, strict=False)
    assert lenient.numbers["size"][0] == 0.04 and np.isnan(lenient.numbers["size"][1])


def test_a_string_size_from_a_file_is_named_with_the_file(stacking):
    bad = scene([toy("O1", 0, 0, color="red", shape="cube", size=0.04)])
    bad["objects"][0]["attributes"]["size"] = "big"
    with pytest.raises(SceneError, match=r"object 'O1': attribute 'size' is 'big'"):
        scene_columns(stacking, scene_from_dict(bad, source="s.json"))


def test_a_scene_in_another_frame_is_refused(stacking):
    other = scene([toy("O1", 0, 0, color="red", shape="cube", size=0.04)])
    other["frame"] = "camera"
    with pytest.raises(SceneError, match="frame 'camera' but the model was learned in frame "
                                         "'world'"):
        scene_columns(stacking, scene_from_dict(other))


def test_arguments_of_the_wrong_type_say_what_to_call(stacking):
    with pytest.raises(KfsemError, match=r"load_scene\(path\)"):
        scene_columns(stacking, "scene.json")
    with pytest.raises(KfsemError, match=r"load_model\(path\)"):
        scene_columns("model.json", four_objects())


def test_masks_built_in_blocks_equal_one_block(monkeypatch):
    from kfsem_csp.reproduce import scene_typing

    rows, cols = np.arange(7), np.array([1, 3, 4])

    def block(part):
        return (part[:, None] + cols[None, :]) % 3 == 0

    whole = SceneColumns.in_blocks(rows, cols, block)
    monkeypatch.setattr(scene_typing, "BLOCK_CELLS", 4)  # blocks of one row
    assert np.array_equal(SceneColumns.in_blocks(rows, cols, block), whole)
    assert np.array_equal(whole, (rows[:, None] + cols[None, :]) % 3 == 0)
