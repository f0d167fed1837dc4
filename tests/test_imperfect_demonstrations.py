"""Learning from imperfect demonstrations: noise, fumbles, distractors, few samples.

Each test builds two or three small demonstrations with one known flaw and checks that
the default rules learn the intent while the paper's rules (``LearningConfig.paper()``)
still behave as published.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from builders import demonstrations, keyframe, moved, pick_and_place, scene_of, toy

from kfsem_csp import (
    InconsistentDemonstrationsError,
    LearningConfig,
    demonstrations_from_dict,
    enumerate_groupings,
    learn,
    learning_report,
)
from kfsem_csp.model.constraints import LinearRelation, OrderRelation

PAPER = LearningConfig.paper()
COLORS = ("red", "blue", "green")


def learned(document: dict, config: LearningConfig | None = None):
    return learn(demonstrations_from_dict(document), config=config)


def stacking(lift: float = 0.0, *, shift: float = 0.0) -> dict:
    """Cube on same-coloured cylinder, the last demonstration's release ``lift`` m too high
    and ``shift`` m off the cylinder's centre (sensor noise)."""
    demos = []
    for i, color in enumerate(COLORS):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=0.04),
                   toy("B", 0.5, 0.2, color=color, shape="cylinder", size=0.03)]
        frames = pick_and_place(objects, "A", "B")
        if i == 2:
            cube = next(o for o in frames[-1]["objects"] if o["id"] == "A")
            cube["pose"]["position"]["z"] += lift
            cube["pose"]["position"]["x"] += shift
        demos.append(frames)
    return demonstrations(*demos)


def test_a_release_a_centimetre_too_high_still_lands_on_the_cylinder():
    model = learned(stacking(lift=0.013))
    assert model.object_groups == ["c2", "c3"]
    assert model.group("c3").evidence["objects"] == ("B", "B", "B")
    with pytest.raises(InconsistentDemonstrationsError):
        learned(stacking(lift=0.013), PAPER)  # the paper's rule: "released nowhere"


def test_a_release_beside_the_centre_within_noise_is_still_on():
    model = learned(stacking(shift=0.024))  # the cylinder's edge is 0.015 from its centre
    assert model.group("c3").evidence["relations"] == ("on", "on", "on")


def with_regrasp() -> dict:
    """The stacking demonstrations, the second one putting the cube down and taking it again."""
    document = stacking()
    frames = document["demonstrations"][1]["keyframes"]
    grasp = frames[1]
    put_down = copy.deepcopy(grasp)
    put_down["gripper"] = "open"
    put_down["objects"] = moved(grasp["objects"], "A", 0.42, -0.2, 0.02)
    again = copy.deepcopy(put_down)
    again["gripper"] = "closed"
    frames[2:2] = [put_down, again]
    return document


def test_a_regrasp_is_dropped_and_named_in_the_report():
    document = with_regrasp()
    model = learned(document)
    assert model.keyframe_groups == ["c2", "c3"]
    report = learning_report(model, demonstrations_from_dict(document))
    assert len(report.warnings) == 1 and "demo 2" in report.warnings[0]
    assert "picked up again" in report.warnings[0]
    with pytest.raises(InconsistentDemonstrationsError):
        learned(document, PAPER)


def with_distractor(colors=("yellow", "purple", "white"), shapes=("ball", "star", "torus")):
    """Stacking with an object 2 cm beside the cube in each demonstration."""
    demos = []
    for color, other_color, other_shape in zip(COLORS, colors, shapes):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=0.04),
                   toy("B", 0.5, 0.2, color=color, shape="cylinder", size=0.03),
                   {**toy("D", 0.46, -0.2, color=other_color, shape=other_shape, size=0.04),
                    "attributes": {"category": f"thing {other_shape}", "instance": other_shape,
                                   "color": other_color, "shape": other_shape, "size": 0.04}}]
        demos.append(pick_and_place(objects, "A", "B"))
    return demonstrations(*demos)


def test_a_distractor_with_nothing_in_common_is_not_a_required_object():
    assert learned(with_distractor()).object_groups == ["c2", "c3"]
    assert learned(with_distractor(), PAPER).object_groups == ["c2", "c3", "c4"]


def test_an_object_sharing_a_value_each_time_stays_a_situational_group():
    model = learned(with_distractor(shapes=("star", "star", "star")))
    assert model.object_groups == ["c2", "c3", "c4"]
    assert model.group("c4").domain("shape").value == "star"


def in_clutter(shared_elsewhere: bool):
    """Stacking among toys: a toy 2 cm beside the cube in each demonstration shares only
    'toy' and 'geometric' with it, and (if ``shared_elsewhere``) with four more toys that
    stand away from everything, so standing next to the cube with those values is chance."""
    demos = []
    for k, (color, other_color, other_shape) in enumerate(zip(
            COLORS, ("yellow", "purple", "white"), ("ball", "star", "torus"))):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=0.04),
                   toy("B", 0.5, 0.2, color=color, shape="cylinder", size=0.03),
                   toy("D", 0.46, -0.2, color=other_color, shape=other_shape, size=0.04)]
        if shared_elsewhere:
            objects += [toy(f"E{j}", -0.6 + 0.3 * j, 0.6, color="black", shape=f"shape {k}{j}",
                            size=0.05) for j in range(4)]
        demos.append(pick_and_place(objects, "A", "B"))
    return demonstrations(*demos)


def test_a_neighbour_sharing_only_what_the_clutter_shares_is_not_a_situational_group():
    assert learned(in_clutter(True)).object_groups == ["c2", "c3"]
    # the paper's rule, and the evidence rule without the chance test, keep it
    assert learned(in_clutter(True), PAPER).object_groups == ["c2", "c3", "c4"]
    loose = LearningConfig(situational_chance=1.0)
    assert learned(in_clutter(True), loose).object_groups == ["c2", "c3", "c4"]
    # with nothing else on the table holding 'toy', the neighbour is not chance
    assert learned(in_clutter(False)).object_groups == ["c2", "c3", "c4"]


def beside_one_toy_among_fruit() -> dict:
    """Stacking with a toy 2 cm beside the cube in each demonstration (another colour and
    shape each time, so it shares only 'toy' and 'geometric' with the cube), and away from
    everything one more toy and four fruits: a neighbour is a toy with chance 1/3 in each
    demonstration, 1/27 = 0.037 in all three."""
    demos = []
    for k, (color, other_color, other_shape) in enumerate(zip(
            COLORS, ("yellow", "purple", "white"), ("ball", "star", "torus"))):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=0.04),
                   toy("B", 0.5, 0.2, color=color, shape="cylinder", size=0.03),
                   toy("D", 0.46, -0.2, color=other_color, shape=other_shape, size=0.04),
                   toy("E", -0.6, 0.6, color="black", shape=f"shape {k}", size=0.05)]
        objects += [toy(f"F{j}", -0.3 + 0.3 * j, 0.6, color="orange", shape="sphere",
                        size=0.07, category="fruit", instance="orange") for j in range(4)]
        demos.append(pick_and_place(objects, "A", "B"))
    return demonstrations(*demos)


def test_the_chance_test_counts_every_attribute_searched_for_a_shared_value():
    # 0.037 is under the 5 % limit for one attribute, but four discrete attributes were
    # searched for a value the neighbours share: 4 x 0.037 = 0.15 is no evidence
    assert learned(beside_one_toy_among_fruit()).object_groups == ["c2", "c3"]
    lenient = LearningConfig(situational_chance=0.2)
    assert learned(beside_one_toy_among_fruit(), lenient).object_groups == ["c2", "c3", "c4"]


def sized(cube_sizes, cylinder_sizes) -> dict:
    """One demonstration per pair of sizes, each in a colour of its own."""
    demos = []
    colors = (*COLORS, "yellow", "purple", "orange", "white", "black")
    for color, a, b in zip(colors[:len(cube_sizes)], cube_sizes, cylinder_sizes, strict=True):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=a),
                   toy("B", 0.6, 0.2, color=color, shape="cylinder", size=b)]
        demos.append(pick_and_place(objects, "A", "B"))
    return demonstrations(*demos)


def pair_kinds(model) -> set[type]:
    return {type(c) for c in model.constraints() if c.groups == ("c2", "c3")}


def test_a_chance_correlation_of_three_sizes_is_not_learned():
    document = sized((0.03, 0.05, 0.04), (0.035, 0.045, 0.05))  # r = 0.65, p = 0.55
    assert LinearRelation not in pair_kinds(learned(document))
    assert LinearRelation in pair_kinds(learned(document, PAPER))


def test_independent_sizes_seldom_give_a_linear_relation():
    # The bound: at most 5 % of runs of three demonstrations. 120 seeded draws of
    # independent whole-millimetre sizes (0.02-0.06 m); the paper's rule (|r| >= 0.65 alone)
    # relates about half of them. benchmarks/bench_chance_relations.py measures the share.
    rng = np.random.default_rng(7)
    runs = [sized(*np.round(rng.uniform(0.02, 0.06, (2, 3)), 3)) for _ in range(120)]
    default = sum(LinearRelation in pair_kinds(learned(document)) for document in runs)
    paper = sum(LinearRelation in pair_kinds(learned(document, PAPER)) for document in runs)
    assert default <= 10, f"{default} of 120 runs related independent sizes"
    assert paper >= 40, f"the paper's rule related only {paper} of 120: the draws test nothing"


def test_an_exact_linear_relation_is_still_learned():
    model = learned(sized((0.03, 0.05, 0.04), (0.04, 0.06, 0.05)))  # cylinder = cube + 0.01
    (line,) = [c for c in model.constraints() if isinstance(c, LinearRelation)]
    assert line.slope == pytest.approx(1.0) and line.intercept == pytest.approx(0.01)
    assert OrderRelation not in pair_kinds(model)  # the line orders them already


def test_an_ordering_is_kept_beside_a_line_too_loose_to_order_them():
    # the cylinder is always larger, and its size follows the cube's only roughly; six
    # demonstrations, so that one pair's order is no chance (2^-5)
    document = sized((0.03, 0.035, 0.04, 0.05, 0.06, 0.045),
                     (0.042, 0.039, 0.05, 0.053, 0.071, 0.06))
    model = learned(document)
    (line,) = [c for c in model.constraints() if isinstance(c, LinearRelation)]
    (order,) = [c for c in model.constraints() if isinstance(c, OrderRelation)]
    assert line.tolerance > 0.01 and (order.groups, order.larger) == (("c2", "c3"), True)
    reversed_sizes = scene_of(toy("O1", 0.0, 0.0, color="red", shape="cube", size=0.05),
                              toy("O2", 0.3, 0.0, color="red", shape="cylinder", size=0.049))
    assert line.holds(reversed_sizes, (0, 1), model.config)  # the line alone would take it
    assert len(enumerate_groupings(model, reversed_sizes)) == 0
    assert OrderRelation not in pair_kinds(learned(document, PAPER))


ALWAYS_LARGER = sized((0.03, 0.05, 0.04, 0.035, 0.045, 0.055),  # the cylinder always larger
                     (0.09, 0.055, 0.06, 0.08, 0.05, 0.07))  # and no line fits


def test_an_ordering_is_learned_when_no_line_fits_and_judges_scenes():
    model = learned(ALWAYS_LARGER)
    (order,) = [c for c in model.constraints() if isinstance(c, OrderRelation)]
    assert (order.groups, order.larger) == (("c2", "c3"), True)
    assert OrderRelation not in pair_kinds(learned(ALWAYS_LARGER, PAPER))
    fits = scene_of(toy("O1", 0.0, 0.0, color="red", shape="cube", size=0.04),
                    toy("O2", 0.3, 0.0, color="red", shape="cylinder", size=0.07))
    too_small = scene_of(toy("O1", 0.0, 0.0, color="red", shape="cube", size=0.05),
                         toy("O2", 0.3, 0.0, color="red", shape="cylinder", size=0.045))
    assert len(enumerate_groupings(model, fits)) == 1
    assert len(enumerate_groupings(model, too_small)) == 0


def test_one_pair_ordered_alike_in_three_demonstrations_is_chance():
    document = sized((0.03, 0.05, 0.04), (0.09, 0.055, 0.06))  # one time in four by chance
    assert OrderRelation not in pair_kinds(learned(document))
    every = LearningConfig(order_p_value=1.0)  # every consistent ordering, as before the test
    assert OrderRelation in pair_kinds(learned(document, every))


def tower(middle: float, largest: float, smallest: float, color: str) -> list[dict]:
    """The middle cube put on the largest, then the smallest on the middle one."""
    objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=middle),
               toy("B", 0.6, 0.2, color="white", shape="cube", size=largest),
               toy("C", 0.3, 0.3, color="black", shape="cube", size=smallest)]
    first = pick_and_place(objects, "A", "B")
    return first + pick_and_place(first[-1]["objects"], "C", "A")[1:]


def test_a_tower_of_three_ordered_alike_in_three_demonstrations_is_no_chance():
    document = demonstrations(tower(0.05, 0.06, 0.03, "red"), tower(0.04, 0.07, 0.02, "blue"),
                              tower(0.06, 0.07, 0.035, "green"))  # no line fits (p > 0.1)
    model = learned(document)
    orders = {(c.groups, c.larger) for c in model.constraints() if isinstance(c, OrderRelation)}
    assert not [c for c in model.constraints() if isinstance(c, LinearRelation)]
    # a chain of three in one order three times: 1/36 by chance, so all are kept
    assert {(("c2", "c3"), True), (("c2", "c4"), False)} <= orders
    every = learned(document, LearningConfig(order_p_value=1.0))
    assert orders == {(c.groups, c.larger) for c in every.constraints()
                      if isinstance(c, OrderRelation)}


def test_more_towers_on_the_same_base_size_do_not_narrow_the_base_to_it():
    # Eight towers, seven on a 7 cm base: a normal range from them ends above 5.7 cm, but the
    # sample is lumpy (Shapiro-Wilk rejects it), so the range takes Chebyshev's factor.
    sizes = [(0.05, 0.07, 0.03), (0.06, 0.07, 0.04), (0.05, 0.07, 0.04), (0.06, 0.07, 0.03),
             (0.04, 0.07, 0.03), (0.05, 0.06, 0.03), (0.06, 0.07, 0.05), (0.05, 0.07, 0.04)]
    colors = ("red", "green", "blue", "yellow", "purple", "orange", "pink", "grey")
    document = demonstrations(*(tower(*size, color) for size, color in zip(sizes, colors)))
    low_tower = scene_of(toy("O1", 0.0, 0.0, color="red", shape="cube", size=0.04),
                         toy("O2", 0.3, 0.0, color="white", shape="cube", size=0.05),
                         toy("O3", 0.0, 0.3, color="black", shape="cube", size=0.03))
    assert len(enumerate_groupings(learned(document), low_tower)) == 1
    normal = learned(document, LearningConfig(range_normality_p_value=0.0))
    assert len(enumerate_groupings(normal, low_tower)) == 0


def test_a_range_from_three_samples_admits_what_they_suggest():
    document = sized((0.07, 0.075, 0.08), (0.03, 0.03, 0.03))
    wide, tight = learned(document).group("c2").domain("size"), \
        learned(document, PAPER).group("c2").domain("size")
    assert wide.low <= 0.06 <= wide.high  # a 6 cm fruit after seeing 7, 7.5 and 8 cm
    assert not tight.low <= 0.06  # the paper's mean +- 2 sigma: [0.065, 0.085]


def pour(ids: tuple[str, str]) -> dict:
    """Pour from a held bottle into a glass: both objects' 'fill' changes at once."""
    schema = {"category": "discrete", "fill": "discrete", "size": "continuous"}
    bottle_id, glass_id = ids
    demos = []
    for i in range(3):
        bottle = {"id": bottle_id, "pose": {"position": {"x": 0.3, "y": 0.1 * i, "z": 0.1},
                                            "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                  "attributes": {"category": "bottle", "fill": "full", "size": 0.2}}
        glass = {"id": glass_id, "pose": {"position": {"x": 0.6, "y": 0.1 * i, "z": 0.05},
                                          "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                 "attributes": {"category": "glass", "fill": "empty", "size": 0.1}}
        objects = [bottle, glass]
        lifted = moved(objects, bottle_id, 0.55, 0.1 * i, 0.25)
        poured = copy.deepcopy(lifted)
        for obj in poured:
            obj["attributes"]["fill"] = "empty" if obj["id"] == bottle_id else "full"
        demos.append([keyframe((0.3, 0.0, 0.4), "open", objects),
                      keyframe((0.3, 0.1 * i, 0.11), "closed", objects),
                      keyframe((0.55, 0.1 * i, 0.26), "closed", poured)])
    return demonstrations(*demos, schema=schema)


@pytest.mark.parametrize("ids", [("A", "B"), ("B", "A")])
def test_a_pour_refers_to_the_glass_whatever_the_ids(ids):
    model = learned(pour(ids))
    pour_group = model.group(model.keyframe_groups[-1])
    assert pour_group.action == "change"
    assert set(pour_group.evidence["objects"]) == {ids[1]}  # the glass, not the bottle


def test_a_size_that_varies_as_much_as_the_scenes_do_is_left_free():
    demos = []
    for color, size in zip(COLORS, (0.04, 0.06, 0.05)):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=size),
                   toy("B", 0.6, 0.2, color=color, shape="cylinder", size=0.03),
                   *(toy(f"T{k}", 0.2 * k, 0.6, color="grey", shape="ball", size=s)
                     for k, s in enumerate((0.03, 0.045, 0.055, 0.07)))]
        demos.append(pick_and_place(objects, "A", "B"))
    document = demonstrations(*demos)
    assert "size" not in {d.attribute for d in learned(document).group("c2").domains}
    assert "size" in {d.attribute for d in learned(document, PAPER).group("c2").domains}


def test_a_release_noise_left_nowhere_in_one_of_three_takes_the_nearest_object():
    document = stacking(lift=0.06, shift=0.05)  # demo 3 releases in the air, beside B
    model = learned(document)
    assert model.group("c3").evidence["objects"] == ("B", "B", "B")
    assert model.group("c3").evidence["adopted"] == (False, False, True)
    (warning,) = learning_report(model).warnings
    assert warning.startswith("demonstration 'demo 3', keyframe 3: A was released away from "
                              "every object; c3 takes it as on B")
    with pytest.raises(InconsistentDemonstrationsError):
        learned(document, PAPER)  # every demonstration must agree


def test_a_release_noise_left_nowhere_takes_the_object_most_like_the_others_references():
    document = stacking(lift=0.06, shift=0.05)
    # a grey ball right beside where demo 3's cube hangs: nearer than the cylinder B
    ball = toy("P", 0.59, 0.2, color="grey", shape="ball", size=0.03)
    for frame in document["demonstrations"][2]["keyframes"]:
        frame["objects"].append(copy.deepcopy(ball))
    model = learned(document)
    assert model.group("c3").evidence["objects"] == ("B", "B", "B")  # a cylinder, like theirs
    assert model.group("c3").evidence["adopted"] == (False, False, True)


def test_two_demonstrations_that_disagree_are_not_settled_by_agreement():
    document = stacking(lift=0.06, shift=0.05)
    del document["demonstrations"][0]
    with pytest.raises(InconsistentDemonstrationsError, match="does not play one role"):
        learned(document)


def beside_the_box(distractor_nearer: bool) -> list[dict]:
    """A cube put 1.5 cm beside a box; a ball lying 5 mm beyond where it lands, or far off."""
    box = toy("B", 0.6, 0.0, color="blue", shape="rectangle", size=0.2, z=0.04,
              extent=(0.2, 0.15, 0.08), category="furniture", instance="box")
    ball_x, ball_y = (0.78, 0.0) if distractor_nearer else (0.2, 0.5)
    objects = [toy("A", 0.3, -0.3, color="red", shape="cube", size=0.04), box,
               toy("D", ball_x, ball_y, color="green", shape="ball", size=0.04)]
    return [keyframe((0.3, 0.0, 0.4), "open", objects),
            keyframe((0.3, -0.3, 0.03), "closed", objects),
            keyframe((0.735, 0.0, 0.03), "open", moved(objects, "A", 0.735, 0.0, 0.02))]


def test_a_release_next_to_the_box_and_a_nearer_distractor_refers_to_the_box():
    document = demonstrations(beside_the_box(False), beside_the_box(False), beside_the_box(True))
    model = learned(document)
    evidence = model.group("c3").evidence
    assert evidence["objects"] == ("B", "B", "B")
    assert evidence["reconsidered"] == (False, False, True)
    (warning,) = learning_report(model).warnings
    assert warning.startswith("demonstration 'demo 3', keyframe 3: A was released next to "
                              "several objects; c3 takes it as next to B")
    assert model.group("c3").domain("instance").value == "box"
    # the paper's rule takes the nearest object: the ball, so c3 is no longer the box
    assert learned(document, PAPER).group("c3").evidence["objects"] == ("B", "B", "D")


def among_cylinders():
    """Stacking where the cube has two neighbours in each demonstration: something
    different each time, and a kitchen tool that, like the cylinder, is a cylinder; seven of
    the twenty objects that are neither cube nor cylinder are cylinders."""
    demos = []
    for k, color in enumerate(COLORS):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=0.04),
                   toy("B", 0.5, 0.2, color=color, shape="cylinder", size=0.03),
                   toy("D1", 0.46, -0.2, color=("pink", "brown", "grey")[k],
                       shape=("sphere", "leaf", "rectangle")[k], size=0.04,
                       category=("fruit", "plant", "book")[k], instance=f"thing {k}"),
                   toy("D2", 0.4, -0.26, color=("white", "black", "silver")[k], shape="cylinder",
                       size=0.04, category="kitchen tool", instance=("cup", "jar", "bowl")[k])]
        objects += [toy(f"E{j}", -0.6 + 0.07 * j, 0.6, color="white", shape="cylinder",
                        size=0.05, category="kitchen tool", instance="cup") for j in range(6)]
        objects += [toy(f"F{j}", -0.6 + 0.07 * j, -0.6, color="black", shape=f"shape {j}",
                        size=0.05) for j in range(12)]
        demos.append(pick_and_place(objects, "A", "B"))
    return demonstrations(*demos)


def test_a_neighbour_sharing_the_cylinders_shape_by_chance_is_not_a_situational_group():
    # A cylinder next to the cube in all three demonstrations: likely by chance when each
    # time one of two neighbours is picked from a table where 7 of 20 objects are cylinders
    # (1 - 0.65^2)^3 = 0.19, though one object drawn each time would be one only 0.35^3 =
    # 0.043 of the time; what it shares with the cylinder group is then no evidence.
    assert learned(among_cylinders()).object_groups == ["c2", "c3"]
    assert learned(among_cylinders(), PAPER).object_groups == ["c2", "c3", "c4"]


def stacked_or_beside(beside: bool, other: tuple[str, str] = ("green", "ball")) -> list[dict]:
    """The cube put on the cylinder, or (noise, a slip) 1 cm beside it with another object
    (a green ball) 5 mm beyond: then that is the nearest object and the release is "next to"
    both."""
    color, shape = other
    objects = [toy("A", 0.4, -0.2, color="red", shape="cube", size=0.04),
               toy("B", 0.5, 0.2, color="red", shape="cylinder", size=0.03),
               toy("D", 0.59, 0.2 if beside else 0.6, color=color, shape=shape, size=0.04)]
    if not beside:
        return pick_and_place(objects, "A", "B")
    return [keyframe((0.3, 0.0, 0.4), "open", objects),
            keyframe((0.4, -0.2, 0.03), "closed", objects),
            keyframe((0.545, 0.2, 0.03), "open", moved(objects, "A", 0.545, 0.2, 0.02))]


def test_a_release_beside_what_the_others_put_it_on_takes_their_relation():
    document = demonstrations(stacked_or_beside(False), stacked_or_beside(False),
                              stacked_or_beside(True))
    model = learned(document)
    evidence = model.group("c3").evidence
    assert evidence["relations"] == ("on", "on", "on")
    assert evidence["objects"] == ("B", "B", "B")
    assert evidence["overruled"] == (None, None, ("next_to", "D"))
    (warning,) = learning_report(model).warnings
    assert warning == ("demonstration 'demo 3', keyframe 3: A was released next to D; c3 takes "
                       "it as on B, the object within reach most like the others' references, "
                       "as 2 of 3 demonstrations released it on one")
    assert model.group("c3").domain("shape").value == "cylinder"
    report = learning_report(model)
    assert report.support["unary:c3:shape"] == report.support["distinct:c2-c3"] == 2
    assert report.support["unary:c2:shape"] == 3  # the cube was grasped as recorded
    assert ("supported by 2 of 3 demonstrations (the others settled by agreement): "
            "distinct:c2-c3, equal:c2-c3:category") in "\n".join(report.lines())
    paper = learned(document, PAPER).group("c3").evidence
    assert (paper["relations"], paper["objects"]) == (("on", "on", "next_to"), ("B", "B", "D"))


def test_a_release_next_to_an_object_as_like_the_others_keeps_it():
    twin = ("red", "cylinder")  # as like the other demonstrations' cylinders as B is
    document = demonstrations(stacked_or_beside(False, twin), stacked_or_beside(False, twin),
                              stacked_or_beside(True, twin))
    evidence = learned(document).group("c3").evidence
    assert (evidence["relations"], evidence["objects"]) == (("on", "on", "next_to"),
                                                            ("B", "B", "D"))
    assert "overruled" not in evidence


def on_a_mat(offsets=(0.0, 0.0, 0.0)) -> dict:
    """Stacking where the cylinder stands on a mat, its centre recorded ``offsets`` (m) from
    the mat's in each demonstration."""
    demos = []
    for color, offset in zip(COLORS, offsets):
        objects = [toy("A", 0.4, -0.2, color=color, shape="cube", size=0.04),
                   toy("B", 0.5 + offset, 0.2, color=color, shape="cylinder", size=0.03,
                       z=0.025),
                   toy("D", 0.5, 0.2, color="black", shape="square", size=0.1, z=0.005,
                       extent=(0.1, 0.1, 0.01), category="furniture", instance="mat")]
        demos.append(pick_and_place(objects, "A", "B"))
    return demonstrations(*demos)


def test_a_situational_object_noise_moved_out_of_reach_in_one_demonstration_is_kept():
    # demonstration 3 records the cylinder 8 cm from the mat's centre: 3 cm beyond its edge,
    # more than "on" allows for noise (3 sigma = 1.5 cm), its footprint 1.5 cm from the mat's
    # (within reach, 5 cm + 6 sigma); the other two demonstrations have it on the mat
    model = learned(on_a_mat((0.0, 0.0, 0.08)))
    assert model.object_groups == ["c2", "c3", "c4"]
    assert model.group("c4").relation == "on"
    assert model.group("c4").evidence["adopted"] == (False, False, True)
    assert model.group("c4").domain("instance").value == "mat"
    (warning,) = learning_report(model).warnings
    assert warning == ("demonstration 'demo 3': no object stood under c3's object; c4 "
                       "takes D, the object within reach sharing the others' value, as 2 of 3 "
                       "demonstrations showed one")
    assert learned(on_a_mat((0.0, 0.0, 0.08)), PAPER).object_groups == ["c2", "c3"]
    assert "adopted" not in learned(on_a_mat()).group("c4").evidence  # on the mat each time


def test_a_tower_whose_smallest_cube_never_changed_size_keeps_its_orderings():
    # the smallest cube is 2 cm each time, so it has a range and no ordering of its own; its
    # place in the chain still counts: three cubes in one order three times (1/36)
    document = demonstrations(tower(0.04, 0.05, 0.02, "red"), tower(0.05, 0.07, 0.02, "blue"),
                              tower(0.04, 0.06, 0.02, "green"))
    model = learned(document)
    every = learned(document, LearningConfig(order_p_value=1.0))
    orders = {c.id for c in model.constraints() if isinstance(c, OrderRelation)}
    assert orders and orders == {c.id for c in every.constraints()
                                 if isinstance(c, OrderRelation)}
