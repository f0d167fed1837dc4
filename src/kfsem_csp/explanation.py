"""Stage 8b: why no grouping exists, as a minimal core turned into sentences.

1. The compiled problem is solved with every guard literal as an assumption;
   CP-SAT's core (``sufficient_assumptions_for_infeasibility``) is kept to
   assumption literals only (google/or-tools#5141: presolve may add others).
2. That first core is shrunk to a minimal one by QuickXplain (Junker 2004)
   over the core plus every attribute and relation constraint, ordered most
   informative first (unary domains, relations, equalities, linear relations,
   identity). A scene can have many minimal cores; this finds the one that
   explains the failure with attributes and relations wherever it can ("the
   only object on the plate is not a sphere" rather than "three groups cannot
   share two objects").
3. Each subset QuickXplain asks about is checked by compiling just those
   constraints (masks shared, :class:`~kfsem_csp.compiler.MaskCache`): the
   compiler's arc consistency settles most subsets without a solve. The
   final core is compiled and solved once more to confirm it is infeasible
   (google/or-tools#2649: a reported core has been satisfiable). Minimal:
   dropping any one member makes the scene feasible.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ortools.sat.python import cp_model

from .compiler import CompiledProblem, MaskCache, compile_problem, selecting_constraints
from .describe import describe_constraint
from .records import Scene
from .search import SolveStatus, search
from .taskmodel import Constraint, TaskModel

__all__ = ["Candidate", "Explanation", "explain", "minimal_core"]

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


def _first_core(problem: CompiledProblem) -> set[str] | None:
    """CP-SAT's core with every literal assumed; ``None`` when feasible."""
    if any(problem.candidates[g].size == 0 for g in problem.groups):
        return set()  # propagation left a group no object: no solve, no core to seed from
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = 0
    model = problem.cp_model
    model.clear_assumptions()
    model.add_assumptions(problem.literals)
    status = solver.solve(model)
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None
    if status != cp_model.INFEASIBLE:
        raise RuntimeError(f"CP-SAT ended with {solver.status_name(status)} while explaining; "
                           "please report this as a bug")
    by_index = {g.literal.index: g.constraint.id for g in problem.guards}
    return {by_index[i] for i in solver.sufficient_assumptions_for_infeasibility()
            if i in by_index}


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


def minimal_core(model: TaskModel, scene: Scene, masks: MaskCache | None = None,
                 ) -> list[Constraint] | None:
    """A minimal set of constraints no grouping meets, in model order; ``None`` if feasible."""
    masks = masks or MaskCache(model, scene)
    problem = compile_problem(model, scene, masks=masks)
    seed = _first_core(problem)
    if seed is None:
        return None
    by_id = {g.constraint.id: g.constraint for g in problem.guards}
    order = list(by_id)
    universe = sorted((i for i in order if i in seed or by_id[i].kind in _SEARCHED),
                      key=lambda i: (-_INFORMATIVE[by_id[i].kind], order.index(i)))

    def consistent(ids: list[str]) -> bool:
        sub = compile_problem(model, scene, only=set(ids), masks=masks)
        return search(sub, limit=1)[1] is not SolveStatus.INFEASIBLE  # empty domains: no solve

    if consistent(universe):  # the seed holds only identity constraints outside it
        universe = sorted(order, key=lambda i: (-_INFORMATIVE[by_id[i].kind], order.index(i)))
    core = set(_quickxplain(consistent, [], [], universe))
    confirm = compile_problem(model, scene, only=core)
    if search(confirm, limit=1)[1] is not SolveStatus.INFEASIBLE:
        raise RuntimeError("a minimal core did not re-solve as infeasible; please report this")
    return [by_id[i] for i in order if i in core]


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
        partners = everything[masks.pair(constraint, [obj], everything)[0]]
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
        return not masks.pair(constraint, [obj], other).any()
    return not masks.pair(constraint, other, [obj]).any()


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
    masks = MaskCache(model, scene)  # checks the arguments' types first
    groups = tuple(model.object_groups)
    if not groups:
        return Explanation()
    if scene.n_objects == 0:
        return Explanation(reasons=(f"The scene has no objects, but the task needs one for each "
                                    f"of {', '.join(groups)}.",))
    core = minimal_core(model, scene, masks)
    if core is None:
        return Explanation()
    return Explanation(reasons=tuple(_sentences(core, groups, masks)), core=tuple(core),
                       closest=_closest(selecting_constraints(model), core, groups, masks))
