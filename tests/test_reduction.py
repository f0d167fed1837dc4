"""kfsem_csp.learn.reduction: grasp state, keyframe reduction (Eq. 8), reference objects (Algorithm 1)."""

import copy

import numpy as np
from builders import demonstrations, keyframe, moved, pick_and_place, put_beside, sorting_objects, toy

from kfsem_csp import LearningConfig, demonstrations_from_dict
from kfsem_csp.learn.reduction import grasp_states, reduce_demonstration

CONFIG = LearningConfig()


def load_one(frames):
    return demonstrations_from_dict(demonstrations(frames)).demonstrations[0]


def scene_objects():
    return [toy("A", 0.4, -0.2, color="red", shape="cube", size=0.04),
            toy("B", 0.5, 0.2, color="red", shape="cylinder", size=0.03)]


def jitter(frames, seed=0):
    """Millimetre noise on every pose, as motion capture gives."""
    rng = np.random.default_rng(seed)
    frames = copy.deepcopy(frames)
    for frame in frames:
        for obj in frame["objects"] + [{"pose": frame["end_effector"]}]:
            for axis in "xyz":
                obj["pose"]["position"][axis] += float(rng.normal(0, 0.001))
    return frames


def test_grasp_state_is_derived_from_the_gripper():
    demo = load_one(pick_and_place(scene_objects(), "A", "B", extra=1))
    states = grasp_states(demo, CONFIG)
    assert states.tolist() == [[False, False], [True, False], [True, False], [False, False]]


def test_no_object_within_the_grasp_radius_means_nothing_held():
    frames = [keyframe((0.3, 0, 0.4), "open", scene_objects()),
              keyframe((0.0, 0.0, 0.5), "closed", scene_objects())]
    assert not grasp_states(load_one(frames), CONFIG).any()


def fruit_in_a_box():
    """A small fruit in a box whose centre is a little nearer the closing hand than the
    fruit's own: only the fruit goes where the hand goes."""
    box = {**toy("BOX", 0.5, 0.0, color="brown", shape="box", size=0.08),
           "extent": {"x": 0.2, "y": 0.15, "z": 0.08}}
    fruit = toy("F", 0.5, 0.0, z=0.025, color="yellow", shape="sphere", size=0.05)
    return [box, fruit]


def test_the_grasped_object_is_the_one_that_moves_with_the_hand():
    objects = fruit_in_a_box()
    hand = (0.5, 0.0, 0.045)  # 2 cm above the fruit's centre, 0.5 cm from the box's
    carried = moved(objects, "F", 0.9, 0.3, 0.025)
    frames = [keyframe((0.3, 0.0, 0.4), "open", objects), keyframe(hand, "closed", objects),
              keyframe((0.9, 0.3, 0.045), "open", carried)]
    assert grasp_states(load_one(frames), CONFIG)[1].tolist() == [False, True]
    # a hand that closes and opens in place: the nearest, as before
    still = [keyframe((0.3, 0.0, 0.4), "open", objects), keyframe(hand, "closed", objects),
             keyframe(hand, "open", objects)]
    assert grasp_states(load_one(still), CONFIG)[1].tolist() == [True, False]


def test_explicit_held_wins_over_the_gripper():
    frames = pick_and_place(scene_objects(), "A", "B")
    for frame in frames:
        for obj in frame["objects"]:
            obj["held"] = False
    frames[1]["objects"][1]["held"] = True  # the file says B is held, whatever the gripper
    demo = load_one(frames)
    assert grasp_states(demo, CONFIG)[1].tolist() == [False, True]


def test_task_unimportant_keyframes_are_dropped_despite_pose_noise():
    demo = load_one(jitter(pick_and_place(scene_objects(), "A", "B", extra=3)))
    kept = reduce_demonstration(demo, 0, CONFIG)
    assert [k.keyframe for k in kept] == [0, 1, 5]
    assert [k.action for k in kept] == ["initial", "grasp", "release"]
    assert (kept[1].reference, kept[1].relation) == ("A", "grasped")
    assert (kept[2].actor, kept[2].reference, kept[2].relation) == ("A", "B", "on")


def test_release_next_to_an_object_and_onto_nothing():
    objects = scene_objects()
    frames = [keyframe((0.3, 0, 0.4), "open", objects),
              keyframe((0.4, -0.2, 0.03), "closed", objects),
              keyframe((0.45, 0.2, 0.03), "open", moved(objects, "A", 0.45, 0.2, 0.02))]
    kept = reduce_demonstration(load_one(frames), 0, CONFIG)
    assert (kept[2].reference, kept[2].relation) == ("B", "next_to")
    frames[2] = keyframe((0.0, 0.6, 0.03), "open", moved(objects, "A", 0.0, 0.6, 0.02))
    kept = reduce_demonstration(load_one(frames), 0, CONFIG)
    assert (kept[2].reference, kept[2].relation) == (None, "base")
    assert "away from every object" in kept[2].describe()


def test_on_top_wins_over_next_to():
    objects = scene_objects() + [toy("C", 0.5, 0.25, color="blue", shape="cube", size=0.03)]
    frames = pick_and_place(objects, "A", "B")
    kept = reduce_demonstration(load_one(frames), 0, CONFIG)
    assert (kept[2].reference, kept[2].relation) == ("B", "on")


def test_attribute_change_is_kept_with_the_changed_object_as_reference():
    objects = scene_objects()
    filled = copy.deepcopy(objects)
    filled[1]["attributes"]["color"] = "blue"
    frames = [keyframe((0.3, 0, 0.4), "open", objects),
              keyframe((0.3, 0, 0.4), "open", objects),
              keyframe((0.5, 0.2, 0.1), "open", filled)]
    kept = reduce_demonstration(load_one(frames), 0, CONFIG)
    assert [(k.keyframe, k.action, k.reference) for k in kept] == [
        (0, "initial", None), (2, "change", "B")]
    assert kept[1].changed_attributes == ("color",)


def test_continuous_change_below_tolerance_is_noise():
    objects = scene_objects()
    noisy = copy.deepcopy(objects)
    noisy[0]["attributes"]["size"] += CONFIG.continuous_change_tolerance / 2
    frames = [keyframe((0.3, 0, 0.4), "open", objects), keyframe((0.3, 0, 0.4), "open", noisy)]
    assert len(reduce_demonstration(load_one(frames), 0, CONFIG)) == 1
    noisy[0]["attributes"]["size"] += CONFIG.continuous_change_tolerance * 2
    frames[1] = keyframe((0.3, 0, 0.4), "open", noisy)
    assert len(reduce_demonstration(load_one(frames), 0, CONFIG)) == 2


def test_reference_does_not_depend_on_object_order_in_the_file():
    frames = pick_and_place(scene_objects(), "A", "B")
    reversed_frames = copy.deepcopy(frames)
    for frame in reversed_frames:
        frame["objects"].reverse()
    assert (reduce_demonstration(load_one(frames), 0, CONFIG)
            == reduce_demonstration(load_one(reversed_frames), 0, CONFIG))


def test_a_release_whose_contact_noise_hid_is_on_the_area_below_not_next_to_its_neighbour():
    # 3 cm too high: beyond "on"'s allowance (1 cm + 3 x 5 mm), still over the area
    kept = reduce_demonstration(load_one(put_beside(sorting_objects(), 0.02, 0.03)), 0, CONFIG)
    assert (kept[2].reference, kept[2].relation, kept[2].guess) == ("R", "on", "below")
    paper = reduce_demonstration(load_one(put_beside(sorting_objects(), 0.02, 0.03)), 0,
                                 LearningConfig.paper())
    assert (paper[2].reference, paper[2].relation, paper[2].guess) == ("M", "next_to", "")
    seen = reduce_demonstration(load_one(put_beside(sorting_objects(), 0.02, 0.0)), 0, CONFIG)
    assert (seen[2].reference, seen[2].relation, seen[2].guess) == ("R", "on", "")


def test_a_cube_recorded_off_the_tower_lands_on_the_cube_nearest_below_it():
    tower = [toy("O3", 0.5, 0.0, color="red", shape="cube", size=0.06),
             toy("O1", 0.5, 0.0, color="red", shape="cube", size=0.04, z=0.08),
             toy("O2", 0.3, -0.3, color="red", shape="cube", size=0.03)]
    # 4 cm off O1's centre (its edge is 2 cm out, "on" allows 1.5 cm more), 8 mm too high
    frames = [keyframe((0.3, 0, 0.4), "open", tower),
              keyframe((0.3, -0.3, 0.03), "closed", tower),
              keyframe((0.5, 0.04, 0.14), "open", moved(tower, "O2", 0.5, 0.04, 0.123))]
    kept = reduce_demonstration(load_one(frames), 0, CONFIG)
    assert (kept[2].reference, kept[2].relation, kept[2].guess) == ("O1", "on", "below")
