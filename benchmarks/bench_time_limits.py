"""Benchmark: a time limit bounds the whole call, set-up and explanation included.

Prints, for 2,000-object infeasible scenes, the wall time of ``solve``, ``explain`` and
``enumerate_groupings`` under a 0.05 s time limit (target: back within 0.5 s) and what each
answered (status unknown, or a core marked not minimal). Asserts nothing.

    python benchmarks/bench_time_limits.py
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

from bench_reproduction import COLORS, serving_scene, stacking_scene

import kfsem_csp as kf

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


if __name__ == "__main__":
    main()
