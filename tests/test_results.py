"""The answers' records and their words: reasons, options, solutions (results.py)."""

import json

import numpy as np
import pytest

from kfsem_csp.model.constraints import ValueDomain
from kfsem_csp.results import (
    SHOWN_OBJECTS,
    Candidate,
    Explanation,
    GroupOptions,
    ObjectLabel,
    Partners,
    Reason,
    Solution,
    SolveStatus,
    Target,
)


def labels(n):
    return tuple(ObjectLabel(f"O{i}", ("red",)) for i in range(1, n + 1))


def test_an_object_label_shows_its_values_in_brackets():
    assert ObjectLabel("O1").text() == "O1"
    assert ObjectLabel("O1", ("red", "0.04")).text() == "O1 (red, 0.04)"


@pytest.mark.parametrize("count, condition, phrase", [
    (0, "", "no object can be c2"),
    (0, "shape 'cube'", "no object can be c2 (with shape 'cube')"),
    (1, "", "the only object that can be c2 is O1 (red)"),
    (1, "shape 'cube'", "the only object that can be c2 (with shape 'cube') is O1 (red)"),
    (3, "", "c2 can be O1 (red), O2 (red), O3 (red)"),
])
def test_group_options_phrase_zero_one_and_many_objects(count, condition, phrase):
    assert GroupOptions("c2", condition, labels(count), count).phrase() == phrase


def test_group_options_list_the_shown_objects_and_count_the_rest():
    shown = labels(SHOWN_OBJECTS)
    phrase = GroupOptions("c2", "", shown, SHOWN_OBJECTS + 4).phrase()
    assert phrase.endswith(f"O{SHOWN_OBJECTS} (red), 4 more")
    assert phrase.count("(red)") == SHOWN_OBJECTS
    assert "more" not in GroupOptions("c2", "", shown, SHOWN_OBJECTS).phrase()


def test_partners_fill_their_kinds_form_or_say_nothing():
    form = "{} is on or in {}"
    assert Partners("O1", labels(2), 2, form).clause() == "O1 is on or in O1 (red), O2 (red)"
    assert Partners("O1", (), 0, form).clause() == "O1 is on or in nothing"
    assert Partners("O1", labels(1), 3, "next to {}: {}").clause() == "next to O1: O1 (red), 2 more"


def test_a_reason_no_object_meets_says_what_the_scene_has():
    reason = Reason("c2 must have shape 'cube'", "unary:c2:shape", scene_values=("ball", "cone"))
    assert reason.sentence() == ("c2 must have shape 'cube', and no object in the scene does "
                                 "(the scene has ball, cone).")
    bare = Reason("c2 must have shape 'cube'", "unary:c2:shape", scene_values=())
    assert bare.sentence() == "c2 must have shape 'cube', and no object in the scene does."


def test_a_reason_with_options_and_partners():
    options = (GroupOptions("c2", "shape 'cube'", labels(1), 1),
               GroupOptions("c3", "", (), 0))
    partners = (Partners("O1", (), 0, "{} is on or in {}"),
                Partners("O2", labels(1), 1, "{} is on or in {}"))
    reason = Reason("c2 must be on or in c3", "relation:c2-on-c3", options=options,
                    partners=partners)
    assert reason.sentence() == (
        "c2 must be on or in c3; the only object that can be c2 (with shape 'cube') is O1 (red), "
        "and no object can be c3 (O1 is on or in nothing; O2 is on or in O1 (red)).")


def test_a_plain_reason_is_its_demand():
    assert Reason("c2 and c3 must be different objects").sentence() == (
        "c2 and c3 must be different objects.")


def target():
    return Target("c2", "closed", (0.4, -0.2, 0.03), (1.0, 0.0, 0.0, 0.0), "O1")


def test_a_solution_is_json_in_the_format_layout():
    data = json.loads(json.dumps(Solution(SolveStatus.FEASIBLE, {"c2": "O1"}, (target(),)).to_dict()))
    assert data == {"feasible": True, "status": "feasible", "assignment": {"c2": "O1"},
                    "explanation": None, "cost": None,
                    "targets": [{"group": "c2", "gripper": "closed", "reference": "O1",
                                 "frame": "world", "tool_frame": None,
                                 "pose": {"position": {"x": 0.4, "y": -0.2, "z": 0.03},
                                          "orientation": {"x": 1.0, "y": 0.0, "z": 0.0,
                                                          "w": 0.0}}}]}


@pytest.mark.parametrize("status, feasible", [(SolveStatus.FEASIBLE, True),
                                              (SolveStatus.INFEASIBLE, False),
                                              (SolveStatus.UNKNOWN, False)])
def test_only_a_feasible_solution_is_feasible(status, feasible):
    assert Solution(status).feasible is feasible
    assert Solution(status).to_dict()["status"] == status.value


def explanation():
    shape = ValueDomain(groups=("c2",), attribute="shape", value="cube", values=("cube",))
    reason = Reason(shape.sentence(), shape.id, scene_values=("ball",))
    closest = {"c2": (Candidate("O1", (shape.id,), shape.sentence()),)}
    return Explanation(SolveStatus.INFEASIBLE, why=(reason, Reason("plain")), core=(shape,),
                       closest=closest)


def test_an_explanations_reasons_are_its_structured_reasons_sentences():
    found = explanation()
    assert found.reasons == tuple(r.sentence() for r in found.why)
    assert found.reasons[1] == "plain." and not found.empty
    assert Explanation(SolveStatus.FEASIBLE).empty


def test_an_explanation_round_trips_through_json():
    data = explanation().to_dict()
    assert json.loads(json.dumps(data)) == data
    assert data["status"] == "infeasible" and data["minimal"] is True
    assert data["reasons"] == list(explanation().reasons)
    assert data["why"][0] == {"constraint": "unary:c2:shape", "demand": "c2 must have shape 'cube'",
                              "sentence": data["reasons"][0], "scene_values": ["ball"],
                              "options": [], "partners": []}
    assert data["why"][1]["scene_values"] is None
    assert data["core"] == [{"id": "unary:c2:shape", "kind": "unary", "groups": ["c2"],
                             "sentence": "c2 must have shape 'cube'"}]
    assert data["closest"] == {"c2": [{"object": "O1", "rejected_by": ["unary:c2:shape"],
                                       "reason": "c2 must have shape 'cube'"}]}


def test_options_and_partners_are_json_too():
    options = GroupOptions("c2", "shape 'cube'", labels(2), 5)
    assert options.to_dict() == {"group": "c2", "condition": "shape 'cube'", "count": 5,
                                 "objects": ["O1 (red)", "O2 (red)"]}
    assert Partners("O1", labels(1), 1, "{}: {}").to_dict() == {
        "object": "O1", "count": 1, "partners": ["O1 (red)"]}


def test_a_target_is_also_a_4x4_transform(bundled_models, bundled_scene):
    import kfsem_csp as kf

    solution = kf.solve(bundled_models["stacking"], bundled_scene("stacking", "two_pairs"))
    for target in solution.targets:
        m = target.matrix
        assert m.shape == (4, 4) and np.allclose(m[3], [0, 0, 0, 1])
        assert np.allclose(m[:3, 3], target.position)
        assert np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-9)  # a rotation
        x, y, z, w = target.orientation  # the rotation matrix of the quaternion, by hand
        assert np.allclose(m[0, :3], [1 - 2 * (y * y + z * z), 2 * (x * y - z * w),
                                      2 * (x * z + y * w)], atol=1e-9)


def test_enumerated_solutions_are_ordinary_frozen_solutions(bundled_models, bundled_scene):
    import dataclasses
    import pickle

    import kfsem_csp as kf

    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    listed = list(kf.enumerate_groupings(model, scene))
    assert len(listed) == 2
    for solution in listed:
        fields = {f.name: getattr(solution, f.name) for f in dataclasses.fields(Solution)}
        assert solution == Solution(**fields)
        assert repr(solution) == repr(Solution(**fields))
        assert fields["status"] is SolveStatus.FEASIBLE and fields["explanation"] is None
        with pytest.raises(dataclasses.FrozenInstanceError):
            solution.cost = 1.0  # type: ignore[misc]
        assert pickle.loads(pickle.dumps(solution)) == solution  # batches send them across
    # solve's grouping is among them, target for target
    solved = kf.solve(model, scene)
    same = [s for s in listed if s.assignment == solved.assignment]
    assert [[t.to_dict() for t in s.targets] for s in same] == [
        [t.to_dict() for t in solved.targets]]
