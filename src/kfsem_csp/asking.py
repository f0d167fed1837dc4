"""Asking the teacher: questions where the demonstrations cannot tell intent from chance.

A learned model keeps every constraint the demonstrations showed, and records those that
chance alone could have shown (its ``doubtful`` list, :mod:`kfsem_csp.learn.chance`). Each
open doubt is one yes/no question; its answer keeps or drops the constraint
(:meth:`TaskModel.answered <kfsem_csp.TaskModel.answered>`).

The **readings** of the demonstrations are the models with each open doubt kept or
dropped: 2^k of them for k doubts, the learned model the strictest. A grouping's
**plausibility** is the share of readings that accept it: a grouping that needs d doubts
dropped is accepted by 2^(k - d). Only the doubts that matter on a scene (that some
grouping there needs dropped) count, so that "3 of 4 readings" speaks of this scene.

* :func:`questions` with the demonstrations ranks the doubts by how much each answer
  changes reproduction on the demonstrations' own first scenes: the groupings dropping it
  alone would add there. A doubt about a doubtful situational group's own domains waits
  until the group is confirmed.
* :func:`questions` with a scene asks about groupings the readings disagree on ("Would
  this grouping also do?"), one per set of doubts rejecting some grouping: first the
  groupings one doubt alone rejects, ranked by how many of the scene's groupings it rejects,
  then those several doubts reject together, fewest first. A yes drops them all (an
  intended grouping shows each was chance); a no keeps a lone doubt, and settles none of
  several: one of them at least matters, so no grouping needing all of them dropped is shown
  again.
* :func:`plausible_groupings` lists every grouping some reading accepts, each with its
  :class:`~kfsem_csp.results.Plausibility`, most plausible first.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from itertools import combinations, product

import numpy as np

from .errors import KfsemError
from .model.answers import Question, without
from .model.constraints.base import Constraint, number_text
from .model.task_model import TaskModel
from .records import DemonstrationSet, Scene, keyframe_scene
from .results import Plausibility, Solution

__all__ = ["questions", "plausible_groupings", "with_plausibility", "open_doubts", "Question"]

#: Groupings counted per scene when judging a question (more are no more telling).
COUNT_LIMIT = 1000


def open_doubts(model: TaskModel) -> list[str]:
    """The doubts a question may be asked about now, in model order: every doubtful
    constraint or situational group, but a doubtful group's own constraints."""
    doubtful = model.doubtful
    groups = {about for about in doubtful if about in model.groups}
    return [about for about in doubtful
            if about in groups or not groups & set(model.constraint(about).groups)]


# ------------------------------------------------------------------------------ words


def _ranks(model: TaskModel) -> dict[str, int]:
    """Each doubt's place in the model's order (the open doubts' order in
    :func:`open_doubts`, a doubtful group's own doubts among them): how ties between
    questions break."""
    return {about: i for i, about in enumerate(model.doubtful)}


def _who(model: TaskModel, group: str) -> str:
    """A group's object in words: ``the object grasped at c2``."""
    node = model.group(group)
    if node.role == "situational":
        relation = _RELATION_WORDS[node.relation or ""]
        return f"the object {relation} {_who(model, node.anchor or '')}"
    if node.action == "release":
        relations = list(node.evidence.get("relations", ()))
        placed = max(sorted(set(relations)), key=relations.count) if relations else "on"
        return f"the object the held one is put {'beside' if placed == 'next_to' else 'on'} at {group}"
    return f"the object {'grasped' if node.action == 'grasp' else 'changed'} at {group}"


def _asked(demand: str) -> str:
    """``c2 and c3 must have the same color`` -> ``Must c2 and c3 have the same color``."""
    subject, must, rest = demand.partition(" must ")
    return f"Must {subject} {rest}" if must else f"Must it be that {demand}"


#: A situational group's relation, as where its object stands from the anchor's object.
_RELATION_WORDS = {"next_to": "next to", "on": "under", "has": "on"}


def _sentence(model: TaskModel, about: str) -> str:
    chance = f"chance {number_text(model.doubtful[about])}"
    if about in model.groups:
        node = model.group(about)
        relation = _RELATION_WORDS[node.relation or ""]
        return (f"Must there be an object ({about}) {relation} "
                f"{_who(model, node.anchor or '')}, or was that chance ({chance})?")
    constraint = model.constraint(about)
    legend = "; ".join(f"{g}: {_who(model, g)}" for g in constraint.groups)
    return f"{_asked(constraint.sentence())} ({legend}), or was that chance ({chance})?"


def _grouping_text(assignment: Mapping[str, str]) -> str:
    return ", ".join(f"{group} -> {obj}" for group, obj in assignment.items())


# ------------------------------------------------------------------------- counting


def _count(model: TaskModel, scene: Scene) -> int:
    from .reproduce.solving import enumerate_groupings

    return len(enumerate_groupings(model, scene, limit=COUNT_LIMIT))


def _demonstration_scenes(demonstrations: DemonstrationSet) -> list[Scene]:
    return [keyframe_scene(demonstrations, i, 0)
            for i in range(len(demonstrations.demonstrations))]


def _from_demonstrations(model: TaskModel, demonstrations: DemonstrationSet) -> list[Question]:
    scenes = _demonstration_scenes(demonstrations)
    base = [_count(model, scene) for scene in scenes]
    order = _ranks(model)
    found = []
    for about in order:
        relaxed = without(model, [about])
        impact = sum(_count(relaxed, scene) - b for scene, b in zip(scenes, base))
        found.append(Question(about=about, sentence=_sentence(model, about),
                              chance=model.doubtful[about], impact=impact))
    return sorted(found, key=lambda q: (-q.impact, -q.chance, order[q.about]))


# --------------------------------------------------------------------- the readings


@dataclass(frozen=True)
class _Judged:
    """A grouping of the loosest reading, the doubts it needs dropped, and the sets of
    doubtful groups (none of them needed alone) that refuse it only when all are kept."""

    assignment: dict[str, str]
    needs: tuple[str, ...]
    together: tuple[tuple[str, ...], ...] = ()


def _meets(model: TaskModel, scene: Scene, chosen: Mapping[str, int],
           constraints: Sequence[Constraint]) -> bool:
    return all(c.holds(scene, tuple(chosen[g] for g in c.groups), model.config)
               for c in constraints)


@dataclass(frozen=True)
class _Doubts:
    """The open doubts of a model on one scene, with what judging a grouping of the loosest
    reading by them needs, gathered once: the objects each dropped situational group could
    take by its own sure domains, its constraints to the grouping's groups (sure, and
    doubtful: its own doubts, askable once the group is settled), and the constraints
    between dropped groups (judged in :meth:`_together`)."""

    model: TaskModel
    scene: Scene
    order: tuple[str, ...]
    candidates: Mapping[str, list[int]]
    ties: Mapping[str, list[Constraint]]
    own: Mapping[str, list[Constraint]]
    joint: tuple[Constraint, ...]
    rank: Mapping[str, int]

    @classmethod
    def of(cls, model: TaskModel, scene: Scene, groups: Sequence[str]) -> _Doubts:
        order = tuple(open_doubts(model))
        dropped = {about for about in order if about in model.groups}
        constraints = list(model.constraints())
        doubtful = model.doubtful
        candidates = {g: [obj for obj in range(scene.n_objects)
                          if all(c.holds(scene, (obj,), model.config)
                                 for c in constraints if c.groups == (g,)
                                 and c.id not in doubtful)]
                      for g in sorted(dropped)}
        touching = {g: [c for c in constraints if g in c.groups
                        and all(other == g or other in groups for other in c.groups)]
                    for g in sorted(dropped)}
        ties = {g: [c for c in found if len(c.groups) > 1 and c.id not in doubtful]
                for g, found in touching.items()}
        own = {g: [c for c in found if c.id in doubtful] for g, found in touching.items()}
        joint = tuple(c for c in constraints if len(set(c.groups) & dropped) > 1
                      and set(c.groups) <= dropped | set(groups))
        return cls(model, scene, order, candidates, ties, own, joint, _ranks(model))

    def _fewest_own(self, group: str, assignment: Mapping[str, int],
                    fitting: list[int]) -> tuple[tuple[str, ...], list[int]]:
        """Of the objects ``fitting`` a doubtful group by its sure constraints, those its
        own doubts refuse fewest, with those doubts (model order): the grouping needs them
        dropped, not the group, when the group's object is there but one of its domains
        or edges was chance (a mate in the box of another shape than the demonstrations')."""
        rank = self.rank
        refusing = {obj: tuple(sorted((c.id for c in self.own[group]
                                       if not _meets(self.model, self.scene,
                                                     {**assignment, group: obj}, [c])),
                                      key=rank.__getitem__))
                    for obj in fitting}
        fewest = min(refusing.values(), key=lambda ids: (len(ids), [rank[i] for i in ids]))
        return fewest, [obj for obj in fitting if set(refusing[obj]) <= set(fewest)]

    def judge(self, assignment: Mapping[str, int]
              ) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
        """The doubts the grouping needs dropped, and the sets of dropped groups, each
        possible alone, that refuse it together."""
        model, scene = self.model, self.scene
        needs: list[str] = []
        possible: dict[str, list[int]] = {}
        for about in self.order:
            if about in self.candidates:
                fitting = [obj for obj in self.candidates[about]
                           if _meets(model, scene, {**assignment, about: obj}, self.ties[about])]
                own, kept = self._fewest_own(about, assignment, fitting) if fitting else ((), [])
                if not fitting or len(own) > 1:
                    needs.append(about)  # no object, or only by two of its own doubts
                else:
                    possible[about] = kept
                    needs.extend(own)
                continue
            constraint = model.constraint(about)
            if not constraint.holds(scene, tuple(assignment[g] for g in constraint.groups),
                                    model.config):
                needs.append(about)
        return tuple(needs), self._together(assignment, possible)

    def _together(self, assignment: Mapping[str, int],
                  fitting: Mapping[str, list[int]]) -> tuple[tuple[str, ...], ...]:
        """The smallest sets of dropped groups, each possible alone, that no objects can
        take at once (kept together their constraints on one another fail)."""
        refused: list[tuple[str, ...]] = []
        names = sorted(fitting)
        for size in range(2, len(names) + 1):
            for kept in combinations(names, size):
                if any(set(r) <= set(kept) for r in refused):
                    continue
                constraints = [c for c in self.joint if len(set(c.groups) & set(kept)) > 1
                               and set(c.groups) <= set(kept) | set(assignment)]
                if constraints and not any(
                        _meets(self.model, self.scene,
                               {**assignment, **dict(zip(kept, objects))}, constraints)
                        for objects in product(*(fitting[g] for g in kept))):
                    refused.append(kept)
        return tuple(refused)


def _judged(model: TaskModel, scene: Scene, limit: int) -> tuple[list[_Judged], bool]:
    """Every grouping of the loosest reading (``limit`` at most), with its needs, and
    whether they are all of them."""
    from .reproduce.solving import enumerate_groupings

    loosest = without(model, open_doubts(model))
    found = enumerate_groupings(loosest, scene, limit=limit)
    groups = loosest.object_groups
    doubts = _Doubts.of(model, scene, groups)
    judged = []
    for row in found.indices():
        indices = dict(zip(groups, (int(i) for i in row)))
        needs, together = doubts.judge(indices)
        judged.append(_Judged({g: scene.object_ids[i] for g, i in indices.items()},
                              needs, together))
    return judged, found.complete


def _refusal(model: TaskModel, about: str) -> str:
    """What a doubt demands, in words, with its chance."""
    if about in model.groups:
        node = model.group(about)
        demand = (f"there must be an object ({about}) {_RELATION_WORDS[node.relation or '']} "
                  f"{node.anchor}'s object")
    else:
        demand = model.constraint(about).sentence()
    return f"{demand} (chance {number_text(model.doubtful[about])})"


def _refused_together(model: TaskModel) -> list[frozenset[str]]:
    """The sets of doubts of which, the teacher's no to a grouping they alone refused says,
    one at least matters. A grouping that needs all of one of them dropped would contradict
    that no: it is not shown."""
    return [frozenset((entry["about"], *entry["also"])) for entry in model.answers
            if entry.get("also") and entry["answer"] == "no"]


def _scene_question(model: TaskModel, needs: tuple[str, ...],
                    groupings: Sequence[_Judged]) -> Question:
    shown = groupings[0].assignment
    if len(needs) == 1:
        why = f"Only one learned constraint refuses it: {_refusal(model, needs[0])}"
    else:
        why = (f"{len(needs)} learned constraints refuse it, each of which could be chance: "
               + "; ".join(_refusal(model, about) for about in needs)
               + ". Yes drops them all; no keeps them")
    return Question(about=needs[0], sentence=f"Would this grouping also do: "
                    f"{_grouping_text(shown)}? {why}", chance=model.doubtful[needs[0]],
                    impact=len(groupings), grouping=shown, also=needs[1:])


def _from_scene(model: TaskModel, scene: Scene) -> list[Question]:
    """One question per set of doubts that refuses some grouping on the scene (and nothing
    else refuses), about its first grouping: those one doubt refuses first."""
    judged, _ = _judged(model, scene, COUNT_LIMIT)
    refused = _refused_together(model)
    by_needs: dict[tuple[str, ...], list[_Judged]] = {}
    for grouping in judged:
        # a set of groups refusing only together: a yes could not say which to drop
        if grouping.needs and not grouping.together \
                and not any(earlier <= set(grouping.needs) for earlier in refused):
            by_needs.setdefault(grouping.needs, []).append(grouping)
    order = _ranks(model)
    found = [_scene_question(model, needs, groupings) for needs, groupings in by_needs.items()]
    return sorted(found, key=lambda q: (len(q.abouts), -q.impact, [order[a] for a in q.abouts]))


def questions(model: TaskModel, demonstrations: DemonstrationSet | None = None, *,
              scene: Scene | None = None) -> list[Question]:
    """The questions to ask the teacher, most telling first.

    Parameters
    ----------
    model
        A learned model (its ``doubtful`` list says what chance could have shown).
    demonstrations
        The demonstrations it was learned from: the questions are then about its doubtful
        constraints, ranked by ``impact``, the groupings dropping each alone would add on
        the demonstrations' first scenes (then by chance).
    scene
        Instead: a scene, asking "Would this grouping also do?" about groupings that only
        doubts reject there: first those one doubt alone rejects, ranked by how many of the
        scene's groupings it rejects, then those several reject together (``also``), fewest
        first. A grouping that needs dropped all of a set of doubts the teacher refused
        together before is not shown (one of them at least matters).
        With neither: every open doubt, likeliest chance first (``impact`` 0: unknown).

    Returns
    -------
    list of Question
        Answer one with ``model.answered(question, yes)`` and ask again: the ranking
        depends on what is already settled. Empty when nothing is doubtful (or, for a
        scene, when every reading accepts the same groupings there).
    """
    if demonstrations is not None and scene is not None:
        raise KfsemError("questions() asks about the demonstrations or about a scene: give "
                         "questions(model, demonstrations) or questions(model, scene=scene)")
    if scene is not None:
        return _from_scene(model, scene)
    if demonstrations is not None:
        return _from_demonstrations(model, demonstrations)
    order = _ranks(model)
    return sorted((Question(about=about, sentence=_sentence(model, about),
                            chance=model.doubtful[about]) for about in order),
                  key=lambda q: (-q.chance, order[q.about]))


def _accepting(free: int, together: Sequence[tuple[str, ...]]) -> int:
    """Of the 2^free readings of the doubts a grouping does not need dropped, those that
    keep no set in ``together`` whole (inclusion-exclusion over the sets)."""
    count = 0
    for size in range(len(together) + 1):
        for sets in combinations(together, size):
            kept = set().union(*sets)
            count += (-1) ** size * 2 ** (free - len(kept))
    return count


def _plausibility(grouping: _Judged, matter: int) -> Plausibility:
    free = matter - len(grouping.needs)
    return Plausibility(accepting=_accepting(free, grouping.together), readings=2 ** matter,
                        needs=grouping.needs, together=grouping.together)


def _matter(judged: Sequence[_Judged]) -> int:
    """How many doubts some grouping on the scene needs dropped, alone or with others."""
    return len({about for grouping in judged
                for about in (*grouping.needs, *(g for kept in grouping.together for g in kept))})


def plausible_groupings(model: TaskModel, scene: Scene, *,
                        limit: int | None = None) -> list[Solution]:
    """Every grouping some reading of the demonstrations accepts, with its plausibility,
    most plausible first (then as :func:`~kfsem_csp.enumerate_groupings` orders them);
    the learned model's own groupings are those every reading accepts. ``limit``: of the
    loosest reading's groupings, judge this many at most (default 1,000)."""
    judged, _ = _judged(model, scene, COUNT_LIMIT if limit is None else limit)
    matter = _matter(judged)
    loosest = without(model, open_doubts(model))
    solutions = {tuple(s.assignment.items()): s for s in _solutions(loosest, scene, judged)}
    plausibility = [_plausibility(grouping, matter) for grouping in judged]
    ranked = sorted(range(len(judged)), key=lambda k: -plausibility[k].accepting)
    return [replace(solutions[tuple(judged[k].assignment.items())],
                    plausibility=plausibility[k]) for k in ranked]


def _solutions(model: TaskModel, scene: Scene, judged: Sequence[_Judged]) -> Iterator[Solution]:
    from .results import TargetMaker

    maker = TargetMaker(model, scene)
    rows = np.array([[scene.index_of(g.assignment[name]) for name in model.object_groups]
                     for g in judged], dtype=np.int64).reshape(len(judged),
                                                               len(model.object_groups))
    maker.prepare(rows)
    yield from maker.solutions_of_rows(rows)


def with_plausibility(model: TaskModel, scene: Scene, solution: Solution, *,
                      plausible: Sequence[Solution] | None = None) -> Solution:
    """``solution`` (a grouping the learned model accepts, or none) with its plausibility:
    every reading that matters on this scene accepts a grouping of the learned model.
    ``plausible``: the scene's :func:`plausible_groupings`, when at hand (they count the
    readings already)."""
    if not solution.feasible:
        return solution
    if plausible and plausible[0].plausibility is not None:
        readings = plausible[0].plausibility.readings
        return replace(solution, plausibility=Plausibility(readings, readings))
    judged, _ = _judged(model, scene, COUNT_LIMIT)
    return replace(solution, plausibility=_plausibility(_Judged({}, ()), _matter(judged)))
