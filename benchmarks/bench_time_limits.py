"""Benchmark: a time limit bounds the whole call, set-up and explanation included.

Prints, for 2,000-object infeasible scenes, the wall time of ``solve``, ``explain`` and
``enumerate_groupings`` under a 0.05 s time limit (target: back within 0.5 s) and what each
answered (status unknown, or a core marked not minimal). Asserts nothing.

Then the CP-SAT fallback: a 10,001-object sorting scene with the propagation search switched
off, so that CP-SAT decides, under ``time_limit=1`` (target: back within about 1 s, though
CP-SAT spends longer loading the model; ``reproduce.search.run_solver``).

    python benchmarks/bench_time_limits.py
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

from bench_reproduction import COLORS, serving_scene, sorting_scene, stacking_scene

import kfsem_csp as kf
from kfsem_csp.reproduce import search

ROOT = Path(__file__).resolve().parent.parent
LIMIT = 0.05


def _timed(function):
    start = time.perf_counter()
    result = function()
    return time.perf_counter() - start, result


def _answer(result) -> str:
    if isinstance(result, kf.Solution):
        why = result.explanation
        detail = "" if why is None else f", explanation {why.status.value}, minimal={why.minimal}"
        return f"{result.status.value}{detail}"
    if isinstance(result, kf.Explanation):
        return f"{result.status.value}, minimal={result.minimal}, core of {len(result.core)}"
    return f"{result.status.value}, complete={result.complete}, {len(result)} found"


def main() -> None:
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
          f"Python {platform.python_version()}, ortools {__import__('ortools').__version__}")
    cases = [("stacking", stacking_scene(2000, COLORS[:3], COLORS[3:6])),
             ("serving", serving_scene(100, 19, "banana"))]
    for task, scene in cases:
        model = kf.load_model(ROOT / "models" / f"{task}.json")
        for name, call in [("solve", kf.solve), ("explain", kf.explain),
                           ("enumerate_groupings", kf.enumerate_groupings)]:
            seconds, result = _timed(lambda: call(model, scene, time_limit=LIMIT))
            print(f"{scene.n_objects:,}-object {task} scene, {name}(time_limit={LIMIT}): "
                  f"{seconds * 1000:.0f} ms ({_answer(result)}; target <= 500 ms)")
        seconds, result = _timed(lambda: kf.explain(model, scene))
        print(f"{scene.n_objects:,}-object {task} scene, explain() without a limit: "
              f"{seconds * 1000:.0f} ms ({_answer(result)})")


def fallback() -> None:
    """solve() of a large sorting scene when propagation is switched off and CP-SAT decides."""
    model = kf.load_model(ROOT / "models" / "sorting.json")
    scene = sorting_scene(10_000)
    original = search._by_propagation
    search._by_propagation = lambda *args, **kwargs: None  # what happens when it gives up
    try:
        seconds, result = _timed(lambda: kf.solve(model, scene, time_limit=1.0))
    finally:
        search._by_propagation = original
    print(f"{scene.n_objects:,}-object sorting scene, CP-SAT deciding, solve(time_limit=1): "
          f"{seconds * 1000:.0f} ms ({_answer(result)}, decided by {result.decided_by})")


if __name__ == "__main__":
    main()
    fallback()
