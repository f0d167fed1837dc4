"""One clock for a whole call: set-up, search and explanation share the time limit.

A public function (``solve``, ``enumerate_groupings``, ``explain``) makes a
:class:`Deadline` from its ``time_limit`` and hands it down. Stages ask it
between steps (:meth:`Deadline.check`) and give CP-SAT what is left
(:meth:`Deadline.remaining`), so typing a large scene or building its masks
counts against the limit as much as the search does; CP-SAT's calls themselves
are cut at the deadline by ``reproduce.search.run_solver``.

Every reading of the clock goes through :func:`now`, so that a test can stand a fake clock
in for it (one that runs out at the n-th reading, for every n) without waiting.
"""

from __future__ import annotations

import time

from .errors import KfsemError

__all__ = ["Deadline", "TimeLimitReached", "check_time_limit"]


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
