"""The ``kfsem`` command line.

Exit codes: 0 a grouping exists (or the command succeeded), 1 no grouping
exists (and it was explained), 2 bad input or usage, with a one-paragraph
message and no traceback, 3 the time limit was reached before an answer.
Progress on long runs goes to standard error, and only on a terminal.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .config import LearningConfig
from .describe import model_summary
from .errors import KfsemError
from .explanation import Explanation, explain
from .learning import learn
from .loading import load_demonstrations, load_scene
from .modelfile import load_model, save_model
from .records import Scene
from .search import SolveStatus
from .solving import Solution, enumerate_groupings, solve
from .taskmodel import TaskModel

__all__ = ["main", "bundled_instances"]

EXIT_OK, EXIT_NO_GROUPING, EXIT_BAD_INPUT, EXIT_UNKNOWN = 0, 1, 2, 3
_SITUATIONAL_ROLE = {"on": "holds {}", "next_to": "next to {}", "has": "on {}"}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # usage errors exit 2 without a traceback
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
    """The ``instances/`` folder beside the source tree, else ./instances."""
    beside_source = Path(__file__).resolve().parents[2] / "instances"
    return beside_source if beside_source.is_dir() else Path.cwd() / "instances"


def _tasks(root: Path) -> list[Path]:
    tasks = sorted(p.parent for p in root.glob("*/demonstrations.json"))
    if not tasks:
        raise KfsemError(f"no task folders with a demonstrations.json under '{root}'; "
                         "pass --instances DIR")
    return tasks


def _config(path: str | None) -> LearningConfig | None:
    """A LearningConfig from a JSON file of settings (unknown keys are an error)."""
    if path is None:
        return None
    try:
        settings = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise KfsemError(f"cannot read the learning settings '{path}': {error}") from None
    if not isinstance(settings, dict):
        raise KfsemError(f"learning settings '{path}' must be a JSON object of settings, "
                         "e.g. {\"range_rule\": \"min_max\"}")
    try:
        return LearningConfig.from_dict(settings)
    except TypeError as error:
        raise KfsemError(f"learning settings '{path}': {error}") from None


def _learned(path: str | Path, progress: _Progress, config: LearningConfig | None = None
             ) -> TaskModel:
    demos = load_demonstrations(path)
    progress.note(f"learning {len(demos.demonstrations)} demonstrations from {path} ...")
    model = learn(demos, config=config)
    progress.done()
    return model


def _format_value(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _object_line(model: TaskModel, scene: Scene, object_id: str) -> str:
    i = scene.index_of(object_id)
    values = [f"{a}: {_format_value(scene.attributes[a][i])}" for a in model.attributes
              if a in scene.attributes and scene.attributes[a][i] is not None]
    return f"{object_id} {{{', '.join(values)}}}"


def _print_solution(model: TaskModel, scene: Scene, solution: Solution) -> None:
    for group, object_id in solution.assignment.items():
        node = model.group(group)
        role = node.get("action") or _SITUATIONAL_ROLE[node["relation"]].format(node["anchor"])
        print(f"  {group} {role:24s} -> {_object_line(model, scene, object_id)}")
    print(f"  targets ({model.frame} frame, gripper then position and quaternion x, y, z, w):")
    for t in solution.targets:
        position = ", ".join(f"{v:.4f}" for v in t.position)
        orientation = ", ".join(f"{v:.4f}" for v in t.orientation)
        command = "close" if t.gripper == "closed" else "open"
        print(f"    {t.group}: {command:5s} at ({position})  q = ({orientation})")


def _print_explanation(explanation: Explanation) -> None:
    print("  no grouping exists:")
    for reason in explanation.reasons:
        print(f"    - {reason}")
    if explanation.closest:
        print("  closest candidates:")
        for group, candidates in explanation.closest.items():
            for c in candidates:
                print(f"    {group}: {c.object_id} rejected because {c.reason}")


def _learn(args: argparse.Namespace) -> int:
    model = _learned(args.demonstrations, _Progress(), _config(args.config))
    save_model(model, args.output)
    print(f"learned {args.demonstrations} -> {args.output}")
    print(model_summary(model))
    return EXIT_OK


def _solve(args: argparse.Namespace) -> int:
    model, scene = load_model(args.model), load_scene(args.scene)
    if args.all or args.limit is not None:
        progress = _Progress()
        progress.note("enumerating groupings ...")
        groupings = enumerate_groupings(
            model, scene, limit=args.limit, time_limit=args.time_limit,
            progress=lambda found: progress.note(f"enumerating groupings: {found:,} found"))
        progress.done()
        solutions = list(groupings)
        if args.json:
            print(json.dumps([s.to_dict() for s in solutions], indent=1))
        else:
            print(f"{args.scene}: {len(solutions)} grouping(s)"
                  f"{'' if groupings.status is not SolveStatus.UNKNOWN else ' (time limit reached: incomplete)'}")
            for k, solution in enumerate(solutions, start=1):
                print(f" grouping {k}:")
                _print_solution(model, scene, solution)
            if not solutions and groupings.status is SolveStatus.INFEASIBLE:
                _print_explanation(explain(model, scene))
        if groupings.status is SolveStatus.UNKNOWN and not solutions:
            return EXIT_UNKNOWN
        return EXIT_OK if solutions else EXIT_NO_GROUPING
    solution = solve(model, scene, time_limit=args.time_limit)
    if args.json:
        print(json.dumps(solution.to_dict(), indent=1))
    elif solution.feasible:
        print(f"{args.scene}: a grouping")
        _print_solution(model, scene, solution)
    elif solution.status is SolveStatus.INFEASIBLE:
        print(f"{args.scene}:")
        _print_explanation(solution.explanation)
    else:
        print(f"{args.scene}: time limit reached before a grouping was found or ruled out")
    return {SolveStatus.FEASIBLE: EXIT_OK, SolveStatus.INFEASIBLE: EXIT_NO_GROUPING,
            SolveStatus.UNKNOWN: EXIT_UNKNOWN}[solution.status]


def _explain(args: argparse.Namespace) -> int:
    model, scene = load_model(args.model), load_scene(args.scene)
    explanation = explain(model, scene)
    if args.json:
        print(json.dumps(explanation.to_dict(), indent=1))
    elif explanation.empty:
        print(f"{args.scene}: a grouping exists; nothing to explain (see `kfsem solve`)")
    else:
        print(f"{args.scene}:")
        _print_explanation(explanation)
    return EXIT_OK if explanation.empty else EXIT_NO_GROUPING


def _show(args: argparse.Namespace) -> int:
    from .plotting import draw  # matplotlib is an optional extra

    model = load_model(args.model)
    scene = load_scene(args.scene) if args.scene else None
    draw(model, args.output, scene=scene)
    print(f"wrote {args.output}")
    return EXIT_OK


def _demo(args: argparse.Namespace) -> int:
    progress = _Progress()
    for task in _tasks(Path(args.instances)):
        model = _learned(task / "demonstrations.json", progress)
        print(f"== {task.name}: learned {len(model.groups)} groups from "
              f"{len(model.graph.graph['demonstrations'])} demonstrations")
        for line in model_summary(model).splitlines():
            print(f"   {line}")
        for scene_path in sorted((task / "scenes").glob("*.json")):
            scene = load_scene(scene_path)
            groupings = enumerate_groupings(model, scene, limit=args.limit)
            count = f"{len(groupings)}{'+' if len(groupings) == args.limit else ''}"
            print(f"-- {task.name}/{scene_path.stem}: {count} grouping(s)")
            if len(groupings):
                _print_solution(model, scene, next(groupings))
            else:
                _print_explanation(explain(model, scene))
    return EXIT_OK


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="kfsem", description="Learn tasks from keyframe demonstrations "
                     "and reproduce them in new scenes.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    learn_cmd = commands.add_parser("learn", help="learn a task model and save it")
    learn_cmd.add_argument("demonstrations", help="a kfsem.demonstrations/1 JSON file")
    learn_cmd.add_argument("-o", "--output", required=True, help="the model file to write")
    learn_cmd.add_argument("--config", help="a JSON object of LearningConfig settings, e.g. "
                           "{\"range_rule\": \"min_max\", \"w_max\": 0.03}")
    learn_cmd.set_defaults(run=_learn)
    solve_cmd = commands.add_parser("solve", help="choose objects and targets in a scene")
    solve_cmd.add_argument("model", help="a task model written by `kfsem learn`")
    solve_cmd.add_argument("scene", help="a kfsem.scene/1 JSON file")
    solve_cmd.add_argument("--all", action="store_true", help="every grouping, in order")
    solve_cmd.add_argument("--limit", type=int, help="at most this many groupings (implies --all)")
    solve_cmd.add_argument("--time-limit", type=float, help="seconds before giving up (exit 3)")
    solve_cmd.add_argument("--json", action="store_true", help="print Solution.to_dict() JSON")
    solve_cmd.set_defaults(run=_solve)
    explain_cmd = commands.add_parser("explain", help="why a scene has no grouping")
    explain_cmd.add_argument("model")
    explain_cmd.add_argument("scene")
    explain_cmd.add_argument("--json", action="store_true", help="print Explanation.to_dict()")
    explain_cmd.set_defaults(run=_explain)
    show = commands.add_parser("show", help="draw a task model (and a solved scene)")
    show.add_argument("model")
    show.add_argument("--scene", help="also draw this scene from above, solved or explained")
    show.add_argument("-o", "--output", required=True, help="a .png or .svg file to write")
    show.set_defaults(run=_show)
    demo = commands.add_parser("demo", help="learn and reproduce every bundled instance")
    demo.add_argument("--instances", default=str(bundled_instances()),
                      help="folder of task folders (default: the bundled instances/)")
    demo.add_argument("--limit", type=int, default=10_000,
                      help="count at most this many alternatives per scene")
    demo.set_defaults(run=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.run(args)
    except KfsemError as error:
        print(f"kfsem: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
