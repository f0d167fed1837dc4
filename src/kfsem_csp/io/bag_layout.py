"""Where a robot's recording keeps what a demonstration needs: the bag layout record.

One :class:`BagLayout` describes a recording setup (its frames, topics, how the gripper and the
keyframes are read) and serves every bag recorded with it, for demonstrations and scenes
alike. It checks itself on construction; what only a demonstration needs (an end effector and
a gripper topic) is checked when one is read (:meth:`BagLayout.check_demonstration`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, fields
from typing import Any

from ..errors import InputFormatError
from .document_checks import is_number

__all__ = ["BagLayout", "KEYFRAME_MODES", "CLOCKS", "GRIPPER_MIN_DURATION", "TF_MAX_GAP",
           "option", "command_line_names"]

KEYFRAME_MODES = ("gripper", "topic", "rest")
GRIPPER_MIN_DURATION = 0.2  # seconds; a real grasp or release lasts longer, noise less
CLOCKS = ("header", "bag")
TF_MAX_GAP = 0.5  # seconds: the default of BagLayout.tf_max_gap

#: The ``kfsem import-bag`` option of each field or parameter that has one.
_CLI_OPTIONS = {
    "base_frame": "--base-frame", "tool_frame": "--tool-frame", "ee_topic": "--ee-topic",
    "gripper_topic": "--gripper-topic", "gripper_threshold": "--gripper-threshold",
    "gripper_closed_below": "--gripper-closed-above", "gripper_joints": "--gripper-joint",
    "gripper_min_duration": "--gripper-min-duration", "keyframes": "--keyframes",
    "keyframe_topic": "--keyframe-topic", "rest_seconds": "--rest-seconds",
    "object_frames": "--object-frame", "object_topic": "--object-topic", "clock": "--clock",
    "attributes": "--attributes", "bag_attributes": "--bag-attributes", "schema": "--schema",
    "time": "--time", "tf_max_gap": "--tf-max-gap", "strict": "--strict",
    "start_time_ns": "--start-time",  # kfsem solve's, for the target bag
}
_NAMES = ("base_frame", "tool_frame", "ee_topic", "gripper_topic", "keyframe_topic",
          "object_topic")

# Set while ``kfsem import-bag`` runs: its user wrote flags, not Python parameters.
_ON_THE_COMMAND_LINE: ContextVar[bool] = ContextVar("kfsem_bag_options", default=False)


def option(name: str) -> str:
    """A field or parameter as its user wrote it: ``--tool-frame`` from ``kfsem import-bag``,
    ``tool_frame`` from Python. A field without a flag keeps its Python name."""
    if _ON_THE_COMMAND_LINE.get():
        return _CLI_OPTIONS.get(name, name)
    return name


@contextmanager
def command_line_names() -> Iterator[None]:
    """Within it, :func:`option` names the flags of ``kfsem import-bag``."""
    token = _ON_THE_COMMAND_LINE.set(True)
    try:
        yield
    finally:
        _ON_THE_COMMAND_LINE.reset(token)



@dataclass(frozen=True)
class BagLayout:
    """The frames, topics and reading options of the bags of one recording setup.

    Parameters
    ----------
    base_frame
        The fixed frame of every pose (the demonstrations or scene file's ``frame``).
    tool_frame, ee_topic
        The end effector: the ``/tf`` frame ``tool_frame``, or a ``geometry_msgs/PoseStamped``
        topic in ``base_frame``. A demonstration needs exactly one; a scene neither.
    gripper_topic
        A ``sensor_msgs/JointState`` or ``std_msgs/Bool`` (``True`` = closed) topic. A
        demonstration needs it; a scene does not read it. Decoded by :mod:`.gripper`.
    gripper_joints
        The JointState's finger joints, by name; their positions are summed (two prismatic
        fingers give the opening width). Default: the JointState's only joint.
    gripper_threshold
        ``(close_at, open_at)``: the gripper closes below ``close_at`` and opens above
        ``open_at`` (``close_at <= open_at``; with ``gripper_closed_below=False`` it closes
        above and opens below, ``close_at >= open_at``). One number is both. Default None:
        inferred from the signal's plateaus (see :mod:`.gripper`).
    gripper_closed_below
        Whether a smaller JointState position is more closed (default True).
    gripper_min_duration
        Seconds a new gripper state must last to count (default 0.2); a state that counts
        starts at its first message.
    keyframes
        ``"gripper"``: at the start (the first instant at which everything is known), at every
        change of the gripper and at the end (the last such instant); ``"topic"``: at every
        message of ``keyframe_topic`` (any type); ``"rest"``: every time the end effector has
        stayed within ``rest_tolerance`` metres and ``rest_angle`` radians for
        ``rest_seconds``.
    object_frames, object_topic
        The objects: ``/tf`` frames (default: every object of the sidecar that the bag holds,
        by its id; a frame named here must be in the bag), or a ``geometry_msgs/PoseArray``
        topic in ``base_frame`` whose i-th pose is the i-th object of the sidecar (in the
        sidecar's order). At most one of them.
    clock
        ``"header"`` or ``"bag"`` (see :mod:`kfsem_csp.io.bags`).
    tf_max_gap
        Seconds: a ``/tf`` transform is not interpolated between two of its stamps further
        apart than this (default 0.5); the lookup is refused.
    strict
        Every sidecar object must be in every bag (default False: a sidecar may describe a
        whole set-up, and the objects a bag lacks are left out with a note).

    Raises
    ------
    InputFormatError
        On construction, for a field of the wrong type or value, or fields that do not go
        together; the message names the field and its ``kfsem import-bag`` option.
    """

    base_frame: str
    tool_frame: str | None = None
    ee_topic: str | None = None
    gripper_topic: str | None = None
    gripper_joints: tuple[str, ...] = ()
    gripper_threshold: float | tuple[float, ...] | None = None
    gripper_closed_below: bool = True
    gripper_min_duration: float = GRIPPER_MIN_DURATION
    keyframes: str = "gripper"
    keyframe_topic: str | None = None
    rest_seconds: float = 1.0
    rest_tolerance: float = 0.002
    rest_angle: float = 0.01
    object_frames: tuple[str, ...] = ()
    object_topic: str | None = None
    clock: str = "header"
    tf_max_gap: float = TF_MAX_GAP
    strict: bool = False

    def __post_init__(self) -> None:
        _check_names(self)
        _check_gripper(self)
        _check_keyframes(self)
        object.__setattr__(self, "object_frames",
                           _names(self.object_frames, "object_frames", "frame"))
        object.__setattr__(self, "gripper_joints",
                           _names(self.gripper_joints, "gripper_joints", "joint"))
        _check_together(self)
        if self.clock not in CLOCKS:
            raise InputFormatError(f"{option('clock')} is {self.clock!r}. Use "
                                   "\"header\" or \"bag\"")
        _check_reading(self)

    @property
    def gripper_band(self) -> tuple[float, float] | None:
        """``(close_at, open_at)`` of ``gripper_threshold``; None to infer them."""
        threshold = self.gripper_threshold
        if threshold is None:
            return None
        assert isinstance(threshold, tuple)  # made a pair on construction
        return threshold[0], threshold[1]

    def check_demonstration(self, source: str) -> None:
        """Refuse a layout that cannot give a demonstration of bag ``source``."""
        if self.tool_frame is None and self.ee_topic is None:
            raise InputFormatError(f"bag '{source}': {_one_end_effector()}")
        if self.gripper_topic is None:
            raise InputFormatError(f"bag '{source}': {option('gripper_topic')} is required "
                                   "for a demonstration: a sensor_msgs/JointState or "
                                   "std_msgs/Bool topic")


def _one_end_effector() -> str:
    return (f"give exactly one of {option('tool_frame')}, the end effector's /tf frame, and "
            f"{option('ee_topic')}, a PoseStamped topic")



_FIELDS = frozenset(f.name for f in fields(BagLayout))


def _check_names(layout: BagLayout) -> None:
    for name in _NAMES:
        value = getattr(layout, name)
        if (value is not None or name == "base_frame") and (not isinstance(value, str)
                                                            or not value):
            raise InputFormatError(f"{option(name)} is {value!r}. Give a non-empty frame or "
                                   "topic name")


def _check_gripper(layout: BagLayout) -> None:
    threshold = layout.gripper_threshold
    if not isinstance(layout.gripper_closed_below, bool):
        raise InputFormatError(f"{option('gripper_closed_below')} is "
                               f"{layout.gripper_closed_below!r}. Give True or False")
    _check_min_duration(layout)
    if threshold is None:
        return
    pair: tuple[Any, ...] = tuple(threshold) if isinstance(threshold, (tuple, list)) \
        else (threshold,)
    if len(pair) not in (1, 2) or not all(is_number(v) and math.isfinite(v) for v in pair):
        raise InputFormatError(f"{option('gripper_threshold')} is {threshold!r}. Give a "
                               "finite number, or two (close_at, open_at): the JointState "
                               "positions at which the gripper closes and opens")
    close_at, open_at = float(pair[0]), float(pair[-1])
    if (close_at > open_at) if layout.gripper_closed_below else (close_at < open_at):
        order = "<=" if layout.gripper_closed_below else ">="
        raise InputFormatError(f"{option('gripper_threshold')} is {threshold!r}: it closes "
                               f"at {close_at:g} and opens at {open_at:g}, so close_at "
                               f"{order} open_at is needed. Swap them (or "
                               f"{option('gripper_closed_below')})")
    object.__setattr__(layout, "gripper_threshold", (close_at, open_at))


def _check_min_duration(layout: BagLayout) -> None:
    duration = layout.gripper_min_duration
    if not is_number(duration) or not 0 <= duration < math.inf:
        raise InputFormatError(f"{option('gripper_min_duration')} is {duration!r}. Give "
                               "seconds >= 0 that a new gripper state must last to count")


def _check_keyframes(layout: BagLayout) -> None:
    if layout.keyframes not in KEYFRAME_MODES:
        raise InputFormatError(f"{option('keyframes')} is {layout.keyframes!r}. Use one of "
                               f"{', '.join(KEYFRAME_MODES)}")
    if (layout.keyframes == "topic") != (layout.keyframe_topic is not None):
        raise InputFormatError(f"{option('keyframe_topic')} goes with {option('keyframes')} "
                               "topic, and only with it")
    rest = (layout.rest_seconds, layout.rest_tolerance, layout.rest_angle)
    if not all(is_number(value) for value in rest) or not (
            rest[0] > 0 and rest[1] >= 0 and rest[2] >= 0):
        raise InputFormatError(f"{option('rest_seconds')} must be > 0, "
                               f"{option('rest_tolerance')} and {option('rest_angle')} >= 0 "
                               f"(got {rest[0]!r}, {rest[1]!r}, {rest[2]!r})")


def _check_reading(layout: BagLayout) -> None:
    gap = layout.tf_max_gap
    if not is_number(gap) or not 0 < gap < math.inf:
        raise InputFormatError(f"{option('tf_max_gap')} is {gap!r}. Give a positive number "
                               "of seconds: the widest gap between two stamps of a /tf "
                               "transform that is interpolated")
    if not isinstance(layout.strict, bool):
        raise InputFormatError(f"{option('strict')} is {layout.strict!r}. Give True or False")


def _names(value: Any, name: str, what: str) -> tuple[str, ...]:
    """A list of non-empty names (frames or joints), each once, as field ``name`` holds."""
    if isinstance(value, str):
        raise InputFormatError(f"{option(name)} is the string {value!r}. Pass a list of "
                               f"{what} names")
    try:
        listed = tuple(value)
    except TypeError:
        raise InputFormatError(f"{option(name)} is {type(value).__name__}. Pass a list of "
                               f"{what} names") from None
    for item in listed:
        if not isinstance(item, str) or not item:
            raise InputFormatError(f"{option(name)} holds {item!r}. Give non-empty {what} "
                                   "names")
    if len(set(listed)) != len(listed):
        raise InputFormatError(f"{option(name)} names a {what} twice ({', '.join(listed)}). "
                               f"Name each {what} once")
    return listed


def _check_together(layout: BagLayout) -> None:
    if layout.tool_frame is not None and layout.ee_topic is not None:
        raise InputFormatError(_one_end_effector())
    if layout.object_frames and layout.object_topic is not None:
        raise InputFormatError(f"both {option('object_frames')} and {option('object_topic')} "
                               "are given. Read the objects from one of them")


def layout_of(layout: BagLayout | None, keywords: dict[str, Any],
              allowed: frozenset[str] = _FIELDS) -> BagLayout:
    """``layout``, or the one its fields given as keywords make (the older call form)."""
    if layout is None:
        unknown = sorted(set(keywords) - allowed)
        if unknown:
            raise TypeError(f"unexpected keyword argument(s) {', '.join(unknown)}")
        return BagLayout(**keywords)
    if not isinstance(layout, BagLayout):
        raise InputFormatError(f"the layout is {type(layout).__name__}, not a BagLayout. Pass "
                               "kfsem_csp.io.bags.BagLayout(base_frame=..., ...)")
    if keywords:
        raise InputFormatError(f"both a BagLayout and its field(s) {', '.join(sorted(keywords))}"
                               " are given. Put them in the layout")
    return layout
