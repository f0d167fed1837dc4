"""Benchmark: how well learning recovers a task's intent from imperfect demonstrations.

For every task of scripted_demonstrator.TASKS (the paper's stacking, sorting and serving, and
red_next_to_blue_box and increasing_tower) and every setting of GRID, each seed gives one set
of scripted demonstrations (learned with the default LearningConfig) and the same test scenes
for every setting. A scene is **exact** when the groupings enumerate_groupings returns,
projected onto the task's roles, are the intended groupings of the brute-force scorer; a
learning error, or a model whose object-centric keyframe groups do not match the roles,
makes every scene of its run not exact. See docs/generalization.md.

Prints the machine and date, a table (tasks x settings, scene-exact %), the share of runs
that learned, micro-averaged precision/recall of groupings, the scenes a learner keeping the
paper's discrete rule can reach at most (the intent narrowed by what every demonstration
showed alike, scripted_demonstrator.Shared), how scene-exact changes with more
demonstrations (paired by seed, with its standard error) and one example per failure kind;
asserts nothing. The default grid (20 seeds x 20 scenes x 10 settings x 5 tasks, 1,000 learning
runs and 20,000 scenes) ran in 88 s on the 2-core reference machine with ``--jobs 2`` (the
default), well under the 15-minute budget, so no scenes were cut. ``--jobs 1`` gives the same
numbers: the results are collected in grid order and every draw comes from a seeded generator.
``--variation V`` and ``--teacher varied`` (a teacher who varies what the intent leaves free,
scripted_demonstrator.Settings.teacher) apply to every setting of the grid; the CSV gets a
``teacher`` column only when it is not the default ``random``.

    python benchmarks/bench_generalization.py [--quick] [--seeds 20] [--scenes 20] [--jobs 2]
        [--variation V] [--teacher {random,varied}] [--csv results.csv]
        [--plot docs/pictures/generalization.png]
"""

from __future__ import annotations

import argparse
import csv
import datetime
import functools
import multiprocessing
import os
import platform
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run as a script from anywhere

from scripted_demonstrator import (  # noqa: E402
    TASKS,
    TEACHERS,
    Settings,
    Shared,
    Task,
    demonstrations_and_roles,
    intended_groupings,
    scene_settings,
    shared_by_all,
    test_scenes,
)

import kfsem_csp as kf  # noqa: E402

GRID: tuple[tuple[str, Settings], ...] = (
    ("3 demos 1mm", Settings()),
    ("3 demos 5mm", Settings(position_noise=0.005)),
    ("8 demos 5mm", Settings(demonstrations=8, position_noise=0.005)),
    ("3 demos 10mm", Settings(position_noise=0.010)),
    ("2 demos 1mm", Settings(demonstrations=2)),
    ("regrasp", Settings(regrasp=True)),
    ("6 distractors", Settings(distractors=6)),
    ("10 distractors", Settings(distractors=10)),
    ("10 hovers", Settings(unimportant_keyframes=10)),
    ("orient 10deg", Settings(orientation_noise=10.0)),
)
ENUMERATION_LIMIT = 100_000  # far above any scene's groupings: a cut list is counted as wrong
TIME_LIMIT = 60.0  # seconds per scene, never reached in practice


@dataclass
class RunResult:
    """One (task, setting, seed): how learning ended, and per-scene counts."""

    task: str
    setting: str
    seed: int
    outcome: str  # learned | inconsistent | error | structure
    message: str = ""
    exact: list[bool] = field(default_factory=list)
    positive: list[bool] = field(default_factory=list)
    reachable: list[bool] = field(default_factory=list)  # exact for the intent narrowed by Shared
    tp: int = 0
    predicted: int = 0
    intended: int = 0
    missed: list[tuple[int, tuple[str, ...]]] = field(default_factory=list)  # (scene, grouping)
    extra: list[tuple[int, tuple[str, ...]]] = field(default_factory=list)


def role_groups(model: kf.TaskModel, task: Task) -> list[str] | None:
    """The model's groups standing for the task's roles: its keyframe groups that select an
    object, in keyframe order, when there is one per role with the role's action; else None."""
    selecting = set(model.object_groups)
    groups = [g for g in model.keyframe_groups if g in selecting]
    if tuple(model.group(g).action for g in groups) != task.actions:
        return None
    return groups


def projected_groupings(model: kf.TaskModel, scene: kf.Scene, groups: Sequence[str]) -> set[tuple[str, ...]]:
    """Every grouping reproduction finds, projected onto the role groups (situational groups
    drop out, so groupings differing only there count once)."""
    found = kf.enumerate_groupings(model, scene, limit=ENUMERATION_LIMIT, time_limit=TIME_LIMIT)
    projected = {tuple(solution.assignment[g] for g in groups) for solution in found}
    if not found.complete:
        projected.add(("<incomplete>",))  # never intended: the scene is not exact
    return projected


@dataclass(frozen=True)
class ScoredScene:
    scene: kf.Scene
    objects: tuple[dict, ...]  # as in the scene dict, for the brute force
    intended: frozenset[tuple[str, ...]]


@functools.lru_cache(maxsize=64)
def scenes_for(task_name: str, settings: Settings, seed: int, count: int) -> tuple[ScoredScene, ...]:
    """The test scenes of one task and seed, shared by every setting (and cached per process)."""
    return tuple(ScoredScene(kf.scene_from_dict(doc), tuple(doc["objects"]), frozenset(intended))
                 for doc, intended in test_scenes(task_name, settings, seed, count))


def reachable(task: Task, shared: Shared, scenes: Sequence[ScoredScene]) -> list[bool]:
    """Per scene, whether a learner that keeps the paper's discrete rule can get it exact: the
    intent narrowed by what every demonstration showed alike still finds every intended
    grouping. A scene that fails here fails for any such learner that keeps the roles' objects,
    since it refuses an intended grouping the narrowed intent refuses."""
    return [intended_groupings(task, t.objects, shared) == t.intended for t in scenes]


def run(task_name: str, setting: str, settings: Settings, seed: int, scene_count: int) -> RunResult:
    task = TASKS[task_name]
    scenes = scenes_for(task_name, scene_settings(settings), seed, scene_count)
    result = RunResult(task_name, setting, seed, "learned")
    result.positive = [bool(t.intended) for t in scenes]
    result.intended = sum(len(t.intended) for t in scenes)
    doc, roles = demonstrations_and_roles(task_name, settings, seed)
    result.reachable = reachable(task, shared_by_all(task, roles), scenes)
    try:
        model = kf.learn(kf.demonstrations_from_dict(doc))
    except kf.InconsistentDemonstrationsError as error:
        result.outcome, result.message = "inconsistent", str(error)
    except kf.KfsemError as error:
        result.outcome, result.message = "error", f"{type(error).__name__}: {error}"
    else:
        groups = role_groups(model, task)
        if groups is None:
            result.outcome = "structure"
            result.message = ", ".join(f"{g} {model.group(g).action} {model.group(g).frame}"
                                       for g in model.keyframe_groups)
    if result.outcome != "learned":
        result.exact = [False] * len(scenes)
        return result
    assert groups is not None
    for index, test in enumerate(scenes):
        intended = test.intended
        predicted = projected_groupings(model, test.scene, groups)
        result.exact.append(predicted == intended)
        result.tp += len(predicted & intended)
        result.predicted += len(predicted)
        result.missed += [(index, g) for g in sorted(intended - predicted)]
        result.extra += [(index, g) for g in sorted(predicted - intended)]
    return result


def run_unit(unit: tuple[str, str, int, int, float | None, str]) -> RunResult:
    task_name, setting, seed, scene_count, variation, teacher = unit
    return run(task_name, setting, adjusted(dict(GRID)[setting], variation, teacher), seed, scene_count)


def adjusted(settings: Settings, variation: float | None, teacher: str = "random") -> Settings:
    """The grid's settings with ``variation`` replaced when one is given (``--variation``) and
    the teacher (``--teacher``)."""
    settings = settings if variation is None else replace(settings, variation=variation)
    return replace(settings, teacher=teacher)


# --------------------------------------------------------------------------- aggregation


@dataclass(frozen=True)
class Cell:
    """One (task, setting) over all seeds."""

    task: str
    setting: str
    runs: int
    scenes: int
    exact: int
    learned: int
    inconsistent: int
    errors: int
    structure: int
    tp: int
    predicted: int
    intended: int
    positive_scenes: int
    exact_positive: int
    reachable: int  # scenes a learner keeping the paper's discrete rule can get exact

    @property
    def exact_share(self) -> float:
        return self.exact / self.scenes if self.scenes else 0.0

    @property
    def precision(self) -> float:
        return self.tp / self.predicted if self.predicted else 1.0

    @property
    def recall(self) -> float:
        return self.tp / self.intended if self.intended else 1.0


def aggregate(results: Sequence[RunResult], task: str, setting: str) -> Cell:
    rs = [r for r in results if r.task == task and r.setting == setting]
    flat = [(e, p) for r in rs for e, p in zip(r.exact, r.positive)]
    reachable_scenes = sum(sum(r.reachable) for r in rs)
    return Cell(task, setting, len(rs), len(flat), sum(e for e, _ in flat),
                sum(r.outcome == "learned" for r in rs), sum(r.outcome == "inconsistent" for r in rs),
                sum(r.outcome == "error" for r in rs), sum(r.outcome == "structure" for r in rs),
                sum(r.tp for r in rs), sum(r.predicted for r in rs), sum(r.intended for r in rs),
                sum(p for _, p in flat), sum(e and p for e, p in flat), reachable_scenes)


#: (fewer, more): settings of the grid that differ only in the number of demonstrations.
MORE_DEMONSTRATIONS = (("2 demos 1mm", "3 demos 1mm"), ("3 demos 5mm", "8 demos 5mm"))


@dataclass(frozen=True)
class Change:
    """Scene-exact from one setting to another of one task, paired by seed."""

    task: str
    fewer: str
    more: str
    seeds: int
    change: float  # percentage points, more - fewer
    error: float  # its standard error (points), from the per-seed differences

    @property
    def lower_beyond_error(self) -> bool:
        return self.change < -self.error


def paired_change(results: Sequence[RunResult], task: str, fewer: str, more: str) -> Change:
    """The change in scene-exact with its sampling error. A seed's scenes share one learned
    model, so seeds, not scenes, are the independent samples; both settings of a seed are
    scored on the same scenes, so the per-seed differences are paired."""
    share = {(r.setting, r.seed): 100.0 * sum(r.exact) / max(1, len(r.exact))
             for r in results if r.task == task and r.setting in (fewer, more)}
    seeds = sorted({seed for setting, seed in share if setting == fewer}
                   & {seed for setting, seed in share if setting == more})
    differences = [share[more, s] - share[fewer, s] for s in seeds]
    mean = sum(differences) / max(1, len(differences))
    if len(differences) < 2:
        return Change(task, fewer, more, len(seeds), mean, float("nan"))
    variance = sum((d - mean) ** 2 for d in differences) / (len(differences) - 1)
    return Change(task, fewer, more, len(seeds), mean, (variance / len(differences)) ** 0.5)


def table(rows: Sequence[str], columns: Sequence[str], value: dict[tuple[str, str], str]) -> str:
    width = max(len(r) for r in rows)
    head = " | ".join([f"{'task':<{width}}", *columns])
    lines = [f"| {head} |", "|" + "|".join(["-" * (width + 2), *("-" * (len(c) + 2) for c in columns)]) + "|"]
    for row in rows:
        cells = [f"{value[(row, c)]:>{len(c)}}" for c in columns]
        lines.append("| " + " | ".join([f"{row:<{width}}", *cells]) + " |")
    return "\n".join(lines)


def write_csv(path: str, cells: Iterable[Cell], variation: float | None = None,
              teacher: str = "random") -> None:
    settings = {name: adjusted(value, variation, teacher) for name, value in GRID}
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        # The teacher is a column only when it is not the default, so default CSVs keep their bytes.
        knobs = [k for k in asdict(Settings()) if k != "sizes" and (k != "teacher" or teacher != "random")]
        writer.writerow(["task", "setting", *knobs, "runs", "scenes", "scene_exact", "learned_runs",
                         "inconsistent_runs", "error_runs", "structure_runs", "tp", "predicted",
                         "intended", "precision", "recall", "positive_scenes", "exact_positive",
                         "reachable"])
        for c in cells:
            s = asdict(settings[c.setting])
            writer.writerow([c.task, c.setting, *(s[k] for k in knobs), c.runs, c.scenes,
                             f"{c.exact_share:.4f}", c.learned, c.inconsistent, c.errors, c.structure,
                             c.tp, c.predicted, c.intended, f"{c.precision:.4f}", f"{c.recall:.4f}",
                             c.positive_scenes, c.exact_positive, c.reachable])


def plot(path: str, cells: dict[tuple[str, str], Cell]) -> None:
    import matplotlib  # optional: only for --plot

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for index, task in enumerate(TASKS):
        color = f"C{index}"
        noise = [cells[(task, s)].exact_share * 100 for s in ("3 demos 1mm", "3 demos 5mm", "3 demos 10mm")]
        left.plot([1, 5, 10], noise, "o-", color=color, label=task)
        low = [cells[(task, s)].exact_share * 100 for s in ("2 demos 1mm", "3 demos 1mm")]
        high = [cells[(task, s)].exact_share * 100 for s in ("3 demos 5mm", "8 demos 5mm")]
        right.plot([2, 3], low, "o-", color=color, label=f"{task}, 1 mm")
        right.plot([3, 8], high, "s--", color=color, label=f"{task}, 5 mm")
    left.set(xlabel="position noise sigma (mm), 3 demonstrations", ylabel="scenes exact (%)",
             title="scene-exact vs position noise", ylim=(-3, 103), xticks=[1, 5, 10])
    right.set(xlabel="demonstrations (solid: 1 mm, dashed: 5 mm)", title="scene-exact vs demonstrations",
              xticks=[2, 3, 8])
    left.legend(fontsize=8, loc="lower left")
    left.grid(alpha=0.3)
    right.grid(alpha=0.3)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def examples(results: Sequence[RunResult]) -> list[str]:
    """The first run of each failure kind per task, in grid order: what to look at first."""
    lines, seen = [], set()
    for r in results:
        kinds = [r.outcome] if r.outcome != "learned" else (["missed"] if r.missed else []) + (
            ["extra"] if r.extra else [])
        for kind in kinds:
            if (r.task, kind) in seen:
                continue
            seen.add((r.task, kind))
            if kind == "missed":
                what = f"scene {r.missed[0][0]}: intended {r.missed[0][1]} not found"
            elif kind == "extra":
                what = f"scene {r.extra[0][0]}: found {r.extra[0][1]}, not intended"
            else:
                what = r.message.splitlines()[0][:300]
            lines.append(f"{r.task} / {r.setting} / seed {r.seed}: {kind}: {what}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--scenes", type=int, default=20, help="test scenes per seed")
    parser.add_argument("--quick", action="store_true", help="3 seeds x 10 scenes")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--tasks", nargs="*", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--csv", help="write the per-cell results to this CSV file")
    parser.add_argument("--plot", help="draw scene-exact vs noise and vs demonstrations to this PNG")
    parser.add_argument("--variation", type=float, default=None,
                        help="how much nuisance attributes vary, for every setting (default: "
                             "each setting's own, 0.5)")
    parser.add_argument("--teacher", choices=TEACHERS, default="random",
                        help="who draws the demonstrations, for every setting: random (default) or "
                             "varied, a teacher who shows two values of every attribute the intent "
                             "leaves free")
    args = parser.parse_args()
    seeds, scene_count = (3, 10) if args.quick else (args.seeds, args.scenes)
    # Task and seed outermost: the worker that runs a seed's settings reuses its scenes.
    units = [(task, setting, seed, scene_count, args.variation, args.teacher) for task in args.tasks
             for seed in range(seeds) for setting, _ in GRID]
    start = time.perf_counter()
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            results = pool.map(run_unit, units, chunksize=len(GRID))  # ordered: deterministic
    else:
        results = [run_unit(unit) for unit in units]
    elapsed = time.perf_counter() - start

    names = [name for name, _ in GRID]
    cells = {(t, s): aggregate(results, t, s) for t in args.tasks for s in names}
    now = datetime.datetime.now(datetime.timezone.utc)
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"{now:%Y-%m-%d} (UTC); {seeds} seeds x {scene_count} scenes per cell, {args.jobs} jobs, "
          f"{elapsed:.0f} s" + ("" if args.teacher == "random" else f"; teacher {args.teacher}"))
    print("\nscene-exact (%):")
    print(table(args.tasks, names, {k: f"{c.exact_share * 100:.1f}" for k, c in cells.items()}))
    print("\nruns that learned (%) / with the roles' structure (learned, not 'structure'):")
    print(table(args.tasks, names, {
        k: f"{(c.learned + c.structure) / c.runs * 100:.0f}/{c.learned / c.runs * 100:.0f}"
        for k, c in cells.items()}))
    print("\ngrouping precision / recall (%, micro-averaged over scenes):")
    print(table(args.tasks, names, {k: f"{c.precision * 100:.0f}/{c.recall * 100:.0f}"
                                    for k, c in cells.items()}))
    print("\nexact on positive / negative scenes (%):")
    print(table(args.tasks, names, {
        k: f"{c.exact_positive / max(1, c.positive_scenes) * 100:.0f}/"
           f"{(c.exact - c.exact_positive) / max(1, c.scenes - c.positive_scenes) * 100:.0f}"
        for k, c in cells.items()}))
    print("\nreachable (%): scenes a learner keeping the paper's discrete rule can get exact at most "
          "(the intent narrowed by the discrete values and equalities every demonstration showed "
          "alike on the roles):")
    print(table(args.tasks, names, {k: f"{c.reachable / max(1, c.scenes) * 100:.1f}"
                                    for k, c in cells.items()}))
    print("\nmore demonstrations: change in scene-exact (points) +- its standard error over seeds "
          "(paired):")
    for task in args.tasks:
        changes = [paired_change(results, task, fewer, more) for fewer, more in MORE_DEMONSTRATIONS]
        print(f"  {task:20s} " + "; ".join(
            f"{c.fewer} -> {c.more}: {c.change:+.1f} +- {c.error:.1f}"
            + (" LOWER beyond its sampling error" if c.lower_beyond_error else "")
            for c in changes))
    print("\nfirst example of each failure kind:")
    for line in examples(results):
        print("  " + line)
    if args.csv:
        write_csv(args.csv, cells.values(), args.variation, args.teacher)
        print(f"\nwrote {args.csv}")
    if args.plot:
        plot(args.plot, cells)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
