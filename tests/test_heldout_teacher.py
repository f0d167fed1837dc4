"""The second scripted teacher (benchmarks/heldout_teacher.py): its documents, its intent.

The teacher is a benchmark script, not part of the library; these tests check what its
figures rest on: the documents it writes are valid input, the same seed writes the same
documents, its noise levels are independent draws, the constant teacher repeats its
objects, the brute force finds exactly the intended groupings of hand-made scenes, and the
scorer reads a model's groupings as role tuples.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import kfsem_csp as kf

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "heldout_teacher.py"
_SPEC = importlib.util.spec_from_file_location("heldout_teacher", _PATH)
assert _SPEC is not None and _SPEC.loader is not None
teacher = importlib.util.module_from_spec(_SPEC)
sys.modules["heldout_teacher"] = teacher  # dataclasses look their module up while it loads
_SPEC.loader.exec_module(teacher)

SEED = 3


@pytest.mark.parametrize("name", teacher.TEACHERS)
@pytest.mark.parametrize("task", teacher.TASKS)
def test_documents_are_valid_input(task: str, name: str) -> None:
    document = teacher.demonstrations_document(task, name, SEED, 3, 5.0)
    kf.demonstrations_from_dict(document)
    assert len(document["demonstrations"]) == 3
    for demo in document["demonstrations"]:
        for keyframe in demo["keyframes"]:
            assert keyframe["gripper"] in ("open", "closed")
            for record in keyframe["objects"]:
                assert set(record["attributes"]) == set(teacher.ATTRIBUTES)
                assert "extent" in record
                assert ("held" in record) == teacher.WRITES_HELD[task]
    for scene in teacher.test_scenes(task, name, SEED, 4):
        kf.scene_from_dict(scene)
        assert 5 <= len(scene["objects"]) <= 15


def test_same_seed_same_documents() -> None:
    for task in teacher.TASKS:
        first = json.dumps(teacher.demonstrations_document(task, "random", SEED, 2, 1.0))
        again = json.dumps(teacher.demonstrations_document(task, "random", SEED, 2, 1.0))
        other = json.dumps(teacher.demonstrations_document(task, "random", SEED + 1, 2, 1.0))
        assert first == again
        assert first != other
        assert teacher.test_scenes(task, "random", SEED, 3) == teacher.test_scenes(task, "random", SEED, 3)


def _positions(document: dict[str, Any]) -> np.ndarray:
    return np.array([[o["pose"]["position"][a] for a in "xyz"]
                     for demo in document["demonstrations"] for frame in demo["keyframes"]
                     for o in frame["objects"]])


def test_noise_levels_are_independent_draws() -> None:
    clean = _positions(teacher.demonstrations_document("sorting", "random", SEED, 3, 0.0))
    small = _positions(teacher.demonstrations_document("sorting", "random", SEED, 3, 1.0)) - clean
    large = _positions(teacher.demonstrations_document("sorting", "random", SEED, 3, 5.0)) - clean
    assert 0.0007 < small.std() < 0.0013
    assert 0.0035 < large.std() < 0.0065
    # One pattern scaled would make the 5 mm offsets five times the 1 mm ones.
    assert abs(np.corrcoef(small.ravel(), large.ravel())[0, 1]) < 0.2


def _attribute_sets(document: dict[str, Any]) -> list[list[tuple[Any, ...]]]:
    return [sorted(tuple(o["attributes"].values()) for o in demo["keyframes"][0]["objects"])
            for demo in document["demonstrations"]]


def test_constant_teacher_shows_the_same_objects() -> None:
    for task in teacher.TASKS:
        constant = _attribute_sets(teacher.demonstrations_document(task, "constant", SEED, 3, 0.0))
        varied = _attribute_sets(teacher.demonstrations_document(task, "random", SEED, 3, 0.0))
        assert constant[0] == constant[1] == constant[2]
        assert not varied[0] == varied[1] == varied[2]


def _object(id_: str, category: str, instance: str, color: str, shape: str, size: float,
            x: float, y: float, bottom: float = 0.0, extent: tuple[float, float, float] | None = None
            ) -> dict[str, Any]:
    ex, ey, ez = extent or (size, size, size)
    return {"id": id_, "pose": {"position": {"x": x, "y": y, "z": bottom + ez / 2},
                                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "extent": {"x": ex, "y": ey, "z": ez},
            "attributes": {"category": category, "instance": instance, "color": color, "shape": shape,
                           "size": size}}


def _toy(id_: str, color: str, shape: str, size: float, x: float, y: float) -> dict[str, Any]:
    return _object(id_, "toy", "wooden", color, shape, size, x, y)


def _fruit(id_: str, instance: str, color: str, x: float, y: float, bottom: float) -> dict[str, Any]:
    return _object(id_, "fruit", instance, color, "round", 0.05, x, y, bottom)


def _scene(*objects: dict[str, Any]) -> dict[str, Any]:
    return {"format": "kfsem.scene/1", "frame": "world", "objects": list(objects)}


BOX = (0.30, 0.13, 0.08)
PLATE = (0.22, 0.22, 0.02)
AREA = (0.30, 0.12, 0.004)

HAND_MADE: dict[str, tuple[dict[str, Any], set[tuple[str, ...]]]] = {
    "stacking": (_scene(
        _toy("a", "red", "cube", 0.04, 0.3, 0.0), _toy("b", "red", "cylinder", 0.05, 0.4, 0.0),
        _toy("c", "blue", "cylinder", 0.05, 0.5, 0.0), _toy("d", "red", "prism", 0.05, 0.6, 0.0),
        _toy("e", "red", "cube", 0.06, 0.7, 0.0), _toy("f", "blue", "cube", 0.06, 0.8, 0.0)),
        {("a", "b"), ("e", "b"), ("f", "c")}),
    "sorting": (_scene(
        _object("red", "area", "table_area", "red", "rectangle", 0.3, 0.3, 0.3, extent=AREA),
        _object("blue", "area", "table_area", "blue", "rectangle", 0.3, 0.5, 0.3, extent=AREA),
        _toy("c7", "green", "cube", 0.07, 0.3, 0.0), _toy("c6", "white", "cube", 0.06, 0.4, 0.0),
        _toy("c5", "green", "cube", 0.05, 0.5, 0.0), _toy("c4", "red", "cube", 0.04, 0.6, 0.0),
        _toy("y5", "green", "cylinder", 0.05, 0.7, 0.0), _toy("c3", "red", "cube", 0.03, 0.8, 0.0)),
        {("c7", "red", "c6", "red", "c5", "red"), ("c6", "red", "c5", "red", "c4", "red"),
         ("c5", "red", "c4", "red", "c3", "red")}),
    "serving": (_scene(
        _object("plate", "tableware", "plate", "green", "round", 0.22, 0.4, 0.0, extent=PLATE),
        _fruit("served", "apple", "red", 0.37, 0.0, bottom=0.02),
        _object("box", "container", "box", "light-brown", "box", 0.3, 0.6, 0.3, extent=BOX),
        _fruit("apple1", "apple", "red", 0.52, 0.3, bottom=0.005),
        _fruit("apple2", "apple", "red", 0.58, 0.3, bottom=0.005),
        _fruit("lemon", "lemon", "yellow", 0.64, 0.3, bottom=0.005),
        _object("dark", "container", "box", "dark-brown", "box", 0.3, 0.6, -0.3, extent=BOX),
        _fruit("dark-apple", "apple", "red", 0.55, -0.3, bottom=0.005),
        _fruit("dark-pear", "pear", "green", 0.61, -0.3, bottom=0.005),
        _fruit("loose-apple", "apple", "red", 0.9, 0.0, bottom=0.0),
        _object("empty", "tableware", "plate", "green", "round", 0.22, 0.9, 0.4, extent=PLATE),
        _object("other", "container", "box", "light-brown", "box", 0.3, 1.2, 0.3, extent=BOX),
        _fruit("lone-apple", "apple", "red", 1.15, 0.3, bottom=0.005),
        _fruit("green-apple", "apple", "green", 1.21, 0.3, bottom=0.005),
        _object("far", "container", "box", "light-brown", "box", 0.3, 1.2, -0.3, extent=BOX),
        _fruit("far-green", "apple", "green", 1.15, -0.3, bottom=0.005),
        _fruit("far-plum", "plum", "purple", 1.21, -0.3, bottom=0.005)),
        # The lone red apple's box holds no other red apple, the far box none at all.
        {("apple1", "plate"), ("apple2", "plate"), ("lemon", "plate"), ("green-apple", "plate")}),
    "increasing_tower": (_scene(
        _toy("c3", "red", "cube", 0.03, 0.3, 0.0), _toy("c5a", "blue", "cube", 0.05, 0.4, 0.0),
        _toy("c5b", "red", "cube", 0.05, 0.5, 0.0), _toy("c7", "white", "cube", 0.07, 0.6, 0.0),
        _toy("y4", "red", "cylinder", 0.04, 0.7, 0.0)),
        {("c5a", "c7", "c3", "c5a"), ("c5b", "c7", "c3", "c5b")}),
}


@pytest.mark.parametrize("task", teacher.TASKS)
def test_brute_force_finds_the_intended_groupings(task: str) -> None:
    scene, expected = HAND_MADE[task]
    kf.scene_from_dict(scene)
    assert teacher.intended(task, scene) == expected
    assert all(len(grouping) == len(teacher.ROLES[task]) for grouping in expected)


@pytest.mark.parametrize("name", teacher.TEACHERS)
@pytest.mark.parametrize("task", teacher.TASKS)
def test_scenes_are_positive_and_negative(task: str, name: str) -> None:
    found = [teacher.intended(task, scene) for scene in teacher.test_scenes(task, name, SEED, 6)]
    assert all(found[0::2]), "every even scene plants an intended grouping"
    assert not any(found[1::2]), "odd scenes hold near misses only"


def test_scorer_reads_groupings_as_role_tuples() -> None:
    model = kf.learn(kf.demonstrations_from_dict(
        teacher.demonstrations_document("stacking", "random", SEED, 5, 0.0)))
    scene = teacher.test_scenes("stacking", "random", SEED, 1)[0]
    found, complete = teacher.model_groupings(model, kf.scene_from_dict(scene))
    ids = {o["id"] for o in scene["objects"]}
    assert complete and found
    assert all(len(grouping) == 2 and set(grouping) <= ids for grouping in found)


def test_scorer_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert teacher.main(["--quick", "--tasks", "stacking", "--teachers", "random", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["machine"]["cpus"] >= 1
    (row,) = report["rows"]
    setting = (row["task"], row["teacher"], row["noise_mm"], row["demonstrations"])
    assert setting == ("stacking", "random", 5.0, 3)
    assert row["scenes"] + 6 * row["learn_errors"] == 12
