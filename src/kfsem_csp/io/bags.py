"""ROS bags in and out: keyframe demonstrations and scenes from bags, targets into a bag.

The public face of five modules: :mod:`.bag_layout` (:class:`BagLayout`, the frames, topics
and reading options of one recording setup), :mod:`.bag_reading` (messages, the TF tree,
the sidecar and the objects' poses), :mod:`.gripper` (the gripper's states),
:mod:`.keyframes` (the keyframes' instants) and :mod:`.bag_writing` (targets into a bag).

Reads ROS 1 ``.bag`` files and ROS 2 bags (a directory with ``metadata.yaml``, or a single
``.mcap`` / ``.db3`` file) with `rosbags <https://pypi.org/project/rosbags/>`_, which needs no
ROS installation. rosbags is an optional extra (``pip install "kfsem-csp[ros]"``), imported
only when a bag is read or written.

What is read from a bag:

- the **end effector**: the chain of ``/tf`` (and ``/tf_static``) transforms from
  the layout's ``base_frame`` to ``tool_frame``, or a ``geometry_msgs/PoseStamped`` topic whose
  ``header.frame_id`` is ``base_frame``;
- the **gripper**: a ``sensor_msgs/JointState`` (its named finger joints, summed, against two
  thresholds given or inferred; :mod:`.gripper`) or a ``std_msgs/Bool`` (``True`` = closed)
  topic;
- the **objects**: ``/tf`` frames (each relative to ``base_frame``), or a
  ``geometry_msgs/PoseArray`` topic whose i-th pose is the i-th object of the *sidecar*;
- object **attributes** and extents come from the *sidecar*, a mapping
  ``object id -> {"attributes": {...}, "extent": {"x": .., "y": .., "z": ..}}`` (both keys
  optional) that callers read from a YAML or JSON file. It may describe a whole set-up: the
  objects a bag lacks are left out with a note (:mod:`.bag_notes`), unless the layout is
  ``strict`` or names them in ``object_frames``; a PoseArray needs exactly its objects.

Times: with ``clock="header"`` (the default) a stamped message is placed at its
``header.stamp`` (a ``/tf`` transform at its own stamp) and a message without a header
(``std_msgs/Bool``) at the time it was recorded; with ``clock="bag"`` every message is placed
at the time it was recorded. A ``/tf`` transform is looked up as tf2 does (:class:`.TfTree`:
interpolated between its stamps, never extrapolated, not across a gap wider than the layout's
``tf_max_gap``; ``/tf_static`` holds at every time); a pose topic or gripper state at time t
is the latest one at or before t. Every time in an error or note is in seconds after the
bag's start (its first recorded message). Grasps are not read from the bag: the learner
derives them from the gripper (``docs/formats.md``, "Grasp state").
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import InputFormatError
from ..records import DemonstrationSet, Scene
from ..results import pose_dict
from .bag_layout import BagLayout, layout_of, option
from .bag_reading import (
    BOOL,
    JOINT_STATE,
    POSE_ARRAY,
    POSE_STAMPED,
    TF,
    TF_STATIC,
    TF_TYPE,
    Recording,
    Wanted,
    bag_name,
    bags_in,
    ee_pose,
    known_span,
    object_frames_to_read,
    object_poses,
    printable_path,
    read_sidecar,
    recording,
)
from .bag_writing import (
    APPROACH_TOPIC,
    GRIPPER_COMMAND_TOPIC,
    TARGET_TOPIC,
    TARGETS_TOPIC,
    TOOL_FRAME_TOPIC,
    ros_messages,
    ros_stamp,
    target_frame_id,
    write_targets_bag,
)
from .gripper import GripperStates, check_changes, gripper_states, state_at
from .keyframes import keyframe_times

__all__ = [
    "BagLayout",
    "demonstration_from_bag",
    "demonstrations_from_bags",
    "demonstrations_document_from_bags",
    "scene_from_bag",
    "scene_document_from_bag",
    "write_targets_bag",
    "ros_messages",
    "target_frame_id",
    "TARGETS_TOPIC",
    "TARGET_TOPIC",
    "APPROACH_TOPIC",
    "GRIPPER_COMMAND_TOPIC",
    "TOOL_FRAME_TOPIC",
]

Sidecars = Mapping[str, Mapping[str, Any]]
_SCENE_FIELDS = frozenset({"base_frame", "object_frames", "object_topic", "clock", "tf_max_gap",
                           "strict"})


# ---------------------------------------------------------------------- demonstration


def demonstration_from_bag(path: str | os.PathLike, layout: BagLayout | None = None, *,
                           attributes: Sidecars, name: str | None = None,
                           **fields: Any) -> dict[str, Any]:
    """One demonstration from a bag, as a plain dict in the ``kfsem.demonstrations/1`` layout.

    Parameters
    ----------
    path
        A ROS 1 ``.bag`` file, or a ROS 2 bag (its directory, or a ``.mcap`` / ``.db3`` file).
    layout
        Where the bag keeps the end effector, gripper and objects, and how keyframes are found
        (:class:`BagLayout`; it needs ``gripper_topic`` and one of ``tool_frame`` and
        ``ee_topic``). Its fields may instead be given as keywords (``base_frame=...``).
    attributes
        The sidecar: object id -> ``{"attributes": {...}, "extent": {"x":, "y":, "z":}}``.
    name
        The demonstration's name (default: the bag's file or directory name, without suffix).

    Raises
    ------
    InputFormatError
        When rosbags is missing, a topic is missing or of another type, a frame has no
        transform path to ``base_frame``, a transform would be extrapolated or interpolated
        across a gap, an object of ``object_frames`` (with ``strict``: of the sidecar) or
        every sidecar object is missing, or there is no gripper message; the message names
        the bag, topic, frame and time (in seconds after the bag's start).
    """
    source = printable_path(path)
    sidecar = read_sidecar(attributes, f"bag '{source}'")
    layout = layout_of(layout, fields)
    layout.check_demonstration(source)
    frames = object_frames_to_read(source, sidecar, layout)
    rec = recording(path, layout, sidecar, frames, _demonstration_topics(layout, frames),
                    f"{option('tool_frame')} / {option('object_frames')} (or read poses from "
                    "topics)", "demonstration")
    reading = gripper_states(rec)
    states = reading.decoded.states
    keyframes = [_keyframe(rec, states, when) for when in keyframe_times(rec, states)]
    check_changes(rec, reading)
    return {"name": bag_name(path) if name is None else name, "keyframes": keyframes}


def _demonstration_topics(layout: BagLayout, frames: Sequence[str]) -> Wanted:
    """The topics a demonstration reads: (accepted types, required, option) of each."""
    wanted: dict[str, tuple[tuple[str, ...], bool, str]] = {}
    if layout.tool_frame is not None or frames:  # first, so that a topic named below as
        # something else is checked as that
        names = f"{option('tool_frame')} / {option('object_frames')}"
        wanted[TF] = ((TF_TYPE,), False, names)
        wanted[TF_STATIC] = ((TF_TYPE,), False, names)
    assert layout.gripper_topic is not None  # BagLayout.check_demonstration
    wanted[layout.gripper_topic] = ((JOINT_STATE, BOOL), True, option("gripper_topic"))
    if layout.ee_topic is not None:
        wanted[layout.ee_topic] = ((POSE_STAMPED,), True, option("ee_topic"))
    if layout.object_topic is not None:
        wanted[layout.object_topic] = ((POSE_ARRAY,), True, option("object_topic"))
    if layout.keyframe_topic is not None and layout.keyframe_topic not in wanted:
        wanted[layout.keyframe_topic] = ((), True, option("keyframe_topic"))  # any type
    return wanted


def _keyframe(rec: Recording, states: GripperStates, when: int) -> dict[str, Any]:
    closed = state_at(rec, states, when)  # first: no gripper yet is the likelier fault
    return {"end_effector": pose_dict(*ee_pose(rec, when)),
            "gripper": "closed" if closed else "open", "objects": object_poses(rec, when)}


# ------------------------------------------------------------------- several bags


def demonstrations_document_from_bags(
    paths: str | os.PathLike | Sequence[str | os.PathLike],
    layout: BagLayout | None = None,
    *,
    schema: Mapping[str, str],
    attributes: Sidecars | None = None,
    bag_attributes: Mapping[str, Sidecars] | None = None,
    **fields: Any,
) -> dict[str, Any]:
    """The ``kfsem.demonstrations/1`` document of :func:`demonstrations_from_bags`, not yet
    validated (to write it as a file: validate it with ``demonstrations_from_dict`` first)."""
    if "name" in fields:
        raise InputFormatError("demonstrations from bags are named after their bags; do not "
                               "pass name (rename the bags instead)")
    if (attributes is None) == (bag_attributes is None):
        raise InputFormatError(f"give exactly one of {option('attributes')} (a sidecar for "
                               f"every bag) and {option('bag_attributes')} (bag name -> "
                               "sidecar)")
    if layout is None and "base_frame" not in fields:
        raise InputFormatError(f"{option('base_frame')} is required: the fixed frame of every "
                               "pose")
    if not isinstance(schema, Mapping) or not schema:
        raise InputFormatError(f"{option('schema')} is required: attribute name -> "
                               "\"discrete\" or \"continuous\", for every attribute of the "
                               "sidecar")
    layout = layout_of(layout, fields)
    demonstrations = []
    for bag in bags_in(paths):
        sidecar = _sidecar_of(bag, attributes, bag_attributes)
        _check_declared(bag, sidecar, schema)
        demonstrations.append(demonstration_from_bag(bag, layout, attributes=sidecar))
    # The poses are the tool frame's; an ee_topic's PoseStamped names only its parent frame
    tool = {} if layout.tool_frame is None else {"tool_frame": layout.tool_frame}
    return {"format": "kfsem.demonstrations/1", "frame": layout.base_frame, **tool,
            "attributes": dict(schema), "demonstrations": demonstrations}


def _check_declared(bag: os.PathLike, sidecar: Sidecars, schema: Mapping[str, str]) -> None:
    """Refuse a sidecar attribute the schema does not declare, in the caller's words (the
    document's "attributes" field is the schema, which a bag's user never wrote)."""
    for object_id, values, _ in read_sidecar(sidecar, f"bag '{printable_path(bag)}'"):
        undeclared = sorted(set(values) - set(schema))
        if undeclared:
            name = undeclared[0]
            raise InputFormatError(
                f"bag '{printable_path(bag)}', sidecar object '{object_id}': attribute "
                f"'{name}' is not declared in {option('schema')} (declared: "
                f"{', '.join(sorted(schema))}). Declare it: {option('schema')} "
                f"{name}=discrete or {name}=continuous")


def _sidecar_of(bag: os.PathLike, attributes: Sidecars | None,
                bag_attributes: Mapping[str, Sidecars] | None) -> Sidecars:
    """The one sidecar of every bag, or this bag's own."""
    if bag_attributes is None:
        assert attributes is not None
        return attributes
    if bag_name(bag) not in bag_attributes:
        raise InputFormatError(f"bag '{bag}': {option('bag_attributes')} has no sidecar for "
                               f"'{bag_name(bag)}' (it has: "
                               f"{', '.join(map(str, bag_attributes)) or 'none'}). Add "
                               "one under the bag's name")
    return bag_attributes[bag_name(bag)]


def demonstrations_from_bags(
    paths: str | os.PathLike | Sequence[str | os.PathLike],
    layout: BagLayout | None = None,
    *,
    schema: Mapping[str, str],
    attributes: Sidecars | None = None,
    bag_attributes: Mapping[str, Sidecars] | None = None,
    **fields: Any,
) -> DemonstrationSet:
    """Demonstrations from bags: one demonstration per bag, sorted by file name.

    ``paths`` is a folder of bags (``.bag``, ``.mcap``, ``.db3`` files and ROS 2 bag
    directories), one bag, or a list of bags. Each demonstration is named after its bag
    (file or directory name without suffix). ``schema`` declares every attribute
    (name -> ``"discrete"`` or ``"continuous"``). The sidecar is ``attributes`` (one for every
    bag), or ``bag_attributes`` (bag name -> that bag's sidecar). Every bag is read with
    ``layout`` as by :func:`demonstration_from_bag` (its ``base_frame`` is also the
    document's ``frame``); its fields may instead be given as keywords. The document is
    validated with :func:`kfsem_csp.demonstrations_from_dict`.
    """
    from .inputs import demonstrations_from_dict

    document = demonstrations_document_from_bags(paths, layout, schema=schema,
                                                 attributes=attributes,
                                                 bag_attributes=bag_attributes, **fields)
    source = printable_path(paths) if isinstance(paths, (str, os.PathLike)) else \
        ", ".join(printable_path(p) for p in paths)
    return demonstrations_from_dict(document, source=source)


# ------------------------------------------------------------------------- scenes


def scene_document_from_bag(path: str | os.PathLike, layout: BagLayout | None = None, *,
                            time: float | None = None, attributes: Sidecars,
                            **fields: Any) -> dict[str, Any]:
    """The ``kfsem.scene/1`` document of :func:`scene_from_bag`, not yet validated."""
    source = printable_path(path)
    sidecar = read_sidecar(attributes, f"bag '{source}'")
    layout = layout_of(layout, fields, _SCENE_FIELDS)
    frames = object_frames_to_read(source, sidecar, layout)
    rec = recording(path, layout, sidecar, frames, _scene_topics(layout),
                    f"{option('object_frames')} (or read poses from {option('object_topic')})",
                    "scene")
    when = _scene_time(rec, time, source)
    return {"format": "kfsem.scene/1", "frame": layout.base_frame,
            "stamp": ros_stamp(when),
            "objects": object_poses(rec, when)}


def _scene_topics(layout: BagLayout) -> Wanted:
    if layout.object_topic is not None:
        return {layout.object_topic: ((POSE_ARRAY,), True, option("object_topic"))}
    return {TF: ((TF_TYPE,), False, option("object_frames")),
            TF_STATIC: ((TF_TYPE,), False, option("object_frames"))}


def _scene_time(rec: Recording, time: float | None, source: str) -> int:
    """The instant ``time`` seconds after the first instant at which every object is known
    (None: the last such instant)."""
    if not any(rec.bag.messages.values()):
        raise rec.bag.fail("has no object poses", "Record the objects' transforms or poses",
                           topic=rec.layout.object_topic or TF)
    every = [when for messages in rec.bag.messages.values() for when, _ in messages]
    (first, _), (last, _) = known_span(rec, [(min(every), "the messages read")], rec.frames,
                                       "the objects")
    if time is None:
        return last
    if isinstance(time, bool) or not isinstance(time, (int, float)) or not math.isfinite(time):
        raise InputFormatError(f"bag '{source}': {option('time')} is {time!r}. Give seconds "
                               "after the first instant at which every object is known")
    when = first + round(time * 1e9)
    if not first <= when <= last:
        raise rec.bag.fail(f"{option('time')} {time:g} s is outside the scene's times, 0 to "
                           f"{(last - first) / 1e9:.3f} s (counted from the first instant at "
                           f"which every object is known, {rec.bag.at(first)})",
                           "Give a time in that range")
    return when


def scene_from_bag(path: str | os.PathLike, layout: BagLayout | None = None, *,
                   time: float | None = None, attributes: Sidecars,
                   **fields: Any) -> Scene:
    """The scene at one instant of a bag, validated with :func:`kfsem_csp.scene_from_dict`.

    ``time`` is in seconds after the scene's first instant: the first at which every object
    the bag holds is known (its ``/tf`` transforms' first stamps, or the first message of
    ``object_topic``); the default is the last such instant, and a time outside them is
    refused with the range that is valid. The objects are read as ``layout`` says (only its
    ``base_frame``, ``object_frames``, ``object_topic``, ``clock``, ``tf_max_gap`` and
    ``strict``; these may instead be given as keywords) and the sidecar is as for
    :func:`demonstration_from_bag`.
    """
    from .inputs import scene_from_dict

    document = scene_document_from_bag(path, layout, time=time, attributes=attributes,
                                       **fields)
    return scene_from_dict(document, source=printable_path(path))
