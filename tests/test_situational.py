"""kfsem_csp.learn.situational: situational objects from the first keyframe (section 3.5)."""

from builders import demonstrations, pick_and_place, toy

from kfsem_csp import demonstrations_from_dict, learn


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


def test_agreement_never_fills_in_a_missing_next_to_neighbour():
    """In demonstration 2 the marker stands within the agreement's reach (7.2 cm, under
    8 cm) but not next to the pick (beyond 5 cm plus the 1.5 cm noise margin). "On" and
    "has" are filled in by the other demonstrations' agreement; "next to" is not, since
    it is where clutter lands by chance."""
    model = learned(demo(0), demo(1, marker_gap=0.072), demo(2))
    assert model.groups == ["c1", "c2", "c3"]
    assert learned(demo(0), demo(1), demo(2)).groups == ["c1", "c2", "c3", "c4"]
