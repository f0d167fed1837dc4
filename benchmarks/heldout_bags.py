"""Held-out robot bags: pick-and-place demonstrations published as a real arm publishes them.

Written from the task description and the user documentation alone (docs/ros.md,
docs/formats.md), without the project's code or tests, so that its bags do not share the
blind spots of the bags the tests write. One task ("put the red cube on the blue cylinder")
is one folder:

* ``demo_1``, ``demo_2``, ``demo_3``: one bag per demonstration (a ROS 2 bag folder of MCAP
  or sqlite3 storage, or a ROS 1 ``.bag`` file);
* ``objects.yaml``: the sidecar, object id (= mocap frame) -> attributes and extent;
* ``truth.json``: what an importer should recover (gripper events, keyframes, the grasped
  and supporting objects, the grasp pose of ``tool0`` relative to the cube, refusals).

Each bag holds what a lab's recording holds: ``/tf`` at 100 Hz for the arm's chain
``base_link -> shoulder_link -> upper_arm_link -> forearm_link -> wrist_link -> flange``
(four dynamic links), the motion-capture frames (children of ``mocap``) on ``/tf`` at
120 Hz on their own clock with 0.5 mm of noise, ``/tf_static`` with ``world -> base_link``,
``flange -> tool0`` and ``world -> mocap``, ``/joint_states`` at 50 Hz (six arm joints, then
``finger_left_joint`` and ``finger_right_joint``, 0.0 closed to 0.04 open each), and
``/rosout`` and ``/camera/image_raw`` as clutter. Message stamps differ from the recording
times by a small transport latency.

Usage::

    python benchmarks/heldout_bags.py OUT --seed 0 --variant clean --storage mcap
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.rosbag2.metadata import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from scipy.spatial.transform import Rotation, Slerp

VARIANTS = ("clean", "noise03", "noise4", "slow", "jitter", "empty_close", "regrasp",
            "lab_sidecar", "nan")
STORAGES = ("mcap", "sqlite3", "ros1")
DEMONSTRATIONS = 3
TASK = "put the red cube on the blue cylinder"

ARM_LINKS = ("base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_link",
             "flange")
ARM_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
              "wrist_2_joint", "wrist_3_joint")
FINGER_JOINTS = ("finger_left_joint", "finger_right_joint")
FINGER_OPEN = 0.04  # per finger (m); the opening width is the sum of both
TOOL_OFFSET = 0.10  # flange -> tool0 along z (m)
TABLE_TOP = 0.72  # world z of the table surface (m)

ARM_RATE, MOCAP_RATE, JOINT_RATE, CAMERA_RATE, ROSOUT_RATE = 100.0, 120.0, 50.0, 2.0, 1.0
MOCAP_NOISE = 0.0005  # m, per axis
MOCAP_ANGLE_NOISE = np.radians(0.05)  # per axis
FINGER_NOISE = {"noise03": 0.0003, "noise4": 0.004}
CLOSE_SECONDS, SLOW_CLOSE_SECONDS, OPEN_SECONDS = 0.4, 1.5, 0.4
JITTER = 0.002  # m, the open plateau's spikes

COLORS = ("red", "blue", "green", "yellow", "orange", "purple", "white", "black")
SHAPES = ("cube", "cylinder", "sphere")
IMAGE_WIDTH, IMAGE_HEIGHT = 32, 24
FIRST_STAMP_NS = 1_734_000_000_000_000_000
SECONDS_BETWEEN_BAGS = 300


# --- rigid transforms -------------------------------------------------------------------------

@dataclass(frozen=True)
class Transform:
    """One rigid transform, or a stack of them (``t`` of shape (3,) or (n, 3))."""

    t: np.ndarray
    r: Rotation

    def __matmul__(self, other: Transform) -> Transform:
        return Transform(self.t + self.r.apply(other.t), self.r * other.r)

    def inv(self) -> Transform:
        r_inv = self.r.inv()
        return Transform(-r_inv.apply(self.t), r_inv)

    def quat(self) -> np.ndarray:
        """Quaternions (x, y, z, w), w >= 0."""
        q = self.r.as_quat()
        return np.where(q[..., 3:4] < 0, -q, q)


def transform(t: Sequence[float] | np.ndarray, r: Rotation | None = None) -> Transform:
    return Transform(np.asarray(t, dtype=float), Rotation.identity() if r is None else r)


def about(axis: str, angle: float | np.ndarray) -> Rotation:
    """The rotation(s) by ``angle`` about one axis; an array of angles gives a stack."""
    angle = np.asarray(angle, dtype=float)
    return Rotation.from_euler(axis, angle[:, None] if angle.ndim else float(angle))


def rz(angle: float | np.ndarray) -> Rotation:
    return about("z", angle)


def pose_dict(tr: Transform) -> dict[str, list[float]]:
    return {"position": [float(v) for v in tr.t], "orientation": [float(v) for v in tr.quat()]}


# --- the scene ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class SceneObject:
    id: str
    color: str
    shape: str
    size: float  # m: a cube's edge, a cylinder's diameter, a sphere's diameter
    extent: tuple[float, float, float]

    def sidecar_entry(self) -> str:
        x, y, z = self.extent
        return (f"{self.id}:\n  attributes: {{color: {self.color}, shape: {self.shape}, "
                f"size: {self.size}}}\n  extent: {{x: {x}, y: {y}, z: {z}}}\n")


def make_object(rng: np.random.Generator, color: str, shape: str, oid: str) -> SceneObject:
    size = round(float(rng.uniform(0.03, 0.06)), 3)
    height = round(float(rng.uniform(0.03, 0.06)), 3) if shape == "cylinder" else size
    return SceneObject(oid, color, shape, size, (size, size, height))


def make_objects(rng: np.random.Generator, count: int, taken: set[str]) -> list[SceneObject]:
    """``count`` distractors: neither red cubes nor blue cylinders, ids unique among ``taken``."""
    pairs = [(c, s) for c in COLORS for s in SHAPES if (c, s) not in (("red", "cube"),
                                                                     ("blue", "cylinder"))]
    chosen = rng.choice(len(pairs), size=count, replace=False)
    out = []
    for i in chosen:
        color, shape = pairs[int(i)]
        oid = f"{color}_{shape}"
        while oid in taken:
            oid += "_b"
        taken.add(oid)
        out.append(make_object(rng, color, shape, oid))
    return out


def place_objects(rng: np.random.Generator, objects: Sequence[SceneObject]) -> dict[str, Transform]:
    """Resting poses on the table, centres at least 12 cm apart (so a grasp is unambiguous)."""
    poses: dict[str, Transform] = {}
    for obj in objects:
        for _ in range(1000):
            xy = rng.uniform([0.30, -0.25], [0.70, 0.30])
            if all(np.hypot(*(xy - p.t[:2])) > 0.12 for p in poses.values()):
                break
        else:  # pragma: no cover - the table is far larger than six objects need
            raise RuntimeError("no room on the table")
        yaw = rng.uniform(-np.pi / 4, np.pi / 4)
        poses[obj.id] = transform([xy[0], xy[1], TABLE_TOP + obj.extent[2] / 2], rz(yaw))
    return poses


# --- the demonstration's plan -----------------------------------------------------------------

@dataclass(frozen=True)
class Segment:
    start: float
    end: float
    a: Transform
    b: Transform


@dataclass(frozen=True)
class GripperEvent:
    time: float  # the command: the fingers start to move
    end: float  # the fingers have stopped
    kind: str  # "open" | "close"
    finger: float  # where each finger stops (m)
    object: str | None  # the object the fingers hold from this close, or None
    extra: bool  # part of no pick or place (an empty close and its open)


@dataclass
class _Planner:
    """Builds one demonstration: the tool's path and the gripper's commands, in time order."""

    rng: np.random.Generator
    pose: Transform
    speed: float
    time: float = 0.0
    segments: list[Segment] = field(default_factory=list)
    events: list[GripperEvent] = field(default_factory=list)

    def move(self, target: Transform, speed: float | None = None) -> None:
        dist = float(np.linalg.norm(target.t - self.pose.t))
        angle = float((self.pose.r.inv() * target.r).magnitude())
        duration = max(dist / (speed or self.speed), angle / 0.8, 0.6)
        self.segments.append(Segment(self.time, self.time + duration, self.pose, target))
        self.time += duration
        self.pose = target

    def pause(self, low: float = 0.3, high: float = 2.0) -> None:
        self.hold(float(self.rng.uniform(low, high)))

    def hold(self, duration: float) -> None:
        self.segments.append(Segment(self.time, self.time + duration, self.pose, self.pose))
        self.time += duration

    def gripper(self, kind: str, finger: float, duration: float, obj: str | None,
                extra: bool = False) -> None:
        self.events.append(GripperEvent(self.time, self.time + duration, kind, finger, obj, extra))
        self.hold(duration)


def lifted(pose: Transform, height: float) -> Transform:
    return Transform(pose.t + np.array([0.0, 0.0, height]), pose.r)


def tool_path(segments: Sequence[Segment], times: np.ndarray) -> Transform:
    """The tool's pose at ``times``: minimum-jerk position, slerped orientation per segment."""
    positions = np.empty((len(times), 3))
    quats = np.empty((len(times), 4))
    ends = np.array([s.end for s in segments])
    index = np.minimum(np.searchsorted(ends, times, side="right"), len(segments) - 1)
    for k, seg in enumerate(segments):
        sel = index == k
        if not sel.any():
            continue
        tau = np.clip((times[sel] - seg.start) / (seg.end - seg.start), 0.0, 1.0)
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        positions[sel] = seg.a.t + np.outer(s, seg.b.t - seg.a.t)
        both = Rotation.concatenate([seg.a.r, seg.b.r])
        quats[sel] = Slerp([0.0, 1.0], both)(s).as_quat()
    return Transform(positions, Rotation.from_quat(quats))


def finger_path(events: Sequence[GripperEvent], times: np.ndarray) -> np.ndarray:
    """Each finger's position at ``times`` (both fingers move alike; noise is added later)."""
    finger = np.full(len(times), FINGER_OPEN)
    level = FINGER_OPEN
    for ev in events:
        tau = np.clip((times - ev.time) / (ev.end - ev.time), 0.0, 1.0)
        s = tau * tau * (3 - 2 * tau)
        after = times >= ev.time
        finger[after] = level + (ev.finger - level) * s[after]
        level = ev.finger
    return finger


@dataclass(frozen=True)
class Demonstration:
    name: str
    segments: tuple[Segment, ...]
    events: tuple[GripperEvent, ...]
    duration: float
    rest: dict[str, Transform]  # every object's pose before the demonstration
    cube: str
    cylinder: str
    grasp: Transform  # tool0 in the cube's frame while it is held
    place: Transform  # the cube's pose on the cylinder, world frame


def plan_demonstration(rng: np.random.Generator, name: str, objects: Sequence[SceneObject],
                       cube: SceneObject, cylinder: SceneObject, grasp: Transform,
                       empty_close: bool, regrasp: bool, close_seconds: float) -> Demonstration:
    rest = place_objects(rng, objects)
    down = Rotation.from_euler("x", np.pi)
    home = transform([0.30, -0.20, TABLE_TOP + 0.40], rz(rng.uniform(-0.3, 0.3)) * down)
    plan = _Planner(rng, home, speed=float(rng.uniform(0.10, 0.20)))
    descend = float(rng.uniform(0.03, 0.06))
    plan.hold(float(rng.uniform(1.0, 3.0)))
    if empty_close:
        # 28 cm above the table (over 25 cm from every object centre), over the emptiest of
        # 200 spots tried.
        spots = rng.uniform([0.2, -0.3], [0.8, 0.4], (200, 2))
        clearance = np.min([np.hypot(*(spots - q.t[:2]).T) for q in rest.values()], axis=0)
        spot = spots[int(np.argmax(clearance))]
        plan.move(transform([spot[0], spot[1], TABLE_TOP + 0.28], home.r))
        plan.pause(0.5, 1.0)
        plan.gripper("close", 0.0, close_seconds, None, extra=True)
        plan.pause(0.5, 1.0)
        plan.gripper("open", FINGER_OPEN, OPEN_SECONDS, None, extra=True)
        plan.pause(0.5, 1.0)
    at_cube = rest[cube.id] @ grasp
    height = float(rng.uniform(0.10, 0.15))
    plan.move(lifted(at_cube, height))
    plan.pause()
    plan.move(at_cube, descend)
    plan.pause()
    plan.gripper("close", cube.size / 2, close_seconds, cube.id)
    plan.pause(0.5, 1.5)
    if regrasp:
        plan.gripper("open", FINGER_OPEN, OPEN_SECONDS, None)
        plan.pause(0.4, 1.0)
        plan.gripper("close", cube.size / 2, close_seconds, cube.id)
        plan.pause(0.5, 1.5)
    plan.move(lifted(at_cube, height), descend)
    plan.pause()
    top = rest[cylinder.id].t[2] + cylinder.extent[2] / 2
    offset = rng.uniform(-0.004, 0.004, 2)
    place = transform([rest[cylinder.id].t[0] + offset[0], rest[cylinder.id].t[1] + offset[1],
                       top + cube.extent[2] / 2], rz(rng.uniform(-np.pi / 4, np.pi / 4)))
    at_place = place @ grasp
    plan.move(lifted(at_place, height + 0.02))
    plan.pause()
    plan.move(at_place, descend)
    plan.pause()
    plan.gripper("open", FINGER_OPEN, OPEN_SECONDS, None)
    plan.pause()
    plan.move(lifted(at_place, height), descend)
    plan.pause()
    plan.move(home)
    duration = float(rng.uniform(max(30.0, plan.time + 1.0), max(60.0, plan.time + 1.0)))
    plan.hold(duration - plan.time)
    return Demonstration(name, tuple(plan.segments), tuple(plan.events), duration, rest,
                         cube.id, cylinder.id, grasp, place)


def held_intervals(demo: Demonstration) -> list[tuple[float, float]]:
    """When the cube moves with the hand: from each close on it to the next open."""
    out, since = [], None
    for ev in demo.events:
        if ev.kind == "close" and ev.object is not None:
            since = ev.time
        elif ev.kind == "open" and since is not None:
            out.append((since, ev.time))
            since = None
    return out


def object_poses(demo: Demonstration, oid: str, times: np.ndarray) -> Transform:
    """An object's true pose (world) at ``times``; only the cube ever moves."""
    n = len(times)
    start = demo.rest[oid]
    positions = np.tile(start.t, (n, 1))
    quats = np.tile(start.r.as_quat(), (n, 1))
    if oid == demo.cube:
        intervals = held_intervals(demo)
        for begin, end in intervals:
            sel = (times >= begin) & (times < end)
            if sel.any():
                carried = tool_path(demo.segments, times[sel]) @ demo.grasp.inv()
                positions[sel], quats[sel] = carried.t, carried.r.as_quat()
        if intervals:
            after = times >= intervals[-1][1]
            positions[after], quats[after] = demo.place.t, demo.place.r.as_quat()
    return Transform(positions, Rotation.from_quat(quats))


# --- the arm's kinematic chain ------------------------------------------------------------------

@dataclass(frozen=True)
class ArmState:
    links: tuple[Transform, ...]  # parent -> child for each consecutive pair of ARM_LINKS
    joints: np.ndarray  # (n, 6) joint positions


def arm_state(base: Transform, tool: Transform) -> ArmState:
    """Link transforms whose composition puts ``tool0`` exactly on ``tool`` (world frame).

    The pan, lift, elbow and wrist roll are smooth functions of where the flange is; the
    wrist link takes whatever remains, so the chain composes to the planned pose exactly.
    """
    flange = base.inv() @ tool @ transform([0, 0, TOOL_OFFSET]).inv()
    n = len(flange.t)
    pan = np.arctan2(flange.t[:, 1], flange.t[:, 0])
    reach = np.hypot(flange.t[:, 0], flange.t[:, 1])
    lift = -0.6 - 0.8 * (reach - 0.4)
    elbow = 1.2 + 0.5 * (flange.t[:, 2] - 0.3)
    roll = 0.3 * np.sin(pan)

    def offset(x: float, y: float, z: float) -> np.ndarray:
        return np.tile([x, y, z], (n, 1))

    shoulder = Transform(offset(0, 0, 0.089), rz(pan))
    upper = Transform(offset(0, 0.135, 0), about("y", lift))
    forearm = Transform(offset(0.425, 0, 0), about("y", elbow))
    wrist_flange = Transform(offset(0, 0, 0.09), rz(roll))
    wrist = (shoulder @ upper @ forearm).inv() @ flange @ wrist_flange.inv()
    # wrist_1 and wrist_2 read the remainder's first two angles: plausible joint values; the
    # transforms, not these, are what the chain composes.
    euler = wrist.r.as_euler("yzy")
    joints = np.column_stack([pan, lift, elbow, euler[:, 0], euler[:, 1], roll])
    return ArmState((shoulder, upper, forearm, wrist, wrist_flange), joints)


# --- messages -----------------------------------------------------------------------------------

TF_MESSAGE_ROS1 = "geometry_msgs/TransformStamped[] transforms\n"


def typestore_for(storage: str) -> Typestore:
    """Humble's types for ROS 2; Noetic's for ROS 1, with the tf2_msgs/TFMessage it lacks."""
    if storage != "ros1":
        return get_typestore(Stores.ROS2_HUMBLE)
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(TF_MESSAGE_ROS1, "tf2_msgs/msg/TFMessage"))
    return store


@dataclass
class _MessageMaker:
    """Message objects of one typestore; ROS 1 headers count their own ``seq``."""

    store: Typestore
    ros1: bool
    seq: dict[str, int] = field(default_factory=dict)

    def cls(self, name: str) -> Any:
        return self.store.types[name]

    def stamp(self, ns: int) -> Any:
        return self.cls("builtin_interfaces/msg/Time")(sec=ns // 10**9, nanosec=ns % 10**9)

    def header(self, topic: str, ns: int, frame: str) -> Any:
        header = self.cls("std_msgs/msg/Header")
        if not self.ros1:
            return header(stamp=self.stamp(ns), frame_id=frame)
        self.seq[topic] = self.seq.get(topic, -1) + 1
        return header(seq=self.seq[topic], stamp=self.stamp(ns), frame_id=frame)

    def tf(self, topic: str, ns: int, parent: Sequence[str], child: Sequence[str],
           t: np.ndarray, q: np.ndarray) -> Any:
        vec, quat = self.cls("geometry_msgs/msg/Vector3"), self.cls("geometry_msgs/msg/Quaternion")
        stamped = self.cls("geometry_msgs/msg/TransformStamped")
        tr = self.cls("geometry_msgs/msg/Transform")
        # One header per parent frame: the transforms of one message share their stamp.
        headers = {p: self.header(topic, ns, p) for p in dict.fromkeys(parent)}
        transforms = [
            stamped(header=headers[p], child_frame_id=c,
                    transform=tr(translation=vec(x=tt[0], y=tt[1], z=tt[2]),
                                 rotation=quat(x=qq[0], y=qq[1], z=qq[2], w=qq[3])))
            for p, c, tt, qq in zip(parent, child, np.asarray(t).tolist(), np.asarray(q).tolist())]
        return self.cls("tf2_msgs/msg/TFMessage")(transforms=transforms)

    def joints(self, ns: int, names: Sequence[str], position: np.ndarray,
               velocity: np.ndarray) -> Any:
        return self.cls("sensor_msgs/msg/JointState")(
            header=self.header("/joint_states", ns, ""), name=list(names), position=position,
            velocity=velocity, effort=np.zeros(len(names)))

    def image(self, ns: int, pixels: np.ndarray) -> Any:
        return self.cls("sensor_msgs/msg/Image")(
            header=self.header("/camera/image_raw", ns, "camera_optical_frame"),
            height=IMAGE_HEIGHT, width=IMAGE_WIDTH, encoding="rgb8", is_bigendian=0,
            step=3 * IMAGE_WIDTH, data=pixels)

    def log(self, ns: int, text: str) -> Any:
        if self.ros1:
            return self.cls("rosgraph_msgs/msg/Log")(
                header=self.header("/rosout", ns, ""), level=2, name="/pick_place", msg=text,
                file="pick_place.py", function="run", line=42, topics=["/joint_states"])
        return self.cls("rcl_interfaces/msg/Log")(
            stamp=self.stamp(ns), level=20, name="pick_place", msg=text, file="pick_place.py",
            function="run", line=42)


TYPES = {"/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
         "/joint_states": "sensor_msgs/msg/JointState", "/camera/image_raw": "sensor_msgs/msg/Image"}


def rosout_type(storage: str) -> str:
    return "rosgraph_msgs/msg/Log" if storage == "ros1" else "rcl_interfaces/msg/Log"


@dataclass(frozen=True)
class Record:
    log_ns: int  # when the recorder received it
    topic: str
    message: Any


def ticks(rate: float, start: float, duration: float) -> np.ndarray:
    return start + np.arange(int(np.floor((duration - start) * rate)) + 1) / rate


@dataclass(frozen=True)
class Rig:
    """What stays put for a whole task: the arm's base and the motion-capture origin."""

    base: Transform
    mocap: Transform


def finger_signals(rng: np.random.Generator, demo: Demonstration, times: np.ndarray,
                   variant: str) -> np.ndarray:
    """Both fingers' positions (n, 2) as the joints report them, with the variant's flaws."""
    finger = finger_path(demo.events, times)
    both = np.column_stack([finger, finger])
    if variant in FINGER_NOISE:
        both = both + rng.normal(0.0, FINGER_NOISE[variant], both.shape)
    if variant == "jitter":
        plateau = np.flatnonzero(finger == FINGER_OPEN)
        starts = plateau[rng.random(len(plateau)) < 0.5 / JOINT_RATE]  # about one in 2 s
        for i in starts:
            length = int(rng.integers(1, 4))
            fingers = [[0], [1], [0, 1]][int(rng.integers(3))]
            both[i:i + length, fingers] += rng.choice([-JITTER, JITTER])
    return both


def demonstration_records(rng: np.random.Generator, maker: _MessageMaker, rig: Rig,
                          demo: Demonstration, objects: Sequence[SceneObject], t0_ns: int,
                          variant: str, nan: bool) -> tuple[list[Record], dict[str, Any]]:
    """Every message of one bag, and what the truth says about them."""

    def ns(seconds: np.ndarray | float) -> np.ndarray:
        return t0_ns + np.round(np.asarray(seconds) * 1e9).astype(np.int64)

    def latency(count: int, low: float, high: float) -> np.ndarray:
        return rng.uniform(low, high, count)

    records: list[Record] = []
    # /tf_static, latched, is the bag's first message: stamp and recording time t0.
    static = [("world", "base_link", rig.base), ("flange", "tool0", transform([0, 0, TOOL_OFFSET])),
              ("world", "mocap", rig.mocap)]
    records.append(Record(t0_ns, "/tf_static", maker.tf(
        "/tf_static", t0_ns, [s[0] for s in static], [s[1] for s in static],
        np.array([s[2].t for s in static]), np.array([s[2].quat() for s in static]))))

    arm_times = ticks(ARM_RATE, 0.002, demo.duration)
    arm = arm_state(rig.base, tool_path(demo.segments, arm_times))
    arm_log = arm_times + latency(len(arm_times), 0.0003, 0.0015)
    arm_t = np.stack([link.t for link in arm.links], axis=1)  # (ticks, links, 3)
    arm_q = np.stack([link.quat() for link in arm.links], axis=1)
    for k, (stamp, log) in enumerate(zip(ns(arm_times), ns(arm_log))):
        records.append(Record(int(log), "/tf", maker.tf("/tf", int(stamp), ARM_LINKS[:-1],
                                                       ARM_LINKS[1:], arm_t[k], arm_q[k])))

    mocap_offset = float(rng.uniform(0.003, 0.008))
    mocap_times = ticks(MOCAP_RATE, mocap_offset, demo.duration)
    seen = []
    for obj in objects:
        in_mocap = rig.mocap.inv() @ object_poses(demo, obj.id, mocap_times)
        noise = Rotation.from_rotvec(rng.normal(0.0, MOCAP_ANGLE_NOISE, (len(mocap_times), 3)))
        seen.append(Transform(in_mocap.t + rng.normal(0.0, MOCAP_NOISE, in_mocap.t.shape),
                              in_mocap.r * noise))
    mocap_log = mocap_times + latency(len(mocap_times), 0.002, 0.004)
    ids = [o.id for o in objects]
    seen_t = np.stack([s.t for s in seen], axis=1)
    seen_q = np.stack([s.quat() for s in seen], axis=1)
    for k, (stamp, log) in enumerate(zip(ns(mocap_times), ns(mocap_log))):
        records.append(Record(int(log), "/tf", maker.tf("/tf", int(stamp), ["mocap"] * len(ids),
                                                       ids, seen_t[k], seen_q[k])))

    joint_times = ticks(JOINT_RATE, 0.001, demo.duration)
    arm_joints = arm_state(rig.base, tool_path(demo.segments, joint_times)).joints
    fingers = finger_signals(rng, demo, joint_times, variant)
    clean = np.column_stack([arm_joints, finger_path(demo.events, joint_times)[:, None]
                             * np.ones((1, 2))])
    velocity = np.gradient(clean, joint_times, axis=0)
    position = np.column_stack([arm_joints, fingers])
    nan_time = None
    if nan:
        k = int(rng.integers(len(joint_times) // 3, 2 * len(joint_times) // 3))
        position[k, len(ARM_JOINTS)] = np.nan
        nan_time = float(joint_times[k])
    joint_log = joint_times + latency(len(joint_times), 0.0003, 0.001)
    for k, (stamp, log) in enumerate(zip(ns(joint_times), ns(joint_log))):
        records.append(Record(int(log), "/joint_states", maker.joints(
            int(stamp), ARM_JOINTS + FINGER_JOINTS, position[k].copy(), velocity[k].copy())))

    camera_times = ticks(CAMERA_RATE, 0.05, demo.duration - 0.05)
    for stamp in camera_times:
        pixels = rng.integers(0, 256, IMAGE_WIDTH * IMAGE_HEIGHT * 3, dtype=np.uint8)
        records.append(Record(int(ns(stamp + 0.02)), "/camera/image_raw",
                              maker.image(int(ns(stamp)), pixels)))

    said = [(float(t), f"following the trajectory, t = {t:.1f} s")
            for t in ticks(ROSOUT_RATE, 0.5, demo.duration - 0.5)]
    said += [(ev.time + 0.001, f"gripper: {ev.kind}") for ev in demo.events]
    for t, text in sorted(said):
        records.append(Record(int(ns(t + 0.0005)), "/rosout", maker.log(int(ns(t)), text)))

    records.sort(key=lambda r: r.log_ns)
    counts: dict[str, int] = {}
    for r in records:
        counts[r.topic] = counts.get(r.topic, 0) + 1
    frames = {child: parent for parent, child, _ in static}
    frames.update(zip(ARM_LINKS[1:], ARM_LINKS[:-1]))
    frames.update({oid: "mocap" for oid in ids})
    info = {"message_counts": counts, "frames": frames,
            "first_mocap_stamp": mocap_offset, "last_message": (records[-1].log_ns - t0_ns) / 1e9,
            "nan_time": nan_time}
    return records, info


def offered_qos(topic: str) -> Qos:
    """What ROS 2 publishers offer: /tf_static latched (transient local, depth 1), the camera
    best effort (sensor data), the rest reliable."""
    latched = topic == "/tf_static"
    reliability = QosReliability.BEST_EFFORT if topic == "/camera/image_raw" else (
        QosReliability.RELIABLE)
    durability = QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE
    default = QosTime(sec=0, nsec=0)
    return Qos(QosHistory.KEEP_LAST, 1 if latched else 100, reliability, durability, default,
               default, QosLiveliness.AUTOMATIC, default, False)


def write_bag(path: Path, storage: str, store: Typestore, records: Sequence[Record]) -> None:
    """One bag of ``records`` (already in recording order)."""
    topics = {r.topic: TYPES.get(r.topic) or rosout_type(storage) for r in records}
    if storage == "ros1":
        with Ros1Writer(path) as writer:
            conns = {t: writer.add_connection(t, ty, typestore=store,
                                              latching=1 if t == "/tf_static" else None)
                     for t, ty in topics.items()}
            for r in records:
                writer.write(conns[r.topic], r.log_ns, store.serialize_ros1(r.message,
                                                                            topics[r.topic]))
        return
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Ros2Writer(path, version=9, storage_plugin=plugin) as writer2:
        conns = {t: writer2.add_connection(t, ty, typestore=store,
                                           offered_qos_profiles=[offered_qos(t)])
                 for t, ty in topics.items()}
        for r in records:
            writer2.write(conns[r.topic], r.log_ns, store.serialize_cdr(r.message, topics[r.topic]))


# --- the task -----------------------------------------------------------------------------------

def bag_name(k: int, storage: str) -> str:
    return f"demo_{k}.bag" if storage == "ros1" else f"demo_{k}"


def write_task(folder: str | Path, seed: int, variant: str = "clean",
               storage: str = "mcap") -> dict[str, Any]:
    """Write one task's bags, ``objects.yaml`` and ``truth.json`` into ``folder``.

    The seed alone chooses the objects, their placements, the grasp and the motions: one seed
    gives the same demonstrations in every storage, and in every variant up to the variant's
    own change. ``folder`` must not exist or be empty (nothing is overwritten). Returns the
    truth (what ``truth.json`` holds).
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}")
    if storage not in STORAGES:
        raise ValueError(f"unknown storage {storage!r}; choose one of {', '.join(STORAGES)}")
    folder = Path(folder)
    if folder.exists() and any(folder.iterdir()):
        raise FileExistsError(f"{folder} is not empty; give a new folder")
    folder.mkdir(parents=True, exist_ok=True)

    rng = np.random.default_rng(seed)
    cube = make_object(rng, "red", "cube", "red_cube")
    cylinder = make_object(rng, "blue", "cylinder", "blue_cylinder")
    objects = [cube, cylinder] + make_objects(rng, int(rng.integers(1, 5)),
                                              {cube.id, cylinder.id})
    rig = Rig(transform([-0.05, -0.45, TABLE_TOP],
                        Rotation.from_euler("xyz", [0.3, -0.2, 90.0], degrees=True)),
              transform([1.1, 0.6, 0.02], Rotation.from_euler("xyz", [0.0, 0.4, 180.0],
                                                              degrees=True)))
    # tool0 pointing down into the cube, a few mm off its centre, turned by a task's yaw.
    grasp = transform([rng.uniform(-0.004, 0.004), rng.uniform(-0.004, 0.004),
                       rng.uniform(0.0, 0.008)], rz(rng.uniform(-0.5, 0.5))
                      * Rotation.from_euler("x", np.pi))
    flawed = int(rng.integers(DEMONSTRATIONS))  # the demonstration a one-off flaw goes into
    variant_rng = np.random.default_rng([seed, 1 + VARIANTS.index(variant)])
    sidecar_only = (make_objects(variant_rng, 3, {o.id for o in objects})
                    if variant == "lab_sidecar" else [])
    store = typestore_for(storage)
    close_seconds = SLOW_CLOSE_SECONDS if variant == "slow" else CLOSE_SECONDS

    demos = []
    for k in range(DEMONSTRATIONS):
        name = bag_name(k + 1, storage)
        demo = plan_demonstration(np.random.default_rng([seed, 100 + k]), name, objects, cube,
                                  cylinder, grasp, variant == "empty_close" and k == flawed,
                                  variant == "regrasp" and k == flawed, close_seconds)
        t0_ns = FIRST_STAMP_NS + seed * 10**9 + k * SECONDS_BETWEEN_BAGS * 10**9
        nan = variant == "nan" and k == flawed
        records, info = demonstration_records(
            np.random.default_rng([seed, 200 + k, 1 + VARIANTS.index(variant)]),
            _MessageMaker(store, storage == "ros1"), rig, demo, objects, t0_ns, variant, nan)
        write_bag(folder / name, storage, store, records)
        reason = (f"finger_left_joint's position is NaN in /joint_states at "
                  f"{info['nan_time']:.3f} s" if nan else None)
        release = demo.rest[cylinder.id].inv() @ demo.place @ grasp  # tool0 in the cylinder
        demos.append({
            "name": name, "bag": name, "start_time_ns": t0_ns, "duration": demo.duration,
            "events": [{"time": ev.time, "end_time": ev.end, "kind": ev.kind,
                        "width": 2 * ev.finger, "object": ev.object, "extra": ev.extra}
                       for ev in demo.events],
            "keyframes": 2 + len(demo.events), "grasped": cube.id, "placed_on": cylinder.id,
            "grasp_pose": pose_dict(grasp), "release_pose": pose_dict(release),
            "initial_poses": {oid: pose_dict(p) for oid, p in demo.rest.items()},
            "refuse": nan, "refuse_reason": reason, **info})

    (folder / "objects.yaml").write_text("".join(o.sidecar_entry()
                                                 for o in objects + sidecar_only))
    reasons = [f"{d['name']}: {d['refuse_reason']}" for d in demos if d["refuse"]]
    truth = {
        "format": "heldout-bags/1", "seed": seed, "variant": variant, "storage": storage,
        "task": TASK, "base_frame": "world", "tool_frame": "tool0",
        "gripper": {"topic": "/joint_states", "joints": list(FINGER_JOINTS),
                    "width": "sum of the finger joints", "open_width": 2 * FINGER_OPEN,
                    "noise": FINGER_NOISE.get(variant, 0.0)},
        "mocap_noise": MOCAP_NOISE,
        "objects": {o.id: {"color": o.color, "shape": o.shape, "size": o.size,
                           "extent": list(o.extent)} for o in objects},
        "sidecar_only": [o.id for o in sidecar_only],
        "grasped": cube.id, "placed_on": cylinder.id, "grasp_pose": pose_dict(grasp),
        "refuse": bool(reasons), "refuse_reasons": reasons,
        # A refusal is for the right reason when its message names these (what and where).
        "refuse_must_mention": (["NaN"] + [d["name"].removesuffix(".bag") for d in demos
                                           if d["refuse"]]) if reasons else [],
        "demonstrations": demos}
    (folder / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    return truth


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path, help="a new (or empty) folder for the task")
    parser.add_argument("--seed", type=int, default=0, help="default: 0")
    parser.add_argument("--variant", choices=VARIANTS, default="clean", help="default: clean")
    parser.add_argument("--storage", choices=STORAGES, default="mcap", help="default: mcap")
    args = parser.parse_args(argv)
    try:
        truth = write_task(args.out, args.seed, args.variant, args.storage)
    except FileExistsError as exc:
        print(f"heldout_bags: {exc}", file=sys.stderr)
        return 2
    print(f"{args.out}: {len(truth['demonstrations'])} bags ({args.storage}, {args.variant}), "
          f"keyframes {[d['keyframes'] for d in truth['demonstrations']]}"
          + (", must be refused" if truth["refuse"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
