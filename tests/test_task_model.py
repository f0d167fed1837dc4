"""The task model is read-only to its users: what they get never changes the model."""

import dataclasses

import pytest

from kfsem_csp import TaskModel


@pytest.fixture
def model(bundled_models):
    return bundled_models["serving"]


def test_a_group_is_a_read_only_record(model):
    group = model.group("c2")
    with pytest.raises(dataclasses.FrozenInstanceError):
        group.role = "situational"  # type: ignore[misc]
    with pytest.raises(TypeError):
        group.evidence["objects"] = ()  # type: ignore[index]
    assert model.group("c2").role == "keyframe" and model.group("c2").domain("size").attribute == "size"
    assert [d.attribute for d in group.domains] == [d.attribute for d in model.group("c2").domains]


def test_changing_the_graph_a_caller_got_never_changes_the_model(model):
    before = model.to_dict()
    graph = model.graph
    graph.nodes["c2"]["unary"].clear()
    graph.remove_edges_from(list(graph.edges(keys=True)))
    assert model.to_dict() == before
    assert any(c.kind == "relation" for c in model.constraints())


def test_a_model_keeps_its_own_copy_of_the_graph_it_was_built_from(model):
    graph = model.graph
    built = TaskModel(graph)
    graph.nodes["c2"]["gripper"] = "open"
    assert built.group("c2").gripper == "closed" and built == model


def test_constraints_are_read_only(model):
    constraint = model.constraint("equal:c5-c6:color")
    with pytest.raises(dataclasses.FrozenInstanceError):
        constraint.attribute = "shape"  # type: ignore[misc]
    with pytest.raises(TypeError):
        constraint.evidence["values"] = []  # type: ignore[index]
    assert model.constraint("equal:c5-c6:color").attribute == "color"
    assert model.constraint("equal:c5-c6:color").to_json()["evidence"] == dict(
        constraint.to_json()["evidence"])
