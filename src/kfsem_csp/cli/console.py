"""What a ``kfsem`` command says back: its exit codes, progress on a terminal, and
standard output that its reader may close early."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterable, Iterator

from ..results import SolveStatus

EXIT_OK, EXIT_NO_GROUPING, EXIT_BAD_INPUT, EXIT_UNKNOWN, EXIT_INTERNAL = 0, 1, 2, 3, 4
_EXIT_OF = {SolveStatus.FEASIBLE: EXIT_OK, SolveStatus.INFEASIBLE: EXIT_NO_GROUPING,
            SolveStatus.UNKNOWN: EXIT_UNKNOWN}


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
