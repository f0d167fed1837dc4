"""Reproducing the paper's scenes gives the outcomes the paper states."""

import pytest
from scipy.spatial.transform import Rotation

from kfsem_csp import SolveStatus, enumerate_groupings, explain, solve, violations
from kfsem_csp.geometry import on_matrix


@pytest.fixture
def case(bundled_models, bundled_scene):
    """``case(task, scene)``: a bundled model and one of its instance's scenes."""
    return lambda task, scene: (bundled_models[task], bundled_scene(task, scene))


def describe(scene, object_id, *attributes):
    i = scene.index_of(object_id)
    return tuple(scene.attributes[a][i] for a in attributes)


def groupings(case, task, scene_name, *attributes):
    model, scene = case(task, scene_name)
    found = []
    for solution in enumerate_groupings(model, scene):
        assert violations(model, scene, solution.assignment) == []
        found.append({g: describe(scene, o, *attributes) for g, o in solution.assignment.items()})
    return found


def test_stacking_case_1_is_infeasible_because_the_colours_differ(case):
    model, scene = case("stacking", "case1")
    solution = solve(model, scene)
    assert solution.status is SolveStatus.INFEASIBLE and not solution.feasible
    assert [c.id for c in solution.explanation.core] == [
        "unary:c2:shape", "unary:c3:shape", "equal:c2-c3:color"]
    (reason,) = solution.explanation.reasons
    assert "c2 and c3 must have the same color" in reason
    assert "(blue)" in reason and "(green)" in reason


@pytest.mark.parametrize("scene, expected", [
    ("case2", [{"c2": ("yellow", "cube"), "c3": ("yellow", "cylinder")}]),
    ("case3", [{"c2": ("red", "cube"), "c3": ("red", "cylinder")}]),
    ("two_pairs", [{"c2": ("red", "cube"), "c3": ("red", "cylinder")},
                   {"c2": ("yellow", "cube"), "c3": ("yellow", "cylinder")}]),
])
def test_stacking_figure_6_and_the_discussions_two_pairs(case, scene, expected):
    assert groupings(case, "stacking", scene, "color", "shape") == expected


@pytest.mark.parametrize("scene, shapes, sizes", [
    ("scene1", "octagon", (0.05, 0.04, 0.03)),
    ("scene2", "rectangle prism", (0.06, 0.05, 0.04)),
    ("scene3", "octagon", (0.06, 0.05, 0.04)),
])
def test_sorting_figure_9(case, scene, shapes, sizes):
    (found,) = groupings(case, "sorting", scene, "shape", "size")
    assert [found[g] for g in ("c2", "c4", "c6")] == [(shapes, s) for s in sizes]
    assert found["c3"] == found["c5"] == found["c7"] == ("rectangle", 0.3)


def test_sorting_uses_one_red_area_for_all_three_placements(case):
    model, scene = case("sorting", "scene1")
    solution = solve(model, scene)
    assert solution.assignment["c3"] == solution.assignment["c5"] == solution.assignment["c7"]
    placements = [t for t in solution.targets if t.group in ("c3", "c5", "c7")]
    assert len({t.position for t in placements}) == 3  # three different spots on it


@pytest.mark.parametrize("scene, picked, box_fruits", [
    ("scene1", "orange", {"orange", "lemon"}),
    ("scene2", "apple", {"apple", "orange"}),
    ("scene3", "banana", {"banana", "orange"}),
])
def test_serving_figure_12(case, scene, picked, box_fruits):
    model, loaded = case("serving", scene)
    (found,) = groupings(case, "serving", scene, "instance")
    assert found["c2"] == (picked,)
    assert found["c3"] == ("plate",) and found["c4"] == ("box",)
    assert found["c5"] == found["c6"]  # the same fruit as the one on the plate
    assert {found["c2"][0], found["c5"][0]} == box_fruits


def test_serving_scene_2_picks_the_box_with_the_orange(case):
    model, scene = case("serving", "scene2")
    solution = solve(model, scene)
    box, orange = (scene.index_of(solution.assignment[g]) for g in ("c4", "c5"))
    assert describe(scene, solution.assignment["c5"], "instance") == ("orange",)
    assert describe(scene, solution.assignment["c2"], "color", "instance") == ("green", "apple")
    inside = on_matrix(scene.positions, scene.orientations, scene.extents, [orange], [box],
                       tolerance=model.config.geometry.on_top_tolerance)
    assert inside[0, 0]  # the chosen box is the one holding the orange


def test_serving_fails_with_a_banana_on_the_plate_because_of_the_sphere_shape(case):
    model, scene = case("serving", "banana_on_plate")
    explanation = explain(model, scene)
    assert {c.id for c in explanation.core} >= {"unary:c6:shape", "relation:c3-has-c6"}
    assert any("sphere" in r and "crescent" in r for r in explanation.reasons)
    closest_on_plate = explanation.closest["c6"]
    assert any("relation:c3-has-c6" in c.rejected_by for c in closest_on_plate)


def test_figure_2_gives_o2_o3_o1(case):
    model, scene = case("figure2", "scene")
    solution = solve(model, scene)
    assert solution.assignment == {"c2": "O2", "c3": "O3", "c4": "O1"}
    assert len(enumerate_groupings(model, scene)) == 1


def test_targets_compose_the_object_pose_with_the_learned_relative_pose(case):
    model, scene = case("stacking", "case2")
    solution = solve(model, scene)
    assert [t.group for t in solution.targets] == ["c2", "c3"]
    assert [t.gripper for t in solution.targets] == ["closed", "open"]
    grasp = solution.targets[0]
    cube = scene.index_of(solution.assignment["c2"])
    relative = model.group("c2").pose
    expected = scene.positions[cube] + Rotation.from_quat(scene.orientations[cube]).apply(
        relative.position)
    assert grasp.position == pytest.approx(tuple(expected))
    assert grasp.reference == solution.assignment["c2"]
    # the hand points down onto a cube a centimetre above its centre
    assert grasp.position[2] - scene.positions[cube][2] == pytest.approx(0.01, abs=0.003)
    down = Rotation.from_quat(grasp.orientation).apply([0, 0, 1])
    assert down[2] == pytest.approx(-1, abs=0.01)
