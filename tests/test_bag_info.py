"""``kfsem bag-info`` (issue 27): a bag's topics, rates, /tf frames, gripper levels and events,
and the ``kfsem import-bag`` command line it suggests, on bags written here with rosbags.

The main bag is laid out as a robot records one: ``/tf_static`` for ``world -> base_link``,
``flange -> tool0`` and ``world -> mocap``; ``/tf`` at 50 Hz for the arm chain
``base_link -> shoulder_link -> flange`` and a mocap object; a combined ``/joint_states``
(seven arm joints first, then two fingers with 0.3 mm of noise) and a ``/rosout``-like string
topic at 10 Hz.
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest

pytest.importorskip("rosbags")

from test_bags import BagWriter, pose  # noqa: E402
from test_gripper_signals import ARM, FINGERS, STEP, grasp  # noqa: E402

from kfsem_csp import InputFormatError  # noqa: E402
from kfsem_csp.io.bag_info import bag_info  # noqa: E402


def robot_bag(path: Path, *, fingers: bool = True) -> None:
    with BagWriter(path, "mcap") as bag:
        bag.tf(0, [("world", "base_link", pose(0, 0, 0)), ("flange", "tool0", pose(0, 0, 0.1)),
                   ("world", "mocap", pose(0, 0, 0))], static=True)
        for n, v in enumerate(grasp(noise=0.0003, width=0.02)):
            when = n * STEP
            bag.tf(when, [("base_link", "shoulder_link", pose(0, 0, 0.3, 0.01 * n)),
                          ("shoulder_link", "flange", pose(0.2, 0, 0.3)),
                          ("mocap", "red_cube", pose(0.5, 0, 0.02))])
            joints = dict(ARM) if fingers else {**ARM, "elbow": 0.2}
            if fingers:
                joints.update({FINGERS[0]: v, FINGERS[1]: v})
            bag.joint_state(when, joints)
            if n % 5 == 0:
                bag.mark(when, "/rosout")


@pytest.fixture(scope="module")
def robot(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("info") / "robot.mcap"
    robot_bag(path)
    return path


def test_bag_info_lists_topics_frames_and_the_gripper(robot: Path) -> None:
    info = bag_info(robot)
    topics = {t.name: (t.type, t.count, t.rate_hz) for t in info.topics}
    assert topics["/joint_states"][:2] == ("sensor_msgs/msg/JointState", 150)
    assert topics["/joint_states"][2] == pytest.approx(50.0)
    assert topics["/rosout"][1] == 30 and topics["/rosout"][2] == pytest.approx(10.0)
    assert topics["/tf_static"][1:] == (1, None)
    assert {(f.frame, f.parent, f.static) for f in info.frames} == {
        ("base_link", "world", True), ("tool0", "flange", True), ("mocap", "world", True),
        ("shoulder_link", "base_link", False), ("flange", "shoulder_link", False),
        ("red_cube", "mocap", False)}
    assert info.roots == ("world",) and info.base_frame == "world"
    assert info.tool_frame == "tool0"  # the deepest leaf of a moving chain, not the object
    (gripper,) = info.grippers
    assert gripper.joints == (*ARM, *FINGERS) and gripper.read == FINGERS
    assert gripper.problem is None and "open 0.0799" in (gripper.levels or "")
    assert [(round(t, 3), e) for t, e in gripper.events] == [(1.0, "close"), (2.0, "open")]


def test_the_suggested_command_imports_the_bag(robot: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    assert main(["bag-info", str(robot)]) == 0
    printed = capsys.readouterr().out
    assert "/joint_states  sensor_msgs/msg/JointState  150 message(s), 50 Hz" in printed
    assert "flange <- shoulder_link  (150 transform(s))" in printed
    assert "events: close at 1.000 s, open at 2.000 s" in printed
    command = printed.strip().splitlines()[-1].strip()
    assert command.startswith("kfsem import-bag ")
    (tmp_path / "cube.json").write_text('{"red_cube": {"attributes": {"color": "red"}}}',
                                        encoding="utf-8")
    words = [str(tmp_path / "cube.json") if w == "SIDECAR.yaml" else
             "color=discrete" if w == "NAME=discrete" else
             str(tmp_path / "demos.json") if w == "demonstrations.json" else w
             for w in shlex.split(command)[1:]]
    assert main(words) == 0
    document = json.loads((tmp_path / "demos.json").read_text(encoding="utf-8"))
    assert [k["gripper"] for k in document["demonstrations"][0]["keyframes"]] == [
        "open", "closed", "open", "open"]


def test_bag_info_json(robot: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    assert main(["bag-info", str(robot), "--json", "--gripper-topic", "/joint_states",
                 f"--gripper-joint={FINGERS[0]}"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["base_frame"] == "world" and data["tool_frame"] == "tool0"
    (gripper,) = data["grippers"]
    assert gripper["read"] == [FINGERS[0]]
    assert [e["gripper"] for e in gripper["events"]] == ["close", "open"]
    assert f"--gripper-joint {FINGERS[0]} " in data["command"]


def test_bag_info_decodes_with_the_thresholds_and_duration_given_and_suggests_them(
        robot: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    info = bag_info(robot, gripper_threshold=(0.05, 0.07))
    (gripper,) = info.grippers
    assert gripper.levels is None and "closes below 0.05, opens above 0.07" in (
        gripper.thresholds or "")
    assert "--gripper-threshold 0.05,0.07" in info.command
    # A minimum duration longer than the 1 s grasp: the grasp no longer counts.
    assert main(["bag-info", str(robot), "--json", "--gripper-threshold", "0.05,0.07",
                 "--gripper-min-duration", "1.5"]) == 0
    data = json.loads(capsys.readouterr().out)
    (gripper,) = data["grippers"]
    assert gripper["events"] == [] and "--gripper-min-duration 1.5" in data["command"]


def test_a_gripper_it_cannot_decode_is_shown_with_why(tmp_path: Path) -> None:
    robot_bag(tmp_path / "arm.mcap", fingers=False)  # arm joints only, none like a finger
    info = bag_info(tmp_path / "arm.mcap")
    (gripper,) = info.grippers
    assert gripper.read == () and "has several joints (panda_joint1" in (gripper.problem or "")
    assert "--gripper-topic GRIPPER_TOPIC" in info.command
    assert "not decoded: " in "\n".join(info.lines())


def test_a_tool_it_cannot_tell_is_left_for_the_user(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "two.mcap", "mcap") as bag:
        for n in range(3):
            bag.tf(n * STEP, [("world", "left", pose(0, 0, 0.1 * n)),
                              ("world", "right", pose(0, 0, 0.1 * n))])
    info = bag_info(tmp_path / "two.mcap")
    assert info.tool_frame is None and info.grippers == ()
    assert "--tool-frame TOOL_FRAME" in info.command


def test_a_gripper_topic_of_another_type_is_refused_speaking_flags(
        robot: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from kfsem_csp.cli import main

    assert main(["bag-info", str(robot), "--gripper-topic", "/rosout"]) == 2
    err = capsys.readouterr().err
    assert "--gripper-topic '/rosout' is not a sensor_msgs/JointState" in err
    assert "gripper_topic" not in err
    with pytest.raises(InputFormatError, match="gripper_topic '/tf' is not"):
        bag_info(robot, gripper_topic="/tf")
