"""Stage 8: solve for one grouping, or enumerate every grouping.

Both search in one fixed, documented order: groups in model order (c2, c3,
...), each trying scene objects in id order (natural: O2 before O10). With a
single worker and CP-SAT's fixed search this visits groupings in
lexicographic order of their object indices, so :func:`solve` returns the
first grouping :func:`enumerate_groupings` yields, on every run.

Enumeration uses exactly one worker: with several, CP-SAT was measured to
miss solutions while still reporting the search complete (``CPSAT-NOTES``).
Every auxiliary of the compiled model is fixed, so each grouping is
reported once.
"""

from __future__ import annotations

import enum
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ortools.sat.python import cp_model

from .compiler import CompiledProblem, compile_problem
from .errors import KfsemError
from .explain import Explanation, explain
from .geometry import compose_pose
from .records import Scene
from .taskmodel import TaskModel

__all__ = ["SolveStatus", "Target", "Solution", "Groupings", "solve", "enumerate_groupings",
           "grouping_indices", "feasible_solution"]


class SolveStatus(enum.Enum):
    """How a search ended. ``UNKNOWN`` never claims infeasibility."""

    FEASIBLE = "feasible"  #: a grouping was found
    INFEASIBLE = "infeasible"  #: proven: no grouping exists
    UNKNOWN = "unknown"  #: the time limit was reached before either was proven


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
        """JSON-ready, poses in FORMAT.md's layout."""
        return {"feasible": self.feasible, "status": self.status.value,
                "assignment": dict(self.assignment),
                "targets": [t.to_dict() for t in self.targets],
                "explanation": None if self.explanation is None else self.explanation.to_dict()}


def _targets(model: TaskModel, scene: Scene, assignment: dict[str, str]) -> tuple[Target, ...]:
    targets = []
    for name in model.keyframe_groups:
        node = model.group(name)
        pose = node["pose"]
        if node["frame"] == "base":
            position, orientation, reference = pose["position"], pose["orientation"], None
        else:
            reference = assignment[name]
            i = scene.index_of(reference)
            position, orientation = compose_pose(scene.positions[i], scene.orientations[i],
                                                 pose["position"], pose["orientation"])
            position, orientation = position.tolist(), orientation.tolist()
            if orientation[3] < 0:
                orientation = [-q for q in orientation]
        targets.append(Target(name, node["gripper"], tuple(position), tuple(orientation),
                              reference))
    return tuple(targets)


def feasible_solution(model: TaskModel, scene: Scene, indices) -> Solution:
    """The :class:`Solution` for object indices in ``model.object_groups`` order."""
    assignment = {g: scene.object_ids[int(i)] for g, i in zip(model.object_groups, indices)}
    return Solution(SolveStatus.FEASIBLE, assignment, _targets(model, scene, assignment))


def search_parameters(*, time_limit: float | None = None,
                      enumerate_all: bool = False) -> cp_model.CpSolver:
    """A solver set for the deterministic, single-worker, lexicographic search."""
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = 0
    solver.parameters.search_branching = cp_model.FIXED_SEARCH
    solver.parameters.enumerate_all_solutions = enumerate_all
    if time_limit is not None:
        if not time_limit > 0:
            raise KfsemError(f"time_limit is {time_limit!r}; give a positive number of seconds")
        solver.parameters.max_time_in_seconds = float(time_limit)
    return solver


def _prepare(problem: CompiledProblem) -> list:
    """Fix every guard literal true and set the lexicographic decision order."""
    model = problem.cp_model
    for literal in problem.literals:
        model.add(literal == 1)
    variables = [problem.variables[g] for g in problem.groups]
    model.add_decision_strategy(variables, cp_model.CHOOSE_FIRST, cp_model.SELECT_MIN_VALUE)
    return variables


def _empty_domain(problem: CompiledProblem) -> bool:
    return any(problem.candidates[g].size == 0 for g in problem.groups)


def solve(model: TaskModel, scene: Scene, *, time_limit: float | None = None) -> Solution:
    """Find the first grouping (in the documented order) and its end-effector targets.

    This is the first grouping :func:`enumerate_groupings` yields: the search is
    the same, stopped at one solution.

    Parameters
    ----------
    time_limit
        Seconds; when reached first, the status is ``UNKNOWN`` (never "infeasible").

    Returns
    -------
    Solution
        Feasible with ``assignment`` and ``targets``; or infeasible with an
        ``explanation`` (a minimal set of constraints no grouping can meet).
    """
    rows, status = grouping_indices(model, scene, limit=1, time_limit=time_limit)
    if status is SolveStatus.FEASIBLE:
        return feasible_solution(model, scene, rows[0])
    if status is SolveStatus.INFEASIBLE:
        return Solution(SolveStatus.INFEASIBLE, explanation=explain(model, scene))
    return Solution(SolveStatus.UNKNOWN)


class _Collector(cp_model.CpSolverSolutionCallback):
    def __init__(self, indices: list[int], limit: int | None) -> None:
        super().__init__()
        self._indices = indices
        self._limit = limit
        self.rows: list[tuple[int, ...]] = []

    def on_solution_callback(self) -> None:
        value = self.SolutionIntegerValue
        self.rows.append(tuple(value(i) for i in self._indices))
        if self._limit is not None and len(self.rows) >= self._limit:
            self.stop_search()


def grouping_indices(model: TaskModel, scene: Scene, *, limit: int | None = None,
                     time_limit: float | None = None) -> tuple[np.ndarray, SolveStatus]:
    """Every grouping as rows of object indices (``model.object_groups`` order).

    The status is ``INFEASIBLE`` when there are none, ``UNKNOWN`` when the
    time limit cut the enumeration short, else ``FEASIBLE``.
    """
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 1):
        raise KfsemError(f"limit is {limit!r}; give a positive whole number or None")
    problem = compile_problem(model, scene)
    width = len(problem.groups)
    if not problem.groups:
        return np.zeros((1, 0), dtype=np.int64), SolveStatus.FEASIBLE
    if _empty_domain(problem):
        return np.zeros((0, width), dtype=np.int64), SolveStatus.INFEASIBLE
    variables = _prepare(problem)
    solver = search_parameters(time_limit=time_limit, enumerate_all=True)
    collector = _Collector([v.index for v in variables], limit)
    status = solver.solve(problem.cp_model, collector)
    if status == cp_model.MODEL_INVALID:
        raise RuntimeError(f"CP-SAT rejected the compiled model: {problem.cp_model.validate()}; "
                           "please report this as a bug")
    rows = np.array(collector.rows, dtype=np.int64).reshape(len(collector.rows), width)
    if status == cp_model.UNKNOWN or (status == cp_model.FEASIBLE and
                                      (limit is None or len(rows) < limit)):
        return rows, SolveStatus.UNKNOWN
    return rows, SolveStatus.FEASIBLE if len(rows) else SolveStatus.INFEASIBLE


class Groupings(Iterator[Solution]):
    """The groupings of one enumeration, as an iterator of :class:`Solution`.

    ``status`` says whether the list is complete: ``FEASIBLE`` (every grouping,
    or the first ``limit``), ``INFEASIBLE`` (there is none) or ``UNKNOWN``
    (the time limit cut it short). ``len()`` is the number found.
    """

    def __init__(self, model: TaskModel, scene: Scene, rows: np.ndarray,
                 status: SolveStatus) -> None:
        self._model, self._scene, self._rows = model, scene, rows
        self._next = 0
        self.status = status

    def __len__(self) -> int:
        return len(self._rows)

    def __next__(self) -> Solution:
        if self._next >= len(self._rows):
            raise StopIteration
        row = self._rows[self._next]
        self._next += 1
        return feasible_solution(self._model, self._scene, row)


def enumerate_groupings(model: TaskModel, scene: Scene, *, limit: int | None = None,
                        time_limit: float | None = None) -> Groupings:
    """Every valid grouping exactly once, in lexicographic order (see the module doc).

    Parameters
    ----------
    limit
        Stop after this many groupings.
    time_limit
        Seconds for the whole enumeration; the groupings found until then are
        returned and the result's ``status`` is ``UNKNOWN``.

    Returns
    -------
    Groupings
        An iterator of feasible :class:`Solution` objects, one per grouping,
        with their targets; empty when no grouping exists (:func:`explain`
        says why).
    """
    rows, status = grouping_indices(model, scene, limit=limit, time_limit=time_limit)
    return Groupings(model, scene, rows, status)
