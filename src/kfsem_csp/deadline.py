"""One clock for a whole call: set-up, search and explanation share the time limit.

A public function (``solve``, ``enumerate_groupings``, ``explain``) makes a
:class:`Deadline` from its ``time_limit`` and hands it down. Stages ask it
between steps (:meth:`Deadline.check`) and give CP-SAT what is left
(:meth:`Deadline.remaining`), so typing a large scene or building its masks
counts against the limit as much as the search does. A step that nothing can interrupt
(a CP-SAT call, one relation's pairs among 100,000 objects) runs through
:meth:`Deadline.within`: in a thread of its own, left behind once the deadline has passed.

Every reading of the clock goes through :func:`now`, so that a test can stand a fake clock
in for it (one that runs out at the n-th reading, for every n) without waiting.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TypeVar

from .errors import KfsemError

__all__ = ["Deadline", "TimeLimitReached", "check_time_limit", "GRACE"]

#: Seconds a CP-SAT call may run past the deadline before it is left behind, time for
#: CP-SAT to stop at its own limit (the call's answer is still to be built after it).
GRACE = 0.05

_T = TypeVar("_T")


def now() -> float:
    """The clock every Deadline reads: ``time.monotonic()``."""
    return time.monotonic()


class TimeLimitReached(Exception):
    """Internal: the call's time limit ran out (caught by the public functions)."""


def check_time_limit(time_limit: object) -> float | None:
    """``time_limit`` as seconds, or ``None``; a clear error for anything else."""
    if time_limit is None:
        return None
    if (isinstance(time_limit, bool) or not isinstance(time_limit, (int, float))
            or not time_limit > 0):  # NaN is not > 0 either
        raise KfsemError(f"time_limit is {time_limit!r}; give a positive number of seconds "
                         "or None")
    return float(time_limit)


class Deadline:
    """The moment a call must have answered by (monotonic clock); ``None``: no limit."""

    def __init__(self, time_limit: float | None = None) -> None:
        self._end: float | None = None
        self.restart(time_limit)

    def restart(self, time_limit: float | None) -> None:
        """Run again, ``time_limit`` seconds from now: the next call of a session that keeps
        one Deadline, which its caches and lazily built parts read."""
        seconds = check_time_limit(time_limit)
        self._end = None if seconds is None else now() + seconds

    @property
    def limited(self) -> bool:
        return self._end is not None

    def remaining(self) -> float | None:
        """Seconds left (at least 0.0), or ``None`` without a limit."""
        if self._end is None:
            return None
        return max(0.0, self._end - now())

    def expired(self) -> bool:
        return self._end is not None and now() >= self._end

    def check(self) -> None:
        """Raise :class:`TimeLimitReached` when the time is up."""
        if self.expired():
            raise TimeLimitReached

    def within(self, step: Callable[[], _T], *, stop: Callable[[], None] | None = None,
               grace: float = 0.0) -> _T:
        """``step()``, back by the deadline (plus ``grace`` seconds) whatever the step does.

        With a limit the step runs in a thread of its own; if it has not returned by then,
        ``stop`` (if given) asks it to end and :class:`TimeLimitReached` is raised at once.
        The thread finishes on its own and its result is dropped (it is not a daemon: the
        interpreter waits for it at exit rather than tear a native call down midway). What
        the step raises is raised here.

        Raises
        ------
        TimeLimitReached
            When the deadline has passed, before the step or (plus ``grace``) during it.
        """
        remaining = self.remaining()
        if remaining is None:
            return step()
        if remaining <= 0:
            raise TimeLimitReached
        outcome: list[_T] = []
        failure: list[BaseException] = []

        def call() -> None:
            try:
                outcome.append(step())
            except BaseException as error:  # handed to the caller's thread
                failure.append(error)

        thread = threading.Thread(target=call, name="kfsem step")
        thread.start()
        try:
            thread.join(remaining + grace)
        finally:
            if thread.is_alive() and stop is not None:  # the deadline, or an interrupt
                stop()
        if thread.is_alive():
            raise TimeLimitReached
        if failure:
            raise failure[0]
        return outcome[0]
