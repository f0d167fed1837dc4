"""Recordings to watch (kfsem show -o FILE.mcap), read back with MCAP's own reader and
decoder and with rosbags' AnyReader, and checked against the model, learning's evidence
and the solver's answers."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_imperfect_demonstrations import learned, with_regrasp

from kfsem_csp import (
    demonstrations_from_dict,
    explain,
    load_demonstrations,
    load_model,
    load_scene,
    solve,
)
from kfsem_csp.cli import main
from kfsem_csp.verify.candidate_matrix import candidate_objects

mcap_reader = pytest.importorskip("mcap.reader")
mcap_ros2 = pytest.importorskip("mcap_ros2.decoder")
pytest.importorskip("rosbags")

ROOT = Path(__file__).resolve().parent.parent
SECOND = 1_000_000_000
CUBE, SPHERE, CYLINDER, TEXT, DELETEALL = 1, 2, 3, 9, 3


def task(name):
    return (str(ROOT / "models" / f"{name}.json"),
            str(ROOT / "instances" / name / "demonstrations.json"))


def scene_path(name, scene):
    return str(ROOT / "instances" / name / "scenes" / f"{scene}.json")


class Recording:
    """An MCAP file decoded by mcap-ros2-support: per topic, time -> message."""

    def __init__(self, path):
        self.topics: dict[str, dict[int, object]] = defaultdict(dict)
        self.types: dict[str, str] = {}
        with open(path, "rb") as stream:
            reader = mcap_reader.make_reader(stream,
                                             decoder_factories=[mcap_ros2.DecoderFactory()])
            assert reader.get_header().profile == "ros2"
            for schema, channel, message, decoded in reader.iter_decoded_messages():
                self.types[channel.topic] = schema.name
                assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
                assert message.log_time not in self.topics[channel.topic]  # one per instant
                self.topics[channel.topic][message.log_time] = decoded

    def markers(self, time, ns):
        """The markers of one namespace at ``time``, by id (after its DELETEALL)."""
        array = self.topics["/kfsem/markers"][time].markers
        assert array[0].action == DELETEALL  # the view at a time is the state at that time
        return {m.id: m for m in array[1:] if m.ns == ns}

    def frames(self, time):
        return {t.child_frame_id: t for t in self.topics["/tf"][time].transforms}

    def title(self, time):
        return self.topics["/kfsem/keyframe"][time].data


def position(ros_pose):
    return np.array([ros_pose.position.x, ros_pose.position.y, ros_pose.position.z])


def quaternion(ros_quaternion):
    return np.array([ros_quaternion.x, ros_quaternion.y, ros_quaternion.z, ros_quaternion.w])


def same_rotation(a, b):
    return abs(abs(float(np.dot(a / np.linalg.norm(a), b / np.linalg.norm(b)))) - 1) < 1e-6


def run(capsys, *args):
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def stacking(tmp_path_factory):
    """The stacking demonstrations and the feasible scene case2, recorded by the CLI."""
    model, demos = task("stacking")
    output = tmp_path_factory.mktemp("recording") / "stacking.mcap"
    assert main(["show", model, "--demonstrations", demos, "--scene",
                 scene_path("stacking", "case2"), "-o", str(output)]) == 0
    return output, load_model(model), load_demonstrations(demos)


@pytest.fixture(scope="module")
def stacking_recording(stacking):
    return Recording(stacking[0])


def keyframe_times(demos):
    """(demonstration index, keyframe, time): keyframes one second apart, in order."""
    times, t = [], 0
    for d, demo in enumerate(demos.demonstrations):
        for k in range(demo.n_keyframes):
            times.append((d, k, t))
            t += SECOND
    return times


def test_every_keyframe_shows_each_object_in_its_pose_shape_and_label(stacking,
                                                                      stacking_recording):
    _, model, demos = stacking
    times = keyframe_times(demos)
    for d, k, t in times:
        demo = demos.demonstrations[d]
        objects = stacking_recording.markers(t, "objects")
        labels = stacking_recording.markers(t, "labels")
        assert sorted(objects) == sorted(labels) == list(range(demo.n_objects))
        for i, object_id in enumerate(demo.object_ids):
            marker = objects[i]
            assert np.allclose(position(marker.pose), demo.positions[k, i], atol=1e-9)
            assert same_rotation(quaternion(marker.pose.orientation), demo.orientations[k, i])
            assert np.allclose([marker.scale.x, marker.scale.y, marker.scale.z],
                               demo.extents[k, i])
            shape = demo.discrete["shape"][k, i]
            assert marker.type == {"cube": CUBE, "cylinder": CYLINDER}.get(shape, CUBE)
            assert labels[i].type == TEXT and labels[i].text.startswith(f"{object_id} {{")
            assert f"color: {demo.discrete['color'][k, i]}" in labels[i].text
        hand = stacking_recording.frames(t)[f"d{d + 1}/end_effector"].transform.translation
        assert np.allclose([hand.x, hand.y, hand.z], demo.ee_positions[k])
    # the red cylinder of the first demonstration is drawn as a red cylinder
    first = stacking_recording.markers(0, "objects")[0]
    assert first.type == CYLINDER and first.color.r > 0.5 > first.color.g


def test_kept_keyframes_name_their_group_and_dropped_ones_say_why(stacking, stacking_recording):
    _, model, demos = stacking
    kept = {(d, 0): "c1" for d in range(len(demos.demonstrations))}
    for name in model.keyframe_groups:
        for d, keyframe in enumerate(model.group(name).evidence["keyframes"]):
            kept[d, keyframe - 1] = name
    dropped = 0
    for d, k, t in keyframe_times(demos):
        (text,) = stacking_recording.markers(t, "keyframe").values()
        title = stacking_recording.title(t)
        assert text.text == title and f"keyframe {k + 1} of " in title
        if (d, k) in kept and kept[d, k] != "c1":
            group = model.group(kept[d, k])
            assert f"kept as {group.name}: {group.action}" in title
        elif (d, k) in kept:
            assert "kept as c1" in title
        else:
            dropped += 1
            assert "dropped: nothing was grasped, released or changed" in title
            assert not stacking_recording.markers(t, "reference")
            assert not stacking_recording.markers(t, "learned")
    assert dropped == 4  # demonstration 1 keeps 1, 4, 6 of 6, demonstration 2 1, 3, 4 of 4


def test_the_reference_object_of_a_kept_keyframe_is_highlighted(stacking, stacking_recording):
    _, model, demos = stacking
    times = {(d, k): t for d, k, t in keyframe_times(demos)}
    for name in model.keyframe_groups:
        evidence = model.group(name).evidence
        for d, (keyframe, reference) in enumerate(zip(evidence["keyframes"],
                                                      evidence["objects"])):
            demo = demos.demonstrations[d]
            i = demo.object_ids.index(reference)
            (highlight,) = stacking_recording.markers(times[d, keyframe - 1],
                                                      "reference").values()
            assert highlight.id == i
            assert np.allclose(position(highlight.pose), demo.positions[keyframe - 1, i])
            assert f"reference {reference}" in stacking_recording.title(times[d, keyframe - 1])


def test_the_learned_pose_is_the_models_pose_on_the_reference_object(stacking,
                                                                     stacking_recording):
    _, model, demos = stacking
    times = {(d, k): t for d, k, t in keyframe_times(demos)}
    for name in model.keyframe_groups:
        group = model.group(name)
        for d, (keyframe, reference) in enumerate(zip(group.evidence["keyframes"],
                                                      group.evidence["objects"])):
            demo, k = demos.demonstrations[d], keyframe - 1
            i = demo.object_ids.index(reference)
            turn = Rotation.from_quat(demo.orientations[k, i])
            expected = demo.positions[k, i] + turn.apply(group.pose.position)
            rotation = (turn * Rotation.from_quat(group.pose.orientation)).as_quat()
            marks = stacking_recording.markers(times[d, k], "learned")
            axes = marks[0].points
            assert np.allclose([axes[0].x, axes[0].y, axes[0].z], expected, atol=1e-9)
            frame = stacking_recording.frames(times[d, k])[f"d{d + 1}/learned/{name}"]
            translation = frame.transform.translation
            assert np.allclose([translation.x, translation.y, translation.z], expected)
            assert same_rotation(quaternion(frame.transform.rotation), rotation)
            offset = np.linalg.norm(expected - demo.ee_positions[k]) * 1000
            assert f"{offset:.1f} mm" in marks[1].text
            start, end = marks[2].points  # from the demonstrated pose to the learned one
            assert np.allclose([start.x, start.y, start.z], demo.ee_positions[k])
            assert np.allclose([end.x, end.y, end.z], expected)


def test_the_scene_shows_the_candidates_the_grouping_and_the_targets_of_solve(
        stacking, stacking_recording):
    _, model, demos = stacking
    scene = load_scene(scene_path("stacking", "case2"))
    solution = solve(model, scene)
    start = sum(d.n_keyframes for d in demos.demonstrations) * SECOND
    candidates = {int(i) for found in candidate_objects(model, scene).values() for i in found}
    assert set(stacking_recording.markers(start, "candidates")) == candidates
    assert "candidates" in stacking_recording.title(start)
    grouping = start + SECOND
    chosen = stacking_recording.markers(grouping, "chosen")
    assert set(chosen) == {scene.index_of(o) for o in solution.assignment.values()}
    labels = stacking_recording.markers(grouping, "labels")
    for group, object_id in solution.assignment.items():
        assert f"{group}: {model.group(group).action}" in labels[scene.index_of(object_id)].text
    frames = stacking_recording.frames(grouping)
    targets = stacking_recording.markers(grouping, "targets")
    for k, target in enumerate(solution.targets):
        frame = frames[f"scene/target/{target.group}"].transform
        assert np.allclose([frame.translation.x, frame.translation.y, frame.translation.z],
                           target.position)
        assert same_rotation(quaternion(frame.rotation), np.array(target.orientation))
        origin = targets[2 * k].points[0]
        assert np.allclose([origin.x, origin.y, origin.z], target.position)
        assert targets[2 * k + 1].text == f"{target.group}: {target.gripper}"  # open / closed
        # then the end effector at each target in turn, the gripper as it commands
        at = grouping + (k + 1) * SECOND
        hand = stacking_recording.markers(at, "end_effector")
        assert np.allclose(position(hand[1].pose), target.position)
        assert (hand[1].color.r > hand[1].color.g) == (target.gripper == "closed")
    assert max(stacking_recording.topics["/kfsem/markers"]) == grouping + len(
        solution.targets) * SECOND
    assert not stacking_recording.topics["/kfsem/explanation"]


def test_a_scene_without_grouping_carries_the_explanation(tmp_path):
    model = load_model(task("stacking")[0])
    scene = load_scene(scene_path("stacking", "case1"))
    from kfsem_csp.recording import write_recording
    output = tmp_path / "case1.mcap"
    write_recording(model, output, scene=scene)
    recording = Recording(output)
    explanation = explain(model, scene)
    (text,) = recording.topics["/kfsem/explanation"].values()
    assert explanation.reasons and all(reason in text.data for reason in explanation.reasons)
    (drawn,) = recording.markers(SECOND, "explanation").values()
    assert drawn.text == text.data
    rejected = recording.markers(SECOND, "rejected")
    assert set(rejected) == {scene.index_of(c.object_id)
                             for found in explanation.closest.values() for c in found}
    labels = recording.markers(SECOND, "labels")
    for group, found in explanation.closest.items():
        for candidate in found:
            assert (f"{group}? rejected because {candidate.reason}"
                    in labels[scene.index_of(candidate.object_id)].text)


def test_rosbags_reads_the_recording_as_ros_users_do(stacking):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    output, model, demos = stacking
    instants = sum(d.n_keyframes for d in demos.demonstrations) + 2 + len(model.keyframe_groups)
    with AnyReader([output], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            "/kfsem/markers": "visualization_msgs/msg/MarkerArray",
            "/tf": "tf2_msgs/msg/TFMessage", "/kfsem/keyframe": "std_msgs/msg/String",
            "/kfsem/explanation": "std_msgs/msg/String"}
        markers = [c for c in reader.connections if c.topic == "/kfsem/markers"]
        times = []
        for connection, time, raw in reader.messages(connections=markers):
            array = reader.deserialize(raw, connection.msgtype)
            assert array.markers[0].action == DELETEALL
            assert all(m.header.frame_id == model.frame for m in array.markers)
            assert array.markers[0].header.stamp.sec * SECOND == time
            times.append(time)
    assert times == [k * SECOND for k in range(instants)]


def test_a_fumbled_grasp_is_shown_dropped_as_such(tmp_path):
    from kfsem_csp.recording import keyframe_roles

    document = with_regrasp()
    roles = keyframe_roles(learned(document), demonstrations_from_dict(document))
    second = roles[1]
    assert [r.kept for r in second] == [True, True, False, False, True]
    for role in second[2:4]:
        assert role.why == ("dropped: A was put down and picked up again at once (a fumbled "
                            "grasp)")


def test_serving_draws_spheres_and_boxes_and_its_situational_groups(tmp_path):
    model_path, demos_path = task("serving")
    output = tmp_path / "serving.mcap"
    from kfsem_csp.recording import write_recording
    demos, model = load_demonstrations(demos_path), load_model(model_path)
    write_recording(model, output, demonstrations=demos)
    recording = Recording(output)
    demo = demos.demonstrations[0]
    objects = recording.markers(0, "objects")
    labels = recording.markers(0, "labels")
    for i, object_id in enumerate(demo.object_ids):
        shape = demo.discrete["shape"][0, i]
        assert objects[i].type == (SPHERE if shape == "sphere" else CUBE)
        groups = [g for g in model.object_groups
                  if model.group(g).evidence["objects"][0] == object_id]
        # A situational group's relation is its anchor's object's: "on" X means X holds it.
        words = {"on": "holds", "next_to": "next to", "has": "on"}
        roles = [model.group(g).action or f"{words[model.group(g).relation]} "
                 f"{model.group(g).anchor}" for g in groups]
        if groups:
            assert labels[i].text.endswith(
                "\n" + ", ".join(f"{g}: {r}" for g, r in zip(groups, roles)))
    assert any(model.group(g).role == "situational" for g in model.object_groups)


@pytest.mark.parametrize("args, message", [
    (["--demonstrations", "DEMOS", "-o", "x.png"], "--demonstrations needs -o FILE.mcap"),
    (["--scene", "SCENE", "--3d", "-o", "x.mcap"], "--3d cannot be combined with -o FILE.mcap"),
    (["-o", "x.mcap"], "-o FILE.mcap needs --demonstrations, --scene or both"),
    (["--demonstrations", "DEMOS", "-o", "x.mcap", "--grouping", "1"], "--grouping needs "
     "--scene"),
])
def test_bad_combinations_are_usage_errors(capsys, tmp_path, monkeypatch, args, message):
    model, demos = task("stacking")
    monkeypatch.chdir(tmp_path)
    given = [{"DEMOS": demos, "SCENE": scene_path("stacking", "case2")}.get(a, a) for a in args]
    with pytest.raises(SystemExit) as stopped:
        main(["show", model, *given])
    assert stopped.value.code == 2
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_an_existing_recording_is_kept_unless_forced(capsys, tmp_path):
    model, demos = task("stacking")
    output = tmp_path / "old.mcap"
    output.write_bytes(b"keep me")
    code, _, err = run(capsys, "show", model, "--demonstrations", demos, "-o", output)
    assert code == 2 and "--force" in err and output.read_bytes() == b"keep me"
    code, out, err = run(capsys, "show", model, "--demonstrations", demos, "-o", output,
                         "--force")
    assert code == 0 and out == f"wrote {output}\n", err
    assert Recording(output).topics["/kfsem/markers"]
    code, _, err = run(capsys, "show", model, "--demonstrations", output, "-o", output,
                       "--force")
    assert code == 2 and "is also an input" in err


def test_a_recording_into_a_missing_folder_is_bad_input_and_leaves_nothing(capsys, tmp_path):
    model, demos = task("stacking")
    code, _, err = run(capsys, "show", model, "--demonstrations", demos, "-o",
                       tmp_path / "missing" / "x.mcap")
    assert code == 2 and f"cannot write '{tmp_path / 'missing' / 'x.mcap'}'" in err
    code, _, err = run(capsys, "show", model, "--demonstrations", demos, "-o",
                       tmp_path / "x.mcap")
    assert code == 0 and [p.name for p in tmp_path.iterdir()] == ["x.mcap"]  # no staging left


def test_demonstrations_the_model_was_not_learned_from_are_refused(capsys, tmp_path):
    model = task("serving")[0]
    output = tmp_path / "x.mcap"
    code, _, err = run(capsys, "show", model, "--demonstrations", task("stacking")[1], "-o",
                       output)
    assert code == 2 and "are not those the model was learned from" in err
    assert "Traceback" not in err and not output.exists()


def test_demonstrations_that_learning_would_reduce_otherwise_are_refused():
    from kfsem_csp import InputFormatError
    from kfsem_csp.recording import keyframe_roles

    model_path, demos_path = task("stacking")
    document = json.loads(Path(demos_path).read_text())
    # the cylinder turns blue in keyframe 2 only: two changes learning would keep
    (cylinder,) = [o for o in document["demonstrations"][0]["keyframes"][1]["objects"]
                   if o["id"] == "O1"]
    cylinder["attributes"]["color"] = "blue"
    with pytest.raises(InputFormatError, match=r"demonstration 'demo 1: red cube on red "
                       r"cylinder': learning with the model's settings keeps keyframes "
                       r"\[1, 2, 3, 4, 6\], the model records \[1, 4, 6\]"):
        keyframe_roles(load_model(model_path), demonstrations_from_dict(document))
