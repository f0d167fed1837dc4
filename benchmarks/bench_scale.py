"""Benchmark: how reproduction scales from 100 to 100,000 objects, beside the paper's peers.

Prints measured figures; asserts nothing. Targets on the 2-core reference machine:

* solve() on 10,000 objects in <= 300 ms, and on 100,000 objects in <= 3 s with a
  peak RSS of <= 4 GB (stacking, sorting and serving scenes);
* explain() of an infeasible 10,000-object stacking scene in <= 1 s;
* enumeration of >= 1,000,000 groupings/s as index rows
  (``enumerate_groupings(...).indices()``) and >= 200,000/s as Solutions;
* a growth exponent (least-squares slope of log time, and of log peak RSS, against
  log N over the sizes >= 1,000 that finished) of <= 1.2.

Every measurement runs in a child process of its own (this script, in a hidden
``--child`` mode) so that its peak RSS (``ru_maxrss``) is its own; the child builds
the scene (not timed), then times the call: the median of ``--repeat`` runs up to
10,000 objects (fewer when the runs would take over half of ``--timeout``), one run
above. Peak RSS includes the interpreter, numpy and ortools (about 170 MB). The peers
are the candidate matrix of section 3.6 (``kfsem_csp.verify.candidate_matrix``) and
python-constraint (``pip install python-constraint``, optional), given the same CSP as
in ``bench_reproduction.py``, whose scene generators this script reuses.

``--cheapest`` also times the cost-optimal grouping (``solve(objective=Travel())``, which
always uses CP-SAT) on the same scenes, with no target: what it costs, or the error it
gives, at each size. ``--helpers`` also times, with no target, what an operator asks of a
failed scene, ``corrections()`` and ``repairs()`` on the explain scenes, and
``plan_repetitions()`` on the solve() scenes, at each size.

    python benchmarks/bench_scale.py [--sizes 100,1000,10000,100000] [--tasks stacking,sorting]
        [--repeat 5] [--timeout 300] [--peers-up-to 10000] [--plot scale.png] [--quick]
        [--cheapest] [--helpers]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_reproduction as bench  # noqa: E402  (found through the line above)

import kfsem_csp as kf  # noqa: E402
from kfsem_csp.reproduce.compiler import compile_problem  # noqa: E402
from kfsem_csp.reproduce.masks import MaskCache  # noqa: E402
from kfsem_csp.reproduce.search import search_by  # noqa: E402
from kfsem_csp.results import TargetMaker  # noqa: E402
from kfsem_csp.verify.candidate_matrix import reference_groupings  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("stacking", "sorting", "serving")
DEFAULT_SIZES = (100, 1_000, 10_000, 100_000)
QUICK_SIZES = (100, 1_000)
REPEATED_UP_TO = 10_000  # objects; larger scenes are timed once
FIT_FROM = 1_000  # smallest N in the growth exponent
#: Series: ours, then the peers. The key is what --child gets.
SERIES = {"ours": "kfsem-csp", "matrix": "candidate matrix", "pc": "python-constraint"}
PEERS = ("matrix", "pc")
EXPLAIN_SIZES = (2_000, 10_000)
ENUMERATION_SIZES = (200, 1_000)  # 100 x 100 and 500 x 500 red cubes and cylinders
TARGET_SECONDS = {10_000: 0.3, 100_000: 3.0}
TARGET_RSS_MB = 4_000


# ---------------------------------------------------------------------- the child


def peak_rss_kb() -> int:
    """This process's peak resident set size, in kilobytes."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak // 1024 if sys.platform == "darwin" else peak  # bytes on macOS


def serving_boxes(n: int) -> int:
    """Boxes of 19 fruits for a serving scene of about n objects (20 a box, 2 fixed)."""
    return max(1, round((n - 2) / 20))


def task_scene(task: str, n: int) -> kf.Scene:
    if task == "stacking":
        return bench.stacking_scene(n, bench.COLORS, bench.COLORS)
    if task == "sorting":
        return bench.sorting_scene(n)
    if task == "serving":
        return bench.serving_scene(serving_boxes(n), 19, "lemon")
    raise SystemExit(f"unknown task {task!r}; give one of {', '.join(TASKS)}")


def load(task: str) -> kf.TaskModel:
    return kf.load_model(ROOT / "models" / f"{task}.json")


def first_clause(error: BaseException) -> str:
    return str(error).split(";")[0]


def median_runs(function: Callable[[], Any], repeat: int, budget: float) -> tuple[float, int, Any]:
    """Median seconds of up to ``repeat`` calls, the calls made and the last result.

    Stops early when one more call would probably take the total past ``budget`` seconds.
    """
    times: list[float] = []
    result = None
    while len(times) < max(1, repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
        if sum(times) + times[-1] > budget:
            break
    return statistics.median(times), len(times), result


class Child:
    """One measurement in this process: build the scene, then time one call."""

    def __init__(self, repeat: int, timeout: float) -> None:
        self.started = time.perf_counter()
        self.repeat, self.timeout = repeat, timeout

    def left(self) -> float:
        """Seconds until the parent's timeout, less a margin to report in: 5 % of it, at
        least 5 s (a call may answer shortly after its limit, a child's exit frees a large
        scene, and the interpreter's start is not counted here)."""
        margin = max(5.0, 0.05 * self.timeout)
        return max(1.0, self.timeout - (time.perf_counter() - self.started) - margin)

    def measure(self, n: int, function: Callable[[], Any]) -> tuple[float, int, Any]:
        repeat = self.repeat if n <= REPEATED_UP_TO else 1
        budget = self.timeout / 2 - (time.perf_counter() - self.started)
        return median_runs(function, repeat, budget)


def hopeless_scene(task: str, n: int) -> kf.Scene:
    """A scene with no grouping: for stacking no cube shares a colour with a cylinder; for
    serving the plate holds a banana (no sphere)."""
    if task == "serving":
        return bench.serving_scene(serving_boxes(n), 19, "banana")
    return bench.stacking_scene(n, bench.COLORS[:3], bench.COLORS[3:6])


EXPLAINED = {"stacking": "no cube shares a colour with a cylinder",
             "serving": "a banana on the plate"}


def red_scene(n: int) -> kf.Scene:
    """n/2 red cubes and n/2 red cylinders: (n/2)^2 stacking groupings."""
    return bench.stacking_scene(n, ["red"], ["red"])


Described = tuple[str, bool, int | None]  # detail, finished (a real answer), groupings counted


def describe_solution(solution: kf.results.Solution) -> Described:
    if solution.status is kf.SolveStatus.UNKNOWN:
        return "unknown (the time limit came first)", False, None
    return solution.status.value, True, None


def describe_explanation(explanation: kf.results.Explanation) -> Described:
    minimal = "" if explanation.minimal else ", not minimal (time limit)"
    core = [c.id for c in explanation.core]
    return (f"{explanation.status.value}, core {core}{minimal}",
            explanation.status is not kf.SolveStatus.UNKNOWN, None)


def describe_fixes(found: kf.results.Corrections | kf.results.Repairs) -> Described:
    if found.status is kf.SolveStatus.UNKNOWN:
        return "unknown (the time limit came first)", False, None
    if not found.items:
        return found.status.value, True, None
    first = found.items[0]
    shown = ([c.id for c in first.relaxed] if isinstance(first, kf.results.Correction)
             else list(first.sentences()[:-1]))
    return f"first {shown}" + ("" if found.complete else ", not complete (time limit)"), True, None


def describe_plan(plan: kf.results.RepetitionPlan) -> Described:
    proven = ("proven the most" if plan.optimal
              else "not proven the most (time limit)" if plan.status is kf.SolveStatus.UNKNOWN
              else "not proven the most (a greedy plan: too many to pack)")
    return (f"{len(plan)} repetitions, {proven}",
            plan.status is not kf.SolveStatus.UNKNOWN or len(plan) > 0, None)


def describe_count(count: int) -> Described:
    return f"{count:,} groupings", True, count


@dataclass(frozen=True)
class Job:
    """What a child measures: the scene it builds, the timed call, and how to report it."""

    scene: Callable[[str, int], kf.Scene]
    call: Callable[[kf.TaskModel, kf.Scene, Child], Any]
    describe: Callable[[Any], Described]


JOBS = {
    "ours": Job(task_scene, lambda m, s, c: kf.solve(m, s, time_limit=c.left()),
                describe_solution),
    "matrix": Job(task_scene, lambda m, s, c: reference_groupings(m, s),
                  lambda found: describe_count(len(found))),
    "pc": Job(task_scene, lambda m, s, c: bench.python_constraint_solver(m, s, every=False),
              lambda found: ("a grouping" if found else "none", True, None)),
    "cheapest": Job(task_scene,
                    lambda m, s, c: kf.solve(m, s, objective=kf.Travel(), time_limit=c.left()),
                    describe_solution),
    "explain": Job(hopeless_scene,
                   lambda m, s, c: kf.explain(m, s, time_limit=c.left()), describe_explanation),
    "corrections": Job(hopeless_scene,
                       lambda m, s, c: kf.corrections(m, s, time_limit=c.left()),
                       describe_fixes),
    "repairs": Job(hopeless_scene, lambda m, s, c: kf.repairs(m, s, time_limit=c.left()),
                   describe_fixes),
    "repetitions": Job(task_scene,
                       lambda m, s, c: kf.plan_repetitions(m, s, time_limit=c.left()),
                       describe_plan),
    "enumerate-rows": Job(lambda task, n: red_scene(n),
                          lambda m, s, c: len(kf.enumerate_groupings(m, s).indices()),
                          describe_count),
    "enumerate-solutions": Job(lambda task, n: red_scene(n),
                               lambda m, s, c: sum(1 for _ in kf.enumerate_groupings(m, s)),
                               describe_count),
}


def child_main(kind: str, task: str, n: int, repeat: int, timeout: float) -> None:
    """The hidden --child mode: build the scene, time the call, print one JSON line."""
    child = Child(repeat, timeout)
    if kind == "pc" and bench.python_constraint is None:
        print(json.dumps({"missing": True, "rss_kb": peak_rss_kb()}), flush=True)
        return
    job = JOBS[kind]
    report: dict[str, Any] = {}
    try:
        model, scene = load(task), job.scene(task, n)
        report = {"objects": scene.n_objects, "start_rss_kb": peak_rss_kb()}
        seconds, runs, result = child.measure(n, lambda: job.call(model, scene, child))
        detail, finished, count = job.describe(result)
        report.update(seconds=seconds, runs=runs, detail=detail, finished=finished, count=count)
    except kf.KfsemError as error:
        report["gave_up"] = first_clause(error)
    print(json.dumps({**report, "rss_kb": peak_rss_kb()}), flush=True)


# ---------------------------------------------------------------------- the parent


@dataclass
class Outcome:
    """What one child reported, or why it did not."""

    objects: int | None = None
    seconds: float | None = None
    runs: int = 0
    rss_kb: int | None = None
    start_rss_kb: int | None = None
    detail: str = ""
    count: int | None = None
    finished: bool = False
    problem: str | None = None  # "gave up: ...", "timed out", "failed: ...", "not run ..."

    @property
    def measured(self) -> bool:
        return self.problem is None and self.seconds is not None


def describe_death(returncode: int, stderr: str) -> str:
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    last = lines[-1].strip() if lines else ""
    if returncode < 0:
        name = signal.Signals(-returncode).name
        hint = " (out of memory?)" if -returncode == signal.SIGKILL else ""
        return f"failed: killed by {name}{hint}" + (f"; {last}" if last else "")
    return f"failed: exit status {returncode}" + (f"; {last}" if last else "")


def run_child(kind: str, name: str, n: int, args: argparse.Namespace) -> Outcome:
    """Run one measurement in a fresh process of this script, with a timeout."""
    command = [sys.executable, str(Path(__file__).resolve()), "--child", kind, name, str(n),
               "--repeat", str(args.repeat), "--timeout", str(args.timeout)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=args.timeout,
                              check=False)
    except subprocess.TimeoutExpired:
        return Outcome(problem=f"timed out (> {args.timeout:g} s)")
    reports = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not reports:
        return Outcome(problem=describe_death(done.returncode, done.stderr))
    report = json.loads(reports[-1])
    if report.get("missing"):
        return Outcome(problem="not installed (pip install python-constraint)")
    if "gave_up" in report:
        return Outcome(objects=report.get("objects"), rss_kb=report["rss_kb"],
                       problem=f"gave up: {report['gave_up']}")
    return Outcome(objects=report["objects"], seconds=report["seconds"], runs=report["runs"],
                   rss_kb=report["rss_kb"], start_rss_kb=report["start_rss_kb"],
                   detail=report["detail"], count=report.get("count"),
                   finished=report["finished"])


def milliseconds(seconds: float) -> str:
    if seconds < 0.01:  # paper-size solves differ in the second decimal
        return f"{seconds * 1000:.2f} ms"
    return f"{seconds * 1000:,.1f} ms" if seconds < 10 else f"{seconds:,.2f} s"


def megabytes(kb: int) -> str:
    return f"{kb / 1024:,.0f} MB"


def outcome_text(outcome: Outcome) -> str:
    if outcome.problem is not None:
        return outcome.problem
    assert outcome.seconds is not None and outcome.rss_kb is not None
    runs = "one run" if outcome.runs == 1 else f"median of {outcome.runs}"
    start = "" if outcome.start_rss_kb is None else f", {megabytes(outcome.start_rss_kb)} before the call"
    return (f"{milliseconds(outcome.seconds)} ({runs}), {outcome.detail}, "
            f"peak RSS {megabytes(outcome.rss_kb)}{start}")


def solve_target(n: int) -> str:
    if n not in TARGET_SECONDS:
        return ""
    memory = f", peak RSS <= {TARGET_RSS_MB / 1000:g} GB" if n >= 100_000 else ""
    seconds = TARGET_SECONDS[n]
    shown = f"{seconds * 1000:g} ms" if seconds < 1 else f"{seconds:g} s"
    return f" (target <= {shown}{memory})"


Results = dict[tuple[str, str], list[tuple[int, Outcome]]]  # (task, series) -> [(N, outcome)]


def measure_solve(args: argparse.Namespace) -> Results:
    """solve() and the peers on every task and size, one child each."""
    results: Results = {}
    print(f"solve() at N = {', '.join(f'{n:,}' for n in args.sizes)}, each in its own process "
          f"(timeout {args.timeout:g} s):")
    for task in args.tasks:
        for n in args.sizes:
            for series in SERIES:
                outcome = peer_not_run(series, n, args) or run_child(series, task, n, args)
                results.setdefault((task, series), []).append((n, outcome))
                objects = "" if outcome.objects is None else f"{outcome.objects:,} objects"
                target = solve_target(n) if series == "ours" else ""
                print(f"  solve {task:8s} N={n:<7,} {objects:15s} {SERIES[series]:18s}: "
                      f"{outcome_text(outcome)}{target}", flush=True)
    return results


def peer_not_run(series: str, n: int, args: argparse.Namespace) -> Outcome | None:
    """Why a peer is not run at this size, if it is not."""
    if series not in PEERS:
        return None
    if series == "pc" and bench.python_constraint is None:
        return Outcome(problem="not installed (pip install python-constraint)")
    if n > args.peers_up_to:
        return Outcome(problem=f"not run ({n:,} x {n:,}; above --peers-up-to {args.peers_up_to:,})")
    return None


def slope(points: list[tuple[float, float]]) -> float:
    """Least-squares slope of log y against log x."""
    x = np.log([p[0] for p in points])
    y = np.log([p[1] for p in points])
    return float(np.polyfit(x, y, 1)[0])


def growth(results: Results) -> None:
    """The growth exponents of time and of peak RSS, per task and series."""
    print(f"Growth exponent (least-squares slope of log y against log N, sizes >= {FIT_FROM:,} "
          "that finished; target <= 1.2):")
    for (task, series), rows in results.items():
        used = [(n, o) for n, o in rows if n >= FIT_FROM and o.measured and o.finished]
        sizes = ", ".join(f"{n:,}" for n, _ in used) or "none"
        label = f"  growth {task:8s} {SERIES[series]:18s}"
        if len(used) < 2:
            print(f"{label} time and peak RSS: n/a (needs two finished sizes >= {FIT_FROM:,}; "
                  f"finished: {sizes})")
            continue
        for what, value in (("time", lambda o: o.seconds), ("peak RSS", lambda o: o.rss_kb)):
            exponent = slope([(o.objects or n, value(o)) for n, o in used])
            print(f"{label} {what:8s}: {exponent:5.2f} over N = {sizes}")


def first_grouping_only(model: kf.TaskModel, scene: kf.Scene) -> Any:
    """What solve() does before it composes the targets: type the scene, compile, search."""
    return search_by(compile_problem(model, scene, masks=MaskCache(model, scene)), limit=1)


def warm_medians(functions: dict[str, Callable[[], Any]]) -> dict[str, float]:
    """Milliseconds per function: the least of three medians of 200 calls, after 300
    warm-up calls. The functions take turns in each round, so that the machine's changes
    of speed (it varies about 2x within minutes) fall on all of them alike."""
    for function in functions.values():
        for _ in range(300):
            function()
    medians: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(3):
        for name, function in functions.items():
            times = []
            for _ in range(200):
                start = time.perf_counter()
                function()
                times.append(time.perf_counter() - start)
            medians[name].append(statistics.median(times))
    return {name: min(values) * 1000 for name, values in medians.items()}


def measure_start_up(args: argparse.Namespace) -> None:
    """At N = 100, warm and in this one process: solve(), the grouping alone (solve without
    composing the targets' poses), composing the targets of that grouping alone, and the
    peers (which compose none): the candidate matrix (every grouping) and python-constraint
    (one grouping)."""
    if 100 not in args.sizes:
        return
    print("Start-up at N = 100, warm, in this process (least of 3 medians of 200 calls, "
          "taking turns):")
    for task in args.tasks:
        model, scene = load(task), task_scene(task, 100)
        rows = first_grouping_only(model, scene)[0]
        functions: dict[str, Callable[[], Any]] = {
            "solve": lambda: kf.solve(model, scene),
            "grouping": lambda: first_grouping_only(model, scene),
            "targets": lambda: TargetMaker(model, scene).solution(rows[0]),
            "matrix": lambda: reference_groupings(model, scene)}
        if bench.python_constraint is not None:
            functions["pc"] = lambda: bench.python_constraint_solver(model, scene, every=False)
        ms = warm_medians(functions)
        line = (f"  {task:8s} solve() {ms['solve']:.3f} ms; the grouping alone "
                f"{ms['grouping']:.3f} ms, composing its targets alone {ms['targets']:.3f} ms; "
                f"candidate matrix (every grouping, no poses) {ms['matrix']:.3f} ms")
        if "pc" in ms:
            line += f"; python-constraint (a grouping, no poses) {ms['pc']:.3f} ms"
        print(line)


def measure_cheapest(args: argparse.Namespace) -> None:
    """The cost-optimal grouping (CP-SAT) on the solve() scenes, when asked for."""
    if not args.cheapest:
        return
    for task in args.tasks:
        for n in args.sizes:
            outcome = run_child("cheapest", task, n, args)
            print(f"solve(objective=Travel()) {task:8s} N={n:<7,}: {outcome_text(outcome)}",
                  flush=True)


def measure_helpers(args: argparse.Namespace) -> None:
    """What an operator asks of a failed scene, and the most repetitions, when asked for."""
    if not args.helpers:
        return
    for kind in ("corrections", "repairs"):
        for task, what in EXPLAINED.items():
            for n in args.sizes:
                outcome = run_child(kind, task, n, args)
                print(f"{kind}() {task}, {n:,} objects, {what}: {outcome_text(outcome)}",
                      flush=True)
    for task in args.tasks:
        for n in args.sizes:
            outcome = run_child("repetitions", task, n, args)
            print(f"plan_repetitions() {task:8s} N={n:<7,}: {outcome_text(outcome)}", flush=True)


def measure_explain(args: argparse.Namespace) -> None:
    for task, what in EXPLAINED.items():
        for n in EXPLAIN_SIZES:
            label = f"explain() {task}, {n:,} objects, {what}"
            if args.quick and n > 2_000:
                print(f"{label}: skipped (--quick)")
                continue
            target = " (target <= 1 s)" if n == 10_000 else ""
            print(f"{label}: {outcome_text(run_child('explain', task, n, args))}{target}",
                  flush=True)


def measure_enumeration(args: argparse.Namespace) -> None:
    for n in ENUMERATION_SIZES:
        for how, what, target in (("rows", "indices() as index rows", "1,000,000"),
                                  ("solutions", "iterated as Solutions", "200,000")):
            label = f"enumerate_groupings() stacking, {n:,} red objects, {what}"
            if args.quick and n > 200:
                print(f"{label}: skipped (--quick)")
                continue
            outcome = run_child(f"enumerate-{how}", "stacking", n, args)
            rate = ""
            if outcome.measured and outcome.count is not None and outcome.seconds:
                rate = f", {outcome.count / outcome.seconds:,.0f} groupings/s"
            print(f"{label}: {outcome_text(outcome)}{rate} (target >= {target}/s)", flush=True)


def machine() -> str:
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return (f"{platform.machine()}, {platform.processor() or 'cpu'}, {os.cpu_count()} cores, "
            f"{memory:.0f} GiB, Python {platform.python_version()}, "
            f"ortools {__import__('ortools').__version__}")


def plot(results: Results, path: Path, title: str) -> None:
    """Time and peak RSS against N, log-log: solid lines for ours, dashed for the peers."""
    try:
        import matplotlib
    except ImportError:
        print(f"plot: not written to {path} (matplotlib is not installed)")
        return
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (times, memory) = plt.subplots(1, 2, figsize=(12, 5))
    colors = {task: f"C{k}" for k, task in enumerate(TASKS)}
    styles = {"ours": ("-", "o"), "matrix": ("--", "s"), "pc": ("--", "^")}
    for (task, series), rows in results.items():
        done = [(o.objects or n, o) for n, o in rows if o.measured]
        if not done:
            continue
        line, marker = styles[series]
        style = {"color": colors[task], "linestyle": line, "marker": marker,
                 "label": f"{task}, {SERIES[series]}"}
        times.plot([n for n, _ in done], [o.seconds for _, o in done], **style)
        memory.plot([n for n, _ in done], [o.rss_kb / 1024 for _, o in done], **style)
    times.plot(list(TARGET_SECONDS), list(TARGET_SECONDS.values()), "k*", markersize=12,
               linestyle="none", label="solve() targets")
    memory.axhline(TARGET_RSS_MB, color="k", linestyle=":", label="4 GB target")
    for axes, label in ((times, "solve() time (s)"), (memory, "peak RSS (MB)")):
        axes.set_xscale("log")
        axes.set_yscale("log")
        axes.set_xlabel("objects in the scene (N)")
        axes.set_ylabel(label)
        axes.grid(True, which="both", alpha=0.3)
        axes.legend(fontsize=7)
    figure.suptitle(f"kfsem-csp reproduction scaling on {title}", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    print(f"plot: written to {path}")


def comma_list(text: str) -> list[str]:
    return [part.strip() for part in text.split(",") if part.strip()]


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--sizes", type=lambda s: [int(p.replace("_", "")) for p in comma_list(s)],
                        default=None, help="comma list of object counts N "
                        "(default 100,1000,10000,100000)")
    parser.add_argument("--tasks", type=comma_list, default=list(TASKS),
                        help="comma list of tasks (default stacking,sorting,serving)")
    parser.add_argument("--repeat", type=int, default=5,
                        help=f"timed runs per measurement up to {REPEATED_UP_TO:,} objects (median)")
    parser.add_argument("--timeout", type=float, default=300.0,
                        help="seconds per child process (default 300)")
    parser.add_argument("--peers-up-to", type=int, default=10_000,
                        help="largest N the peers are run at (default 10000)")
    parser.add_argument("--plot", type=Path, default=None, metavar="PATH",
                        help="write a two-panel PNG of time and peak RSS against N")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: sizes 100,1000, explain at 2,000 objects only, "
                        "enumeration of 10,000 groupings only")
    parser.add_argument("--cheapest", action="store_true",
                        help="also time the cost-optimal grouping, solve(objective=Travel())")
    parser.add_argument("--helpers", action="store_true",
                        help="also time corrections(), repairs() and plan_repetitions()")
    parser.add_argument("--child", nargs=3, metavar=("KIND", "TASK", "N"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.sizes is None:
        args.sizes = list(QUICK_SIZES if args.quick else DEFAULT_SIZES)
    if args.quick:
        args.sizes = [n for n in args.sizes if n <= REPEATED_UP_TO]
    unknown = [t for t in args.tasks if t not in TASKS]
    if unknown:
        parser.error(f"unknown tasks {unknown}; give some of {','.join(TASKS)}")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_arguments(argv)
    if args.child is not None:
        kind, name, n = args.child
        child_main(kind, name, int(n), args.repeat, args.timeout)
        return
    title = machine()
    print(f"machine: {title}")
    results = measure_solve(args)
    growth(results)
    measure_start_up(args)
    measure_cheapest(args)
    measure_helpers(args)
    measure_explain(args)
    measure_enumeration(args)
    if args.plot is not None:
        plot(results, args.plot, title)


if __name__ == "__main__":
    main()
