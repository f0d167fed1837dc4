"""The reproduction API: solve for one grouping, or enumerate them all.

Both use :func:`~kfsem_csp.reproduce.search.search`, so the order is the same:
lexicographic in the object indices (groups in model order, objects in id
order), and :func:`solve` returns the first grouping
:func:`enumerate_groupings` yields, on every run.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..deadline import Deadline, TimeLimitReached
from ..model.task_model import TaskModel
from ..records import Scene
from .compiler import compile_problem
from .explanation import explain_within
from .masks import MaskCache
from .results import Groupings, Solution, SolveStatus, TargetMaker
from .search import check_limit, search

__all__ = ["solve", "enumerate_groupings", "grouping_indices"]


def solve(model: TaskModel, scene: Scene, *, time_limit: float | None = None) -> Solution:
    """Find the first grouping (in the documented order) and its end-effector targets.

    This is the first grouping :func:`enumerate_groupings` yields: the search is
    the same, stopped at one solution.

    Parameters
    ----------
    time_limit
        Seconds for the whole call: typing the scene, building its masks, the
        search and, when there is no grouping, the explanation. When it runs
        out before an answer, the status is ``UNKNOWN`` (never "infeasible");
        when it runs out while explaining, the explanation says so (see
        :func:`~kfsem_csp.explain`).

    Returns
    -------
    Solution
        Feasible with ``assignment`` and ``targets``; or infeasible with an
        ``explanation`` (a minimal set of constraints no grouping can meet).
    """
    deadline = Deadline(time_limit)
    try:
        masks = MaskCache(model, scene)
        problem = compile_problem(model, scene, masks=masks, deadline=deadline)
        rows, status = search(problem, limit=1, deadline=deadline)
    except TimeLimitReached:
        return Solution(SolveStatus.UNKNOWN)
    if status is SolveStatus.FEASIBLE:
        return TargetMaker(model, scene).solution(rows[0])
    if status is SolveStatus.INFEASIBLE:
        return Solution(SolveStatus.INFEASIBLE,
                        explanation=explain_within(model, scene, masks, deadline, problem))
    return Solution(SolveStatus.UNKNOWN)


def grouping_indices(model: TaskModel, scene: Scene, *, limit: int | None = None,
                     time_limit: float | None = None,
                     progress: Callable[[int], None] | None = None
                     ) -> tuple[np.ndarray, SolveStatus, bool]:
    """Groupings as rows of object indices (``model.object_groups`` order).

    Returns the rows, the status and whether they are every grouping (a
    search for one more than ``limit`` tells whether the limit cut the list).
    """
    check_limit(limit)
    deadline = Deadline(time_limit)
    try:
        problem = compile_problem(model, scene, deadline=deadline)
    except TimeLimitReached:
        return np.zeros((0, len(model.object_groups)), dtype=np.int64), SolveStatus.UNKNOWN, False
    rows, status = search(problem, limit=None if limit is None else limit + 1,
                          deadline=deadline, progress=progress)
    if limit is not None and len(rows) > limit:
        return rows[:limit], SolveStatus.FEASIBLE, False
    return rows, status, status is not SolveStatus.UNKNOWN


def enumerate_groupings(model: TaskModel, scene: Scene, *, limit: int | None = None,
                        time_limit: float | None = None,
                        progress: Callable[[int], None] | None = None) -> Groupings:
    """Every valid grouping exactly once, in lexicographic order (see the module doc).

    Parameters
    ----------
    limit
        Stop after this many groupings (``complete`` tells whether there are more).
    time_limit
        Seconds for the whole call, set-up included; the groupings found
        until then are returned and the result's ``status`` is ``UNKNOWN``.
    progress
        Called with the number of groupings found so far, after every 1,000.

    Returns
    -------
    Groupings
        An iterator of feasible :class:`Solution` objects, one per grouping,
        with their targets; empty when no grouping exists (:func:`explain`
        says why).
    """
    rows, status, complete = grouping_indices(model, scene, limit=limit,
                                              time_limit=time_limit, progress=progress)
    return Groupings(model, scene, rows, status, complete)
