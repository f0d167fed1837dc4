"""Issue 24, item 10: time limits under hostile timing, and ortools only where CP-SAT runs.

No wall clock here (measured times are in benchmarks/bench_time_limits.py): the clock every
Deadline reads (``kfsem_csp.deadline.now``) is replaced by one that stands still for its
first n readings and then jumps past any deadline, for every n up to the number of readings
a whole call makes. Wherever the time runs out, each public call (``solve`` with and without
an objective, ``enumerate_groupings`` in both orders, ``explain``, ``all_cores``,
``corrections``, ``repairs``, ``plan_repetitions``) must answer: the internal
``TimeLimitReached`` never escapes (once it escaped ``enumerate_groupings(order="cost")``
under load), and the answer is either the one the call gives with no limit or one that says
the limit cut it (status unknown, a core not minimal, a list not complete). The same again
with CP-SAT deciding (the propagation search switched off).

The import side (a solve decided by propagation leaves ortools unloaded) is in
tests/test_imports.py, which needs a fresh interpreter.
"""

from __future__ import annotations

import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import kfsem_csp as kf
from kfsem_csp import SolveStatus, violations
from kfsem_csp import deadline as deadline_module
from kfsem_csp.model.constraints.equality import EqualityChain
from kfsem_csp.reproduce import search
from kfsem_csp.reproduce.compiler import selecting_constraints
from kfsem_csp.reproduce.masks import MaskCache
from kfsem_csp.reproduce.pruning import propagate

ROOT = Path(__file__).resolve().parent.parent
LIMIT = 1.0  # seconds; the fake clock decides when they are up


class RunsOut:
    """A clock at 0 for its first ``after`` readings (the Deadline's own start is the
    first), then far past any deadline; ``after=None``: never runs out, just counts."""

    def __init__(self, after: int | None) -> None:
        self.after, self.readings = after, 0

    def __call__(self) -> float:
        self.readings += 1
        return 0.0 if self.after is None or self.readings <= self.after else 1e12


#: Each public call, given a model, a scene and a time limit.
CALLS: dict[str, Callable[[kf.TaskModel, kf.Scene, float], Any]] = {
    "solve": lambda m, s, t: kf.solve(m, s, time_limit=t),
    "solve(objective)": lambda m, s, t: kf.solve(m, s, objective=kf.Travel(), time_limit=t),
    "enumerate_groupings": lambda m, s, t: kf.enumerate_groupings(m, s, time_limit=t),
    "enumerate_groupings(order='cost')": lambda m, s, t: kf.enumerate_groupings(
        m, s, order="cost", objective=kf.Travel(), time_limit=t),
    "explain": lambda m, s, t: kf.explain(m, s, time_limit=t),
    "all_cores": lambda m, s, t: kf.all_cores(m, s, limit=3, time_limit=t),
    "corrections": lambda m, s, t: kf.corrections(m, s, time_limit=t),
    "repairs": lambda m, s, t: kf.repairs(m, s, time_limit=t),
    "plan_repetitions": lambda m, s, t: kf.plan_repetitions(m, s, time_limit=t),
}
SCENES = [("stacking", "case1"), ("stacking", "two_pairs"), ("serving", "banana_on_plate")]
MOST_RUNS = 16  # clock readings tried per call at its start and at its end
#: Calls that re-solve the serving scene hundreds of times (0.1 s a run): stacking alone.
SLOW_ON_SERVING = {"all_cores", "corrections", "repairs"}


def _explained(why: kf.results.Explanation | None) -> Any:
    if why is None:
        return None
    return why.status, tuple(c.id for c in why.core), why.minimal


def answer(result: Any) -> Any:
    """What a call answered, less the detail a time limit may leave out (closest objects)."""
    if isinstance(result, kf.results.Solution):
        return result.status, result.assignment, result.cost, _explained(result.explanation)
    if isinstance(result, kf.results.Explanation):
        return _explained(result)
    if isinstance(result, kf.results.Groupings):
        return result.status, result.complete, result.indices().tolist()
    return result.to_dict()


def cut_short(result: Any) -> bool:
    """Does the result say that the time limit cut it?"""
    if isinstance(result, kf.results.Solution):
        why = result.explanation
        return result.status is SolveStatus.UNKNOWN or (
            why is not None and (why.status is SolveStatus.UNKNOWN or not why.minimal))
    if isinstance(result, kf.results.Explanation):
        return result.status is SolveStatus.UNKNOWN or not result.minimal
    if isinstance(result, kf.results.RepetitionPlan):
        return result.status is SolveStatus.UNKNOWN and not result.optimal
    return not result.complete  # Groupings, Cores, Corrections, Repairs


def truthful(model: kf.TaskModel, scene: kf.Scene, result: Any, full: Any) -> bool:
    """What a cut result does claim holds: its groupings are valid ones."""
    if isinstance(result, kf.results.Groupings):
        return set(map(tuple, result.indices().tolist())) <= set(map(tuple, full[2]))
    if isinstance(result, kf.results.Solution) and result.status is SolveStatus.FEASIBLE:
        return violations(model, scene, result.assignment) == []
    if isinstance(result, kf.results.RepetitionPlan):
        return all(violations(model, scene, r.assignment) == [] for r in result.repetitions)
    return True


def readings_to_try(total: int) -> list[int]:
    """Every reading up to MOST_RUNS, the last MOST_RUNS (the explanation's reasons, the
    answer being built) and a dozen spread between."""
    spread = range(MOST_RUNS, total + 1, max(1, (total - MOST_RUNS) // 12 + 1))
    last = range(max(1, total - MOST_RUNS), total + 1)
    return sorted({*range(1, min(total, MOST_RUNS) + 1), *spread, *last})


@pytest.fixture
def clock(monkeypatch):
    def install(after: int | None) -> RunsOut:
        fake = RunsOut(after)
        monkeypatch.setattr(deadline_module, "now", fake)
        return fake
    return install


def _runs_out_everywhere(model, scene, call, clock) -> None:
    counting = clock(None)
    full = call(model, scene, LIMIT)
    reference, total = answer(full), counting.readings
    for after in readings_to_try(total):
        clock(after)
        try:
            result = call(model, scene, LIMIT)
        except deadline_module.TimeLimitReached:  # pragma: no cover  (what this test catches)
            pytest.fail(f"TimeLimitReached escaped when the time ran out at reading {after} "
                        f"of {total}")
        got = answer(result)
        assert got == reference or cut_short(result), (after, total, got, reference)
        assert truthful(model, scene, result, reference), (after, total, got)
        if after == 1:  # out before the first step: nothing is claimed
            assert cut_short(result), got


@pytest.mark.parametrize("task, name, call", [
    (task, name, call) for task, name in SCENES for call in CALLS
    if task == "stacking" or call not in SLOW_ON_SERVING])
def test_time_running_out_at_any_reading_never_escapes(bundled_models, bundled_scene, clock,
                                                       call, task, name):
    _runs_out_everywhere(bundled_models[task], bundled_scene(task, name), CALLS[call], clock)


@pytest.mark.parametrize("task, name", [("stacking", "case1"), ("stacking", "two_pairs")])
@pytest.mark.parametrize("call", ["solve", "enumerate_groupings",
                                  "enumerate_groupings(order='cost')", "plan_repetitions"])
def test_time_running_out_while_cp_sat_decides_never_escapes(bundled_models, bundled_scene,
                                                             clock, monkeypatch, call, task,
                                                             name):
    monkeypatch.setattr(search, "_by_propagation", lambda *args, **kwargs: None)
    _runs_out_everywhere(bundled_models[task], bundled_scene(task, name), CALLS[call], clock)


def test_a_deadline_passed_before_the_domains_computes_none_of_their_masks(
        bundled_models, bundled_scene, clock, monkeypatch):
    """Each unary mask reads the whole scene (100,000 objects: tens of ms each); they were
    all computed before the deadline was first checked."""
    model = bundled_models["serving"]
    masks = MaskCache(model, bundled_scene("serving", "scene1"))
    computed = []
    unary = masks.unary
    monkeypatch.setattr(masks, "unary", lambda c: computed.append(c.id) or unary(c))
    clock(1)
    deadline = deadline_module.Deadline(LIMIT)
    with pytest.raises(deadline_module.TimeLimitReached):
        propagate(tuple(model.object_groups), selecting_constraints(model), masks, deadline)
    assert computed == []


class Stuck:
    """Stands for one constraint's pairs among 100,000 objects (a relation's: 0.3-0.4 s that
    nothing interrupts): does not return until released, and records being called."""

    def __init__(self) -> None:
        self.release, self.called = threading.Event(), threading.Event()

    def __call__(self, *args, **kwargs):
        self.called.set()
        if not self.release.wait(60):
            raise AssertionError("never released: the caller waited for the step")
        raise AssertionError("its result must be dropped")


@pytest.mark.parametrize("call", list(CALLS))
def test_pairs_among_all_objects_that_outlast_the_limit_are_left_behind(
        bundled_models, bundled_scene, monkeypatch, call):
    stuck = Stuck()
    monkeypatch.setattr(EqualityChain, "pair_set", stuck)  # stacking's equal colours
    try:
        result = CALLS[call](bundled_models["stacking"], bundled_scene("stacking", "two_pairs"),
                             0.05)
        assert stuck.called.is_set() and cut_short(result)
        assert result.status is SolveStatus.UNKNOWN
    finally:
        stuck.release.set()


SLOW_IMPORT = f"""
import importlib.abc, importlib.machinery, sys, threading
import kfsem_csp as k

events, release = [], threading.Event()

class Slow(importlib.abc.MetaPathFinder):
    # ortools' CP-SAT, imported only once release is set: its first import took 1-3.6 s
    def find_spec(self, name, path, target=None):
        if name != "ortools.sat.python.cp_model":
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        execute = spec.loader.exec_module
        def exec_module(module):
            release.wait(10)
            events.append("import finished")
            execute(module)
        spec.loader.exec_module = exec_module
        return spec

sys.meta_path.insert(0, Slow())
model = k.load_model({str(ROOT / "models/stacking.json")!r})
if sys.argv[1] == "solve(objective)":  # CP-SAT builds the compiled problem's model
    scene = k.load_scene({str(ROOT / "instances/stacking/scenes/two_pairs.json")!r})
    answer = k.solve(model, scene, objective=k.Travel(), time_limit=0.05)
else:  # propagation proves there is none, then CP-SAT explores the subsets
    scene = k.load_scene({str(ROOT / "instances/stacking/scenes/case1.json")!r})
    answer = k.all_cores(model, scene, time_limit=0.05)
events.append("answered " + answer.status.value)
release.set()
for thread in threading.enumerate():
    if thread is not threading.current_thread():
        thread.join()
print(events)
"""


def test_a_first_import_of_ortools_that_outlasts_the_limit_is_left_behind(tmp_path):
    """Fresh processes (the only place where ortools is not imported yet), run side by side."""
    calls = ["solve(objective)", "all_cores"]
    running = [subprocess.Popen([sys.executable, "-c", SLOW_IMPORT, call], cwd=tmp_path,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for call in calls]
    for call, process in zip(calls, running):
        out, err = process.communicate(timeout=120)
        assert process.returncode == 0, err
        assert out.strip() == "['answered unknown', 'import finished']", call
