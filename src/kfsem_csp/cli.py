"""The ``kfsem`` command line.

Exit codes: 0 success (a grouping exists), 1 no grouping exists (explained),
2 bad input or usage, with a one-paragraph message and no traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .describe import model_summary
from .errors import KfsemError
from .learning import learn
from .loading import load_demonstrations
from .modelfile import save_model

__all__ = ["main", "bundled_instances"]

EXIT_OK, EXIT_NO_GROUPING, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # usage errors exit 2 without a traceback
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"kfsem: error: {message}\n")


def bundled_instances() -> Path:
    """The ``instances/`` folder shipped beside the source tree, else ./instances."""
    beside_source = Path(__file__).resolve().parents[2] / "instances"
    return beside_source if beside_source.is_dir() else Path.cwd() / "instances"


def _tasks(root: Path) -> list[Path]:
    tasks = sorted(p.parent for p in root.glob("*/demonstrations.json"))
    if not tasks:
        raise KfsemError(f"no task folders with a demonstrations.json under '{root}'; "
                         "pass --instances DIR")
    return tasks


def _learn(args: argparse.Namespace) -> int:
    model = learn(load_demonstrations(args.demonstrations))
    save_model(model, args.output)
    print(f"learned {args.demonstrations} -> {args.output}")
    print(model_summary(model))
    return EXIT_OK


def _demo(args: argparse.Namespace) -> int:
    for task in _tasks(Path(args.instances)):
        model = learn(load_demonstrations(task / "demonstrations.json"))
        print(f"== {task.name}: {len(model.groups)} groups")
        print(model_summary(model))
    return EXIT_OK


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="kfsem", description="Learn tasks from keyframe demonstrations "
                     "and reproduce them in new scenes.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    learn_cmd = commands.add_parser("learn", help="learn a task model and save it")
    learn_cmd.add_argument("demonstrations", help="a kfsem.demonstrations/1 JSON file")
    learn_cmd.add_argument("-o", "--output", required=True, help="the model file to write")
    learn_cmd.set_defaults(run=_learn)
    demo = commands.add_parser("demo", help="learn and reproduce every bundled instance")
    demo.add_argument("--instances", default=str(bundled_instances()),
                      help="folder of task folders (default: the bundled instances/)")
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
