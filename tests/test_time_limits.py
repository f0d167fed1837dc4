"""Time limits bound whole calls; an infeasible solve compiles its problem once.

Timing is not asserted here (see benchmarks/bench_time_limits.py for wall-clock
figures): a fake clock that advances by a fixed step on every reading makes the
deadline run out at every point of a call in turn, and each answer must stay
truthful wherever that happens.
"""

import itertools
import math
import threading

import pytest
from ortools.sat.python import cp_model
from random_tasks import restricted

import kfsem_csp.deadline as deadline
from kfsem_csp import SolveStatus, enumerate_groupings, explain, solve, violations
from kfsem_csp.reproduce import compiler, explanation, search, session
from kfsem_csp.verify.candidate_matrix import reference_groupings

STEP = 1e-3  # seconds the fake clock advances per reading


@pytest.fixture
def case(bundled_models, bundled_scene):
    def read(task: str, name: str):
        return bundled_models[task], bundled_scene(task, name)

    return read


@pytest.fixture
def fake_clock(monkeypatch):
    ticks = itertools.count()
    monkeypatch.setattr(deadline.time, "monotonic", lambda: next(ticks) * STEP)


def _core_is_a_true_reason(model, scene, core_ids):
    return reference_groupings(restricted(model, set(core_ids)), scene) == []


@pytest.mark.parametrize("readings", range(0, 40, 3))
@pytest.mark.parametrize("task, name", [("stacking", "case1"), ("serving", "banana_on_plate"),
                                        ("stacking", "two_pairs")])
def test_every_answer_is_truthful_wherever_the_time_runs_out(case, fake_clock, task, name, readings):
    model, scene = case(task, name)
    feasible = bool(reference_groupings(model, scene))
    solution = solve(model, scene, time_limit=readings * STEP + STEP / 2)
    if solution.status is SolveStatus.FEASIBLE:
        assert feasible and violations(model, scene, solution.assignment) == []
    elif solution.status is SolveStatus.INFEASIBLE:
        assert not feasible
        why = solution.explanation
        if why.status is SolveStatus.INFEASIBLE:
            assert _core_is_a_true_reason(model, scene, [c.id for c in why.core])
        else:
            assert why.status is SolveStatus.UNKNOWN and not why.core and why.reasons
    else:
        assert solution.status is SolveStatus.UNKNOWN and solution.explanation is None
    why = explain(model, scene, time_limit=readings * STEP + STEP / 2)
    if feasible:
        assert why.status in (SolveStatus.FEASIBLE, SolveStatus.UNKNOWN) and not why.core
    elif why.status is SolveStatus.INFEASIBLE:
        assert _core_is_a_true_reason(model, scene, [c.id for c in why.core])
    groupings = enumerate_groupings(model, scene, time_limit=readings * STEP + STEP / 2)
    for found in groupings:
        assert violations(model, scene, found.assignment) == []
    assert groupings.complete == (groupings.status is not SolveStatus.UNKNOWN)


def test_a_time_limit_reached_in_set_up_gives_unknown(case, fake_clock):
    model, scene = case("serving", "scene2")
    assert solve(model, scene, time_limit=STEP / 2).status is SolveStatus.UNKNOWN
    groupings = enumerate_groupings(model, scene, time_limit=STEP / 2)
    assert groupings.status is SolveStatus.UNKNOWN and not groupings.complete
    assert explain(model, scene, time_limit=STEP / 2).status is SolveStatus.UNKNOWN


def test_a_core_cut_short_is_marked_not_minimal(case, fake_clock):
    """Enough time for the first core, not for shrinking it: a true core, minimal=False."""
    model, scene = case("serving", "banana_on_plate")
    answers = [explain(model, scene, time_limit=k * STEP + STEP / 2) for k in range(80)]
    cut = [a for a in answers if a.status is SolveStatus.INFEASIBLE and not a.minimal]
    assert cut, "no time limit fell between the first core and the minimal one"
    full = explain(model, scene)
    assert full.minimal and len(full.core) < len(cut[0].core)
    assert cut[0].to_dict()["minimal"] is False


@pytest.mark.parametrize("task, name", [("stacking", "case1"), ("serving", "banana_on_plate")])
def test_an_infeasible_solve_compiles_once_and_checks_a_bounded_number_of_subsets(
        case, monkeypatch, task, name):
    model, scene = case(task, name)
    counts = {"compile": 0, "encode": 0, "masks": 0}

    def counting(key, function):
        def wrapper(*args, **kwargs):
            counts[key] += 1
            return function(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(session, "compile_problem", counting("compile", session.compile_problem))
    monkeypatch.setattr(explanation, "compile_problem",
                        counting("compile", explanation.compile_problem))
    monkeypatch.setattr(compiler, "encode", counting("encode", compiler.encode))
    monkeypatch.setattr(explanation, "encode", counting("encode", explanation.encode))
    monkeypatch.setattr(session, "MaskCache", counting("masks", session.MaskCache))
    solution = solve(model, scene)
    assert solution.status is SolveStatus.INFEASIBLE and solution.explanation.minimal
    universe = len(compiler.selecting_constraints(model))
    core = len(solution.explanation.core)
    quickxplain = 2 * core * math.ceil(math.log2(max(2, universe))) + 2 * core
    assert counts["compile"] == 1 and counts["masks"] == 1
    assert 1 <= counts["encode"] <= 1 + quickxplain + 2


# --------------------------------------------------------------------------- CP-SAT left behind
#
# Loading a large element encoding happens inside one CP-SAT call, before CP-SAT's own clock
# runs, and nothing interrupts it. A stand-in solver that cannot return until released stands
# for that load: a call must still answer once the deadline (and the grace) has passed.


class _Loading(cp_model.CpSolver):
    """A CP-SAT solver stuck in a call until released; it records being told to stop."""

    def __init__(self) -> None:
        super().__init__()
        self.release, self.stopped = threading.Event(), threading.Event()

    def solve(self, model, solution_callback=None):
        if not self.release.wait(60):
            raise AssertionError("never released: the caller waited for CP-SAT")
        return cp_model.UNKNOWN

    def stop_search(self) -> None:
        self.stopped.set()
        super().stop_search()


def test_a_cp_sat_call_that_outlasts_the_deadline_is_stopped_and_left_behind():
    loading = _Loading()
    try:
        with pytest.raises(deadline.TimeLimitReached):
            search.run_solver(loading, cp_model.CpModel(), deadline.Deadline(0.01))
        assert loading.stopped.is_set()
    finally:
        loading.release.set()


def test_cp_sat_answers_and_failures_come_back_through_its_thread():
    model = cp_model.CpModel()
    x = model.new_int_var(0, 3, "x")
    model.add(x >= 2)
    assert search.run_solver(cp_model.CpSolver(), model, deadline.Deadline(60)) == cp_model.OPTIMAL

    class Failing(cp_model.CpSolver):
        def solve(self, model, solution_callback=None):
            raise ValueError("from CP-SAT's thread")

    with pytest.raises(ValueError, match="from CP-SAT's thread"):
        search.run_solver(Failing(), model, deadline.Deadline(60))


def test_solve_and_enumerate_answer_unknown_while_cp_sat_is_still_loading(case, monkeypatch):
    model, scene = case("stacking", "two_pairs")
    monkeypatch.setattr(search, "_by_propagation", lambda *args, **kwargs: None)  # CP-SAT decides
    solvers = []

    def loading(_deadline):
        solvers.append(_Loading())
        return solvers[-1]

    monkeypatch.setattr(search, "new_solver", loading)
    try:
        assert solve(model, scene, time_limit=0.05).status is SolveStatus.UNKNOWN
        groupings = enumerate_groupings(model, scene, time_limit=0.05)
        assert groupings.status is SolveStatus.UNKNOWN and not groupings.complete
        assert len(solvers) == 2 and all(s.stopped.is_set() for s in solvers)
    finally:
        for stuck in solvers:
            stuck.release.set()
