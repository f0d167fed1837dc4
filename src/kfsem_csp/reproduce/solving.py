"""The reproduction API: solve for one grouping, or enumerate them all.

Both use :func:`~kfsem_csp.reproduce.search.search`, so the order is the same:
lexicographic in the object indices (groups in model order, objects in id
order), and :func:`solve` returns the first grouping
:func:`enumerate_groupings` yields, on every run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..deadline import TimeLimitReached
from ..errors import KfsemError
from ..model.task_model import TaskModel
from ..records import Scene
from ..results import Groupings, Solution, SolveStatus, TargetMaker
from .explanation import explain_within
from .objectives import Objective, cost_table
from .optimizing import cheapest
from .rules import Rules
from .search import CP_SAT, PROPAGATION, check_limit, search_by

if TYPE_CHECKING:
    from .session import Reproduction

__all__ = ["solve", "enumerate_groupings", "grouping_indices"]


def solve(model: TaskModel, scene: Scene, *, objective: Objective | None = None,
          rules: Rules | None = None, time_limit: float | None = None,
          engine: str = "auto") -> Solution:
    """Find the first grouping (in the documented order) and its end-effector targets.

    Without an objective this is the first grouping :func:`enumerate_groupings`
    yields: the search is the same, stopped at one solution. With one, it is the
    first of the cheapest (``enumerate_groupings(..., order="cost")``'s first).

    Parameters
    ----------
    objective
        What to minimise (:mod:`kfsem_csp.reproduce.objectives`: ``Travel``,
        ``BaseDistance``, ``NotInGoal``, ``Weights``, or a list of them, summed);
        ``Solution.cost`` is then its value in metres.
    rules
        The operator's :class:`~kfsem_csp.Rules` (pins, exclusions, relaxed constraints,
        a workspace), applied to the model for this call.
    time_limit
        Seconds for the whole call: typing the scene, building its masks, the
        search and, when there is no grouping, the explanation. When it runs
        out before an answer, the status is ``UNKNOWN`` (never "infeasible");
        when it runs out while explaining, the explanation says so (see
        :func:`~kfsem_csp.explain`).
    engine
        ``"auto"`` (default), ``"cp-sat"`` or ``"search"``: how groupings are searched for
        (:class:`~kfsem_csp.Reproduction`); every engine gives the same answer.
        An objective is minimised by CP-SAT, so ``"search"`` refuses one.

    Returns
    -------
    Solution
        Feasible with ``assignment`` and ``targets``; or infeasible with an
        ``explanation`` (a minimal set of constraints no grouping can meet).
    """
    return _session(model, scene, rules, engine).solve(objective=objective, time_limit=time_limit)


def _session(model: TaskModel, scene: Scene, rules: Rules | None, engine: str) -> Reproduction:
    from .session import Reproduction

    return Reproduction(model, scene, rules=rules, engine=engine)


def solve_in(session: Reproduction, objective: Objective | None) -> Solution:
    """:meth:`Reproduction.solve <kfsem_csp.reproduce.session.Reproduction.solve>`."""
    deadline, model, scene, engine = session.deadline, session.model, session.scene, session.engine
    if objective is not None and engine == "search":
        raise KfsemError("an objective is minimised by CP-SAT, which engine 'search' never "
                         "runs; choose engine 'auto' or 'cp-sat' (--engine on the command "
                         "line), or no objective")
    try:
        table = None if objective is None else deadline.within(
            lambda: cost_table(model, scene, objective))
        problem = session.problem()
        if table is None:
            rows, status, decided_by = search_by(problem, limit=1, deadline=deadline,
                                                 engine=engine)
        else:
            rows, status, _ = cheapest(problem, table, deadline)
            decided_by = CP_SAT
    except TimeLimitReached:
        return Solution(SolveStatus.UNKNOWN)
    if status is SolveStatus.FEASIBLE:
        solution = TargetMaker(model, scene).solution(rows[0], decided_by)
        if table is None:
            return solution
        return dataclasses.replace(solution, cost=table.metres(int(table.of(rows[:1])[0])))
    if status is SolveStatus.INFEASIBLE:
        return Solution(SolveStatus.INFEASIBLE, decided_by=decided_by,
                        explanation=explain_within(session, proven=decided_by == PROPAGATION))
    return Solution(SolveStatus.UNKNOWN, decided_by=decided_by)


def grouping_indices(session: Reproduction, *, limit: int | None = None,
                     progress: Callable[[int], None] | None = None
                     ) -> tuple[np.ndarray, SolveStatus, bool, str]:
    """Groupings as rows of object indices (``model.object_groups`` order).

    Returns the rows, the status, whether they are every grouping (a search for
    one more than ``limit`` tells whether the limit cut the list) and what decided
    them (:func:`~kfsem_csp.reproduce.search.search_by`). The session's deadline passing
    anywhere gives the rows found so far and ``UNKNOWN``.
    """
    check_limit(limit)
    deadline = session.deadline
    try:
        problem = session.problem()
    except TimeLimitReached:
        return (np.zeros((0, len(session.model.object_groups)), dtype=np.int64),
                SolveStatus.UNKNOWN, False, PROPAGATION)
    rows, status, decided_by = search_by(problem, limit=None if limit is None else limit + 1,
                                         deadline=deadline, progress=progress,
                                         engine=session.engine)
    if limit is not None and len(rows) > limit:
        return rows[:limit], SolveStatus.FEASIBLE, False, decided_by
    return rows, status, status is not SolveStatus.UNKNOWN, decided_by


def enumerate_groupings(model: TaskModel, scene: Scene, *, limit: int | None = None,
                        order: str = "lexicographic", objective: Objective | None = None,
                        rules: Rules | None = None, time_limit: float | None = None,
                        progress: Callable[[int], None] | None = None,
                        engine: str = "auto") -> Groupings:
    """Every valid grouping exactly once, in lexicographic order (see the module doc).

    Parameters
    ----------
    limit
        Stop after this many groupings (``complete`` tells whether there are more).
        With ``order="cost"`` every grouping is found and costed first, and the
        ``limit`` cheapest are kept.
    order
        ``"lexicographic"`` (the default) or ``"cost"``: cheapest first under
        ``objective``, equal costs in lexicographic order; each Solution then has
        its ``cost``.
    objective
        What ``order="cost"`` sorts by (as for :func:`solve`).
    rules
        The operator's :class:`~kfsem_csp.Rules` (pins, exclusions, relaxed constraints,
        a workspace), applied to the model for this call.
    time_limit
        Seconds for the whole call, set-up included; the groupings found
        until then are returned and the result's ``status`` is ``UNKNOWN``.
    progress
        Called with the number of groupings found so far, after every 1,000.
    engine
        ``"auto"`` (default), ``"cp-sat"`` or ``"search"``: how groupings are searched for
        (:class:`~kfsem_csp.Reproduction`); every engine gives the same answer.

    Returns
    -------
    Groupings
        An iterator of feasible :class:`Solution` objects, one per grouping,
        with their targets; empty when no grouping exists (:func:`explain`
        says why).
    """
    return _session(model, scene, rules, engine).groupings(
        limit=limit, order=order, objective=objective, time_limit=time_limit, progress=progress)


def groupings_in(session: Reproduction, limit: int | None, order: str,
                 objective: Objective | None,
                 progress: Callable[[int], None] | None) -> Groupings:
    """:meth:`Reproduction.groupings <kfsem_csp.reproduce.session.Reproduction.groupings>`."""
    deadline, model, scene = session.deadline, session.model, session.scene
    if order not in ("lexicographic", "cost"):
        raise KfsemError(f"order is {order!r}; give 'lexicographic' or 'cost'")
    if order == "lexicographic":
        rows, status, complete, decided_by = grouping_indices(session, limit=limit,
                                                              progress=progress)
        return Groupings(model, scene, rows, status, complete, decided_by=decided_by)
    if objective is None:
        raise KfsemError("order='cost' needs an objective, e.g. objective=Travel()")
    check_limit(limit)
    try:
        table = deadline.within(lambda: cost_table(model, scene, objective))
    except TimeLimitReached:
        return Groupings(model, scene, np.zeros((0, len(model.object_groups)), dtype=np.int64),
                         SolveStatus.UNKNOWN, False, costs=[], decided_by=PROPAGATION)
    rows, status, complete, decided_by = grouping_indices(session, progress=progress)
    costs = table.of(rows)
    ranked = np.argsort(costs, kind="stable")[:limit]  # stable: ties stay lexicographic
    kept = complete and (limit is None or len(rows) <= limit)
    return Groupings(model, scene, rows[ranked], status, kept,
                     costs=[table.metres(int(c)) for c in costs[ranked]], decided_by=decided_by)
