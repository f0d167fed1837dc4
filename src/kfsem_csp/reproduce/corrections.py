"""What would make a failed scene work: the fewest learned constraints to relax.

A correction set is a set of learned constraints whose relaxation leaves a grouping; a
minimal one has no proper subset that does. They are found by implicit hitting sets (the
MaxHS scheme of MaxSAT solvers, Davies and Bacchus 2011): every correction set relaxes at
least one member of every unsat core, so the lightest set meeting the cores known so far
(a small CP-SAT optimisation) is tried on the scene. If the scene then has a grouping the
set is a minimal correction; if not, a minimal core of what was kept joins the cores.
Further correction sets come in order of weight, each found after blocking the earlier
ones (at least one of each earlier set's constraints must hold), so none contains another.

Each try is a plain compile and search over the constraints kept, so a relaxed domain
widens as it must and the scene's size costs what one :func:`~kfsem_csp.solve` costs. One
CP-SAT optimisation over every guard literal of a large scene (google/or-tools#973) was
measured far slower: no answer within 50 s on a 2,002-object serving scene.

Identity constraints (same object, different objects) are not relaxed: they record that
the demonstrations used one object, or several, and relaxing them would let a robot place
a cube on itself. A scene whose failure only they explain has no correction.

The grouping a correction gives is the first grouping, in the documented order, of the
model with that set relaxed (:func:`~kfsem_csp.solve` of the relaxed model), so the
answer is the same on every machine.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..deadline import Deadline, TimeLimitReached
from ..errors import KfsemError
from ..model.constraints import Constraint, ObjectConstraint
from ..model.task_model import TaskModel
from ..records import Scene
from ..results import Correction, Corrections, SolveStatus, TargetMaker
from .compiler import first_grouping, selecting_constraints
from .encoding import CompiledProblem
from .explanation import minimal_core
from .masks import MaskCache
from .rules import Rules
from .search import check_limit, load_cp_sat, optimum

if TYPE_CHECKING:
    from .session import Reproduction

__all__ = ["corrections"]


def _relaxable(constraint: Constraint) -> bool:
    return constraint.relaxable  # each kind says (identities and operator rules do not)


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
                rules: Rules | None = None, time_limit: float | None = None,
                engine: str = "auto") -> Corrections:
    """The fewest learned constraints to relax so that ``scene`` has a grouping.

    Parameters
    ----------
    limit
        How many minimal correction sets to find (the lightest first).
    weights
        Constraint id -> how much relaxing it costs (default 1 each), or a function of
        the constraint; a correction minimises the total.
    rules
        The operator's :class:`~kfsem_csp.Rules` (pins, exclusions, relaxed constraints,
        a workspace), applied to the model for this call.
    time_limit
        Seconds for the whole call.
    engine
        What decides whether a relaxed scene has a grouping (:func:`~kfsem_csp.explain`);
        the lightest relaxation is a CP-SAT optimum whatever the engine.

    Returns
    -------
    Corrections
        With, per correction, the relaxed constraints and the first grouping (with its
        targets) of the model without them.
    """
    from .session import Reproduction

    return Reproduction(model, scene, rules=rules, engine=engine).corrections(
        limit=limit, weights=weights, time_limit=time_limit)


def corrections_in(session: Reproduction, limit: int, weights: Mapping[str, float]
                   | Callable[[Constraint], float] | None) -> Corrections:
    """:meth:`Reproduction.corrections
    <kfsem_csp.reproduce.session.Reproduction.corrections>`."""
    check_limit(limit)
    deadline, model, scene = session.deadline, session.model, session.scene
    try:
        as_it_is = session.first()
        if as_it_is[2] is SolveStatus.FEASIBLE:
            return Corrections(SolveStatus.FEASIBLE, needed=False)
        return _find(model, scene, session.masks(), deadline, limit, weights, as_it_is,
                     session.engine)
    except TimeLimitReached:
        return Corrections(SolveStatus.UNKNOWN, complete=False)


def _find(model: TaskModel, scene: Scene, masks: MaskCache, deadline: Deadline, limit: int,
          weights, as_it_is: tuple[CompiledProblem, np.ndarray, SolveStatus],
          engine: str) -> Corrections:
    """Implicit hitting sets: relax the lightest set meeting every core known so far.

    When the scene, with that set relaxed, has a grouping, the set is a correction (and a
    minimal one: a lighter subset would meet every core too). When it has none, a minimal
    core among the constraints kept is one more set a correction must meet.
    """
    constraints = selecting_constraints(model)
    everything = {c.id for c in constraints}
    weight = {c.id: _weight_of(c, weights) for c in constraints if _relaxable(c)}
    identities = everything - set(weight)
    _, _, status = first_grouping(model, scene, masks=masks, deadline=deadline, only=identities,
                                  engine=engine)
    if status is SolveStatus.INFEASIBLE:
        return Corrections(SolveStatus.INFEASIBLE)  # even relaxing everything leaves none
    hitting = _HittingSets(constraints, weight)
    found: list[Correction] = []
    while len(found) < limit:
        relaxed = hitting.lightest(deadline)
        if relaxed is None:
            break  # every set meeting the cores contains one found already
        kept = everything - {c.id for c in relaxed}
        # The first set tried relaxes nothing: the scene as it is, searched already.
        problem, rows, status = as_it_is if not relaxed else first_grouping(
            model, scene, masks=masks, deadline=deadline, only=kept, engine=engine)
        if status is SolveStatus.FEASIBLE:
            found.append(Correction(tuple(relaxed), TargetMaker(model, scene).solution(rows[0])))
            hitting.block(relaxed)
            continue
        core = minimal_core(model, scene, masks, deadline, problem, only=kept, engine=engine)
        if core is None:  # CP-SAT and the core disagree about the same problem
            raise RuntimeError("a relaxed scene was both infeasible and without a core; "
                               "please report this")
        members = [c for c in core[0] if c.id in weight]
        if not members:
            break  # identities alone conflict: no relaxation helps
        hitting.add_core(members)
    if not found:
        return Corrections(SolveStatus.INFEASIBLE)
    return Corrections(SolveStatus.FEASIBLE, tuple(found), complete=True)


class _HittingSets:
    """The lightest set of relaxable constraints meeting every core and no earlier answer.

    Ties are broken so that the answer does not depend on the solver: among equally
    light sets, the one relaxing the fewest domains, then the one whose constraints have
    the smallest sum of positions in the model's constraint list.
    """

    def __init__(self, constraints: list[Constraint], weight: dict[str, int]) -> None:
        self._weight = weight
        self._position = {c.id: i for i, c in enumerate(constraints)}
        self._domain = {c.id for c in constraints if isinstance(c, ObjectConstraint)}
        self._by_id = {c.id: c for c in constraints}
        self._cores: list[list[str]] = []
        self._blocked: list[list[str]] = []

    def add_core(self, core: Sequence[Constraint]) -> None:
        """A correction must relax at least one of these."""
        self._cores.append([c.id for c in core])

    def block(self, relaxed: Sequence[Constraint]) -> None:
        """Never this set again, nor a superset: one of its constraints must hold."""
        self._blocked.append([c.id for c in relaxed])

    def lightest(self, deadline: Deadline) -> list[Constraint] | None:
        """The lightest allowed set, in model order; None when there is none."""
        ids = sorted({i for core in self._cores for i in core}
                     | {i for block in self._blocked for i in block}, key=self._position.__getitem__)
        load_cp_sat(deadline)  # (not needed for a feasible scene)
        from ortools.sat.python import cp_model

        cp = cp_model.CpModel()
        relax = {i: cp.new_bool_var(i) for i in ids}
        for core in self._cores:
            cp.add_bool_or([relax[i] for i in core])
        for block in self._blocked:
            cp.add_bool_or([relax[i].Not() for i in block])
        count = len(self._position) + 1
        tie = count * count  # exceeds any sum of positions
        cost = {i: (self._weight[i] * count + (i in self._domain)) * tie + self._position[i]
                for i in ids}
        cp.minimize(sum(cost[i] * relax[i] for i in ids))
        solver = optimum(cp, deadline)
        if solver is None:
            return None
        return [self._by_id[i] for i in ids if solver.boolean_value(relax[i])]
