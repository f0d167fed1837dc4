"""The frozen Group and Pose records a task model hands out (model/groups.py)."""

import dataclasses

import pytest

from kfsem_csp import Group, Pose


@pytest.fixture(scope="module")
def serving(bundled_models):
    return bundled_models["serving"]


def test_each_kind_of_group_has_its_fields(serving):
    initial, grasp, under = serving.group("c1"), serving.group("c2"), serving.group("c4")
    assert (initial.role, initial.order, initial.pose, initial.domains) == ("initial", 1, None, ())
    assert (grasp.role, grasp.action, grasp.gripper, grasp.frame) == (
        "keyframe", "grasp", "closed", "object")
    assert (under.role, under.anchor, under.relation, under.pose) == (
        "situational", "c2", "on", None)
    assert [serving.group(g).order for g in serving.groups] == list(range(1, 7))


def test_the_pose_is_the_model_files_averaged_relative_pose(serving):
    pose = serving.group("c2").pose
    node = serving.to_dict()["nodes"][1]["pose"]
    assert isinstance(pose, Pose) and pose == Pose.from_json(node)
    assert pose.position == tuple(node["position"]) and len(pose.orientation) == 4
    assert pose.angular_std_deg == node["angular_std_deg"]


def test_the_domains_are_the_groups_unary_constraints(serving):
    group = serving.group("c2")
    assert group.domains == tuple(c for c in serving.constraints()
                                  if c.kind == "unary" and c.groups == ("c2",))
    size = group.domain("size")
    assert size.attribute == "size" and size.low == size.to_json()["low"]
    with pytest.raises(KeyError, match="group c2 has no unary constraint on 'shape'"):
        group.domain("shape")


@pytest.mark.parametrize("kind, frame, selects", [("initial", None, False),
                                                  ("keyframe", "object", True),
                                                  ("keyframe", "base", False),
                                                  ("situational", None, True)])
def test_which_groups_select_an_object(kind, frame, selects):
    assert Group(name="g", role=kind, order=2, frame=frame).selects_object is selects


def test_object_groups_are_the_groups_that_select_one(bundled_models):
    for model in bundled_models.values():
        assert model.object_groups == [g for g in model.groups if model.group(g).selects_object]


def test_a_group_and_its_pose_are_read_only(serving):
    group = serving.group("c2")
    with pytest.raises(dataclasses.FrozenInstanceError):
        group.role = "situational"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        group.pose.position = (0.0, 0.0, 0.0)  # type: ignore[misc,union-attr]
    with pytest.raises(TypeError):
        group.evidence["objects"] = ()  # type: ignore[index]
    with pytest.raises(TypeError):
        group.effect["grasp"] = "released"  # type: ignore[index]
    assert serving.group("c2").effect["grasp"] == "grasping"


def test_a_model_hands_out_one_record_per_group(serving):
    assert serving.group("c3") is serving.group("c3")
    with pytest.raises(KeyError):
        serving.group("c9")


def test_a_group_s_role_is_still_read_as_kind_with_a_warning(serving):
    """"kind" names constraint families only; a group's is its role (the file keeps "kind")."""
    group = serving.group("c2")
    with pytest.warns(DeprecationWarning, match="Group.role"):
        assert group.kind == group.role == "keyframe"
    assert serving.graph.nodes["c2"]["kind"] == "keyframe"
