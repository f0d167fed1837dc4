"""kfsem_csp.learn.situational: situational objects from the first keyframe (section 3.5)."""

import pytest
from builders import demonstrations, pick_and_place, scene_of, toy

from kfsem_csp import LearningConfig, demonstrations_from_dict, enumerate_groupings, learn
from kfsem_csp.learn.grouping import group_keyframes
from kfsem_csp.learn.reduction import reduce_demonstration
from kfsem_csp.learn.situational import find_situational_groups


def demo(i, with_marker=True, marker_gap=0.015, second_marker=False, color="red"):
    pick = toy("P", 0.4, -0.2, color=color, shape="cube", size=0.04)
    objects = [pick, toy("T", 0.5, 0.2, color="red", shape="cylinder", size=0.03)]
    if with_marker:
        objects.append(toy("M", 0.4 + 0.04 + marker_gap, -0.2, color=["red", "blue", "green"][i],
                           shape="triangle", size=0.04))
    if second_marker:
        objects.append(toy("N", 0.4 - 0.04 - 0.005, -0.2, color="pink", shape="ball", size=0.04))
    return pick_and_place(objects, "P", "T")


def learned(*demos):
    return learn(demonstrations_from_dict(demonstrations(*demos)))


def test_an_object_next_to_the_reference_in_every_demonstration_becomes_a_group():
    model = learned(demo(0), demo(1), demo(2))
    assert model.groups == ["c1", "c2", "c3", "c4"]
    node = model.group("c4")
    assert (node.role, node.anchor, node.relation) == ("situational", "c2", "next_to")
    assert node.evidence["objects"] == ("M", "M", "M")
    assert node.domain("shape").value == "triangle"
    assert node.pose is None
    assert ("c2", "c4", "relation:c2-next_to-c4") in model.graph.edges(keys=True)


def test_a_relation_missing_in_one_demonstration_gives_no_group():
    model = learned(demo(0), demo(1, with_marker=False), demo(2))
    assert model.groups == ["c1", "c2", "c3"]


def test_several_matches_take_the_nearest_and_keep_the_others_as_evidence():
    model = learned(demo(0, second_marker=True), demo(1), demo(2))
    node = model.group("c4")
    # N is 0.005 m away, M 0.015 m: N is nearer in demonstration 1.
    assert node.evidence["objects"] == ("N", "M", "M")
    assert node.evidence["alternatives"] == (("M",), (), ())


def test_has_relation_for_an_object_on_the_reference():
    demos = []
    for i in range(3):
        plate = toy("PL", 0.6, 0.2, color="white", shape="disc", size=0.2,
                    extent=(0.2, 0.2, 0.02), z=0.01)
        fruit = toy("F", 0.6, 0.2, color=["red", "green", "blue"][i], shape="sphere",
                    size=0.05, z=0.02 + 0.025)
        pick = toy("P", 0.3, -0.2, color="red", shape="cube", size=0.04)
        objects = [pick, plate, fruit]
        frames = pick_and_place(objects, "P", "PL")
        demos.append(frames)
    model = learn(demonstrations_from_dict(demonstrations(*demos)))
    relations = {(model.group(g).anchor, model.group(g).relation) for g in model.groups
                 if model.group(g).role == "situational"}
    assert relations == {("c3", "has")}


def test_agreement_never_fills_in_a_next_to_neighbour_beyond_its_noise_allowance():
    """In demonstration 2 the marker, a triangle toy like the others' markers, stands
    within the agreement's reach for "on" and "has" (7.2 cm, under 8 cm) but not next to
    the pick (beyond 5 cm plus the 1.5 cm noise margin): noise does not carry an object
    that far, and clutter lands there by chance, so no group is made."""
    model = learned(demo(0), demo(1, marker_gap=0.072), demo(2))
    assert model.groups == ["c1", "c2", "c3"]
    assert learned(demo(0), demo(1), demo(2)).groups == ["c1", "c2", "c3", "c4"]


def fruit(oid, x, y, instance, color, extent, z=None):
    """A fruit of ``extent`` (x, y, z) standing at (x, y), its bottom at z - height / 2."""
    return toy(oid, x, y, color=color, shape="round", size=extent[1], extent=extent,
               z=extent[2] / 2 + 0.005 if z is None else z, category="fruit", instance=instance)


def container(oid, x, y, instance, color, extent):
    return toy(oid, x, y, color=color, shape=instance, size=extent[0], extent=extent,
               z=extent[2] / 2, category="container", instance=instance)


APPLE = (0.07, 0.07, 0.07)
# The plate's kind of fruit, changing between demonstrations (so its neighbour in the box is
# linked to the plate's fruit by a value no coincidence explains); a banana is narrow.
KINDS = (("banana", "yellow", (0.03, 0.12, 0.03)), ("pear", "green", (0.05, 0.05, 0.06)),
         ("plum", "purple", (0.04, 0.04, 0.04)))


def serving(kind, gap=0.015, toys=0, neighbour=None, nearer=None, by_plate=False, boxed=True):
    """Serving: the apple in the box next to a fruit of ``kind`` goes onto the plate beside
    the plate's fruit of that kind. ``gap``: between the apple and its neighbour in the box;
    ``toys`` stand far from both; ``neighbour``: attributes of the neighbour, if not that
    fruit's; ``nearer``: the kind of another fruit in the box, 5 mm from the apple's other
    side; ``by_plate``: a fruit of ``kind`` also stands 1 cm beside the plate; ``boxed``
    false: the box's fruits lie loose on the table, no box (so "next to" alone links the
    apple's neighbour to the plate's fruit, with no container mate to give way to)."""
    instance, color, extent = kind
    beside = fruit("K", 0.4 - APPLE[0] / 2 - gap - extent[0] / 2, -0.2, instance, color, extent)
    beside["attributes"].update(neighbour or {})
    box = [container("B", 0.4, -0.2, "box", "light-brown", (0.30, 0.20, 0.06))] if boxed else []
    objects = [*box, fruit("A", 0.4, -0.2, "apple", "red", APPLE), beside,
               *([] if nearer is None else
                 [fruit("N", 0.4 + APPLE[0] / 2 + 0.005 + nearer[2][0] / 2, -0.2, *nearer)]),
               container("PL", 0.7, 0.2, "plate", "green", (0.22, 0.22, 0.02)),
               fruit("F", 0.7 - APPLE[0] / 2 - extent[0] / 2, 0.2, instance, color, extent,
                     z=0.02 + extent[2] / 2)]
    objects += [toy(f"T{k}", 0.1 + 0.1 * k, 0.4, color="blue", shape="cube", size=0.04)
                for k in range(toys)]
    if by_plate:
        objects.append(fruit("G", 0.7 + 0.11 + 0.01 + extent[0] / 2, 0.2, instance, color, extent))
    return pick_and_place(objects, "A", "PL")


def serving_scene():
    """Two boxes with an apple each: only b0's apple stands next to a banana, the plate's."""
    banana = KINDS[0][2]
    return scene_of(
        container("b0", 0.3, -0.2, "box", "light-brown", (0.30, 0.20, 0.06)),
        fruit("b0-apple", 0.3, -0.2, "apple", "red", APPLE),
        fruit("b0-banana", 0.3 - 0.035 - 0.015 - 0.015, -0.2, "banana", "yellow", banana),
        container("b1", 0.3, 0.2, "box", "light-brown", (0.30, 0.20, 0.06)),
        fruit("b1-apple", 0.3, 0.2, "apple", "red", APPLE),
        fruit("b1-pear", 0.3 - 0.035 - 0.015 - 0.025, 0.2, "pear", "green", KINDS[1][2]),
        container("plate", 0.7, 0.3, "plate", "green", (0.22, 0.22, 0.02)),
        fruit("plate-banana", 0.65, 0.3, "banana", "yellow", banana, z=0.035))


def picked(model, scene):
    return sorted({s.assignment["c2"] for s in enumerate_groupings(model, scene)})


def loose(*args, **kwargs):
    """:func:`serving` with the box's fruits loose on the table: "next to" on its own."""
    return serving(*args, boxed=False, **kwargs)


CLOSER = loose(KINDS[0], gap=0.015 - 0.016)  # the banana recorded 16 mm closer


@pytest.mark.parametrize("demos", [
    (CLOSER, loose(KINDS[1]), loose(KINDS[2])),
    (loose(KINDS[0]), loose(KINDS[1]), loose(KINDS[2]), CLOSER),
], ids=["one-of-three", "three-and-one"])
def test_a_neighbour_recorded_into_the_picked_fruit_keeps_the_next_to_group(demos):
    """Issue 28: the banana recorded 16 mm closer to the apple in one demonstration, its
    centre within the noise allowance (3 x sensor_noise) of the apple's footprint. It is
    still the apple's neighbour, not in it, so the "next to" group stays and the test
    scene's only grouping takes the apple beside a banana, the plate's kind; without that
    group either box's apple was taken."""
    model = learned(*demos)
    nodes = {(model.group(g).anchor, model.group(g).relation): model.group(g)
             for g in model.groups if model.group(g).role == "situational"}
    assert set(nodes) == {("c2", "next_to"), ("c3", "has")}
    assert set(nodes["c2", "next_to"].evidence["objects"]) == {"K"}
    assert [s.assignment for s in enumerate_groupings(model, serving_scene())] == [
        {"c2": "b0-apple", "c3": "plate", "c4": "b0-banana", "c5": "plate-banana"}]


def test_agreement_fills_in_a_neighbour_noise_recorded_inside_the_reference():
    """The banana's centre recorded 35 mm nearer, inside the apple's footprint: it is in the
    apple, not next to it, in that demonstration. The other two show a fruit next to the
    apple, so the banana, a fruit too and within the relation's noise allowance, is taken
    by their agreement, and marked adopted. A neighbour there of none of their values (a
    kitchen tool in the apple's place) is not taken: no "next to" group is made."""
    inside = 0.015 - 0.035
    model = learned(loose(KINDS[0], gap=inside), loose(KINDS[1]), loose(KINDS[2]))
    [node] = [model.group(g) for g in model.groups if model.group(g).relation == "next_to"]
    assert node.evidence["objects"] == ("K", "K", "K")
    assert node.evidence["adopted"] == (True, False, False)
    assert picked(model, serving_scene()) == ["b0-apple"]
    tool = loose(KINDS[0], gap=inside,
                   neighbour={"category": "kitchen", "instance": "knife", "color": "grey",
                              "shape": "blade"})
    model = learned(tool, loose(KINDS[1]), loose(KINDS[2]))
    assert "next_to" not in {model.group(g).relation for g in model.groups}


def test_a_doubtful_next_to_group_records_its_chance():
    """The neighbours share only being fruit, which the plate's fruit is too: in each
    demonstration 2 of the 4 objects no group refers to (the neighbour, the plate's fruit
    and two toys) are fruit, and one stood next to the apple, so random objects show it
    with chance (2/4)^3, times the 4 discrete attributes searched. That is
    above situational_chance, and the group is kept only because its kind is the plate
    fruit's, changing between demonstrations. "On" and "has" have no chance test."""
    demos = demonstrations_from_dict(demonstrations(*(loose(kind, toys=2) for kind in KINDS)))
    config = LearningConfig()
    kept = [reduce_demonstration(d, i, config) for i, d in enumerate(demos.demonstrations)]
    found = find_situational_groups(demos, group_keyframes(demos, kept, config), config)
    chances = {g.relation: g.chance for g in found}
    assert set(chances) == {"next_to", "has"} and chances["has"] is None
    assert chances["next_to"] == pytest.approx(4 * (2 / 4) ** 3)
    assert chances["next_to"] > config.situational_chance


def test_a_doubtful_neighbour_is_the_one_linked_to_the_plate_fruit_not_the_nearest():
    """Beside the apple, 5 mm away, a fruit of another kind than the plate's; 15 mm away on
    the other side, one of the plate's kind. Being a fruit is no evidence (the plate's fruit
    is one too, and two neighbours drawn from a scene of fruit are fruit by chance), so the
    group stands only by its link to the plate's fruit: the neighbour of the plate's kind is
    chosen, though not the nearest, and the test scene's only grouping takes the apple
    beside a banana. Judged by the nearest neighbour alone, the group was clutter and either
    box's apple was taken."""
    others = (KINDS[1], KINDS[2], KINDS[0])  # never the plate's kind
    model = learned(*(loose(kind, nearer=other) for kind, other in zip(KINDS, others)))
    [node] = [model.group(g) for g in model.groups if model.group(g).relation == "next_to"]
    assert node.evidence["objects"] == ("K", "K", "K")
    assert node.evidence["alternatives"] == (("N",), ("N",), ("N",))
    assert len(enumerate_groupings(model, serving_scene())) == 1
    assert picked(model, serving_scene()) == ["b0-apple"]


def test_agreement_never_takes_the_plates_fruit_as_its_neighbour():
    """Two demonstrations of three show a fruit of the plate's kind beside the plate; in
    the other, the only fruit within the plate's reach is the one on it. That one is in a
    relation every demonstration shows ("has"), put there, not recorded there by noise, so
    it is not taken as the plate's neighbour: no "next to" group for the plate."""
    model = learned(loose(KINDS[0]), loose(KINDS[1], by_plate=True),
                    loose(KINDS[2], by_plate=True))
    relations = {(model.group(g).anchor, model.group(g).relation) for g in model.groups
                 if model.group(g).role == "situational"}
    assert relations == {("c2", "next_to"), ("c3", "has")}


def situational(model):
    """The model's situational groups by (anchor, relation)."""
    return {(model.group(g).anchor, model.group(g).relation): g for g in model.groups
            if model.group(g).role == "situational"}


def apart_scene():
    """Box b0's banana, the plate's kind, lies at the far end from its apple, 8 cm off; box
    b1 holds an apple beside a pear."""
    banana = KINDS[0][2]
    return scene_of(
        container("b0", 0.3, -0.2, "box", "light-brown", (0.30, 0.20, 0.06)),
        fruit("b0-apple", 0.3, -0.2, "apple", "red", APPLE),
        fruit("b0-banana", 0.3 + 0.035 + 0.08 + 0.015, -0.2, "banana", "yellow", banana),
        container("b1", 0.3, 0.2, "box", "light-brown", (0.30, 0.20, 0.06)),
        fruit("b1-apple", 0.3, 0.2, "apple", "red", APPLE),
        fruit("b1-pear", 0.3 - 0.035 - 0.015 - 0.025, 0.2, "pear", "green", KINDS[1][2]),
        container("plate", 0.7, 0.3, "plate", "green", (0.22, 0.22, 0.02)),
        fruit("plate-banana", 0.65, 0.3, "banana", "yellow", banana, z=0.035))


def test_the_other_fruit_in_the_picked_ones_box_is_its_container_mate_not_its_neighbour():
    """The box's other fruit, of the plate's kind, stands beside the apple in every
    demonstration: it is the apple's neighbour and its container mate. The mate (in c4's
    box, linked to the plate's fruit by their kind) is kept and the neighbour gives way,
    since serving needs a box holding the plate's kind wherever in it: the apple of a box
    whose banana lies at its far end is taken, not the apple beside a pear. Learned from
    the same fruits loose on the table, "next to" is all there is and takes neither."""
    model = learned(*(serving(kind) for kind in KINDS))
    groups = situational(model)
    assert set(groups) == {("c2", "on"), ("c4", "has"), ("c3", "has")}
    assert groups["c4", "has"] == "c5"
    assert model.group("c5").evidence["objects"] == ("K", "K", "K")
    assert ("c4", "c5", "relation:c4-has-c5") in model.graph.edges(keys=True)
    assert picked(model, serving_scene()) == ["b0-apple"]
    assert picked(model, apart_scene()) == ["b0-apple"]
    assert picked(learned(*(loose(kind) for kind in KINDS)), apart_scene()) == []


def test_the_container_mate_is_the_one_linked_to_the_plate_fruit_not_the_nearest():
    """The plate's kind lies 8 cm from the apple at the box's end, and a fruit of another
    kind 5 mm beside it. Being a fruit is chance (three of the four objects no group
    refers to are), so no "next to" group stands (the neighbour's kind is never the plate
    fruit's), and the container mate stands only by its link: the fruit of the plate's
    kind is taken, not the nearest."""
    others = (KINDS[1], KINDS[2], KINDS[0])  # never the plate's kind
    model = learned(*(serving(kind, gap=0.08, nearer=other) for kind, other in zip(KINDS, others)))
    groups = situational(model)
    assert set(groups) == {("c2", "on"), ("c4", "has"), ("c3", "has")}
    mate = model.group(groups["c4", "has"])
    assert mate.evidence["objects"] == ("K", "K", "K")
    assert mate.evidence["alternatives"] == (("N",), ("N",), ("N",))
    assert groups["c4", "has"] in model.doubtful  # a shared value chance explains
    assert picked(model, apart_scene()) == ["b0-apple"]
    assert picked(model, serving_scene()) == ["b0-apple"]


def test_a_container_holding_nothing_of_the_plates_kind_adds_no_mate():
    """The box's other fruit is never of the plate's kind, and nothing else links it: the
    box's contents are clutter, no mate is learned, and either box's apple will do."""
    others = (KINDS[1], KINDS[2], KINDS[0])
    model = learned(*(serving(kind, neighbour={"instance": other[0], "color": other[1]})
                      for kind, other in zip(KINDS, others)))
    assert set(situational(model)) == {("c2", "on"), ("c3", "has")}
    assert picked(model, serving_scene()) == ["b0-apple", "b1-apple"]
