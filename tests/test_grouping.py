"""kfsem_csp.learn.grouping: grouping kept keyframes (Eq. 9) and averaging their relative poses."""

import numpy as np
import pytest
from builders import (
    demonstrations,
    keyframe,
    moved,
    pick_and_place,
    put_beside,
    sorting_objects,
    stacking_document,
    toy,
)
from scipy.spatial.transform import Rotation

from kfsem_csp import InconsistentDemonstrationsError, LearningConfig, demonstrations_from_dict, learn
from kfsem_csp.learn.grouping import group_keyframes
from kfsem_csp.learn.reduction import reduce_demonstration


def grouped(document):
    demos = demonstrations_from_dict(document)
    kept = [reduce_demonstration(d, i, LearningConfig()) for i, d in enumerate(demos.demonstrations)]
    return group_keyframes(demos, kept)


def test_groups_by_kept_index_with_names_from_c1():
    groups = grouped(stacking_document())
    assert [g.name for g in groups] == ["c1", "c2", "c3"]
    assert [g.action for g in groups] == ["initial", "grasp", "release"]
    assert groups[2].references == ("B", "B", "B")
    assert [m.keyframe for m in groups[2].members] == [2, 3, 4]


def test_different_kept_counts_list_each_demonstration_and_what_it_did():
    document = stacking_document()
    objects = document["demonstrations"][0]["keyframes"][0]["objects"]
    document["demonstrations"][1]["keyframes"] = [keyframe((0.3, 0, 0.4), "open", objects)]
    with pytest.raises(InconsistentDemonstrationsError) as error:
        grouped(document)
    message = str(error.value)
    assert "demonstration 'demo 1': 3 kept of 3 recorded" in message
    assert "demonstration 'demo 2': 1 kept of 1 recorded" in message
    assert "keyframe 2: grasped A" in message
    assert "keyframe 3: released A on B" in message
    assert "Redo the demonstration" in message


def test_a_group_must_play_one_role():
    document = stacking_document()
    objects = document["demonstrations"][2]["keyframes"][0]["objects"]
    # demonstration 3 releases the cube onto nothing instead of onto the cylinder
    document["demonstrations"][2]["keyframes"][-1] = keyframe(
        (0.0, 0.6, 0.03), "open", moved(objects, "A", 0.0, 0.6, 0.02))
    with pytest.raises(InconsistentDemonstrationsError, match="group c3 does not play one role"):
        grouped(document)


def test_relative_pose_is_averaged_in_the_reference_frame():
    demos = []
    for i, yaw in enumerate([-6.0, 0.0, 6.0]):
        objects = [toy("A", 0.3 + 0.1 * i, -0.2, color="red", shape="cube", size=0.04),
                   toy("B", 0.5, 0.1 * i, color="red", shape="cylinder", size=0.03)]
        frames = pick_and_place(objects, "A", "B")
        hand = Rotation.from_euler("z", yaw, degrees=True) * Rotation.from_quat([1, 0, 0, 0])
        frames[1]["end_effector"]["orientation"] = dict(zip("xyzw", hand.as_quat().tolist()))
        frames[1]["end_effector"]["position"]["x"] += 0.002 * (i - 1)
        demos.append(frames)
    group = grouped(demonstrations(*demos))[1]
    assert group.frame == "object"
    assert group.pose["position"] == pytest.approx([0.0, 0.0, 0.01], abs=1e-12)
    mean = Rotation.from_quat(group.pose["orientation"])
    assert mean.approx_equal(Rotation.from_quat([1, 0, 0, 0]), atol=1e-9)
    assert group.pose["angular_std_deg"] == pytest.approx(np.sqrt(72 / 3))
    assert group.pose["position_std"][0] == pytest.approx(np.std([-0.002, 0, 0.002]))


def test_base_frame_group_keeps_the_absolute_pose():
    demos = []
    for i in range(3):
        objects = [toy("A", 0.4, -0.2 + 0.01 * i, color="red", shape="cube", size=0.04)]
        frames = [keyframe((0.3, 0, 0.4), "open", objects),
                  keyframe((0.4, -0.2 + 0.01 * i, 0.03), "closed", objects),
                  keyframe((0.0, 0.6, 0.03), "open", moved(objects, "A", 0.0, 0.6, 0.02))]
        demos.append(frames)
    model = learn(demonstrations_from_dict(demonstrations(*demos)))
    node = model.group("c3")
    assert node.frame == "base"
    assert node.pose.position == pytest.approx([0.0, 0.6, 0.03])
    assert "c3" not in model.object_groups


def test_the_others_agreement_overrules_a_support_below_that_noise_made_the_neighbour():
    """Three releases beside M on the area R; noise lifts the third 3 cm, so that M, 1 cm
    away, is the nearest top under it: the two contacts seen put it on the area."""
    document = demonstrations(put_beside(sorting_objects(), 0.01, 0.0),
                              put_beside(sorting_objects(), 0.01, 0.0),
                              put_beside(sorting_objects(), 0.01, 0.03))
    demos = demonstrations_from_dict(document)
    third = reduce_demonstration(demos.demonstrations[2], 2, LearningConfig())
    assert (third[2].reference, third[2].guess) == ("M", "below")
    model = learn(demos)
    release = model.group("c3")
    assert release.evidence["objects"] == ("R", "R", "R")
    assert release.evidence["overruled"] == (None, None, ("on", "M"))


def test_a_release_on_its_neighbour_only_within_the_noise_margin_goes_on_what_the_others_were_put_on():
    """Two toys put on the area R beside M; the third recorded on M, 3 cm off M's centre
    (its edge is 2 cm out): on it only within the noise margin, and M is unlike the areas."""
    objects = sorting_objects()
    on_m = [keyframe((0.3, 0, 0.4), "open", objects),
            keyframe((0.3, -0.3, 0.03), "closed", objects),
            keyframe((0.48, 0.0, 0.08), "open", moved(objects, "S", 0.48, 0.0, 0.06))]
    document = demonstrations(put_beside(objects, 0.01, 0.0), put_beside(objects, 0.01, 0.0), on_m)
    demos = demonstrations_from_dict(document)
    third = reduce_demonstration(demos.demonstrations[2], 2, LearningConfig())
    assert (third[2].reference, third[2].relation, third[2].guess) == ("M", "on", "margin")
    release = learn(demos).group("c3")
    assert release.evidence["objects"] == ("R", "R", "R")
    assert release.evidence["overruled"] == (None, None, ("on", "M"))


def test_a_release_within_the_noise_margin_keeps_a_support_unlike_the_others_in_one_value():
    """A cube put on a cube, the third time recorded 2.5 cm off its centre; the others'
    supports were both foam, the third's is wooden, and a foam cube stands beside it: one
    value in three the others happen to share does not overrule it."""
    demos = []
    for k, (instance, color) in enumerate((("foam", "red"), ("foam", "blue"), ("wooden", "green"))):
        objects = [toy("A", 0.3, -0.3, color="yellow", shape="cube", size=0.03),
                   toy("B", 0.5, 0.0, color=color, shape="cube", size=0.04, instance=instance),
                   toy("D", 0.5, 0.07, color="white", shape="cube", size=0.04, instance="foam")]
        if k < 2:
            demos.append(pick_and_place(objects, "A", "B"))
            continue
        demos.append([keyframe((0.3, 0, 0.4), "open", objects),
                      keyframe((0.3, -0.3, 0.03), "closed", objects),
                      keyframe((0.5, 0.025, 0.08), "open", moved(objects, "A", 0.5, 0.025, 0.055))])
    parsed = demonstrations_from_dict(demonstrations(*demos))
    third = reduce_demonstration(parsed.demonstrations[2], 2, LearningConfig())
    assert (third[2].reference, third[2].guess) == ("B", "margin")
    release = learn(parsed).group("c3")
    assert release.evidence["objects"] == ("B", "B", "B")
    assert "overruled" not in release.evidence


def test_a_value_the_others_support_lacks_is_not_one_they_share():
    """The share of the others' shared values an object holds counts only values they have:
    an area recorded without an instance does not make every area miss one."""
    from kfsem_csp.learn.grouping import _shared_held

    bare = sorting_objects()
    del bare[0]["attributes"]["instance"]
    demos = demonstrations_from_dict(demonstrations(put_beside(bare, 0.01, 0.0),
                                                    put_beside(sorting_objects(), 0.01, 0.0)))
    first, second = (reduce_demonstration(d, i, LearningConfig())[2]
                     for i, d in enumerate(demos.demonstrations))
    held = _shared_held(demos, second, [first])
    ids = demos.demonstrations[1].object_ids
    assert held(ids.index("R")) == 1.0  # category, colour, shape: all three
    assert held(ids.index("M")) == 0.0
