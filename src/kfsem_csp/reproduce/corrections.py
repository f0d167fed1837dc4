"""What would make a failed scene work: the fewest learned constraints to relax.

A correction set is a set of learned constraints whose relaxation leaves a grouping; a
minimal one has no proper subset that does. CP-SAT finds one by maximising the weighted
number of satisfied guard literals in one solve (the OR-Tools maintainers' recipe for
"which constraints to drop", google/or-tools#973), over domains no constraint has cut (a
relaxed constraint must not have pruned anything). Further correction sets come in
order of weight, each found after blocking the earlier ones (at least one of each earlier
set's constraints must hold), so each is minimal and none contains another.

Identity constraints (same object, different objects) are not relaxed: they record that
the demonstrations used one object, or several, and relaxing them would let a robot place
a cube on itself. A scene whose failure only they explain has no correction.

The grouping a correction gives is the first grouping, in the documented order, of the
model with that set relaxed (:func:`~kfsem_csp.solve` of the relaxed model), so the
answer is the same on every machine.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from ortools.sat.python import cp_model

from ..deadline import Deadline, TimeLimitReached
from ..errors import KfsemError
from ..model.constraints import Constraint, PairConstraint
from ..model.task_model import TaskModel
from ..records import Scene
from .compiler import compile_problem, selecting_constraints
from .encoding import encode
from .masks import MaskCache
from .results import Correction, Corrections, SolveStatus, TargetMaker
from .search import check_limit, new_solver, search

__all__ = ["corrections"]


def _relaxable(constraint: Constraint) -> bool:
    return not (isinstance(constraint, PairConstraint) and not constraint.searched_for_cores)


def _weight_of(constraint: Constraint, weights: Mapping[str, float] | Callable | None) -> int:
    """An integer weight (CP-SAT objectives are integral): default 1 per constraint."""
    if weights is None:
        return 1
    value = weights(constraint) if callable(weights) else weights.get(constraint.id, 1)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise KfsemError(f"the weight of '{constraint.id}' is {value!r}; give a positive number")
    return max(1, round(value * 1000))  # milli-units: weights keep three decimals


def corrections(model: TaskModel, scene: Scene, *, limit: int = 1,
                weights: Mapping[str, float] | Callable[[Constraint], float] | None = None,
                time_limit: float | None = None) -> Corrections:
    """The fewest learned constraints to relax so that ``scene`` has a grouping.

    Parameters
    ----------
    limit
        How many minimal correction sets to find (the lightest first).
    weights
        Constraint id -> how much relaxing it costs (default 1 each), or a function of
        the constraint; a correction minimises the total.
    time_limit
        Seconds for the whole call.

    Returns
    -------
    Corrections
        With, per correction, the relaxed constraints and the first grouping (with its
        targets) of the model without them.
    """
    check_limit(limit)
    deadline = Deadline(time_limit)
    masks = MaskCache(model, scene)
    try:
        first = compile_problem(model, scene, masks=masks, deadline=deadline)
        if search(first, limit=1, deadline=deadline)[1] is SolveStatus.FEASIBLE:
            return Corrections(SolveStatus.FEASIBLE, needed=False)
        return _find(model, scene, masks, deadline, limit, weights)
    except TimeLimitReached:
        return Corrections(SolveStatus.UNKNOWN, complete=False)


def _find(model: TaskModel, scene: Scene, masks: MaskCache, deadline: Deadline, limit: int,
          weights) -> Corrections:
    constraints = selecting_constraints(model)
    groups = tuple(model.object_groups)
    everything = {g: np.arange(scene.n_objects) for g in groups}  # a relaxed constraint cut nothing
    problem = encode(groups, constraints, everything, masks, deadline)
    guards = {g.constraint.id: g.literal for g in problem.guards}
    fixed = [guards[c.id] for c in constraints if not _relaxable(c)]
    soft = [(c, guards[c.id], _weight_of(c, weights)) for c in constraints if _relaxable(c)]
    cp = problem.cp_model.clone()
    for literal in fixed:
        cp.add_bool_or([literal])
    cp.maximize(sum(w * literal for _, literal, w in soft))
    found: list[Correction] = []
    while len(found) < limit:
        solver = new_solver(deadline)
        status = solver.solve(cp)
        if status == cp_model.UNKNOWN:
            raise TimeLimitReached
        if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            break  # no (further) relaxation gives a grouping
        if status == cp_model.FEASIBLE:  # stopped by the time limit before proving optimality
            raise TimeLimitReached
        dropped = [c for c, literal, _ in soft if not solver.boolean_value(literal)]
        found.append(_correction(model, scene, masks, deadline, dropped))
        cp.add_bool_or([guards[c.id] for c in dropped])  # never this set, nor a superset
    if not found:
        return Corrections(SolveStatus.INFEASIBLE)
    return Corrections(SolveStatus.FEASIBLE, tuple(found), complete=True)


def _correction(model: TaskModel, scene: Scene, masks: MaskCache, deadline: Deadline,
                dropped: list[Constraint]) -> Correction:
    """The correction relaxing ``dropped``, with the first grouping of what is left."""
    kept = {c.id for c in model.constraints()} - {c.id for c in dropped}
    problem = compile_problem(model, scene, only=kept, masks=masks, deadline=deadline)
    rows, status = search(problem, limit=1, deadline=deadline)
    if status is not SolveStatus.FEASIBLE:  # the optimum said it has one: CP-SAT disagrees
        raise RuntimeError("a correction left no grouping; please report this")
    return Correction(tuple(dropped), TargetMaker(model, scene).solution(rows[0]))
