"""Benchmark: a time limit bounds every public call, set-up, imports and explanation included.

For each public call (``solve``, ``enumerate_groupings`` in both orders, ``explain``,
``all_cores``, ``corrections``, ``repairs``, ``plan_repetitions``) on large scenes, prints
the wall time against the limit, warm (a second call in the same process) and cold (the
first call in a fresh process, which pays the import of the solving modules and, where
CP-SAT runs, of ortools), and whether the bound holds: ``max(1.2 x limit, limit + 0.1 s)``
warm, ``limit + 0.5 s`` cold. The scenes (issue 24, item 10):

* 100,000-object infeasible stacking (no cube shares a colour with a cylinder) and serving
  (a banana on the plate) scenes, ``time_limit=0.5`` (and ``repairs`` with 2 s);
* 20,000 identical red cubes and cylinders (stacking), ``time_limit=0.5``;
* a 4,000-object infeasible stacking scene, ``solve(time_limit=0.05)``, which propagation
  decides: cold, it must not pay for importing ortools.

The scenes come from ``bench_scale.py``'s generators and are built before the clock starts,
once, in this process: the warm figures are the second call of each function (after a first
call on the same scene, and after the steps it left running at its deadline have ended:
``Deadline.within``); each cold figure is a child process that imports nothing but
``kfsem_csp`` and unpickles the scene before its one timed call. Then the
CP-SAT fallback: a 10,001-object sorting scene with the propagation search switched off, so
that CP-SAT decides, under ``time_limit=1``. Asserts nothing.

    python benchmarks/bench_time_limits.py [--cases stacking,serving,identical,small]
        [--calls solve,explain,...] [--no-cold] [--no-fallback]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import kfsem_csp as kf

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
# A cold child imports nothing but kfsem_csp before its call: the generators (which import
# the compiler) are imported by the parent alone, which hands each scene over pickled.


def _scene(kind: str, n: int) -> kf.Scene:
    import bench_scale

    return bench_scale.red_scene(n) if kind == "identical" else bench_scale.hopeless_scene(kind, n)


#: name -> (task, scene builder, limits in seconds)
CASES: dict[str, tuple[str, Callable[[], kf.Scene], tuple[float, ...]]] = {
    "stacking": ("stacking", lambda: _scene("stacking", 100_000), (0.5,)),
    "serving": ("serving", lambda: _scene("serving", 100_000), (0.5,)),
    "identical": ("stacking", lambda: _scene("identical", 20_000), (0.5,)),
    "small": ("stacking", lambda: _scene("stacking", 4_000), (0.05,)),
}
#: Extra limits for some calls (the issue's repairs with 2 s).
EXTRA_LIMITS = {"repairs": (2.0,)}


def _groupings(order: str) -> Callable[..., Any]:
    def call(model: kf.TaskModel, scene: kf.Scene, time_limit: float) -> Any:
        objective = kf.Travel() if order == "cost" else None
        return kf.enumerate_groupings(model, scene, order=order, objective=objective,
                                      time_limit=time_limit)
    return call


#: call name -> how to make it (looked up on kfsem_csp inside the timed span: cold pays it)
CALLS: dict[str, Callable[[], Callable[..., Any]]] = {
    "solve": lambda: kf.solve,
    "enumerate_groupings": lambda: _groupings("lexicographic"),
    "enumerate_groupings(order='cost')": lambda: _groupings("cost"),
    "explain": lambda: kf.explain,
    "all_cores": lambda: kf.all_cores,
    "corrections": lambda: kf.corrections,
    "repairs": lambda: kf.repairs,
    "plan_repetitions": lambda: kf.plan_repetitions,
}


def answer(result: Any) -> str:
    """What a call answered, in a few words."""
    status = getattr(result, "status", None)
    text = "?" if status is None else status.value
    if isinstance(result, kf.results.Groupings):
        text += f", {len(result.indices())} found"
    elif isinstance(result, kf.results.RepetitionPlan):
        text += f", {len(result)} repetitions"
    elif isinstance(result, kf.results.Solution) and result.explanation is not None:
        text += f", explanation {result.explanation.status.value}"
    return text


def timed_call(name: str, task: str, scene: kf.Scene, limit: float) -> tuple[float, str]:
    """Seconds of one call (its look-up on kfsem_csp included), and its answer."""
    model = kf.load_model(ROOT / "models" / f"{task}.json")
    start = time.perf_counter()
    try:
        result = answer(CALLS[name]()(model, scene, time_limit=limit))
    except kf.KfsemError as error:
        result = f"refused: {str(error).split(';')[0]}"
    except Exception as error:  # noqa: BLE001  (reported: a call must never raise here)
        result = f"RAISED {type(error).__name__}"
    return time.perf_counter() - start, result


def bound(limit: float, cold: bool) -> float:
    return limit + 0.5 if cold else max(1.2 * limit, limit + 0.1)


def report(case: str, name: str, limit: float, seconds: float, result: str, cold: bool,
           ortools: bool | None = None) -> bool:
    allowed = bound(limit, cold)
    held = seconds <= allowed
    loaded = "" if ortools is None else f", ortools {'loaded' if ortools else 'not loaded'}"
    print(f"{case:9s} {'cold' if cold else 'warm'} {name}(time_limit={limit:g}): "
          f"{seconds:6.3f} s <= {allowed:.2f} s {'ok' if held else 'MISSED'} "
          f"({result}{loaded})", flush=True)
    return held


def limits(case: str, name: str) -> tuple[float, ...]:
    return CASES[case][2] + (EXTRA_LIMITS.get(name, ()) if case != "small" else ())


def _fields(scene: kf.Scene) -> dict[str, Any]:
    """What makes the scene again, picklable (its attributes are a read-only view)."""
    fields = {f.name: getattr(scene, f.name) for f in dataclasses.fields(scene)}
    return {**fields, "attributes": dict(scene.attributes)}


def _steps_left_behind_finish() -> None:
    """Wait for the steps a call left running at its deadline (Deadline.within): the next
    call would share the two cores with them."""
    for thread in threading.enumerate():
        if thread.name == "kfsem step":
            thread.join()


def warm(cases: list[str], calls: list[str], folder: Path) -> list[str]:
    """Each case's scene built (and pickled into ``folder`` for the cold children), then
    every call twice, the second one timed."""
    missed = []
    for case in cases:
        task, build, _ = CASES[case]
        scene = build()
        (folder / f"{case}.pickle").write_bytes(pickle.dumps(_fields(scene)))
        for name in calls:
            for limit in limits(case, name):
                timed_call(name, task, scene, limit)  # the first call: imports, caches
                _steps_left_behind_finish()
                seconds, result = timed_call(name, task, scene, limit)
                if not report(case, name, limit, seconds, result, cold=False):
                    missed.append(f"{case} warm {name}({limit:g})")
    return missed


def cold(cases: list[str], calls: list[str], folder: Path) -> list[str]:
    missed = []
    for case in cases:
        for name in calls:
            for limit in limits(case, name):
                done = subprocess.run([sys.executable, __file__, "--child", case, name,
                                       str(limit), str(folder / f"{case}.pickle")],
                                      capture_output=True, text=True, check=False)
                lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
                if done.returncode or not lines:
                    print(f"{case} cold {name}: child failed: {done.stderr.strip()[-300:]}")
                    missed.append(f"{case} cold {name}({limit:g})")
                    continue
                got = json.loads(lines[-1])
                if not report(case, name, limit, got["seconds"], got["result"], cold=True,
                              ortools=got["ortools"]):
                    missed.append(f"{case} cold {name}({limit:g})")
    return missed


def child(case: str, name: str, limit: float, pickled: Path) -> None:
    """One cold call in this fresh process: the scene unpickled first, then the call timed."""
    scene = kf.Scene(**pickle.loads(pickled.read_bytes()))
    assert "ortools" not in sys.modules, "a cold child must not have ortools loaded yet"
    seconds, result = timed_call(name, CASES[case][0], scene, limit)
    print(json.dumps({"seconds": seconds, "result": result,
                      "ortools": "ortools" in sys.modules}), flush=True)


def fallback() -> None:
    """solve() of a large sorting scene when propagation is switched off and CP-SAT decides."""
    from bench_reproduction import sorting_scene

    from kfsem_csp.reproduce import search

    model = kf.load_model(ROOT / "models" / "sorting.json")
    scene = sorting_scene(10_000)
    original = search._by_propagation
    search._by_propagation = lambda *args, **kwargs: None  # what happens when it gives up
    try:
        start = time.perf_counter()
        result = kf.solve(model, scene, time_limit=1.0)
        seconds = time.perf_counter() - start
    finally:
        search._by_propagation = original
    report("fallback", "solve, CP-SAT deciding", 1.0, seconds,
           f"{answer(result)}, decided by {result.decided_by}", cold=False)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    parser.add_argument("--cases", default=",".join(CASES), type=lambda t: t.split(","))
    parser.add_argument("--calls", default=",".join(CALLS), type=lambda t: t.split(","))
    parser.add_argument("--no-cold", action="store_true")
    parser.add_argument("--no-fallback", action="store_true")
    args = parser.parse_args(argv)
    if args.child:
        case, name, limit, pickled = args.child
        child(case, name, float(limit), Path(pickled))
        return
    import bench_scale

    print(f"machine: {bench_scale.machine()}, {time.strftime('%Y-%m-%d')}", flush=True)
    small_calls = [c for c in args.calls if c == "solve"]
    big = [c for c in args.cases if c != "small"]
    with tempfile.TemporaryDirectory() as folder:
        missed = warm(big, args.calls, Path(folder))
        if "small" in args.cases:
            missed += warm(["small"], small_calls, Path(folder))
        if not args.no_cold:
            missed += cold(big, args.calls, Path(folder))
            if "small" in args.cases:
                missed += cold(["small"], small_calls, Path(folder))
    if not args.no_fallback:
        fallback()
    print(f"bound missed by {len(missed)} case(s)" + (": " + "; ".join(missed) if missed else ""))


if __name__ == "__main__":
    main()
