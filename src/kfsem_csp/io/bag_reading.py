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

from scipy.spatial.transform import Rotation

from ..errors import InputFormatError
from .bag_layout import BagLayout, option

TF, TF_STATIC = "/tf", "/tf_static"
TF_TYPE = "tf2_msgs/msg/TFMessage"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
JOINT_STATE = "sensor_msgs/msg/JointState"
BOOL = "std_msgs/msg/Bool"
STRING = "std_msgs/msg/String"
BAG_SUFFIXES = (".bag", ".mcap", ".db3")
_SIDECAR_KEYS = {"attributes", "extent"}

RawPose = tuple[tuple[float, float, float], tuple[float, float, float, float]]
Edge = tuple[str, tuple[float, float, float], tuple[float, float, float, float]]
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


def _canonical_type(msgtype: str) -> str:
    """``pkg/msg/Name`` for ``pkg/Name`` or ``pkg/msg/Name``."""
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else msgtype


def frame_name(frame: str) -> str:
    """A tf frame id without the leading slash ROS 1 allowed (tf2 does the same)."""
    return frame[1:] if frame.startswith("/") else frame


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def seconds(ns: int) -> str:
    return f"{ns / 1e9:.9f} s"


@dataclass
class Bag:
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
    reader = _open_reader(rosbags, bag_file)
    try:
        bag = Bag(str(bag_file), {name: _canonical_type(info.msgtype or "?")
                                  for name, info in reader.topics.items()})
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


def _open_reader(rosbags: Any, path: Path) -> Any:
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
        raise bag.fail(f"has a message at {seconds(recorded)} that cannot be decoded: {error}",
                       "Check the bag (e.g. rosbag check)", topic=connection.topic) from None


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


def pose_dict(pose: RawPose) -> dict[str, dict[str, float]]:
    (x, y, z), (qx, qy, qz, qw) = pose
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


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
    """The transforms of ``/tf`` and ``/tf_static``: child frame -> its parent edges."""

    def __init__(self, bag: Bag) -> None:
        self.bag = bag
        self.static: dict[str, Edge] = {}
        self.stamps: dict[str, list[int]] = {}
        self.edges: dict[str, list[Edge]] = {}
        self.frames: set[str] = set()
        for _, t in bag.messages.get(TF_STATIC, []):
            child, parent = frame_name(t.child_frame_id), frame_name(t.header.frame_id)
            self.static[child] = (parent, *self._pose(t))
            self.frames.update((child, parent))
        for when, t in bag.messages.get(TF, []):
            child, parent = frame_name(t.child_frame_id), frame_name(t.header.frame_id)
            self.stamps.setdefault(child, []).append(when)
            self.edges.setdefault(child, []).append((parent, *self._pose(t)))
            self.frames.update((child, parent))

    @staticmethod
    def _pose(t: Any) -> RawPose:
        v, q = t.transform.translation, t.transform.rotation
        return (float(v.x), float(v.y), float(v.z)), (float(q.x), float(q.y), float(q.z),
                                                      float(q.w))

    def edge(self, child: str, when: int) -> Edge | None:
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

    def chain(self, frame: str, when: int) -> list[tuple[str, Edge]]:
        """The edges from ``frame`` up to its root at ``when``: (child, edge)."""
        chain: list[tuple[str, Edge]] = []
        seen = {frame}
        while (edge := self.edge(frame, when)) is not None:
            chain.append((frame, edge))
            frame = edge[0]
            if frame in seen:
                raise self.bag.fail(f"the transforms form a loop through frame '{frame}' at "
                                    f"{seconds(when)}", "Record a tree of frames", topic=TF)
            seen.add(frame)
        return chain

    def lookup(self, base: str, frame: str, when: int) -> RawPose | None:
        """The pose of ``frame`` in ``base`` at ``when``; None without a path."""
        identity: RawPose = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        if frame == base:
            return identity
        up = self.chain(frame, when)
        base_up = self.chain(base, when)
        base_frames = [base, *(edge[0] for _, edge in base_up)]
        frames = [frame, *(edge[0] for _, edge in up)]
        common = next((f for f in frames if f in base_frames), None)
        if common is None:
            return None

        def to_common(chain: list[tuple[str, Edge]], start: str) -> RawPose | None:
            pose: RawPose | None = None  # None: identity (kept exact, not composed)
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


def latest_in(bag: Bag, topic: str, when: int, base: str, what: str) -> Any:
    """The latest message of a stamped topic at ``when``, which must be in the base frame."""
    message = _latest(bag.messages[topic], when)
    if message is None:
        raise bag.fail(f"has no message of {what} before {seconds(when)}",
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
    frames: tuple[str, ...]  # the object frames to look up (none with an object topic)
    tree: TfTree | None  # None when nothing is read from /tf

    @property
    def base(self) -> str:
        return frame_name(self.layout.base_frame)


def recording(path: str | os.PathLike, layout: BagLayout, sidecar: Sidecar,
              frames: Sequence[str], wanted: Wanted, tf_option: str) -> Recording:
    """Read ``wanted`` from the bag; ``/tf`` is wanted when poses are looked up in it."""
    bag = read_bag(path, wanted, layout.clock)
    uses_tf = TF in wanted
    if uses_tf and TF not in bag.messages and TF_STATIC not in bag.messages:
        raise bag.missing(TF, tf_option)
    return Recording(bag, layout, sidecar, tuple(frames), TfTree(bag) if uses_tf else None)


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
        poses = {name: frame_pose(rec, name, when, "object frame") for name in rec.frames}
    entries = {object_id: (values, extent) for object_id, values, extent in rec.sidecar}
    objects = []
    for object_id, pose in poses.items():
        values, extent = entries[object_id]
        obj: dict[str, Any] = {"id": object_id, "pose": pose_dict(pose),
                               "attributes": dict(values)}
        if extent is not None:
            obj["extent"] = dict(extent)
        objects.append(obj)
    return objects


def _topic_poses(rec: Recording, topic: str, when: int) -> dict[str, RawPose]:
    """The sidecar's objects, in its order, as the poses of the PoseArray at ``when``."""
    message = latest_in(rec.bag, topic, when, rec.base, "the object poses")
    if len(message.poses) != len(rec.sidecar):
        raise rec.bag.fail(f"its message at {seconds(when)} has {len(message.poses)} poses but "
                           f"the sidecar lists {len(rec.sidecar)} objects "
                           f"({', '.join(i for i, _, _ in rec.sidecar)})",
                           "List in the sidecar exactly the objects of the PoseArray, in its "
                           "order (the i-th pose is the i-th sidecar object)", topic=topic)
    return {object_id: raw_pose(p) for (object_id, _, _), p in zip(rec.sidecar, message.poses)}


def frame_pose(rec: Recording, name: str, when: int, what: str) -> RawPose:
    """The pose of ``/tf`` frame ``name`` (an object frame, or the tool) in the base frame."""
    tree = seen_frame(rec, name, what)
    pose = tree.lookup(rec.base, name, when)
    if pose is None:
        raise rec.bag.fail(f"frame '{name}' has no transform path to the base frame "
                           f"'{rec.base}' at {seconds(when)} (frames seen: "
                           f"{tree.frames_shown()})", "Record the transforms that connect "
                           f"them, or choose another {option('base_frame')}", topic=TF)
    return pose


def seen_frame(rec: Recording, name: str, what: str) -> TfTree:
    """The TF tree, which must have seen frame ``name``."""
    tree = rec.tree
    assert tree is not None  # read whenever a frame is looked up
    if name not in tree.frames:
        fix = (f"Record the object's transform, or remove it from the sidecar or "
               f"{option('object_frames')}" if what == "object frame"
               else "Record its transform, or name the right frame")
        raise rec.bag.fail(f"{what} '{name}' is never seen in /tf or /tf_static (frames seen: "
                           f"{tree.frames_shown()})", fix, topic=TF)
    return tree


def ee_pose(rec: Recording, when: int) -> RawPose:
    """The end effector's pose at ``when``, from ``ee_topic`` or the tool frame."""
    layout = rec.layout
    if layout.ee_topic is not None:
        return raw_pose(latest_in(rec.bag, layout.ee_topic, when, rec.base,
                                  "the end-effector pose").pose)
    assert layout.tool_frame is not None
    tool = frame_name(layout.tool_frame)
    seen_frame(rec, tool, "frame")
    seen_frame(rec, rec.base, "frame")
    return frame_pose(rec, tool, when, "frame")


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

