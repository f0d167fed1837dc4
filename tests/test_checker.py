"""The independent checker: which constraints one assignment violates (docs/model-schema.md)."""

import dataclasses

import pytest
from builders import (
    SCHEMA,
    cube,
    cylinder,
    demonstrations,
    pick_and_place,
    scene_of,
    toy,
)
from random_tasks import place_steps

from kfsem_csp import KfsemError, demonstrations_from_dict, is_valid, learn, violations
from kfsem_csp.precision import slack

COLORS = ["red", "blue", "green"]


def learned(document):
    return learn(demonstrations_from_dict(document))





def without(obj, attribute):
    del obj["attributes"][attribute]
    return obj


@pytest.fixture(scope="module")
def marked():
    """The stacking task with a discrete integer attribute ``mark`` = 1 on every object."""
    demos = []
    for i, color in enumerate(COLORS):
        objects = [cube("A", color, y=-0.2 + 0.05 * i, mark=1), cylinder("B", color, x=0.5, mark=1)]
        demos.append(pick_and_place(objects, "A", "B"))
    return learned(demonstrations(*demos, schema={**SCHEMA, "mark": "discrete"}))


def test_stacking_case_1_breaks_only_the_colour_equality(stacking):
    case1 = scene_of(cylinder("O1", "green"), cube("O2", "blue"))
    assert violations(stacking, case1, {"c2": "O2", "c3": "O1"}) == ["equal:c2-c3:color"]
    assert not is_valid(stacking, case1, {"c2": "O2", "c3": "O1"})


def test_stacking_case_2_the_yellow_pair_is_valid(stacking):
    case2 = scene_of(cube("O1", "yellow"), cube("O2", "green", y=0.0),
                     cylinder("O3", "yellow"), cylinder("O4", "blue", y=-0.1))
    assert violations(stacking, case2, {"c2": "O1", "c3": "O3"}) == []
    assert is_valid(stacking, case2, {"c2": "O1", "c3": "O3"})
    assert violations(stacking, case2, {"c2": "O2", "c3": "O3"}) == ["equal:c2-c3:color"]


def test_violations_come_in_model_order(stacking):
    case1 = scene_of(cylinder("O1", "green"), cube("O2", "blue"))
    assert violations(stacking, case1, {"c2": "O1", "c3": "O2"}) == [
        "unary:c2:shape", "unary:c2:size", "unary:c3:shape", "unary:c3:size",
        "equal:c2-c3:color"]
    assert [c.id for c in stacking.constraints()][-4:] == [
        "equal:c2-c3:category", "equal:c2-c3:color", "equal:c2-c3:instance", "distinct:c2-c3"]


def test_one_object_for_two_distinct_groups(stacking):
    case1 = scene_of(cylinder("O1", "green"), cube("O2", "blue"))
    assert violations(stacking, case1, {"c2": "O2", "c3": "O2"}) == [
        "unary:c3:shape", "unary:c3:size", "distinct:c2-c3"]


@pytest.mark.parametrize("attribute, broken", [
    ("color", ["equal:c2-c3:color"]),
    ("shape", ["unary:c2:shape"]),
    ("size", ["unary:c2:size"]),
    ("category", ["unary:c2:category", "equal:c2-c3:category"]),  # the equality the domains imply
])
def test_a_missing_attribute_satisfies_no_constraint_on_it(stacking, attribute, broken):
    incomplete = without(cube("O1", "red", extent=(0.04,) * 3), attribute)
    pair = scene_of(incomplete, cylinder("O2", "red"))
    assert violations(stacking, pair, {"c2": "O1", "c3": "O2"}) == broken


def test_an_attribute_no_object_has_breaks_its_constraints(stacking):
    pair = scene_of(without(cube("O1", "red"), "color"), without(cylinder("O2", "red"), "color"))
    assert "color" not in pair.attributes
    assert violations(stacking, pair, {"c2": "O1", "c3": "O2"}) == ["equal:c2-c3:color"]


@pytest.mark.parametrize("size", ["0.04", True, None, float("nan")])
def test_a_size_that_is_not_a_real_number_breaks_the_range(stacking, size):
    pair = scene_of(cube("O1", "red"), cylinder("O2", "red"))
    pair = dataclasses.replace(pair, attributes={**pair.attributes, "size": (size, 0.03)})
    assert violations(stacking, pair, {"c2": "O1", "c3": "O2"}) == ["unary:c2:size"]


def test_a_string_size_from_a_scene_file_is_a_violation_not_an_error(stacking):
    obj = cube("O1", "red", extent=(0.04,) * 3)
    obj["attributes"]["size"] = "0.04"
    pair = scene_of(obj, cylinder("O2", "red"))
    assert violations(stacking, pair, {"c2": "O1", "c3": "O2"}) == ["unary:c2:size"]


# the mark 1 of both groups in every demonstration also gives the equality it implies
@pytest.mark.parametrize("mark, broken", [
    (1, []), ("1", ["unary:c2:mark", "equal:c2-c3:mark"]),
    (True, ["unary:c2:mark", "equal:c2-c3:mark"]), (2, ["unary:c2:mark", "equal:c2-c3:mark"])])
def test_discrete_values_match_only_with_the_same_type(marked, mark, broken):
    assert marked.group("c2").domain("mark").value == 1
    pair = scene_of(cube("O1", "red", mark=1), cylinder("O2", "red", mark=1))
    pair = dataclasses.replace(pair, attributes={**pair.attributes, "mark": (mark, 1)})
    assert violations(marked, pair, {"c2": "O1", "c3": "O2"}) == broken


@pytest.mark.parametrize("first, second, holds", [
    ("red", "red", True), (1, 1, True), ("1", 1, False), (True, 1, False), (None, None, False)])
def test_equality_needs_both_values_present_equal_and_of_one_type(stacking, first, second, holds):
    pair = scene_of(cube("O1", "red"), cylinder("O2", "red"))
    pair = dataclasses.replace(pair, attributes={**pair.attributes, "color": (first, second)})
    assert violations(stacking, pair, {"c2": "O1", "c3": "O2"}) == ([] if holds else
                                                                    ["equal:c2-c3:color"])


@pytest.fixture(scope="module")
def beside():
    """Pick the cube that stands next to a white triangle (relation:c2-next_to-c4)."""
    demos = []
    for color in COLORS:
        objects = [cube("P", color), cylinder("T", "red", x=0.5),
                   toy("M", 0.455, -0.2, color="white", shape="triangle", size=0.04)]
        demos.append(pick_and_place(objects, "P", "T"))
    return learned(demonstrations(*demos))


@pytest.mark.parametrize("gap, broken", [(0.015, []), (0.2, ["relation:c2-next_to-c4"])])
def test_next_to_is_computed_on_the_scene(beside, gap, broken):
    assert "relation:c2-next_to-c4" in [c.id for c in beside.constraints()]
    room = scene_of(cube("O1", "blue"), cylinder("O2", "red"),
                    toy("O3", 0.44 + gap, -0.2, color="white", shape="triangle", size=0.04))
    assert violations(beside, room, {"c2": "O1", "c3": "O2", "c4": "O3"}) == broken


def test_on_points_from_the_anchor_to_the_object_under_it():
    demos = []
    for color in COLORS:
        objects = [cube("A", color, z=0.12), cylinder("T", color),
                   toy("S", 0.4, -0.2, color="white", shape="box", size=0.1)]
        demos.append(place_steps(objects, [("A", "T", 0.0)]))
    model = learned(demonstrations(*demos))
    assert model.graph.edges["c2", "c4", "relation:c2-on-c4"]["relation"] == "on"
    on_box = scene_of(cube("O1", "blue", z=0.12), cylinder("O2", "blue"),
                      toy("O3", 0.4, -0.2, color="white", shape="box", size=0.1))
    assert violations(model, on_box, {"c2": "O1", "c3": "O2", "c4": "O3"}) == []
    on_table = scene_of(cube("O1", "blue", y=0.0), cylinder("O2", "blue"),
                        toy("O3", 0.4, -0.2, color="white", shape="box", size=0.1))
    assert violations(model, on_table, {"c2": "O1", "c3": "O2", "c4": "O3"}) == [
        "relation:c2-on-c4"]


def test_has_points_from_the_anchor_to_the_object_on_it():
    demos = []
    for color in COLORS:
        objects = [cube("A", color), toy("T", 0.7, 0.2, color="red", shape="plate", size=0.12),
                   toy("L", 0.66, 0.2, color="white", shape="ball", size=0.03, z=0.135)]
        demos.append(place_steps(objects, [("A", "T", 0.04)]))
    model = learned(demonstrations(*demos))
    assert "relation:c3-has-c4" in [c.id for c in model.constraints()]
    plate = toy("O2", 0.7, 0.2, color="red", shape="plate", size=0.12)
    ball_on_plate = toy("O3", 0.7, 0.2, color="white", shape="ball", size=0.03, z=0.135)
    room = scene_of(cube("O1", "blue"), plate, ball_on_plate)
    assert violations(model, room, {"c2": "O1", "c3": "O2", "c4": "O3"}) == []
    upside_down = scene_of(cube("O1", "blue"),
                           toy("O2", 0.7, 0.2, color="red", shape="plate", size=0.12, z=0.09),
                           toy("O3", 0.7, 0.2, color="white", shape="ball", size=0.03))
    assert violations(model, upside_down, {"c2": "O1", "c3": "O2", "c4": "O3"}) == [
        "relation:c3-has-c4"]


@pytest.mark.parametrize("assignment, message", [
    ({"c2": "O2"}, r"misses \['c3'\]"),
    ({"c2": "O2", "c3": "O1", "c9": "O1"}, r"names \['c9'\]"),
    ({"c1": "O2", "c2": "O2", "c3": "O1"}, r"names \['c1'\]"),
    ({"c2": "O7", "c3": "O1"}, "does not have.*O7"),
    ({"c2": 2, "c3": "O1"}, "does not have"),
])
def test_a_malformed_assignment_is_an_error(stacking, assignment, message):
    case1 = scene_of(cylinder("O1", "green"), cube("O2", "blue"))
    with pytest.raises(KfsemError, match=message):
        violations(stacking, case1, assignment)
    with pytest.raises(KfsemError, match=message):
        is_valid(stacking, case1, assignment)


@pytest.mark.parametrize("slacks, broken", [(0.0, []), (0.5, []), (3.0, ["unary:c2:size"])])
def test_a_range_end_is_inclusive_with_the_one_slack(stacking, slacks, broken):
    high = stacking.group("c2").domain("size").high
    pair = scene_of(cube("O1", "red"), cylinder("O2", "red"))
    size = float(high + slacks * slack(high))
    pair = dataclasses.replace(pair, attributes={**pair.attributes, "size": (size, 0.03)})
    assert violations(stacking, pair, {"c2": "O1", "c3": "O2"}) == broken
