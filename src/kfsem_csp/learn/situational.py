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

Clutter shares values too (a toy beside the cube is a "toy" like every toy on the
table). So for "next to", a shared value that unrelated objects of the scene also hold
is evidence only when random objects would show it with probability below
``situational_chance`` (each demonstration's share of objects holding it, as many draws
as objects stood next to the reference), that chance multiplied by the number of discrete
attributes searched for a shared value (Bonferroni: with four attributes to agree on, one
often does by chance); otherwise the group is kept only when, in every demonstration,
one of the objects next to the reference shares a value with another group's objects that
is no coincidence either (it varies between demonstrations, or is that unlikely), and then
those objects are taken, not the nearest (:func:`_linked`). "On" and "has" are never judged
so: an object on another was put there.

With ``agreement`` below 1, a relation that enough demonstrations show is filled in where
noise broke it (:func:`_by_agreement`): "on" and "has" with the objects within reach,
"next to" only with those within its own noise allowance that hold a value all the
agreeing demonstrations' neighbours hold and that stand on or in the reference by noise,
not in an "on" or "has" relation enough demonstrations show (the plate's fruit).

A group whose reference is the same object as an earlier group's in every
demonstration adds no situational groups of its own (its relations are that
earlier group's).

With ``situational_evidence``, each "on" group (the box the picked fruit lies in) may
add a container mate: what else stands in its object, anchored at it with relation
"has", judged as "next to" is (:func:`_with_container_mates`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import cast

import numpy as np

from ..config import LearningConfig
from ..geometry import (
    NOISE_MARGIN,
    RELATIONS,
    Boxes,
    SpatialRelationName,
    boxes_of,
    relation_matrix_in,
    within_reach,
)
from ..model.constraints.base import same_value
from ..records import DemonstrationSet
from .grouping import KeyframeGroup, agreement_reach

__all__ = ["SituationalGroup", "RELATIONS", "find_situational_groups"]



@dataclass(frozen=True)
class SituationalGroup:
    """A group for an object related to ``anchor``'s reference object.

    ``objects[i]`` is the object chosen in demonstration i, ``alternatives[i]``
    the other objects that matched there; ``adopted[i]`` is true where no object stood in
    the relation (noise) and the object was taken from those within reach by the other
    demonstrations' agreement.
    """

    name: str
    anchor: str
    relation: SpatialRelationName
    objects: tuple[str, ...]
    alternatives: tuple[tuple[str, ...], ...]
    adopted: tuple[bool, ...] = ()
    #: For a "next to" group or a container mate, the chance (Bonferroni-corrected) that
    #: objects drawn at random would show the value its objects share; None for the others.
    chance: float | None = None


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
        self._scenes: dict[int, tuple[Boxes, np.ndarray]] = {}

    def _scene(self, i: int) -> tuple[Boxes, np.ndarray]:
        """Demonstration i's first keyframe as boxes, and the indices of the objects no
        group refers to: built once for every relation and reach asked."""
        if i not in self._scenes:
            demo = self._demos.demonstrations[i]
            excluded = self._references[i]
            others = np.array([k for k, oid in enumerate(demo.object_ids) if oid not in excluded],
                              dtype=np.int64)
            self._scenes[i] = (boxes_of(demo.positions[0], demo.orientations[0],
                                        demo.extents[0]), others)
        return self._scenes[i]

    def within_reach(self, i: int, reference: str, reach: float) -> list[str]:
        """The objects no group refers to whose footprints come within ``reach`` of the
        reference's in demonstration i's first keyframe, nearest first."""
        demo = self._demos.demonstrations[i]
        boxes, others = self._scene(i)
        near = within_reach(boxes, demo.object_ids.index(reference), others, reach)
        return [demo.object_ids[k] for k, _ in near]

    def contents(self, i: int, container: str, near: str) -> list[str]:
        """The objects no group refers to that stand on or in ``container`` in demonstration
        i's first keyframe, nearest ``near``'s centre first."""
        demo = self._demos.demonstrations[i]
        boxes, others = self._scene(i)
        k = demo.object_ids.index(container)
        cols = others[others != k]
        if cols.size == 0:
            return []
        hits = relation_matrix_in("has", boxes, np.array([k]), cols, self._config)[0]
        return self._nearest_first(i, cols[hits], near)

    def matches(self, i: int, reference: str, relation: SpatialRelationName) -> list[str]:
        """The objects in ``relation`` to ``reference`` in demonstration i, nearest first."""
        rows, others, hits = self._matrix(i, relation)
        found = others[hits[rows[reference]]] if others.size else others
        return self._nearest_first(i, found, reference)

    def _nearest_first(self, i: int, found: np.ndarray, near: str) -> list[str]:
        """The ids of objects ``found`` (indices, in id order) in demonstration i, their
        centres nearest ``near``'s first (ties in id order)."""
        if found.size == 0:  # most objects stand in no relation: nothing to sort
            return []
        demo = self._demos.demonstrations[i]
        positions = demo.positions[0]
        distance = np.linalg.norm(positions[found] - positions[demo.object_ids.index(near)],
                                  axis=1)
        order = sorted(range(found.size), key=lambda k: (distance[k], k))
        return [demo.object_ids[int(found[k])] for k in order]

    def _matrix(self, i: int, relation: str) -> tuple[dict[str, int], np.ndarray, np.ndarray]:
        key = (i, relation)
        if key not in self._cache:
            demo = self._demos.demonstrations[i]
            refs = sorted(self._references[i], key=demo.object_ids.index)
            boxes, others = self._scene(i)
            rows = np.array([demo.object_ids.index(r) for r in refs], dtype=int)
            hits = (relation_matrix_in(relation, boxes, rows, others, self._config)
                    if others.size and rows.size else np.zeros((rows.size, others.size), bool))
            self._cache[key] = ({r: k for k, r in enumerate(refs)}, others, hits)
        return self._cache[key]


def _agreed(matches: list[list[str]], config: LearningConfig) -> bool:
    """Whether at least ``agreement`` (and more than half) of the demonstrations found
    objects in a relation."""
    n, found = len(matches), sum(1 for m in matches if m)
    return found >= config.agreement * n and found > n / 2


def _by_agreement(demos: DemonstrationSet, relations: _Relations,
                  references: tuple[str | None, ...], matches: list[list[str]],
                  config: LearningConfig, relation: SpatialRelationName
                  ) -> tuple[list[list[str]], tuple[bool, ...], list[int]]:
    """Where enough demonstrations found objects in the relation (:func:`_agreed`) but not
    all, the others take the objects within reach of their reference (noise broke the
    relation there), marked as adopted; the matches unchanged otherwise.

    "Next to" is where clutter lands by chance, so there the reach is the relation's own
    (``next_to_distance`` plus the noise margin: what noise can have broken is only that
    the pair looked stacked, as a neighbour recorded a few mm into the reference does), an
    object is taken only when it holds a value every agreeing demonstration's matches hold,
    and never one of an "on" or "has" relation enough demonstrations show (the fruit on the
    plate is not the plate's neighbour). Also returned, per demonstration, how many objects
    were looked at (the draws of :func:`_by_chance`): the matches, or every object within
    reach where they were adopted.
    """
    if all(matches) or not _agreed(matches, config):
        return matches, (), [len(m) for m in matches]
    geometry = config.geometry
    reach = (geometry.next_to_distance + NOISE_MARGIN * geometry.sensor_noise
             if relation == "next_to" else agreement_reach(config))
    near = [[] if m else relations.within_reach(i, cast(str, references[i]), reach)
            for i, m in enumerate(matches)]
    searched = [len(m) or len(objects) for m, objects in zip(matches, near)]
    if relation == "next_to":
        common = _common_values(demos, matches)
        stacked = _stacked(relations, references, config)
        near = [[oid for oid in objects
                 if oid not in stacked[i] and _holds_one(demos, i, oid, common)]
                for i, objects in enumerate(near)]
    filled = [m or objects for m, objects in zip(matches, near)]
    return filled, tuple(not m for m in matches), searched


def _stacked(relations: _Relations, references: tuple[str | None, ...],
             config: LearningConfig) -> list[set[str]]:
    """Per demonstration, the objects on or in which the reference stands, or that stand on
    or in it, in a relation enough demonstrations show (:func:`_agreed`): put there, not
    recorded there by noise."""
    stacked: list[set[str]] = [set() for _ in references]
    for relation in ("on", "has"):
        matches = [relations.matches(i, cast(str, r), relation) for i, r in enumerate(references)]
        if _agreed(matches, config):
            for objects, found in zip(stacked, matches):
                objects.update(found)
    return stacked


def _common_values(demos: DemonstrationSet,
                   matches: list[list[str]]) -> dict[str, set[tuple[str, object]]]:
    """Per discrete attribute, the values (keyed with their type) that some match of every
    demonstration with matches holds."""
    common: dict[str, set[tuple[str, object]]] = {}
    for name in demos.discrete_attributes:
        held = [{(type(v).__name__, v) for v in (_value(demos, i, name, oid) for oid in found)
                 if v is not None} for i, found in enumerate(matches) if found]
        common[name] = set.intersection(*held) if held else set()
    return common


def _holds_one(demos: DemonstrationSet, i: int, oid: str,
               common: dict[str, set[tuple[str, object]]]) -> bool:
    """Whether object ``oid`` of demonstration i holds one of the ``common`` values."""
    return any((value := _value(demos, i, name, oid)) is not None
               and (type(value).__name__, value) in values for name, values in common.items())


def _value(demos: DemonstrationSet, i: int, name: str, oid: str) -> object:
    demo = demos.demonstrations[i]
    return demo.attribute(name, 0, demo.object_ids.index(oid))


def _by_chance(demos: DemonstrationSet, name: str, value: object, related: list[int],
               references: list[set[str]]) -> float:
    """How likely ``related[i]`` objects drawn at random from demonstration i's other
    objects would show ``value`` in every demonstration: per demonstration, one minus the
    chance that none of them has it, multiplied."""
    chance = 1.0
    for demo, count, excluded in zip(demos.demonstrations, related, references):
        pool = [k for k, oid in enumerate(demo.object_ids) if oid not in excluded]
        holding = sum(1 for k in pool if same_value(demo.attribute(name, 0, k), value))
        chance *= 1.0 - (1.0 - holding / max(1, len(pool))) ** count
    return chance


def _corrected(chance: float, demos: DemonstrationSet) -> float:
    """A chance with every discrete attribute searched for a shared value counted as a test
    of its own (Bonferroni): one of several attributes often agrees by chance when none
    would alone."""
    return min(1.0, chance * max(1, len(demos.discrete_attributes)))


def _unlikely(chance: float, demos: DemonstrationSet, limit: float) -> bool:
    """Whether a chance is below the limit once corrected (:func:`_corrected`)."""
    return _corrected(chance, demos) <= limit


def _held_elsewhere(demos: DemonstrationSet, name: str, value: object,
                    matches: list[list[str]], references: list[set[str]]) -> bool:
    """Whether, in some demonstration, an object that no group references and that does not
    stand in the relation has ``value`` too: only then can the value be a coincidence."""
    for demo, found, excluded in zip(demos.demonstrations, matches, references):
        for k, oid in enumerate(demo.object_ids):
            if (oid not in excluded and oid not in found
                    and same_value(demo.attribute(name, 0, k), value)):
                return True
    return False


def _judged(demos: DemonstrationSet, shared: tuple[str, object], matches: list[list[str]],
            drawn: list[int], excluded: list[set[str]], config: LearningConfig
            ) -> tuple[tuple[str, object] | None, float]:
    """Whether the ``shared`` (attribute, value) of objects found where clutter lands
    (next to a reference, in its container) is a doubt, and its chance (corrected) for
    ``drawn`` objects: the shared value back when objects in no relation hold it too and
    chance explains it (the group then stands only by a link, :func:`_linked`), else None."""
    name, value = shared
    chance = _corrected(_by_chance(demos, name, value, drawn, excluded), demos)
    doubtful = (_held_elsewhere(demos, name, value, matches, excluded)
                and not chance <= config.situational_chance)
    return (shared if doubtful else None), chance


def _sharing_a_value(demos: DemonstrationSet, matches: list[list[str]]
                     ) -> tuple[list[list[str]], str | None, object]:
    """The matches reordered so that each demonstration's first shares a value with the
    others' first, with that attribute and value; every list empty (and no attribute) when
    no discrete attribute value is common to all."""
    best: tuple[int, int, list[list[str]], str, object] | None = None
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
                best = (distance, rank, reordered, name, value)
    if best is None:
        return [[] for _ in matches], None, None
    return best[2], best[3], best[4]


def _linked(demos: DemonstrationSet, matches: list[list[str]], shared: tuple[str, object],
            drawn: list[int], others: list[tuple[str, ...]], references: list[set[str]],
            chance_limit: float) -> list[list[str]] | None:
    """The matches reordered so that each demonstration's first is linked to one other
    group's objects, or None if no choice is: linked when the chosen objects (each holding
    the ``shared`` value of the matches) share, in every demonstration, one attribute's
    value with that group's objects, through a value that is not a coincidence: it differs
    between demonstrations, or it is unlikely by chance (``chance_limit``) for objects
    picked from ``drawn[i]`` candidates in demonstration i (those that stood in the
    relation). Of the linked objects, the nearest is chosen, not the nearest neighbour: a
    fruit of the plate's kind beside the picked one, whichever side."""
    held = [[oid for oid in found if same_value(_value(demos, i, shared[0], oid), shared[1])]
            for i, found in enumerate(matches)]
    for name in demos.discrete_attributes:
        for other in others:
            values = [_value(demos, i, name, other[i]) for i in range(len(matches))]
            chosen = [next((oid for oid in candidates
                            if same_value(_value(demos, i, name, oid), values[i])), None)
                      for i, candidates in enumerate(held)]
            if None in chosen:
                continue
            if (len({(type(v).__name__, v) for v in values}) > 1
                    or _unlikely(_by_chance(demos, name, values[0], drawn, references), demos,
                                 chance_limit)):
                return [[c, *(oid for oid in found if oid != c)]
                        for c, found in zip(cast(list[str], chosen), matches)]
    return None


def find_situational_groups(demos: DemonstrationSet, groups: list[KeyframeGroup],
                            config: LearningConfig) -> list[SituationalGroup]:
    """Situational groups, named after the keyframe groups in anchor/relation order."""
    object_groups = [g for g in groups if g.frame == "object"]
    n = len(demos.demonstrations)
    references = [{g.references[i] for g in object_groups} for i in range(n)]
    excluded = cast(list[set[str]], references)
    relations = _Relations(demos, excluded, config)
    # (anchor, relation, matches, drawn, shared, adopted, chance): drawn, the objects looked
    # at per demonstration; shared, the attribute and value
    # that made a doubtful group, one that objects standing next to the reference would
    # show by chance (None when not doubtful); adopted where the other demonstrations'
    # agreement filled the matches in.
    candidates: list[tuple[str, SpatialRelationName, list[list[str]], list[int],
                           tuple[str, object] | None, tuple[bool, ...], float | None]] = []
    seen: list[tuple[str | None, ...]] = []
    for group in object_groups:
        if group.references in seen:
            continue
        seen.append(group.references)
        for relation in RELATIONS:
            matches = [relations.matches(i, cast(str, group.references[i]), relation)
                       for i in range(n)]
            adopted: tuple[bool, ...] = ()
            drawn = [len(m) for m in matches]
            if config.agreement < 1:
                matches, adopted, drawn = _by_agreement(demos, relations, group.references,
                                                        matches, config, relation)
            shared: tuple[str, object] | None = None
            chance = None
            if all(matches) and config.situational_evidence:
                matches, name, value = _sharing_a_value(demos, matches)
                if relation == "next_to" and name is not None:
                    shared, chance = _judged(demos, (name, value), matches, drawn, excluded,
                                             config)
            if all(matches):
                candidates.append((group.name, relation, matches, drawn, shared, adopted,
                                   chance))
    keyframe_objects = [cast(tuple[str, ...], g.references) for g in object_groups]
    sure = [tuple(m[0] for m in matches) for _, _, matches, _, shared, *_ in candidates
            if shared is None]
    found: list[SituationalGroup] = []
    number = len(groups) + 1
    for anchor, relation, matches, drawn, shared, adopted, chance in candidates:
        if shared is not None:
            linked = _linked(demos, matches, shared, drawn,
                             keyframe_objects + sure, excluded, config.situational_chance)
            if linked is None:
                continue  # a neighbour of no consequence: clutter
            matches = linked
        objects = tuple(m[0] for m in matches)
        found.append(SituationalGroup(name=f"c{number}", anchor=anchor, relation=relation,
                                      objects=objects,
                                      alternatives=tuple(tuple(m[1:]) for m in matches),
                                      adopted=adopted, chance=chance))
        number += 1
    if config.situational_evidence:
        found = _with_container_mates(demos, relations, object_groups, found,
                                      keyframe_objects + sure, excluded, config,
                                      len(groups) + 1)
    return found


def _with_container_mates(demos: DemonstrationSet, relations: _Relations,
                          object_groups: list[KeyframeGroup], found: list[SituationalGroup],
                          links: list[tuple[str, ...]], excluded: list[set[str]],
                          config: LearningConfig, first: int) -> list[SituationalGroup]:
    """``found`` with a group for each reference's container mate: what else stands in the
    object an "on" group takes (the other fruits in the box the picked one came from),
    anchored at that group with relation "has".

    A container holds what was put there, task or not, so its contents are judged as "next
    to" neighbours are: a value they share that chance explains makes the group stand only
    by a link to another group's objects (``links``: the keyframe groups' and the sure
    situational groups' objects), and then the linked mate is taken, not the nearest. That
    is the serving task's "a box holding a fruit of the plate's kind" wherever the fruit
    lies in it. A "next to" group of the same anchor taking the same objects in every
    demonstration gives way to it: beside the reference is what the demonstrations happen
    to show, in the same container is what they need.
    """
    anchors = {g.name: cast(tuple[str, ...], g.references) for g in object_groups}
    n = len(demos.demonstrations)
    mates: list[SituationalGroup] = []
    for container in [g for g in found if g.relation == "on" and g.anchor in anchors]:
        matches = [relations.contents(i, container.objects[i], anchors[container.anchor][i])
                   for i in range(n)]
        if not all(matches):
            continue
        drawn = [len(m) for m in matches]
        matches, name, value = _sharing_a_value(demos, matches)
        if name is None:
            continue
        shared, chance = _judged(demos, (name, value), matches, drawn, excluded, config)
        if shared is not None:
            # a link to an object in the container (or to the container) is no evidence
            outside = [objects for objects in links if not any(
                obj in found_i or obj == container.objects[i]
                for i, (obj, found_i) in enumerate(zip(objects, matches)))]
            linked = _linked(demos, matches, shared, drawn, outside, excluded,
                             config.situational_chance)
            if linked is None:
                continue
            matches = linked
        objects = tuple(m[0] for m in matches)
        found = [g for g in found if not (g.relation == "next_to" and g.objects == objects
                                          and g.anchor == container.anchor)]
        mates.append(SituationalGroup(name=f"{container.name} mate", anchor=container.name,
                                      relation="has", objects=objects,
                                      alternatives=tuple(tuple(m[1:]) for m in matches),
                                      chance=chance))
    return _numbered(found, mates, first) if mates else found


def _numbered(found: list[SituationalGroup], mates: list[SituationalGroup],
              first: int) -> list[SituationalGroup]:
    """The groups with each mate right after its container, named c<first>, c<first + 1>,
    ... in that order, the mates' anchors renamed with the groups they name."""
    after = {mate.anchor: mate for mate in mates}
    ordered = [g for container in found
               for g in (container, *([after[container.name]] if container.name in after else []))]
    names = {g.name: f"c{first + k}" for k, g in enumerate(ordered)}
    return [dataclasses.replace(g, name=names[g.name], anchor=names.get(g.anchor, g.anchor))
            for g in ordered]
