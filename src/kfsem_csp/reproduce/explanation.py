"""Stage 8b: why no grouping exists, as a minimal core turned into sentences.

1. The first core: the problem is compiled once, its domains cut by arc
   consistency. When that leaves a group no object, the constraints that cut
   the domains are the first core. Otherwise the problem is solved with every
   guard literal as an assumption; CP-SAT's core
   (``sufficient_assumptions_for_infeasibility``), kept to assumption
   literals only (google/or-tools#5141: presolve may add others), together
   with the constraints that cut the domains, is.
2. That first core is shrunk to a minimal one by QuickXplain (Junker 2004)
   over the core plus every attribute and relation constraint, ordered most
   informative first (unary domains, relations, equalities, linear relations,
   identity). A scene can have many minimal cores; this finds the one that
   explains the failure with attributes and relations wherever it can ("the
   only object on the plate is not a sphere" rather than "three groups cannot
   share two objects").
3. Each subset QuickXplain asks about is first checked by arc consistency
   over just those constraints (masks shared,
   :class:`~kfsem_csp.reproduce.compiler.MaskCache`), which settles most subsets with no
   CP-SAT model at all; only the others are compiled and solved. The final
   core is checked once more the same way to confirm it is infeasible
   (google/or-tools#2649: a reported core has been satisfiable). Minimal:
   dropping any one member makes the scene feasible.

A time limit covers all of it. When it runs out after the first core, that
core is returned marked ``minimal=False`` (it is a true reason, perhaps with
members to spare); when it runs out before, the status is ``UNKNOWN``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ortools.sat.python import cp_model

from ..deadline import Deadline, TimeLimitReached
from ..model.describe import describe_constraint
from ..model.task_model import Constraint, TaskModel
from ..records import Scene
from ..reproduce.compiler import (
    CompiledProblem,
    MaskCache,
    compile_problem,
    encode,
    propagate,
    selecting_constraints,
)
from ..reproduce.search import SolveStatus, search

__all__ = ["Candidate", "Explanation", "explain", "explain_within", "minimal_core"]

#: Cores prefer the more informative kinds of constraint (higher first).
_INFORMATIVE = {"unary": 5, "relation": 4, "equal": 3, "linear": 2, "same_object": 1,
                "distinct_object": 0}
#: Kinds QuickXplain always considers; identity constraints only when CP-SAT's core has them.
_SEARCHED = {"unary", "relation", "equal", "linear"}
_SHOWN = 6  # objects listed per group in a sentence


@dataclass(frozen=True)
class Candidate:
    """An object that came close to being chosen for a group, and what rejected it."""

    object_id: str
    rejected_by: tuple[str, ...]  # constraint ids
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"object": self.object_id, "rejected_by": list(self.rejected_by),
                "reason": self.reason}


@dataclass(frozen=True)
class Explanation:
    """Why a scene has no grouping.

    ``status`` is ``INFEASIBLE`` when it explains a failure, ``FEASIBLE`` when
    a grouping exists (nothing to explain: no reasons, no core), ``UNKNOWN``
    when the time limit came before any reason was found. ``minimal`` is
    false when the time limit cut the shrinking of ``core`` short: every
    reason is true, but some may be spare.
    """

    status: SolveStatus
    reasons: tuple[str, ...] = ()
    core: tuple[Constraint, ...] = ()
    closest: dict[str, tuple[Candidate, ...]] = field(default_factory=dict)
    minimal: bool = True

    @property
    def empty(self) -> bool:
        return self.status is SolveStatus.FEASIBLE

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status.value, "minimal": self.minimal,
                "reasons": list(self.reasons),
                "core": [{"id": c.id, "kind": c.kind, "groups": list(c.groups),
                          "sentence": describe_constraint(c)} for c in self.core],
                "closest": {g: [c.to_dict() for c in cands] for g, cands in self.closest.items()}}


def _first_core(problem: CompiledProblem, deadline: Deadline) -> set[str] | None:
    """A first infeasible set of constraint ids; ``None`` when the problem is feasible.

    When arc consistency alone left a group no object, the constraints that
    pruned are such a set. Otherwise CP-SAT solves the compiled problem with
    every literal as an assumption; its core, with the constraints that cut
    the domains it was solved over, is.
    """
    if any(problem.candidates[g].size == 0 for g in problem.groups):
        return set(problem.pruned_by)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = 0
    remaining = deadline.remaining()
    if remaining is not None:
        if remaining <= 0:
            raise TimeLimitReached
        solver.parameters.max_time_in_seconds = remaining
    assumed = problem.cp_model.clone()  # the compiled problem stays as it was
    assumed.add_assumptions(problem.literals)
    status = solver.solve(assumed)
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None
    if status == cp_model.UNKNOWN:
        raise TimeLimitReached
    if status != cp_model.INFEASIBLE:
        raise RuntimeError(f"CP-SAT ended with {solver.status_name(status)} while explaining; "
                           "please report this as a bug")
    by_index = {g.literal.index: g.constraint.id for g in problem.guards}
    core = {by_index[i] for i in solver.sufficient_assumptions_for_infeasibility()
            if i in by_index}
    return core | problem.pruned_by


def _quickxplain(consistent, background: list[str], delta: list[str],
                 constraints: list[str]) -> list[str]:
    """Junker's QuickXplain: the minimal conflict preferring earlier ``constraints``."""
    if delta and not consistent(background):
        return []
    if len(constraints) == 1:
        return list(constraints)
    half = len(constraints) // 2
    first, second = constraints[:half], constraints[half:]
    later = _quickxplain(consistent, background + first, first, second)
    earlier = _quickxplain(consistent, background + later, later, first)
    return earlier + later


def _consistency(model: TaskModel, scene: Scene, masks: MaskCache,
                 deadline: Deadline) -> Callable[[list[str]], bool]:
    """Whether a subset of constraints admits a grouping: arc consistency, then CP-SAT."""
    by_id = {c.id: c for c in selecting_constraints(model)}
    groups = tuple(model.object_groups)

    def consistent(ids: list[str]) -> bool:
        subset = [by_id[i] for i in ids]
        candidates, _ = propagate(groups, subset, masks, deadline)
        if any(v.size == 0 for v in candidates.values()):
            return False
        problem = encode(groups, subset, candidates, masks, deadline)
        status = search(problem, limit=1, deadline=deadline)[1]
        if status is SolveStatus.UNKNOWN:
            raise TimeLimitReached
        return status is SolveStatus.FEASIBLE

    return consistent


def minimal_core(model: TaskModel, scene: Scene, masks: MaskCache | None = None,
                 deadline: Deadline | None = None, problem: CompiledProblem | None = None
                 ) -> tuple[list[Constraint], bool] | None:
    """A set of constraints no grouping meets, in model order, and whether it is minimal.

    ``None`` when a grouping exists. The set is minimal (dropping any member
    makes the scene feasible) unless the deadline passed while shrinking it.
    ``problem``: the scene already compiled with every constraint (as
    :func:`~kfsem_csp.solve` has it), so that it is not compiled twice.

    Raises
    ------
    TimeLimitReached
        When the deadline passes before any infeasible set is known.
    """
    masks = masks or MaskCache(model, scene)
    deadline = deadline or Deadline()
    problem = problem or compile_problem(model, scene, masks=masks, deadline=deadline)
    seed = _first_core(problem, deadline)
    if seed is None:
        return None
    by_id = {c.id: c for c in selecting_constraints(model)}
    order = list(by_id)
    universe = sorted((i for i in order if i in seed or by_id[i].kind in _SEARCHED),
                      key=lambda i: (-_INFORMATIVE[by_id[i].kind], order.index(i)))
    consistent = _consistency(model, scene, masks, deadline)
    try:
        if consistent(universe):  # the seed holds only identity constraints outside it
            universe = sorted(order, key=lambda i: (-_INFORMATIVE[by_id[i].kind],
                                                    order.index(i)))
        core = set(_quickxplain(consistent, [], [], universe))
        if consistent(sorted(core, key=order.index)):
            raise RuntimeError("a minimal core did not re-solve as infeasible; "
                               "please report this")
    except TimeLimitReached:
        return [by_id[i] for i in order if i in seed], False
    return [by_id[i] for i in order if i in core], True


def _label(columns, index: int, attributes: list[str]) -> str:
    scene = columns.scene
    present = (scene.attributes[a][index] for a in attributes if a in scene.attributes)
    values = [str(v) for v in present if v is not None]
    return f"{scene.object_ids[index]} ({', '.join(values)})" if values else scene.object_ids[index]


def _listing(columns, indices: np.ndarray, attributes: list[str]) -> str:
    labels = [_label(columns, int(i), attributes) for i in indices[:_SHOWN]]
    if indices.size > _SHOWN:
        labels.append(f"{indices.size - _SHOWN} more")
    return ", ".join(labels)


def _group_phrase(group: str, unary: list[Constraint], indices: np.ndarray, columns,
                  attributes: list[str]) -> str:
    condition = " and ".join(describe_constraint(c).split(" must have ", 1)[1] for c in unary)
    who = f"{group} (with {condition})" if condition else group
    if indices.size == 0:
        return f"no object can be {who}"
    if indices.size == 1:
        return f"the only object that can be {who} is {_listing(columns, indices, attributes)}"
    return f"{who} can be {_listing(columns, indices, attributes)}"


def _unary_by_group(constraints: list[Constraint], groups) -> dict[str, list[Constraint]]:
    return {g: [c for c in constraints if c.kind == "unary" and c.groups[0] == g] for g in groups}


def _allowed(unary: dict[str, list[Constraint]], masks: MaskCache) -> dict[str, np.ndarray]:
    n = masks.columns.scene.n_objects
    return {g: np.flatnonzero(np.logical_and.reduce([masks.unary(c) for c in cs]
                                                    or [np.ones(n, dtype=bool)]))
            for g, cs in unary.items()}


def _sentences(core: list[Constraint], groups, masks: MaskCache) -> list[str]:
    columns = masks.columns
    unary = _unary_by_group(core, groups)
    allowed = _allowed(unary, masks)
    sentences = []
    for constraint in core:
        if constraint.kind == "unary":
            group = constraint.groups[0]
            if not masks.unary(constraint).any():
                attribute = constraint.data["attribute"]
                present = sorted({str(v) for v in columns.scene.attributes.get(attribute, ())
                                  if v is not None})
                seen = f" (the scene has {', '.join(present)})" if present else ""
                sentences.append(f"{describe_constraint(constraint)}, and no object in the "
                                 f"scene does{seen}.")
            elif len(unary[group]) == len(core):  # only unary constraints on one group
                sentences.append(f"{describe_constraint(constraint)}.")
            continue
        if "attribute" in constraint.data:
            shown = {g: [constraint.data["attribute"]] for g in constraint.groups}
        else:
            shown = {g: [c.data["attribute"] for c in unary[g]] for g in constraint.groups}
        parts = [_group_phrase(g, unary[g], allowed[g], columns, shown[g])
                 for g in constraint.groups]
        sentence = f"{describe_constraint(constraint)}; {parts[0]}, and {parts[1]}"
        if constraint.kind == "relation":
            sentence += _partners(constraint, allowed, masks, shown)
        sentences.append(sentence + ".")
    return sentences or [f"{describe_constraint(c)}." for c in core]


def _partners(constraint: Constraint, allowed: dict[str, np.ndarray], masks: MaskCache,
              shown: dict[str, list[str]]) -> str:
    """What actually stands in the relation to the first group's possible objects."""
    a, b = constraint.groups
    form = {"on": "{} is on or in {}", "next_to": "next to {}: {}", "has": "on or in {}: {}"}[
        constraint.data["relation"]]
    clauses = []
    everything = np.arange(masks.columns.scene.n_objects)
    for obj in allowed[a][:3]:
        partners = everything[masks.pair(constraint, np.array([obj]), everything)[0]]
        listed = _listing(masks.columns, partners, shown[b]) if partners.size else "nothing"
        clauses.append(form.format(masks.columns.scene.object_ids[int(obj)], listed))
    return f" ({'; '.join(clauses)})" if clauses else ""


def _pair_rejects(constraint: Constraint, group: str, obj: int, allowed: dict[str, np.ndarray],
                  masks: MaskCache) -> bool:
    """Does a pairwise constraint leave ``obj`` in ``group`` no partner at all?"""
    a, b = constraint.groups
    other = allowed[b if group == a else a]
    if constraint.kind == "same_object":
        return obj not in other
    if constraint.kind == "distinct_object":
        return other.size == 1 and other[0] == obj
    if group == a:
        return not masks.pair(constraint, np.array([obj]), other).any()
    return not masks.pair(constraint, other, np.array([obj])).any()


def _closest(constraints: list[Constraint], core: list[Constraint], groups, masks: MaskCache,
             per_group: int = 3) -> dict[str, tuple[Candidate, ...]]:
    """Per group, the objects failing fewest unary constraints, and what rejects each."""
    n = masks.columns.scene.n_objects
    unary = _unary_by_group(constraints, groups)
    allowed = _allowed(unary, masks)
    pairwise = [c for c in constraints if c.kind != "unary"]
    core_ids = tuple(c.id for c in core)
    closest = {}
    for group in groups:
        failures = np.zeros(n, dtype=np.int64)
        for c in unary[group]:
            failures += ~masks.unary(c)
        candidates = []
        for obj in np.lexsort((np.arange(n), failures))[:per_group]:
            obj = int(obj)
            failed = [c for c in unary[group] if not masks.unary(c)[obj]] or [
                c for c in pairwise if group in c.groups
                and _pair_rejects(c, group, obj, allowed, masks)]
            if failed:
                candidates.append(Candidate(masks.columns.scene.object_ids[obj],
                                            tuple(c.id for c in failed),
                                            "; ".join(describe_constraint(c) for c in failed)))
            else:
                candidates.append(Candidate(masks.columns.scene.object_ids[obj], core_ids,
                                            "it fits every constraint alone, but no complete "
                                            "grouping uses it"))
        closest[group] = tuple(candidates)
    return closest


def explain(model: TaskModel, scene: Scene, *, time_limit: float | None = None) -> Explanation:
    """Explain why ``scene`` has no grouping for ``model``.

    Parameters
    ----------
    time_limit
        Seconds for the whole call, set-up included. When it runs out, the
        explanation found so far is returned: a true but perhaps not minimal
        core (``minimal=False``), or status ``UNKNOWN`` when none was found yet.

    Returns
    -------
    Explanation
        ``reasons``: sentences naming groups, attributes, relations and
        objects; ``core``: the minimal set of model constraints behind them;
        ``closest``: per group, the objects that came closest and the
        constraints that rejected each. Empty (status ``FEASIBLE``) when a
        grouping exists.
    """
    deadline = Deadline(time_limit)
    masks = MaskCache(model, scene)  # checks the arguments' types first
    return explain_within(model, scene, masks, deadline)


_UNEXPLAINED = Explanation(SolveStatus.UNKNOWN, reasons=(
    "The time limit was reached before the failure could be explained; explain it again "
    "with a longer time limit.",))


def explain_within(model: TaskModel, scene: Scene, masks: MaskCache, deadline: Deadline,
                   problem: CompiledProblem | None = None) -> Explanation:
    """:func:`explain` with masks already built for the scene and a running deadline.

    ``problem``: the scene compiled with every constraint, when the caller has it.
    """
    groups = tuple(model.object_groups)
    if not groups:
        return Explanation(SolveStatus.FEASIBLE)
    if scene.n_objects == 0:
        return Explanation(SolveStatus.INFEASIBLE, reasons=(
            f"The scene has no objects, but the task needs one for each of "
            f"{', '.join(groups)}.",))
    try:
        found = minimal_core(model, scene, masks, deadline, problem)
    except TimeLimitReached:
        return _UNEXPLAINED
    if found is None:
        return Explanation(SolveStatus.FEASIBLE)
    core, minimal = found
    closest = {} if deadline.expired() else _closest(selecting_constraints(model), core,
                                                     groups, masks)
    return Explanation(SolveStatus.INFEASIBLE, reasons=tuple(_sentences(core, groups, masks)),
                       core=tuple(core), closest=closest, minimal=minimal)
