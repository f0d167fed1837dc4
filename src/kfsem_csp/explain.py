"""Stage 8b: why no grouping exists, as a minimal core turned into sentences.

Every guarded literal is an assumption. A scene can have many minimal cores;
QuickXplain (Junker 2004) finds the one that prefers the most informative
constraints (unary domains, then relations, equalities, linear relations,
identity), so the explanation speaks of attributes and relations wherever it
can: "the only object on the plate is not a sphere" rather than "three groups
cannot share two objects". It checks subsets only by solving with them as
assumptions, never by trusting a solver core, and the final core is solved
once more to confirm it is infeasible (google/or-tools#2649: a reported core
has been satisfiable). Minimal means that dropping any one member makes the
scene feasible.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ortools.sat.python import cp_model

from .compiler import CompiledProblem, Guard, compile_problem
from .describe import describe_constraint
from .records import Scene
from .taskmodel import Constraint, TaskModel

__all__ = ["Candidate", "Explanation", "explain", "minimal_core"]

#: Cores prefer the more informative kinds of constraint (higher first).
_INFORMATIVE = {"unary": 5, "relation": 4, "equal": 3, "linear": 2, "same_object": 1,
                "distinct_object": 0}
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
    """Why a scene has no grouping; empty (no reasons, no core) when one exists."""

    reasons: tuple[str, ...] = ()
    core: tuple[Constraint, ...] = ()
    closest: dict[str, tuple[Candidate, ...]] = field(default_factory=dict)

    @property
    def empty(self) -> bool:
        return not self.reasons and not self.core

    def to_dict(self) -> dict[str, Any]:
        return {"reasons": list(self.reasons),
                "core": [{"id": c.id, "kind": c.kind, "groups": list(c.groups),
                          "sentence": describe_constraint(c)} for c in self.core],
                "closest": {g: [c.to_dict() for c in cands] for g, cands in self.closest.items()}}


def _diagnosis_solver() -> cp_model.CpSolver:
    solver = cp_model.CpSolver()
    parameters = solver.parameters
    parameters.num_workers = 1
    parameters.random_seed = 0
    parameters.cp_model_probing_level = 0
    parameters.symmetry_level = 0
    parameters.linearization_level = 0
    parameters.max_presolve_iterations = 1
    return solver


def _consistent(problem: CompiledProblem, solver: cp_model.CpSolver, assumed: list[int]) -> bool:
    """Is the scene feasible when exactly the guards ``assumed`` must hold?"""
    model = problem.cp_model
    model.clear_assumptions()
    model.add_assumptions([problem.guards[k].literal for k in assumed])
    status = solver.solve(model)
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return True
    if status != cp_model.INFEASIBLE:
        raise RuntimeError(f"CP-SAT ended with {solver.status_name(status)} while explaining; "
                           "please report this as a bug")
    return False


def _quickxplain(consistent, background: list[int], delta: list[int],
                 constraints: list[int]) -> list[int]:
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


def minimal_core(problem: CompiledProblem) -> list[int] | None:
    """Indices of guards forming a minimal infeasible set; ``None`` when feasible.

    QuickXplain over the guards ordered most informative first (unary domains,
    relations, equalities, linear relations, identity), so that of the many
    minimal cores a scene may have, the one reported explains the failure with
    attributes and relations wherever it can.
    """
    solver = _diagnosis_solver()
    order = sorted(range(len(problem.guards)),
                   key=lambda k: (-_INFORMATIVE[problem.guards[k].constraint.kind], k))

    def consistent(assumed: list[int]) -> bool:
        return _consistent(problem, solver, assumed)

    if consistent(order):
        return None
    core = sorted(_quickxplain(consistent, [], [], order))
    if consistent(core):
        raise RuntimeError("a minimal core did not re-solve as infeasible; please report this")
    return core


def _label(columns, index: int, attributes: list[str]) -> str:
    scene = columns.scene
    values = [str(scene.attributes.get(a, (None,) * scene.n_objects)[index])
              for a in attributes if scene.attributes.get(a, (None,) * scene.n_objects)[index]
              is not None]
    return f"{scene.object_ids[index]} ({', '.join(values)})" if values else scene.object_ids[index]


def _listing(columns, indices: np.ndarray, attributes: list[str]) -> str:
    labels = [_label(columns, int(i), attributes) for i in indices[:_SHOWN]]
    if indices.size > _SHOWN:
        labels.append(f"{indices.size - _SHOWN} more")
    return ", ".join(labels)


def _group_phrase(group: str, unary: list[Guard], indices: np.ndarray, columns,
                  attributes: list[str]) -> str:
    condition = " and ".join(describe_constraint(g.constraint).split(" must have ", 1)[1]
                             for g in unary)
    who = f"{group} (with {condition})" if condition else group
    if indices.size == 0:
        return f"no object can be {who}"
    if indices.size == 1:
        return f"the only object that can be {who} is {_listing(columns, indices, attributes)}"
    return f"{who} can be {_listing(columns, indices, attributes)}"


def _sentences(problem: CompiledProblem, core: list[int]) -> list[str]:
    columns, n = problem.columns, problem.n_objects
    guards = [problem.guards[k] for k in core]
    unary = {g: [x for x in guards if x.constraint.kind == "unary" and x.constraint.groups[0] == g]
             for g in problem.groups}
    allowed = {g: np.flatnonzero(np.logical_and.reduce([x.mask for x in unary[g]] or
                                                       [np.ones(n, dtype=bool)]))
               for g in problem.groups}
    sentences = []
    for guard in guards:
        constraint = guard.constraint
        if constraint.kind == "unary":
            group = constraint.groups[0]
            if not guard.mask.any():
                attribute = constraint.data["attribute"]
                present = sorted({str(v) for v in columns.scene.attributes.get(attribute, ())
                                  if v is not None})
                seen = f" (the scene has {', '.join(present)})" if present else ""
                sentences.append(f"{describe_constraint(constraint)}, and no object in the "
                                 f"scene does{seen}.")
            elif len(unary[group]) == len(guards):  # only unary constraints on one group
                sentences.append(f"{describe_constraint(constraint)}.")
            continue
        if "attribute" in constraint.data:
            shown = {g: [constraint.data["attribute"]] for g in constraint.groups}
        else:
            shown = {g: [x.constraint.data["attribute"] for x in unary[g]]
                     for g in constraint.groups}
        parts = [_group_phrase(g, unary[g], allowed[g], columns, shown[g])
                 for g in constraint.groups]
        sentence = f"{describe_constraint(constraint)}; {parts[0]}, and {parts[1]}"
        if constraint.kind == "relation":
            sentence += _partners(guard, allowed, columns, shown)
        sentences.append(sentence + ".")
    if not sentences:
        sentences = [f"{describe_constraint(g.constraint)}." for g in guards]
    return sentences


def _partners(guard: Guard, allowed: dict[str, np.ndarray], columns,
              shown: dict[str, list[str]]) -> str:
    """What actually stands in the relation to the first group's possible objects."""
    a, b = guard.constraint.groups
    form = {"on": "{} is on or in {}", "next_to": "next to {}: {}", "has": "on or in {}: {}"}[
        guard.constraint.data["relation"]]
    clauses = []
    for obj in allowed[a][:3]:
        partners = np.flatnonzero(guard.mask[obj])
        listed = _listing(columns, partners, shown[b]) if partners.size else "nothing"
        clauses.append(form.format(columns.scene.object_ids[int(obj)], listed))
    return f" ({'; '.join(clauses)})" if clauses else ""


def _pair_rejects(guard: Guard, group: str, obj: int, allowed: dict[str, np.ndarray]) -> bool:
    """Does a pairwise constraint leave ``obj`` in ``group`` no partner at all?"""
    a, b = guard.constraint.groups
    if guard.constraint.kind in ("same_object", "distinct_object"):
        other = allowed[b if group == a else a]
        if guard.constraint.kind == "same_object":
            return obj not in other
        return other.size == 1 and other[0] == obj
    row = guard.mask[obj] if group == a else guard.mask[:, obj]
    other = allowed[b if group == a else a]
    return not row[other].any()


def _closest(problem: CompiledProblem, core: list[int], per_group: int = 3
             ) -> dict[str, tuple[Candidate, ...]]:
    n = problem.n_objects
    unary = {g: [x for x in problem.guards if x.constraint.kind == "unary"
                 and x.constraint.groups[0] == g] for g in problem.groups}
    passes = {g: np.logical_and.reduce([x.mask for x in unary[g]] or [np.ones(n, dtype=bool)])
              for g in problem.groups}
    allowed = {g: np.flatnonzero(passes[g]) for g in problem.groups}
    core_ids = tuple(problem.guards[k].constraint.id for k in core)
    closest = {}
    for group in problem.groups:
        scored = []
        for obj in range(n):
            failed = [x for x in unary[group] if not x.mask[obj]]
            if not failed:
                failed = [x for x in problem.guards if x.constraint.kind != "unary"
                          and group in x.constraint.groups and _pair_rejects(x, group, obj, allowed)]
            scored.append((len([x for x in unary[group] if not x.mask[obj]]), obj, failed))
        scored.sort(key=lambda item: (item[0], item[1]))
        candidates = []
        for _, obj, failed in scored[:per_group]:
            object_id = problem.columns.scene.object_ids[obj]
            if failed:
                ids = tuple(x.constraint.id for x in failed)
                reason = "; ".join(describe_constraint(x.constraint) for x in failed)
            else:
                ids = core_ids
                reason = "it fits every constraint alone, but no complete grouping uses it"
            candidates.append(Candidate(object_id, ids, reason))
        closest[group] = tuple(candidates)
    return closest


def explain(model: TaskModel, scene: Scene) -> Explanation:
    """Explain why ``scene`` has no grouping for ``model``.

    Returns
    -------
    Explanation
        ``reasons``: sentences naming groups, attributes, relations and
        objects; ``core``: the minimal set of model constraints behind them;
        ``closest``: per group, the objects that came closest and the
        constraints that rejected each. Empty when a grouping exists.
    """
    problem = compile_problem(model, scene, full=True)
    if not problem.groups:
        return Explanation()
    if problem.n_objects == 0:
        return Explanation(reasons=(f"The scene has no objects, but the task needs one for each "
                                    f"of {', '.join(problem.groups)}.",))
    core = minimal_core(problem)
    if core is None:
        return Explanation()
    return Explanation(reasons=tuple(_sentences(problem, core)),
                       core=tuple(problem.guards[k].constraint for k in core),
                       closest=_closest(problem, core))
