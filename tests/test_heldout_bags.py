"""The held-out bag generator (benchmarks/heldout_bags.py) writes what its truth says.

Read back with rosbags' own reader, never through kfsem's importer (the thing the bags are
meant to judge): topics, types, message counts, the TF tree, the clocks, the gripper signal
at the true events, the NaN of the refused demonstration, the sidecar, and the true grasp
pose composed from the published transforms.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML
from scipy.spatial.transform import Rotation

GENERATOR = Path(__file__).resolve().parents[1] / "benchmarks" / "heldout_bags.py"
SEED = 3
# lab_sidecar's bags are clean ones: its only change is in the sidecar.
TASKS = (("lab_sidecar", "mcap"), ("nan", "sqlite3"), ("empty_close", "ros1"))


def _load_generator() -> Any:
    spec = importlib.util.spec_from_file_location("heldout_bags", GENERATOR)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["heldout_bags"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


hb = _load_generator()


@pytest.fixture(scope="module")
def tasks(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], tuple[Path, dict]]:
    root = tmp_path_factory.mktemp("heldout")
    out = {}
    for variant, storage in TASKS:
        folder = root / f"{variant}_{storage}"
        out[variant, storage] = folder, hb.write_task(folder, SEED, variant, storage)
    return out


@pytest.fixture(scope="module")
def bags(tasks) -> Iterator[dict[tuple[str, str], list[Bag]]]:
    """Each task's bags, read once, in the truth's order."""
    with ExitStack() as stack:
        yield {key: [read_bag(folder / d["bag"], stack) for d in truth["demonstrations"]]
               for key, (folder, truth) in tasks.items()}


@dataclass
class Bag:
    """One bag as rosbags reads it: every topic's messages but /tf's deserialized, /tf's kept
    raw (tens of thousands) and deserialized only in the windows a check looks at."""

    types: dict[str, str]
    qos: dict[str, Any]  # ROS 2: the offered QoS profiles per topic
    messages: dict[str, list[tuple[int, Any]]]
    tf_raw: list[tuple[int, bytes]]
    deserialize: Any

    def counts(self) -> dict[str, int]:
        return {**{t: len(m) for t, m in self.messages.items()}, "/tf": len(self.tf_raw)}

    def tf(self, start_ns: int, end_ns: int) -> list[Any]:
        """/tf messages recorded in [start_ns, end_ns]."""
        return [self.deserialize(raw, self.types["/tf"]) for log, raw in self.tf_raw
                if start_ns <= log <= end_ns]


def read_bag(path: Path, stack: ExitStack) -> Bag:
    """The bag at ``path``; its reader stays open (in ``stack``) to deserialize /tf later."""
    messages: dict[str, list[tuple[int, Any]]] = {}
    tf_raw = []
    reader = stack.enter_context(AnyReader([path],
                                           default_typestore=get_typestore(Stores.ROS2_HUMBLE)))
    types = {c.topic: c.msgtype for c in reader.connections}
    qos = {c.topic: getattr(c.ext, "offered_qos_profiles", None) for c in reader.connections}
    for conn, log_ns, raw in reader.messages():
        if conn.topic == "/tf":
            tf_raw.append((log_ns, bytes(raw)))
        else:
            messages.setdefault(conn.topic, []).append(
                (log_ns, reader.deserialize(raw, conn.msgtype)))
    return Bag(types, qos, messages, tf_raw, reader.deserialize)


def stamp(header_or_time: Any) -> int:
    t = getattr(header_or_time, "stamp", header_or_time)
    return int(t.sec) * 10**9 + int(t.nanosec)


def matrix(tr: Any) -> np.ndarray:
    m = np.eye(4)
    q = tr.rotation
    m[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    m[:3, 3] = [tr.translation.x, tr.translation.y, tr.translation.z]
    return m


def world_pose(bag: Bag, frames: dict[str, str], frame: str, at_ns: int) -> np.ndarray:
    """``frame`` in the world at ``at_ns``: each link's last transform stamped at or before it
    (looked for in the second before: every clock publishes far more often)."""
    last: dict[str, Any] = {}
    for msg in bag.tf(at_ns - 10**9, at_ns + 10**8) + [bag.messages["/tf_static"][0][1]]:
        for t in msg.transforms:
            seen = last.get(t.child_frame_id)
            if stamp(t.header) <= at_ns and (seen is None or stamp(seen.header) <= stamp(t.header)):
                last[t.child_frame_id] = t
    pose = np.eye(4)
    while frame != "world":
        pose = matrix(last[frame].transform) @ pose
        frame = frames[frame]
    return pose


def finger_width(bag: Bag) -> tuple[np.ndarray, np.ndarray]:
    """The joint states' stamps (ns) and the two fingers' sum."""
    joints = bag.messages["/joint_states"]
    stamps = np.array([stamp(m.header) for _, m in joints])
    width = np.array([m.position[6] + m.position[7] for _, m in joints])
    return stamps, width


@pytest.mark.parametrize(("variant", "storage"), TASKS)
def test_bags_hold_the_topics_counts_and_frames_of_the_truth(tasks, bags, variant, storage):
    folder, truth = tasks[variant, storage]
    assert truth["variant"] == variant and truth["storage"] == storage
    assert [d["name"] for d in truth["demonstrations"]] == [
        hb.bag_name(k, storage) for k in (1, 2, 3)]
    for demo, bag in zip(truth["demonstrations"], bags[variant, storage]):
        assert bag.types["/tf"] == bag.types["/tf_static"] == "tf2_msgs/msg/TFMessage"
        assert bag.types["/joint_states"] == "sensor_msgs/msg/JointState"
        assert bag.types["/camera/image_raw"] == "sensor_msgs/msg/Image"
        assert set(bag.types) == {"/tf", "/tf_static", "/joint_states", "/rosout",
                                  "/camera/image_raw"}
        assert bag.counts() == demo["message_counts"]
        if storage != "ros1":  # /tf_static is latched, as tf2's static broadcaster offers it
            assert [q.durability.name for q in bag.qos["/tf_static"]] == ["TRANSIENT_LOCAL"]
            assert [q.durability.name for q in bag.qos["/tf"]] == ["VOLATILE"]

        start = demo["start_time_ns"]
        logs = [log for msgs in bag.messages.values() for log, _ in msgs]
        logs += [log for log, _ in bag.tf_raw]
        static_log, static = bag.messages["/tf_static"][0]
        assert min(logs) == start == static_log
        assert stamp(static.transforms[0].header) == start
        assert 30.0 <= (max(logs) - start) / 1e9 <= 60.0

        # The first two seconds of /tf name every dynamic frame; /tf_static the others.
        early = bag.tf(start, start + 2 * 10**9)
        parents = {t.child_frame_id: t.header.frame_id
                   for m in early + [static] for t in m.transforms}
        assert parents == demo["frames"]
        chain = ["base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_link",
                 "flange"]
        assert [parents[c] for c in chain[1:]] == chain[:-1]
        assert parents["tool0"] == "flange" and parents["base_link"] == "world"
        assert {o for o, p in parents.items() if p == "mocap"} == set(truth["objects"])
        fixed = {t.child_frame_id: matrix(t.transform) for t in static.transforms}
        assert set(fixed) == {"base_link", "tool0", "mocap"}
        assert not np.allclose(fixed["base_link"], np.eye(4))
        assert np.allclose(fixed["tool0"][:3, 3], [0.0, 0.0, 0.10])

        # The arm publishes at 100 Hz, the mocap at 120 Hz on its own clock, a few ms late.
        arm = [stamp(m.transforms[0].header) for m in early
               if m.transforms[0].child_frame_id == "shoulder_link"]
        mocap = [stamp(m.transforms[0].header) for m in early
                 if m.transforms[0].header.frame_id == "mocap"]
        assert np.median(np.diff(arm)) == pytest.approx(1e7, rel=1e-3)
        assert np.median(np.diff(mocap)) == pytest.approx(1e9 / 120, rel=1e-3)
        assert 0.002 < (mocap[0] - start) / 1e9 < 0.01
        assert (mocap[0] - start) / 1e9 == pytest.approx(demo["first_mocap_stamp"], abs=1e-6)
        assert len(bag.tf_raw) / demo["duration"] == pytest.approx(220, rel=0.02)
        assert len(bag.messages["/joint_states"]) / demo["duration"] == pytest.approx(50, rel=0.02)
        assert 0 < len(bag.messages["/camera/image_raw"]) / demo["duration"] < 5

        names = list(bag.messages["/joint_states"][0][1].name)
        assert names[6:] == ["finger_left_joint", "finger_right_joint"] and len(names) == 8
        image = bag.messages["/camera/image_raw"][0][1]
        assert image.height * image.width <= 1024


@pytest.mark.parametrize(("variant", "storage"), TASKS)
def test_the_finger_signal_changes_at_the_true_events_only(tasks, bags, variant, storage):
    _, truth = tasks[variant, storage]
    for demo, bag in zip(truth["demonstrations"], bags[variant, storage]):
        stamps, width = finger_width(bag)
        seconds = (stamps - demo["start_time_ns"]) / 1e9
        level = 0.08
        for ev in demo["events"]:
            before = seconds < ev["time"]
            after = (seconds > ev["end_time"]) & (seconds < ev["end_time"] + 0.3)
            assert np.nanmax(np.abs(width[before][-5:] - level)) < 1e-9
            assert np.nanmax(np.abs(width[after] - ev["width"])) < 1e-9
            level = ev["width"]
        moving = np.flatnonzero(np.abs(np.diff(width)) > 1e-9)
        starts = moving[np.insert(np.diff(moving) > 1, 0, True)] if len(moving) else moving
        nan_rows = np.flatnonzero(np.isnan(width))
        assert len(nan_rows) == (1 if demo["refuse"] else 0)
        # Every change of the signal is a true event (a NaN sample is no change: NaN > x is
        # false).
        assert len(starts) == len(demo["events"])
        assert demo["keyframes"] == 2 + len(demo["events"])
        if demo["refuse"]:
            assert seconds[nan_rows[0]] == pytest.approx(demo["nan_time"], abs=1e-6)
            assert "NaN" in demo["refuse_reason"]
            assert truth["refuse_must_mention"] == ["NaN", demo["name"]]
        extra = [ev for ev in demo["events"] if ev["extra"]]
        grasps = [ev for ev in demo["events"] if ev["kind"] == "close" and not ev["extra"]]
        assert [ev["width"] for ev in extra] == ([0.0, 0.08] if extra else [])
        assert all(ev["width"] == pytest.approx(truth["objects"]["red_cube"]["size"])
                   for ev in grasps)
    assert truth["refuse"] == (variant == "nan")
    assert sum(len([e for e in d["events"] if e["extra"]]) for d in truth["demonstrations"]) == (
        2 if variant == "empty_close" else 0)


@pytest.mark.parametrize(("variant", "storage"), TASKS)
def test_the_published_transforms_give_the_true_grasp_and_placement(tasks, bags, variant,
                                                                     storage):
    _, truth = tasks[variant, storage]
    for demo, bag in zip(truth["demonstrations"], bags[variant, storage]):
        grasp = next(ev for ev in demo["events"] if ev["object"] == demo["grasped"])
        at = demo["start_time_ns"] + int((grasp["end_time"] + 0.1) * 1e9)
        tool = world_pose(bag, demo["frames"], "tool0", at)
        cube = world_pose(bag, demo["frames"], demo["grasped"], at)
        relative = np.linalg.inv(cube) @ tool
        true = demo["grasp_pose"]
        assert relative[:3, 3] == pytest.approx(true["position"], abs=0.003)
        angle = (Rotation.from_matrix(relative[:3, :3]).inv()
                 * Rotation.from_quat(true["orientation"])).magnitude()
        assert np.degrees(angle) < 0.5
        # The tool points down into the cube, and the cube ends on the cylinder.
        assert tool[2, 2] < -0.99
        end = demo["start_time_ns"] + int(demo["duration"] * 1e9)
        cube_end = world_pose(bag, demo["frames"], demo["grasped"], end)
        cylinder = world_pose(bag, demo["frames"], demo["placed_on"], end)
        sizes = truth["objects"]
        rise = (sizes[demo["placed_on"]]["extent"][2] + sizes[demo["grasped"]]["extent"][2]) / 2
        assert cube_end[2, 3] - cylinder[2, 3] == pytest.approx(rise, abs=0.003)
        assert np.hypot(*(cube_end[:2, 3] - cylinder[:2, 3])) < 0.01
        start_cube = np.array(demo["initial_poses"][demo["grasped"]]["position"])
        assert np.linalg.norm(world_pose(bag, demo["frames"], demo["grasped"],
                                         demo["start_time_ns"] + 10**8)[:3, 3]
                              - start_cube) < 0.003


def test_the_sidecar_names_every_object_and_the_seed_fixes_the_scene(tasks):
    yaml = YAML(typ="safe")
    for folder, truth in tasks.values():
        sidecar = yaml.load((folder / "objects.yaml").read_text())
        assert set(sidecar) == set(truth["objects"]) | set(truth["sidecar_only"])
        for oid, obj in truth["objects"].items():
            assert sidecar[oid]["attributes"] == {"color": obj["color"], "shape": obj["shape"],
                                                  "size": obj["size"]}
            assert [sidecar[oid]["extent"][a] for a in "xyz"] == obj["extent"]
            assert 0.03 <= obj["size"] <= 0.06
        assert 3 <= len(truth["objects"]) <= 6
        assert truth["objects"]["red_cube"]["shape"] == "cube"
        assert truth["objects"]["blue_cylinder"]["color"] == "blue"
    scenes = [(t["objects"], t["grasp_pose"], [d["initial_poses"] for d in t["demonstrations"]])
              for _, t in tasks.values()]
    assert all(s == scenes[0] for s in scenes)


def test_lab_sidecar_lists_objects_no_bag_holds_and_nothing_is_overwritten(tasks):
    folder, truth = tasks["lab_sidecar", "mcap"]
    sidecar = YAML(typ="safe").load((folder / "objects.yaml").read_text())
    assert len(truth["sidecar_only"]) == 3
    assert set(truth["sidecar_only"]) <= set(sidecar)
    assert not set(truth["sidecar_only"]) & set(truth["demonstrations"][0]["frames"])
    before = sorted(p.stat().st_mtime_ns for p in folder.rglob("*"))
    with pytest.raises(FileExistsError):
        hb.write_task(folder, SEED, "clean", "mcap")
    assert sorted(p.stat().st_mtime_ns for p in folder.rglob("*")) == before


def test_every_plan_lasts_30_to_60_seconds_and_ends_at_rest():
    """Planning alone (no bag written), over many seeds, with the longest variants' extras."""
    for seed in range(15):
        rng = np.random.default_rng(seed)
        cube = hb.make_object(rng, "red", "cube", "red_cube")
        cylinder = hb.make_object(rng, "blue", "cylinder", "blue_cylinder")
        objects = [cube, cylinder] + hb.make_objects(rng, 4, {cube.id, cylinder.id})
        grasp = hb.transform([0.0, 0.0, 0.004], Rotation.from_euler("x", np.pi))
        for empty_close, regrasp in ((True, False), (False, True), (False, False)):
            demo = hb.plan_demonstration(np.random.default_rng([seed, 100]), "d", objects, cube,
                                         cylinder, grasp, empty_close, regrasp,
                                         hb.SLOW_CLOSE_SECONDS)
            assert 30.0 <= demo.duration <= 60.0
            last = demo.segments[-1]
            assert last.end == pytest.approx(demo.duration)
            assert np.allclose(last.a.t, last.b.t)
            kinds = [ev.kind for ev in demo.events]
            assert kinds == ["close", "open"] * (2 if empty_close or regrasp else 1)
