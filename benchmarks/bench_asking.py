"""Benchmark: learning that asks, with a simulated teacher who answers from the known intent.

For each teacher (``project``: scripted_demonstrator.py's random-attribute default;
``blind-random`` and ``blind-constant``: heldout_teacher.py's two variants), each task, each
number of demonstrations and noise level, and each seed, the model is learned as the
teachers' own benchmarks learn it, and then a simulated teacher answers questions about it
(docs/asking.md), at most ``--budget`` answers in all:

1. **Questions from the demonstrations.** Ask ``kf.questions(model, demos)`` and take the
   first question with ``impact > 0``; stop when there is none. The teacher answers from the
   intent: a constraint on the task's roles "must" hold when it holds on every intended
   grouping of ``--probes`` probe scenes, drawn by the teacher's own scene generator after
   the test scenes (other generator seeds, same kind of scene), else "that was chance". A
   situational group, or a constraint on one, is not on the roles: the teacher counts the
   probe scenes the model gets exact with it and without it
   (``kfsem_csp.model.answers.without``) and keeps it unless dropping it gets more exact
   (ties keep it). Then ask again.
2. **Questions from scenes** (``--scene-questions after``, the default). On each probe
   scene in turn, ask ``kf.questions(model, scene=probe)`` and answer the first: "yes, it
   would do" when the grouping shown, read on the task's roles, is intended there, else no.
   The library asks first about groupings one doubt alone refuses, then about those several
   refuse together (a yes drops them all, a no settles none and the grouping is not shown
   again). A grouping whose roles the model already finds there (only its situational
   objects differ) is skipped: the intent, stated on the roles, cannot judge it. Then ask
   again, until that scene has no question, and go on to the next probe. ``first`` asks
   them before the demonstrations' questions, ``none`` asks only the demonstrations'.

A scene is **exact** when the model's groupings, read on the task's roles, are the intended
ones, by each teacher's own scorer (bench_generalization.projected_groupings,
heldout_teacher.model_groupings): the "without asking" column is those benchmarks' figure for
the same seeds and scenes. Prints, per teacher, a table of task x demonstrations (x noise):
scene-exact without asking, after the demonstrations' questions, after the scene questions
too, precision/recall before and after, the mean number of answers and the share of runs that
used the whole budget; then the questions asked most (by kind, on the task's roles, with how
often the answer kept the constraint) and the first run of each task that is still not exact
after asking. Asserts nothing. ``--json FILE`` writes every figure, every run's answers and
the machine.

    python benchmarks/bench_asking.py [--quick] [--seeds 10] [--scenes 20] [--probes 10]
        [--budget 5] [--demos 2,3] [--noise 1] [--teachers project,blind-random,blind-constant]
        [--tasks stacking,sorting,serving] [--scene-questions {after,first,none}]
        [--jobs 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import collections
import datetime
import json
import multiprocessing
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run as a script from anywhere

import heldout_teacher as blind  # noqa: E402
import scripted_demonstrator as project  # noqa: E402
from bench_generalization import projected_groupings, role_groups  # noqa: E402

import kfsem_csp as kf  # noqa: E402
from kfsem_csp.model.answers import without  # noqa: E402

TEACHERS = ("project", "blind-random", "blind-constant")
TASKS = ("stacking", "sorting", "serving", "increasing_tower")  # the tasks both teachers know
DEFAULT_TASKS = TASKS[:3]
SCENE_QUESTIONS = ("after", "first", "none")
NOT_EXACT = ("<not exact>",)  # stands for an incomplete enumeration or a failed one: never intended
NO_DOUBT = "constraints learned without doubt"  # RunResult.refused_by: what no question reaches
KEPT = "a doubt an answer kept"  # RunResult.refused_by: a wrong keep (the miss a kept doubt causes)

Roles = tuple[str, ...]


@dataclass(frozen=True)
class Scored:
    """A scene and the groupings the intent gives it, as role tuples."""

    scene: kf.Scene
    intended: frozenset[Roles]


@dataclass(frozen=True)
class Unit:
    """One learning run: a teacher's demonstrations of a task for one seed, and how to ask."""

    teacher: str
    task: str
    demonstrations: int
    noise_mm: float
    seed: int
    scenes: int
    probes: int
    budget: int
    scene_questions: str  # one of SCENE_QUESTIONS: after the demonstrations' questions, first, none


# --------------------------------------------------------------------------- the two teachers


def demonstrations_document(teacher: str, task: str, count: int, noise_mm: float, seed: int) -> dict:
    if teacher == "project":
        settings = project.Settings(demonstrations=count, position_noise=noise_mm / 1000)
        return project.demonstrations_and_roles(task, settings, seed)[0]
    return blind.demonstrations_document(task, teacher.removeprefix("blind-"), seed, count, noise_mm)


def scored_scenes(teacher: str, task: str, seed: int, count: int) -> list[Scored]:
    """A teacher's test scenes of one seed; a longer list keeps the shorter one as its start."""
    if teacher == "project":
        return [Scored(kf.scene_from_dict(doc), frozenset(intended))
                for doc, intended in project.test_scenes(task, project.Settings(), seed, count)]
    return [Scored(kf.scene_from_dict(doc), frozenset(blind.intended(task, doc)))
            for doc in blind.test_scenes(task, teacher.removeprefix("blind-"), seed, count)]


def found(teacher: str, task: str, model: kf.TaskModel, scene: kf.Scene) -> frozenset[Roles]:
    """The model's groupings on a scene as role tuples, by the teacher's own scorer."""
    try:
        if teacher == "project":
            groups = role_groups(model, project.TASKS[task])
            return frozenset(projected_groupings(model, scene, groups)) if groups else frozenset({NOT_EXACT})
        got, complete = blind.model_groupings(model, scene)
    except kf.KfsemError:
        return frozenset({NOT_EXACT})
    return frozenset(got) if complete else frozenset(got | {NOT_EXACT})


# --------------------------------------------------------------------------- the simulated teacher


@dataclass(frozen=True)
class Answer:
    """One answer the simulated teacher gave."""

    phase: str  # "demonstrations" | "scene"
    about: str  # the doubt, as the model names it
    kind: str  # the doubt on the task's roles: "unary cube color", "situational next_to fruit"
    yes: bool
    kept: bool


Judge = Callable[[kf.TaskModel, kf.Scene], frozenset[Roles]]


def kind_of(model: kf.TaskModel, about: str, spec: project.Task) -> str:
    """A doubt in words that do not depend on the model's group numbering."""
    names = dict(zip(role_groups(model, spec) or (), spec.roles))

    def name(group: str) -> str:
        return names.get(group, "situational")

    if about in model.groups:
        node = model.group(about)
        return f"situational {node.relation} {name(node.anchor or '')}"
    constraint = model.constraint(about)
    kind, attribute = about.split(":")[0], about.rsplit(":", 1)[-1]
    return f"{kind} {'-'.join(name(g) for g in constraint.groups)} {attribute}"


def exact_on(model: kf.TaskModel, probes: Sequence[Scored], judge: Judge) -> int:
    return sum(judge(model, p.scene) == p.intended for p in probes)


def intended(model: kf.TaskModel, constraint: Any, probes: Sequence[Scored], groups: Sequence[str]) -> bool:
    """Whether a constraint on the task's roles holds on every intended grouping of the probes:
    what the teacher, who knows the intent, says it must."""
    position = {g: i for i, g in enumerate(groups)}
    return all(constraint.holds(p.scene, tuple(p.scene.index_of(roles[position[g]])
                                               for g in constraint.groups), model.config)
               for p in probes for roles in p.intended)


def must_keep(model: kf.TaskModel, about: str, probes: Sequence[Scored], judge: Judge,
              spec: project.Task) -> bool:
    """The oracle for a question about a constraint. On the task's roles, the intent decides:
    keep it iff it holds on every intended grouping of the probe scenes. A situational group,
    or a constraint on one, is not on the roles: keep it unless the model without it gets more
    probe scenes exact (ties keep it)."""
    groups = role_groups(model, spec)
    if groups and about not in model.groups:
        constraint = model.constraint(about)
        if set(constraint.groups) <= set(groups):
            return intended(model, constraint, probes, groups)
    return exact_on(model, probes, judge) >= exact_on(without(model, [about]), probes, judge)


#: What the library may raise while asking: counted per run (RunResult.asking_error), not
#: hidden. (A KeyError judging two doubtful situational groups tied by a constraint was one.)
LIBRARY_FAILURES = (KeyError, kf.KfsemError)


@dataclass
class Session:
    """The simulated teacher's session: the model so far and the answers given."""

    model: kf.TaskModel
    budget: int
    spec: project.Task
    answers: list[Answer] = field(default_factory=list)

    @property
    def budget_left(self) -> bool:
        return len(self.answers) < self.budget

    def answer(self, question: kf.Question, yes: bool, phase: str) -> None:
        kinds = " + ".join(kind_of(self.model, about, self.spec) for about in question.abouts)
        self.answers.append(Answer(phase, ",".join(question.abouts), kinds, yes, question.keeps(yes)))
        self.model = self.model.answered(question, yes)


def ask_demonstrations(session: Session, demos: kf.DemonstrationSet, probes: Sequence[Scored],
                       judge: Judge) -> None:
    while session.budget_left:
        question = next((q for q in kf.questions(session.model, demos) if q.impact > 0), None)
        if question is None:
            return
        session.answer(question, must_keep(session.model, question.about, probes, judge, session.spec),
                       "demonstrations")


def ask_scenes(session: Session, probes: Sequence[Scored], judge: Judge) -> None:
    """The library's scene questions.

    A grouping whose roles the model already finds differs from a found one only in its
    situational objects, which an intent stated on the roles cannot judge: the teacher skips
    it (``kfsem ask``'s "skip") and takes the scene's next question.
    """
    for probe in probes:
        skipped: set[tuple] = set()
        while session.budget_left and (groups := role_groups(session.model, session.spec)):
            asked = [q for q in kf.questions(session.model, scene=probe.scene)
                     if q.identity not in skipped]
            if not asked:
                break
            shown = tuple(asked[0].grouping[g] for g in groups)
            if shown in judge(session.model, probe.scene):
                skipped.add(asked[0].identity)
                continue
            session.answer(asked[0], shown in probe.intended, "scene")


def failure(error: Exception) -> str:
    return f"{type(error).__name__}: {str(error).splitlines()[0][:200]}"


# --------------------------------------------------------------------------- one run


@dataclass(frozen=True)
class Score:
    """A model on the test scenes."""

    exact: tuple[bool, ...]
    tp: int
    predicted: int
    intended: int
    missed: tuple[int, Roles] | None  # the first intended grouping not found (scene, roles)
    extra: tuple[int, Roles] | None  # the first grouping found, not intended


def score(model: kf.TaskModel | None, tests: Sequence[Scored], judge: Judge) -> Score:
    if model is None:
        return Score((False,) * len(tests), 0, 0, sum(len(t.intended) for t in tests), None, None)
    exact, tp, predicted, missed, extra = [], 0, 0, None, None
    for index, test in enumerate(tests):
        got = judge(model, test.scene)
        exact.append(got == test.intended)
        tp += len(got & test.intended)
        predicted += len(got - {NOT_EXACT})
        missed = missed or next(((index, g) for g in sorted(test.intended - got)), None)
        extra = extra or next(((index, g) for g in sorted(got - test.intended)), None)
    return Score(tuple(exact), tp, predicted, sum(len(t.intended) for t in tests), missed, extra)


@dataclass(frozen=True)
class RunResult:
    unit: Unit
    error: str  # why learning failed ("" when it learned)
    before: Score
    after_first: Score  # after the first phase of questions
    after: Score
    answers: tuple[Answer, ...] = field(default=())
    open_doubts: int = 0  # doubts still open after asking
    asking_error: str = ""  # why asking stopped early, when the library failed
    refused_by: str = ""  # what still refuses the first intended grouping missed after asking


def run(unit: Unit) -> RunResult:
    teacher, task = unit.teacher, unit.task
    drawn = scored_scenes(teacher, task, unit.seed, unit.scenes + unit.probes)
    tests, probes = drawn[:unit.scenes], drawn[unit.scenes:]

    def judge(model: kf.TaskModel, scene: kf.Scene) -> frozenset[Roles]:
        return found(teacher, task, model, scene)

    document = demonstrations_document(teacher, task, unit.demonstrations, unit.noise_mm, unit.seed)
    try:
        demos = kf.demonstrations_from_dict(document)
        model = kf.learn(demos)
        learned_doubts = list(model.doubtful)
    except kf.KfsemError as error:
        failed = score(None, tests, judge)
        return RunResult(unit, failure(error), failed, failed, failed)
    session = Session(model, unit.budget, project.TASKS[task])  # both teachers' tasks: these roles
    before = score(model, tests, judge)
    phases = [lambda: ask_demonstrations(session, demos, probes, judge)]
    if unit.scene_questions != "none":
        phases.insert(0 if unit.scene_questions == "first" else 1, lambda: ask_scenes(session, probes, judge))
    stopped, middle = "", before
    for number, phase in enumerate(phases):
        if not stopped:
            try:
                phase()
            except LIBRARY_FAILURES as error:
                stopped = failure(error)
        if number == 0:
            middle = score(session.model, tests, judge) if session.answers else before
    model, answers = session.model, tuple(session.answers)
    after = score(model, tests, judge) if answers else before
    why = ""
    if after.missed:
        why = refused_by(model, learned_doubts, judge, tests[after.missed[0]].scene, after.missed[1],
                         session.spec)
    return RunResult(unit, "", before, middle, after, answers, len(model.doubtful), stopped, why)


def refused_by(model: kf.TaskModel, learned_doubts: Sequence[str], judge: Judge, scene: kf.Scene,
               missed: Roles, spec: project.Task) -> str:
    """What still refuses an intended grouping after asking: constraints learned without doubt
    (``NO_DOUBT``: no question can reach them), a doubt an answer kept (``KEPT``), or a doubt
    left open (more answers would find it)."""
    present = set(model.groups) | {constraint.id for constraint in model.constraints()}
    answerable = [about for about in learned_doubts if about in present]
    if missed not in judge(without(model, answerable), scene):
        return NO_DOUBT
    open_doubts = list(model.doubtful)
    if missed in judge(without(model, open_doubts), scene):
        alone = next((about for about in open_doubts if missed in judge(without(model, [about]), scene)),
                     None)
        return f"the open doubt {kind_of(model, alone, spec)}" if alone else "several open doubts together"
    kept = [about for about in answerable if about not in model.doubtful]
    alone = next((about for about in kept if missed in judge(without(model, [*open_doubts, about]), scene)),
                 None)
    return f"{KEPT}: {kind_of(model, alone, spec)}" if alone else f"{KEPT}: several"


# --------------------------------------------------------------------------- aggregation


@dataclass(frozen=True)
class Cell:
    """One (teacher, task, demonstrations, noise) over its seeds."""

    teacher: str
    task: str
    demonstrations: int
    noise_mm: float
    runs: int
    learn_errors: int
    scenes: int
    exact_before: float  # %
    exact_after_first: float
    exact_after: float
    precision_before: float
    recall_before: float
    precision_after: float
    recall_after: float
    mean_answers: float
    budget_hit: float  # % of runs that used the whole budget
    max_answers: int
    asking_errors: int  # runs whose asking the library stopped (RunResult.asking_error)
    missing: int  # runs that still miss an intended grouping after asking
    missing_no_doubt: int  # of them, those whose first miss no question can reach (NO_DOUBT)
    missing_kept: int  # and those whose first miss a doubt an answer kept causes (KEPT)


def _share(part: float, whole: float, empty: float = 0.0) -> float:
    return 100.0 * part / whole if whole else empty


def aggregate(results: Sequence[RunResult], budget: int) -> Cell:
    first = results[0].unit
    scenes = sum(len(r.before.exact) for r in results)

    def exact(pick: Callable[[RunResult], Score]) -> float:
        return _share(sum(sum(pick(r).exact) for r in results), scenes)

    def accuracy(pick: Callable[[RunResult], Score]) -> tuple[float, float]:
        tp = sum(pick(r).tp for r in results)
        return (_share(tp, sum(pick(r).predicted for r in results), 100.0),
                _share(tp, sum(pick(r).intended for r in results), 100.0))

    counts = [len(r.answers) for r in results]
    return Cell(first.teacher, first.task, first.demonstrations, first.noise_mm, len(results),
                sum(bool(r.error) for r in results), scenes,
                exact(lambda r: r.before), exact(lambda r: r.after_first), exact(lambda r: r.after),
                *accuracy(lambda r: r.before), *accuracy(lambda r: r.after),
                sum(counts) / len(counts), _share(sum(c >= budget for c in counts), len(counts)),
                max(counts), sum(bool(r.asking_error) for r in results),
                sum(r.after.missed is not None for r in results),
                sum(r.refused_by == NO_DOUBT for r in results),
                sum(r.refused_by.startswith(KEPT) for r in results))


def cells_of(results: Sequence[RunResult], budget: int) -> list[Cell]:
    by_setting: dict[tuple[str, str, int, float], list[RunResult]] = {}
    for r in results:
        u = r.unit
        by_setting.setdefault((u.teacher, u.task, u.demonstrations, u.noise_mm), []).append(r)
    return [aggregate(rs, budget) for rs in by_setting.values()]


def most_asked(results: Sequence[RunResult], count: int = 3) -> dict[tuple[str, str], list[str]]:
    """Per (teacher, task): the kinds of doubt asked about most, with how often they were kept."""
    asked: dict[tuple[str, str], collections.Counter[str]] = {}
    kept: dict[tuple[str, str], collections.Counter[str]] = {}
    for r in results:
        key = (r.unit.teacher, r.unit.task)
        for a in r.answers:
            asked.setdefault(key, collections.Counter())[a.kind] += 1
            kept.setdefault(key, collections.Counter())[a.kind] += a.kept
    return {key: [f"{kind} ({n}x, kept {kept[key][kind]})" for kind, n in counter.most_common(count)]
            for key, counter in asked.items()}


def remaining_failures(results: Sequence[RunResult]) -> list[str]:
    """The first run of each (teacher, task) still not exact on some test scene after asking."""
    lines, seen = [], set()
    for r in results:
        u = r.unit
        if (u.teacher, u.task) in seen or all(r.after.exact):
            continue
        seen.add((u.teacher, u.task))
        if r.error:
            what = f"learning failed: {r.error}"
        elif r.after.missed:
            what = f"scene {r.after.missed[0]}: intended {r.after.missed[1]} not found"
        elif r.after.extra:
            what = f"scene {r.after.extra[0]}: found {r.after.extra[1]}, not intended"
        else:
            what = "a scene's groupings incomplete"
        if r.refused_by:
            what += f", refused by {r.refused_by}"
        asked = "; ".join(f"{a.kind}: {'kept' if a.kept else 'dropped'}" for a in r.answers) or "nothing"
        lines.append(f"{u.teacher} / {u.task} / {u.demonstrations} demos {u.noise_mm:g} mm / seed {u.seed}: "
                     f"{what} (asked: {asked}; {r.open_doubts} doubts left)")
    return lines


# --------------------------------------------------------------------------- output


def machine_line(seconds: float, args: argparse.Namespace) -> str:
    now = datetime.datetime.now(datetime.timezone.utc)
    return (f"machine: {platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}, Python "
            f"{platform.python_version()}, {now:%Y-%m-%d %H:%M} UTC; {args.seeds} seeds x {args.scenes} "
            f"test scenes, {args.probes} probe scenes, budget {args.budget} answers"
            f", {args.scene_questions} scene questions; {args.jobs} jobs, {seconds:.0f} s")


def print_tables(cells: Sequence[Cell], teachers: Sequence[str]) -> None:
    head = (f"| {'task':<17}| demos | noise | exact % before | after 1st q. | after all q. "
            f"| prec/recall % before | after   | answers | budget hit % | missing (no doubt/kept) "
            f"| learn err | ask err |")
    for teacher in teachers:
        print(f"\nteacher {teacher}:")
        print(head)
        print("|" + "|".join("-" * len(part) for part in head.split("|")[1:-1]) + "|")
        for c in (c for c in cells if c.teacher == teacher):
            print(f"| {c.task:<17}| {c.demonstrations:>5} | {c.noise_mm:>4g}m | {c.exact_before:>14.1f} "
                  f"| {c.exact_after_first:>12.1f} | {c.exact_after:>12.1f} "
                  f"| {c.precision_before:>9.0f}/{c.recall_before:<10.0f} "
                  f"| {c.precision_after:>3.0f}/{c.recall_after:<3.0f} | {c.mean_answers:>7.2f} "
                  f"| {c.budget_hit:>12.0f} | {c.missing:>12} ({c.missing_no_doubt:>2}/{c.missing_kept:>2})"
                  f" | {c.learn_errors:>3}/{c.runs:<5} | {c.asking_errors:>7} |")


def write_json(path: str, header: str, cells: Sequence[Cell], results: Sequence[RunResult],
               args: argparse.Namespace) -> None:
    runs = [{**asdict(r.unit), "error": r.error, "asking_error": r.asking_error, "refused_by": r.refused_by,
             "open_doubts": r.open_doubts,
             "exact_before": sum(r.before.exact),
             "exact_after_first": sum(r.after_first.exact),
             "exact_after": sum(r.after.exact), "answers": [asdict(a) for a in r.answers]}
            for r in results]
    settings = {k: getattr(args, k) for k in ("seeds", "scenes", "probes", "budget", "demos", "noise",
                                              "teachers", "tasks", "scene_questions", "jobs")}
    with open(path, "w", encoding="utf-8") as handle:
        json.dump({"machine": header, "settings": settings, "cells": [asdict(c) for c in cells],
                   "runs": runs}, handle, indent=1)
        handle.write("\n")


# --------------------------------------------------------------------------- command line


def _listed(allowed: Sequence[str], what: str) -> Callable[[str], list[str]]:
    return lambda text: blind._listed(text, allowed, what)  # the blind teacher's parsing


def _numbers(kind: type, allowed: Sequence[Any]) -> Callable[[str], list[Any]]:
    return lambda text: blind._numbers(text, kind, allowed)


def parse(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per setting (default: %(default)s)")
    parser.add_argument("--scenes", type=int, default=20, help="test scenes per seed (default: %(default)s)")
    parser.add_argument("--probes", type=int, default=10,
                        help="probe scenes per seed the simulated teacher answers from, drawn after the "
                             "test scenes (default: %(default)s)")
    parser.add_argument("--budget", type=int, default=5,
                        help="answers per run at most (default: %(default)s)")
    parser.add_argument("--teachers", type=_listed(TEACHERS, "teacher"), default=list(TEACHERS),
                        help=f"comma-separated teachers (default: {','.join(TEACHERS)})")
    parser.add_argument("--tasks", type=_listed(TASKS, "task"), default=list(DEFAULT_TASKS),
                        help=f"comma-separated tasks, from {', '.join(TASKS)} "
                             f"(default: {','.join(DEFAULT_TASKS)})")
    parser.add_argument("--demos", type=_numbers(int, (2, 3, 5, 8)), default=[2, 3],
                        help="numbers of demonstrations, from 2, 3, 5, 8 (default: 2,3)")
    parser.add_argument("--noise", type=_numbers(float, (1.0, 5.0, 10.0)), default=[1.0],
                        help="position noise sigmas in mm, from 1, 5, 10 (default: 1)")
    parser.add_argument("--scene-questions", choices=SCENE_QUESTIONS, default="after",
                        help="ask the library's questions about probe scenes after the "
                             "demonstrations' questions, first (before them), or none "
                             "(default: %(default)s)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="worker processes; the figures do not depend on it (default: %(default)s)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 2 seeds, 4 test and 4 probe scenes, 3 demonstrations")
    parser.add_argument("--json", metavar="FILE", help="also write every figure and every run's answers here")
    args = parser.parse_args(argv)
    if min(args.seeds, args.scenes, args.probes, args.jobs) < 1 or args.budget < 0:
        parser.error("--seeds, --scenes, --probes and --jobs must be at least 1, --budget at least 0")
    if args.quick:
        args.seeds, args.scenes, args.probes, args.demos = 2, 4, 4, [3]
    return args


def units_of(args: argparse.Namespace) -> list[Unit]:
    return [Unit(teacher, task, count, noise, seed, args.scenes, args.probes, args.budget,
                 args.scene_questions)
            for teacher in args.teachers for task in args.tasks for count in args.demos
            for noise in args.noise for seed in range(args.seeds)]


def main(argv: Sequence[str] | None = None) -> int:
    args = parse(argv)
    units = units_of(args)
    start = time.perf_counter()
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            results = pool.map(run, units, chunksize=1)  # ordered: deterministic
    else:
        results = [run(unit) for unit in units]
    header = machine_line(time.perf_counter() - start, args)
    cells = cells_of(results, args.budget)
    print(header)
    print_tables(cells, args.teachers)
    print("\nquestions asked most (kind on the task's roles; times asked, times the answer kept it):")
    for (teacher, task), kinds in most_asked(results).items():
        print(f"  {teacher} / {task}: " + "; ".join(kinds))
    print("\nruns whose asking the library stopped early:")
    stopped = [r for r in results if r.asking_error]
    for r in stopped:
        u = r.unit
        print(f"  {u.teacher} / {u.task} / {u.demonstrations} demos {u.noise_mm:g} mm / seed {u.seed}: "
              f"{r.asking_error} after {len(r.answers)} answers")
    if not stopped:
        print("  none")
    print("\nfirst run of each teacher and task still not exact after asking:")
    for line in remaining_failures(results) or ["none"]:
        print("  " + line)
    if args.json:
        write_json(args.json, header, cells, results, args)
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
