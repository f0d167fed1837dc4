"""Search a compiled problem for groupings, in one fixed order.

Propagation searches first (:mod:`.propagation_search`: depth first with arc
consistency for one grouping, a vectorised join for all); CP-SAT only when they cannot
decide within their budgets, and then as follows.

Groups are decided in model order (c2, c3, ...), each trying scene objects in
id order (natural: O2 before O10). With one worker, CP-SAT's fixed search and
presolve off, solutions arrive in lexicographic order of their object
indices; presolve was seen to hand back a solution of its own out of that
order (and costs more than it saves on these models).

Exactly one worker: with several, CP-SAT was measured to miss solutions while
still reporting the enumeration complete. Every auxiliary is
determined by the group variables, so each grouping is reported once.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..deadline import GRACE, Deadline, TimeLimitReached
from ..errors import KfsemError
from ..results import SolveStatus
from .encoding import CompiledProblem
from .propagation_search import Undecided, all_groupings, first_grouping

if TYPE_CHECKING:  # ortools (and the pandas it loads) only once CP-SAT has to search
    from ortools.sat.python import cp_model, cp_model_helper

#: What decided a search (:func:`search_by`, ``Solution.decided_by``).
PROPAGATION, CP_SAT = "propagation", "cp-sat"
#: The engines a reproduction call may ask for: numpy first and CP-SAT when it gives up
#: ("auto"), CP-SAT alone ("cp-sat"), the numpy search alone, without budgets ("search").
ENGINES = ("auto", "cp-sat", "search")

__all__ = ["search", "search_by", "PROPAGATION", "CP_SAT", "ENGINES", "check_engine",
           "new_solver", "run_solver", "optimum", "check_limit", "search_copy", "load_cp_sat"]



def load_cp_sat(deadline: Deadline | None) -> None:
    """Import CP-SAT (ortools, and the pandas it loads) within the deadline, if not yet done.

    Its first import in a process took 0.3-3.6 s on the 2-core machine, paid by the first
    call that runs CP-SAT; through :meth:`Deadline.within` a call whose time runs out
    meanwhile answers at its limit while the import finishes in the background. Call it
    before ``from ortools.sat.python import cp_model`` wherever a deadline is at hand.

    Raises
    ------
    TimeLimitReached
        When the deadline passes before the import has finished.
    """
    if deadline is not None and "ortools.sat.python.cp_model" not in sys.modules:
        deadline.within(lambda: importlib.import_module("ortools.sat.python.cp_model"))


def new_solver(deadline: Deadline | None) -> cp_model.CpSolver:
    """A CP-SAT solver with one worker, a fixed seed and the deadline's time left.

    Raises
    ------
    TimeLimitReached
        When the deadline has passed already.
    """
    load_cp_sat(deadline)
    from ortools.sat.python import cp_model

    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = 0
    remaining = None if deadline is None else deadline.remaining()
    if remaining is not None:
        if remaining <= 0:
            raise TimeLimitReached
        solver.parameters.max_time_in_seconds = remaining
    return solver


def run_solver(solver: cp_model.CpSolver, model: cp_model.CpModel, deadline: Deadline | None,
               callback: cp_model.CpSolverSolutionCallback | None = None
               ) -> cp_model_helper.CpSolverStatus:
    """``solver.solve(model, callback)``, back by the deadline whatever CP-SAT does.

    CP-SAT's own time limit runs from the end of loading the model, and loading a large
    element encoding takes seconds that nothing interrupts (a 10,000-object sorting scene:
    1.5 s). So with a deadline the call runs through :meth:`Deadline.within`, in a thread
    of its own; if it has not returned :data:`~kfsem_csp.deadline.GRACE` seconds after the
    deadline, its search is stopped and :class:`TimeLimitReached` raised at once. The
    thread then finishes loading, stops at the first step of its search and ends.

    Raises
    ------
    TimeLimitReached
        When the deadline has passed (plus the grace) with CP-SAT still running.
    """
    if deadline is None:
        return solver.solve(model, callback)
    return deadline.within(lambda: solver.solve(model, callback), stop=solver.stop_search,
                           grace=GRACE)


def optimum(model: cp_model.CpModel, deadline: Deadline | None, *,
            presolve: bool = True, own_strategy: bool = False) -> cp_model.CpSolver | None:
    """The solver holding a proven optimum of ``model``, or None when it has no solution.

    ``presolve=False`` for models whose presolve costs more than it saves (large tables).
    ``own_strategy``: follow the model's decision strategy, with no presolve, probing or
    LP relaxation (on a 2,000-object scene's costs these took 2-10x the search itself).

    Raises
    ------
    TimeLimitReached
        When the deadline came before the optimum was proven.
    """
    load_cp_sat(deadline)
    from ortools.sat.python import cp_model

    solver = new_solver(deadline)
    parameters = solver.parameters
    parameters.cp_model_presolve = presolve and not own_strategy
    if own_strategy:
        parameters.search_branching = cp_model.FIXED_SEARCH
        parameters.cp_model_probing_level = 0
        parameters.linearization_level = 0
    status = run_solver(solver, model, deadline)
    if status in (cp_model.UNKNOWN, cp_model.FEASIBLE):  # stopped before a proof
        raise TimeLimitReached
    return solver if status == cp_model.OPTIMAL else None


def check_engine(engine: object) -> str:
    """``engine`` if it is one of :data:`ENGINES`; a clear error for anything else."""
    if not isinstance(engine, str) or engine not in ENGINES:
        raise KfsemError(f"engine is {engine!r}; give one of "
                         + ", ".join(repr(e) for e in ENGINES))
    return engine


def check_limit(limit: object) -> int | None:
    """``limit`` as a positive int, or ``None``; a clear error for anything else."""
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 1):
        raise KfsemError(f"limit is {limit!r}; give a positive whole number or None")
    return limit


def search_copy(problem: CompiledProblem) -> tuple[cp_model.CpModel,
                                                    dict[str, cp_model.IntVar]]:
    """A copy of the problem's search model (its relations, no literals) and its group
    variables, with the search order set (groups in order, smallest object first).

    A copy, so that searching never changes the problem it was given (callers may add an
    objective, and search twice).
    """
    from ortools.sat.python import cp_model

    built, variables = problem.search_model
    model = built.clone()
    by_group = {g: model.get_int_var_from_proto_index(variables[g].index)
                for g in problem.groups}
    model.add_decision_strategy(list(by_group.values()), cp_model.CHOOSE_FIRST,
                                cp_model.SELECT_MIN_VALUE)
    return model, by_group


def _by_propagation(problem: CompiledProblem, limit: int | None,
                    deadline: Deadline | None, complete: bool) -> np.ndarray | None:
    """The groupings found by propagation alone, or None when it cannot decide within its
    budgets; ``complete``: without budgets (it always decides, given the time)."""
    try:
        if limit == 1:
            row = first_grouping(problem, deadline, budget=sys.maxsize if complete else None)
            return np.zeros((0, len(problem.groups)), dtype=np.int64) if row is None else row[None]
        return all_groupings(problem, deadline, limit=limit, complete=complete)
    except Undecided:
        return None


def search(problem: CompiledProblem, *, limit: int | None = None,
           deadline: Deadline | None = None,
           progress: Callable[[int], None] | None = None,
           engine: str = "auto") -> tuple[np.ndarray, SolveStatus]:
    """Groupings of a compiled problem as rows of object indices (:func:`search_by`,
    without saying which engine decided)."""
    rows, status, _ = search_by(problem, limit=limit, deadline=deadline, progress=progress,
                                engine=engine)
    return rows, status


def search_by(problem: CompiledProblem, *, limit: int | None = None,
              deadline: Deadline | None = None,
              progress: Callable[[int], None] | None = None,
              engine: str = "auto") -> tuple[np.ndarray, SolveStatus, str]:
    """Groupings of a compiled problem as rows of object indices, every constraint
    holding, and what decided them: ``"propagation"`` (numpy, no CP-SAT model built) or
    ``"cp-sat"``.

    ``engine`` (:data:`ENGINES`): ``"auto"`` searches by propagation within its budgets and
    hands over to CP-SAT's search model when they run out; ``"cp-sat"`` hands over at
    once; ``"search"`` never does (the propagation search without budgets).

    ``progress``, if given, is called with the number found after every 1,000 (once,
    with all of them, when the join lists them at once).
    The problem is not changed.

    Rows follow ``problem.groups``. The status is ``INFEASIBLE`` when there
    are none, ``UNKNOWN`` when the deadline cut the search short, else
    ``FEASIBLE`` (every grouping, or the first ``limit``).
    """
    check_limit(limit)
    width = len(problem.groups)
    if width == 0:
        return np.zeros((1, 0), dtype=np.int64), SolveStatus.FEASIBLE, PROPAGATION
    if any(problem.candidates[g].size == 0 for g in problem.groups):
        return np.zeros((0, width), dtype=np.int64), SolveStatus.INFEASIBLE, PROPAGATION
    if engine == CP_SAT:
        return _by_cp_sat(problem, limit, deadline, progress)
    try:
        rows = _by_propagation(problem, limit, deadline, engine == "search")
    except TimeLimitReached:
        return np.zeros((0, width), dtype=np.int64), SolveStatus.UNKNOWN, PROPAGATION
    if rows is not None:
        if progress is not None and len(rows) >= 1000:
            progress(len(rows))
        found = SolveStatus.FEASIBLE if len(rows) else SolveStatus.INFEASIBLE
        return rows, found, PROPAGATION
    return _by_cp_sat(problem, limit, deadline, progress)


def _by_cp_sat(problem: CompiledProblem, limit: int | None, deadline: Deadline | None,
               progress: Callable[[int], None] | None) -> tuple[np.ndarray, SolveStatus, str]:
    """:func:`search_by` when propagation could not decide: CP-SAT enumerates.

    The model is built (and ortools imported) here, under the deadline, before the solver
    is given what is left of it; the deadline passing anywhere gives the rows found so far
    and ``UNKNOWN``.
    """
    width = len(problem.groups)
    collector = None
    try:
        load_cp_sat(deadline)
        from ortools.sat.python import cp_model

        from .collecting import Collector

        model, by_group = search_copy(problem)
        variables = list(by_group.values())
        solver = new_solver(deadline)
        parameters = solver.parameters
        parameters.search_branching = cp_model.FIXED_SEARCH
        parameters.enumerate_all_solutions = True
        parameters.cp_model_presolve = False
        collector = Collector([v.index for v in variables], limit, progress)
        status = run_solver(solver, model, deadline, collector)
    except TimeLimitReached:  # left behind while loading: what it found so far, not complete
        if collector is None:
            return np.zeros((0, width), dtype=np.int64), SolveStatus.UNKNOWN, CP_SAT
        collector.left_behind = True
        rows = np.array(collector.rows[:], dtype=np.int64).reshape(-1, width)
        return rows, SolveStatus.UNKNOWN, CP_SAT
    if status == cp_model.MODEL_INVALID:
        raise RuntimeError(f"CP-SAT rejected the compiled model: {model.validate()}; "
                           "please report this as a bug")
    rows = np.array(collector.rows, dtype=np.int64).reshape(len(collector.rows), width)
    complete = status in (cp_model.OPTIMAL, cp_model.INFEASIBLE) or (
        status == cp_model.FEASIBLE and limit is not None and len(rows) >= limit)
    if not complete:
        return rows, SolveStatus.UNKNOWN, CP_SAT
    return rows, SolveStatus.FEASIBLE if len(rows) else SolveStatus.INFEASIBLE, CP_SAT
