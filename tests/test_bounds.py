"""Every bound is inclusive with the one slack of precision.py, for all three judges.

For each kind of constraint a tiny model is learned and a scene built in which
one object lies exactly on the learned bound (the very float the model stores,
or a scene value computed from it) and one where it lies three slacks outside.
CP-SAT (``solve``), the independent checker and the paper's candidate matrix
must all accept the first and reject the second, for the one constraint alone.
"""

from __future__ import annotations

import copy
import json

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

from kfsem_csp import (
    LearningConfig,
    demonstrations_from_dict,
    learn,
    load_demonstrations,
    scene_from_dict,
    solve,
    violations,
)
from kfsem_csp.precision import slack
from kfsem_csp.verify.candidate_matrix import reference_groupings

COLORS = ("red", "blue", "green")
RULES = ("two_sigma", "min_max")
OUT = 3  # how many slacks outside a bound the rejected object lies


def learned(document: dict, rule: str = "two_sigma"):
    return learn(demonstrations_from_dict(document), config=LearningConfig.paper(range_rule=rule))


def assert_accepted(model, scene, expected: dict) -> None:
    """All three judges take ``expected``, the scene's only grouping."""
    solution = solve(model, scene)
    assert solution.feasible and solution.assignment == expected
    assert violations(model, scene, expected) == []
    assert reference_groupings(model, scene) == [expected]


def assert_rejected(model, scene, expected: dict, constraint_id: str) -> None:
    """All three judges refuse ``expected``, and only ``constraint_id`` refuses it."""
    assert not solve(model, scene).feasible
    assert violations(model, scene, expected) == [constraint_id]
    assert reference_groupings(model, scene) == []


def beyond(value: float, bound: float, direction: float = 1.0) -> float:
    """``value`` moved OUT slacks of ``bound`` in ``direction``, as a plain Python float."""
    return float(value + direction * OUT * slack(bound))


def unary_bound(model, group: str, attribute: str, end: str) -> float:
    return getattr(model.group(group).domain(attribute), end)


# --- unary continuous range, both ends, both range rules --------------------------------------

@pytest.fixture(scope="module", params=RULES)
def sized(request):
    """Pick a cube whose size varies (0.04, 0.05, 0.06), place it on a same-coloured cylinder."""
    demos = []
    for size, color in zip((0.04, 0.05, 0.06), COLORS):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=size),
                   cylinder("B", color, x=0.5)]
        demos.append(pick_and_place(objects, "A", "B"))
    return learned(demonstrations(*demos), request.param)


def test_the_range_rule_gives_the_expected_ends(sized):
    low, high = (unary_bound(sized, "c2", "size", end) for end in ("low", "high"))
    if sized.config.range_rule == "min_max":
        assert (low, high) == (0.04, 0.06)  # the observed floats themselves
    else:
        assert (low, high) == pytest.approx((0.03, 0.07), abs=1e-12)


@pytest.mark.parametrize("end, direction", [("low", -1), ("high", +1)])
def test_a_size_on_a_range_end_is_accepted_and_three_slacks_out_rejected(sized, end, direction):
    bound = unary_bound(sized, "c2", "size", end)
    pair = {"c2": "O1", "c3": "O2"}
    on = scene_of(toy("O1", 0.4, -0.2, color="red", shape="cube", size=bound),
                  cylinder("O2", "red", x=0.5))
    assert_accepted(sized, on, pair)
    outside = beyond(bound, bound, direction)
    off = scene_of(toy("O1", 0.4, -0.2, color="red", shape="cube", size=outside),
                   cylinder("O2", "red", x=0.5))
    assert_rejected(sized, off, pair, "unary:c2:size")


# --- unary discrete value and discrete equality: exact matches, no bound ---------------------

@pytest.fixture(scope="module")
def marked():
    """The stacking task with a discrete integer attribute ``mark`` = 7 on the cube."""
    demos = []
    for i, color in enumerate(COLORS):
        objects = [cube("A", color, y=-0.2 + 0.05 * i, mark=7), cylinder("B", color, x=0.5)]
        demos.append(pick_and_place(objects, "A", "B"))
    return learned(demonstrations(*demos, schema={**SCHEMA, "mark": "discrete"}))


@pytest.mark.parametrize("other", [8, "7"])
def test_a_discrete_value_is_matched_exactly(marked, other):
    value = marked.group("c2").domain("mark").value
    assert value == 7
    pair = {"c2": "O1", "c3": "O2"}
    assert_accepted(marked, scene_of(cube("O1", "red", mark=value), cylinder("O2", "red", x=0.5)),
                    pair)
    assert_rejected(marked, scene_of(cube("O1", "red", mark=other), cylinder("O2", "red", x=0.5)),
                    pair, "unary:c2:mark")


def test_an_equality_holds_for_equal_values_only(stacking):
    pair = {"c2": "O1", "c3": "O2"}
    assert_accepted(stacking, scene_of(cube("O1", "yellow"), cylinder("O2", "yellow", x=0.5)),
                    pair)
    assert_rejected(stacking, scene_of(cube("O1", "yellow"), cylinder("O2", "blue", x=0.5)),
                    pair, "equal:c2-c3:color")


# --- linear relation: |a - (X*b + Y)| <= tolerance on both sides -----------------------------

@pytest.fixture(scope="module")
def linear():
    """Cubes of 0.03, 0.04, 0.05 placed on boxes 0.08 larger: box size = cube size + 0.08."""
    demos = []
    for size, color in zip((0.03, 0.04, 0.05), COLORS):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=size),
                   toy("B", 0.6, 0.2, color="white", shape="box", size=size + 0.08)]
        demos.append(pick_and_place(objects, "A", "B"))
    return learned(demonstrations(*demos))


@pytest.mark.parametrize("side", [-1, +1])
def test_a_residual_equal_to_the_tolerance_is_accepted_three_slacks_more_rejected(linear, side):
    (edge,) = [d for *_, k, d in linear.graph.edges(keys=True, data=True)
               if k == "linear:c2-c3:size"]
    slope, intercept, tolerance = edge["slope"], edge["intercept"], edge["tolerance"]
    b = 0.04
    pair = {"c2": "O1", "c3": "O2"}

    def room(a: float):
        return scene_of(toy("O1", 0.4, -0.2, color="red", shape="cube", size=b),
                        toy("O2", 0.6, 0.2, color="white", shape="box", size=a))

    # The residual is the tolerance to the last bit of the arithmetic that computes it.
    assert_accepted(linear, room(slope * b + intercept + side * tolerance), pair)
    outside = beyond(slope * b + intercept + side * tolerance, tolerance, side)
    assert_rejected(linear, room(outside), pair, "linear:c2-c3:size")


# --- spatial relations: on (resting, inside, footprint edge), has, next to -------------------

@pytest.fixture(scope="module")
def on_box():
    """Pick the cube standing on a white box (0.1, top at 0.1): relation:c2-on-c4."""
    demos = []
    for color in COLORS:
        objects = [cube("A", color, z=0.12), cylinder("T", color),
                   toy("S", 0.4, -0.2, color="white", shape="box", size=0.1)]
        demos.append(place_steps(objects, [("A", "T", 0.0)]))
    return learned(demonstrations(*demos))


TRIPLE = {"c2": "O1", "c3": "O2", "c4": "O3"}


def cube_and_box(x: float, z: float):
    return scene_of(cube("O1", "blue", x=x, z=z), cylinder("O2", "blue"),
                    toy("O3", 0.4, -0.2, color="white", shape="box", size=0.1))


@pytest.mark.parametrize("name, x, z, dx, dz", [
    # the cube's bottom on_top_tolerance above the box's top (0.1): resting
    ("resting", 0.4, 0.1 + 0.01 + 0.02, 0.0, +1.0),
    # the cube's bottom on_top_tolerance below the box's bottom (0.0): inside it
    ("contained", 0.4, -0.01 + 0.02, 0.0, -1.0),
    # the cube's centre on the box's footprint edge (x = 0.4 + 0.05)
    ("footprint", 0.45, 0.12, +1.0, 0.0),
])
def test_on_bounds_are_inclusive(on_box, name, x, z, dx, dz):
    assert "relation:c2-on-c4" in [c.id for c in on_box.constraints()]
    assert on_box.config.geometry.on_top_tolerance == 0.01
    assert_accepted(on_box, cube_and_box(x, z), TRIPLE)
    bound = 0.05 if name == "footprint" else on_box.config.geometry.on_top_tolerance
    assert_rejected(on_box, cube_and_box(beyond(x, bound, dx), beyond(z, bound, dz)), TRIPLE,
                    "relation:c2-on-c4")


@pytest.fixture(scope="module")
def plate():
    """Place a cube on the plate (0.12, top at 0.12) that holds a ball: relation:c3-has-c4."""
    demos = []
    for color in COLORS:
        objects = [cube("A", color), toy("T", 0.7, 0.2, color="red", shape="plate", size=0.12),
                   toy("L", 0.66, 0.2, color="white", shape="ball", size=0.03, z=0.135)]
        demos.append(place_steps(objects, [("A", "T", 0.04)]))
    return learned(demonstrations(*demos))


def plate_and_ball(x: float, z: float):
    return scene_of(cube("O1", "blue"), toy("O2", 0.7, 0.2, color="red", shape="plate", size=0.12),
                    toy("O3", x, 0.2, color="white", shape="ball", size=0.03, z=z))


@pytest.mark.parametrize("name, x, z, dx, dz", [
    ("resting", 0.7, 0.12 + 0.01 + 0.015, 0.0, +1.0),  # the ball's bottom 1 cm above the plate
    ("footprint", 0.76, 0.135, +1.0, 0.0),  # the ball's centre on the plate's edge
])
def test_has_bounds_are_inclusive(plate, name, x, z, dx, dz):
    assert "relation:c3-has-c4" in [c.id for c in plate.constraints()]
    assert_accepted(plate, plate_and_ball(x, z), TRIPLE)
    bound = 0.06 if name == "footprint" else plate.config.geometry.on_top_tolerance
    assert_rejected(plate, plate_and_ball(beyond(x, bound, dx), beyond(z, bound, dz)), TRIPLE,
                    "relation:c3-has-c4")


@pytest.fixture(scope="module")
def beside():
    """Pick the cube that stands next to a white triangle (relation:c2-next_to-c4)."""
    demos = []
    for color in COLORS:
        objects = [cube("P", color), cylinder("T", "red", x=0.5),
                   toy("M", 0.455, -0.2, color="white", shape="triangle", size=0.04)]
        demos.append(pick_and_place(objects, "P", "T"))
    return learned(demonstrations(*demos))


def test_a_gap_of_the_next_to_distance_is_accepted_three_slacks_more_rejected(beside):
    distance = beside.config.geometry.next_to_distance
    assert distance == 0.05

    def room(x: float):  # the cube's right side is at 0.42, the triangle's left at x - 0.02
        return scene_of(cube("O1", "blue"), cylinder("O2", "red", x=0.5),
                        toy("O3", x, -0.2, color="white", shape="triangle", size=0.04))

    assert_accepted(beside, room(0.42 + distance + 0.02), TRIPLE)
    assert_rejected(beside, room(beyond(0.42 + distance, distance) + 0.02), TRIPLE,
                    "relation:c2-next_to-c4")


# --- the paper's instances on their bounds --------------------------------------------------

@pytest.fixture(scope="module")
def instance_model(root):
    """``instance_model(task, rule)``: an instance's demonstrations learned under a range rule."""
    learned_models = {}

    def model(task: str, rule: str):
        if (task, rule) not in learned_models:
            learned_models[task, rule] = learn(
                load_demonstrations(root / "instances" / task / "demonstrations.json"),
                config=LearningConfig.paper(range_rule=rule))
        return learned_models[task, rule]

    return model


def test_figure_2_answer_under_min_max(instance_model, bundled_scene):
    model = instance_model("figure2", "min_max")
    assert_accepted(model, bundled_scene("figure2", "scene"), {"c2": "O2", "c3": "O3", "c4": "O1"})


@pytest.fixture(scope="module")
def sorting_scene(root):
    """``sorting_scene(sizes)``: sorting scene 1, the given objects' sizes (and extents) changed."""
    return lambda sizes=None: _sorting_scene(root, sizes)


def _sorting_scene(root, sizes: dict[str, float] | None = None):
    document = json.loads((root / "instances" / "sorting" / "scenes" / "scene1.json").read_text())
    document = copy.deepcopy(document)
    for obj in document["objects"]:
        if sizes and obj["id"] in sizes:
            size = sizes[obj["id"]]
            obj["attributes"]["size"] = size
            obj["extent"] = {"x": size, "y": size, "z": size}
            obj["pose"]["position"]["z"] = size / 2
    return scene_from_dict(document)


def octagons(scene) -> dict[float, str]:
    return {scene.attributes["size"][i]: oid for i, oid in enumerate(scene.object_ids)
            if scene.attributes["shape"][i] == "octagon"}


def sorting_grouping(scene, sizes, area: str) -> dict[str, str]:
    by_size = octagons(scene)
    picks = dict(zip(("c2", "c4", "c6"), (by_size[s] for s in sizes)))
    return {"c2": picks["c2"], "c3": area, "c4": picks["c4"], "c5": area, "c6": picks["c6"],
            "c7": area}


def red_area(scene) -> str:
    (area,) = [oid for i, oid in enumerate(scene.object_ids)
               if scene.attributes["shape"][i] == "rectangle"]
    return area


def test_sorting_scene_1_under_min_max_lies_on_the_lower_ends(instance_model, sorting_scene):
    model = instance_model("sorting", "min_max")
    assert [unary_bound(model, g, "size", "low") for g in ("c2", "c4", "c6")] == [0.05, 0.04, 0.03]
    scene = sorting_scene()
    assert_accepted(model, scene, sorting_grouping(scene, (0.05, 0.04, 0.03), red_area(scene)))


def test_sorting_on_the_upper_ends_under_min_max(instance_model, sorting_scene):
    # Demonstration 3's sizes, 0.07 / 0.06 / 0.05, are min_max's upper ends.
    model = instance_model("sorting", "min_max")
    assert [unary_bound(model, g, "size", "high") for g in ("c2", "c4", "c6")] == [0.07, 0.06, 0.05]
    plain = sorting_scene()
    by_size = octagons(plain)
    # scene 1's octagons 0.08, 0.07, 0.05, 0.04, 0.03 become 0.08, 0.07, 0.06, 0.05, 0.02
    scene = sorting_scene({by_size[0.05]: 0.06, by_size[0.04]: 0.05, by_size[0.03]: 0.02})
    assert_accepted(model, scene, sorting_grouping(scene, (0.07, 0.06, 0.05), red_area(scene)))


def test_sorting_of_0_08_0_07_0_06_is_accepted_under_two_sigma(instance_model, sorting_scene):
    model = instance_model("sorting", "two_sigma")
    assert unary_bound(model, "c2", "size", "high") == 0.08  # 0.08 is on c2's upper end
    by_size = octagons(sorting_scene())
    # scene 1's octagons 0.08, 0.07, 0.05, 0.04, 0.03 become 0.08, 0.07, 0.06, 0.045, 0.035
    scene = sorting_scene({by_size[0.05]: 0.06, by_size[0.04]: 0.045, by_size[0.03]: 0.035})
    assert_accepted(model, scene, sorting_grouping(scene, (0.08, 0.07, 0.06), red_area(scene)))
