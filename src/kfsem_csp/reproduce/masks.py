"""Compilation pass 2: constraint masks over a scene's objects and object pairs.

Each constraint kind evaluates its own mask (``object_mask`` / ``pair_mask``); this cache
computes each once per scene and slices it for later requests, and refuses a pairwise
mask that would be too large before allocating it. No solver here: the masks serve the
CP-SAT encoding, domain pruning, explanations and benchmarks alike.
"""

from __future__ import annotations

import numpy as np

from ..errors import ProblemTooLargeError
from ..model.constraints import ObjectConstraint, PairConstraint
from ..model.task_model import TaskModel
from ..records import Scene
from .scene_typing import scene_columns

__all__ = ["MaskCache", "MAX_MASK_CELLS"]

#: Largest pairwise mask (object pairs) built at once; a larger one is refused, not tried.
MAX_MASK_CELLS = 150_000_000
#: Peak bytes per mask cell: the boolean mask and its block's temporaries.
_BYTES_PER_CELL = 2


class MaskCache:
    """Constraint masks for one scene, computed on demand and reused.

    A unary mask covers all N objects. A pairwise mask is computed for the
    candidate rows and columns asked for and kept; a later request within
    them is a slice, one outside them recomputes over the union. Compiling
    many constraint subsets of one scene (explanations) shares one cache.
    """

    def __init__(self, model: TaskModel, scene: Scene) -> None:
        self.columns = scene_columns(model, scene)
        self._config = model.config
        self._unary: dict[str, np.ndarray] = {}
        self._pairs: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def unary(self, constraint: ObjectConstraint) -> np.ndarray:
        """(N,) boolean mask of a domain."""
        if constraint.id not in self._unary:
            self._unary[constraint.id] = constraint.object_mask(self.columns)
        return self._unary[constraint.id]

    def pair(self, constraint: PairConstraint, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(len(rows), len(cols)) mask of a pair constraint; rows, cols sorted indices.

        Raises
        ------
        ProblemTooLargeError
            Before allocating, when the mask would exceed :data:`MAX_MASK_CELLS`.
        """
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        if rows.size == 0 or cols.size == 0:
            return np.zeros((rows.size, cols.size), dtype=bool)
        cached = self._pairs.get(constraint.id)
        if cached is None or not (np.isin(rows, cached[0]).all() and np.isin(cols, cached[1]).all()):
            if cached is not None:
                rows_all, cols_all = np.union1d(rows, cached[0]), np.union1d(cols, cached[1])
            else:
                rows_all, cols_all = rows, cols
            _refuse_if_too_large(self.columns.scene, constraint, rows_all.size, cols_all.size)
            mask = constraint.pair_mask(self.columns, rows_all, cols_all, self._config)
            cached = self._pairs[constraint.id] = (rows_all, cols_all, mask)
        all_rows, all_cols, mask = cached
        return mask[np.ix_(np.searchsorted(all_rows, rows), np.searchsorted(all_cols, cols))]


def _refuse_if_too_large(scene: Scene, constraint: PairConstraint, rows: int, cols: int) -> None:
    """Predict a mask's memory from its pair count and refuse it before allocating."""
    if rows * cols <= MAX_MASK_CELLS:
        return
    a, b = constraint.groups
    raise ProblemTooLargeError(
        f"scene '{scene.source or '<memory>'}' has {rows:,} candidate objects for {a} and "
        f"{cols:,} for {b}, so constraint '{constraint.id}' would compare {rows * cols:,} "
        f"object pairs (more than {MAX_MASK_CELLS:,}, about "
        f"{rows * cols * _BYTES_PER_CELL / 2**30:.0f} GiB); crop the scene to the objects "
        "the robot can reach, or remove objects that cannot be the task's")
