"""What the library answers: statuses, solutions, groupings, explanations, and the
learning report (``LearningReport``, made in ``learn/report``, which only learning imports).

Plain frozen records with no solver in them, so that a program can import, build and
read them without loading ortools. Sentences are rendered from the structured reasons
here, at the edge, never parsed back. The answers an operator reads (:class:`Solution`,
:class:`Groupings`, :class:`RepetitionPlan`, :class:`Explanation`, :class:`Corrections`,
:class:`Repairs`, :class:`Cores`) are :class:`Worded`: their ``lines()`` are what
``kfsem`` prints for them.
"""

from __future__ import annotations

import abc
import dataclasses
import enum
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from .errors import KfsemError
from .geometry import compose_pose_floats
from .model.constraints import Constraint
from .model.groups import Pose
from .model.task_model import TaskModel
from .quaternions import apply, as_matrix
from .records import Scene, implied_extent

__all__ = [
    "Worded",
    "SolveStatus",
    "Target",
    "Approach",
    "APPROACH_AXES",
    "Solution",
    "Groupings",
    "RepetitionPlan",
    "ObjectLabel",
    "GroupOptions",
    "Partners",
    "Plausibility",
    "Reason",
    "Candidate",
    "Explanation",
    "Correction",
    "Corrections",
    "AttributeChange",
    "AddedObject",
    "Repair",
    "Repairs",
    "Cores",
    "LearningReport",
    "SHOWN_OBJECTS",
]

#: Objects listed by name in one part of a sentence; the rest are counted.
SHOWN_OBJECTS = 6
#: Solutions an enumeration builds at a time while it is iterated.
_CHUNK = 1024
#: How a situational group's role is shown beside the object chosen for it.
_SITUATIONAL_ROLE = {"on": "holds {}", "next_to": "next to {}", "has": "on {}"}


class SolveStatus(enum.Enum):
    """How a search ended. ``UNKNOWN`` never claims infeasibility."""

    FEASIBLE = "feasible"  #: a grouping was found (all of them, when enumerating)
    INFEASIBLE = "infeasible"  #: proven: no grouping exists
    UNKNOWN = "unknown"  #: the time limit was reached first


class Worded(abc.ABC):
    """An answer that words itself for an operator, as the ``kfsem`` command prints it.

    :meth:`lines` yields the lines one at a time (an enumeration may hold millions);
    :meth:`text` joins them. An answer whose words name each group's role and the values
    of the objects chosen takes the model and the scene it was found for.
    """

    @abc.abstractmethod
    def lines(self, *context: Any) -> Iterator[str]:
        """The lines, indented as ``kfsem`` prints them under its heading."""

    def text(self, *context: Any) -> str:
        """The lines, one per line (no newline after the last)."""
        return "\n".join(self.lines(*context))


# ---------------------------------------------------------------------- solutions


#: The tool axes an approach pose may lie along: name -> unit vector in the tool frame.
#: The default, ``-z``, backs off a tool that approaches along its +z (the ROS convention).
APPROACH_AXES: Mapping[str, tuple[float, float, float]] = MappingProxyType({
    "+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0), "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)})


def pose_dict(position: Sequence[float], orientation: Sequence[float]) -> dict[str, Any]:
    """A pose in the input files' layout (and ROS's Pose fields):
    ``{"position": {"x", "y", "z"}, "orientation": {"x", "y", "z", "w"}}``."""
    return {"position": dict(zip("xyz", position)),
            "orientation": dict(zip("xyzw", orientation))}


@dataclass(frozen=True)
class Approach:
    """Where the tool passes just before a target (pre-grasp, pre-place): the target's
    pose moved ``distance`` metres along the tool's own ``axis``, its orientation kept."""

    distance: float
    axis: str  # a key of APPROACH_AXES
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]  # x, y, z, w

    def to_dict(self) -> dict[str, Any]:
        return {"distance": self.distance, "axis": self.axis,
                "pose": pose_dict(self.position, self.orientation)}


@dataclass(frozen=True)
class Target:
    """Where the tool must go for one keyframe group: the pose ``tool_frame`` must reach,
    in ``frame`` (the base frame, the model's), and the state ``gripper`` must be in there.

    ``tool_frame`` is None when the demonstrations did not name their tool frame.
    """

    group: str
    gripper: str  # "open" or "closed"
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]  # x, y, z, w
    reference: str | None  # the scene object the pose is relative to (None: base frame)
    frame: str = "world"
    tool_frame: str | None = None

    @property
    def matrix(self) -> np.ndarray:
        """The pose as a 4x4 homogeneous transform (in ``frame``), as robot APIs take it."""
        transform = np.eye(4)
        transform[:3, :3] = as_matrix(self.orientation)
        transform[:3, 3] = self.position
        return transform

    def approach(self, distance: float, axis: str = "-z") -> Approach:
        """The pose ``distance`` metres (>= 0) from this one along the tool's ``axis``
        (``"+x"`` ... ``"-z"``, in the tool frame; default ``-z``: backed off from a gripper
        that approaches along its +z), with the same orientation.

        Raises
        ------
        KfsemError
            When ``distance`` is not a finite number >= 0 or ``axis`` is not one of
            :data:`APPROACH_AXES`.
        """
        if isinstance(distance, bool) or not isinstance(distance, (int, float)) \
                or not math.isfinite(distance) or distance < 0:
            raise KfsemError(f"approach distance is {distance!r}; give a finite number of "
                             "metres >= 0")
        if axis not in APPROACH_AXES:
            raise KfsemError(f"approach axis is {axis!r}; give one of "
                             f"{', '.join(APPROACH_AXES)} (an axis of the tool frame)")
        offset = apply(self.orientation, APPROACH_AXES[axis]) * float(distance)
        x, y, z = (float(v) for v in np.asarray(self.position) + offset)
        return Approach(float(distance), axis, (x, y, z), self.orientation)

    def to_dict(self, approach: float | None = None, approach_axis: str = "-z") -> dict[str, Any]:
        """JSON-ready; with ``approach`` (metres), also the :meth:`approach` pose."""
        entry = {"group": self.group, "gripper": self.gripper, "reference": self.reference,
                 "frame": self.frame, "tool_frame": self.tool_frame,
                 "pose": pose_dict(self.position, self.orientation)}
        if approach is not None:
            entry["approach"] = self.approach(approach, approach_axis).to_dict()
        return entry


@dataclass(frozen=True)
class Plausibility:
    """How many readings of the demonstrations accept a grouping (:mod:`kfsem_csp.asking`).

    A reading keeps or drops each doubtful constraint that matters on the scene (one that
    some grouping there needs dropped); ``readings`` is 2^k for k of them, ``accepting``
    those of which keep none of the doubts the grouping ``needs`` dropped and no set in
    ``together`` whole (doubtful groups each possible alone whose objects cannot meet
    their constraints on one another).
    """

    accepting: int
    readings: int
    needs: tuple[str, ...] = ()
    together: tuple[tuple[str, ...], ...] = ()

    @property
    def share(self) -> float:
        return self.accepting / self.readings

    def text(self) -> str:
        """``3 of 4 readings of the demonstrations accept this``."""
        if self.readings == 1:
            return "the demonstrations leave no doubt that matters here"
        if self.accepting == self.readings:
            return f"all {self.readings} readings of the demonstrations accept this"
        which = [f"{', '.join(self.needs)} was chance"] if self.needs else []
        which += [f"not all of {' and '.join(kept)} are kept" for kept in self.together]
        return (f"{self.accepting} of {self.readings} readings of the demonstrations accept "
                f"this (those where {'; and '.join(which)})")

    def to_dict(self) -> dict[str, Any]:
        return {"accepting": self.accepting, "readings": self.readings, "share": self.share,
                "needs": list(self.needs), "together": [list(kept) for kept in self.together]}


@dataclass(frozen=True)
class Solution(Worded):
    """The outcome of reproduction: a grouping and its targets, or why there is none."""

    status: SolveStatus
    assignment: dict[str, str] = field(default_factory=dict)
    targets: tuple[Target, ...] = ()
    explanation: Explanation | None = None
    cost: float | None = None  # under the objective asked for (metres), else None
    #: What decided the status: "propagation" (numpy arc consistency and search, no
    #: CP-SAT model built), "cp-sat", or None (not from a search). Not in to_dict: the
    #: answer is the same either way.
    decided_by: str | None = field(default=None, compare=False)
    #: How many readings of the demonstrations accept the grouping, when asked for
    #: (:func:`~kfsem_csp.plausible_groupings`, :func:`kfsem_csp.asking.with_plausibility`,
    #: ``kfsem solve --plausibility``).
    plausibility: Plausibility | None = None

    @property
    def feasible(self) -> bool:
        return self.status is SolveStatus.FEASIBLE

    def to_dict(self, approach: float | None = None, approach_axis: str = "-z") -> dict[str, Any]:
        """JSON-ready, poses in the input files' layout (``docs/formats.md``); with
        ``approach`` (metres), each target's :meth:`Target.approach` pose too."""
        return {"feasible": self.feasible, "status": self.status.value,
                "assignment": dict(self.assignment),
                "targets": [t.to_dict(approach, approach_axis) for t in self.targets],
                "explanation": None if self.explanation is None else self.explanation.to_dict(),
                "cost": self.cost,
                **({} if self.plausibility is None
                   else {"plausibility": self.plausibility.to_dict()})}

    def heading(self, what: str) -> str:
        """``what``, with the cost when an objective priced the grouping."""
        return what if self.cost is None else f"{what} (cost {self.cost:.4f} m)"

    def lines(self, model: TaskModel, scene: Scene, approach: float | None = None,
              approach_axis: str = "-z") -> Iterator[str]:
        """Each group's role and object (with the values the model reads), then the targets
        (with ``approach``, each target's approach pose under it)."""
        if self.plausibility is not None:
            yield f"  plausibility: {self.plausibility.text()}"
        for group, object_id in self.assignment.items():
            yield (f"  {group} {group_role(model, group):24s} -> "
                   f"{object_line(model, scene, object_id)}")
        tool = "tool frame not recorded" if model.tool_frame is None \
            else f"for tool frame {model.tool_frame}"
        yield (f"  targets ({model.frame} frame, {tool}; gripper state there, then position "
               "and quaternion x, y, z, w):")
        for t in self.targets:
            yield f"    {t.group}: {t.gripper:6s} at {_pose_text(t.position, t.orientation)}"
            if approach is not None:
                near = t.approach(approach, approach_axis)
                yield (f"      approach ({near.distance:g} m along the tool's {near.axis}): "
                       f"{_pose_text(near.position, near.orientation)}")


def _pose_text(position: Sequence[float], orientation: Sequence[float]) -> str:
    return (f"({', '.join(f'{v:.4f}' for v in position)})  "
            f"q = ({', '.join(f'{v:.4f}' for v in orientation)})")


def _format_value(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def group_role(model: TaskModel, group: str) -> str:
    """A group's role in words: its action (``grasp``), or a situational group's relation to
    its anchor from its own side (``holds c2``: c2's object is on it; ``on c2``; ``next to
    c2``)."""
    node = model.group(group)
    return node.action or _SITUATIONAL_ROLE[node.relation or ""].format(node.anchor)


def object_line(model: TaskModel, scene: Scene, object_id: str) -> str:
    """A scene object in words: its id and the values of the model's attributes (solution
    texts and the recording's labels)."""
    i = scene.index_of(object_id)
    values = [f"{a}: {_format_value(scene.attributes[a][i])}" for a in model.attributes
              if a in scene.attributes and scene.attributes[a][i] is not None]
    return f"{object_id} {{{', '.join(values)}}}"


def _pose(model: TaskModel, name: str) -> Pose:
    pose = model.group(name).pose
    assert pose is not None  # every keyframe group has one (the model file checks it)
    return pose


class TargetMaker:
    """Solutions for groupings of one model and scene, composing each pose once.

    Many groupings share objects (enumerating 100 cubes x 100 cylinders has
    10,000 groupings but 200 distinct targets), and composing poses is what
    building a :class:`Solution` costs.
    """

    def __init__(self, model: TaskModel, scene: Scene) -> None:
        self._scene = scene
        self._frames = (model.frame, model.tool_frame)  # of every target
        self._groups = tuple(model.object_groups)
        column = {g: k for k, g in enumerate(self._groups)}
        # per keyframe group (a property that walks the graph, read once): its column
        self._plan = tuple((name, column.get(name)) for name in model.keyframe_groups)
        # per keyframe group: its gripper and its pose relative to its reference
        self._learned: dict[str, tuple[str, Pose]] = {
            name: (model.group(name).gripper or "", _pose(model, name))
            for name, _ in self._plan}
        # per keyframe group: object index (-1: the base frame) -> its target, composed once
        self._cache: dict[str, dict[int, Target]] = {name: {} for name, _ in self._plan}
        self._tables = tuple((self._cache[name], column) for name, column in self._plan)

    def _fill(self, keys: list[tuple[str, int]]) -> None:
        """Compose the targets of (keyframe group, object index or -1) keys."""
        cache, ids, learned = self._cache, self._scene.object_ids, self._learned
        positions, orientations = self._scene.positions, self._scene.orientations
        frame, tool = self._frames
        for name, index in keys:
            gripper, pose = learned[name]
            if index < 0:  # the base frame: the learned pose itself
                x, y, z = pose.position
                qx, qy, qz, qw = pose.orientation
                cache[name][index] = Target(name, gripper, (x, y, z), (qx, qy, qz, qw), None,
                                            frame, tool)
                continue
            position, (qx, qy, qz, qw) = compose_pose_floats(
                positions[index].tolist(), orientations[index].tolist(),
                pose.position, pose.orientation)
            if qw < 0:  # one sign per rotation, as the model file stores them
                qx, qy, qz, qw = -qx, -qy, -qz, -qw
            cache[name][index] = Target(name, gripper, position, (qx, qy, qz, qw), ids[index],
                                        frame, tool)

    def _missing(self, keys: list[tuple[str, int]]) -> list[tuple[str, int]]:
        return [(name, index) for name, index in keys if index not in self._cache[name]]

    def prepare(self, rows: np.ndarray) -> None:
        """Compose every target the rows of object indices will need."""
        keys = [(name, -1) for name, column in self._plan if column is None]
        for name, column in self._plan:
            if column is not None:
                keys += [(name, int(i)) for i in np.unique(rows[:, column])]
        missing = self._missing(keys)
        if missing:
            self._fill(missing)

    def solution(self, indices: Sequence[int], decided_by: str | None = None,
                 cost: float | None = None) -> Solution:
        """The :class:`Solution` for object indices in ``model.object_groups`` order,
        composing its targets if need be."""
        row = [int(i) for i in indices]
        missing = self._missing([(name, -1 if column is None else row[column])
                                 for name, column in self._plan])
        if missing:
            self._fill(missing)
        ids = self._scene.object_ids
        targets = tuple([table[-1 if column is None else row[column]]
                         for table, column in self._tables])
        return _feasible(self._groups, [[ids[i] for i in row]], [targets], decided_by,
                         [cost])[0]

    def solutions_of_rows(self, rows: np.ndarray, decided_by: str | None = None,
                          costs: Sequence[float] | None = None) -> list[Solution]:
        """The Solutions of a (count, groups) array of object indices whose targets are
        composed (:meth:`prepare`): an enumeration hands out millions.

        Ids and targets are looked up a column at a time, so that what remains per
        row is building the Solution.
        """
        ids, count = self._scene.object_ids, len(rows)
        columns = rows.T.tolist()
        chosen = _transposed([[ids[i] for i in column] for column in columns], count)
        targets = _transposed([[table[-1]] * count if column is None
                               else [table[i] for i in columns[column]]
                               for table, column in self._tables], count)
        return _feasible(self._groups, chosen, targets, decided_by,
                         [None] * count if costs is None else costs)


def _transposed(columns: list[list[Any]], count: int) -> Iterator[tuple[Any, ...]]:
    """Rows of columns of ``count`` values each (``count`` empty rows when none)."""
    return zip(*columns) if columns else iter([()] * count)


def _feasible(groups: tuple[str, ...], chosen: Iterable[Sequence[str]],
              targets: Iterable[tuple[Target, ...]], decided_by: str | None,
              costs: Iterable[float | None]) -> list[Solution]:
    """Feasible Solutions: per row, the objects chosen for ``groups``, the targets, the cost."""
    feasible = SolveStatus.FEASIBLE
    # A frozen dataclass's __init__ sets each field through object.__setattr__, which
    # was a third of a Solution's cost. These fields need no check, so each Solution
    # gets its finished __dict__ in one call: equal to Solution(...), and as frozen.
    new, set_fields = object.__new__, object.__setattr__
    built = []
    for objects, row_targets, cost in zip(chosen, targets, costs):
        solution = new(Solution)
        set_fields(solution, "__dict__", {
            "status": feasible, "assignment": dict(zip(groups, objects)),
            "targets": row_targets, "explanation": None, "cost": cost,
            "decided_by": decided_by})
        built.append(solution)
    return built


class Groupings(Iterator[Solution], Worded):
    """The groupings of one enumeration, as an iterator of :class:`Solution`.

    ``status`` says how the search ended: ``FEASIBLE`` (groupings were found),
    ``INFEASIBLE`` (there is none) or ``UNKNOWN`` (the time limit came first).
    ``complete`` says whether they are all of them: false when ``limit`` or
    the time limit cut the list short. ``len()`` is the number found.
    """

    def __init__(self, model: TaskModel, scene: Scene, rows: np.ndarray,
                 status: SolveStatus, complete: bool,
                 costs: Sequence[float] | None = None, decided_by: str | None = None) -> None:
        self._rows = rows
        self._prepared = False  # every target the rows need composed
        self._costs = costs
        self._maker = TargetMaker(model, scene)
        self._model, self._scene = model, scene  # for their words
        self._next = 0  # the first row not built into a Solution yet
        self._built: list[Solution] = []  # built, not handed out yet, last first
        self.status = status
        self.complete = complete
        #: "propagation" (the numpy join, no CP-SAT) or "cp-sat": what listed them.
        self.decided_by = decided_by

    def __len__(self) -> int:
        return len(self._rows)

    def indices(self) -> np.ndarray:
        """Every grouping found as a read-only (count, groups) array of scene-object indices
        (columns in ``model.object_groups`` order, objects in ``scene.object_ids`` order),
        in the same order, without building a Solution for each."""
        rows = np.array(self._rows, dtype=np.int64, copy=True)
        rows.setflags(write=False)
        return rows

    def __next__(self) -> Solution:
        if not self._built:
            self._build()
        return self._built.pop()

    def _build(self) -> None:
        """The next chunk of Solutions."""
        start = self._next
        if start >= len(self._rows):
            raise StopIteration
        chunk = self._chunk(start)
        self._next = start + len(chunk)
        self._built = chunk[::-1]

    def _chunk(self, start: int) -> list[Solution]:
        """The Solutions of rows ``start`` on, ``_CHUNK`` at most (composing every target
        the rows need, once)."""
        if not self._prepared:
            self._maker.prepare(np.asarray(self._rows, dtype=np.int64))
            self._prepared = True
        rows = np.asarray(self._rows[start:start + _CHUNK], dtype=np.int64)
        costs = None if self._costs is None else self._costs[start:start + len(rows)]
        return self._maker.solutions_of_rows(rows, costs=costs)

    def summary(self) -> str:
        """How many groupings were found, and whether there may be more."""
        found = len(self)
        if self.complete:
            return f"{found} grouping(s)"
        if self.status is SolveStatus.UNKNOWN:
            return f"{found} grouping(s) found before the time limit (there may be more)"
        return f"the first {found} grouping(s); more exist"

    def lines(self) -> Iterator[str]:
        """Every grouping found, numbered from the first (iterating is not needed, nor
        changed)."""
        for start in range(0, len(self._rows), _CHUNK):
            for k, solution in enumerate(self._chunk(start), start=start + 1):
                yield solution.heading(f" grouping {k}") + ":"
                yield from solution.lines(self._model, self._scene)

    def _solution(self, k: int) -> Solution:
        return self._maker.solution(self._rows[k],
                                    cost=None if self._costs is None else self._costs[k])

    def to_dict(self) -> dict[str, Any]:
        """Every grouping found, JSON-ready, with how complete the list is."""
        return {"status": self.status.value, "complete": self.complete,
                "count": len(self._rows),
                "groupings": [self._solution(k).to_dict() for k in range(len(self._rows))]}


@dataclass(frozen=True)
class RepetitionPlan(Worded):
    """Repetitions of the task in one scene, in execution order.

    ``status``: ``FEASIBLE`` (at least one repetition), ``INFEASIBLE`` (not even one:
    ``solve`` explains why) or ``UNKNOWN`` (the time limit came first; ``repetitions``
    then holds the best plan found, if any). ``optimal``: the number of repetitions is
    proven the largest (and, with an objective, the cost the lowest for it); false also
    for the greedy plan of a scene too large to pack (``feasible``, see
    :func:`~kfsem_csp.plan_repetitions`). ``shared``:
    the groups whose objects several repetitions may use; every other group's object is
    used by one repetition only.
    """

    status: SolveStatus
    repetitions: tuple[Solution, ...] = ()
    shared: tuple[str, ...] = ()
    optimal: bool = True
    cost: float | None = None

    def __len__(self) -> int:
        return len(self.repetitions)

    def sentences(self) -> tuple[str, ...]:
        """One line per repetition: its number and the objects it uses."""
        return tuple(f"repetition {k}: " + ", ".join(f"{g} = {o}" for g, o in
                                                    s.assignment.items())
                     for k, s in enumerate(self.repetitions, start=1))

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status.value, "optimal": self.optimal,
                "shared": list(self.shared), "cost": self.cost,
                "repetitions": [s.to_dict() for s in self.repetitions]}

    def summary(self) -> str:
        """How many repetitions, whether that is proven the most, what they share, the cost."""
        proven = ("" if self.optimal
                  else " (the time limit came first: there may be more)"
                  if self.status is SolveStatus.UNKNOWN
                  else " (too many to prove the most: a greedy plan, there may be more)")
        shared = f"; {', '.join(self.shared)} may be shared" if self.shared else ""
        total = "" if self.cost is None else f", cost {self.cost:.4f} m in all"
        return f"{len(self)} repetition(s){proven}{shared}{total}"

    def lines(self, model: TaskModel, scene: Scene) -> Iterator[str]:
        """Every repetition, numbered in execution order, with its groups and targets."""
        for k, solution in enumerate(self.repetitions, start=1):
            yield solution.heading(f" repetition {k}") + ":"
            yield from solution.lines(model, scene)


# ------------------------------------------------------------------- explanations


@dataclass(frozen=True)
class ObjectLabel:
    """A scene object as a sentence names it: its id and the attribute values shown."""

    id: str
    values: tuple[str, ...] = ()

    def text(self) -> str:
        return f"{self.id} ({', '.join(self.values)})" if self.values else self.id


def _listing(labels: tuple[ObjectLabel, ...], count: int) -> str:
    texts = [label.text() for label in labels]
    if count > len(labels):
        texts.append(f"{count - len(labels)} more")
    return ", ".join(texts)


@dataclass(frozen=True)
class GroupOptions:
    """The objects a group's domain leaves it (the first ``SHOWN_OBJECTS``, and how many)."""

    group: str
    condition: str  # what its domain demands ("shape 'cube' and size ..."); "" for none
    objects: tuple[ObjectLabel, ...]
    count: int

    def phrase(self) -> str:
        who = f"{self.group} (with {self.condition})" if self.condition else self.group
        if self.count == 0:
            return f"no object can be {who}"
        listed = _listing(self.objects, self.count)
        if self.count == 1:
            return f"the only object that can be {who} is {listed}"
        return f"{who} can be {listed}"

    def to_dict(self) -> dict[str, Any]:
        return {"group": self.group, "condition": self.condition, "count": self.count,
                "objects": [label.text() for label in self.objects]}


@dataclass(frozen=True)
class Partners:
    """What stands in a relation to one object a group could be."""

    object: str
    partners: tuple[ObjectLabel, ...]
    count: int
    form: str  # a format string for (object, listed partners), from the constraint's kind

    def clause(self) -> str:
        listed = _listing(self.partners, self.count) if self.count else "nothing"
        return self.form.format(self.object, listed)

    def to_dict(self) -> dict[str, Any]:
        return {"object": self.object, "count": self.count,
                "partners": [label.text() for label in self.partners]}


@dataclass(frozen=True)
class Reason:
    """One reason a scene has no grouping, structured; :meth:`sentence` words it.

    ``demand`` is what the constraint demands (its kind's sentence). ``scene_values``
    is set when no object in the scene meets it: the values the scene has instead.
    ``options`` lists, per group of the constraint, the objects its domain leaves it;
    ``partners`` what stands in the relation to the first group's objects.
    """

    demand: str
    constraint: str | None = None  # the constraint's id; None for a reason about the scene
    scene_values: tuple[str, ...] | None = None
    options: tuple[GroupOptions, ...] = ()
    partners: tuple[Partners, ...] = ()

    def sentence(self) -> str:
        if self.scene_values is not None:
            seen = f" (the scene has {', '.join(self.scene_values)})" if self.scene_values else ""
            return f"{self.demand}, and no object in the scene does{seen}."
        text = self.demand
        if self.options:
            text += "; " + ", and ".join(option.phrase() for option in self.options)
        if self.partners:
            text += f" ({'; '.join(p.clause() for p in self.partners)})"
        return text + "."

    def to_dict(self) -> dict[str, Any]:
        return {"constraint": self.constraint, "demand": self.demand,
                "sentence": self.sentence(),
                "scene_values": None if self.scene_values is None else list(self.scene_values),
                "options": [o.to_dict() for o in self.options],
                "partners": [p.to_dict() for p in self.partners]}


@dataclass(frozen=True)
class Candidate:
    """An object that came close to being chosen for a group, and what rejected it."""

    object_id: str
    rejected_by: tuple[str, ...]  # constraint ids
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"object": self.object_id, "rejected_by": list(self.rejected_by),
                "reason": self.reason}


@dataclass(frozen=True)
class Explanation(Worded):
    """Why a scene has no grouping.

    ``status`` is ``INFEASIBLE`` when it explains a failure, ``FEASIBLE`` when
    a grouping exists (nothing to explain: no reasons, no core), ``UNKNOWN``
    when the time limit came before any reason was found. ``minimal`` is
    false when the time limit cut the shrinking of ``core`` short: every
    reason is true, but some may be spare. ``why`` holds the structured
    reasons; ``reasons`` their sentences.
    """

    status: SolveStatus
    why: tuple[Reason, ...] = ()
    core: tuple[Constraint, ...] = ()
    closest: dict[str, tuple[Candidate, ...]] = field(default_factory=dict)
    minimal: bool = True

    @property
    def reasons(self) -> tuple[str, ...]:
        """The reasons as sentences for an operator."""
        return tuple(reason.sentence() for reason in self.why)

    @property
    def empty(self) -> bool:
        return self.status is SolveStatus.FEASIBLE

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status.value, "minimal": self.minimal,
                "reasons": list(self.reasons),
                "why": [reason.to_dict() for reason in self.why],
                "core": [{"id": c.id, "kind": c.kind, "groups": list(c.groups),
                          "sentence": c.sentence()} for c in self.core],
                "closest": {g: [c.to_dict() for c in cands] for g, cands in self.closest.items()}}

    def lines(self) -> Iterator[str]:
        """That no grouping exists (and how sure that is), each reason, the closest
        candidates."""
        if self.status is SolveStatus.FEASIBLE:
            yield "  a grouping exists; nothing to explain"
            return
        if self.status is SolveStatus.UNKNOWN:
            yield "  no grouping exists, but the time limit came before an explanation:"
        elif not self.minimal:
            yield ("  no grouping exists (the time limit came before these reasons were made "
                   "minimal; some may be spare):")
        else:
            yield "  no grouping exists:"
        for reason in self.reasons:
            yield f"    - {reason}"
        if self.closest:
            yield "  closest candidates:"
            for group, candidates in self.closest.items():
                for c in candidates:
                    yield f"    {group}: {c.object_id} rejected because {c.reason}"


# -------------------------------------------------------------------- corrections


@dataclass(frozen=True)
class Correction:
    """Learned constraints to relax, and the grouping the scene then has."""

    relaxed: tuple[Constraint, ...]
    solution: Solution

    def sentences(self) -> tuple[str, ...]:
        """The correction for an operator: what to relax, then which objects to use."""
        relax = [f"relax: {c.sentence()} ({c.id})" for c in self.relaxed]
        chosen = ", ".join(f"{g} = {o}" for g, o in self.solution.assignment.items())
        return (*relax, f"then the scene has a grouping: {chosen}")

    def to_dict(self) -> dict[str, Any]:
        return {"relax": [{"id": c.id, "kind": c.kind, "sentence": c.sentence()}
                          for c in self.relaxed],
                "solution": self.solution.to_dict()}


def _fix_lines(lead: str, status: SolveStatus, headed: list[tuple[str, tuple[str, ...]]],
               unknown: str, none: str) -> Iterator[str]:
    """Corrections or repairs: each under its own heading, or why there are none."""
    if status is SolveStatus.UNKNOWN:
        yield f"  {lead}: {unknown}"
    elif not headed:
        yield f"  {lead}: {none}"
    for number, (extra, sentences) in enumerate(headed, start=1):
        yield f"  {lead} ({number}{extra}):"
        for sentence in sentences:
            yield f"    - {sentence}"


@dataclass(frozen=True)
class Corrections(Worded):
    """The correction sets found, fewest (lightest) first.

    ``status``: ``FEASIBLE`` when corrections were found (or none is needed: a grouping
    exists, and ``items`` is empty), ``INFEASIBLE`` when no relaxation of the learned
    constraints helps, ``UNKNOWN`` when the time limit came first. ``complete`` says
    whether every correction set within ``limit`` was found.
    """

    status: SolveStatus
    items: tuple[Correction, ...] = ()
    complete: bool = True
    needed: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status.value, "needed": self.needed, "complete": self.complete,
                "corrections": [c.to_dict() for c in self.items]}

    def lines(self) -> Iterator[str]:
        """Each correction: what to relax, then the grouping; or why there is none."""
        return _fix_lines("to fix it", self.status, [("", c.sentences()) for c in self.items],
                          "the time limit came before a correction was found",
                          "no relaxation of the learned constraints gives a grouping "
                          "(change the scene)")


# ------------------------------------------------------------------------ repairs


@dataclass(frozen=True)
class AttributeChange:
    """One object's attribute value changed: what it is now, and what it must be."""

    object_id: str
    attribute: str
    now: Any  # None: the object has no value
    wanted: Any

    def sentence(self) -> str:
        now = "no value" if self.now is None else repr(self.now)
        return f"if {self.object_id} had {self.attribute} {self.wanted!r} (it has {now})"

    def to_dict(self) -> dict[str, Any]:
        return {"object": self.object_id, "attribute": self.attribute, "now": self.now,
                "wanted": self.wanted}


@dataclass(frozen=True)
class AddedObject:
    """An object that would have to be added to the scene, and where it goes.

    ``attributes``: (name, value) for every attribute the model reads, in name order.
    ``placed``: "on" (on top of ``partner``), "next_to" (beside it, on the same support)
    or None (anywhere clear of the scene's objects). ``position``, ``orientation`` (x, y,
    z, w) and ``extent`` are the pose and size given to it in :meth:`Repair.applied`.
    """

    object_id: str
    attributes: tuple[tuple[str, Any], ...]
    placed: str | None
    partner: str | None
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    extent: tuple[float, float, float]

    def sentence(self) -> str:
        has = ", ".join(f"{a} {v!r}" for a, v in self.attributes) or "any attributes"
        where = {"on": f" on {self.partner}", "next_to": f" next to {self.partner}",
                 None: ""}[self.placed]
        return f"if an object with {has} were added{where} (as {self.object_id})"

    def to_dict(self) -> dict[str, Any]:
        """As an object of a scene file (``id``, ``pose``, ``extent``, ``attributes``), with
        where it was put (``placed``, ``partner``)."""
        ex, ey, ez = self.extent
        return {"id": self.object_id, "pose": pose_dict(self.position, self.orientation),
                "extent": {"x": ex, "y": ey, "z": ez}, "attributes": dict(self.attributes),
                "placed": self.placed, "partner": self.partner}


@dataclass(frozen=True)
class Repair:
    """Changes to a scene, and the grouping the scene then has.

    ``cost``: what the repair was ranked by, the number of changed values plus
    ``addition_cost`` (of :func:`~kfsem_csp.repairs`) per added object.
    """

    changes: tuple[AttributeChange, ...]
    additions: tuple[AddedObject, ...]
    cost: int
    solution: Solution | None

    def applied(self, scene: Scene) -> Scene:
        """The scene with these changes made, as a user editing its file would make them.

        An object whose file gives no extent is a cube of its ``size``
        (:func:`~kfsem_csp.records.implied_extent`), so changing its size changes its box
        too. The original scene is not changed.
        """
        columns = {name: list(values) for name, values in scene.attributes.items()}
        boxes, given = scene.extents.copy(), scene.extent_given
        assert given is not None  # the record fills it in
        for change in self.changes:
            column = columns.setdefault(change.attribute, [None] * scene.n_objects)
            k = scene.index_of(change.object_id)
            column[k] = change.wanted
            if change.attribute == "size" and not given[k]:
                boxes[k] = implied_extent(change.wanted)
        for added in self.additions:
            values = dict(added.attributes)
            for name in values:
                columns.setdefault(name, [None] * scene.n_objects)
            for name, column in columns.items():
                column.append(values.get(name))
        extra = self.additions
        return dataclasses.replace(
            scene, object_ids=(*scene.object_ids, *(a.object_id for a in extra)),
            positions=np.vstack([scene.positions, [a.position for a in extra]])
            if extra else scene.positions,
            orientations=np.vstack([scene.orientations, [a.orientation for a in extra]])
            if extra else scene.orientations,
            extents=np.vstack([boxes, [a.extent for a in extra]]) if extra else boxes,
            extent_given=np.concatenate([given, np.ones(len(extra), dtype=bool)]),
            attributes={k: tuple(v) for k, v in columns.items()})

    def sentences(self) -> tuple[str, ...]:
        """The repair for an operator: each change, then which objects to use."""
        chosen = ("" if self.solution is None else
                  ", ".join(f"{g} = {o}" for g, o in self.solution.assignment.items()))
        return (*(c.sentence() for c in self.changes), *(a.sentence() for a in self.additions),
                f"then the scene has a grouping: {chosen}")

    def to_dict(self) -> dict[str, Any]:
        return {"changes": [c.to_dict() for c in self.changes],
                "additions": [a.to_dict() for a in self.additions], "cost": self.cost,
                "solution": None if self.solution is None else self.solution.to_dict()}


@dataclass(frozen=True)
class Repairs(Worded):
    """The repairs found, cheapest first (``status`` as for :class:`Corrections`)."""

    status: SolveStatus
    items: tuple[Repair, ...] = ()
    complete: bool = True
    needed: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status.value, "needed": self.needed, "complete": self.complete,
                "repairs": [r.to_dict() for r in self.items]}

    def lines(self) -> Iterator[str]:
        """Each repair with its cost: the changes, then the grouping; or why there is none."""
        return _fix_lines("or change the scene", self.status,
                          [(f", cost {r.cost}", r.sentences()) for r in self.items],
                          "the time limit came before a repair was found",
                          "no change of attribute values or added object gives a grouping")


# -------------------------------------------------------------------------- cores


@dataclass(frozen=True)
class Cores(Worded):
    """The minimal cores and minimal correction sets found, in the order MARCO found them.

    ``status``: ``INFEASIBLE`` (the scene has no grouping: ``cores`` explain it),
    ``FEASIBLE`` (it has one: nothing to explain), ``UNKNOWN`` (the time limit came before
    the first core). ``complete``: every minimal core was found (the map is exhausted).
    """

    status: SolveStatus
    cores: tuple[tuple[Constraint, ...], ...] = ()
    corrections: tuple[tuple[Constraint, ...], ...] = ()
    complete: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status.value, "complete": self.complete,
                "cores": [[c.id for c in core] for core in self.cores],
                "corrections": [[c.id for c in mcs] for mcs in self.corrections]}

    def lines(self) -> Iterator[str]:
        """Every minimal core found, numbered, as the sentences of its constraints."""
        more = "" if self.complete else " (more may exist)"
        yield f"  every independent reason ({len(self.cores)}{more}):"
        for number, core in enumerate(self.cores, start=1):
            yield f"    {number}. " + "; ".join(c.sentence() for c in core)


# ------------------------------------------------------------------ the learning report


@dataclass(frozen=True)
class LearningReport:
    """Support, warnings and suggestions of one learned model."""

    demonstrations: int
    #: constraint id -> the demonstrations that showed it as recorded: all of them, less
    #: those where one of its groups took its object by the others' agreement
    support: Mapping[str, int] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    suggestions: tuple[str, ...] = ()
    #: how many constraints or situational groups chance alone could have shown (the
    #: model's doubts, :mod:`kfsem_csp.asking`)
    doubtful: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``kfsem serve``'s learning responses)."""
        return {"demonstrations": self.demonstrations, "support": dict(self.support),
                "warnings": list(self.warnings), "suggestions": list(self.suggestions),
                "doubtful": self.doubtful}

    def lines(self) -> list[str]:
        """The report as lines for an operator."""
        lines = [f"warning: {w}" for w in self.warnings]
        if self.doubtful:
            lines.append(f"{self.doubtful} learned constraint(s) could be chance: ask the "
                         "teacher (kfsem ask MODEL --demonstrations DEMOS, or "
                         "kfsem_csp.questions)")
        partial = {c: k for c, k in self.support.items() if k < self.demonstrations}
        if self.support and not partial:
            lines.append(f"every constraint is supported by {self.demonstrations} of "
                         f"{self.demonstrations} demonstrations")
        for count in sorted(set(partial.values()), reverse=True):
            ids = sorted(c for c, k in partial.items() if k == count)
            lines.append(f"supported by {count} of {self.demonstrations} demonstrations (the "
                         f"others settled by agreement): {', '.join(ids)}")
        lines += [f"to check: {s}" for s in self.suggestions]
        return lines
