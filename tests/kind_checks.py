"""Checks every constraint-kind test module makes: a refused field, masks judged by ``holds``."""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np
import pytest

from kfsem_csp import ModelFileError, Scene, TaskModel, model_from_dict
from kfsem_csp.reproduce.scene_typing import scene_columns


def refusal(model: TaskModel, edit: Callable[[dict], None]) -> str:
    """The message of the ModelFileError that ``model``'s document, edited, is refused with."""
    document = copy.deepcopy(model.to_dict())
    edit(document)
    with pytest.raises(ModelFileError) as error:
        model_from_dict(document)
    return str(error.value)


def edge(document: dict, key: str) -> dict:
    return next(e for e in document["edges"] if e["key"] == key)


def node(document: dict, name: str) -> dict:
    return next(n for n in document["nodes"] if n["id"] == name)


def assert_mask_agrees_with_holds(model: TaskModel, constraint, scene: Scene) -> np.ndarray:
    """The kind's mask on every object (or pair) equals its ``holds``; returns the mask."""
    columns, config = scene_columns(model, scene, strict=False), model.config
    every = np.arange(scene.n_objects)
    if len(constraint.groups) == 1:
        mask = constraint.object_mask(columns)
        expected = [constraint.holds(scene, (i,), config) for i in every]
    else:
        mask = constraint.pair_mask(columns, every, every, config)
        expected = [[constraint.holds(scene, (i, j), config) for j in every] for i in every]
    assert mask.tolist() == expected
    return mask


def stored_entry(document: dict, constraint) -> dict:
    """A constraint's entry in a model document: its edge, or its group's ``unary`` entry."""
    if len(constraint.groups) == 1:
        return node(document, constraint.group)["unary"][constraint.attribute]
    return edge(document, constraint.id)


def assert_kind_battery(model: TaskModel, constraint, scene: Scene) -> None:
    """What every registered kind must do: masks judged by ``holds`` (and its pair set the
    same pairs as its mask), its stored form read back as itself, and each stored field
    refused by name when it is missing."""
    mask = assert_mask_agrees_with_holds(model, constraint, scene)
    kind = type(constraint)
    if len(constraint.groups) == 2 and constraint.has_pair_set:
        columns, every = scene_columns(model, scene, strict=False), np.arange(scene.n_objects)
        pairs = constraint.pair_set(columns, every, every, model.config)
        assert pairs.dense(every, every).tolist() == mask.tolist()
    extra = {"attribute": constraint.attribute} if len(constraint.groups) == 1 else {}
    entry = constraint.to_json()
    again = kind.from_json(constraint.groups, {**extra, **entry})
    assert again == constraint and again.to_json() == entry
    assert entry.items() <= stored_entry(model.to_dict(), constraint).items()
    for field in (*(f.name for f in kind.json_fields), *(() if extra else ("evidence",))):
        text = refusal(model, lambda d, field=field: stored_entry(d, constraint).pop(field))
        assert f"'{field}' is missing" in text, text
