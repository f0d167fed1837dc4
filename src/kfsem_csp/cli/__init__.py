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

The package: ``parser`` (the subcommands, their options, the combinations refused),
``files`` (output checks, reading ``-``), ``options`` (what ``--config``, the rules and
the objective options say), ``console`` (exit codes, progress, standard output),
``commands`` (one function per subcommand) and ``import_bag``. What is printed for an
answer is the answer's own ``lines()`` (:class:`kfsem_csp.results.Worded`).
"""

from __future__ import annotations

import sys

from ..errors import KfsemError
from .commands import bundled_instances
from .console import EXIT_BAD_INPUT, EXIT_INTERNAL
from .parser import _option_problem, _parser

__all__ = ["main", "bundled_instances"]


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
