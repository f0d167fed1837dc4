"""Reading a ROS bag: its messages, the TF tree, the sidecar and the objects' poses.

The reading half of :mod:`kfsem_csp.io.bags` (which documents what is read and when);
keyframes are found in :mod:`.keyframes`, targets written in :mod:`.bag_writing`.
"""

from __future__ import annotations

import os
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..errors import InputFormatError
from ..results import pose_dict
from .bag_layout import BagLayout, option
from .bag_notes import note

TF, TF_STATIC = "/tf", "/tf_static"
TF_TYPE = "tf2_msgs/msg/TFMessage"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
JOINT_STATE = "sensor_msgs/msg/JointState"
BOOL = "std_msgs/msg/Bool"
STRING = "std_msgs/msg/String"
BAG_SUFFIXES = (".bag", ".mcap", ".db3")
_SIDECAR_KEYS = {"attributes", "extent"}

#: How far before an edge's first or after its last stamp a lookup takes that stamp's
#: transform (1 ms) rather than being refused: clock jitter, not extrapolation.
TF_TOLERANCE_NS = 1_000_000

RawPose = tuple[tuple[float, float, float], tuple[float, float, float, float]]
IDENTITY: RawPose = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
Sidecar = list[tuple[str, dict, dict | None]]  # (object id, attributes, extent or None)
Wanted = Mapping[str, tuple[tuple[str, ...], bool, str]]


def rosbags_package() -> Any:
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


def canonical_type(msgtype: str) -> str:
    """``pkg/msg/Name`` for ``pkg/Name`` or ``pkg/msg/Name``."""
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else msgtype


def frame_name(frame: str) -> str:
    """A tf frame id without the leading slash ROS 1 allowed (tf2 does the same)."""
    return frame[1:] if frame.startswith("/") else frame


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass
class Bag:
    """The messages of the topics read from one bag, each with its time (ns)."""

    path: str
    topics: dict[str, str]  # every topic of the bag -> its message type
    start: int  # the bag's start: when its first message was recorded
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)

    def at(self, when: int) -> str:
        """Time ``when`` as errors and notes give it: in seconds after the bag's start."""
        return f"{self.offset(when)} s after the bag's start"

    def offset(self, when: int) -> str:
        """The seconds from the bag's start to ``when``, to the millisecond."""
        return f"{(when - self.start) / 1e9:.3f}"

    def fail(self, problem: str, fix: str, *, topic: str | None = None) -> InputFormatError:
        where = f"bag '{self.path}'" + (f", topic '{topic}'" if topic else "")
        return InputFormatError(f"{where}: {problem}. {fix}")

    def listed_topics(self) -> str:
        return ", ".join(f"{t} ({m})" for t, m in sorted(self.topics.items())) or "none"

    def missing(self, topic: str, option: str) -> InputFormatError:
        return self.fail(f"has no topic '{topic}' (its topics: {self.listed_topics()})",
                         f"Record the topic, or name the right one with {option}")


def checked_bag_path(path: str | os.PathLike) -> Path:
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
    if bag.is_file() and bag.suffix not in BAG_SUFFIXES:
        raise InputFormatError(f"bag '{bag}' is not a .bag, .mcap or .db3 file. Give a ROS 1 "
                               ".bag file or a ROS 2 bag")
    return bag


def read_bag(path: str | os.PathLike, wanted: Wanted, clock: str) -> Bag:
    """The messages of ``wanted`` topics: topic -> (accepted types (``()``: any), required,
    option name).

    Each message is (time, message); a ``/tf`` message is split into its transforms.
    """
    rosbags = rosbags_package()
    bag_file = checked_bag_path(path)
    reader = open_reader(rosbags, bag_file)
    try:
        bag = Bag(str(bag_file), {name: canonical_type(info.msgtype or "?")
                                  for name, info in reader.topics.items()}, reader.start_time)
        _check_wanted(bag, wanted)
        connections = [c for c in reader.connections if c.topic in bag.messages]
        if connections:
            for connection, recorded, raw in reader.messages(connections=connections):
                _add_message(bag, connection.topic, recorded,
                             _decoded(bag, reader, connection, recorded, raw), clock)
    finally:
        reader.close()
    for messages in bag.messages.values():
        messages.sort(key=lambda item: item[0])  # stable: recording order among equal stamps
    return bag


def open_reader(rosbags: Any, path: Path) -> Any:
    typestore = rosbags.typesys.get_typestore(rosbags.typesys.Stores.ROS2_HUMBLE)
    try:
        reader = rosbags.highlevel.AnyReader([path], default_typestore=typestore)
        reader.open()
    except (rosbags.highlevel.AnyReaderError, OSError, ValueError, KeyError) as error:
        raise InputFormatError(f"bag '{path}' cannot be read: {error}. Check that it is a "
                               "complete ROS 1 or ROS 2 bag") from None
    return reader


def _check_wanted(bag: Bag, wanted: Wanted) -> None:
    """Refuse a missing required topic or one of another type; make room for the others."""
    for topic, (types, required, named_by) in wanted.items():
        if topic not in bag.topics:
            if required:
                raise bag.missing(topic, named_by)
            continue
        if types and bag.topics[topic] not in types:  # () accepts any type
            raise bag.fail(f"has messages of type {bag.topics[topic]}, expected "
                           f"{' or '.join(types)}", f"Name a topic of that type with {named_by}",
                           topic=topic)
        bag.messages[topic] = []


def _decoded(bag: Bag, reader: Any, connection: Any, recorded: int, raw: bytes) -> Any:
    try:
        return reader.deserialize(raw, connection.msgtype)
    except Exception as error:  # rosbags raises several kinds here
        raise bag.fail(f"has a message recorded at {bag.at(recorded)} that cannot be decoded: "
                       f"{error}", "Check the bag (e.g. rosbag check)", topic=connection.topic) from None


def _add_message(bag: Bag, topic: str, recorded: int, message: Any, clock: str) -> None:
    out = bag.messages[topic]
    if topic in (TF, TF_STATIC):
        for transform in message.transforms:
            when = _stamp_ns(transform.header.stamp) if clock == "header" else recorded
            out.append((when, transform))
    else:
        header = getattr(message, "header", None)
        when = _stamp_ns(header.stamp) if clock == "header" and header else recorded
        out.append((when, message))


# ----------------------------------------------------------------------------- poses


def raw_pose(pose: Any) -> RawPose:
    p, q = pose.position, pose.orientation
    return (float(p.x), float(p.y), float(p.z)), (float(q.x), float(q.y), float(q.z), float(q.w))


def _compose(a: RawPose, b: RawPose) -> RawPose:
    """The pose ``a * b`` (``b`` given in the frame whose pose is ``a``)."""
    rotation = Rotation.from_quat(a[1])
    x, y, z = (rotation.apply(b[0]) + a[0]).tolist()
    qx, qy, qz, qw = (rotation * Rotation.from_quat(b[1])).as_quat().tolist()
    return (x, y, z), (qx, qy, qz, qw)


def _inverse(a: RawPose) -> RawPose:
    rotation = Rotation.from_quat(a[1]).inv()
    x, y, z = (-rotation.apply(a[0])).tolist()
    qx, qy, qz, qw = rotation.as_quat().tolist()
    return (x, y, z), (qx, qy, qz, qw)


class TfTree:
    """The transforms of ``/tf`` and ``/tf_static`` as tf2 looks them up.

    Every frame has one parent. A ``/tf_static`` edge holds at every time; a ``/tf`` edge is
    known from its first stamp to its last: at a stamp it is the transform recorded there,
    between two stamps the translation is interpolated linearly and the rotation by slerp,
    and a lookup before its first or after its last stamp is refused (tf2 does not
    extrapolate; within :data:`TF_TOLERANCE_NS` of it, that stamp's transform is taken), as
    is one between two stamps further apart than ``max_gap_ns``.
    """

    def __init__(self, bag: Bag, max_gap_ns: int) -> None:
        self.bag = bag
        self.max_gap_ns = max_gap_ns
        self.parent: dict[str, str] = {}
        self.static: dict[str, RawPose] = {}
        self.dynamic: dict[str, TfSamples] = {}
        for _, t in bag.messages.get(TF_STATIC, []):
            self.static[self._child(t, TF_STATIC)] = _transform_pose(t)  # the last one holds
        samples: dict[str, dict[int, RawPose]] = {}
        for when, t in bag.messages.get(TF, []):
            child = self._child(t, TF)
            if child in self.static:
                raise bag.fail(f"frame '{child}' is on both /tf and /tf_static", "Publish each "
                               "frame's transform on one of them", topic=TF)
            samples.setdefault(child, {})[when] = _transform_pose(t)  # the last at a stamp
        self.dynamic = {child: TfSamples.of(by_stamp) for child, by_stamp in samples.items()}
        self.frames = set(self.parent) | set(self.parent.values())

    def _child(self, t: Any, topic: str) -> str:
        """The transform's child frame, whose parent must be the one it had before."""
        child, parent = frame_name(t.child_frame_id), frame_name(t.header.frame_id)
        known = self.parent.setdefault(child, parent)
        if known != parent:
            raise self.bag.fail(f"frame '{child}' has the parent '{known}' and the parent "
                                f"'{parent}'", "Record a tree of frames (one parent each)",
                                topic=topic)
        return child

    def _up(self, frame: str) -> list[str]:
        """``frame`` and its ancestors, up to its root."""
        up = [frame]
        while (parent := self.parent.get(up[-1])) is not None:
            if parent in up:
                raise self.bag.fail(f"the transforms form a loop through frame '{parent}'",
                                    "Record a tree of frames", topic=TF)
            up.append(parent)
        return up

    def path(self, base: str, frame: str) -> tuple[list[str], list[str]] | None:
        """The frames whose edges lead from ``frame`` and from ``base`` up to their nearest
        common ancestor (the ancestor left out); None when they have none."""
        up, base_up = self._up(frame), self._up(base)
        common = next((f for f in up if f in base_up), None)
        if common is None:
            return None
        return up[:up.index(common)], base_up[:base_up.index(common)]

    def lookup(self, base: str, frame: str, when: int) -> RawPose | None:
        """The pose of ``frame`` in ``base`` at ``when``; None without a path."""
        path = self.path(base, frame)
        if path is None:
            return None
        frame_pose, base_pose = (self._composed(children, when) for children in path)
        if base_pose is None:
            return frame_pose if frame_pose is not None else IDENTITY
        inverse = _inverse(base_pose)
        return inverse if frame_pose is None else _compose(inverse, frame_pose)

    def _composed(self, children: list[str], when: int) -> RawPose | None:
        """The pose of ``children[0]`` in the parent of ``children[-1]``; None: identity,
        kept exact (not composed), as is a single edge."""
        pose: RawPose | None = None
        for child in children:
            edge = self.edge(child, when)
            pose = edge if pose is None else _compose(edge, pose)
        return pose

    def edge(self, child: str, when: int) -> RawPose:
        """The transform from ``child``'s parent to ``child`` at ``when``."""
        if child in self.static:
            return self.static[child]
        samples = self.dynamic[child]
        stamps = samples.stamps
        k = int(np.searchsorted(stamps, when, side="right"))  # stamps[k - 1] <= when
        if k and stamps[k - 1] == when:
            return samples.poses[k - 1]
        if k == 0 or k == len(stamps):
            nearest = 0 if k == 0 else k - 1
            if abs(int(stamps[nearest]) - when) <= TF_TOLERANCE_NS:
                return samples.poses[nearest]
            side = "before its first" if k == 0 else "after its last"
            raise self._refused(child, when, f"{side} stamp: its stamps run from "
                                f"{self.bag.offset(int(stamps[0]))} to "
                                f"{self.bag.offset(int(stamps[-1]))} s",
                                "tf2 does not extrapolate: look it up within its stamps, or "
                                "record the transform over the whole demonstration")
        before, after = int(stamps[k - 1]), int(stamps[k])
        if after - before > self.max_gap_ns:
            raise self._refused(child, when, f"between its stamps at {self.bag.offset(before)} "
                                f"and {self.bag.offset(after)} s, which are "
                                f"{(after - before) / 1e9:.3f} s apart: more than "
                                f"{option('tf_max_gap')} ({self.max_gap_ns / 1e9:g} s)",
                                f"Record it without the gap, or raise {option('tf_max_gap')}")
        return samples.interpolated(k, (when - before) / (after - before))

    def _refused(self, child: str, when: int, problem: str, fix: str) -> InputFormatError:
        return self.bag.fail(f"the transform from frame '{self.parent[child]}' to frame "
                             f"'{child}' is looked up at {self.bag.at(when)}, {problem}", fix,
                             topic=TF)

    def _dynamic_between(self, base: str, frame: str) -> list[str]:
        """The children of the ``/tf`` (not static) edges between ``frame`` and ``base``."""
        path = self.path(base, frame)
        return [] if path is None else [c for c in (*path[0], *path[1]) if c in self.dynamic]

    def spans(self, base: str, frames: Sequence[str]) -> list[tuple[int, int, str]]:
        """When the ``/tf`` edges between each of ``frames`` and ``base`` are known: the
        first and last stamp of each edge, and the edge in words."""
        children = dict.fromkeys(c for f in frames for c in self._dynamic_between(base, f))
        return [(int(self.dynamic[c].stamps[0]), int(self.dynamic[c].stamps[-1]),
                 f"the transform from frame '{self.parent[c]}' to frame '{c}'")
                for c in children]

    def stamps(self, base: str, frame: str) -> list[int]:
        """Every stamp of the ``/tf`` edges between ``frame`` and ``base``, in order."""
        return sorted({int(w) for c in self._dynamic_between(base, frame)
                       for w in self.dynamic[c].stamps})

    def frames_shown(self) -> str:
        return ", ".join(sorted(self.frames)) or "none"


@dataclass(frozen=True)
class TfSamples:
    """One ``/tf`` edge: its stamps (ns, increasing) and the transform at each."""

    stamps: np.ndarray
    poses: tuple[RawPose, ...]

    @classmethod
    def of(cls, by_stamp: Mapping[int, RawPose]) -> TfSamples:
        stamps = sorted(by_stamp)
        return cls(np.array(stamps, dtype=np.int64), tuple(by_stamp[s] for s in stamps))

    def interpolated(self, k: int, fraction: float) -> RawPose:
        """The transform ``fraction`` of the way from stamp ``k - 1`` to stamp ``k``:
        translation linear, rotation by slerp."""
        (a, qa), (b, qb) = self.poses[k - 1], self.poses[k]
        x, y, z = (np.add(a, fraction * np.subtract(b, a))).tolist()
        slerp = Slerp([0.0, 1.0], Rotation.from_quat([qa, qb]))
        qx, qy, qz, qw = slerp(fraction).as_quat().tolist()
        return (x, y, z), (qx, qy, qz, qw)


def _transform_pose(t: Any) -> RawPose:
    v, q = t.transform.translation, t.transform.rotation
    return (float(v.x), float(v.y), float(v.z)), (float(q.x), float(q.y), float(q.z), float(q.w))


def _latest(messages: list[tuple[int, Any]], when: int) -> Any | None:
    k = bisect_right([t for t, _ in messages], when)
    return messages[k - 1][1] if k else None


# --------------------------------------------------------------------------- sidecar


def latest_in(bag: Bag, topic: str, when: int, base: str, what: str) -> Any:
    """The latest message of a stamped topic at ``when``, which must be in the base frame."""
    message = _latest(bag.messages[topic], when)
    if message is None:
        raise bag.fail(f"has no message of {what} at or before {bag.at(when)}",
                       f"Start recording {what} earlier", topic=topic)
    frame = frame_name(message.header.frame_id)
    if frame != base:
        raise bag.fail(f"its poses are in frame '{frame}', not the base frame '{base}'",
                       f"Publish {what} in the base frame, or pass that frame as "
                       f"{option('base_frame')}",
                       topic=topic)
    return message


def read_sidecar(attributes: Any, source: str) -> Sidecar:
    """The sidecar's objects in their order: (id, attributes, extent or None)."""
    if not isinstance(attributes, Mapping):
        raise InputFormatError(f"{source}: the sidecar (attributes) is "
                               f"{type(attributes).__name__}. {_SIDECAR_FIX}")
    return [_sidecar_entry(object_id, entry, source) for object_id, entry in attributes.items()]


_SIDECAR_FIX = ("Give the sidecar as a mapping: object id -> {\"attributes\": {...}, "
                "\"extent\": {\"x\": .., \"y\": .., \"z\": ..}}")


def _sidecar_entry(object_id: Any, entry: Any, source: str) -> tuple[str, dict, dict | None]:
    if isinstance(object_id, bool) or not isinstance(object_id, (str, int)) or object_id == "":
        raise InputFormatError(f"{source}: sidecar object id {object_id!r} is not a "
                               f"non-empty string. {_SIDECAR_FIX}")
    where = f"{source}: sidecar object '{object_id}'"
    if entry is None:
        entry = {}
    if not isinstance(entry, Mapping):
        raise InputFormatError(f"{where} is {type(entry).__name__}. {_SIDECAR_FIX}")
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
    return str(object_id), dict(values), None if extent is None else dict(extent)


# ----------------------------------------------------------------------- objects


@dataclass(frozen=True)
class Recording:
    """One bag read with its layout: where the poses of any instant are looked up."""

    bag: Bag
    layout: BagLayout
    sidecar: Sidecar
    frames: tuple[str, ...]  # the object frames looked up: those in the bag (none with a topic)
    tree: TfTree | None  # None when nothing is read from /tf

    @property
    def base(self) -> str:
        return frame_name(self.layout.base_frame)


def recording(path: str | os.PathLike, layout: BagLayout, sidecar: Sidecar,
              frames: Sequence[str], wanted: Wanted, tf_option: str, kind: str) -> Recording:
    """Read ``wanted`` from the bag; ``/tf`` is wanted when poses are looked up in it.

    Of the object ``frames``, those the bag holds are looked up (see :func:`_present`);
    ``kind`` ("demonstration" or "scene") is what the others are left out of.
    """
    bag = read_bag(path, wanted, layout.clock)
    if TF not in wanted:
        return Recording(bag, layout, sidecar, tuple(frames), None)
    if TF not in bag.messages and TF_STATIC not in bag.messages:
        raise bag.missing(TF, tf_option)
    tree = TfTree(bag, round(layout.tf_max_gap * 1e9))
    return Recording(bag, layout, sidecar, _present(bag, tree, frames, layout, kind), tree)


def _present(bag: Bag, tree: TfTree, frames: Sequence[str], layout: BagLayout,
             kind: str) -> tuple[str, ...]:
    """The object frames the bag holds. A lab-wide sidecar lists more objects than one bag:
    those it lacks are left out with a note, unless the layout is strict or they were named
    in ``object_frames``; a bag with none of them is refused."""
    absent = [f for f in frames if f not in tree.frames]
    if not absent:
        return tuple(frames)
    never_seen = (f"object frame(s) {', '.join(repr(f) for f in absent)} never seen in /tf or "
                  f"/tf_static (frames seen: {tree.frames_shown()})")
    if layout.object_frames:
        raise bag.fail(never_seen, "Record the objects' transforms, or leave them out of "
                       f"{option('object_frames')}", topic=TF)
    if layout.strict:
        raise bag.fail(f"sidecar {never_seen}", "Record the objects' transforms, or remove "
                       f"them from the sidecar (without {option('strict')}, sidecar objects a "
                       "bag lacks are left out)", topic=TF)
    if len(absent) == len(frames):
        raise bag.fail(f"holds none of the sidecar's objects: {never_seen}", "Record the "
                       "objects' transforms, or give the sidecar of the objects recorded",
                       topic=TF)
    note(bag.path, f"sidecar object(s) {', '.join(absent)} are not in its /tf or /tf_static, "
         f"so left out of this {kind}")
    return tuple(f for f in frames if f not in absent)


def object_frames_to_read(source: str, sidecar: Sidecar, layout: BagLayout) -> list[str]:
    """The object frames to look up (empty with an object topic), each in the sidecar."""
    if layout.object_topic is not None:
        return []
    ids = {object_id for object_id, _, _ in sidecar}
    frames = [frame_name(f) for f in layout.object_frames] or [i for i, _, _ in sidecar]
    missing = [f for f in frames if f not in ids]
    if missing:
        raise InputFormatError(f"bag '{source}': object frame(s) {missing} of "
                               f"{option('object_frames')} have no entry in the sidecar. Add one "
                               "for each (an empty {} gives no attributes)")
    return frames


def object_poses(rec: Recording, when: int) -> list[dict[str, Any]]:
    """The objects at ``when``, in the layout of ``docs/formats.md``."""
    if rec.layout.object_topic is not None:
        poses = _topic_poses(rec, rec.layout.object_topic, when)
    else:
        poses = {name: frame_pose(rec, name, when) for name in rec.frames}
    entries = {object_id: (values, extent) for object_id, values, extent in rec.sidecar}
    objects = []
    for object_id, pose in poses.items():
        values, extent = entries[object_id]
        obj: dict[str, Any] = {"id": object_id, "pose": pose_dict(*pose),
                               "attributes": dict(values)}
        if extent is not None:
            obj["extent"] = dict(extent)
        objects.append(obj)
    return objects


def _topic_poses(rec: Recording, topic: str, when: int) -> dict[str, RawPose]:
    """The sidecar's objects, in its order, as the poses of the PoseArray at ``when``."""
    message = latest_in(rec.bag, topic, when, rec.base, "the object poses")
    if len(message.poses) != len(rec.sidecar):
        raise rec.bag.fail(f"its message at {rec.bag.at(when)} has {len(message.poses)} poses "
                           f"but the sidecar lists {len(rec.sidecar)} objects "
                           f"({', '.join(i for i, _, _ in rec.sidecar)})",
                           "List in the sidecar exactly the objects of the PoseArray, in its "
                           "order (the i-th pose is the i-th sidecar object, so a lab-wide "
                           "sidecar with more objects cannot be matched: give each bag its "
                           "own, or read the objects from /tf frames)", topic=topic)
    return {object_id: raw_pose(p) for (object_id, _, _), p in zip(rec.sidecar, message.poses)}


Known = tuple[int, str]  # an instant, and what is first or last known there


def known_span(rec: Recording, firsts: Sequence[Known], frames: Sequence[str],
               what: str) -> tuple[Known, Known]:
    """The first and the last instant at which ``what`` is all known: everything of
    ``firsts`` (each known from its instant on) and every ``/tf`` edge between ``frames`` and
    the base frame, within the messages read."""
    every = [w for messages in rec.bag.messages.values() for w, _ in messages]
    starts, ends = list(firsts), [(max(every), "the messages read")]
    if rec.tree is not None:
        for first, last, edge in rec.tree.spans(rec.base, frames):
            starts.append((first, edge))
            ends.append((last, edge))
    start, end = max(starts, key=lambda k: k[0]), min(ends, key=lambda k: k[0])
    if end[0] < start[0]:
        raise rec.bag.fail(f"has no instant at which {what} are all known: {start[1]} is "
                           f"first known at {rec.bag.at(start[0])}, but {end[1]} last at "
                           f"{rec.bag.at(end[0])}", "Record them over a common stretch of time")
    return start, end


def frame_pose(rec: Recording, name: str, when: int) -> RawPose:
    """The pose of ``/tf`` frame ``name`` (an object frame, or the tool) in the base frame."""
    tree = rec.tree
    assert tree is not None  # read whenever a frame is looked up
    pose = tree.lookup(rec.base, name, when)
    if pose is None:
        raise rec.bag.fail(f"frame '{name}' has no transform path to the base frame "
                           f"'{rec.base}' at {rec.bag.at(when)} (frames seen: "
                           f"{tree.frames_shown()})", "Record the transforms that connect "
                           f"them, or choose another {option('base_frame')}", topic=TF)
    return pose


def seen_frame(rec: Recording, name: str) -> None:
    """Refuse frame ``name`` (the tool or base frame) when the TF tree never saw it."""
    assert rec.tree is not None  # read whenever a frame is looked up
    if name not in rec.tree.frames:
        raise rec.bag.fail(f"frame '{name}' is never seen in /tf or /tf_static (frames seen: "
                           f"{rec.tree.frames_shown()})",
                           "Record its transform, or name the right frame", topic=TF)


def ee_pose(rec: Recording, when: int) -> RawPose:
    """The end effector's pose at ``when``, from ``ee_topic`` or the tool frame."""
    layout = rec.layout
    if layout.ee_topic is not None:
        return raw_pose(latest_in(rec.bag, layout.ee_topic, when, rec.base,
                                  "the end-effector pose").pose)
    assert layout.tool_frame is not None
    tool = frame_name(layout.tool_frame)
    seen_frame(rec, tool)
    seen_frame(rec, rec.base)
    return frame_pose(rec, tool, when)


# ------------------------------------------------------------------- paths and names


def bag_name(path: str | os.PathLike) -> str:
    bag = Path(path)
    return bag.stem if bag.suffix in BAG_SUFFIXES else bag.name


def printable_path(path: Any) -> str:
    text = os.fspath(path) if isinstance(path, (str, os.PathLike)) else repr(path)
    text = text if isinstance(text, str) else text.decode("utf-8", "replace")
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def bags_in(paths: str | os.PathLike | Sequence[str | os.PathLike]) -> list[Path]:
    """The bags of a folder (or one bag), or of a list, sorted by file name."""
    if isinstance(paths, (str, os.PathLike)):
        folder = Path(paths)
        if not folder.is_dir() or (folder / "metadata.yaml").exists():
            found = [checked_bag_path(folder)]
        else:
            found = [p for p in folder.iterdir()
                     if (p.is_file() and p.suffix in BAG_SUFFIXES)
                     or (p.is_dir() and (p / "metadata.yaml").exists())]
            if not found:
                raise InputFormatError(f"folder '{folder}' holds no bags (.bag, .mcap, .db3 "
                                       "files or ROS 2 bag directories). Give a folder of bags "
                                       "or a list of bag paths")
    else:
        found = [checked_bag_path(p) for p in paths]
        if not found:
            raise InputFormatError("the list of bags is empty. Give at least one bag")
    return sorted(found, key=lambda p: (p.name, str(p)))

