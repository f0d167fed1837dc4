"""CP-SAT's solution callback for enumeration, apart so that ortools loads only with it.

:func:`~kfsem_csp.reproduce.search.search_by` imports this module only when CP-SAT has to
search (the propagation search could not decide).
"""

from __future__ import annotations

from collections.abc import Callable

from ortools.sat.python import cp_model

__all__ = ["Collector"]


class Collector(cp_model.CpSolverSolutionCallback):
    """Records each solution's group values, calls ``progress`` every 1,000, stops at
    ``limit``."""

    def __init__(self, indices: list[int], limit: int | None,
                 progress: Callable[[int], None] | None) -> None:
        super().__init__()
        self._indices = indices
        self._limit = limit
        self._progress = progress
        self.rows: list[tuple[int, ...]] = []
        self.left_behind = False  # the caller has answered: record nothing more

    def on_solution_callback(self) -> None:
        if self.left_behind:
            self.stop_search()
            return
        value = self.SolutionIntegerValue
        self.rows.append(tuple(value(i) for i in self._indices))
        if self._progress is not None and len(self.rows) % 1000 == 0:
            self._progress(len(self.rows))
        if self._limit is not None and len(self.rows) >= self._limit:
            self.stop_search()
