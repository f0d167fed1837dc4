"""ROS bags in and out: keyframe demonstrations and scenes from bags, targets into a bag.

Reads ROS 1 ``.bag`` files and ROS 2 bags (a directory with ``metadata.yaml``, or a single
``.mcap`` / ``.db3`` file) with `rosbags <https://pypi.org/project/rosbags/>`_, which needs no
ROS installation. rosbags is an optional extra (``pip install "kfsem-csp[ros]"``), imported
only when a bag is read or written.

What is read from a bag:

- the **end effector**: the chain of ``/tf`` (and ``/tf_static``) transforms from
  ``base_frame`` to ``tool_frame``, or a ``geometry_msgs/PoseStamped`` topic whose
  ``header.frame_id`` is ``base_frame``;
- the **gripper**: a ``sensor_msgs/JointState`` (its first position, against a threshold) or
  a ``std_msgs/Bool`` (``True`` = closed) topic;
- the **objects**: ``/tf`` frames (each relative to ``base_frame``), or a
  ``geometry_msgs/PoseArray`` topic whose i-th pose is the i-th object of the *sidecar*;
- object **attributes** and extents come from the *sidecar*, a mapping
  ``object id -> {"attributes": {...}, "extent": {"x": .., "y": .., "z": ..}}`` (both keys
  optional) that callers read from a YAML or JSON file.

Times: with ``clock="header"`` (the default) a stamped message is placed at its
``header.stamp`` (a ``/tf`` transform at its own stamp) and a message without a header
(``std_msgs/Bool``) at the time it was recorded; with ``clock="bag"`` every message is placed
at the time it was recorded. A transform, pose or gripper state at time t is the latest one at
or before t (``/tf_static`` holds at every time). Grasps are not read from the bag: the learner
derives them from the gripper (``docs/formats.md``, "Grasp state").
"""

from __future__ import annotations

import math
import os
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scipy.spatial.transform import Rotation

from ..errors import InputFormatError, KfsemError
from ..records import DemonstrationSet, Scene
from ..reproduce.results import Solution
from .outputs import new_folder_atomically

__all__ = [
    "demonstration_from_bag",
    "demonstrations_from_bags",
    "demonstrations_document_from_bags",
    "scene_from_bag",
    "scene_document_from_bag",
    "write_targets_bag",
    "ros_messages",
    "TARGETS_TOPIC",
    "TARGET_TOPIC",
    "GRIPPER_COMMAND_TOPIC",
]

#: Topics of the bag :func:`write_targets_bag` writes.
TARGETS_TOPIC = "/kfsem/targets"
TARGET_TOPIC = "/kfsem/target"
GRIPPER_COMMAND_TOPIC = "/kfsem/gripper"

_TF, _TF_STATIC = "/tf", "/tf_static"
_TF_TYPE = "tf2_msgs/msg/TFMessage"
_POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
_POSE_ARRAY = "geometry_msgs/msg/PoseArray"
_JOINT_STATE = "sensor_msgs/msg/JointState"
_BOOL = "std_msgs/msg/Bool"
_STRING = "std_msgs/msg/String"
_BAG_SUFFIXES = (".bag", ".mcap", ".db3")
_KEYFRAME_MODES = ("gripper", "topic", "rest")
_SIDECAR_KEYS = {"attributes", "extent"}

_RawPose = tuple[tuple[float, float, float], tuple[float, float, float, float]]
_Edge = tuple[str, tuple[float, float, float], tuple[float, float, float, float]]


def _rosbags() -> Any:
    """The rosbags package, or the error that says how to install it."""
    try:
        import rosbags.highlevel
        import rosbags.rosbag2
        import rosbags.typesys
    except ImportError:
        raise InputFormatError("reading or writing ROS bags needs rosbags: "
                               "pip install \"kfsem-csp[ros]\" (or pip install rosbags)") from None
    return rosbags


# ------------------------------------------------------------------------ reading a bag


def _canonical_type(msgtype: str) -> str:
    """``pkg/msg/Name`` for ``pkg/Name`` or ``pkg/msg/Name``."""
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else msgtype


def _frame_name(frame: str) -> str:
    """A tf frame id without the leading slash ROS 1 allowed (tf2 does the same)."""
    return frame[1:] if frame.startswith("/") else frame


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _seconds(ns: int) -> str:
    return f"{ns / 1e9:.9f} s"


@dataclass
class _Bag:
    """The messages of the topics read from one bag, each with its time (ns)."""

    path: str
    topics: dict[str, str]  # every topic of the bag -> its message type
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)

    def fail(self, problem: str, fix: str, *, topic: str | None = None) -> InputFormatError:
        where = f"bag '{self.path}'" + (f", topic '{topic}'" if topic else "")
        return InputFormatError(f"{where}: {problem}. {fix}")

    def listed_topics(self) -> str:
        return ", ".join(f"{t} ({m})" for t, m in sorted(self.topics.items())) or "none"

    def missing(self, topic: str, option: str) -> InputFormatError:
        return self.fail(f"has no topic '{topic}' (its topics: {self.listed_topics()})",
                         f"Record the topic, or name the right one with {option}")


def _bag_path(path: str | os.PathLike) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise InputFormatError(f"expected a bag path (str or pathlib.Path), got "
                               f"{type(path).__name__}. Pass the bag's file or directory")
    bag = Path(path)
    if not bag.exists():
        raise InputFormatError(f"bag '{bag}' does not exist. Give the path of a ROS 1 .bag "
                               "file, or of a ROS 2 bag (its directory, or a .mcap or .db3 file)")
    if bag.is_dir() and not (bag / "metadata.yaml").exists():
        raise InputFormatError(f"bag '{bag}' is a directory without metadata.yaml, so not a "
                               "ROS 2 bag. Give a bag's directory, or a .bag, .mcap or .db3 "
                               "file (a folder of bags goes to demonstrations_from_bags)")
    if bag.is_file() and bag.suffix not in _BAG_SUFFIXES:
        raise InputFormatError(f"bag '{bag}' is not a .bag, .mcap or .db3 file. Give a ROS 1 "
                               ".bag file or a ROS 2 bag")
    return bag


def _read_bag(path: str | os.PathLike, wanted: Mapping[str, tuple[tuple[str, ...], bool, str]],
              clock: str) -> _Bag:
    """The messages of ``wanted`` topics: topic -> (accepted types (``()``: any), required,
    option name).

    Each message is (time, message); a ``/tf`` message is split into its transforms.
    """
    if clock not in ("header", "bag"):
        raise InputFormatError(f"clock is {clock!r}. Use \"header\" or \"bag\"")
    rosbags = _rosbags()
    bag_path = _bag_path(path)
    typestore = rosbags.typesys.get_typestore(rosbags.typesys.Stores.ROS2_HUMBLE)
    try:
        reader = rosbags.highlevel.AnyReader([bag_path], default_typestore=typestore)
        reader.open()
    except (rosbags.highlevel.AnyReaderError, OSError, ValueError, KeyError) as error:
        raise InputFormatError(f"bag '{bag_path}' cannot be read: {error}. Check that it is a "
                               "complete ROS 1 or ROS 2 bag") from None
    try:
        bag = _Bag(str(bag_path), {name: _canonical_type(info.msgtype or "?")
                                   for name, info in reader.topics.items()})
        for topic, (types, required, option) in wanted.items():
            if topic not in bag.topics:
                if required:
                    raise bag.missing(topic, option)
                continue
            if types and bag.topics[topic] not in types:  # () accepts any type
                raise bag.fail(f"has messages of type {bag.topics[topic]}, expected "
                               f"{' or '.join(types)}", f"Name a topic of that type with {option}",
                               topic=topic)
            bag.messages[topic] = []
        connections = [c for c in reader.connections if c.topic in bag.messages]
        if connections:
            for connection, recorded, raw in reader.messages(connections=connections):
                try:
                    message = reader.deserialize(raw, connection.msgtype)
                except Exception as error:  # rosbags raises several kinds here
                    raise bag.fail(f"has a message at {_seconds(recorded)} that cannot be "
                                   f"decoded: {error}", "Check the bag (e.g. rosbag check)",
                                   topic=connection.topic) from None
                out = bag.messages[connection.topic]
                if connection.topic in (_TF, _TF_STATIC):
                    for transform in message.transforms:
                        when = _stamp_ns(transform.header.stamp) if clock == "header" else recorded
                        out.append((when, transform))
                else:
                    header = getattr(message, "header", None)
                    when = _stamp_ns(header.stamp) if clock == "header" and header else recorded
                    out.append((when, message))
    finally:
        reader.close()
    for messages in bag.messages.values():
        messages.sort(key=lambda item: item[0])  # stable: recording order among equal stamps
    return bag


# ----------------------------------------------------------------------------- poses


def _raw_pose(pose: Any) -> _RawPose:
    p, q = pose.position, pose.orientation
    return (float(p.x), float(p.y), float(p.z)), (float(q.x), float(q.y), float(q.z), float(q.w))


def _pose_dict(pose: _RawPose) -> dict[str, dict[str, float]]:
    (x, y, z), (qx, qy, qz, qw) = pose
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def _compose(a: _RawPose, b: _RawPose) -> _RawPose:
    """The pose ``a * b`` (``b`` given in the frame whose pose is ``a``)."""
    rotation = Rotation.from_quat(a[1])
    x, y, z = (rotation.apply(b[0]) + a[0]).tolist()
    qx, qy, qz, qw = (rotation * Rotation.from_quat(b[1])).as_quat().tolist()
    return (x, y, z), (qx, qy, qz, qw)


def _inverse(a: _RawPose) -> _RawPose:
    rotation = Rotation.from_quat(a[1]).inv()
    x, y, z = (-rotation.apply(a[0])).tolist()
    qx, qy, qz, qw = rotation.as_quat().tolist()
    return (x, y, z), (qx, qy, qz, qw)


class _TfTree:
    """The transforms of ``/tf`` and ``/tf_static``: child frame -> its parent edges."""

    def __init__(self, bag: _Bag) -> None:
        self.bag = bag
        self.static: dict[str, _Edge] = {}
        self.stamps: dict[str, list[int]] = {}
        self.edges: dict[str, list[_Edge]] = {}
        self.frames: set[str] = set()
        for _, t in bag.messages.get(_TF_STATIC, []):
            child, parent = _frame_name(t.child_frame_id), _frame_name(t.header.frame_id)
            self.static[child] = (parent, *self._pose(t))
            self.frames.update((child, parent))
        for when, t in bag.messages.get(_TF, []):
            child, parent = _frame_name(t.child_frame_id), _frame_name(t.header.frame_id)
            self.stamps.setdefault(child, []).append(when)
            self.edges.setdefault(child, []).append((parent, *self._pose(t)))
            self.frames.update((child, parent))

    @staticmethod
    def _pose(t: Any) -> _RawPose:
        v, q = t.transform.translation, t.transform.rotation
        return (float(v.x), float(v.y), float(v.z)), (float(q.x), float(q.y), float(q.z),
                                                      float(q.w))

    def edge(self, child: str, when: int) -> _Edge | None:
        """The latest transform to ``child``'s parent at or before ``when``."""
        stamps = self.stamps.get(child)
        if stamps:
            k = bisect_right(stamps, when)
            if k:
                return self.edges[child][k - 1]
        return self.static.get(child)

    def first(self, child: str) -> int | None:
        """When ``child``'s parent edge is first known (None: always, a static edge)."""
        if child in self.static:
            return None
        stamps = self.stamps.get(child)
        return stamps[0] if stamps else None

    def chain(self, frame: str, when: int) -> list[tuple[str, _Edge]]:
        """The edges from ``frame`` up to its root at ``when``: (child, edge)."""
        chain: list[tuple[str, _Edge]] = []
        seen = {frame}
        while (edge := self.edge(frame, when)) is not None:
            chain.append((frame, edge))
            frame = edge[0]
            if frame in seen:
                raise self.bag.fail(f"the transforms form a loop through frame '{frame}' at "
                                    f"{_seconds(when)}", "Record a tree of frames", topic=_TF)
            seen.add(frame)
        return chain

    def lookup(self, base: str, frame: str, when: int) -> _RawPose | None:
        """The pose of ``frame`` in ``base`` at ``when``; None without a path."""
        identity: _RawPose = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        if frame == base:
            return identity
        up = self.chain(frame, when)
        base_up = self.chain(base, when)
        base_frames = [base, *(edge[0] for _, edge in base_up)]
        frames = [frame, *(edge[0] for _, edge in up)]
        common = next((f for f in frames if f in base_frames), None)
        if common is None:
            return None

        def to_common(chain: list[tuple[str, _Edge]], start: str) -> _RawPose | None:
            pose: _RawPose | None = None  # None: identity (kept exact, not composed)
            child = start
            for child_frame, (parent, position, orientation) in chain:
                if child == common:
                    break
                assert child_frame == child
                edge_pose = (position, orientation)
                pose = edge_pose if pose is None else _compose(edge_pose, pose)
                child = parent
            return pose

        frame_pose = to_common(up, frame)
        base_pose = to_common(base_up, base)
        if base_pose is None:
            return frame_pose if frame_pose is not None else identity
        inverse = _inverse(base_pose)
        return inverse if frame_pose is None else _compose(inverse, frame_pose)

    def needed_since(self, base: str, frame: str, when: int) -> int | None:
        """The latest first stamp of the dynamic edges between ``frame`` and ``base``."""
        firsts = [self.first(child) for child, _ in (*self.chain(frame, when),
                                                     *self.chain(base, when))]
        known = [f for f in firsts if f is not None]
        return max(known) if known else None

    def frames_shown(self) -> str:
        return ", ".join(sorted(self.frames)) or "none"


def _latest(messages: list[tuple[int, Any]], when: int) -> Any | None:
    k = bisect_right([t for t, _ in messages], when)
    return messages[k - 1][1] if k else None


# --------------------------------------------------------------------------- sidecar


def _latest_in(bag: _Bag, topic: str, when: int, base: str, what: str) -> Any:
    """The latest message of a stamped topic at ``when``, which must be in the base frame."""
    message = _latest(bag.messages[topic], when)
    if message is None:
        raise bag.fail(f"has no message of {what} before {_seconds(when)}",
                       f"Start recording {what} earlier", topic=topic)
    frame = _frame_name(message.header.frame_id)
    if frame != base:
        raise bag.fail(f"its poses are in frame '{frame}', not the base frame '{base}'",
                       f"Publish {what} in the base frame, or pass that frame as base_frame",
                       topic=topic)
    return message


def _sidecar(attributes: Any, source: str) -> list[tuple[str, dict, dict | None]]:
    """The sidecar's objects in their order: (id, attributes, extent or None)."""
    fix = ("Give the sidecar as a mapping: object id -> {\"attributes\": {...}, "
           "\"extent\": {\"x\": .., \"y\": .., \"z\": ..}}")
    if not isinstance(attributes, Mapping):
        raise InputFormatError(f"{source}: the sidecar (attributes) is "
                               f"{type(attributes).__name__}. {fix}")
    objects = []
    for object_id, entry in attributes.items():
        if isinstance(object_id, bool) or not isinstance(object_id, (str, int)) or object_id == "":
            raise InputFormatError(f"{source}: sidecar object id {object_id!r} is not a "
                                   f"non-empty string. {fix}")
        where = f"{source}: sidecar object '{object_id}'"
        if entry is None:
            entry = {}
        if not isinstance(entry, Mapping):
            raise InputFormatError(f"{where} is {type(entry).__name__}. {fix}")
        unknown = sorted(set(entry) - _SIDECAR_KEYS)
        if unknown:
            raise InputFormatError(f"{where} has unknown key(s) {unknown}. Use only "
                                   "\"attributes\" and \"extent\"")
        values = entry.get("attributes", {})
        if not isinstance(values, Mapping):
            raise InputFormatError(f"{where}: attributes is {type(values).__name__}, not a "
                                   "mapping. Write attribute name -> value")
        extent = entry.get("extent")
        if extent is not None and not isinstance(extent, Mapping):
            raise InputFormatError(f"{where}: extent is {type(extent).__name__}. Write "
                                   "{\"x\": .., \"y\": .., \"z\": ..} in metres")
        objects.append((str(object_id), dict(values), None if extent is None else dict(extent)))
    return objects


# ----------------------------------------------------------------------- objects


def _object_poses(bag: _Bag, tree: _TfTree | None, sidecar: list[tuple[str, dict, dict | None]],
                  frames: Sequence[str], topic: str | None, base: str,
                  when: int) -> list[dict[str, Any]]:
    """The objects at ``when``, in the layout of ``docs/formats.md``."""
    poses: dict[str, _RawPose] = {}
    if topic is not None:
        message = _latest_in(bag, topic, when, base, "the object poses")
        if len(message.poses) != len(sidecar):
            raise bag.fail(f"its message at {_seconds(when)} has {len(message.poses)} poses but "
                           f"the sidecar lists {len(sidecar)} objects "
                           f"({', '.join(i for i, _, _ in sidecar)})",
                           "List in the sidecar exactly the objects of the PoseArray, in its "
                           "order (the i-th pose is the i-th sidecar object)", topic=topic)
        poses = {object_id: _raw_pose(p) for (object_id, _, _), p in zip(sidecar, message.poses)}
    else:
        for name in frames:
            assert tree is not None  # read whenever there are object frames
            if name not in tree.frames:
                raise bag.fail(f"object frame '{name}' is never seen in /tf or /tf_static "
                               f"(frames seen: {tree.frames_shown()})",
                               "Record the object's transform, or remove it from the sidecar "
                               "or object_frames", topic=_TF)
            pose = tree.lookup(base, name, when)
            if pose is None:
                raise bag.fail(f"frame '{name}' has no transform path to the base frame "
                               f"'{base}' at {_seconds(when)} (frames seen: "
                               f"{tree.frames_shown()})", "Record the transforms that connect "
                               "them, or choose another base_frame", topic=_TF)
            poses[name] = pose
    entries = {object_id: (values, extent) for object_id, values, extent in sidecar}
    objects = []
    for object_id, pose in poses.items():
        values, extent = entries[object_id]
        obj: dict[str, Any] = {"id": object_id, "pose": _pose_dict(pose),
                               "attributes": dict(values)}
        if extent is not None:
            obj["extent"] = dict(extent)
        objects.append(obj)
    return objects


def _object_sources(bag_name: str, sidecar: list[tuple[str, dict, dict | None]],
                    object_frames: Sequence[str], object_topic: str | None) -> list[str]:
    """The object frames to look up (empty with an object topic)."""
    if isinstance(object_frames, str):
        raise InputFormatError(f"bag '{bag_name}': object_frames is the string "
                               f"{object_frames!r}. Pass a list of frame names")
    if object_topic is not None:
        if object_frames:
            raise InputFormatError(f"bag '{bag_name}': both object_frames and object_topic are "
                                   "given. Read the objects from one of them")
        return []
    ids = {object_id for object_id, _, _ in sidecar}
    frames = [_frame_name(f) for f in object_frames] or [i for i, _, _ in sidecar]
    missing = [f for f in frames if f not in ids]
    if missing:
        raise InputFormatError(f"bag '{bag_name}': object frame(s) {missing} have no entry in "
                               "the sidecar. Add one for each (an empty {} gives no attributes)")
    return frames


# ---------------------------------------------------------------------- demonstration


def _bag_name(path: str | os.PathLike) -> str:
    bag = Path(path)
    return bag.stem if bag.suffix in _BAG_SUFFIXES else bag.name


def _rest_times(samples: list[tuple[int, _RawPose]], rest_ns: int, tolerance: float,
                angle: float) -> list[int]:
    """The times at which the pose has stayed within the tolerances for ``rest_ns``."""
    times: list[int] = []
    anchor: tuple[int, _RawPose] | None = None
    emitted = False
    for when, pose in samples:
        if anchor is not None:
            moved = math.dist(pose[0], anchor[1][0])
            turned = (Rotation.from_quat(anchor[1][1]).inv() * Rotation.from_quat(pose[1])
                      ).magnitude()
            if moved <= tolerance and turned <= angle:
                if not emitted and when - anchor[0] >= rest_ns:
                    times.append(when)
                    emitted = True
                continue
        anchor, emitted = (when, pose), False
    return times


def demonstration_from_bag(
    path: str | os.PathLike,
    *,
    base_frame: str,
    tool_frame: str | None = None,
    ee_topic: str | None = None,
    gripper_topic: str,
    gripper_threshold: float = 0.5,
    gripper_closed_below: bool = True,
    keyframes: str = "gripper",
    keyframe_topic: str | None = None,
    rest_seconds: float = 1.0,
    rest_tolerance: float = 0.002,
    rest_angle: float = 0.01,
    object_frames: Sequence[str] = (),
    object_topic: str | None = None,
    attributes: Mapping[str, Mapping[str, Any]],
    name: str | None = None,
    clock: str = "header",
) -> dict[str, Any]:
    """One demonstration from a bag, as a plain dict in the ``kfsem.demonstrations/1`` layout.

    Parameters
    ----------
    path
        A ROS 1 ``.bag`` file, or a ROS 2 bag (its directory, or a ``.mcap`` / ``.db3`` file).
    base_frame
        The fixed frame of every pose (the demonstrations file's ``frame``).
    tool_frame, ee_topic
        The end effector: the ``/tf`` frame ``tool_frame``, or a ``geometry_msgs/PoseStamped``
        topic in ``base_frame``. Exactly one.
    gripper_topic, gripper_threshold, gripper_closed_below
        A ``sensor_msgs/JointState`` topic (its first position; closed when below the
        threshold, or above it with ``gripper_closed_below=False``) or a ``std_msgs/Bool``
        topic (``True`` = closed).
    keyframes
        ``"gripper"``: at the start (the first instant at which everything is known), at every
        change of the gripper and at the end; ``"topic"``: at every message of
        ``keyframe_topic`` (any type); ``"rest"``: every time the end effector has stayed
        within ``rest_tolerance`` metres and ``rest_angle`` radians for ``rest_seconds``.
    object_frames, object_topic
        The objects: ``/tf`` frames (default: every object of the sidecar, by its id), or a
        ``geometry_msgs/PoseArray`` topic in ``base_frame`` whose i-th pose is the i-th object
        of the sidecar (in the sidecar's order).
    attributes
        The sidecar: object id -> ``{"attributes": {...}, "extent": {"x":, "y":, "z":}}``.
    name
        The demonstration's name (default: the bag's file or directory name, without suffix).
    clock
        ``"header"`` or ``"bag"`` (see the module's documentation).

    Raises
    ------
    InputFormatError
        When rosbags is missing, a topic is missing or of another type, a frame has no
        transform path to ``base_frame``, a sidecar object is never seen, or there is no
        gripper message; the message names the bag, topic, frame and time.
    """
    source = _printable_path(path)
    sidecar = _sidecar(attributes, f"bag '{source}'")
    if (tool_frame is None) == (ee_topic is None):
        raise InputFormatError(f"bag '{source}': give exactly one of tool_frame (the end "
                               "effector from /tf) and ee_topic (a PoseStamped topic)")
    if keyframes not in _KEYFRAME_MODES:
        raise InputFormatError(f"bag '{source}': keyframes is {keyframes!r}. Use one of "
                               f"{', '.join(_KEYFRAME_MODES)}")
    if (keyframes == "topic") != (keyframe_topic is not None):
        raise InputFormatError(f"bag '{source}': keyframe_topic goes with keyframes=\"topic\" "
                               "(and only with it)")
    if not (rest_seconds > 0 and rest_tolerance >= 0 and rest_angle >= 0):
        raise InputFormatError(f"bag '{source}': rest_seconds must be > 0, rest_tolerance and "
                               "rest_angle >= 0")
    base = _frame_name(base_frame)
    frames = _object_sources(source, sidecar, object_frames, object_topic)
    uses_tf = tool_frame is not None or bool(frames)

    wanted: dict[str, tuple[tuple[str, ...], bool, str]] = {}
    if uses_tf:  # first, so that a topic named below as something else is checked as that
        wanted[_TF] = ((_TF_TYPE,), False, "tool_frame / object_frames")
        wanted[_TF_STATIC] = ((_TF_TYPE,), False, "tool_frame / object_frames")
    wanted[gripper_topic] = ((_JOINT_STATE, _BOOL), True, "gripper_topic")
    if ee_topic is not None:
        wanted[ee_topic] = ((_POSE_STAMPED,), True, "ee_topic")
    if object_topic is not None:
        wanted[object_topic] = ((_POSE_ARRAY,), True, "object_topic")
    if keyframe_topic is not None and keyframe_topic not in wanted:
        wanted[keyframe_topic] = ((), True, "keyframe_topic")  # any type: checked below
    bag = _read_bag(path, wanted, clock)
    if uses_tf and _TF not in bag.messages and _TF_STATIC not in bag.messages:
        raise bag.missing(_TF, "tool_frame / object_frames (or read poses from topics)")
    tree = _TfTree(bag) if uses_tf else None

    grippers = bag.messages[gripper_topic]
    if not grippers:
        raise bag.fail("has no gripper messages", "Record the gripper state, or name its topic "
                       "with gripper_topic", topic=gripper_topic)

    def closed(message: Any, when: int) -> bool:
        if bag.topics[gripper_topic] == _BOOL:
            return bool(message.data)
        if len(message.position) == 0:
            raise bag.fail(f"the JointState at {_seconds(when)} has no position",
                           "Record the gripper joint's position", topic=gripper_topic)
        value = float(message.position[0])
        if not math.isfinite(value):  # NaN compares false: it would read as a state
            raise bag.fail(f"the JointState at {_seconds(when)} has the position {value!r}",
                           "Record a finite gripper position, or drop that message",
                           topic=gripper_topic)
        return value < gripper_threshold if gripper_closed_below else value > gripper_threshold

    states = [(when, closed(m, when)) for when, m in grippers]
    every = [when for messages in bag.messages.values() for when, _ in messages]
    end = max(every)

    def ee_pose(when: int) -> _RawPose:
        if ee_topic is not None:
            return _raw_pose(_latest_in(bag, ee_topic, when, base, "the end-effector pose").pose)
        assert tree is not None and tool_frame is not None
        tool = _frame_name(tool_frame)
        for frame in (tool, base):
            if frame not in tree.frames:
                raise bag.fail(f"frame '{frame}' is never seen in /tf or /tf_static (frames "
                               f"seen: {tree.frames_shown()})", "Record its transform, or name "
                               "the right frame", topic=_TF)
        pose = tree.lookup(base, tool, when)
        if pose is None:
            raise bag.fail(f"frame '{tool}' has no transform path to the base frame '{base}' "
                           f"at {_seconds(when)} (frames seen: {tree.frames_shown()})",
                           "Record the transforms that connect them, or choose another "
                           "base_frame", topic=_TF)
        return pose

    def start() -> int:
        """The first instant at which the gripper, end effector and objects are all known."""
        firsts = [states[0][0]]
        for topic in (ee_topic, object_topic):
            if topic is not None and bag.messages[topic]:
                firsts.append(bag.messages[topic][0][0])
        if tree is not None:
            for frame in ([_frame_name(tool_frame)] if tool_frame else []) + frames:
                since = tree.needed_since(base, frame, end) if frame in tree.frames else None
                if since is not None:
                    firsts.append(since)
        return max(firsts)

    if keyframes == "gripper":
        first = start()
        times = [first, *(w for (w, c), (_, before) in zip(states[1:], states) if c != before
                          and w > first), end]
    elif keyframes == "topic":
        assert keyframe_topic is not None
        times = [when for when, _ in bag.messages[keyframe_topic]]
        if not times:
            raise bag.fail("has no messages, so no keyframes", "Record one message per "
                           "keyframe", topic=keyframe_topic)
    else:
        if ee_topic is not None:
            samples = [(w, _raw_pose(m.pose)) for w, m in bag.messages[ee_topic]]
        else:
            assert tree is not None and tool_frame is not None
            first = start()
            chain = [child for child, _ in (*tree.chain(_frame_name(tool_frame), end),
                                            *tree.chain(base, end))]
            stamps = sorted({w for child in chain for w in tree.stamps.get(child, [])
                             if w >= first} | {first})
            samples = [(w, ee_pose(w)) for w in stamps]
        times = _rest_times(samples, int(rest_seconds * 1e9), rest_tolerance, rest_angle)
        if not times:
            raise bag.fail(f"the end effector never rests for {rest_seconds} s",
                           "Lower rest_seconds, raise rest_tolerance, or use "
                           "keyframes=\"gripper\" or \"topic\"", topic=ee_topic or _TF)
    times = sorted(set(times))

    frames_out = []
    for when in times:
        gripper_closed = next((c for w, c in reversed(states) if w <= when), None)
        if gripper_closed is None:
            raise bag.fail(f"has no gripper message at or before the keyframe at "
                           f"{_seconds(when)}", "Start recording the gripper earlier",
                           topic=gripper_topic)
        frames_out.append({"end_effector": _pose_dict(ee_pose(when)),
                           "gripper": "closed" if gripper_closed else "open",
                           "objects": _object_poses(bag, tree, sidecar, frames, object_topic,
                                                    base, when)})
    return {"name": _bag_name(path) if name is None else name, "keyframes": frames_out}


def _printable_path(path: Any) -> str:
    text = os.fspath(path) if isinstance(path, (str, os.PathLike)) else repr(path)
    text = text if isinstance(text, str) else text.decode("utf-8", "replace")
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


# ------------------------------------------------------------------- several bags


def _bags_in(paths: str | os.PathLike | Sequence[str | os.PathLike]) -> list[Path]:
    """The bags of a folder (or one bag), or of a list, sorted by file name."""
    if isinstance(paths, (str, os.PathLike)):
        folder = Path(paths)
        if not folder.is_dir() or (folder / "metadata.yaml").exists():
            found = [_bag_path(folder)]
        else:
            found = [p for p in folder.iterdir()
                     if (p.is_file() and p.suffix in _BAG_SUFFIXES)
                     or (p.is_dir() and (p / "metadata.yaml").exists())]
            if not found:
                raise InputFormatError(f"folder '{folder}' holds no bags (.bag, .mcap, .db3 "
                                       "files or ROS 2 bag directories). Give a folder of bags "
                                       "or a list of bag paths")
    else:
        found = [_bag_path(p) for p in paths]
        if not found:
            raise InputFormatError("the list of bags is empty. Give at least one bag")
    return sorted(found, key=lambda p: (p.name, str(p)))


def demonstrations_document_from_bags(
    paths: str | os.PathLike | Sequence[str | os.PathLike],
    *,
    schema: Mapping[str, str],
    attributes: Mapping[str, Mapping[str, Any]] | None = None,
    bag_attributes: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
    **options: Any,
) -> dict[str, Any]:
    """The ``kfsem.demonstrations/1`` document of :func:`demonstrations_from_bags`, not yet
    validated (to write it as a file: validate it with ``demonstrations_from_dict`` first)."""
    if "name" in options:
        raise InputFormatError("demonstrations from bags are named after their bags; do not "
                               "pass name (rename the bags instead)")
    if (attributes is None) == (bag_attributes is None):
        raise InputFormatError("give exactly one of attributes (a sidecar for every bag) and "
                               "bag_attributes (bag name -> sidecar)")
    if "base_frame" not in options:
        raise InputFormatError("base_frame is required: the fixed frame of every pose")
    if not isinstance(schema, Mapping) or not schema:
        raise InputFormatError("schema is required: attribute name -> \"discrete\" or "
                               "\"continuous\", for every attribute of the sidecar")
    demonstrations = []
    for bag in _bags_in(paths):
        if bag_attributes is not None:
            if _bag_name(bag) not in bag_attributes:
                raise InputFormatError(f"bag '{bag}': bag_attributes has no sidecar for "
                                       f"'{_bag_name(bag)}' (it has: "
                                       f"{', '.join(map(str, bag_attributes)) or 'none'}). Add "
                                       "one under the bag's name")
            sidecar = bag_attributes[_bag_name(bag)]
        else:
            assert attributes is not None
            sidecar = attributes
        demonstrations.append(demonstration_from_bag(bag, attributes=sidecar, **options))
    return {"format": "kfsem.demonstrations/1", "frame": options["base_frame"],
            "attributes": dict(schema), "demonstrations": demonstrations}


def demonstrations_from_bags(
    paths: str | os.PathLike | Sequence[str | os.PathLike],
    *,
    schema: Mapping[str, str],
    attributes: Mapping[str, Mapping[str, Any]] | None = None,
    bag_attributes: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
    **options: Any,
) -> DemonstrationSet:
    """Demonstrations from bags: one demonstration per bag, sorted by file name.

    ``paths`` is a folder of bags (``.bag``, ``.mcap``, ``.db3`` files and ROS 2 bag
    directories), one bag, or a list of bags. Each demonstration is named after its bag
    (file or directory name without suffix). ``schema`` declares every attribute
    (name -> ``"discrete"`` or ``"continuous"``). The sidecar is ``attributes`` (one for every
    bag), or ``bag_attributes`` (bag name -> that bag's sidecar). Every other option goes to
    :func:`demonstration_from_bag` (``base_frame`` is also the document's ``frame``). The
    document is validated with :func:`kfsem_csp.demonstrations_from_dict`.
    """
    from .inputs import demonstrations_from_dict

    document = demonstrations_document_from_bags(paths, schema=schema, attributes=attributes,
                                                 bag_attributes=bag_attributes, **options)
    source = _printable_path(paths) if isinstance(paths, (str, os.PathLike)) else \
        ", ".join(_printable_path(p) for p in paths)
    return demonstrations_from_dict(document, source=source)


def scene_document_from_bag(
    path: str | os.PathLike,
    *,
    time: float | None = None,
    base_frame: str,
    object_frames: Sequence[str] = (),
    object_topic: str | None = None,
    attributes: Mapping[str, Mapping[str, Any]],
    clock: str = "header",
) -> dict[str, Any]:
    """The ``kfsem.scene/1`` document of :func:`scene_from_bag`, not yet validated."""
    source = _printable_path(path)
    sidecar = _sidecar(attributes, f"bag '{source}'")
    base = _frame_name(base_frame)
    frames = _object_sources(source, sidecar, object_frames, object_topic)
    wanted: dict[str, tuple[tuple[str, ...], bool, str]] = {}
    if object_topic is not None:
        wanted[object_topic] = ((_POSE_ARRAY,), True, "object_topic")
    else:
        wanted[_TF] = ((_TF_TYPE,), False, "object_frames")
        wanted[_TF_STATIC] = ((_TF_TYPE,), False, "object_frames")
    bag = _read_bag(path, wanted, clock)
    if object_topic is None and _TF not in bag.messages and _TF_STATIC not in bag.messages:
        raise bag.missing(_TF, "object_frames (or read poses from object_topic)")
    every = [when for messages in bag.messages.values() for when, _ in messages]
    if not every:
        raise bag.fail("has no object poses", "Record the objects' transforms or poses",
                       topic=object_topic or _TF)
    first, last = min(every), max(every)
    if time is None:
        when = last
    else:
        if isinstance(time, bool) or not isinstance(time, (int, float)) or not math.isfinite(time):
            raise InputFormatError(f"bag '{source}': time is {time!r}. Give seconds after the "
                                   "bag's first message")
        when = first + round(time * 1e9)
        if not first <= when <= last:
            raise bag.fail(f"time {time} s is outside the bag, which lasts "
                           f"{(last - first) / 1e9:.3f} s", "Give a time within the bag")
    tree = _TfTree(bag) if object_topic is None else None
    objects = _object_poses(bag, tree, sidecar, frames, object_topic, base, when)
    return {"format": "kfsem.scene/1", "frame": base_frame, "objects": objects}


def scene_from_bag(
    path: str | os.PathLike,
    *,
    time: float | None = None,
    base_frame: str,
    object_frames: Sequence[str] = (),
    object_topic: str | None = None,
    attributes: Mapping[str, Mapping[str, Any]],
    clock: str = "header",
) -> Scene:
    """The scene at one instant of a bag, validated with :func:`kfsem_csp.scene_from_dict`.

    ``time`` is in seconds after the first message read (of ``/tf``, ``/tf_static`` or
    ``object_topic``); the default is the last instant of those messages. Objects and the
    sidecar are as for :func:`demonstration_from_bag`.
    """
    from .inputs import scene_from_dict

    document = scene_document_from_bag(path, time=time, base_frame=base_frame,
                                       object_frames=object_frames, object_topic=object_topic,
                                       attributes=attributes, clock=clock)
    return scene_from_dict(document, source=_printable_path(path))


# ----------------------------------------------------------------------- writing targets


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _command(gripper: str) -> str:
    return "close" if gripper == "closed" else "open"


def _targets_of(solution: Solution) -> tuple[Any, ...]:
    if not isinstance(solution, Solution):
        raise KfsemError(f"expected a Solution, got {type(solution).__name__}. Pass what "
                         "kfsem_csp.solve returned")
    if not solution.feasible or not solution.targets:
        raise KfsemError(f"the solution is {solution.status.value} and has no targets; "
                         "nothing to write. Solve a scene that has a grouping first")
    return solution.targets


def ros_messages(solution: Solution, frame: str, *, start_time_ns: int = 0,
                 step_ns: int = 1_000_000_000) -> dict[str, Any]:
    """The content of :func:`write_targets_bag`'s bag as JSON-ready dicts (ROS field layout).

    ``{"pose_array": {"header": ..., "poses": [...]}, "targets": [{"header": ..., "pose": ...,
    "gripper": "open" | "close", "group": ...}, ...]}``: ``pose_array`` is the
    ``geometry_msgs/PoseArray`` of every target, each target a ``geometry_msgs/PoseStamped``
    (``header`` and ``pose``) with its gripper command (``std_msgs/String``) and group.
    """
    targets = _targets_of(solution)

    def pose(target: Any) -> dict[str, dict[str, float]]:
        return _pose_dict((target.position, target.orientation))

    return {"pose_array": {"header": {"stamp": _stamp(start_time_ns), "frame_id": frame},
                           "poses": [pose(t) for t in targets]},
            "targets": [{"header": {"stamp": _stamp(start_time_ns + k * step_ns),
                                    "frame_id": frame},
                         "pose": pose(t), "gripper": _command(t.gripper), "group": t.group}
                        for k, t in enumerate(targets)]}


def write_targets_bag(solution: Solution, path: str | os.PathLike, *, frame: str,
                      start_time_ns: int = 0, step_ns: int = 1_000_000_000) -> None:
    """Write a solution's targets into a new ROS 2 bag (MCAP storage) at ``path``.

    Topics: ``/kfsem/targets`` (``geometry_msgs/msg/PoseArray``, one message with every
    target, at ``start_time_ns``), ``/kfsem/target`` (``geometry_msgs/msg/PoseStamped``, one
    per target, ``step_ns`` apart from ``start_time_ns``) and ``/kfsem/gripper``
    (``std_msgs/msg/String``, ``"open"`` or ``"close"`` per target, at the same stamps). All
    poses are in ``frame``. An existing ``path`` is refused, never overwritten. The bag is
    built in a temporary folder beside ``path`` and renamed into place when complete, so an
    interrupted write leaves no half bag at ``path`` (:func:`~.outputs.new_folder_atomically`).
    """
    targets = _targets_of(solution)
    if not isinstance(frame, str) or not frame:
        raise KfsemError("frame must be a non-empty string: the frame of the targets")
    if start_time_ns < 0 or step_ns <= 0:
        raise KfsemError("start_time_ns must be >= 0 and step_ns > 0")
    if not isinstance(path, (str, os.PathLike)):
        raise KfsemError(f"expected a bag path, got {type(path).__name__}")
    rosbags = _rosbags()
    store = rosbags.typesys.get_typestore(rosbags.typesys.Stores.ROS2_HUMBLE)
    types = store.types
    Header, Time = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    Pose, Point = types["geometry_msgs/msg/Pose"], types["geometry_msgs/msg/Point"]
    Quaternion = types["geometry_msgs/msg/Quaternion"]

    def header(ns: int) -> Any:
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                      frame_id=frame)

    def pose(target: Any) -> Any:
        x, y, z = target.position
        qx, qy, qz, qw = target.orientation
        return Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))

    writer_type = rosbags.rosbag2.Writer
    with new_folder_atomically(path) as out, writer_type(
            out, version=9, storage_plugin=rosbags.rosbag2.StoragePlugin.MCAP) as writer:
        array = writer.add_connection(TARGETS_TOPIC, _POSE_ARRAY, typestore=store)
        single = writer.add_connection(TARGET_TOPIC, _POSE_STAMPED, typestore=store)
        gripper = writer.add_connection(GRIPPER_COMMAND_TOPIC, _STRING, typestore=store)
        message = types[_POSE_ARRAY](header=header(start_time_ns),
                                     poses=[pose(t) for t in targets])
        writer.write(array, start_time_ns, store.serialize_cdr(message, _POSE_ARRAY))
        for k, target in enumerate(targets):
            when = start_time_ns + k * step_ns
            stamped = types[_POSE_STAMPED](header=header(when), pose=pose(target))
            writer.write(single, when, store.serialize_cdr(stamped, _POSE_STAMPED))
            command = types[_STRING](data=_command(target.gripper))
            writer.write(gripper, when, store.serialize_cdr(command, _STRING))
