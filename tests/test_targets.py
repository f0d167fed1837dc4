"""Targets a robot can run: the base and tool frames from the demonstrations to the targets,
approach poses, one gripper vocabulary, the target bag's start time and its /tf_static frames.

Bags are written into pytest's ``tmp_path`` and read back with rosbags' own reader.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import kfsem_csp
from kfsem_csp import InputFormatError, KfsemError, demonstrations_from_dict, learn
from kfsem_csp.cli import main
from kfsem_csp.results import Solution, Target

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "instances" / "stacking"
OLD_MODEL = ROOT / "models" / "stacking.json"  # learned before tool frames were recorded
SECOND = 1_000_000_000


def run(capsys: pytest.CaptureFixture[str], *args: Any) -> tuple[int, str, str]:
    """main(argv) in this process: (exit code, stdout, stderr); a usage error's exit too."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as stopped:
        code = int(stopped.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def document() -> dict[str, Any]:
    """The stacking demonstrations, recorded with the tool frame 'tool0'."""
    data = json.loads((STACKING / "demonstrations.json").read_text(encoding="utf-8"))
    return {**data, "tool_frame": "tool0"}


@pytest.fixture(scope="module")
def model(document: dict[str, Any]) -> kfsem_csp.TaskModel:
    return learn(demonstrations_from_dict(document))


@pytest.fixture(scope="module")
def model_file(model: kfsem_csp.TaskModel, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("model") / "stacking.json"
    kfsem_csp.save_model(model, path)
    return path


@pytest.fixture(scope="module")
def solution(model: kfsem_csp.TaskModel) -> Solution:
    solved = kfsem_csp.solve(model, kfsem_csp.load_scene(STACKING / "scenes" / "case2.json"))
    assert solved.feasible and len(solved.targets) == 2
    return solved


def stamped_scene(tmp_path: Path, stamp: dict[str, int] | None) -> Path:
    data = json.loads((STACKING / "scenes" / "case2.json").read_text(encoding="utf-8"))
    if stamp is not None:
        data["stamp"] = stamp
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def read_bag(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Topic -> [(time, message)], with rosbags' reader."""
    from rosbags.highlevel import AnyReader

    got: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as reader:
        for connection, when, data in reader.messages():
            got.setdefault(connection.topic, []).append(
                (when, reader.deserialize(data, connection.msgtype)))
    return got


def position_of(pose: Any) -> tuple[float, float, float]:
    return (pose.position.x, pose.position.y, pose.position.z)


# ------------------------------------------------------------------ frames


def test_the_tool_frame_goes_from_the_demonstrations_into_the_model_file(
        document: dict[str, Any], model: kfsem_csp.TaskModel, model_file: Path) -> None:
    demos = demonstrations_from_dict(document)
    assert (demos.frame, demos.tool_frame) == ("world", "tool0")
    saved = json.loads(model_file.read_text(encoding="utf-8"))
    assert (saved["graph"]["frame"], saved["graph"]["tool_frame"]) == ("world", "tool0")
    loaded = kfsem_csp.load_model(model_file)
    assert loaded == model and (loaded.frame, loaded.tool_frame) == ("world", "tool0")


def test_every_target_names_the_base_and_the_tool_frame(solution: Solution) -> None:
    assert {(t.frame, t.tool_frame) for t in solution.targets} == {("world", "tool0")}
    for entry in solution.to_dict()["targets"]:
        assert (entry["frame"], entry["tool_frame"]) == ("world", "tool0")


def test_solve_text_json_ros_and_bag_carry_both_frames(
        model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = stamped_scene(tmp_path, {"sec": 7, "nanosec": 0})
    code, out, _ = run(capsys, "solve", model_file, scene)
    assert code == 0 and "targets (world frame, for tool frame tool0;" in out
    code, out, _ = run(capsys, "solve", model_file, scene, "--json")
    assert code == 0
    assert {(t["frame"], t["tool_frame"]) for t in json.loads(out)["targets"]} == {
        ("world", "tool0")}
    bag = tmp_path / "targets"
    code, out, _ = run(capsys, "solve", model_file, scene, "--format", "ros", "--bag", bag)
    assert code == 0
    messages = json.loads(out)
    assert (messages["frame_id"], messages["tool_frame"]) == ("world", "tool0")
    assert {m["header"]["frame_id"] for m in messages["targets"]} == {"world"}
    got = read_bag(bag)
    assert [m.data for _, m in got["/kfsem/tool_frame"]] == ["tool0"]
    headers = [got["/kfsem/targets"][0][1].header] + [m.header for _, m in got["/kfsem/target"]]
    assert {h.frame_id for h in headers} == {"world"}


def test_demonstrations_with_different_tool_frames_are_refused(document: dict[str, Any]) -> None:
    first, second, third = document["demonstrations"]
    mixed = {**document, "demonstrations": [first, {**second, "tool_frame": "flange"}, third]}
    with pytest.raises(InputFormatError, match="different tool frames") as refused:
        demonstrations_from_dict(mixed)
    assert "'flange'" in str(refused.value) and "'tool0'" in str(refused.value)
    unnamed = {k: v for k, v in document.items() if k != "tool_frame"}
    half = {**unnamed, "demonstrations": [{**first, "tool_frame": "tool0"}, second, third]}
    with pytest.raises(InputFormatError, match=f"'{second['name']}': none"):
        demonstrations_from_dict(half)
    # one frame named by every demonstration is the set's tool frame
    agreed = {**unnamed, "demonstrations": [{**d, "tool_frame": "tool0"}
                                            for d in (first, second, third)]}
    assert demonstrations_from_dict(agreed).tool_frame == "tool0"


def test_a_model_file_without_a_tool_frame_loads_and_solves(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert "tool_frame" not in json.loads(OLD_MODEL.read_text(encoding="utf-8"))["graph"]
    old = kfsem_csp.load_model(OLD_MODEL)
    assert old.tool_frame is None
    solved = kfsem_csp.solve(old, kfsem_csp.load_scene(STACKING / "scenes" / "case2.json"))
    assert solved.feasible and {t.tool_frame for t in solved.targets} == {None}
    bag = tmp_path / "targets"
    code, out, _ = run(capsys, "solve", OLD_MODEL, STACKING / "scenes" / "case2.json", "--json",
                       "--bag", bag)
    assert code == 0 and {t["tool_frame"] for t in json.loads(out)["targets"]} == {None}
    assert "/kfsem/tool_frame" not in read_bag(bag)  # nothing claimed that was not recorded


def test_a_model_files_tool_frame_is_a_frame_name() -> None:
    data = json.loads(OLD_MODEL.read_text(encoding="utf-8"))
    data["graph"]["tool_frame"] = "flange"
    assert kfsem_csp.model_from_dict(data).tool_frame == "flange"
    for bad in ("", 3, None):
        data["graph"]["tool_frame"] = bad
        with pytest.raises(kfsem_csp.ModelFileError, match="tool_frame"):
            kfsem_csp.model_from_dict(data)


# ---------------------------------------------------------------- approach poses


@pytest.mark.parametrize("axis", ["-z", "+z", "+x", "-y"])
def test_an_approach_is_the_target_moved_along_the_tool_axis(axis: str) -> None:
    orientation = tuple(Rotation.from_euler("xyz", [2.9, 0.3, -1.1]).as_quat().tolist())
    target = Target("c2", "closed", (0.4, -0.2, 0.03), orientation, "O1", "world", "tool0")
    near = target.approach(0.12, axis)
    sign = -1.0 if axis[0] == "-" else 1.0
    tool_axis = sign * np.eye(3)["xyz".index(axis[1])]
    expected = np.array(target.position) + 0.12 * Rotation.from_quat(orientation).apply(tool_axis)
    assert np.allclose(near.position, expected, atol=1e-12)
    assert near.orientation == target.orientation and (near.distance, near.axis) == (0.12, axis)
    # seen from the tool at the target, the approach lies on its own axis
    local = Rotation.from_quat(orientation).inv().apply(np.subtract(near.position,
                                                                    target.position))
    assert np.allclose(local, 0.12 * tool_axis, atol=1e-12)


def test_the_default_approach_of_a_downward_gripper_is_above_it() -> None:
    down = Target("c2", "closed", (0.4, -0.2, 0.03), (1.0, 0.0, 0.0, 0.0), "O1")  # z points down
    assert np.allclose(down.approach(0.1).position, (0.4, -0.2, 0.13), atol=1e-12)


@pytest.mark.parametrize("distance, axis, problem", [
    (-0.1, "-z", "distance"), (math.nan, "-z", "distance"), (math.inf, "-z", "distance"),
    (True, "-z", "distance"), (0.1, "z", "axis"), (0.1, "up", "axis")])
def test_a_bad_approach_is_refused(distance: float, axis: str, problem: str) -> None:
    target = Target("c2", "open", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), None)
    with pytest.raises(KfsemError, match=f"approach {problem}"):
        target.approach(distance, axis)


def test_solve_approach_in_json_text_ros_and_bag(
        model_file: Path, solution: Solution, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    scene = STACKING / "scenes" / "case2.json"
    wanted = [t.approach(0.08, "+x") for t in solution.targets]
    code, out, _ = run(capsys, "solve", model_file, scene, "--json", "--approach", "0.08",
                       "--approach-axis", "+x")
    assert code == 0
    for entry, near in zip(json.loads(out)["targets"], wanted, strict=True):
        assert entry["approach"]["distance"] == 0.08 and entry["approach"]["axis"] == "+x"
        got = entry["approach"]["pose"]["position"]
        assert np.allclose([got["x"], got["y"], got["z"]], near.position, atol=1e-12)
    code, out, _ = run(capsys, "solve", model_file, scene, "--approach", "0.08",
                       "--approach-axis", "+x")
    assert code == 0 and out.count("approach (0.08 m along the tool's +x): (") == 2
    bag = tmp_path / "targets"
    code, out, _ = run(capsys, "solve", model_file, scene, "--format", "ros", "--bag", bag,
                       "--approach", "0.08", "--approach-axis", "+x", "--start-time", "3")
    assert code == 0
    for entry, near in zip(json.loads(out)["targets"], wanted, strict=True):
        got = entry["approach"]["pose"]["position"]
        assert np.allclose([got["x"], got["y"], got["z"]], near.position, atol=1e-12)
        assert entry["approach"]["child_frame_id"] == f"kfsem/{entry['group']}_approach"
    got_bag = read_bag(bag)
    approaches = got_bag["/kfsem/approach"]
    assert [w for w, _ in approaches] == [w for w, _ in got_bag["/kfsem/target"]]
    for (_, message), near in zip(approaches, wanted, strict=True):
        assert message.header.frame_id == "world"
        assert np.allclose(position_of(message.pose), near.position, atol=1e-12)


def test_approach_goes_with_one_grouping_and_its_axis_with_approach(
        model_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = STACKING / "scenes" / "case2.json"
    code, _, err = run(capsys, "solve", model_file, scene, "--all", "--approach", "0.1")
    assert code == 2 and "--approach cannot be combined with --all" in err
    code, _, err = run(capsys, "solve", model_file, scene, "--approach-axis", "+x")
    assert code == 2 and "--approach-axis needs --approach" in err
    code, _, err = run(capsys, "solve", model_file, scene, "--approach", "-0.1")
    assert code == 2 and "--approach" in err


# ------------------------------------------------------------ one gripper vocabulary


def test_the_bag_the_ros_layout_the_text_and_the_json_say_open_or_closed(
        model_file: Path, solution: Solution, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    scene = STACKING / "scenes" / "case2.json"
    states = [t.gripper for t in solution.targets]
    assert states == ["closed", "open"]  # grasp, then release
    code, out, _ = run(capsys, "solve", model_file, scene, "--json")
    assert [t["gripper"] for t in json.loads(out)["targets"]] == states
    code, out, _ = run(capsys, "solve", model_file, scene)
    assert "c2: closed at (" in out and "c3: open   at (" in out and "close " not in out
    bag = tmp_path / "targets"
    code, out, _ = run(capsys, "solve", model_file, scene, "--format", "ros", "--bag", bag,
                       "--start-time", "0")
    assert [t["gripper"] for t in json.loads(out)["targets"]] == states
    assert [m.data for _, m in read_bag(bag)["/kfsem/gripper"]] == states


# ---------------------------------------------------------------- the start time


def test_the_bag_starts_at_the_scenes_stamp(
        model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = stamped_scene(tmp_path, {"sec": 1_734_000_000, "nanosec": 250_000_000})
    assert kfsem_csp.load_scene(scene).stamp_ns == 1_734_000_000_250_000_000
    bag = tmp_path / "targets"
    code, out, err = run(capsys, "solve", model_file, scene, "--format", "ros", "--bag", bag)
    assert code == 0 and "note" not in err
    start = 1_734_000_000_250_000_000
    got = read_bag(bag)
    assert [w for w, _ in got["/kfsem/target"]] == [start, start + SECOND]
    assert got["/kfsem/targets"][0][0] == got["/tf_static"][0][0] == start
    header = got["/kfsem/target"][0][1].header
    assert (header.stamp.sec, header.stamp.nanosec) == (1_734_000_000, 250_000_000)
    assert json.loads(out)["targets"][1]["header"]["stamp"] == {
        "sec": 1_734_000_001, "nanosec": 250_000_000}


def test_start_time_overrides_the_stamp_exactly(
        model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = stamped_scene(tmp_path, {"sec": 7, "nanosec": 0})
    bag = tmp_path / "targets"
    code, out, _ = run(capsys, "solve", model_file, scene, "--bag", bag, "--start-time",
                       "1734000000.000000001")
    assert code == 0
    assert [w for w, _ in read_bag(bag)["/kfsem/target"]] == [
        1_734_000_000_000_000_001, 1_734_000_001_000_000_001]


def test_a_scene_without_a_stamp_starts_at_zero_and_says_so(
        model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "solve", model_file, stamped_scene(tmp_path, None),
                         "--format", "ros")
    assert code == 0 and json.loads(out)["pose_array"]["header"]["stamp"] == {
        "sec": 0, "nanosec": 0}
    assert "has no stamp: the targets start at 0 s (1970-01-01" in err
    assert "--start-time" in err


@pytest.mark.parametrize("text", ["-1", "1.5e9", "12.0000000001", "soon", "9999999999"])
def test_a_bad_start_time_is_a_usage_error(text: str, model_file: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "solve", model_file, STACKING / "scenes" / "case2.json",
                       "--format", "ros", f"--start-time={text}")
    assert code == 2 and "--start-time" in err


def test_start_time_needs_a_bag_or_ros_messages(model_file: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "solve", model_file, STACKING / "scenes" / "case2.json",
                       "--start-time", "5")
    assert code == 2 and "--start-time needs --bag or --format ros" in err


def test_a_scenes_stamp_is_a_ros_time(tmp_path: Path) -> None:
    assert kfsem_csp.load_scene(stamped_scene(tmp_path, None)).stamp_ns is None
    stamp = {"sec": 0, "nanosec": SECOND - 1}
    assert kfsem_csp.load_scene(stamped_scene(tmp_path, stamp)).stamp_ns == SECOND - 1
    for stamp in ({"sec": -1, "nanosec": 0}, {"sec": 1, "nanosec": SECOND},
                  {"sec": 1.5, "nanosec": 0}, {"sec": 1}):
        with pytest.raises(InputFormatError, match="stamp"):
            kfsem_csp.load_scene(stamped_scene(tmp_path, stamp))


def test_write_targets_bag_takes_the_start_time_in_python(solution: Solution,
                                                          tmp_path: Path) -> None:
    from kfsem_csp.io.bags import write_targets_bag

    write_targets_bag(solution, tmp_path / "a", start_time_ns=42)
    assert [w for w, _ in read_bag(tmp_path / "a")["/kfsem/target"]] == [42, 42 + SECOND]
    for bad in (-1, 1.5, True, 2**31 * SECOND):
        with pytest.raises(KfsemError, match="start_time_ns"):
            write_targets_bag(solution, tmp_path / "b", start_time_ns=bad)
    assert not (tmp_path / "b").exists()


# ----------------------------------------------------------------- /tf_static frames


def test_the_bag_publishes_every_target_and_approach_as_a_static_frame(
        solution: Solution, tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability

    from kfsem_csp.io.bags import write_targets_bag

    write_targets_bag(solution, tmp_path / "targets", start_time_ns=5 * SECOND, approach=0.1)
    with AnyReader([tmp_path / "targets"]) as reader:
        (connection,) = [c for c in reader.connections if c.topic == "/tf_static"]
        assert connection.msgtype == "tf2_msgs/msg/TFMessage"
        # latched, as tf2's static broadcaster offers it
        assert [q.durability for q in connection.ext.offered_qos_profiles] == [
            QosDurability.TRANSIENT_LOCAL]
    (when, message), = read_bag(tmp_path / "targets")["/tf_static"]
    assert when == 5 * SECOND
    frames = {t.child_frame_id: t for t in message.transforms}
    assert list(frames) == ["kfsem/c2", "kfsem/c2_approach", "kfsem/c3", "kfsem/c3_approach"]
    assert {t.header.frame_id for t in message.transforms} == {"world"}
    for target in solution.targets:
        for name, pose in ((f"kfsem/{target.group}", target),
                           (f"kfsem/{target.group}_approach", target.approach(0.1))):
            shown = frames[name].transform
            assert np.allclose([shown.translation.x, shown.translation.y, shown.translation.z],
                               pose.position, atol=1e-12)
            assert np.allclose([shown.rotation.x, shown.rotation.y, shown.rotation.z,
                                shown.rotation.w], pose.orientation, atol=1e-12)


def test_a_start_time_past_2038_is_refused_in_the_callers_words(
        model_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the first target fits a ROS 2 time, the second, a second later, does not
    code, _, err = run(capsys, "solve", model_file, STACKING / "scenes" / "case2.json",
                       "--bag", tmp_path / "targets", "--start-time", "2147483647")
    assert code == 2 and "give an earlier --start-time" in err and "start_time_ns" not in err
    assert not (tmp_path / "targets").exists()


# ------------------------------------------------------------------- JSON Schemas


def test_the_schemas_take_the_new_keys(document: dict[str, Any], model_file: Path,
                                       solution: Solution) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    from kfsem_csp import schemas

    def valid(name: str, data: Any) -> bool:
        return jsonschema.Draft202012Validator(schemas.schema(name)).is_valid(data)

    first = document["demonstrations"][0]
    assert valid("demonstrations", {**document, "demonstrations": [
        {**first, "tool_frame": "tool0"}]})
    assert not valid("demonstrations", {**document, "tool_frame": ""})
    scene = json.loads((STACKING / "scenes" / "case2.json").read_text(encoding="utf-8"))
    assert valid("scene", {**scene, "stamp": {"sec": 1, "nanosec": 2}})
    assert not valid("scene", {**scene, "stamp": {"sec": 1, "nanosec": SECOND}})
    assert valid("model", json.loads(model_file.read_text(encoding="utf-8")))
    assert valid("solution", json.loads(json.dumps(solution.to_dict(approach=0.1))))
    broken = solution.to_dict(approach=0.1)
    broken["targets"][0]["approach"]["axis"] = "z"
    assert not valid("solution", json.loads(json.dumps(broken)))
