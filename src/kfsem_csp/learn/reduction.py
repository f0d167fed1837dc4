"""Grasp state, keyframe reduction (Eq. 8) and reference objects (Alg. 1).

A keyframe is kept when some object's grasp state or attributes change from
the keyframe before it; poses never decide (motion capture jitters them and a
held object moves with the hand). The first keyframe is always kept.

The reference object of a kept keyframe is, in this order of priority:

1. the object that became grasped (action ``grasp``);
2. the object whose attributes changed (action ``change``);
3. for an object released (action ``release``): the object it now rests on
   or in, else (when ``sensor_noise`` is set) the object below it, else the
   object it is next to, else none (the robot base frame). When it rests on
   several, the one whose top is nearest its bottom wins; when it is next to
   several, the one with the smallest gap wins. "Below" is for a contact noise
   hid (a release recorded too high, too low or off-centre): among the objects
   under its centre, each footprint grown by twice the noise margin (both
   objects' positions are noisy), with its top below the released object's
   centre and within ``on_top_tolerance`` plus twice the margin of its bottom,
   the one whose top is nearest its bottom. It comes before "next to", so
   that such a toy is on the area under it, not next to the toy beside it; it is
   marked as a ``"below"`` guess, which the other demonstrations' agreement may
   overrule (:mod:`kfsem_csp.learn.grouping`). A release on an object only
   within the noise margin is a ``"margin"`` guess, for the same reason.

When several objects change in one keyframe (a bottle pours into a glass), the
reference is the changed object the robot does not hold, nearest the hand: the
one acted on, whatever the ids. With ``regrasp``, an object put down and at once
grasped again, nothing else changing in between, is a fumble: both keyframes are
dropped.

Ties between objects are broken by object id (natural order), never by the
order of the file's list.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..config import LearningConfig
from ..geometry import NOISE_MARGIN, Boxes, boxes_of, centre_over, footprint_gaps, relation_matrix_in
from ..records import Demonstration

__all__ = ["KeptKeyframe", "grasp_states", "reduce_demonstration", "fumbles"]

Action = Literal["initial", "grasp", "change", "release"]
#: What makes a release's relation a guess: "below" (the object under it, the contact not
#: seen), "margin" (on it only within the noise margin), "" (seen, or no guess).
Guess = Literal["", "below", "margin"]
Relation = Literal["grasped", "changed", "on", "next_to", "base"]


@dataclass(frozen=True)
class KeptKeyframe:
    """A kept keyframe of one demonstration and the object it refers to.

    ``keyframe`` is 0-based; ``actor`` is the object grasped, changed or
    released; ``reference`` is the object whose frame the end-effector pose is
    expressed in (``None``: the robot base frame).
    """

    demonstration: int
    keyframe: int
    action: Action
    gripper: Literal["open", "closed"]
    actor: str | None = None
    reference: str | None = None
    relation: Relation = "base"
    changed_attributes: tuple[str, ...] = ()
    adopted: bool = False  # the reference was taken from the other demonstrations' agreement
    #: released next to several objects, the reference is the one most like the other
    #: demonstrations' references, not the nearest
    reconsidered: bool = False
    #: the (relation, reference) recorded, when most demonstrations' agreement replaced it
    overruled: tuple[str, str] | None = None
    #: a release next to several objects: the others it was next to, nearest first
    neighbours: tuple[str, ...] = ()
    #: a release whose relation noise may have made (:data:`Guess`): the other
    #: demonstrations' agreement may overrule it
    guess: Guess = ""

    def describe(self) -> str:
        """What this keyframe changed, in words."""
        where = f"keyframe {self.keyframe + 1}"
        if self.action == "initial":
            return f"{where}: the scene before the demonstration"
        if self.action == "grasp":
            return f"{where}: grasped {self.actor}"
        if self.action == "change":
            return f"{where}: {self.actor} changed {', '.join(self.changed_attributes)}"
        target = {"on": f"on {self.reference}", "next_to": f"next to {self.reference}",
                  "base": "away from every object"}[self.relation]
        return f"{where}: released {self.actor} {target}"


def grasp_states(demo: Demonstration, config: LearningConfig) -> np.ndarray:
    """(m, n) boolean: which object the robot holds in each keyframe.

    Taken from ``held`` when the demonstration gives it; otherwise derived
    from the gripper: when it closes, of the objects within ``grasp_radius`` of
    the end effector, the one that moves with the hand until the gripper opens
    is held (a fruit in a box is about as near the hand as the box's centre,
    but only the fruit goes where the hand goes); with no later keyframe, the
    nearest. A gripper that is already closed in the first keyframe holds
    nothing.
    """
    if demo.held is not None:
        return demo.held
    states = np.zeros((demo.n_keyframes, demo.n_objects), dtype=bool)
    held = None
    for k in range(1, demo.n_keyframes):
        closed = demo.gripper_closed[k]
        if closed and not demo.gripper_closed[k - 1] and demo.n_objects:
            held = _grasped(demo, k, config)
        elif not closed:
            held = None
        if held is not None:
            states[k, held] = True
    return states


def _attribute_changes(demo: Demonstration, config: LearningConfig) -> dict[str, np.ndarray]:
    """Attribute name -> (m-1, n) boolean: changed from keyframe k to k+1."""
    changes = {}
    for name, values in demo.discrete.items():
        changes[name] = np.asarray(values[1:] != values[:-1], dtype=bool)
    for name, values in demo.continuous.items():
        before, after = values[:-1], values[1:]
        missing_changed = np.isnan(before) != np.isnan(after)
        with np.errstate(invalid="ignore"):
            moved = np.abs(after - before) > config.continuous_change_tolerance
        changes[name] = missing_changed | moved
    return changes


def _release_reference(demo: Demonstration, k: int, actor: int, config: LearningConfig
                       ) -> tuple[str | None, Relation, tuple[str, ...], Guess]:
    """The object a release refers to, the relation, (next to several objects) the other
    neighbours, nearest first, and what makes the relation a guess (:data:`Guess`)."""
    others = np.delete(np.arange(demo.n_objects), actor)
    if others.size == 0:
        return None, "base", (), ""
    # once for every relation asked
    boxes = boxes_of(demo.positions[k], demo.orientations[k], demo.extents[k])
    on = relation_matrix_in("on", boxes, np.array([actor]), others, config)[0]
    if on.any():
        gap = np.abs(boxes.bottom[actor] - boxes.top[others])
        support = int(others[on][np.argmin(gap[on])])
        return (demo.object_ids[support], "on", (),
                "" if _seen_on(boxes, actor, support, config) else "margin")
    # Before "next to": noise that hides a toy's contact with the area under it must not
    # make it "next to" the toy beside it.
    if config.geometry.sensor_noise > 0:
        below = _support_below(boxes, actor, others, config)
        if below is not None:
            return demo.object_ids[below], "on", (), "below"
    near = relation_matrix_in("next_to", boxes, np.array([actor]), others, config)[0]
    if near.any():
        gaps = footprint_gaps(boxes.positions, boxes.half, np.full(others.size, actor), others)
        candidates = others[near]
        ranked = [demo.object_ids[int(i)] for i in candidates[np.lexsort((candidates, gaps[near]))]]
        return ranked[0], "next_to", tuple(ranked[1:]), ""  # the first (lowest id) of a tie
    return None, "base", (), ""


def _seen_on(boxes: Boxes, actor: int, support: int, config: LearningConfig) -> bool:
    """Whether a release is on its support without the noise margin: else noise may as well
    have put it there, and the other demonstrations' agreement may overrule it."""
    exact = replace(config, geometry=replace(config.geometry, sensor_noise=0.0))
    return bool(relation_matrix_in("on", boxes, np.array([actor]), np.array([support]), exact)[0, 0])


def _support_below(boxes: Boxes, actor: int, others: np.ndarray,
                   config: LearningConfig) -> int | None:
    """The object under a released one whose contact noise hid: of those under its centre
    (footprints grown by twice the noise margin, as both positions are noisy) whose top lies
    below its centre and within ``on_top_tolerance`` plus that much of its bottom, the one
    whose top is nearest its bottom.

    A release recorded too high, too low or off-centre still lands on what is under it: a
    recording's noise must not turn "on" into "nowhere", nor into "next to" a neighbour.
    """
    reach = 2 * NOISE_MARGIN * config.geometry.sensor_noise
    under = centre_over(boxes, actor, others, reach)
    bottom, tops = boxes.bottom[actor], boxes.top[others]
    gaps = np.abs(bottom - tops)
    # a top nearer its bottom than its top: under it, not a neighbour standing level with it
    under &= (tops < boxes.positions[actor, 2]) & (gaps <= config.geometry.on_top_tolerance + reach)
    if not under.any():
        return None
    return int(others[under][np.argmin(gaps[under])])


def _grasped(demo: Demonstration, k: int, config: LearningConfig) -> int | None:
    """The object the gripper closing in keyframe k takes (:func:`grasp_states`)."""
    distances = np.linalg.norm(demo.positions[k] - demo.ee_positions[k], axis=1)
    near = np.flatnonzero(distances <= config.grasp_radius)
    if near.size == 0:
        return None
    opened = [j for j in range(k + 1, demo.n_keyframes) if not demo.gripper_closed[j]]
    last = opened[0] if opened else demo.n_keyframes - 1
    if last == k:
        return int(near[np.argmin(distances[near])])  # the first (lowest id) of a tie
    hand = demo.ee_positions[last] - demo.ee_positions[k]
    lag = np.linalg.norm(demo.positions[last, near] - demo.positions[k, near] - hand, axis=1)
    # Lags within the noise of the least are alike (a hand that barely moved): then nearest.
    alike = near[lag <= lag.min() + 2 * NOISE_MARGIN * config.geometry.sensor_noise + 1e-3]
    return int(alike[np.argmin(distances[alike])])  # the first (lowest id) of a tie


def reduce_demonstration(demo: Demonstration, index: int,
                         config: LearningConfig) -> tuple[KeptKeyframe, ...]:
    """The kept keyframes of one demonstration with their reference objects."""
    grasp = grasp_states(demo, config)
    changes = _attribute_changes(demo, config)
    gripper: list[Literal["open", "closed"]] = ["closed" if c else "open"
                                                for c in demo.gripper_closed]
    kept = [KeptKeyframe(index, 0, "initial", gripper[0])]
    # Only keyframes where something is grasped, released or changed can be kept.
    acting = (grasp[1:] != grasp[:-1]).any(axis=1)
    for flags in changes.values():
        acting |= flags.any(axis=1)
    for k in (int(k) + 1 for k in np.flatnonzero(acting)):
        rose = np.flatnonzero(grasp[k] & ~grasp[k - 1])
        fell = np.flatnonzero(~grasp[k] & grasp[k - 1])
        changed = {name: np.flatnonzero(flags[k - 1]) for name, flags in changes.items()}
        changed_objects = sorted({int(i) for ids in changed.values() for i in ids})
        if rose.size:
            actor = demo.object_ids[int(rose[0])]
            kept.append(KeptKeyframe(index, k, "grasp", gripper[k], actor, actor, "grasped"))
        elif changed_objects:
            obj = _acted_on(demo, k, changed_objects, grasp)
            names = tuple(n for n, ids in changed.items() if obj in ids)
            actor = demo.object_ids[obj]
            kept.append(KeptKeyframe(index, k, "change", gripper[k], actor, actor,
                                     "changed", names))
        elif fell.size:
            actor_index = int(fell[0])
            reference, relation, neighbours, guess = _release_reference(demo, k, actor_index,
                                                                        config)
            kept.append(KeptKeyframe(index, k, "release", gripper[k],
                                     demo.object_ids[actor_index], reference, relation,
                                     neighbours=neighbours, guess=guess))
    return tuple(_without_regrasps(kept)) if config.regrasp else tuple(kept)


def _acted_on(demo: Demonstration, k: int, changed: list[int], grasp: np.ndarray) -> int:
    """Of the objects that changed in keyframe k, the one acted on: not held, nearest the hand."""
    free = [i for i in changed if not grasp[k, i]] or changed
    distances = np.linalg.norm(demo.positions[k, free] - demo.ee_positions[k], axis=1)
    return free[int(np.argmin(distances))]  # argmin keeps the first (lowest id) of a tie


def _without_regrasps(kept: list[KeptKeyframe]) -> list[KeptKeyframe]:
    """Drop each release followed at once by a grasp of the same object (a fumble)."""
    dropped = {id(k) for pair in fumbles(kept) for k in pair}
    return [k for k in kept if id(k) not in dropped]


def fumbles(kept: list[KeptKeyframe] | tuple[KeptKeyframe, ...]
            ) -> list[tuple[KeptKeyframe, KeptKeyframe]]:
    """(release, grasp) pairs of kept keyframes that put an object down and at once pick
    it up again, nothing else changing between them: a fumbled grasp, not the task."""
    found = []
    last_kept: KeptKeyframe | None = None
    for keyframe in kept:
        if (last_kept is not None and last_kept.action == "release"
                and keyframe.action == "grasp" and keyframe.actor == last_kept.actor):
            found.append((last_kept, keyframe))
            last_kept = None  # the pair is gone: what came before it is next to what follows
            continue
        last_kept = keyframe
    return found
