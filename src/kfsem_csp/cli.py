"""The ``kfsem`` command line.

Exit codes: 0 a grouping exists (or the command succeeded), 1 no grouping
exists (and it was explained), 2 bad input or usage, with a one-paragraph
message and no traceback, 3 the time limit was reached before an answer,
4 an unexpected internal error (a one-line message asking for a report).
Progress on long runs goes to standard error, and only on a terminal. A
reader that closes standard output early (``kfsem demo | head``) ends the
output quietly. Outputs are written to a temporary file and renamed, are
never one of the command's inputs, and replace an existing file only with
``--force``. An option combination that a command would ignore is a usage error.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, NoReturn, TypeVar

from .config import LearningConfig
from .errors import InputFormatError, KfsemError, ObjectiveError
from .io.document_checks import show as _shown
from .io.inputs import (
    DEMONSTRATIONS_FORMAT,
    SCENE_FORMAT,
    _read_json,
    demonstrations_from_dict,
    load_demonstrations,
    load_scene,
    parse_document,
    scene_from_dict,
)
from .io.json_text import JsonTextProblem, read_input_text
from .io.model_file import load_model, model_from_dict, model_from_text, save_model
from .io.outputs import refuse_existing, write_bytes_atomically
from .learn.learner import learn
from .learn.report import learning_report
from .model.describe import model_summary
from .model.task_model import MODEL_FORMAT, TaskModel
from .records import DemonstrationSet, Scene
from .reproduce.objectives import BaseDistance, NotInGoal, Travel, Weights
from .reproduce.rules import Rules
from .results import SolveStatus

__all__ = ["main", "bundled_instances"]

EXIT_OK, EXIT_NO_GROUPING, EXIT_BAD_INPUT, EXIT_UNKNOWN, EXIT_INTERNAL = 0, 1, 2, 3, 4
T = TypeVar("T")
_EXIT_OF = {SolveStatus.FEASIBLE: EXIT_OK, SolveStatus.INFEASIBLE: EXIT_NO_GROUPING,
            SolveStatus.UNKNOWN: EXIT_UNKNOWN}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # usage errors exit 2 without a traceback
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"kfsem: error: {message}\n")


class _Progress:
    """A one-line progress note on a terminal's standard error; silent when piped."""

    def __init__(self) -> None:
        self.enabled = sys.stderr.isatty()

    def note(self, text: str) -> None:
        if self.enabled:
            sys.stderr.write(f"\r\x1b[K{text}")
            sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\r\x1b[K")
            sys.stderr.flush()


def bundled_instances() -> Path:
    """The bundled instances: shipped inside the package, or ``instances/`` of a checkout."""
    packaged = Path(__file__).resolve().parent / "instances"  # an installed wheel
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "instances"  # a source or editable install


def _tasks(root: Path) -> list[Path]:
    tasks = sorted(p.parent for p in root.glob("*/demonstrations.json"))
    if not tasks:
        raise KfsemError(f"no task folders with a demonstrations.json under '{root}'; "
                         "pass --instances DIR")
    return tasks


def _config(setting: str | None) -> LearningConfig | None:
    """A LearningConfig from a JSON object given inline or in a file (unknown keys: error)."""
    if setting is None:
        return None
    inline = setting.lstrip().startswith("{")
    where = "the learning settings given to --config" if inline else f"learning settings '{setting}'"
    try:  # a file is read as every input is: bounded, strict JSON or YAML
        settings = json.loads(setting) if inline else _read_json(setting)[0]
    except (ValueError, RecursionError) as error:  # InputFormatError is a ValueError
        raise KfsemError(f"cannot read {where}: {error}; give a JSON object such as "
                         "'{\"range_rule\": \"min_max\"}' or the path of a file holding one"
                         ) from None
    if not isinstance(settings, dict):
        raise KfsemError(f"{where} must be a JSON object of settings, "
                         "e.g. {\"range_rule\": \"min_max\"}")
    try:
        return LearningConfig.from_dict(settings)
    except TypeError as error:
        raise KfsemError(f"{where}: {error}") from None


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive whole number")
    return value


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of seconds")
    return value


def _say(lines: Iterable[str]) -> None:
    """Print an answer's words (:meth:`kfsem_csp.results.Worded.lines`), line by line."""
    for line in lines:
        print(line)


@contextlib.contextmanager
def _reader_may_close() -> Iterator[None]:
    """Stop printing quietly when the reader of standard output goes away (``| head``)."""
    try:
        yield
        sys.stdout.flush()
    except BrokenPipeError:
        # Point stdout at /dev/null so that the interpreter's final flush cannot fail too.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _same_file(a: str | Path, b: str | Path) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve() or os.path.samefile(a, b)
    except OSError:
        return False


def _check_output(output: str, inputs: list[str | None], force: bool) -> None:
    """Refuse to overwrite an input, or an existing file without ``--force``."""
    for given in inputs:
        if given is not None and given != "-" and _same_file(output, given):
            raise KfsemError(f"the output '{output}' is also an input of this command; "
                             "write the output to another file")
    if Path(output).exists() and not force:
        raise KfsemError(f"'{output}' exists already; pass --force to replace it, or choose "
                         "another output file")


def _learned(demos: DemonstrationSet, path: str | Path, progress: _Progress,
             config: LearningConfig | None = None) -> TaskModel:
    progress.note(f"learning {len(demos.demonstrations)} demonstrations from {path} ...")
    model = learn(demos, config=config)
    progress.done()
    return model


def _learn(args: argparse.Namespace) -> int:
    _check_output(args.output, [args.demonstrations, args.config], args.force)
    demonstrations = _read(args.demonstrations, load_demonstrations, _demonstrations_text)
    model = _learned(demonstrations, args.demonstrations, _Progress(), _config(args.config))
    save_model(model, args.output)
    with _reader_may_close():
        print(f"learned {args.demonstrations} -> {args.output}")
        print(model_summary(model))
        _say(learning_report(model, demonstrations).lines())
    return EXIT_OK


_STDIN = "<stdin>"


def _read(path: str, from_path: Callable[[str], T], from_text: Callable[[str], T]) -> T:
    """Load ``path`` with a loader, or standard input when the path is ``-``.

    Standard input is parsed by the same readers as files, so it is held to the
    same rules (a key written twice, deep nesting, over-long numbers, the size limit).
    """
    if path == "-":
        try:  # bytes, bounded as files are (a test may give text without a buffer)
            text = read_input_text(getattr(sys.stdin, "buffer", sys.stdin))
        except JsonTextProblem as problem:
            what = (f"is not UTF-8 text (byte 0x{problem.byte:02x} at line {problem.line}, "
                    f"column {problem.column})" if problem.kind == "encoding"
                    else f"is {problem.detail}")
            raise KfsemError(f"standard input {what}; pipe in a kfsem JSON file") from None
        return from_text(text)
    return from_path(path)


def _scene_text(text: str) -> Scene:
    return scene_from_dict(parse_document(text, _STDIN), source=_STDIN)


def _demonstrations_text(text: str) -> DemonstrationSet:
    return demonstrations_from_dict(parse_document(text, _STDIN), source=_STDIN)


def _model_text(text: str) -> TaskModel:
    return model_from_text(text, source=_STDIN)


def _model_and_scene(args: argparse.Namespace) -> tuple[TaskModel, Scene]:
    if args.model == "-" and args.scene == "-":
        raise KfsemError("only one of MODEL and SCENE can be read from standard input ('-')")
    try:
        model = _read(args.model, load_model, _model_text)
    except KfsemError:
        if _format_of(args.model) == SCENE_FORMAT and _format_of(args.scene) == MODEL_FORMAT:
            raise KfsemError(f"'{args.model}' is a scene and '{args.scene}' a task model: the "
                             f"model comes first, kfsem {args.command} MODEL SCENE") from None
        raise
    return model, _read(args.scene, load_scene, _scene_text)


def _format_of(path: str) -> object:
    """The ``format`` field of a JSON or YAML file, or None when there is none to read."""
    if path == "-":
        return None
    try:
        data = _read_json(path)[0]
    except KfsemError:
        return None
    return data.get("format") if isinstance(data, dict) else None


def _enumerate(args: argparse.Namespace, model: TaskModel, scene: Scene) -> int:
    from .reproduce.explanation import explain
    from .reproduce.solving import enumerate_groupings
    progress = _Progress()
    progress.note("enumerating groupings ...")
    objective, rules = _objective(args), _rules(args)
    groupings = enumerate_groupings(
        model, scene, limit=args.limit, order="lexicographic" if objective is None else "cost",
        objective=objective, rules=rules, time_limit=args.time_limit,
        progress=lambda found: progress.note(f"enumerating groupings: {found:,} found"))
    progress.done()
    explanation = (explain(model, scene, rules=rules, time_limit=args.time_limit)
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


def _rules(args: argparse.Namespace) -> Rules | None:
    """The operator's rules from --pin, --exclude, --relax and --workspace-*; None if none."""
    rules = Rules.from_text(pins=args.pin, exclude=args.exclude, relax=args.relax,
                            box=args.workspace_box, sphere=args.workspace_sphere)
    return None if rules == Rules() else rules


def _point(text: str, option: str) -> tuple[float, float, float]:
    from .records import point  # here, not at the top: cli.py is being cut into modules

    try:
        return point([float(v) for v in text.split(",")], option, ObjectiveError)
    except ValueError:  # a word, or not three finite numbers (a KfsemError is a ValueError)
        raise ObjectiveError(f"{option} {text!r}: write X,Y,Z in metres, e.g. 0,0,0.3") from None


_ORIGIN = "0,0,0"


def _objective(args: argparse.Namespace) -> list | None:
    """The objective terms of --objective (summed) and --weight; None if none."""
    terms: list = []
    for name in args.objective or ():
        if name == "travel":
            terms.append(Travel(_point(args.start or _ORIGIN, "--start")))
        elif name == "base-distance":
            terms.append(BaseDistance(_point(args.base or _ORIGIN, "--base")))
        else:
            terms.append(NotInGoal())
    if args.weight:
        weights: dict[str, float] = {}
        for text in args.weight:
            obj, sign, cost = text.partition("=")
            if obj.strip() in weights:
                raise ObjectiveError(f"--weight {text!r}: {obj.strip()} has a weight already; "
                                     "give each object one --weight")
            try:
                weights[obj.strip()] = float(cost)
            except ValueError:
                raise ObjectiveError(f"--weight {text!r}: write OBJECT=COST, e.g. "
                                     "--weight O3=0.5 (metres of travel)") from None
            if not sign or not obj.strip():
                raise ObjectiveError(f"--weight {text!r}: write OBJECT=COST")
        terms.append(Weights(objects=weights))
    return terms or None


def _repeat(args: argparse.Namespace, model: TaskModel, scene: Scene) -> int:
    from .reproduce.repetitions import plan_repetitions
    plan = plan_repetitions(model, scene, max_repetitions=args.repeat or None,
                            objective=_objective(args), rules=_rules(args),
                            time_limit=args.time_limit)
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
    from .reproduce.solving import solve
    if args.bag is not None:
        refuse_existing(args.bag)  # before the solve, not after it
    model, scene = _model_and_scene(args)
    if args.repeat is not None:
        return _repeat(args, model, scene)
    if args.all or args.limit is not None:
        return _enumerate(args, model, scene)
    solution = solve(model, scene, objective=_objective(args), rules=_rules(args),
                     time_limit=args.time_limit)
    if args.bag is not None and solution.feasible:
        from .io.bags import write_targets_bag  # rosbags is an optional extra
        write_targets_bag(solution, args.bag, frame=scene.frame)
    elif args.bag is not None:
        print(f"kfsem: no bag written to '{args.bag}': there are no targets (exit "
              f"{_EXIT_OF[solution.status]})", file=sys.stderr)
    with _reader_may_close():
        if args.format == "ros" and solution.feasible:
            from .io.bags import ros_messages
            print(json.dumps(ros_messages(solution, scene.frame), indent=1))
            return _EXIT_OF[solution.status]
        if args.json:
            print(json.dumps(solution.to_dict(), indent=1))
        elif solution.feasible:
            print(f"{args.scene}: {solution.heading('a grouping')}")
            _say(solution.lines(model, scene))
        elif solution.status is SolveStatus.INFEASIBLE and solution.explanation is not None:
            print(f"{args.scene}:")
            _say(solution.explanation.lines())
        else:
            print(f"{args.scene}: time limit reached before a grouping was found or ruled out")
    return _EXIT_OF[solution.status]


def _explain(args: argparse.Namespace) -> int:
    from .reproduce.cores import all_cores
    from .reproduce.corrections import corrections
    from .reproduce.explanation import explain
    from .reproduce.repairs import repairs
    model, scene = _model_and_scene(args)
    started = time.monotonic()
    rules = _rules(args)
    explanation = explain(model, scene, rules=rules, time_limit=args.time_limit)
    fixes = changes = None
    if args.fix and explanation.status is SolveStatus.INFEASIBLE:
        def left() -> float | None:
            return None if args.time_limit is None else max(
                1e-3, args.time_limit - (time.monotonic() - started))

        fixes = corrections(model, scene, limit=args.fix, rules=rules, time_limit=left())
        changes = repairs(model, scene, limit=args.fix, rules=rules, time_limit=left())
    reasons = None
    if args.cores and explanation.status is SolveStatus.INFEASIBLE:
        reasons = all_cores(model, scene, limit=args.cores, rules=rules,
                            time_limit=args.time_limit)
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


def _show(args: argparse.Namespace) -> int:
    from .plot import draw  # matplotlib is an optional extra (imported when drawing)

    _check_output(args.output, [args.model, args.scene], args.force)
    model = load_model(args.model)
    scene = load_scene(args.scene) if args.scene else None
    if args.three_d:
        from .view3d import write_scene_html  # plotly is an optional extra
        assert scene is not None  # --3d needs --scene (_NEEDS)
        write_scene_html(model, scene, args.output, grouping=args.grouping)
    else:
        draw(model, args.output, scene=scene, grouping=args.grouping)
    with _reader_may_close():
        print(f"wrote {args.output}")
    return EXIT_OK


def _demo(args: argparse.Namespace) -> int:
    from .reproduce.explanation import explain
    from .reproduce.solving import enumerate_groupings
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


_KNOWN_FORMATS = (DEMONSTRATIONS_FORMAT, SCENE_FORMAT, MODEL_FORMAT)


def _counted(n: int, what: str) -> str:
    return f"{n} {what}{'' if n == 1 else 's'}"


def _validated(path: str) -> str:
    """The report line of one valid file; the loader's KfsemError when it is not valid.

    The file is read by the library's strict JSON reader and checked by the loader of the
    kind its ``format`` names; no JSON Schema is involved.
    """
    data, source = _read(path, _read_json, lambda text: (parse_document(text, _STDIN), _STDIN))
    shown = source.encode("utf-8", "backslashreplace").decode("utf-8")  # a name from any bytes
    fmt = data.get("format") if isinstance(data, dict) else None
    if fmt == DEMONSTRATIONS_FORMAT:
        demos = demonstrations_from_dict(data, source=source)
        keyframes = sum(d.n_keyframes for d in demos.demonstrations)
        detail = (f"{_counted(len(demos.demonstrations), 'demonstration')}, "
                  f"{_counted(keyframes, 'keyframe')}, "
                  f"{_counted(len(demos.attributes), 'attribute')}")
    elif fmt == SCENE_FORMAT:
        detail = _counted(scene_from_dict(data, source=source).n_objects, "object")
    elif fmt == MODEL_FORMAT:
        model = model_from_dict(data, source=source)
        detail = (f"{_counted(len(model.groups), 'group')}, "
                  f"{_counted(len(tuple(model.constraints())), 'constraint')}")
    else:
        known = ", ".join(_KNOWN_FORMATS)
        if not isinstance(data, dict):
            problem = f"is {_shown(data)}, not a JSON object, so it is no kfsem file"
        elif "format" not in data:
            problem = "has no 'format' field"
        else:
            problem = f"has the format {_shown(fmt)}, which this version of kfsem-csp does not read"
        raise InputFormatError(f"file '{shown}' {problem}. kfsem validate reads the formats "
                               f"{known}: give the file's kind in its 'format' field")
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


# Every option combination a command would otherwise ignore is refused as a usage error
# (exit 2) before any file is read. Options are written as the user writes them:
# "--bag", or "--format ros" for one value of an option.
_ONE_BAG = "the bag holds the targets of one grouping"
_ONE_PRINT = "the messages printed are those of one grouping"
_SCENE_ONLY = "a scene is read from the object poses alone"
_CONFLICTS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "solve": (
        ("--repeat", "--all", "--repeat plans repetitions, --all lists groupings"),
        ("--repeat", "--limit", "--repeat plans repetitions, --limit lists groupings"),
        ("--bag", "--all", _ONE_BAG),
        ("--bag", "--limit", _ONE_BAG),
        ("--bag", "--repeat", _ONE_BAG),
        ("--format ros", "--all", _ONE_PRINT),
        ("--format ros", "--limit", _ONE_PRINT),
        ("--format ros", "--repeat", _ONE_PRINT),
        ("--format ros", "--json", "each chooses what is printed"),
    ),
    "import-bag": tuple((option, "--scene", _SCENE_ONLY) for option in (
        "--tool-frame", "--ee-topic", "--gripper-topic", "--gripper-threshold",
        "--gripper-closed-above", "--keyframes", "--keyframe-topic", "--rest-seconds",
        "--schema", "--bag-attributes")),
}
_NEEDS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "solve": (
        ("--start", "--objective travel", "it is where the travel starts"),
        ("--base", "--objective base-distance", "it is where the distances are measured from"),
    ),
    "show": (
        ("--3d", "--scene", "the 3-D view shows a scene"),
        ("--grouping", "--scene", "it picks a grouping of the scene"),
    ),
    "import-bag": (
        ("--time", "--scene", "it is the instant of the scene"),
        ("--keyframe-topic", "--keyframes topic", "it is read for --keyframes topic only"),
        ("--keyframes topic", "--keyframe-topic", "each of its messages is a keyframe"),
        ("--rest-seconds", "--keyframes rest", "it is read for --keyframes rest only"),
    ),
}
#: The option naming each command's output file or folder (never standard output).
_OUTPUT_OPTION = {"learn": "-o", "show": "-o", "import-bag": "-o", "batch": "-o",
                  "solve": "--bag"}
_DESTINATION = {"-o": "output", "--3d": "three_d"}


def _given(args: argparse.Namespace, option: str) -> bool:
    """Whether ``option`` ("--bag", or "--format ros" for one value) is on the command line."""
    flag, _, value = option.partition(" ")
    held = getattr(args, _DESTINATION.get(flag, flag.lstrip("-").replace("-", "_")))
    if value:
        return held == value or (isinstance(held, list) and value in held)
    return held is not None and held is not False and held != []


def _option_problem(args: argparse.Namespace) -> str | None:
    """Why this combination of options cannot be carried out as given; None when it can."""
    for option, other, why in _CONFLICTS.get(args.command, ()):
        if _given(args, option) and _given(args, other):
            return f"{option} cannot be combined with {other}: {why}; drop one of them"
    for option, needed, why in _NEEDS.get(args.command, ()):
        if _given(args, option) and not _given(args, needed):
            return f"{option} needs {needed}: {why}"
    output = _OUTPUT_OPTION.get(args.command)
    if output is not None and getattr(args, _DESTINATION.get(output, output[2:])) == "-":
        return (f"{output} -: outputs are written to files, not to standard output; give a "
                "file name (./- for a file called '-')")
    return None


def _add_rules(command: argparse.ArgumentParser) -> None:
    rules = command.add_argument_group("operator rules")
    rules.add_argument("--pin", action="append", default=[], metavar="GROUP=OBJECT",
                       help="the group must select this object (repeatable)")
    rules.add_argument("--exclude", action="append", default=[], metavar="OBJECT",
                       help="no group may select this object (repeatable)")
    rules.add_argument("--relax", action="append", default=[], metavar="ID",
                       help="drop this learned constraint, e.g. equal:c2-c3:color (repeatable)")
    space = rules.add_mutually_exclusive_group()
    space.add_argument("--workspace-box", metavar="X0,Y0,Z0,X1,Y1,Z1",
                       help="every target must lie in this box (model frame, metres; write "
                            "--workspace-box=-0.2,... when it starts with a minus)")
    space.add_argument("--workspace-sphere", metavar="X,Y,Z,R",
                       help="every target must lie in this sphere")


def _add_objective(command: argparse.ArgumentParser) -> None:
    cost = command.add_argument_group("choosing the cheapest grouping")
    cost.add_argument("--objective", action="append", metavar="NAME",
                      choices=("travel", "base-distance", "not-in-goal"),
                      help="minimise this (repeatable, summed): travel (end-effector path "
                           "from --start through every target), base-distance (of the "
                           "objects handled, from --base), not-in-goal (avoid objects "
                           "already where the task puts them); with --all, list cheapest "
                           "first")
    cost.add_argument("--start", metavar="X,Y,Z",
                      help=f"where the hand starts, for travel (default {_ORIGIN})")
    cost.add_argument("--base", metavar="X,Y,Z",
                      help=f"the robot base, for base-distance (default {_ORIGIN})")
    cost.add_argument("--weight", action="append", metavar="OBJECT=COST",
                      help="a cost (metres of travel) for selecting this object (repeatable)")


def _mapping_file(path: str, what: str) -> dict[str, Any]:
    """A JSON or YAML file holding one mapping (a sidecar, a schema), read as every input is."""
    data = _read_json(path)[0]
    if not isinstance(data, dict):
        raise KfsemError(f"{what} file '{path}' holds {type(data).__name__}, not a mapping")
    return data


def _schema_option(values: list[str]) -> dict[str, Any]:
    """--schema NAME=KIND (repeatable), or --schema FILE (a JSON/YAML mapping)."""
    if len(values) == 1 and "=" not in values[0]:
        return _mapping_file(values[0], "schema")
    schema = {}
    for value in values:
        name, sep, kind = value.partition("=")
        if not sep or not name:
            raise KfsemError(f"--schema {value!r}: write NAME=discrete or NAME=continuous")
        schema[name] = kind
    return schema


def _import_bag(args: argparse.Namespace) -> int:
    from .io.bags import BagLayout, demonstrations_document_from_bags, scene_document_from_bag

    if not args.scene and not (args.schema and args.gripper_topic):
        raise KfsemError("importing demonstrations needs --schema and --gripper-topic")
    _check_output(args.output, [args.bag], args.force)
    sidecar = _mapping_file(args.attributes, "sidecar") if args.attributes else None
    per_bag = _mapping_file(args.bag_attributes, "sidecar") if args.bag_attributes else None
    if args.scene:
        assert sidecar is not None  # --bag-attributes is refused with --scene
        layout = BagLayout(base_frame=args.base_frame, object_frames=args.object_frame,
                           object_topic=args.object_topic, clock=args.clock)
        document = scene_document_from_bag(args.bag, layout, time=args.time, attributes=sidecar)
        scene_from_dict(document, source=args.bag)  # validated before it is written
    else:
        schema = _schema_option(args.schema)
        layout = BagLayout(
            base_frame=args.base_frame, tool_frame=args.tool_frame, ee_topic=args.ee_topic,
            gripper_topic=args.gripper_topic,
            gripper_threshold=_GRIPPER_THRESHOLD if args.gripper_threshold is None
            else args.gripper_threshold,
            gripper_closed_below=not args.gripper_closed_above,
            keyframes=args.keyframes or "gripper", keyframe_topic=args.keyframe_topic,
            rest_seconds=_REST_SECONDS if args.rest_seconds is None else args.rest_seconds,
            object_frames=args.object_frame, object_topic=args.object_topic, clock=args.clock)
        document = demonstrations_document_from_bags(
            args.bag, layout, schema=schema, attributes=sidecar,
            bag_attributes=per_bag)
        demonstrations_from_dict(document, source=args.bag)  # validated before it is written
    write_bytes_atomically(args.output, (json.dumps(document, indent=1) + "\n").encode())
    kind = "a scene" if args.scene else f"{len(document['demonstrations'])} demonstration(s)"
    with _reader_may_close():
        print(f"imported {args.bag} -> {args.output} ({kind})")
    return EXIT_OK


_GRIPPER_THRESHOLD, _REST_SECONDS = 0.5, 1.0


def _add_import_bag(commands: Any) -> None:
    bag_cmd = commands.add_parser("import-bag",
                                  help="demonstrations (or a scene) from ROS bags")
    bag_cmd.add_argument("bag", help="a ROS 1 .bag, a ROS 2 bag (directory, .mcap, .db3), or "
                         "a folder of bags (one demonstration each, sorted by name)")
    bag_cmd.add_argument("-o", "--output", required=True, help="the JSON file to write")
    bag_cmd.add_argument("--force", action="store_true", help="replace an existing output")
    bag_cmd.add_argument("--base-frame", required=True, help="the fixed frame of every pose")
    ee = bag_cmd.add_mutually_exclusive_group()
    ee.add_argument("--tool-frame", help="the end effector's /tf frame")
    ee.add_argument("--ee-topic", help="a geometry_msgs/PoseStamped topic in the base frame")
    bag_cmd.add_argument("--gripper-topic", help="a sensor_msgs/JointState or std_msgs/Bool "
                         "topic")
    bag_cmd.add_argument("--gripper-threshold", type=float,
                         help=f"a JointState gripper's closing position (default "
                              f"{_GRIPPER_THRESHOLD})")
    bag_cmd.add_argument("--gripper-closed-above", action="store_true",
                         help="the gripper is closed above the threshold (default: below)")
    bag_cmd.add_argument("--keyframes", choices=("gripper", "topic", "rest"),
                         help="where the keyframes are (default: gripper)")
    bag_cmd.add_argument("--keyframe-topic", help="with --keyframes topic: one keyframe per "
                         "message")
    bag_cmd.add_argument("--rest-seconds", type=float, help="with --keyframes rest: how "
                         f"long the end effector stays still (default {_REST_SECONDS})")
    objects = bag_cmd.add_mutually_exclusive_group()
    objects.add_argument("--object-frame", action="append", default=[], metavar="FRAME",
                         help="an object's /tf frame (repeatable; default: every sidecar id)")
    objects.add_argument("--object-topic", help="a geometry_msgs/PoseArray topic: pose i is "
                         "the i-th object of the sidecar")
    sidecars = bag_cmd.add_mutually_exclusive_group(required=True)
    sidecars.add_argument("--attributes", metavar="SIDECAR", help="YAML/JSON: object id -> "
                          "{attributes: {...}, extent: {x:, y:, z:}}, for every bag")
    sidecars.add_argument("--bag-attributes", metavar="SIDECARS", help="YAML/JSON: bag name "
                          "-> sidecar, one per bag")
    bag_cmd.add_argument("--schema", action="append", metavar="NAME=KIND|FILE",
                         help="an attribute and its kind (discrete/continuous), repeatable; or "
                              "a YAML/JSON file mapping them")
    bag_cmd.add_argument("--clock", choices=("header", "bag"), default="header")
    bag_cmd.add_argument("--scene", action="store_true", help="write a kfsem.scene/1 file of "
                         "one instant instead")
    bag_cmd.add_argument("--time", type=float, help="with --scene: seconds after the bag's "
                         "first message (default: its last instant)")
    bag_cmd.set_defaults(run=_import_bag)


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _batch(args: argparse.Namespace) -> int:
    """Every MODEL x every scene of --scenes, appended to a JSONL file; resumable."""
    from . import batch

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


def _add_batch(commands: Any) -> None:
    batch_cmd = commands.add_parser("batch", help="solve every scene of a folder against "
                                    "every model, into a resumable JSONL file")
    batch_cmd.add_argument("models", nargs="+", metavar="MODEL",
                           help="task models written by `kfsem learn`")
    batch_cmd.add_argument("--scenes", required=True, metavar="DIR", help="the folder of "
                           "scene files (*.json, *.yaml, *.yml; not its subfolders)")
    batch_cmd.add_argument("-o", "--output", required=True, metavar="FILE.jsonl",
                           help="one JSON record per job, appended; jobs already in it with the "
                                "same model, scene and time limit are skipped, so a stopped "
                                "batch resumes")
    where = batch_cmd.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=_positive_int, metavar="N",
                       help="worker processes on this machine (default: the CPUs available; "
                            "1 solves in this process)")
    where.add_argument("--dask", metavar="ADDRESS", help="run the jobs on the Dask "
                       "scheduler at tcp://HOST:PORT (needs the distributed extra; the files' "
                       "bytes are sent, no shared file system is needed; only a cluster you "
                       "trust: Dask unpickles what it sends back)")
    batch_cmd.add_argument("--time-limit-per-job", type=_positive_seconds, metavar="SECONDS",
                           help="seconds for each job's solve (its status is then 'unknown' "
                                "when reached)")
    batch_cmd.set_defaults(run=_batch)


def _add_time_limit(command: argparse.ArgumentParser) -> None:
    command.add_argument("--time-limit", type=_positive_seconds, metavar="SECONDS",
                         help="seconds for the whole command, set-up included (exit 3 when "
                              "reached before an answer)")


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="kfsem", description="Learn tasks from keyframe demonstrations "
                     "and reproduce them in new scenes.")
    parser.add_argument("--version", action="version", version=f"kfsem {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    learn_cmd = commands.add_parser("learn", help="learn a task model and save it")
    learn_cmd.add_argument("demonstrations", help="a kfsem.demonstrations/1 JSON file (- for "
                           "standard input)")
    learn_cmd.add_argument("-o", "--output", required=True, help="the model file to write")
    learn_cmd.add_argument("--config", help="LearningConfig settings: a JSON object such as "
                           "'{\"range_rule\": \"min_max\", \"w_max\": 0.03}', or the path of "
                           "a file holding one")
    learn_cmd.add_argument("--force", action="store_true", help="replace an existing output")
    learn_cmd.set_defaults(run=_learn)
    solve_cmd = commands.add_parser("solve", help="choose objects and targets in a scene")
    solve_cmd.add_argument("model", help="a task model written by `kfsem learn` (- for "
                           "standard input)")
    solve_cmd.add_argument("scene", help="a kfsem.scene/1 JSON file (- for standard input)")
    solve_cmd.add_argument("--all", action="store_true", help="every grouping, in order")
    solve_cmd.add_argument("--limit", type=_positive_int,
                           help="at most this many groupings (implies --all)")
    solve_cmd.add_argument("--repeat", type=_positive_int, nargs="?", const=0, default=None,
                           metavar="N", help="plan the most repetitions of the task in the "
                           "scene (at most N), in execution order")
    solve_cmd.add_argument("--format", choices=("text", "ros"), default="text",
                           help="ros: print the targets as ROS messages (a PoseArray, and a "
                                "PoseStamped with its gripper command per target) in JSON")
    solve_cmd.add_argument("--bag", metavar="OUT", help="also write the targets into a new ROS "
                           "2 MCAP bag (/kfsem/targets, /kfsem/target, /kfsem/gripper; needs "
                           "the ros extra); never overwrites")
    _add_objective(solve_cmd)
    _add_rules(solve_cmd)
    _add_time_limit(solve_cmd)
    solve_cmd.add_argument("--json", action="store_true",
                           help="print JSON: Solution.to_dict(), with --all an object with "
                                "status, complete, count, groupings and explanation, with "
                                "--repeat RepetitionPlan.to_dict()")
    solve_cmd.set_defaults(run=_solve)
    explain_cmd = commands.add_parser("explain", help="why a scene has no grouping")
    explain_cmd.add_argument("model")
    explain_cmd.add_argument("scene")
    _add_rules(explain_cmd)
    _add_time_limit(explain_cmd)
    explain_cmd.add_argument("--json", action="store_true", help="print Explanation.to_dict() "
                             "(with --fix, its 'corrections' too)")
    explain_cmd.add_argument("--cores", type=_positive_int, metavar="N", help="also list up to "
                             "N minimal cores: every independent reason, not just one")
    explain_cmd.add_argument("--fix", type=_positive_int, nargs="?", const=1, default=None,
                             metavar="N", help="also say which learned constraints to relax, "
                             "and which attribute values of the scene to change, so that the "
                             "scene has a grouping (up to N of each, fewest first; default 1)")
    explain_cmd.set_defaults(run=_explain)
    show = commands.add_parser("show", help="draw a task model (and a solved scene)")
    show.add_argument("model")
    show.add_argument("--scene", help="also draw this scene from above, solved or explained")
    show.add_argument("-o", "--output", required=True, help="a .png or .svg file to write "
                      "(with --3d, an .html file)")
    show.add_argument("--grouping", type=_positive_int, metavar="N", help="draw the scene's "
                      "N-th grouping in the documented order (default: the first)")
    show.add_argument("--3d", dest="three_d", action="store_true",
                      help="an interactive 3-D view of the scene in one self-contained HTML "
                           "file (needs the view extra: plotly)")
    show.add_argument("--force", action="store_true", help="replace an existing output")
    show.set_defaults(run=_show)
    validate = commands.add_parser("validate", help="check demonstrations, scene and model "
                                   "files and say what is wrong where")
    validate.add_argument("files", nargs="+", metavar="FILE", help="a kfsem.demonstrations/1, "
                          "kfsem.scene/1 or kfsem.model/1 JSON file, known by its 'format' "
                          "field (- for standard input)")
    validate.set_defaults(run=_validate)
    _add_import_bag(commands)
    _add_batch(commands)
    demo = commands.add_parser("demo", help="learn and reproduce every bundled instance")
    demo.add_argument("--instances", default=None,
                      help="folder of task folders (default: the bundled instances)")
    demo.add_argument("--limit", type=_positive_int, default=10_000,
                      help="count at most this many alternatives per scene")
    demo.set_defaults(run=_demo)
    for command in commands.choices.values():  # for usage errors found after parsing
        command.set_defaults(command_parser=command)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``kfsem`` with ``argv`` (default: the process's arguments); return the exit code."""
    args = _parser().parse_args(argv)
    problem = _option_problem(args)
    if problem is not None:
        args.command_parser.error(problem)
    try:
        return int(args.run(args))
    except KfsemError as error:
        print(f"kfsem: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("kfsem: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a bug: say so in one line, never as exit 1 ("no grouping")
        print(f"kfsem: internal error ({type(error).__name__}: {error}); please report it "
              "with the command and its input files", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
