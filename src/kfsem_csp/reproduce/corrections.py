"""What would make a failed scene work: the fewest learned constraints to relax.

A correction set is a set of learned constraints whose relaxation leaves a grouping; a
minimal one has no proper subset that does. CP-SAT finds one by maximising the weighted
number of satisfied guard literals in one solve (the OR-Tools maintainers' recipe for
"which constraints to drop", google/or-tools#973). Further correction sets come in
order of weight, each found after blocking the earlier ones (at least one of each earlier
set's constraints must hold), so each is minimal and none contains another.

Relaxing a domain must widen it, so domains may not be cut by the constraints that could
be relaxed; over a whole scene that makes a large model. So the sets that keep every
domain are looked for first, over the domains' own objects: while such a set weighs no
more than relaxing the cheapest domain alone, nothing lighter exists. Only then is the
model over every object built.

Identity constraints (same object, different objects) are not relaxed: they record that
the demonstrations used one object, or several, and relaxing them would let a robot place
a cube on itself. A scene whose failure only they explain has no correction.

The grouping a correction gives is the first grouping, in the documented order, of the
model with that set relaxed (:func:`~kfsem_csp.solve` of the relaxed model), so the
answer is the same on every machine.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..deadline import Deadline, TimeLimitReached
from ..errors import KfsemError
from ..model.constraints import Constraint, ObjectConstraint, PairConstraint
from ..model.task_model import TaskModel
from ..records import Scene
from .compiler import compile_problem, selecting_constraints
from .encoding import encode
from .masks import MaskCache
from .results import Correction, Corrections, SolveStatus, TargetMaker
from .search import check_limit, optimum, search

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
    weight = {c.id: _weight_of(c, weights) for c in constraints if _relaxable(c)}
    domains = [c for c in constraints if isinstance(c, ObjectConstraint) and c.id in weight]
    cheapest_domain = min((weight[c.id] for c in domains), default=math.inf)
    found: list[Correction] = []
    # First with every domain kept: the domains stay small. A set found so is the lightest
    # while it costs no more than relaxing the cheapest domain alone would.
    kept_domains = _Relaxations(model, masks, deadline, constraints, weight, keep_domains=True)
    while len(found) < limit:
        dropped, cost = kept_domains.lightest()
        if dropped is None or cost > cheapest_domain:
            break
        found.append(_correction(model, scene, masks, deadline, dropped))
    if len(found) < limit and domains:
        every = _Relaxations(model, masks, deadline, constraints, weight, keep_domains=False)
        for correction in found:
            every.block(correction.relaxed)
        while len(found) < limit:
            dropped, _ = every.lightest()
            if dropped is None:
                break
            found.append(_correction(model, scene, masks, deadline, dropped))
    if not found:
        return Corrections(SolveStatus.INFEASIBLE)
    return Corrections(SolveStatus.FEASIBLE, tuple(found), complete=True)


class _Relaxations:
    """Correction sets of one CP-SAT model, lightest first, each blocked once found.

    With ``keep_domains`` the unary constraints hold (they cut the domains, which keeps
    the model small) and only the others may be relaxed; else every relaxable constraint
    may be, over domains no constraint has cut (a relaxed one must not have pruned).
    """

    def __init__(self, model: TaskModel, masks: MaskCache, deadline: Deadline,
                 constraints: list[Constraint], weight: dict[str, int], *,
                 keep_domains: bool) -> None:
        groups = tuple(model.object_groups)
        n = masks.columns.scene.n_objects
        if keep_domains:
            alive = {g: np.ones(n, dtype=bool) for g in groups}
            for c in constraints:
                if isinstance(c, ObjectConstraint):
                    alive[c.group] &= masks.unary(c)
            candidates = {g: np.flatnonzero(mask) for g, mask in alive.items()}
            constraints = [c for c in constraints if not isinstance(c, ObjectConstraint)]
        else:
            candidates = {g: np.arange(n) for g in groups}
        problem = encode(groups, constraints, candidates, masks, deadline)
        self._deadline = deadline
        self._literal = {g.constraint.id: g.literal for g in problem.guards}
        self._soft = [(c, self._literal[c.id], weight[c.id]) for c in constraints
                      if c.id in weight]
        self._cp = problem.cp_model.clone()
        for c in constraints:
            if c.id not in weight:  # identities hold
                self._cp.add_bool_or([self._literal[c.id]])
        self._cp.maximize(sum(w * literal for _, literal, w in self._soft))

    def block(self, relaxed: Sequence[Constraint]) -> None:
        """Never this set again, nor a superset: one of its constraints must hold."""
        self._cp.add_bool_or([self._literal[c.id] for c in relaxed if c.id in self._literal])

    def lightest(self) -> tuple[list[Constraint] | None, float]:
        """The lightest correction set not blocked yet (blocked now), and its weight."""
        solver = optimum(self._cp, self._deadline)
        if solver is None:
            return None, math.inf  # no (further) relaxation gives a grouping
        dropped = [c for c, literal, _ in self._soft if not solver.boolean_value(literal)]
        self.block(dropped)
        return dropped, sum(w for c, _, w in self._soft if c in dropped)


def _correction(model: TaskModel, scene: Scene, masks: MaskCache, deadline: Deadline,
                dropped: list[Constraint]) -> Correction:
    """The correction relaxing ``dropped``, with the first grouping of what is left."""
    kept = {c.id for c in model.constraints()} - {c.id for c in dropped}
    problem = compile_problem(model, scene, only=kept, masks=masks, deadline=deadline)
    rows, status = search(problem, limit=1, deadline=deadline)
    if status is not SolveStatus.FEASIBLE:  # the optimum said it has one: CP-SAT disagrees
        raise RuntimeError("a correction left no grouping; please report this")
    return Correction(tuple(dropped), TargetMaker(model, scene).solution(rows[0]))
