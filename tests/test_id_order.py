"""Ids that differ only in leading zeros (O1, O01, A1, A01) never make order matter."""

import copy
import json
import random

import pytest

from kfsem_csp import demonstrations_from_dict, enumerate_groupings, explain, learn, scene_from_dict

LOOKALIKES = ["O1", "O01", "A1", "A01", "O001", "A001", "O10", "O010"]


def _renamed(objects: list[dict], names: dict[str, str]) -> None:
    for obj in objects:
        obj["id"] = names[obj["id"]]


def _shuffled(objects: list[dict], seed: int) -> list[dict]:
    return random.Random(seed).sample(objects, len(objects))


def _read(root, task: str, *parts: str) -> dict:
    return json.loads((root / "instances" / task).joinpath(*parts).read_text(encoding="utf-8"))


def _lookalike_names(ids) -> dict[str, str]:
    return dict(zip(sorted(ids), LOOKALIKES))


@pytest.mark.parametrize("seed", range(4))
def test_shuffled_demonstrations_with_lookalike_ids_learn_the_same_model(root, seed):
    document = _read(root, "stacking", "demonstrations.json")
    for demo in document["demonstrations"]:
        names = _lookalike_names(o["id"] for o in demo["keyframes"][0]["objects"])
        for frame in demo["keyframes"]:
            _renamed(frame["objects"], names)
    expected = learn(demonstrations_from_dict(document))
    shuffled = copy.deepcopy(document)
    for k, demo in enumerate(shuffled["demonstrations"]):
        for j, frame in enumerate(demo["keyframes"]):
            frame["objects"] = _shuffled(frame["objects"], 100 * seed + 10 * k + j)
    assert learn(demonstrations_from_dict(shuffled)) == expected


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("name", ["two_pairs", "case1", "case2"])
def test_shuffled_scenes_with_lookalike_ids_give_the_same_answer(root, bundled_models, seed, name):
    model = bundled_models["stacking"]  # what the stacking demonstrations learn
    document = _read(root, "stacking", "scenes", f"{name}.json")
    _renamed(document["objects"], _lookalike_names(o["id"] for o in document["objects"]))
    scene = scene_from_dict(document)
    expected = [g.to_dict() for g in enumerate_groupings(model, scene)]
    document["objects"] = _shuffled(document["objects"], seed)
    shuffled = scene_from_dict(document)
    assert [g.to_dict() for g in enumerate_groupings(model, shuffled)] == expected
    assert explain(model, shuffled).to_dict() == explain(model, scene).to_dict()
