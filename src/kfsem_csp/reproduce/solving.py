"""Stage 8c: the reproduction API: solve for one grouping, or enumerate them all.

Both use :func:`~kfsem_csp.reproduce.search.search`, so the order is the same:
lexicographic in the object indices (groups in model order, objects in id
order), and :func:`solve` returns the first grouping
:func:`enumerate_groupings` yields, on every run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..deadline import Deadline, TimeLimitReached
from ..geometry import compose_pose
from ..model.task_model import TaskModel
from ..records import Scene
from ..reproduce.compiler import MaskCache, compile_problem
from ..reproduce.explanation import Explanation, explain_within
from ..reproduce.search import SolveStatus, check_limit, search

__all__ = ["SolveStatus", "Target", "Solution", "Groupings", "solve", "enumerate_groupings",
           "grouping_indices"]


@dataclass(frozen=True)
class Target:
    """Where the end effector must go for one keyframe group, in the world frame."""

    group: str
    gripper: str  # "open" or "closed"
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]  # x, y, z, w
    reference: str | None  # the scene object the pose is relative to (None: base frame)

    def to_dict(self) -> dict[str, Any]:
        return {"group": self.group, "gripper": self.gripper, "reference": self.reference,
                "pose": {"position": dict(zip("xyz", self.position)),
                         "orientation": dict(zip("xyzw", self.orientation))}}


@dataclass(frozen=True)
class Solution:
    """The outcome of reproduction: a grouping and its targets, or why there is none."""

    status: SolveStatus
    assignment: dict[str, str] = field(default_factory=dict)
    targets: tuple[Target, ...] = ()
    explanation: Explanation | None = None

    @property
    def feasible(self) -> bool:
        return self.status is SolveStatus.FEASIBLE

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, poses in the input files' layout (``docs/formats.md``)."""
        return {"feasible": self.feasible, "status": self.status.value,
                "assignment": dict(self.assignment),
                "targets": [t.to_dict() for t in self.targets],
                "explanation": None if self.explanation is None else self.explanation.to_dict()}


class _TargetMaker:
    """Targets for groupings of one model and scene, composing each pose once.

    Many groupings share objects (enumerating 100 cubes x 100 cylinders has
    10,000 groupings but 200 distinct targets), and composing poses is what
    building a :class:`Solution` costs.
    """

    def __init__(self, model: TaskModel, scene: Scene) -> None:
        self._model, self._scene = model, scene
        self._column = {g: k for k, g in enumerate(model.object_groups)}
        self._cache: dict[tuple[str, int], Target] = {}

    def _target(self, name: str, index: int | None) -> Target:
        key = (name, -1 if index is None else index)
        if key not in self._cache:
            node = self._model.group(name)
            pose = node["pose"]
            if index is None:
                position, orientation, reference = pose["position"], pose["orientation"], None
            else:
                reference = self._scene.object_ids[index]
                position, orientation = compose_pose(
                    self._scene.positions[index], self._scene.orientations[index],
                    pose["position"], pose["orientation"])
                position, orientation = position.tolist(), orientation.tolist()
                if orientation[3] < 0:
                    orientation = [-q for q in orientation]
            self._cache[key] = Target(name, node["gripper"], tuple(position),
                                      tuple(orientation), reference)
        return self._cache[key]

    def solution(self, indices) -> Solution:
        """The :class:`Solution` for object indices in ``model.object_groups`` order."""
        ids = self._scene.object_ids
        assignment = {g: ids[int(i)] for g, i in zip(self._column, indices)}
        targets = tuple(self._target(name, int(indices[self._column[name]])
                                     if name in self._column else None)
                        for name in self._model.keyframe_groups)
        return Solution(SolveStatus.FEASIBLE, assignment, targets)


def solve(model: TaskModel, scene: Scene, *, time_limit: float | None = None) -> Solution:
    """Find the first grouping (in the documented order) and its end-effector targets.

    This is the first grouping :func:`enumerate_groupings` yields: the search is
    the same, stopped at one solution.

    Parameters
    ----------
    time_limit
        Seconds for the whole call: typing the scene, building its masks, the
        search and, when there is no grouping, the explanation. When it runs
        out before an answer, the status is ``UNKNOWN`` (never "infeasible");
        when it runs out while explaining, the explanation says so (see
        :func:`~kfsem_csp.explain`).

    Returns
    -------
    Solution
        Feasible with ``assignment`` and ``targets``; or infeasible with an
        ``explanation`` (a minimal set of constraints no grouping can meet).
    """
    deadline = Deadline(time_limit)
    try:
        masks = MaskCache(model, scene)
        problem = compile_problem(model, scene, masks=masks, deadline=deadline)
        rows, status = search(problem, limit=1, deadline=deadline)
    except TimeLimitReached:
        return Solution(SolveStatus.UNKNOWN)
    if status is SolveStatus.FEASIBLE:
        return _TargetMaker(model, scene).solution(rows[0])
    if status is SolveStatus.INFEASIBLE:
        return Solution(SolveStatus.INFEASIBLE,
                        explanation=explain_within(model, scene, masks, deadline, problem))
    return Solution(SolveStatus.UNKNOWN)


def grouping_indices(model: TaskModel, scene: Scene, *, limit: int | None = None,
                     time_limit: float | None = None,
                     progress: Callable[[int], None] | None = None
                     ) -> tuple[np.ndarray, SolveStatus, bool]:
    """Groupings as rows of object indices (``model.object_groups`` order).

    Returns the rows, the status and whether they are every grouping (a
    search for one more than ``limit`` tells whether the limit cut the list).
    """
    check_limit(limit)
    deadline = Deadline(time_limit)
    try:
        problem = compile_problem(model, scene, deadline=deadline)
    except TimeLimitReached:
        return np.zeros((0, len(model.object_groups)), dtype=np.int64), SolveStatus.UNKNOWN, False
    rows, status = search(problem, limit=None if limit is None else limit + 1,
                          deadline=deadline, progress=progress)
    if limit is not None and len(rows) > limit:
        return rows[:limit], SolveStatus.FEASIBLE, False
    return rows, status, status is not SolveStatus.UNKNOWN


class Groupings(Iterator[Solution]):
    """The groupings of one enumeration, as an iterator of :class:`Solution`.

    ``status`` says how the search ended: ``FEASIBLE`` (groupings were found),
    ``INFEASIBLE`` (there is none) or ``UNKNOWN`` (the time limit came first).
    ``complete`` says whether they are all of them: false when ``limit`` or
    the time limit cut the list short. ``len()`` is the number found.
    """

    def __init__(self, model: TaskModel, scene: Scene, rows: np.ndarray,
                 status: SolveStatus, complete: bool) -> None:
        self._rows = rows
        self._maker = _TargetMaker(model, scene)
        self._next = 0
        self.status = status
        self.complete = complete

    def __len__(self) -> int:
        return len(self._rows)

    def __next__(self) -> Solution:
        if self._next >= len(self._rows):
            raise StopIteration
        row = self._rows[self._next]
        self._next += 1
        return self._maker.solution(row)

    def to_dict(self) -> dict[str, Any]:
        """Every grouping found, JSON-ready, with how complete the list is."""
        return {"status": self.status.value, "complete": self.complete,
                "count": len(self._rows),
                "groupings": [self._maker.solution(row).to_dict() for row in self._rows]}


def enumerate_groupings(model: TaskModel, scene: Scene, *, limit: int | None = None,
                        time_limit: float | None = None,
                        progress: Callable[[int], None] | None = None) -> Groupings:
    """Every valid grouping exactly once, in lexicographic order (see the module doc).

    Parameters
    ----------
    limit
        Stop after this many groupings (``complete`` tells whether there are more).
    time_limit
        Seconds for the whole call, set-up included; the groupings found
        until then are returned and the result's ``status`` is ``UNKNOWN``.
    progress
        Called with the number of groupings found so far, after every 1,000.

    Returns
    -------
    Groupings
        An iterator of feasible :class:`Solution` objects, one per grouping,
        with their targets; empty when no grouping exists (:func:`explain`
        says why).
    """
    rows, status, complete = grouping_indices(model, scene, limit=limit,
                                              time_limit=time_limit, progress=progress)
    return Groupings(model, scene, rows, status, complete)
