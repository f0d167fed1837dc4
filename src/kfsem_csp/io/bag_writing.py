"""Writing a solution's targets: a new ROS 2 bag, or the same messages as JSON-ready dicts.

Every target (and, when asked, its approach pose) is a ``geometry_msgs/PoseStamped`` whose
``header.frame_id`` is the base frame, and a ``/tf_static`` frame ``kfsem/<group>``
(``kfsem/<group>_approach``) whose parent is the base frame, so that the targets overlay on
recorded data in RViz and Foxglove. The gripper state is ``open`` or ``closed``, the words of
the input and solution files. The tool frame, the robot frame that must reach each pose, is
named on its own topic.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from ..errors import KfsemError
from ..results import Approach, Solution, Target, pose_dict
from .bag_layout import option
from .bag_reading import POSE_ARRAY, POSE_STAMPED, STRING, TF_STATIC, TF_TYPE, rosbags_package
from .outputs import new_folder_atomically

__all__ = ["write_targets_bag", "ros_messages", "target_frame_id", "TARGETS_TOPIC",
           "TARGET_TOPIC", "APPROACH_TOPIC", "GRIPPER_COMMAND_TOPIC", "TOOL_FRAME_TOPIC"]

#: Topics of the bag :func:`write_targets_bag` writes (and ``/tf_static``).
TARGETS_TOPIC = "/kfsem/targets"
TARGET_TOPIC = "/kfsem/target"
APPROACH_TOPIC = "/kfsem/approach"
GRIPPER_COMMAND_TOPIC = "/kfsem/gripper"
TOOL_FRAME_TOPIC = "/kfsem/tool_frame"
#: The last second a ROS 2 ``builtin_interfaces/Time`` holds (its ``sec`` is an int32).
_LAST_SECOND = 2**31 - 1
_SECOND = 1_000_000_000


def ros_stamp(ns: int) -> dict[str, int]:
    """Nanoseconds as a ROS ``builtin_interfaces/Time``'s fields (the target bag, the ROS
    layout and a scene file's ``stamp``)."""
    return {"sec": ns // _SECOND, "nanosec": ns % _SECOND}


def target_frame_id(target: Target, approach: bool = False) -> str:
    """The ``/tf`` frame of a target, ``kfsem/c2``, or of its approach, ``kfsem/c2_approach``."""
    return f"kfsem/{target.group}" + ("_approach" if approach else "")


class _Plan:
    """What is written, once: the targets, their stamps and approaches, checked."""

    def __init__(self, solution: Solution, start_time_ns: int, step_ns: int,
                 approach: float | None, approach_axis: str) -> None:
        if not isinstance(solution, Solution):
            raise KfsemError(f"expected a Solution, got {type(solution).__name__}. Pass what "
                             "kfsem_csp.solve returned")
        if not solution.feasible or not solution.targets:
            raise KfsemError(f"the solution is {solution.status.value} and has no targets; "
                             "nothing to write. Solve a scene that has a grouping first")
        for name, value, low in (("start_time_ns", start_time_ns, 0), ("step_ns", step_ns, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise KfsemError(f"{name} is {value!r}; give a whole number of nanoseconds "
                                 f">= {low}")
        self.targets = solution.targets
        self.stamps = [start_time_ns + k * step_ns for k in range(len(self.targets))]
        if self.stamps[-1] // _SECOND > _LAST_SECOND:
            raise KfsemError(f"the targets' stamps would run past {_LAST_SECOND} s "
                             "(2038-01-19 03:14:07 UTC), the last second a ROS 2 time holds; "
                             f"give an earlier {option('start_time_ns')}")
        self.approaches: list[Approach] | None = None if approach is None else [
            t.approach(approach, approach_axis) for t in self.targets]
        self.start = start_time_ns
        self.frame, self.tool_frame = self.targets[0].frame, self.targets[0].tool_frame

    def approach(self, k: int) -> Approach:
        """The approach pose of target ``k`` (asked for)."""
        assert self.approaches is not None
        return self.approaches[k]

    def frames(self) -> list[tuple[str, Target | Approach]]:
        """The ``/tf_static`` frames: (child frame, pose) of every target, then its approach."""
        frames: list[tuple[str, Target | Approach]] = []
        for k, target in enumerate(self.targets):
            frames.append((target_frame_id(target), target))
            if self.approaches is not None:
                frames.append((target_frame_id(target, approach=True), self.approach(k)))
        return frames


def ros_messages(solution: Solution, *, start_time_ns: int, step_ns: int = _SECOND,
                 approach: float | None = None, approach_axis: str = "-z") -> dict[str, Any]:
    """The content of :func:`write_targets_bag`'s bag as JSON-ready dicts (ROS field layout).

    ``{"frame_id": BASE, "tool_frame": TOOL | None, "pose_array": {"header": ..., "poses":
    [...]}, "targets": [{"header": ..., "pose": ..., "gripper": "open" | "closed", "group":
    ..., "child_frame_id": "kfsem/c2"[, "approach": {"header": ..., "pose": ...,
    "child_frame_id": "kfsem/c2_approach"}]}, ...], "tf_static": {"transforms": [...]}}``:
    ``pose_array`` is the ``geometry_msgs/PoseArray`` of every target, each target a
    ``geometry_msgs/PoseStamped`` (``header`` and ``pose``) with the gripper state there
    (``std_msgs/String``), its group and its ``/tf_static`` frame; ``tf_static`` is the
    ``tf2_msgs/TFMessage``. Arguments as for :func:`write_targets_bag`.
    """
    plan = _Plan(solution, start_time_ns, step_ns, approach, approach_axis)

    def header(ns: int) -> dict[str, Any]:
        return {"stamp": ros_stamp(ns), "frame_id": plan.frame}

    def pose(p: Target | Approach) -> dict[str, dict[str, float]]:
        return pose_dict(p.position, p.orientation)

    targets = []
    for k, (target, when) in enumerate(zip(plan.targets, plan.stamps)):
        entry = {"header": header(when), "pose": pose(target), "gripper": target.gripper,
                 "group": target.group, "child_frame_id": target_frame_id(target)}
        if plan.approaches is not None:
            entry["approach"] = {"header": header(when), "pose": pose(plan.approach(k)),
                                 "child_frame_id": target_frame_id(target, approach=True)}
        targets.append(entry)
    transforms = [{"header": header(plan.start), "child_frame_id": child,
                   "transform": {"translation": dict(zip("xyz", p.position)),
                                 "rotation": dict(zip("xyzw", p.orientation))}}
                  for child, p in plan.frames()]
    return {"frame_id": plan.frame, "tool_frame": plan.tool_frame,
            "pose_array": {"header": header(plan.start),
                           "poses": [pose(t) for t in plan.targets]},
            "targets": targets, "tf_static": {"transforms": transforms}}


def write_targets_bag(solution: Solution, path: str | os.PathLike, *, start_time_ns: int,
                      step_ns: int = _SECOND, approach: float | None = None,
                      approach_axis: str = "-z") -> None:
    """Write a solution's targets into a new ROS 2 bag (MCAP storage) at ``path``.

    Topics: ``/kfsem/targets`` (``geometry_msgs/msg/PoseArray``, one message with every
    target, at ``start_time_ns``), ``/kfsem/target`` (``geometry_msgs/msg/PoseStamped``, one
    per target, ``step_ns`` apart from ``start_time_ns``), ``/kfsem/gripper``
    (``std_msgs/msg/String``, the state the gripper must be in at the target, ``"open"`` or
    ``"closed"``, at the same stamps), ``/tf_static`` (``tf2_msgs/msg/TFMessage``, one message
    at ``start_time_ns``: every target as the frame ``kfsem/<group>``) and, when the
    demonstrations named it, ``/kfsem/tool_frame`` (``std_msgs/msg/String``, once: the frame
    that must reach each pose). With ``approach`` (metres), also ``/kfsem/approach``
    (``geometry_msgs/msg/PoseStamped``, each target's :meth:`~kfsem_csp.results.Target.approach`
    along ``approach_axis`` of the tool, at its target's stamp) and the frames
    ``kfsem/<group>_approach``. Every pose is in the base frame (the model's ``frame``),
    every header's ``frame_id``.

    ``start_time_ns`` is ROS time in nanoseconds (e.g. a scene's ``stamp_ns``); it has no
    default, so that a bag never starts in 1970 unasked. An existing ``path`` is refused,
    never overwritten. The bag is built in a temporary folder beside ``path`` and renamed
    into place when complete (:func:`~.outputs.new_folder_atomically`).

    Raises
    ------
    KfsemError
        When the solution has no targets, a time or the approach is out of range, ``path``
        exists already or cannot be written.
    """
    plan = _Plan(solution, start_time_ns, step_ns, approach, approach_axis)
    if not isinstance(path, (str, os.PathLike)):
        raise KfsemError(f"expected a bag path, got {type(path).__name__}")
    rosbags = rosbags_package()
    store = rosbags.typesys.get_typestore(rosbags.typesys.Stores.ROS2_HUMBLE)
    with new_folder_atomically(path) as out, rosbags.rosbag2.Writer(
            out, version=9, storage_plugin=rosbags.rosbag2.StoragePlugin.MCAP) as writer:
        _write_targets(writer, store, plan, _latched())


def _latched() -> Any:
    """The QoS tf2's static broadcaster offers: the last message kept for late subscribers
    (``ros2 bag play`` offers it again, so a viewer that joins later still gets the frames)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               never, never, QosLiveliness.AUTOMATIC, never, False)


def _write_targets(writer: Any, store: Any, plan: _Plan, latched: Any) -> None:
    """The PoseArray of every target, the tool frame, the /tf_static frames, then each
    target's PoseStamped, approach and gripper state."""
    types = store.types

    def topic(name: str, msgtype: str, **qos: Any) -> Callable[[int, Any], None]:
        connection = writer.add_connection(name, msgtype, typestore=store, **qos)
        return lambda ns, message: writer.write(connection, ns,
                                                store.serialize_cdr(message, msgtype))

    array, single = topic(TARGETS_TOPIC, POSE_ARRAY), topic(TARGET_TOPIC, POSE_STAMPED)
    gripper = topic(GRIPPER_COMMAND_TOPIC, STRING)
    frames = topic(TF_STATIC, TF_TYPE, offered_qos_profiles=[latched])
    header = ros_header(types, plan.start, plan.frame)
    array(plan.start, types[POSE_ARRAY](header=header, poses=[_pose(types, t)
                                                              for t in plan.targets]))
    if plan.tool_frame is not None:
        topic(TOOL_FRAME_TOPIC, STRING)(plan.start, types[STRING](data=plan.tool_frame))
    frames(plan.start, types[TF_TYPE](transforms=[
        types["geometry_msgs/msg/TransformStamped"](
            header=header, child_frame_id=child, transform=_transform(types, p))
        for child, p in plan.frames()]))
    near = None if plan.approaches is None else topic(APPROACH_TOPIC, POSE_STAMPED)
    for k, (target, when) in enumerate(zip(plan.targets, plan.stamps)):  # in time order
        stamped = ros_header(types, when, plan.frame)
        single(when, types[POSE_STAMPED](header=stamped, pose=_pose(types, target)))
        if near is not None:
            near(when, types[POSE_STAMPED](header=stamped, pose=_pose(types, plan.approach(k))))
        gripper(when, types[STRING](data=target.gripper))


def ros_header(types: Any, ns: int, frame: str) -> Any:
    """A ``std_msgs/msg/Header`` of rosbags' ``types`` at ``ns`` in ``frame`` (the target bag
    and the recording)."""
    time = types["builtin_interfaces/msg/Time"](**ros_stamp(ns))
    return types["std_msgs/msg/Header"](stamp=time, frame_id=frame)


def _pose(types: Any, p: Target | Approach) -> Any:
    point, rotation = _vector_and_rotation(types, p, "geometry_msgs/msg/Point")
    return types["geometry_msgs/msg/Pose"](position=point, orientation=rotation)


def _transform(types: Any, p: Target | Approach) -> Any:
    vector, rotation = _vector_and_rotation(types, p, "geometry_msgs/msg/Vector3")
    return types["geometry_msgs/msg/Transform"](translation=vector, rotation=rotation)


def _vector_and_rotation(types: Any, p: Target | Approach, vector: str) -> tuple[Any, Any]:
    """A pose's position as a ``vector`` message and its orientation as a Quaternion."""
    x, y, z = p.position
    qx, qy, qz, qw = p.orientation
    return (types[vector](x=x, y=y, z=z),
            types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
