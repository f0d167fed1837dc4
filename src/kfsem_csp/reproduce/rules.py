"""Operator rules: pin a group to an object, exclude objects, relax a learned constraint,
and keep every end-effector target inside a reachable workspace.

An operator often knows what the demonstrations could not say: which object a group must
use here ("take that cube": a *pin*), which objects to leave alone (an *exclusion*), which
learned constraint does not matter in this cell (a *relaxation*), and where the robot can
reach (a *workspace*: a :class:`Box` or a :class:`Sphere` in the model's frame, the robot
base frame, that every target must lie in).

:func:`apply_rules` turns them into a task model (:class:`RuledModel`) whose constraints
are the learned ones minus the relaxed ones, plus one *rule constraint* per pin, one per
object-selecting group for the exclusion, and one per object-selecting keyframe group for
the workspace. Rule constraints are domains (:class:`~kfsem_csp.model.constraints.
ObjectConstraint`) that read no attribute (``attribute == ""``), so compiling, pruning,
search, the checker, the candidate matrix, explanations, corrections and repairs treat
them as they treat learned domains, without a special case:

* explanations rank them above the learned domains (``informative`` 6 against 5), so a
  core names the rule whenever the rule is part of the reason;
* :func:`~kfsem_csp.corrections` never relaxes them (``relaxable`` false);
* repairs keep them hard: the objects their masks allow, and an added object only where
  ``admits_added_object`` says so (an exclusion's group, never a pinned one).

A keyframe group in the base frame has one fixed target. When it lies outside the
workspace no grouping can help, and a constraint that no object meets (``rule:workspace:
<group>``) is put on the first object-selecting group so that explanations say so.

A ruled model is not a model file: :meth:`RuledModel.to_dict` (and so
:func:`~kfsem_csp.save_model`) refuses it rather than drop the rules silently; save
``model.learned``. No solver here: this module never imports ortools.
"""

from __future__ import annotations

import difflib
import functools
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..errors import RulesError
from ..geometry import compose_pose
from ..model.constraints import Constraint, ObjectConstraint
from ..model.constraints.base import number_text
from ..model.task_model import TaskModel
from ..precision import at_most, within
from ..records import Scene, is_real, natural_key, point, read_as, read_fields

if TYPE_CHECKING:
    from ..config import LearningConfig
    from .scene_typing import SceneColumns

__all__ = [
    "Box",
    "Sphere",
    "Workspace",
    "Rules",
    "RuleConstraint",
    "Pinned",
    "Excluded",
    "InWorkspace",
    "FixedTargetOutside",
    "RuledModel",
    "apply_rules",
    "check_scene",
]

#: Object ids an error message lists before counting the rest.
_LISTED = 10


# ---------------------------------------------------------------------- workspaces


def _point_of(what: str) -> Callable[[Any], tuple[float, float, float]]:
    return functools.partial(point, what=f"the workspace's {what}", error=RulesError)


def _radius(radius: Any) -> float:
    if not is_real(radius) or not math.isfinite(radius) or radius <= 0:
        raise RulesError(f"a workspace sphere's radius is {radius!r}; give a positive, "
                         "finite number of metres")
    return float(radius)


def _triple(point: Sequence[float]) -> str:
    return f"({', '.join(number_text(v) for v in point)})"


def _points(points: Any) -> np.ndarray:
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3:
        raise RulesError(f"points to test against a workspace must be an (n, 3) array, got "
                         f"shape {array.shape}")
    return array


def _numbers(text: str, count: int, flag: str, layout: str) -> list[float]:
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count:
        raise RulesError(f"{flag} {text!r}: write {count} numbers separated by commas, "
                         f"{layout}")
    return values


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the model's frame (the robot base frame), bounds inclusive.

    ``low`` and ``high`` are opposite corners, ``low <= high`` on every axis.
    """

    low: tuple[float, float, float] = read_as(_point_of("box corner 'low'"))
    high: tuple[float, float, float] = read_as(_point_of("box corner 'high'"))

    def __post_init__(self) -> None:
        read_fields(self)
        for axis, a, b in zip("xyz", self.low, self.high):
            if a > b:
                raise RulesError(f"a workspace box needs low <= high on every axis, but on {axis} "
                                 f"low is {number_text(a)} and high is {number_text(b)}; swap them")

    @classmethod
    def parse(cls, text: str) -> Box:
        """The box of ``"x0,y0,z0,x1,y1,z1"`` (the CLI's ``--workspace-box``)."""
        v = _numbers(text, 6, "--workspace-box", "the low corner then the high one: "
                     "x0,y0,z0,x1,y1,z1")
        return cls((v[0], v[1], v[2]), (v[3], v[4], v[5]))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(n,) boolean for (n, 3) points: inside, with the bound slack of ``precision``."""
        inside = within(_points(points), np.asarray(self.low), np.asarray(self.high))
        return np.asarray(np.asarray(inside, dtype=bool).all(axis=1), dtype=bool)

    def describe(self) -> str:
        return f"box from {_triple(self.low)} to {_triple(self.high)}"


@dataclass(frozen=True)
class Sphere:
    """A ball in the model's frame (the robot base frame): points within ``radius`` of
    ``centre``, the boundary included."""

    centre: tuple[float, float, float] = read_as(_point_of("sphere centre"))
    radius: float = read_as(_radius)

    def __post_init__(self) -> None:
        read_fields(self)

    @classmethod
    def parse(cls, text: str) -> Sphere:
        """The sphere of ``"x,y,z,r"`` (the CLI's ``--workspace-sphere``)."""
        v = _numbers(text, 4, "--workspace-sphere", "the centre then the radius: x,y,z,r")
        return cls((v[0], v[1], v[2]), v[3])

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(n,) boolean for (n, 3) points: inside, with the bound slack of ``precision``."""
        distance = np.linalg.norm(_points(points) - np.asarray(self.centre), axis=1)
        return np.asarray(at_most(distance, self.radius), dtype=bool)

    def describe(self) -> str:
        return f"sphere of radius {number_text(self.radius)} around {_triple(self.centre)}"


#: Where every target must lie: a box or a sphere in the model's frame.
Workspace = Box | Sphere


# --------------------------------------------------------------------------- rules


def _ids(value: Any, what: str) -> frozenset[str]:
    """A set of non-empty strings; one string alone is one id (not its characters)."""
    items = [value] if isinstance(value, str) else value
    try:
        found = list(items)
    except TypeError:
        raise RulesError(f"{what} is {value!r}; give a list of ids") from None
    bad = [v for v in found if not isinstance(v, str) or not v]
    if bad:
        raise RulesError(f"{what} holds {bad[0]!r}; every item must be a non-empty string id")
    return frozenset(found)


def _pins(pins: Any) -> Mapping[str, str]:
    """Group -> object id, read-only and in group order."""
    if not isinstance(pins, Mapping):
        raise RulesError(f"pins is {type(pins).__name__}; give a dict group -> "
                         "object id, e.g. {'c2': 'O4'}")
    bad = [(g, o) for g, o in pins.items()
           if not (isinstance(g, str) and g and isinstance(o, str) and o)]
    if bad:
        raise RulesError(f"pin {bad[0][0]!r} -> {bad[0][1]!r}: a pin maps a group name to an "
                         "object id, both non-empty strings")
    return MappingProxyType({g: pins[g] for g in sorted(pins, key=natural_key)})


def _workspace(workspace: Any) -> Workspace | None:
    if workspace is not None and not isinstance(workspace, (Box, Sphere)):
        raise RulesError(f"workspace is {type(workspace).__name__}; give a "
                         "kfsem_csp.Box, a kfsem_csp.Sphere or None")
    return workspace


def _and(items: Sequence[str], word: str) -> str:
    """``a``, ``a or b``, ``a, b or c``."""
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} {word} {items[-1]}"


@dataclass(frozen=True)
class Rules:
    """What an operator demands of one reproduction, beyond the learned task model.

    Parameters
    ----------
    pins
        Group -> object id: the group must select that scene object (``--pin c2=O4``).
    exclude
        Object ids no object-selecting group may select (``--exclude O7``).
    relax
        Ids of learned constraints to leave out (``--relax equal:c2-c3:color``).
    workspace
        A :class:`Box` or :class:`Sphere` (model frame) every target must lie in.

    Lists, sets and dicts are accepted and stored read-only (ids as frozensets, pins as a
    read-only mapping in group order), so equal rules compare and hash equal.
    """

    pins: Mapping[str, str] = read_as(_pins, default_factory=dict)
    exclude: frozenset[str] = read_as(functools.partial(_ids, what="exclude"),
                                      default=frozenset())
    relax: frozenset[str] = read_as(functools.partial(_ids, what="relax"), default=frozenset())
    workspace: Workspace | None = read_as(_workspace, default=None)

    def __post_init__(self) -> None:
        read_fields(self)

    def __hash__(self) -> int:
        return hash((tuple(self.pins.items()), self.exclude, self.relax, self.workspace))

    @property
    def empty(self) -> bool:
        """Whether there is no rule at all (the learned model is used as it is)."""
        return not (self.pins or self.exclude or self.relax or self.workspace)

    @classmethod
    def from_text(cls, *, pins: Iterable[str] = (), exclude: Iterable[str] = (),
                  relax: Iterable[str] = (), box: str | None = None,
                  sphere: str | None = None) -> Rules:
        """Rules from the CLI's words: ``pins`` as ``"c2=O4"``, ``box`` as
        ``"x0,y0,z0,x1,y1,z1"``, ``sphere`` as ``"x,y,z,r"`` (at most one of the two)."""
        pinned: dict[str, str] = {}
        for text in pins:
            group, sign, obj = str(text).partition("=")
            group, obj = group.strip(), obj.strip()
            if not sign or not group or not obj:
                raise RulesError(f"--pin {text!r}: write GROUP=OBJECT, e.g. --pin c2=O4")
            if pinned.get(group, obj) != obj:
                raise RulesError(f"{group} is pinned twice, to {pinned[group]} and to {obj}; "
                                 "pin each group to one object")
            pinned[group] = obj
        if box is not None and sphere is not None:
            raise RulesError("both --workspace-box and --workspace-sphere were given; "
                             "give one workspace")
        workspace = (Box.parse(box) if box is not None
                     else Sphere.parse(sphere) if sphere is not None else None)
        return cls(pinned, frozenset(e.strip() for e in exclude),
                   frozenset(r.strip() for r in relax), workspace)

    def describe(self) -> str:
        """The rules in one line for an operator (``""`` when there are none)."""
        parts = []
        if self.pins:
            parts.append("pinned " + ", ".join(f"{g} = {o}" for g, o in self.pins.items()))
        if self.exclude:
            parts.append("excluded " + ", ".join(sorted(self.exclude, key=natural_key)))
        if self.relax:
            parts.append("relaxed " + ", ".join(sorted(self.relax)))
        if self.workspace is not None:
            parts.append(f"workspace {self.workspace.describe()}")
        return "; ".join(parts)


# ------------------------------------------------------------ the rule constraints


def _object_index(scene: Scene, object_id: str, rule: str) -> int:
    """The index of an object a rule names, or a :class:`RulesError` naming the scene."""
    try:
        return scene.index_of(object_id)
    except ValueError:
        raise RulesError(_unknown_objects(scene, [object_id], rule)) from None


def _unknown_objects(scene: Scene, missing: Sequence[str], rule: str) -> str:
    ids = list(scene.object_ids)
    listed = ", ".join(ids[:_LISTED]) + (f" and {len(ids) - _LISTED} more"
                                         if len(ids) > _LISTED else "")
    names = _and([f"'{o}'" for o in missing], "and")
    return (f"{rule} names {names}, which scene '{scene.source or '<memory>'}' does not have "
            f"(its objects: {listed or 'none'}); use an object id of this scene")


@dataclass(frozen=True, kw_only=True)
class RuleConstraint(ObjectConstraint):
    """An operator's rule on one group: a domain that reads no attribute.

    It has no stored form (it is not a :class:`~kfsem_csp.model.constraints.StoredDomain`):
    model files never hold one, and no kind is registered for it.
    """

    attribute: str = ""  # reads no attribute (repairs and explanations rely on this)

    kind: ClassVar[str] = "rule"
    tag: ClassVar[str] = "rule"
    attribute_kind: ClassVar[str] = "none"
    informative: ClassVar[int] = 6  # above the learned domains: name the rule when it counts
    relaxable: ClassVar[bool] = False  # the operator's, not learned: corrections keep it


@dataclass(frozen=True, kw_only=True)
class Pinned(RuleConstraint):
    """The group selects exactly this scene object (``--pin c2=O4``)."""

    object_id: str

    @functools.cached_property
    def id(self) -> str:
        return f"rule:pin:{self.group}"

    def sentence(self) -> str:
        return f"{self.group} must be {self.object_id} (pinned by the operator)"

    def condition(self) -> str:
        return f"id {self.object_id} (pinned)"

    def domain_text(self) -> str:
        return f"id = {self.object_id} (pinned)"

    def object_mask(self, columns: SceneColumns) -> np.ndarray:
        scene = columns.scene
        mask = np.zeros(scene.n_objects, dtype=bool)
        mask[_object_index(scene, self.object_id, f"the pin {self.group}={self.object_id}")] = True
        return mask

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        return objects[0] == _object_index(scene, self.object_id,
                                           f"the pin {self.group}={self.object_id}")


@dataclass(frozen=True, kw_only=True)
class Excluded(RuleConstraint):
    """The group selects none of these scene objects (``--exclude O7``)."""

    object_ids: tuple[str, ...]

    admits_added_object: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "object_ids",
                           tuple(sorted(set(self.object_ids), key=natural_key)))

    @functools.cached_property
    def id(self) -> str:
        return f"rule:exclude:{self.group}"

    def sentence(self) -> str:
        return f"{self.group} must not be {_and(self.object_ids, 'or')} (excluded by the operator)"

    def condition(self) -> str:
        return f"id not {_and(self.object_ids, 'or')} (excluded)"

    def domain_text(self) -> str:
        return f"id not in {{{', '.join(self.object_ids)}}} (excluded)"

    def _check(self, scene: Scene) -> None:
        where = set(scene.object_ids)
        missing = [o for o in self.object_ids if o not in where]
        if missing:
            raise RulesError(_unknown_objects(scene, missing, "the exclusion"))

    def object_mask(self, columns: SceneColumns) -> np.ndarray:
        scene = columns.scene
        self._check(scene)
        excluded = set(self.object_ids)
        return np.fromiter((oid not in excluded for oid in scene.object_ids), dtype=bool,
                           count=scene.n_objects)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        self._check(scene)
        return scene.object_ids[objects[0]] not in self.object_ids


@dataclass(frozen=True, kw_only=True)
class InWorkspace(RuleConstraint):
    """The group's end-effector target lies in the workspace.

    The target is composed from the object's pose and the group's learned relative pose
    (``position``, ``orientation``) exactly as :class:`~kfsem_csp.results.
    TargetMaker` composes it.
    """

    workspace: Workspace
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]

    @functools.cached_property
    def id(self) -> str:
        return f"rule:workspace:{self.group}"

    def sentence(self) -> str:
        return f"{self.group}'s target must lie in the workspace ({self.workspace.describe()})"

    def condition(self) -> str:
        return "its target in the workspace"

    def domain_text(self) -> str:
        return f"target in {self.workspace.describe()}"

    def targets(self, scene: Scene) -> np.ndarray:
        """(N, 3): the target position each scene object would give the group."""
        positions, _ = compose_pose(scene.positions, scene.orientations,
                                    np.asarray(self.position), np.asarray(self.orientation))
        return np.asarray(positions, dtype=float)

    def object_mask(self, columns: SceneColumns) -> np.ndarray:
        return self.workspace.contains(self.targets(columns.scene))

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        i = objects[0]
        position, _ = compose_pose(scene.positions[i], scene.orientations[i],
                                   np.asarray(self.position), np.asarray(self.orientation))
        return bool(self.workspace.contains(np.asarray(position, dtype=float)[None, :])[0])


@dataclass(frozen=True, kw_only=True)
class FixedTargetOutside(RuleConstraint):
    """A base-frame group's fixed target lies outside the workspace: no object helps.

    It is put on the first object-selecting group (``groups``), which no object can then
    satisfy, so that explanations name it; ``fixed_group`` is the base-frame group.
    """

    fixed_group: str
    target: tuple[float, float, float]
    workspace: Workspace

    @functools.cached_property
    def id(self) -> str:
        return f"rule:workspace:{self.fixed_group}"

    def sentence(self) -> str:
        return (f"{self.fixed_group}'s fixed target {_triple(self.target)} lies outside the "
                f"workspace ({self.workspace.describe()})")

    def condition(self) -> str:
        return f"{self.fixed_group}'s fixed target in the workspace"

    def domain_text(self) -> str:
        return f"{self.fixed_group}'s fixed target outside {self.workspace.describe()}"

    def object_mask(self, columns: SceneColumns) -> np.ndarray:
        return np.zeros(columns.scene.n_objects, dtype=bool)

    def holds(self, scene: Scene, objects: tuple[int, ...], config: LearningConfig) -> bool:
        return False


# ------------------------------------------------------------------ the ruled model


def _choices(items: Sequence[str]) -> str:
    return ", ".join(items) if items else "none"


def _check_pins(model: TaskModel, pins: Mapping[str, str]) -> None:
    selecting = model.object_groups
    for group, obj in pins.items():
        if group not in model.groups:
            raise RulesError(f"the pin {group}={obj} names group {group}, which the model does "
                             f"not have; the groups that select an object are "
                             f"{_choices(selecting)}")
        if group not in selecting:
            raise RulesError(f"the pin {group}={obj} names group {group}, which selects no "
                             f"scene object; pin one of {_choices(selecting)}")


def _check_relax(model: TaskModel, relax: frozenset[str]) -> None:
    known = [c.id for c in model.constraints()]
    for cid in sorted(relax):
        if cid not in known:
            close = difflib.get_close_matches(cid, known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise RulesError(f"cannot relax '{cid}': the model has no constraint with that id"
                             f"{hint}; its constraints are {_choices(known)}")


def _rule_constraints(model: TaskModel, rules: Rules) -> Iterator[RuleConstraint]:
    """The rule constraints, pins first, then exclusions, then the workspace."""
    for group, obj in rules.pins.items():
        yield Pinned(groups=(group,), object_id=obj)
    if rules.exclude:
        for group in model.object_groups:
            yield Excluded(groups=(group,), object_ids=tuple(rules.exclude))
    workspace = rules.workspace
    if workspace is None:
        return
    for name in model.keyframe_groups:
        keyframe = model.group(name)
        pose = keyframe.pose
        assert pose is not None  # every keyframe group has one (the model file checks it)
        if keyframe.selects_object:
            yield InWorkspace(groups=(name,), workspace=workspace, position=pose.position,
                              orientation=pose.orientation)
        elif not workspace.contains(np.asarray([pose.position]))[0]:
            if not model.object_groups:
                raise RulesError(
                    f"{name}'s fixed target {_triple(pose.position)} lies outside the workspace "
                    f"({workspace.describe()}), so the task cannot be reproduced there; widen "
                    "the workspace or teach the task again within reach")
            yield FixedTargetOutside(groups=(model.object_groups[0],), fixed_group=name,
                                     target=pose.position, workspace=workspace)


class RuledModel(TaskModel):
    """A learned task model with operator rules applied (made by :func:`apply_rules`).

    It is a :class:`TaskModel` in every use reproduction makes of one: ``constraints()``
    are the learned constraints minus the relaxed ones, then the rule constraints;
    ``constraint(id)``, ``group(name).domains`` (rules included), ``object_groups``,
    ``keyframe_groups``, ``config`` and ``graph`` (the learned graph) work as before.
    ``learned`` and ``rules`` give back what it was made of.

    It is not a model file: :meth:`to_dict` raises :class:`~kfsem_csp.RulesError` (so does
    :func:`~kfsem_csp.save_model`, as a :class:`~kfsem_csp.ModelFileError`) instead of
    dropping the rules silently; save ``model.learned``.
    """

    def __init__(self, learned: TaskModel, rules: Rules) -> None:
        if isinstance(learned, RuledModel):
            raise RulesError("the model has operator rules already; apply every rule at once "
                             "to the learned model (apply_rules(model.learned, rules))")
        _check_pins(learned, rules.pins)
        _check_relax(learned, rules.relax)
        self._learned, self._rules = learned, rules
        self._rule_constraints = tuple(_rule_constraints(learned, rules))
        self._adopt(*learned.records)  # the learned model's read-only records, shared

    @property
    def learned(self) -> TaskModel:
        """The learned model the rules were applied to."""
        return self._learned

    @property
    def rules(self) -> Rules:
        return self._rules

    def rule_constraints(self) -> tuple[RuleConstraint, ...]:
        """The constraints the rules added, in ``constraints()`` order."""
        return self._rule_constraints

    def _all_constraints(self) -> Iterator[Constraint]:
        relaxed = self._rules.relax
        yield from (c for c in self._learned.constraints() if c.id not in relaxed)
        yield from self._rule_constraints

    def to_dict(self) -> dict[str, Any]:
        raise RulesError(f"this model has operator rules ({self._rules.describe()}), which a "
                         "model file cannot hold; save the learned model, not the ruled one "
                         "(model.learned), and give the rules again when reproducing")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TaskModel):
            return NotImplemented
        return (isinstance(other, RuledModel) and self._rules == other._rules
                and self._learned == other._learned)

    def __repr__(self) -> str:
        return (f"RuledModel(groups={self.groups}, "
                f"constraints={sum(1 for _ in self.constraints())}, "
                f"rules={self._rules.describe()!r})")


def check_scene(model: TaskModel, scene: Scene) -> None:
    """Raise :class:`~kfsem_csp.RulesError` when a ruled model's pins or exclusions name
    objects ``scene`` does not have (a plain model passes)."""
    if not isinstance(model, RuledModel) or not isinstance(scene, Scene):
        return
    for group, obj in model.rules.pins.items():
        _object_index(scene, obj, f"the pin {group}={obj}")
    missing = sorted(set(model.rules.exclude) - set(scene.object_ids), key=natural_key)
    if missing:
        raise RulesError(_unknown_objects(scene, missing, "the exclusion"))


def apply_rules(model: TaskModel, rules: Rules | None, scene: Scene | None = None) -> TaskModel:
    """The task model with operator rules applied; ``model`` itself when there are none.

    Parameters
    ----------
    model
        A learned task model (not one with rules already).
    rules
        The operator's :class:`Rules`, or None.
    scene
        When given, the pins' and exclusions' object ids are checked against it now;
        otherwise when the scene is first compiled or checked with the ruled model.

    Returns
    -------
    TaskModel
        A :class:`RuledModel`, or ``model`` when ``rules`` is None or empty.

    Raises
    ------
    RulesError
        For a pinned group the model does not have or that selects no object, a relaxed
        id that is no constraint of the model, a base-frame target outside the workspace
        of a model that selects no object, or (with ``scene``) an object id the scene
        does not have; each names the item and the valid choices.
    """
    if rules is None:  # before any check: the caller's own checks of its arguments come first
        return model
    if not isinstance(model, TaskModel):
        raise RulesError(f"rules apply to a TaskModel, got {type(model).__name__}")
    if not isinstance(rules, Rules):
        raise RulesError(f"expected kfsem_csp.Rules, got {type(rules).__name__}")
    if rules.empty:
        return model
    ruled = RuledModel(model, rules)
    if scene is not None:
        check_scene(ruled, scene)
    return ruled
