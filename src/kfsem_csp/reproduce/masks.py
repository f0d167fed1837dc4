"""Compilation pass 2: which objects and object pairs each constraint allows.

Each constraint kind evaluates its own mask over objects (``object_mask``) and its own
pair set over object pairs (``pair_set``: listed pairs or key intervals, never N x N;
:mod:`kfsem_csp.pair_sets`), and a relation (:mod:`.relations`) the conjunction of its
members' pair sets; this cache computes each once per scene and reuses it. A
dense pairwise mask is built only on request (explanations, repairs, costs), and refused
before allocating when it would be too large. No solver here: the same sets serve the
CP-SAT encoding, domain pruning, explanations and benchmarks alike.
"""

from __future__ import annotations

import numpy as np

from ..deadline import Deadline
from ..errors import ProblemTooLargeError
from ..model.constraints import ObjectConstraint, PairConstraint
from ..model.task_model import TaskModel
from ..pair_sets import PairSet, SparsePairs, conjunction
from ..records import Scene
from .relations import Relation
from .scene_typing import scene_columns

__all__ = ["MaskCache", "MAX_MASK_CELLS"]

#: Largest dense pairwise mask (object pairs) built at once; a larger one is refused.
MAX_MASK_CELLS = 150_000_000
#: Peak bytes per mask cell: the boolean mask and its temporaries.
_BYTES_PER_CELL = 2


class MaskCache:
    """Constraint masks and pair sets for one scene, computed on demand and reused.

    A unary mask covers all N objects, and so do key intervals. Listed pairs are computed
    for the candidate rows and columns asked for and kept; a later request within them
    reuses them, and one outside them computes them over every object (so at most twice).
    Compiling many constraint subsets of one scene (explanations) shares one cache.

    With a ``deadline``, typing the scene and each pair set or dense mask (one relation's
    pairs among 100,000 objects: 0.3 s and more, nothing to interrupt inside) run through
    :meth:`~kfsem_csp.deadline.Deadline.within`: left behind once it has passed.
    """

    def __init__(self, model: TaskModel, scene: Scene, deadline: Deadline | None = None) -> None:
        self._deadline = deadline or Deadline()
        self.columns = self._deadline.within(lambda: scene_columns(model, scene))
        self._config = model.config
        self._unary: dict[str, np.ndarray] = {}
        # constraint id -> (rows, cols, rows as an (N,) membership mask, the same for cols,
        # pair set): the masks make "is this request within the cached one" one lookup
        self._pairs: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                     PairSet]] = {}

    def unary(self, constraint: ObjectConstraint) -> np.ndarray:
        """(N,) boolean mask of a domain."""
        if constraint.id not in self._unary:
            self._unary[constraint.id] = constraint.object_mask(self.columns)
        return self._unary[constraint.id]

    def pair_set(self, constraint: PairConstraint | Relation, rows: np.ndarray,
                 cols: np.ndarray) -> PairSet:
        """The pair set of a constraint, or of a relation (its members' conjunction), valid
        for sources among ``rows`` and targets among ``cols`` (sorted object indices)."""
        if isinstance(constraint, Relation) and len(constraint.members) == 1:
            constraint = constraint.members[0]
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        cached = self._pairs.get(constraint.id)
        if cached is not None and not isinstance(cached[4], SparsePairs):
            return cached[4]  # key intervals are over every object: valid for any request
        if cached is None or not (cached[2][rows].all() and cached[3][cols].all()):
            if cached is not None:  # asked again, wider (an explanation relaxing domains):
                # over every object at once, not a union per request (each one a k-d tree)
                rows = cols = np.arange(self.columns.scene.n_objects)
            pairs = self._computed(constraint, rows, cols)
            cached = self._pairs[constraint.id] = (rows, cols, self._members(rows),
                                                   self._members(cols), pairs)
        return cached[4]

    def _computed(self, constraint: PairConstraint | Relation, rows: np.ndarray,
                  cols: np.ndarray) -> PairSet:
        if isinstance(constraint, PairConstraint):
            return self._deadline.within(
                lambda: constraint.pair_set(self.columns, rows, cols, self._config))
        relation = constraint
        parts = [(self.pair_set(m, cols, rows) if relation.backwards(m)
                  else self.pair_set(m, rows, cols), relation.backwards(m))
                 for m in relation.members]
        return self._deadline.within(lambda: conjunction(parts, rows, cols))

    def _members(self, indices: np.ndarray) -> np.ndarray:
        members = np.zeros(self.columns.scene.n_objects, dtype=bool)
        members[indices] = True
        return members

    def pair(self, constraint: PairConstraint, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(len(rows), len(cols)) dense mask of a pair constraint; rows, cols sorted indices.

        Raises
        ------
        ProblemTooLargeError
            Before allocating, when the mask would exceed :data:`MAX_MASK_CELLS`.
        """
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        if rows.size == 0 or cols.size == 0:
            return np.zeros((rows.size, cols.size), dtype=bool)
        _refuse_if_too_large(self.columns.scene, constraint, rows.size, cols.size)
        if not constraint.has_pair_set:
            return self._deadline.within(
                lambda: constraint.pair_mask(self.columns, rows, cols, self._config))
        pairs = self.pair_set(constraint, rows, cols)
        return self._deadline.within(lambda: pairs.dense(rows, cols))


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
