"""The ``kfsem`` subcommands but ``import-bag``: one function each, from the parsed
arguments to the exit code."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..config import LearningConfig
from ..errors import KfsemError
from ..io.inputs import _read_json, load_demonstrations, load_scene, parse_document
from ..io.model_file import load_model, save_model
from ..io.outputs import refuse_existing
from ..io.validation import document_summary
from ..learn.learner import learn
from ..model.describe import model_summary
from ..model.task_model import TaskModel
from ..records import DemonstrationSet, Scene
from ..results import Solution, SolveStatus
from .console import (
    _EXIT_OF,
    EXIT_BAD_INPUT,
    EXIT_OK,
    EXIT_UNKNOWN,
    _Progress,
    _reader_may_close,
    _say,
)
from .files import _STDIN, _check_output, _demonstrations_text, _model_and_scene, _read
from .options import _config, _objective, _rules


def bundled_instances() -> Path:
    """The bundled instances: shipped inside the package, or ``instances/`` of a checkout."""
    package = Path(__file__).resolve().parents[1]  # kfsem_csp/, above cli/
    packaged = package / "instances"  # an installed wheel
    if packaged.is_dir():
        return packaged
    return package.parents[1] / "instances"  # a source or editable install


def _tasks(root: Path) -> list[Path]:
    tasks = sorted(p.parent for p in root.glob("*/demonstrations.json"))
    if not tasks:
        raise KfsemError(f"no task folders with a demonstrations.json under '{root}'; "
                         "pass --instances DIR")
    return tasks


def _learned(demos: DemonstrationSet, path: str | Path, progress: _Progress,
             config: LearningConfig | None = None) -> TaskModel:
    progress.note(f"learning {len(demos.demonstrations)} demonstrations from {path} ...")
    model = learn(demos, config=config)
    progress.done()
    return model


def _learn(args: argparse.Namespace) -> int:
    from ..learn.report import learning_report  # networkx and scipy.stats: learning only
    _check_output(args.output, [args.demonstrations, args.config], args.force)
    demonstrations = _read(args.demonstrations, load_demonstrations, _demonstrations_text)
    config = LearningConfig.paper() if args.paper else _config(args.config)
    model = _learned(demonstrations, args.demonstrations, _Progress(), config)
    save_model(model, args.output)
    with _reader_may_close():
        print(f"learned {args.demonstrations} -> {args.output}")
        print(model_summary(model))
        _say(learning_report(model, demonstrations).lines())
    return EXIT_OK


def _enumerate(args: argparse.Namespace, model: TaskModel, scene: Scene) -> int:
    from ..reproduce.explanation import explain
    from ..reproduce.solving import enumerate_groupings
    progress = _Progress()
    progress.note("enumerating groupings ...")
    objective, rules = _objective(args), _rules(args)
    groupings = enumerate_groupings(
        model, scene, limit=args.limit, order="lexicographic" if objective is None else "cost",
        objective=objective, rules=rules, time_limit=args.time_limit,
        progress=lambda found: progress.note(f"enumerating groupings: {found:,} found"),
        engine=args.engine)
    progress.done()
    explanation = (explain(model, scene, rules=rules, time_limit=args.time_limit,
                           engine=args.engine)
                   if groupings.status is SolveStatus.INFEASIBLE else None)
    code = EXIT_UNKNOWN if groupings.status is SolveStatus.UNKNOWN and not len(groupings) \
        else _EXIT_OF[groupings.status]
    with _reader_may_close():
        if args.json:
            document = groupings.to_dict()
            document["explanation"] = None if explanation is None else explanation.to_dict()
            print(json.dumps(document, indent=1))
            return code
        print(f"{args.scene}: {groupings.summary()}")
        _say(groupings.lines())
        if explanation is not None:
            _say(explanation.lines())
    return code


def _repeat(args: argparse.Namespace, model: TaskModel, scene: Scene) -> int:
    from ..reproduce.repetitions import plan_repetitions
    plan = plan_repetitions(model, scene, max_repetitions=args.repeat or None,
                            objective=_objective(args), rules=_rules(args),
                            time_limit=args.time_limit, engine=args.engine)
    # a plan cut short by the time limit still has repetitions to carry out
    code = EXIT_OK if plan.status is SolveStatus.UNKNOWN and len(plan) else _EXIT_OF[plan.status]
    with _reader_may_close():
        if args.json:
            print(json.dumps(plan.to_dict(), indent=1))
            return code
        print(f"{args.scene}: {plan.summary()}")
        _say(plan.lines(model, scene))
    return code


def _solve(args: argparse.Namespace) -> int:
    from ..reproduce.solving import solve
    for output in (args.bag, args.export_model):
        if output is not None:
            refuse_existing(output)  # before the solve, not after it
    model, scene = _model_and_scene(args)
    if args.export_model is not None:
        from ..reproduce.export import export_cp_model
        export_cp_model(model, scene, args.export_model, rules=_rules(args))
    if args.repeat is not None:
        return _repeat(args, model, scene)
    if args.all or args.limit is not None:
        return _enumerate(args, model, scene)
    solution = solve(model, scene, objective=_objective(args), rules=_rules(args),
                     time_limit=args.time_limit, engine=args.engine)
    approach = {"approach": args.approach, "approach_axis": args.approach_axis or "-z"}
    ros = args.format == "ros" and solution.feasible
    messages = None
    if (args.bag is not None and solution.feasible) or ros:
        from ..io.bag_layout import command_line_names
        from ..io.bags import ros_messages, write_targets_bag  # rosbags: an optional extra
        timing = {"start_time_ns": _start_time(args, scene), **approach}
        with command_line_names():  # its errors name --start-time, not start_time_ns
            if args.bag is not None:
                write_targets_bag(solution, args.bag, **timing)
            messages = ros_messages(solution, **timing) if ros else None
    if args.bag is not None and not solution.feasible:
        print(f"kfsem: no bag written to '{args.bag}': there are no targets (exit "
              f"{_EXIT_OF[solution.status]})", file=sys.stderr)
    alternatives: list[Solution] = []
    if args.plausibility:
        from ..asking import plausible_groupings, with_plausibility
        plausible = plausible_groupings(model, scene)
        solution = with_plausibility(model, scene, solution, plausible=plausible)
        alternatives = [s for s in plausible
                        if s.plausibility is not None and s.plausibility.share < 1]
    with _reader_may_close():
        if messages is not None:
            print(json.dumps(messages, indent=1))
            return _EXIT_OF[solution.status]
        if args.json:
            document = solution.to_dict(**approach)
            if args.plausibility:
                document["alternatives"] = [s.to_dict(**approach) for s in alternatives]
            print(json.dumps(document, indent=1))
        elif solution.feasible:
            print(f"{args.scene}: {solution.heading('a grouping')}")
            _say(solution.lines(model, scene, **approach))
        elif solution.status is SolveStatus.INFEASIBLE and solution.explanation is not None:
            print(f"{args.scene}:")
            _say(solution.explanation.lines())
        else:
            print(f"{args.scene}: time limit reached before a grouping was found or ruled out")
        if alternatives and not args.json:
            print("groupings only some readings of the demonstrations accept:")
            for k, alternative in enumerate(alternatives, start=1):
                print(f" alternative {k}:")
                _say(alternative.lines(model, scene, **approach))
    return _EXIT_OF[solution.status]


def _start_time(args: argparse.Namespace, scene: Scene) -> int:
    """The ROS time of the first target message: --start-time, else the scene's stamp, else
    0 (1970), said on standard error rather than silently."""
    if args.start_time is not None:
        return int(args.start_time)
    if scene.stamp_ns is not None:
        return scene.stamp_ns
    print(f"kfsem: note: scene '{args.scene}' has no stamp: the targets start at 0 s "
          "(1970-01-01 00:00:00 UTC); give --start-time SECONDS (or now)", file=sys.stderr)
    return 0


def _explain(args: argparse.Namespace) -> int:
    from ..reproduce.cores import all_cores
    from ..reproduce.corrections import corrections
    from ..reproduce.explanation import explain
    from ..reproduce.repairs import repairs
    model, scene = _model_and_scene(args)
    started = time.monotonic()
    rules = _rules(args)
    explanation = explain(model, scene, rules=rules, time_limit=args.time_limit,
                          engine=args.engine)
    fixes = changes = None
    if args.fix and explanation.status is SolveStatus.INFEASIBLE:
        def left() -> float | None:
            return None if args.time_limit is None else max(
                1e-3, args.time_limit - (time.monotonic() - started))

        fixes = corrections(model, scene, limit=args.fix, rules=rules, time_limit=left(),
                            engine=args.engine)
        changes = repairs(model, scene, limit=args.fix, rules=rules, time_limit=left(),
                          engine=args.engine)
    reasons = None
    if args.cores and explanation.status is SolveStatus.INFEASIBLE:
        reasons = all_cores(model, scene, limit=args.cores, rules=rules,
                            time_limit=args.time_limit, engine=args.engine)
    with _reader_may_close():
        if args.json:
            document = explanation.to_dict()
            if args.fix:
                document["corrections"] = None if fixes is None else fixes.to_dict()
                document["repairs"] = None if changes is None else changes.to_dict()
            if args.cores:
                document["cores"] = None if reasons is None else reasons.to_dict()
            print(json.dumps(document, indent=1))
        elif explanation.status is SolveStatus.FEASIBLE:
            print(f"{args.scene}: a grouping exists; nothing to explain (see `kfsem solve`)")
        else:
            print(f"{args.scene}:")
            _say(explanation.lines())
            if reasons is not None:
                _say(reasons.lines())
            if fixes is not None and changes is not None:
                _say(fixes.lines())
                _say(changes.lines())
    return _EXIT_OF[explanation.status]


def _recording_problem(args: argparse.Namespace) -> str | None:
    """Why ``show``'s options do not make one output as given (a recording is a .mcap)."""
    recording = Path(args.output).suffix.lower() == ".mcap"
    if recording and args.three_d:
        return "--3d cannot be combined with -o FILE.mcap: --3d writes an .html file, a .mcap " \
               "file is a recording; drop one of them"
    if args.demonstrations is not None and not recording:
        return "--demonstrations needs -o FILE.mcap: demonstrations are shown in a recording"
    if recording and args.demonstrations is None and args.scene is None:
        return "-o FILE.mcap needs --demonstrations, --scene or both: what the recording shows"
    return None


def _show(args: argparse.Namespace) -> int:
    from ..plot import draw  # matplotlib is an optional extra (imported when drawing)

    problem = _recording_problem(args)
    if problem is not None:
        args.command_parser.error(problem)
    _check_output(args.output, [args.model, args.scene, args.demonstrations], args.force)
    model = load_model(args.model)
    scene = load_scene(args.scene) if args.scene else None
    if Path(args.output).suffix.lower() == ".mcap":
        from ..recording import write_recording  # rosbags is an optional extra
        demonstrations = None if args.demonstrations is None else _read(
            args.demonstrations, load_demonstrations, _demonstrations_text)
        write_recording(model, args.output, demonstrations=demonstrations, scene=scene,
                        grouping=args.grouping)
    elif args.three_d:
        from ..view3d import write_scene_html  # plotly is an optional extra
        assert scene is not None  # --3d needs --scene (_NEEDS)
        source = {} if args.plotly_js is None else {"plotly_js": args.plotly_js}
        write_scene_html(model, scene, args.output, grouping=args.grouping, **source)
    else:
        draw(model, args.output, scene=scene, grouping=args.grouping)
    with _reader_may_close():
        print(f"wrote {args.output}")
    return EXIT_OK


def _demo(args: argparse.Namespace) -> int:
    from ..reproduce.explanation import explain
    from ..reproduce.solving import enumerate_groupings
    progress = _Progress()
    with _reader_may_close():
        for task in _tasks(Path(args.instances) if args.instances else bundled_instances()):
            path = task / "demonstrations.json"
            model = _learned(load_demonstrations(path), path, progress)
            print(f"== {task.name}: learned {len(model.groups)} groups from "
                  f"{len(model.demonstration_names)} demonstrations")
            for line in model_summary(model).splitlines():
                print(f"   {line}")
            for scene_path in sorted((task / "scenes").glob("*.json")):
                scene = load_scene(scene_path)
                groupings = enumerate_groupings(model, scene, limit=args.limit)
                count = f"{len(groupings)}{'' if groupings.complete else '+'}"
                print(f"-- {task.name}/{scene_path.stem}: {count} grouping(s)")
                if len(groupings):
                    _say(next(groupings).lines(model, scene))
                else:
                    _say(explain(model, scene).lines())
    return EXIT_OK


def _validated(path: str) -> str:
    """The report line of one valid file; the loader's KfsemError when it is not valid.

    The file is read by the library's strict JSON reader and checked by the loader of the
    kind its ``format`` names; no JSON Schema is involved.
    """
    data, source = _read(path, _read_json, lambda text: (parse_document(text, _STDIN), _STDIN))
    shown = source.encode("utf-8", "backslashreplace").decode("utf-8")  # a name from any bytes
    fmt, detail = document_summary(data, source, shown)
    return f"{shown}: valid {fmt} ({detail})"


def _validate(args: argparse.Namespace) -> int:
    """Check every file, in order; exit 2 when any is invalid (each named on stderr)."""
    if args.files.count("-") > 1:
        raise KfsemError("standard input ('-') can be read only once; give '-' once")
    invalid = 0
    with _reader_may_close():
        for path in args.files:
            try:
                line = _validated(path)
            except KfsemError as error:
                invalid += 1
                sys.stdout.flush()  # keep the report in order when both go to one terminal
                print(f"kfsem: {error}", file=sys.stderr)
                continue
            print(line)
        if invalid and len(args.files) > 1:
            sys.stdout.flush()
            print(f"kfsem: {invalid} of {len(args.files)} files are invalid", file=sys.stderr)
    return EXIT_BAD_INPUT if invalid else EXIT_OK


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _batch(args: argparse.Namespace) -> int:
    """Every MODEL x every scene of --scenes, appended to a JSONL file; resumable."""
    from .. import batch

    bad: list[str] = []
    kept: list[str] = []
    progress = _Progress()

    def keep(key: str, status: str) -> None:
        kept.append(key)
        if status == "error":
            bad.append(key)

    def note(finished: int, total: int) -> None:
        earlier = f" ({len(kept):,} done before)" if kept else ""
        progress.note(f"batch: {finished:,}/{total:,} jobs{earlier} -> {args.output}")

    def record(done: dict[str, Any]) -> None:
        if done["status"] == "error":
            bad.append(done["job"])
            progress.done()
            print(f"kfsem: {done['job']}: {done['error']}", file=sys.stderr)

    processes = args.jobs or (1 if args.dask else _cpus())
    try:
        written, skipped = batch.run_batch(
            args.models, args.scenes, args.output, jobs=processes,
            time_limit_per_job=args.time_limit_per_job, dask=args.dask, progress=note,
            on_record=record, on_kept=keep)
    finally:
        progress.done()
    with _reader_may_close():
        print(f"{args.output}: {written} job(s) run, {skipped} already there, "
              f"{len(bad)} with bad input")
    if bad:
        sys.stdout.flush()
        print(f"kfsem: {len(bad)} of {written + skipped} jobs had bad input (status "
              f"\"error\" in {args.output})", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK
