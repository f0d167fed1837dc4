"""Every independent reason a scene fails: all minimal cores, with the correction sets.

MARCO (Liffiton and Malik, 2013) explores the subsets of the learned constraints with a
map: a CP-SAT model over one Boolean per constraint, which starts empty and learns a
clause for each subset settled. Each round takes the largest unexplored subset (a seed):

* when the seed admits no grouping, it is shrunk to a minimal core by QuickXplain (the
  same shrinking :func:`~kfsem_csp.explain` uses, most informative constraints first), and
  the map learns that no superset of that core is left to explore;
* when it admits one, it is grown to a maximal satisfiable set, whose complement is a
  minimal correction set, and the map learns that no subset of it is left to explore.

Consistency is decided as for explanations: arc consistency on shared masks, then CP-SAT.
The map's single-worker solves make the order deterministic. Every minimal correction set
meets every minimal core (hitting-set duality), which the tests check.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..deadline import TimeLimitReached
from ..model.constraints import Constraint
from ..model.task_model import TaskModel
from ..records import Scene
from ..results import Cores, SolveStatus
from .compiler import selecting_constraints
from .explanation import consistency, quickxplain
from .rules import Rules
from .search import check_limit, load_cp_sat, optimum

if TYPE_CHECKING:
    from .session import Reproduction

__all__ = ["all_cores"]


def all_cores(model: TaskModel, scene: Scene, *, limit: int = 10, rules: Rules | None = None,
              time_limit: float | None = None, engine: str = "auto") -> Cores:
    """Up to ``limit`` minimal cores of ``scene`` (and the correction sets met on the way).

    Each core is a set of learned constraints (and operator ``rules``) no grouping meets,
    minimal (dropping any member leaves a grouping); two cores differ in at least one
    member, so each is an independent reason. ``complete`` is true when there are no others.
    ``engine`` decides each subset (:func:`~kfsem_csp.explain`); the map of the subsets
    explored is a CP-SAT model whatever the engine.
    """
    from .session import Reproduction

    return Reproduction(model, scene, rules=rules, engine=engine).cores(limit=limit,
                                                                        time_limit=time_limit)


def cores_in(session: Reproduction, limit: int) -> Cores:
    """:meth:`Reproduction.cores <kfsem_csp.reproduce.session.Reproduction.cores>`."""
    check_limit(limit)
    deadline, model, scene = session.deadline, session.model, session.scene
    constraints = selecting_constraints(model)
    order = [c.id for c in constraints]
    by_id = {c.id: c for c in constraints}
    cores: list[list[str]] = []
    corrections: list[list[str]] = []
    try:
        consistent = consistency(model, scene, session.masks(), deadline, session.engine)
        if consistent(order):
            return Cores(SolveStatus.FEASIBLE)
        load_cp_sat(deadline)  # (not needed for a feasible scene)
        from ortools.sat.python import cp_model

        explored = cp_model.CpModel()
        chosen = {i: explored.new_bool_var(i) for i in order}
        explored.maximize(sum(chosen.values()))
        while len(cores) < limit:
            solver = optimum(explored, deadline)
            if solver is None:
                break  # every subset is settled: all cores are known
            seed = [i for i in order if solver.boolean_value(chosen[i])]
            if consistent(seed):
                for i in order:  # grow to a maximal satisfiable set
                    if i not in seed and consistent(seed + [i]):
                        seed.append(i)
                correction = [i for i in order if i not in seed]
                corrections.append(correction)
                explored.add_bool_or([chosen[i] for i in correction])
            else:
                ranked = sorted(seed, key=lambda i: (-by_id[i].informative, order.index(i)))
                core = sorted(quickxplain(consistent, [], [], ranked), key=order.index)
                cores.append(core)
                explored.add_bool_or([chosen[i].Not() for i in core])
        else:
            return _found(cores, corrections, by_id, complete=False)
    except TimeLimitReached:
        if not cores:
            return Cores(SolveStatus.UNKNOWN, complete=False)
        return _found(cores, corrections, by_id, complete=False)
    return _found(cores, corrections, by_id, complete=True)


def _found(cores: list[list[str]], corrections: list[list[str]], by_id: dict[str, Constraint],
           *, complete: bool) -> Cores:
    return Cores(SolveStatus.INFEASIBLE, tuple(tuple(by_id[i] for i in c) for c in cores),
                 tuple(tuple(by_id[i] for i in c) for c in corrections), complete)
