"""Group kept keyframes across demonstrations (Eq. 9), relative poses.

Group ``c1`` is the first keyframe of every demonstration (the initial
scene); ``c2``, ``c3``, ... are the kept keyframes in order. For each group
the end-effector pose is expressed in its reference object's frame (or the
base frame when no demonstration has one) and averaged: positions by their
mean, orientations by Markley's method.

A release that noise left "away from every object" in a minority of the
demonstrations (at most ``1 - agreement`` of them), where the others released
onto or next to an object, takes the others' relation and, among the objects
within ``next_to_distance`` plus twice the noise margin of the released one, the
one most like the others' references (most discrete values in common; then the
nearest): a fruit put down beside the one already on the plate is on the plate,
like the others, not on that fruit. It is marked as adopted (the learning report
names it); a release farther from everything is a real disagreement and stays an
error.

A release whose relation differs from the one most demonstrations show (at least
``agreement`` of them, and more than half), as when noise leaves a toy "next to" the toy
before it instead of on the area below, takes that relation and the object within reach
most like the agreeing references, if that object is more like them than its own reference;
it is marked as overruled, with what was recorded, and the learning report names it. So is
a release "on" the object below it that reduction only guessed (``KeptKeyframe.guess``
``"below"``: its contact was not seen), when another object within reach is more like the
others'; and a release on its support only within the noise margin (``"margin"``: a toy
recorded on the toy beside it) whose support holds at most half of the discrete values all
the others' supports share, taking an object that holds more than half (a value or two the
others share by chance, a tower's cubes all foam, do not overrule it).

A release next to several objects (a distractor put down beside the box) refers to
the neighbour most like the other demonstrations' references, not merely the nearest
one; when that changes the reference it is marked as reconsidered, and the learning
report names it too.
"""

from __future__ import annotations

import dataclasses
import functools
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..config import LearningConfig
from ..errors import InconsistentDemonstrationsError
from ..geometry import NOISE_MARGIN, boxes_of, mean_pose, relative_pose, within_reach
from ..model.constraints.base import same_value
from ..records import Demonstration, DemonstrationSet
from .reduction import KeptKeyframe

__all__ = ["KeyframeGroup", "group_keyframes", "agreement_reach"]


@dataclass(frozen=True)
class KeyframeGroup:
    """Kept keyframes that play the same role in every demonstration.

    ``members[i]`` is demonstration i's keyframe; ``pose`` is the learned
    end-effector pose (relative to the reference object, or absolute for a
    base-frame group) with its spread; ``samples`` the per-demonstration poses
    it was averaged from, as ``(position, orientation)`` lists.
    """

    name: str
    action: str
    gripper: str
    members: tuple[KeptKeyframe, ...]
    frame: str  # "object" or "base"
    pose: dict | None
    samples: tuple[tuple[list[float], list[float]], ...] = ()

    @functools.cached_property
    def references(self) -> tuple[str | None, ...]:
        """Each demonstration's reference object (computed once: learning asks often)."""
        return tuple(member.reference for member in self.members)


def _count_error(demos: DemonstrationSet, kept: list[tuple[KeptKeyframe, ...]]) -> str:
    lines = ["The demonstrations keep different numbers of object-centric keyframes, "
             "so they cannot be grouped (Eq. 9):"]
    for demo, keyframes in zip(demos.demonstrations, kept):
        lines.append(f"  demonstration '{demo.name}': {len(keyframes)} kept of "
                     f"{demo.n_keyframes} recorded")
        lines.extend(f"    {keyframe.describe()}" for keyframe in keyframes)
    lines.append("Redo the demonstration whose actions differ from the others (each must "
                 "grasp, change and release the same number of objects in the same order).")
    return "\n".join(lines)


def _check_roles(demos: DemonstrationSet, name: str, members: tuple[KeptKeyframe, ...]) -> None:
    actions = {m.action for m in members}
    in_base_frame = {m.reference is None for m in members}
    grippers = {m.gripper for m in members}
    if len(actions) == 1 and len(in_base_frame) == 1 and len(grippers) == 1:
        return
    detail = "; ".join(f"'{demos.demonstrations[m.demonstration].name}' {m.describe()} "
                       f"(gripper {m.gripper})" for m in members)
    raise InconsistentDemonstrationsError(
        f"group {name} does not play one role in every demonstration: {detail}. "
        "Each kept keyframe must do the same kind of thing (grasp, change or release, "
        "onto an object or onto none) with the gripper in the same state; redo the "
        "demonstration that differs."
    )


def _pose_samples(demos: DemonstrationSet, members: tuple[KeptKeyframe, ...]
                  ) -> tuple[tuple[list[float], list[float]], ...]:
    """Each member's end-effector pose, in its reference object's frame when it has one.

    The relative poses are composed in one batch: a pose per call is what learning from
    many demonstrations paid for.
    """
    positions = np.array([demos.demonstrations[m.demonstration].ee_positions[m.keyframe]
                          for m in members], dtype=float).reshape(len(members), 3)
    orientations = np.array([demos.demonstrations[m.demonstration].ee_orientations[m.keyframe]
                             for m in members], dtype=float).reshape(len(members), 4)
    referenced = [i for i, m in enumerate(members) if m.reference is not None]
    if referenced:
        frames = [(demos.demonstrations[members[i].demonstration], members[i].keyframe,
                   demos.demonstrations[members[i].demonstration].object_ids.index(
                       str(members[i].reference))) for i in referenced]
        positions[referenced], orientations[referenced] = relative_pose(
            np.array([demo.positions[k, obj] for demo, k, obj in frames]),
            np.array([demo.orientations[k, obj] for demo, k, obj in frames]),
            positions[referenced], orientations[referenced])
    return tuple(zip(positions.tolist(), orientations.tolist()))


def agreement_reach(config: LearningConfig) -> float:
    """How far from a released object another may be to be taken as its reference by the
    other demonstrations' agreement: "next to", plus twice the noise margin."""
    return config.geometry.next_to_distance + 2 * NOISE_MARGIN * config.geometry.sensor_noise


def _by_agreement(demos: DemonstrationSet, members: tuple[KeptKeyframe, ...],
                  config: LearningConfig) -> tuple[KeptKeyframe, ...]:
    """Releases "away from every object" where enough others released onto or next to one:
    each takes the others' relation and the object within reach most like their
    references (:func:`_likeliest_object`)."""
    stray = [m for m in members if m.action == "release" and m.reference is None]
    placed = [m for m in members if m.action == "release" and m.reference is not None]
    if (not stray or len(stray) + len(placed) != len(members)
            or len(placed) < config.agreement * len(members) or len(placed) <= len(stray)):
        return members
    relation = Counter(m.relation for m in placed).most_common(1)[0][0]
    reach = agreement_reach(config)
    adopted = []
    for member in members:
        if member.reference is None:
            likeliest = _likeliest_object(demos, member, placed,
                                          _within_reach(demos, member, reach))
            if likeliest is None:
                return members  # released far from everything: a real disagreement
            member = dataclasses.replace(member, reference=likeliest, relation=relation,
                                         adopted=True)
        adopted.append(member)
    return tuple(adopted)


def _by_majority_relation(demos: DemonstrationSet, members: tuple[KeptKeyframe, ...],
                          config: LearningConfig) -> tuple[KeptKeyframe, ...]:
    """Releases whose relation differs from the one at least ``agreement`` (and more than
    half) of the demonstrations show, or whose support below was a guess, or which rests on
    a support unlike the others' only within the noise margin: each takes that relation and
    the object within reach most like the agreeing references, when that object is more
    like them than its own reference is (noise left a toy "next to" the toy before it, over
    it or on it, not on the area below)."""
    if any(m.action != "release" or m.reference is None for m in members):
        return members
    relation, support = Counter(m.relation for m in members).most_common(1)[0]
    if support < config.agreement * len(members) or support <= len(members) / 2:
        return members
    agreeing = [m for m in members if m.relation == relation]
    reach = agreement_reach(config)
    settled = []
    for member in members:
        marginal = member.guess == "margin" and member.relation == relation
        if member.relation != relation or member.guess == "below" or marginal:
            ids = demos.demonstrations[member.demonstration].object_ids
            own = ids.index(str(member.reference))
            # a guess's own reference counts among the agreeing: a tie keeps it, and fewer
            # guesses move (measured: without it, towers and stacking at 10 mm lose)
            likeness = _likeness(demos, member, agreeing)
            near = _within_reach(demos, member, reach)
            if marginal:  # only for an object unlike what every other one was put on
                held = _shared_held(demos, member, [m for m in agreeing if m is not member])
                near = [] if held(own) > 0.5 else [item for item in near if held(item[0]) > 0.5]
            best = _likeliest(near, likeness)
            if best is not None and likeness(best) > likeness(own):
                member = dataclasses.replace(member, reference=ids[best], relation=relation,
                                             overruled=(member.relation, str(member.reference)))
        settled.append(member)
    return tuple(settled)


def _by_likeness(demos: DemonstrationSet, members: tuple[KeptKeyframe, ...]
                 ) -> tuple[KeptKeyframe, ...]:
    """Releases recorded next to several objects (``KeptKeyframe.neighbours``): each takes
    the neighbour most like the other demonstrations' references
    (:func:`_likeliest_object`; the nearest on a tie, which is what reduction chose)."""
    placed = [m for m in members if m.action == "release" and m.reference is not None]
    chosen = []
    for member in members:
        if member.action == "release" and member.relation == "next_to" and member.neighbours:
            others = [m for m in placed if m is not member]
            ids = demos.demonstrations[member.demonstration].object_ids
            # reduction listed them nearest first: the rank stands for the gap
            near = [(ids.index(oid), float(rank))
                    for rank, oid in enumerate((str(member.reference), *member.neighbours))]
            likeliest = _likeliest_object(demos, member, others, near)
            if others and likeliest is not None and likeliest != member.reference:
                member = dataclasses.replace(member, reference=likeliest, reconsidered=True)
        chosen.append(member)
    return tuple(chosen)


def _within_reach(demos: DemonstrationSet, member: KeptKeyframe,
                  reach: float) -> list[tuple[int, float]]:
    """The objects whose footprints come within ``reach`` of the released one's, with
    their footprint gaps, nearest first."""
    demo, k = demos.demonstrations[member.demonstration], member.keyframe
    actor = demo.object_ids.index(str(member.actor))
    others = np.delete(np.arange(demo.n_objects, dtype=np.int64), actor)
    return within_reach(boxes_of(demo.positions[k], demo.orientations[k], demo.extents[k]),
                        actor, others, reach)


def _likeness(demos: DemonstrationSet, member: KeptKeyframe, placed: list[KeptKeyframe]
              ) -> Callable[[int], int]:
    """How many discrete values an object of ``member``'s keyframe shares with the
    references of the ``placed`` releases, summed over them."""
    demo, k = demos.demonstrations[member.demonstration], member.keyframe
    references = _references(demos, placed)

    def likeness(obj: int) -> int:
        return sum(same_value(demo.attribute(name, k, obj), other.attribute(name, ok, ref))
                   for name in demos.discrete_attributes for other, ok, ref in references)

    return likeness


def _references(demos: DemonstrationSet, placed: list[KeptKeyframe]
                ) -> list[tuple[Demonstration, int, int]]:
    """Each placed release's demonstration, keyframe and reference object (its index)."""
    return [(demos.demonstrations[m.demonstration], m.keyframe,
             demos.demonstrations[m.demonstration].object_ids.index(str(m.reference)))
            for m in placed]


def _shared_held(demos: DemonstrationSet, member: KeptKeyframe, placed: list[KeptKeyframe]
                 ) -> Callable[[int], float]:
    """The share of the discrete values all the references of the ``placed`` releases share
    that an object of ``member``'s keyframe holds (1 when they share none). A reference
    unlike them in most (a toy where they were all red areas) is not chance alone, as one
    value the others happen to share would be."""
    demo, k = demos.demonstrations[member.demonstration], member.keyframe
    shared: dict[str, object] | None = None
    for other, ok, ref in _references(demos, placed):
        values = {name: value for name in demos.discrete_attributes
                  if (value := other.attribute(name, ok, ref)) is not None}  # missing: no value
        shared = values if shared is None else {
            name: v for name, v in shared.items() if same_value(v, values.get(name))}
    if not shared:
        return lambda obj: 1.0
    values = shared
    return lambda obj: sum(same_value(demo.attribute(name, k, obj), v)
                           for name, v in values.items()) / len(values)


def _likeliest_object(demos: DemonstrationSet, member: KeptKeyframe,
                      placed: list[KeptKeyframe], near: list[tuple[int, float]]) -> str | None:
    """Of the ``near`` objects (index, gap), the one sharing most discrete values with the
    references of the ``placed`` releases (then the nearest, then the lowest index); None
    when there is none."""
    best = _likeliest(near, _likeness(demos, member, placed))
    return None if best is None else demos.demonstrations[member.demonstration].object_ids[best]


def _likeliest(near: list[tuple[int, float]], likeness: Callable[[int], int]) -> int | None:
    """Of the ``near`` objects (index, gap), the most alike, then the nearest, then the
    lowest index; None when there is none."""
    if not near:
        return None
    return min(near, key=lambda item: (-likeness(item[0]), item[1], item[0]))[0]


def group_keyframes(demos: DemonstrationSet, kept: list[tuple[KeptKeyframe, ...]],
                    config: LearningConfig | None = None) -> list[KeyframeGroup]:
    """Group the kept keyframes by index; raise when the demonstrations disagree.

    With ``config.agreement`` below 1, a release that noise left "away from every object"
    in a minority of demonstrations is referred to the object nearest it (see
    :func:`_by_agreement`).
    """
    config = config or LearningConfig()
    if len({len(keyframes) for keyframes in kept}) != 1:
        raise InconsistentDemonstrationsError(_count_error(demos, kept))
    groups = []
    for index, members in enumerate(zip(*kept), start=1):
        name = f"c{index}"
        if index == 1:
            groups.append(KeyframeGroup(name, "initial", members[0].gripper, members, "base", None))
            continue
        members = _by_agreement(demos, members, config)
        if config.agreement < 1:
            members = _by_majority_relation(demos, members, config)
            members = _by_likeness(demos, members)
        _check_roles(demos, name, members)
        samples = _pose_samples(demos, members)
        pose = mean_pose(np.array([s[0] for s in samples]), np.array([s[1] for s in samples]))
        frame = "base" if members[0].reference is None else "object"
        groups.append(KeyframeGroup(name, members[0].action, members[0].gripper, members,
                                    frame, pose, samples))
    return groups
