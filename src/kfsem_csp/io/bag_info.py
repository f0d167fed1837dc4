"""What a bag holds, for choosing ``kfsem import-bag``'s options: its topics, the ``/tf``
frames, the gripper signals as the import would decode them, and the command line it
suggests (``kfsem bag-info``).

The topics' counts and rates are of the times the messages were recorded (no message is
decoded for them); the ``/tf`` frames and the gripper topics are read as the import reads
them (``clock``). Every ``sensor_msgs/JointState`` and ``std_msgs/Bool`` topic is a gripper
candidate unless one is named; a gripper that cannot be decoded is shown with the reason,
not raised.
"""

from __future__ import annotations

import os
import shlex
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from ..errors import InputFormatError, KfsemError
from .bag_layout import GRIPPER_MIN_DURATION, BagLayout, option
from .bag_reading import (
    BOOL,
    JOINT_STATE,
    TF,
    TF_STATIC,
    TF_TYPE,
    Bag,
    canonical_type,
    checked_bag_path,
    frame_name,
    open_reader,
    printable_path,
    read_bag,
    rosbags_package,
)
from .gripper import GripperReading, read_gripper

__all__ = ["TopicInfo", "FrameInfo", "GripperInfo", "BagInfo", "bag_info"]

_FINGER_WORDS = ("finger", "gripper", "hand", "jaw")


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type: str
    count: int
    rate_hz: float | None  # None: fewer than two messages, or all at one instant


@dataclass(frozen=True)
class FrameInfo:
    """A ``/tf`` or ``/tf_static`` frame and its parent (the latest one, should it change)."""

    frame: str
    parent: str
    static: bool
    count: int  # transforms of it (1 for a static one)


@dataclass(frozen=True)
class GripperInfo:
    """A gripper candidate as the import would read it: its joints, levels and events."""

    topic: str
    type: str
    joints: tuple[str, ...]  # all the JointState's joints (of its first message)
    read: tuple[str, ...]  # the joints read (summed); () for a Bool or its only joint
    levels: str | None  # the inferred levels, described
    thresholds: str | None
    events: tuple[tuple[float, str], ...]  # (seconds after the bag's start, "close"/"open")
    problem: str | None  # why the import would refuse it

    def to_dict(self) -> dict[str, Any]:
        return {"topic": self.topic, "type": self.type, "joints": list(self.joints),
                "read": list(self.read), "levels": self.levels, "thresholds": self.thresholds,
                "events": [{"time": t, "gripper": e} for t, e in self.events],
                "problem": self.problem}


@dataclass(frozen=True)
class BagInfo:
    path: str
    duration: float  # seconds from the first to the last message recorded
    topics: tuple[TopicInfo, ...]
    frames: tuple[FrameInfo, ...]
    roots: tuple[str, ...]  # the frames without a parent
    base_frame: str | None
    tool_frame: str | None
    grippers: tuple[GripperInfo, ...]
    command: str  # the kfsem import-bag command line it suggests

    def to_dict(self) -> dict[str, Any]:
        return {
            "bag": self.path, "duration": self.duration,
            "topics": [{"topic": t.name, "type": t.type, "count": t.count, "rate_hz": t.rate_hz}
                       for t in self.topics],
            "frames": [{"frame": f.frame, "parent": f.parent, "static": f.static,
                        "count": f.count} for f in self.frames],
            "roots": list(self.roots), "base_frame": self.base_frame,
            "tool_frame": self.tool_frame, "grippers": [g.to_dict() for g in self.grippers],
            "command": self.command}

    def lines(self) -> list[str]:
        out = [f"bag {self.path}: {self.duration:.3f} s", "topics:"]
        for t in self.topics:
            rate = "" if t.rate_hz is None else f", {t.rate_hz:.4g} Hz"
            out.append(f"  {t.name}  {t.type}  {t.count} message(s){rate}")
        if self.frames:
            out.append(f"frames (/tf, /tf_static), roots {', '.join(self.roots)}:")
            for f in self.frames:
                kind = "static" if f.static else f"{f.count} transform(s)"
                out.append(f"  {f.frame} <- {f.parent}  ({kind})")
        for g in self.grippers:
            read = f" reading {' + '.join(g.read)}" if g.read else ""
            out.append(f"gripper {g.topic} ({g.type}{read}):")
            if g.joints:
                out.append(f"  joints: {', '.join(g.joints)}")
            if g.problem is not None:
                out.append(f"  not decoded: {g.problem}")
                continue
            if g.levels is not None:
                out.append(f"  levels (inferred): {g.levels}")
            if g.thresholds is not None:
                out.append(f"  thresholds: {g.thresholds}")
            events = ", ".join(f"{e} at {t:.3f} s" for t, e in g.events) or "none"
            out.append(f"  events: {events}")
        out += ["suggested import:", f"  {self.command}"]
        return out


def bag_info(path: str | os.PathLike, *, gripper_topic: str | None = None,
             gripper_joints: tuple[str, ...] = (), gripper_closed_below: bool = True,
             clock: str = "header",
             gripper_threshold: float | tuple[float, ...] | None = None,
             gripper_min_duration: float = GRIPPER_MIN_DURATION) -> BagInfo:
    """What bag ``path`` holds (see the module); ``gripper_topic`` and ``gripper_joints``
    choose the gripper as for the import (default: every JointState and Bool topic, their
    finger joints guessed by name), and the other gripper fields decode it as
    :class:`BagLayout`'s do (default: levels inferred)."""
    # Only its gripper fields are read; the base frame is what this finds out.
    layout = BagLayout(base_frame="unknown", gripper_topic=gripper_topic,
                       gripper_joints=gripper_joints,
                       gripper_closed_below=gripper_closed_below, clock=clock,
                       gripper_threshold=gripper_threshold,
                       gripper_min_duration=gripper_min_duration)
    topics, span = _topics(path)
    types = {t.name: t.type for t in topics}
    candidates = [gripper_topic] if gripper_topic is not None else \
        [t.name for t in topics if t.type in (JOINT_STATE, BOOL)]
    if gripper_topic is not None and types.get(gripper_topic) not in (JOINT_STATE, BOOL):
        listed = ", ".join(f"{t.name} ({t.type})" for t in topics) or "none"
        raise InputFormatError(f"bag '{printable_path(path)}': {option('gripper_topic')} "
                               f"'{gripper_topic}' is not a sensor_msgs/JointState or "
                               f"std_msgs/Bool topic of the bag (its topics: {listed}). Name "
                               "one of those")
    wanted = {topic: ((), False, option("gripper_topic"))
              for topic in (TF, TF_STATIC, *candidates)}
    bag = read_bag(path, wanted, clock)
    frames = _frames(bag)
    roots = _roots(frames)
    base = max(roots, key=lambda r: _descendants(frames, r), default=None)
    tool = _tool(frames, base)
    grippers = tuple(_gripper(bag, topic, layout) for topic in candidates)
    info = BagInfo(printable_path(path), span, tuple(topics), tuple(frames), tuple(roots),
                   base, tool, grippers, "")
    return replace(info, command=_command(info, layout))


def _topics(path: str | os.PathLike) -> tuple[list[TopicInfo], float]:
    """Every topic with its count and rate, from the recorded times (nothing decoded)."""
    rosbags = rosbags_package()
    reader = open_reader(rosbags, checked_bag_path(path))
    try:
        times: dict[str, list[int]] = {name: [] for name in reader.topics}
        for connection, recorded, _ in reader.messages():
            times[connection.topic].append(recorded)
        types = {name: canonical_type(info.msgtype or "?") for name, info in reader.topics.items()}
    finally:
        reader.close()
    every = [w for stamps in times.values() for w in stamps]
    span = (max(every) - min(every)) / 1e9 if every else 0.0
    return [TopicInfo(name, types[name], len(stamps), _rate(stamps))
            for name, stamps in sorted(times.items())], span


def _rate(stamps: list[int]) -> float | None:
    if len(stamps) < 2 or max(stamps) == min(stamps):
        return None
    return (len(stamps) - 1) / ((max(stamps) - min(stamps)) / 1e9)


def _frames(bag: Bag) -> list[FrameInfo]:
    """Every child frame with its latest parent; a /tf edge wins over a /tf_static one."""
    found: dict[str, FrameInfo] = {}
    for topic in (TF_STATIC, TF):
        if bag.topics.get(topic) != TF_TYPE:
            continue
        counts: dict[str, int] = {}
        for _, t in bag.messages.get(topic, []):
            child, parent = frame_name(t.child_frame_id), frame_name(t.header.frame_id)
            counts[child] = counts.get(child, 0) + 1
            found[child] = FrameInfo(child, parent, topic == TF_STATIC, counts[child])
    return [found[name] for name in sorted(found)]


def _roots(frames: Sequence[FrameInfo]) -> list[str]:
    children = {f.frame for f in frames}
    return sorted({f.parent for f in frames} - children)


def _descendants(frames: Sequence[FrameInfo], root: str) -> int:
    below, grew = {root}, True
    while grew:
        more = {f.frame for f in frames if f.parent in below} - below
        below |= more
        grew = bool(more)
    return len(below) - 1


def _tool(frames: Sequence[FrameInfo], base: str | None) -> str | None:
    """The leaf at the end of the arm: the one deepest below ``base`` through a moving
    (``/tf``) edge, when it alone is the deepest."""
    if base is None:
        return None
    parent = {f.frame: f for f in frames}
    leaves = sorted({f.frame for f in frames} - {f.parent for f in frames})

    def depth(frame: str) -> tuple[int, int]:  # (edges to base, moving edges), or (-1, 0)
        edges = moving = 0
        while frame != base:
            if frame not in parent or edges > len(parent):
                return -1, 0
            moving += not parent[frame].static
            frame, edges = parent[frame].parent, edges + 1
        return edges, moving

    ranked = sorted(((depth(leaf), leaf) for leaf in leaves if depth(leaf)[1] > 0),
                    reverse=True)
    if not ranked or (len(ranked) > 1 and ranked[1][0][0] == ranked[0][0][0]):
        return None  # none moves, or two are as deep: it cannot tell
    return ranked[0][1]


def _gripper(bag: Bag, topic: str, layout: BagLayout) -> GripperInfo:
    messages = bag.messages.get(topic, [])
    kind = bag.topics[topic]
    joints = tuple(messages[0][1].name) if messages and kind == JOINT_STATE else ()
    read = tuple(layout.gripper_joints) or (_fingers(joints) if len(joints) > 1 else ())
    try:
        reading = read_gripper(bag, topic, replace(layout, gripper_joints=read))
    except KfsemError as error:
        return GripperInfo(topic, kind, joints, read, None, None, (), str(error))
    return GripperInfo(topic, kind, joints, read, _levels(reading),
                       None if reading.band is None else reading.band.describe(),
                       _events(bag, reading), None)


def _fingers(joints: Sequence[str]) -> tuple[str, ...]:
    """The joints named like fingers (none if none is)."""
    return tuple(j for j in joints if any(word in j.lower() for word in _FINGER_WORDS))


def _levels(reading: GripperReading) -> str | None:
    return None if reading.levels is None else reading.levels.describe()


def _events(bag: Bag, reading: GripperReading) -> tuple[tuple[float, str], ...]:
    return tuple((round((when - bag.start) / 1e9, 9), "close" if closed else "open")
                 for when, closed in reading.events())


def _command(info: BagInfo, layout: BagLayout) -> str:
    """The import it suggests, with the gripper options it was given: placeholders in
    capitals where it cannot tell."""
    decoded = [g for g in info.grippers if g.problem is None and g.events]
    gripper = decoded[0] if len(decoded) == 1 else None
    words = ["kfsem", "import-bag", info.path, "-o", "demonstrations.json",
             "--base-frame", info.base_frame or "BASE_FRAME",
             "--tool-frame", info.tool_frame or "TOOL_FRAME",
             "--gripper-topic", gripper.topic if gripper else "GRIPPER_TOPIC"]
    for joint in gripper.read if gripper else ():
        words += ["--gripper-joint", joint]
    if not layout.gripper_closed_below:
        words.append("--gripper-closed-above")
    if layout.gripper_band is not None:
        words += ["--gripper-threshold", ",".join(f"{v:g}" for v in layout.gripper_band)]
    if layout.gripper_min_duration != GRIPPER_MIN_DURATION:
        words += ["--gripper-min-duration", f"{layout.gripper_min_duration:g}"]
    words += ["--attributes", "SIDECAR.yaml", "--schema", "NAME=discrete"]
    return " ".join(w if w.isupper() or w == "NAME=discrete" else shlex.quote(w)
                    for w in words)
