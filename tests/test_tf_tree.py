"""TF as tf2 looks it up (issue 27, item 7; item 5's relative times).

A ``/tf`` transform between two of its stamps is interpolated (translation linearly, rotation
by slerp), a lookup outside its stamps or across a gap wider than ``tf_max_gap`` is refused,
``/tf_static`` holds at every time, and keyframes stay within what every transform covers.
Every time in an error is in seconds after the bag's start: the bags here start at an
epoch-size stamp, so an absolute time would show as a ten-digit number. The bags are written
with rosbags' writers (``test_bags.BagWriter``).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rosbags")

from scipy.spatial.transform import Rotation  # noqa: E402
from test_bags import SECOND, BagWriter, Pose, bag_path, close, pose, raw  # noqa: E402

from kfsem_csp import InputFormatError  # noqa: E402
from kfsem_csp.cli import main  # noqa: E402
from kfsem_csp.io.bags import demonstration_from_bag, scene_document_from_bag  # noqa: E402

T0 = 1_734_000_000 * SECOND  # the bags' start: an epoch-size stamp
MS = SECOND // 1000
CUBE = {"cube": {"attributes": {"color": "red"}}}


def no_epoch_time(message: str) -> bool:
    """Whether ``message`` prints no absolute (epoch-size) time."""
    return re.search(r"\d{7,}", message) is None


def two_stamp_bag(path: Path, gap: int, *, static_later: bool = False) -> None:
    """cube under 'mocap' (static, world -> mocap) at T0 and T0 + gap: from x = 0, yaw 0 to
    x = 0.2, yaw pi/2."""
    with BagWriter(path, "mcap") as bag:
        bag.tf(T0, [("mocap", "cube", pose(0.0, 0.0, 0.0))])
        bag.tf(T0 + gap, [("mocap", "cube", pose(0.2, 0.4, 0.0, math.pi / 2))])
        # a static edge holds at any time, even stamped after every lookup
        bag.tf(T0 + (2 * gap if static_later else 0),
               [("world", "mocap", pose(1.0, 0.0, 0.5))], static=True)


def cube_at(path: Path, time: float, **fields: Any) -> Pose:
    scene = scene_document_from_bag(path, base_frame="world", time=time, attributes=CUBE,
                                    **fields)
    (cube,) = scene["objects"]
    return raw(cube["pose"])


def test_halfway_between_two_stamps_is_interpolated_linearly_and_by_slerp(
        tmp_path: Path) -> None:
    path = tmp_path / "two.mcap"
    two_stamp_bag(path, 200 * MS, static_later=True)
    halfway = cube_at(path, 0.1)
    assert close({"position": dict(zip("xyz", halfway[0])),
                  "orientation": dict(zip("xyzw", halfway[1]))},
                 pose(1.1, 0.2, 0.5, math.pi / 4), 1e-12)
    quarter = cube_at(path, 0.05)
    assert quarter[0] == pytest.approx((1.05, 0.1, 0.5), abs=1e-12)
    turned = Rotation.from_quat(quarter[1]).as_euler("xyz")
    assert turned == pytest.approx([0.0, 0.0, math.pi / 8], abs=1e-12)
    # at a stamp, the transform as recorded (composed with the static edge only)
    assert cube_at(path, 0.0) == ((1.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))


def test_a_gap_wider_than_tf_max_gap_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "gap.mcap"
    two_stamp_bag(path, 800 * MS)
    with pytest.raises(InputFormatError) as refused:
        cube_at(path, 0.4)  # the default tf_max_gap is 0.5 s
    message = str(refused.value)
    assert ("the transform from frame 'mocap' to frame 'cube' is looked up at 0.400 s after "
            "the bag's start, between its stamps at 0.000 and 0.800 s, which are 0.800 s "
            "apart: more than tf_max_gap (0.5 s)") in message
    assert no_epoch_time(message)
    assert cube_at(path, 0.4, tf_max_gap=1.0)[0] == pytest.approx((1.1, 0.2, 0.5), abs=1e-12)


def test_kfsem_import_bag_names_tf_max_gap_as_its_flag(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "gap.mcap"
    two_stamp_bag(path, 800 * MS)
    sidecar = tmp_path / "cube.json"
    sidecar.write_text(json.dumps(CUBE), encoding="utf-8")
    scene = ["import-bag", str(path), "--scene", "--time", "0.4", "--base-frame", "world",
             "--attributes", str(sidecar)]
    assert main([*scene, "-o", str(tmp_path / "refused.json")]) == 2
    err = capsys.readouterr().err
    assert "more than --tf-max-gap (0.5 s). Record it without the gap, or raise --tf-max-gap" \
        in err and "tf_max_gap" not in err
    assert main([*scene, "-o", str(tmp_path / "scene.json"), "--tf-max-gap", "1"]) == 0


def chain_demo(path: Path, *, mark_at: int, gripper_until: int = 4) -> None:
    """world -> tool at T0 + 0..4 s, cube static; a keyframe mark and the gripper (Bool)."""
    with BagWriter(path, "mcap") as bag:
        bag.tf(T0, [("world", "cube", pose(0.5, 0.5, 0.02))], static=True)
        for k in range(5):
            bag.tf(T0 + k * SECOND // 4, [("world", "tool", pose(0.1 * k, 0.0, 0.3))])
        for k in range(gripper_until + 1):
            bag.boolean(T0 + k * SECOND // 4, k == gripper_until)
        bag.mark(T0 + mark_at)


DEMO = {"base_frame": "world", "tool_frame": "tool", "gripper_topic": "/gripper",
        "attributes": CUBE}


def test_a_lookup_past_the_last_stamp_is_refused_not_extrapolated(tmp_path: Path) -> None:
    path = tmp_path / "late.mcap"
    chain_demo(path, mark_at=SECOND + 100 * MS)
    with pytest.raises(InputFormatError) as refused:
        demonstration_from_bag(path, keyframes="topic", keyframe_topic="/keyframe", **DEMO)
    message = str(refused.value)
    assert ("the transform from frame 'world' to frame 'tool' is looked up at 1.100 s after "
            "the bag's start, after its last stamp: its stamps run from 0.000 to 1.000 s. "
            "tf2 does not extrapolate") in message
    assert no_epoch_time(message)
    # within the tolerance of 1 ms, the last stamp's transform
    chain_demo(tmp_path / "jitter.mcap", mark_at=SECOND + MS // 2)
    (keyframe,) = demonstration_from_bag(tmp_path / "jitter.mcap", keyframes="topic",
                                         keyframe_topic="/keyframe", **DEMO)["keyframes"]
    assert keyframe["end_effector"]["position"]["x"] == 0.4


def test_a_gripper_change_after_the_transforms_end_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "after.mcap"
    chain_demo(path, mark_at=0, gripper_until=6)  # closes at 1.5 s, the tool ends at 1 s
    with pytest.raises(InputFormatError) as refused:
        demonstration_from_bag(path, **DEMO)
    message = str(refused.value)
    assert ("the gripper changes at 1.500 s after the bag's start, after the last instant at "
            "which everything is known (1.000 s after the bag's start: the transform from "
            "frame 'world' to frame 'tool' ends there)") in message
    assert no_epoch_time(message)


# ------------------------------------------------- a robot and a motion-capture system

ARM_HZ, SECONDS = 100, 2
MOCAP_DELAY = 3 * MS  # the mocap stamps start 3 ms after the bag's first message
STEP = SECOND // ARM_HZ
SHOULDER = (0.0, 0.0, 0.4)
LAB = {"red_cube": {"attributes": {"color": "red"}},
       "blue_cylinder": {"attributes": {"color": "blue"}},
       "green_cube": {"attributes": {"color": "green"}}}  # lab-wide: not in these bags


def shoulder_yaw(t: int) -> float:
    return 0.3 * t / SECOND


def flange_x(t: int) -> float:
    return 0.3 + 0.1 * t / SECOND


def cube_in_mocap(t: int) -> Pose:
    """The red cube slides along x and turns at constant rates: exact under interpolation."""
    return pose(0.5 + 0.05 * t / SECOND, 0.2, 0.02, 0.2 * t / SECOND)


MOCAP_IN_WORLD = pose(0.0, -1.0, 0.0, math.pi / 2)
BASE_IN_WORLD = pose(0.1, 0.0, 0.0)
TOOL_IN_FLANGE = pose(0.0, 0.0, 0.15)


def compose(*poses: Pose) -> Pose:
    rotation, position = Rotation.identity(), [0.0, 0.0, 0.0]
    for (p, q) in poses:
        position = (rotation.apply(p) + position).tolist()
        rotation = rotation * Rotation.from_quat(q)
    x, y, z = position
    qx, qy, qz, qw = rotation.as_quat().tolist()
    return (x, y, z), (qx, qy, qz, qw)


def robot_bag(path: Path, kind: str) -> None:
    """/tf_static world -> base_link, flange -> tool0, world -> mocap; /tf base_link ->
    shoulder_link -> flange at 100 Hz; mocap objects under 'mocap' at 100 Hz from 3 ms on;
    the gripper (Bool) closes at 1 s."""
    with BagWriter(path, kind) as bag:
        bag.tf(T0, [("world", "base_link", BASE_IN_WORLD), ("flange", "tool0", TOOL_IN_FLANGE),
                    ("world", "mocap", MOCAP_IN_WORLD)], static=True)
        for k in range(ARM_HZ * SECONDS + 1):
            t = k * STEP
            bag.tf(T0 + t, [("base_link", "shoulder_link",
                             (SHOULDER, pose(0, 0, 0, shoulder_yaw(t))[1])),
                            ("shoulder_link", "flange", pose(flange_x(t), 0.0, 0.2))])
            bag.boolean(T0 + t, t >= SECOND)
            t += MOCAP_DELAY
            bag.tf(T0 + t, [("mocap", "red_cube", cube_in_mocap(t)),
                            ("mocap", "blue_cylinder", pose(0.3, 0.3, 0.05))])


def tool_in_world(t: int) -> Pose:
    return compose(BASE_IN_WORLD, (SHOULDER, pose(0, 0, 0, shoulder_yaw(t))[1]),
                   pose(flange_x(t), 0.0, 0.2), TOOL_IN_FLANGE)


@pytest.mark.parametrize("kind", ["mcap", "ros1"])
def test_a_robot_and_mocap_demonstration_stays_within_what_every_transform_covers(
        kind: str, tmp_path: Path) -> None:
    path = bag_path(tmp_path, "robot", kind)
    robot_bag(path, kind)
    demo = demonstration_from_bag(path, base_frame="world", tool_frame="tool0",
                                  gripper_topic="/gripper", attributes=LAB)
    keyframes = demo["keyframes"]
    # the first instant everything is known (the mocap's first stamp), the close, and the
    # last instant everything is known (the arm's last stamp, before the mocap's)
    times = (MOCAP_DELAY, SECOND, SECONDS * SECOND)
    assert [k["gripper"] for k in keyframes] == ["open", "closed", "closed"]
    for keyframe, t in zip(keyframes, times, strict=True):
        assert close(keyframe["end_effector"], tool_in_world(t), 1e-9)
        cube, cylinder = keyframe["objects"]
        assert (cube["id"], cylinder["id"]) == ("red_cube", "blue_cylinder")
        assert close(cube["pose"], compose(MOCAP_IN_WORLD, cube_in_mocap(t)), 1e-9)
        assert close(cylinder["pose"], compose(MOCAP_IN_WORLD, pose(0.3, 0.3, 0.05)), 1e-9)


def test_kfsem_import_bag_scene_at_time_0_when_the_mocap_starts_later(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "robot.mcap"
    robot_bag(path, "mcap")
    sidecar = tmp_path / "lab.json"
    sidecar.write_text(json.dumps(LAB), encoding="utf-8")
    out = tmp_path / "scene.json"
    scene = ["import-bag", str(path), "--scene", "--base-frame", "world", "--attributes",
             str(sidecar)]
    assert main([*scene, "-o", str(out), "--time", "0"]) == 0
    objects = {o["id"]: o for o in json.loads(out.read_text(encoding="utf-8"))["objects"]}
    assert sorted(objects) == ["blue_cylinder", "red_cube"]
    assert close(objects["red_cube"]["pose"], compose(MOCAP_IN_WORLD, cube_in_mocap(MOCAP_DELAY)),
                 1e-9)
    halfway = tmp_path / "halfway.json"
    assert main([*scene, "-o", str(halfway), "--time", "1.0025"]) == 0  # between two stamps
    (cube,) = [o for o in json.loads(halfway.read_text(encoding="utf-8"))["objects"]
               if o["id"] == "red_cube"]
    assert close(cube["pose"], compose(MOCAP_IN_WORLD, cube_in_mocap(
        MOCAP_DELAY + SECOND + 2_500_000)), 1e-9)
    capsys.readouterr()
    assert main([*scene, "-o", str(tmp_path / "late.json"), "--time", "2.5"]) == 2
    err = capsys.readouterr().err
    assert ("--time 2.5 s is outside the scene's times, 0 to 2.000 s (counted from the first "
            "instant at which every object is known, 0.003 s after the bag's start)") in err
    assert no_epoch_time(err)


def test_a_frame_keeps_one_parent(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "two.mcap", "mcap") as bag:
        bag.tf(T0, [("world", "cube", pose(0, 0, 0))])
        bag.tf(T0 + SECOND, [("table", "cube", pose(0, 0, 0))])
    with pytest.raises(InputFormatError, match="frame 'cube' has the parent 'world' and the "
                                               "parent 'table'"):
        cube_at(tmp_path / "two.mcap", 0.0)
    with BagWriter(tmp_path / "both.mcap", "mcap") as bag:
        bag.tf(T0, [("world", "cube", pose(0, 0, 0))], static=True)
        bag.tf(T0, [("world", "cube", pose(1, 0, 0))])
    with pytest.raises(InputFormatError, match="frame 'cube' is on both /tf and /tf_static"):
        cube_at(tmp_path / "both.mcap", 0.0)


def test_transforms_known_at_no_common_instant_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "apart.mcap"
    with BagWriter(path, "mcap") as bag:
        bag.tf(T0, [("world", "tool", pose(0, 0, 0.3))])
        bag.tf(T0 + SECOND // 2, [("world", "tool", pose(0, 0, 0.3))])
        bag.tf(T0 + SECOND, [("world", "cube", pose(0, 0, 0))])
        bag.tf(T0 + 2 * SECOND, [("world", "cube", pose(0, 0, 0))])
        bag.boolean(T0, False)
    with pytest.raises(InputFormatError) as refused:
        demonstration_from_bag(path, **DEMO)
    message = str(refused.value)
    assert ("has no instant at which the gripper, end effector and objects are all known: the "
            "transform from frame 'world' to frame 'cube' is first known at 1.000 s after the "
            "bag's start, but the transform from frame 'world' to frame 'tool' last at 0.500 s "
            "after the bag's start") in message
    assert no_epoch_time(message)
