"""Writing a solution's targets: a new ROS 2 bag, or the same messages as JSON-ready dicts."""

from __future__ import annotations

import os
from typing import Any

from ..errors import KfsemError
from ..results import Solution
from .bag_reading import POSE_ARRAY, POSE_STAMPED, STRING, pose_dict, rosbags_package
from .outputs import new_folder_atomically

__all__ = ["write_targets_bag", "ros_messages", "TARGETS_TOPIC", "TARGET_TOPIC",
           "GRIPPER_COMMAND_TOPIC"]

#: Topics of the bag :func:`write_targets_bag` writes.
TARGETS_TOPIC = "/kfsem/targets"
TARGET_TOPIC = "/kfsem/target"
GRIPPER_COMMAND_TOPIC = "/kfsem/gripper"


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
        return pose_dict((target.position, target.orientation))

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
    _check_writing(path, frame, start_time_ns, step_ns)
    rosbags = rosbags_package()
    store = rosbags.typesys.get_typestore(rosbags.typesys.Stores.ROS2_HUMBLE)
    with new_folder_atomically(path) as out, rosbags.rosbag2.Writer(
            out, version=9, storage_plugin=rosbags.rosbag2.StoragePlugin.MCAP) as writer:
        _write_targets(writer, store, targets, frame, start_time_ns, step_ns)


def _check_writing(path: Any, frame: Any, start_time_ns: int, step_ns: int) -> None:
    if not isinstance(frame, str) or not frame:
        raise KfsemError("frame must be a non-empty string: the frame of the targets")
    if start_time_ns < 0 or step_ns <= 0:
        raise KfsemError("start_time_ns must be >= 0 and step_ns > 0")
    if not isinstance(path, (str, os.PathLike)):
        raise KfsemError(f"expected a bag path, got {type(path).__name__}")


def _write_targets(writer: Any, store: Any, targets: tuple[Any, ...], frame: str,
                   start_time_ns: int, step_ns: int) -> None:
    """The PoseArray of every target, then each target's PoseStamped and gripper command."""
    types = store.types
    array = writer.add_connection(TARGETS_TOPIC, POSE_ARRAY, typestore=store)
    single = writer.add_connection(TARGET_TOPIC, POSE_STAMPED, typestore=store)
    gripper = writer.add_connection(GRIPPER_COMMAND_TOPIC, STRING, typestore=store)
    message = types[POSE_ARRAY](header=_header(types, start_time_ns, frame),
                                poses=[_pose(types, t) for t in targets])
    writer.write(array, start_time_ns, store.serialize_cdr(message, POSE_ARRAY))
    for k, target in enumerate(targets):
        when = start_time_ns + k * step_ns
        stamped = types[POSE_STAMPED](header=_header(types, when, frame),
                                      pose=_pose(types, target))
        writer.write(single, when, store.serialize_cdr(stamped, POSE_STAMPED))
        command = types[STRING](data=_command(target.gripper))
        writer.write(gripper, when, store.serialize_cdr(command, STRING))


def _header(types: Any, ns: int, frame: str) -> Any:
    time = types["builtin_interfaces/msg/Time"](**_stamp(ns))
    return types["std_msgs/msg/Header"](stamp=time, frame_id=frame)


def _pose(types: Any, target: Any) -> Any:
    x, y, z = target.position
    qx, qy, qz, qw = target.orientation
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=x, y=y, z=z),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
