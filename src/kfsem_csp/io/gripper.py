"""The gripper of a demonstration bag: its signal decoded into open and closed, or refused.

A ``sensor_msgs/JointState`` is read by joint name (the layout's ``gripper_joints``, summed:
two prismatic fingers give the opening width); a ``std_msgs/Bool`` is ``True`` = closed.
A JointState is decoded with two thresholds (hysteresis): given as ``gripper_threshold``, or
inferred from the signal's plateaus (:func:`signal_levels`). A state shorter than
``gripper_min_duration`` does not count (the state before it goes on); a state that does
count starts at the first message of its crossing, so keyframes stay at the real event.

A JointState's positions are first replaced by their running median over the minimum
duration (:func:`running_median`): single noisy samples are no part of a state that must hold
that long, and a centred median keeps a step where it is.

Refused, naming the bag, topic and what was seen: a JointState without the named joints, a
NaN or infinite position, a signal without two clear levels, a gripper that spends more than
:data:`UNSETTLED_SHARE` of its recording in ignored short states (noise, not events, crosses
the thresholds) and, with ``keyframes="gripper"``, a gripper that never changes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import median_filter

from ..errors import InputFormatError
from .bag_layout import BagLayout, option
from .bag_notes import note
from .bag_reading import BOOL, Bag, Recording

__all__ = ["GripperStates", "Signal", "Plateau", "Levels", "Band", "Decoded",
           "GripperReading", "gripper_signal", "signal_levels", "inferred_band", "min_samples",
           "closed_states", "decode", "read_gripper", "gripper_states", "check_changes", "state_at",
           "SEPARATION", "LEAST_GAP", "UNSETTLED_SHARE", "running_median"]

GripperStates = list[tuple[int, bool]]  # (time, closed), in time order

#: Two plateaus are two levels when their medians are apart by at least this many times the
#: sum of their noise (each plateau's robust standard deviation) and by at least the
#: fraction :data:`LEAST_GAP` of the signal's range (so quantisation steps are no levels).
SEPARATION = 2.5
LEAST_GAP = 0.1
#: A gripper is refused as changing implausibly often when it spends more than this share of
#: its recording in states shorter than the minimum duration: a few blips of noise are
#: ignored, a threshold inside a plateau's noise is not a gripper event.
UNSETTLED_SHARE = 0.05


@dataclass(frozen=True)
class Signal:
    """A gripper topic's messages as numbers: times (ns) and positions (Bool: 1.0 = closed)."""

    topic: str
    times: tuple[int, ...]
    values: np.ndarray
    joints: tuple[str, ...]  # the JointState joints summed; () for a Bool or an unnamed joint
    boolean: bool

    @property
    def what(self) -> str:
        return " + ".join(self.joints) if self.joints else "its one position"


@dataclass(frozen=True)
class Plateau:
    """Samples around one level: its median, noise (robust standard deviation) and count."""

    level: float
    noise: float
    count: int


@dataclass(frozen=True)
class Levels:
    """The plateaus of a JointState signal, from the most open to the most closed."""

    plateaus: tuple[Plateau, ...]

    @property
    def clear(self) -> bool:
        return len(self.plateaus) >= 2

    def describe(self) -> str:
        if not self.plateaus:
            return "no samples"
        shown = [f"{p.level:.6g} (noise {p.noise:.2g}, {p.count} samples)" for p in self.plateaus]
        if not self.clear:
            return f"one level only, {shown[0]}"
        return f"open {shown[0]}, closed {', '.join(shown[1:])}"


@dataclass(frozen=True)
class Band:
    """Closes beyond ``close_at``, opens beyond ``open_at``, keeps its state between them."""

    close_at: float
    open_at: float
    closed_below: bool

    def describe(self) -> str:
        below, above = ("below", "above") if self.closed_below else ("above", "below")
        return f"closes {below} {self.close_at:.6g}, opens {above} {self.open_at:.6g}"


@dataclass(frozen=True)
class Decoded:
    """The state at every message, with what decoding it dropped."""

    states: GripperStates
    changes: int  # changes kept
    short: int  # states shorter than the minimum duration, not counted
    shortest_ns: int | None  # the shortest state kept between two changes
    unsettled_ns: int = 0  # how long the short states ignored last together

    def describe(self) -> str:
        shortest = "" if self.shortest_ns is None else \
            f", the shortest state kept lasts {self.shortest_ns / 1e9:.3f} s"
        return (f"{self.changes} change(s) kept, {self.short} shorter state(s) ignored "
                f"lasting {self.unsettled_ns / 1e9:.3f} s together{shortest}")

    def unsettled_share(self) -> float:
        """The share of the recording spent in short states ignored."""
        span = self.states[-1][0] - self.states[0][0] if self.states else 0
        return self.unsettled_ns / span if span > 0 else 0.0


# ------------------------------------------------------------------------- reading


def gripper_signal(bag: Bag, topic: str, joints: Sequence[str]) -> Signal:
    """The messages of gripper topic ``topic`` as a signal (a JointState read by ``joints``)."""
    messages = bag.messages[topic]
    if not messages:
        raise bag.fail("has no gripper messages", "Record the gripper state, or name its "
                       f"topic with {option('gripper_topic')}", topic=topic)
    times = tuple(when for when, _ in messages)
    if bag.topics[topic] == BOOL:
        return Signal(topic, times, np.array([1.0 if m.data else 0.0 for _, m in messages]),
                      (), True)
    values = np.array([_joint_position(bag, topic, m, when, joints) for when, m in messages])
    return Signal(topic, times, values, tuple(joints), False)


def _joint_position(bag: Bag, topic: str, message: Any, when: int,
                    joints: Sequence[str]) -> float:
    """The sum of the named joints' positions (or the one joint's, when none is named)."""
    names = list(message.name)

    def refused(problem: str, fix: str) -> InputFormatError:  # the time only when said
        return bag.fail(f"the JointState at {bag.at(when)} {problem}", fix, topic=topic)

    if not joints:
        if len(message.position) > 1 or len(names) > 1:
            listed = ", ".join(names) if names else f"{len(message.position)} unnamed"
            raise refused(f"has several joints ({listed}), so which is the gripper is not "
                          "known", f"Name the finger joint(s) with {option('gripper_joints')} "
                          "(several are summed)")
        read = [(0, f"'{names[0]}'" if names else "(unnamed)")]
    else:
        missing = [j for j in joints if j not in names]
        if missing:
            raise refused(f"has no joint {', '.join(map(repr, missing))} (its joints: "
                          f"{', '.join(names) or 'none'})", "Name the finger joint(s) it has "
                          f"with {option('gripper_joints')}")
        read = [(names.index(j), f"'{j}'") for j in joints]
    total = 0.0
    for index, joint in read:
        if index >= len(message.position):
            raise refused(f"has no position for joint {joint}", "Record the gripper joints' "
                          "positions")
        value = float(message.position[index])
        if not math.isfinite(value):  # NaN compares false: it would read as a state
            raise refused(f"has the position {value!r} for joint {joint}", "Record a finite "
                          "gripper position, or drop that message")
        total += value
    return total


# ------------------------------------------------------------------------ levels


def signal_levels(values: np.ndarray, closed_below: bool, min_count: int) -> Levels:
    """The signal's plateaus: samples split in two (Otsu) again and again while the two
    halves are each at least ``min_count`` samples and :data:`SEPARATION` apart."""
    opening = np.sort(values if closed_below else -values)  # larger = more open
    least = LEAST_GAP * float(opening[-1] - opening[0]) if len(opening) else 0.0
    found: list[np.ndarray] = []
    pending = [opening] if len(opening) else []
    while pending:
        part = pending.pop()
        cut = _otsu(part)
        if cut is not None and min(cut, len(part) - cut) >= min_count and \
                _separated(part[:cut], part[cut:], least):
            pending += [part[:cut], part[cut:]]
        else:
            found.append(part)
    sign = 1.0 if closed_below else -1.0
    plateaus = sorted((Plateau(sign * float(np.median(p)), _noise(p), len(p)) for p in found),
                      key=lambda p: -sign * p.level)
    return Levels(tuple(plateaus))


def _otsu(part: np.ndarray) -> int | None:
    """Where sorted ``part`` splits into two classes of the largest between-class variance."""
    n = len(part)
    if n < 2 or part[0] == part[-1]:
        return None
    sums = np.cumsum(part)
    k = np.arange(1, n)
    low = sums[:-1] / k
    high = (sums[-1] - sums[:-1]) / (n - k)
    score = k * (n - k) * (high - low) ** 2
    score[part[1:] == part[:-1]] = -1.0  # cut between distinct values only
    return int(np.argmax(score)) + 1


def _noise(part: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(part - np.median(part))))


def _separated(low: np.ndarray, high: np.ndarray, least: float) -> bool:
    gap = float(np.median(high) - np.median(low))
    return gap > 0 and gap >= least and gap >= SEPARATION * (_noise(low) + _noise(high))


def inferred_band(levels: Levels, closed_below: bool) -> Band:
    """The middle third between the open level and the nearest closed one: closing is seen a
    third of the way from that closed level, opening a third of the way from the open one."""
    open_level, nearest = levels.plateaus[0].level, levels.plateaus[1].level
    third = (open_level - nearest) / 3
    return Band(nearest + third, open_level - third, closed_below)


def running_median(values: np.ndarray, samples: int) -> np.ndarray:
    """Each position replaced by the median of the ``samples`` around it (an odd window; the
    ends repeat): a state must hold for the minimum duration, so the noise of single
    samples is no part of the signal, and a step stays where it is (a centred median keeps
    edges, unlike a mean)."""
    window = samples | 1
    if window <= 1 or len(values) < 2:
        return values
    return median_filter(values, size=window, mode="nearest")


def min_samples(times: Sequence[int], min_ns: int) -> int:
    """How many samples a plateau needs: those of the minimum duration (at least 1)."""
    if len(times) < 2:
        return 1
    period = float(np.median(np.diff(np.asarray(times, dtype=np.float64))))
    return max(1, round(min_ns / period)) if period > 0 else 1


# ---------------------------------------------------------------------- decoding


def closed_states(positions: Sequence[float], band: Band) -> list[bool]:
    """Whether the gripper is closed at each position, by the band's hysteresis; the first
    position, if inside the band, is taken for the side of the band's middle it is on."""
    states: list[bool] = []
    middle = (band.close_at + band.open_at) / 2
    sign = 1.0 if band.closed_below else -1.0
    for value in positions:
        if sign * value < sign * band.close_at:
            closed = True
        elif sign * value > sign * band.open_at:
            closed = False
        else:
            closed = states[-1] if states else sign * value < sign * middle
        states.append(closed)
    return states


def decode(times: Sequence[int], closed: Sequence[bool], min_ns: int) -> Decoded:
    """The states with every state shorter than ``min_ns`` (between two others) dropped: the
    state before it goes on. A kept state starts at its first message; the first and the last
    state are kept however short (the recording cut them)."""
    starts = [0] + [i for i in range(1, len(closed)) if closed[i] != closed[i - 1]]
    ends = [times[s] for s in starts[1:]] + [times[-1]]
    kept: list[int] = []  # start indices of kept runs
    short = unsettled = 0
    for n, (start, end) in enumerate(zip(starts, ends)):
        if 0 < n < len(starts) - 1 and end - times[start] < min_ns:
            short += 1
            unsettled += end - times[start]
            continue
        if not kept or closed[kept[-1]] != closed[start]:
            kept.append(start)
    values = [closed[kept[0]]] * len(closed)
    for k, start in enumerate(kept):
        stop = kept[k + 1] if k + 1 < len(kept) else len(closed)
        values[start:stop] = [closed[start]] * (stop - start)
    middle = [times[b] - times[a] for a, b in zip(kept[1:], kept[2:])]
    return Decoded(list(zip(times, values)), len(kept) - 1, short,
                   min(middle) if middle else None, unsettled)


# --------------------------------------------------------------------- the states


@dataclass(frozen=True)
class GripperReading:
    """A gripper topic decoded: the signal, its inferred levels (None: given thresholds or a
    Bool), its thresholds (None: a Bool) and its states."""

    signal: Signal
    levels: Levels | None
    band: Band | None
    decoded: Decoded

    def events(self) -> list[tuple[int, bool]]:
        """Every change kept: (time, closed after it)."""
        states = self.decoded.states
        return [(w, c) for (w, c), (_, before) in zip(states[1:], states) if c != before]

    def seen(self) -> str:
        band = self.band.describe() if self.band is not None else "a Bool"
        levels = "" if self.levels is None else f"levels inferred: {self.levels.describe()}; "
        return (f"{self.decoded.describe()}; {levels}{band}, positions from "
                f"{self.signal.values.min():.6g} to {self.signal.values.max():.6g}")


def read_gripper(bag: Bag, topic: str, layout: BagLayout) -> GripperReading:
    """Gripper topic ``topic`` decoded by the layout's gripper fields; refused when it has no
    two clear levels or changes implausibly often."""
    signal = gripper_signal(bag, topic, layout.gripper_joints)
    min_ns = round(layout.gripper_min_duration * 1e9)
    samples = min_samples(signal.times, min_ns)
    values = signal.values if signal.boolean else running_median(signal.values, samples)
    levels = None
    if signal.boolean:
        band = None
    elif layout.gripper_band is not None:
        band = Band(*layout.gripper_band, layout.gripper_closed_below)
    else:
        levels = signal_levels(values, layout.gripper_closed_below, samples)
        if not levels.clear:
            raise bag.fail(f"the gripper ({signal.what}) has no two clear levels: "
                           f"{levels.describe()}, from {signal.values.min():.6g} to "
                           f"{signal.values.max():.6g}", "Record the gripper opening and "
                           f"closing, or give the thresholds with {option('gripper_threshold')}",
                           topic=topic)
        band = inferred_band(levels, layout.gripper_closed_below)
    closed = [v > 0.5 for v in values] if band is None else \
        closed_states(values.tolist(), band)
    reading = GripperReading(signal, levels, band, decode(signal.times, closed, min_ns))
    if reading.decoded.unsettled_share() > UNSETTLED_SHARE:
        raise bag.fail(f"the gripper changes implausibly often: it spends "
                       f"{reading.decoded.unsettled_share():.0%} of the recording (more than "
                       f"{UNSETTLED_SHARE:.0%}) in states shorter than {_minimum(layout)} "
                       f"({reading.seen()})", "Give "
                       f"thresholds outside the signal's noise with "
                       f"{option('gripper_threshold')} (or leave it out to infer them), or "
                       f"raise {option('gripper_min_duration')}", topic=topic)
    return reading


def _minimum(layout: BagLayout) -> str:
    return f"{option('gripper_min_duration')} {layout.gripper_min_duration:g} s"


def gripper_states(rec: Recording) -> GripperReading:
    """The layout's gripper topic decoded (:func:`read_gripper`); the inferred levels and the
    short states ignored are noted. :func:`check_changes` refuses one that never changes."""
    layout, path = rec.layout, rec.bag.path
    topic = layout.gripper_topic
    assert topic is not None  # BagLayout.check_demonstration
    reading = read_gripper(rec.bag, topic, layout)
    if reading.levels is not None and reading.band is not None:
        note(path, f"topic '{topic}': gripper ({reading.signal.what}) levels inferred: "
             f"{reading.levels.describe()}; {reading.band.describe()} (set them with "
             f"{option('gripper_threshold')})")
    if reading.decoded.short:
        note(path, f"topic '{topic}': {reading.decoded.short} gripper state(s) shorter than "
             f"{_minimum(layout)} ignored")
    return reading


def check_changes(rec: Recording, reading: GripperReading) -> None:
    """Refuse a gripper that never changes when the keyframes come from it (else note it).
    Checked once the demonstration is read, so that what else is wrong is said first."""
    if reading.decoded.changes:
        return
    topic = reading.signal.topic
    state = "closed" if reading.decoded.states[0][1] else "open"
    if rec.layout.keyframes == "gripper":
        raise rec.bag.fail(f"the gripper is {state} throughout, so no keyframe is found "
                           f"({reading.seen()})", "Record a demonstration that grasps, or "
                           f"check {option('gripper_threshold')} and "
                           f"{option('gripper_closed_below')}", topic=topic)
    note(rec.bag.path, f"topic '{topic}': the gripper is {state} throughout")


def state_at(rec: Recording, states: GripperStates, when: int) -> bool:
    """The gripper's latest state at or before ``when``."""
    closed = next((c for w, c in reversed(states) if w <= when), None)
    if closed is None:
        raise rec.bag.fail(f"has no gripper message at or before the keyframe at "
                           f"{rec.bag.at(when)}", "Start recording the gripper earlier",
                           topic=rec.layout.gripper_topic)
    return closed
