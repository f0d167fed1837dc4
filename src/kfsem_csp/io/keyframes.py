"""Keyframes of a bag: the instants a demonstration keeps.

:func:`keyframe_times` finds the keyframes by the layout's ``keyframes`` mode, from the
gripper's states decoded in :mod:`.gripper`.
"""

from __future__ import annotations

import math

from scipy.spatial.transform import Rotation

from .bag_layout import option
from .bag_reading import (
    TF,
    Known,
    RawPose,
    Recording,
    ee_pose,
    frame_name,
    known_span,
    raw_pose,
)
from .gripper import GripperStates

__all__ = ["keyframe_times", "rest_times"]


# --------------------------------------------------------------------------- times


def keyframe_times(rec: Recording, states: GripperStates) -> list[int]:
    """The keyframes' times, in order, by the layout's ``keyframes`` mode."""
    start, end = _span(rec, states)
    if rec.layout.keyframes == "gripper":
        times = _gripper_times(rec, states, start, end)
    elif rec.layout.keyframes == "topic":
        times = _topic_times(rec)
    else:
        times = _rest_keyframes(rec, start[0], end[0])
    return sorted(set(times))


def _span(rec: Recording, states: GripperStates) -> tuple[Known, Known]:
    """The first and the last instant at which the gripper, end effector and objects are all
    known: no keyframe between them extrapolates a /tf transform."""
    firsts: list[Known] = [(states[0][0], "the gripper")]
    for topic in (rec.layout.ee_topic, rec.layout.object_topic):
        if topic is not None and rec.bag.messages[topic]:
            firsts.append((rec.bag.messages[topic][0][0], f"topic '{topic}'"))
    tool = [frame_name(rec.layout.tool_frame)] if rec.layout.tool_frame else []
    return known_span(rec, firsts, [*tool, *rec.frames],
                      "the gripper, end effector and objects")


def _gripper_times(rec: Recording, states: GripperStates, start: Known,
                   end: Known) -> list[int]:
    """The start, every change of the gripper after it, and the end."""
    changes = [w for (w, c), (_, before) in zip(states[1:], states) if c != before
               and w > start[0]]
    late = [w for w in changes if w > end[0]]
    if late:
        raise rec.bag.fail(f"the gripper changes at {rec.bag.at(late[0])}, after the last "
                           f"instant at which everything is known ({rec.bag.at(end[0])}: "
                           f"{end[1]} ends there)", "Record the transforms and poses until after "
                           "the gripper's last change", topic=rec.layout.gripper_topic)
    return [start[0], *changes, end[0]]


def _topic_times(rec: Recording) -> list[int]:
    topic = rec.layout.keyframe_topic
    assert topic is not None  # BagLayout: keyframes="topic" goes with it
    times = [when for when, _ in rec.bag.messages[topic]]
    if not times:
        raise rec.bag.fail("has no messages, so no keyframes", "Record one message per "
                           "keyframe", topic=topic)
    return times


def _rest_keyframes(rec: Recording, start: int, end: int) -> list[int]:
    layout = rec.layout
    times = rest_times(_ee_samples(rec, start, end), int(layout.rest_seconds * 1e9),
                       layout.rest_tolerance, layout.rest_angle)
    if not times:
        raise rec.bag.fail(f"the end effector never rests for {layout.rest_seconds} s",
                           f"Lower {option('rest_seconds')}, raise {option('rest_tolerance')}, "
                           f"or use {option('keyframes')} gripper or topic",
                           topic=layout.ee_topic or TF)
    return times


def _ee_samples(rec: Recording, start: int, end: int) -> list[tuple[int, RawPose]]:
    """The end effector's poses from the start to the end: its topic's messages, or one per
    stamp of its TF chain."""
    if rec.layout.ee_topic is not None:
        return [(w, raw_pose(m.pose)) for w, m in rec.bag.messages[rec.layout.ee_topic]
                if start <= w <= end]
    assert rec.tree is not None and rec.layout.tool_frame is not None
    stamps = rec.tree.stamps(rec.base, frame_name(rec.layout.tool_frame))
    return [(w, ee_pose(rec, w)) for w in sorted({start, *(w for w in stamps
                                                           if start <= w <= end)})]


def rest_times(samples: list[tuple[int, RawPose]], rest_ns: int, tolerance: float,
               angle: float) -> list[int]:
    """The times at which the pose has stayed within the tolerances for ``rest_ns``."""
    times: list[int] = []
    anchor: tuple[int, RawPose] | None = None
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
