"""Why no grouping exists: minimal cores and their structured reasons (reproduce/explanation.py)."""

import pytest
from builders import cube, cylinder, demonstrations, scene_of, toy
from random_tasks import place_steps, restricted

from kfsem_csp import SolveStatus, demonstrations_from_dict, explain, learn
from kfsem_csp.reproduce.explanation import minimal_core
from kfsem_csp.results import GroupOptions, ObjectLabel
from kfsem_csp.verify.candidate_matrix import reference_groupings

SCENES = {
    # stacking case 1: a blue cube and a green cylinder
    "colours differ": (cylinder("O1", "green"), cube("O2", "blue")),
    "no cube": (toy("O1", 0, 0, color="red", shape="ball", size=0.5),),
    "no cylinder": (cube("O1", "red"), cube("O2", "red", y=0.0)),
    "wrong sizes": (toy("O1", 0.4, -0.2, color="red", shape="cube", size=0.08),
                    cylinder("O2", "red")),
}


@pytest.fixture(scope="module")
def explained(stacking):
    """Each scene's explanation, computed once."""
    return {name: explain(stacking, scene_of(*objects)) for name, objects in SCENES.items()}


@pytest.mark.parametrize("name", SCENES)
def test_the_core_is_infeasible_and_minimal(stacking, explained, name):
    room = scene_of(*SCENES[name])
    found = explained[name]
    assert found.status is SolveStatus.INFEASIBLE and found.minimal
    core = {c.id for c in found.core}
    assert reference_groupings(restricted(stacking, core), room) == []
    for member in core:
        assert reference_groupings(restricted(stacking, core - {member}), room), member
    assert [c.id for c in found.core] == [c.id for c in stacking.constraints() if c.id in core]


@pytest.mark.parametrize("name, core", [
    ("colours differ", ["unary:c2:shape", "unary:c3:shape", "equal:c2-c3:color"]),
    ("no cube", ["unary:c2:shape"]),  # the first of the model's domains no object meets
    ("no cylinder", ["unary:c3:shape"]),
    ("wrong sizes", ["unary:c2:size"]),
])
def test_the_core_found_prefers_domains_in_model_order(explained, name, core):
    assert [c.id for c in explained[name].core] == core


@pytest.mark.parametrize("name", SCENES)
def test_the_reasons_are_the_sentences_of_the_structured_reasons(explained, name):
    found = explained[name]
    assert found.why and found.reasons == tuple(r.sentence() for r in found.why)
    core = {c.id: c for c in found.core}
    for reason in found.why:
        assert reason.constraint in core and reason.demand == core[reason.constraint].sentence()


def test_a_domain_no_object_meets_lists_the_values_the_scene_has(explained):
    (reason,) = explained["no cylinder"].why
    assert reason.constraint == "unary:c3:shape" and reason.scene_values == ("cube",)
    assert reason.options == () and reason.partners == ()
    assert reason.sentence() == ("c3 must have shape 'cylinder', and no object in the scene does "
                                 "(the scene has cube).")


def test_a_relation_names_the_objects_each_group_is_left(explained):
    """The domains of a core show as conditions of the pair constraint's reason."""
    (reason,) = explained["colours differ"].why
    assert reason.constraint == "equal:c2-c3:color" and reason.scene_values is None
    assert reason.options == (GroupOptions("c2", "shape 'cube'", (ObjectLabel("O2", ("blue",)),), 1),
                              GroupOptions("c3", "shape 'cylinder'",
                                           (ObjectLabel("O1", ("green",)),), 1))
    assert reason.partners == ()  # an equality lists no partners
    assert reason.sentence() == (
        "c2 and c3 must have the same color; the only object that can be c2 (with shape 'cube') "
        "is O2 (blue), and the only object that can be c3 (with shape 'cylinder') is O1 (green).")


def test_the_closest_objects_are_those_failing_fewest_domains(explained):
    closest = explained["colours differ"].closest
    assert set(closest) == {"c2", "c3"}
    blue_cube, green_cylinder = closest["c2"]
    assert blue_cube.object_id == "O2" and blue_cube.rejected_by == ("equal:c2-c3:color",)
    assert blue_cube.reason == "c2 and c3 must have the same color"
    assert green_cylinder.object_id == "O1"
    assert green_cylinder.rejected_by == ("unary:c2:shape", "unary:c2:size")
    assert [c.object_id for c in closest["c3"]] == ["O1", "O2"]


def test_a_size_out_of_range_is_the_reason_the_only_cube_is_rejected(explained):
    (candidate, _) = explained["wrong sizes"].closest["c2"]
    assert candidate.object_id == "O1" and candidate.rejected_by == ("unary:c2:size",)
    (reason,) = explained["wrong sizes"].why
    assert reason.sentence() == ("c2 must have size between 0.035 and 0.045, and no object in "
                                 "the scene does (the scene has 0.03, 0.08).")


def test_a_feasible_scene_has_no_core(stacking):
    assert minimal_core(stacking, scene_of(cube("O1", "red"), cylinder("O2", "red"))) is None
    found = explain(stacking, scene_of(cube("O1", "red"), cylinder("O2", "red")))
    assert found.empty and not found.core and not found.why and not found.closest


def test_minimal_core_returns_the_constraints_and_says_it_is_minimal(stacking):
    core, minimal = minimal_core(stacking, scene_of(*SCENES["colours differ"]))
    assert minimal and [c.id for c in core] == ["unary:c2:shape", "unary:c3:shape",
                                               "equal:c2-c3:color"]
    assert all(stacking.constraint(c.id) == c for c in core)


@pytest.fixture(scope="module")
def two_on_one():
    """Two cubes of one colour, both placed on the same red area (c2, c4 distinct; c3 = c5)."""
    demos = []
    for color in ["red", "blue", "green"]:
        objects = [cube("A", color), cube("B", color, y=0.0),
                   toy("T", 0.7, 0.2, color="red", shape="area", size=0.12)]
        demos.append(place_steps(objects, [("A", "T", -0.04), ("B", "T", 0.04)]))
    return learn(demonstrations_from_dict(demonstrations(*demos)))


def test_one_cube_for_two_groups_that_must_differ(two_on_one):
    room = scene_of(cube("O1", "blue"), toy("O2", 0.7, 0.2, color="red", shape="area", size=0.12))
    found = explain(two_on_one, room)
    assert [c.id for c in found.core] == ["unary:c2:shape", "unary:c4:shape", "distinct:c2-c4"]
    (reason,) = found.why
    assert reason.constraint == "distinct:c2-c4" and reason.partners == ()
    assert [(o.group, o.count, [label.text() for label in o.objects]) for o in reason.options] == [
        ("c2", 1, ["O1 (cube)"]), ("c4", 1, ["O1 (cube)"])]
    assert [c.rejected_by for c in found.closest["c2"]][0] == ("distinct:c2-c4",)
    (area, _) = found.closest["c3"]  # the area fits c3 alone; the core is why it is unused
    assert area.object_id == "O2" and area.rejected_by == tuple(c.id for c in found.core)
    assert "no complete grouping uses it" in area.reason
