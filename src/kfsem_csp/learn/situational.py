"""Situational objects (section 3.5).

A situational object is a non-reference object that stands in the same
spatial relation to a group's reference object in the first keyframe of every
demonstration. Relations, from the reference object R's side:

* ``on``: R is on (or in) X;
* ``next_to``: R is next to X;
* ``has``: X is on (or in) R.

Each relation found in every demonstration becomes a new group with no robot
pose. When a relation matches several objects in one demonstration, the one
whose centre is nearest R's centre is taken (ties by object id); the others
are kept as evidence. With ``situational_evidence`` (the default), standing
near the reference is not enough: the related objects must also share one
discrete attribute value in every demonstration (the same shape, category,
colour...), so that a distractor that happens to stand close each time, with
nothing in common across demonstrations, is not made a required object. The
nearest match with the shared value is taken; of several shared values, the
one whose matches lie nearest overall (then schema order) decides.

A group whose reference is the same object as an earlier group's in every
demonstration adds no situational groups of its own (its relations are that
earlier group's).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from ..config import LearningConfig
from ..geometry import RELATIONS, SpatialRelationName, relation_matrix
from ..records import DemonstrationSet
from .grouping import KeyframeGroup

__all__ = ["SituationalGroup", "RELATIONS", "find_situational_groups"]



@dataclass(frozen=True)
class SituationalGroup:
    """A group for an object related to ``anchor``'s reference object.

    ``objects[i]`` is the object chosen in demonstration i, ``alternatives[i]``
    the other objects that matched there.
    """

    name: str
    anchor: str
    relation: SpatialRelationName
    objects: tuple[str, ...]
    alternatives: tuple[tuple[str, ...], ...]


class _Relations:
    """Which objects stand in each relation to each reference object, per demonstration.

    Every group's reference in a demonstration is looked up against the same other objects
    (those no group references), so one relation matrix per demonstration and relation
    (references x others, from the first keyframe) answers every group: the boxes and the
    k-d tree are built once, not once per group.
    """

    def __init__(self, demos: DemonstrationSet, references: list[set[str]],
                 config: LearningConfig) -> None:
        self._demos, self._references, self._config = demos, references, config
        self._cache: dict[tuple[int, str], tuple[dict[str, int], np.ndarray, np.ndarray]] = {}

    def matches(self, i: int, reference: str, relation: SpatialRelationName) -> list[str]:
        """The objects in ``relation`` to ``reference`` in demonstration i, nearest first."""
        rows, others, hits = self._matrix(i, relation)
        if others.size == 0:
            return []
        demo = self._demos.demonstrations[i]
        positions = demo.positions[0]
        ref = demo.object_ids.index(reference)
        found = others[hits[rows[reference]]]
        distance = np.linalg.norm(positions[found] - positions[ref], axis=1)
        order = sorted(range(found.size), key=lambda k: (distance[k], k))  # ids sorted already
        return [demo.object_ids[int(found[k])] for k in order]

    def _matrix(self, i: int, relation: str) -> tuple[dict[str, int], np.ndarray, np.ndarray]:
        key = (i, relation)
        if key not in self._cache:
            demo = self._demos.demonstrations[i]
            excluded = self._references[i]
            refs = sorted(excluded, key=demo.object_ids.index)
            others = np.array([k for k, oid in enumerate(demo.object_ids) if oid not in excluded],
                              dtype=int)
            rows = np.array([demo.object_ids.index(r) for r in refs], dtype=int)
            hits = (relation_matrix(relation, demo.positions[0], demo.orientations[0],
                                    demo.extents[0], rows, others, self._config)
                    if others.size and rows.size else np.zeros((rows.size, others.size), bool))
            self._cache[key] = ({r: k for k, r in enumerate(refs)}, others, hits)
        return self._cache[key]


def _sharing_a_value(demos: DemonstrationSet, matches: list[list[str]]) -> list[list[str]]:
    """The matches reordered so that each demonstration's first shares a value with the
    others' first; every list empty when no discrete attribute value is common to all."""
    best: tuple[int, int, list[list[str]]] | None = None
    for rank, name in enumerate(demos.discrete_attributes):
        per_demo = []
        for demo, found in zip(demos.demonstrations, matches):
            per_demo.append([(demo.attribute(name, 0, demo.object_ids.index(oid)), position, oid)
                             for position, oid in enumerate(found)])
        common = set.intersection(*({v for v, _, _ in values if v is not None}
                                    for values in per_demo))
        for value in sorted(common, key=lambda v: (type(v).__name__, str(v))):
            chosen = [[oid for v, _, oid in values if v == value and type(v) is type(value)]
                      for values in per_demo]
            reordered = [c[:1] + [oid for oid in found if oid != c[0]]
                         for c, found in zip(chosen, matches)]
            distance = sum(found.index(c[0]) for c, found in zip(chosen, matches))
            if best is None or (distance, rank) < best[:2]:
                best = (distance, rank, reordered)
    return best[2] if best is not None else [[] for _ in matches]


def find_situational_groups(demos: DemonstrationSet, groups: list[KeyframeGroup],
                            config: LearningConfig) -> list[SituationalGroup]:
    """Situational groups, named after the keyframe groups in anchor/relation order."""
    object_groups = [g for g in groups if g.frame == "object"]
    n = len(demos.demonstrations)
    references = [{g.references[i] for g in object_groups} for i in range(n)]
    relations = _Relations(demos, cast(list[set[str]], references), config)
    found: list[SituationalGroup] = []
    seen: list[tuple[str | None, ...]] = []
    number = len(groups) + 1
    for group in object_groups:
        if group.references in seen:
            continue
        seen.append(group.references)
        for relation in RELATIONS:
            matches = [relations.matches(i, cast(str, group.references[i]), relation)
                       for i in range(n)]
            if all(matches) and config.situational_evidence:
                matches = _sharing_a_value(demos, matches)
            if all(matches):
                found.append(SituationalGroup(
                    name=f"c{number}", anchor=group.name, relation=relation,
                    objects=tuple(m[0] for m in matches),
                    alternatives=tuple(tuple(m[1:]) for m in matches)))
                number += 1
    return found
