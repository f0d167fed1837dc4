"""An independent checker: which learned constraints does one assignment break?

Written straight from ``docs/model-schema.md``, apart from the CP-SAT compiler
and the reference enumerator, so that it can judge both: it looks at one
assignment and one constraint at a time, in plain Python, and shares nothing
with them but the spatial relations of :mod:`kfsem_csp.geometry` (which the
schema names as the definition of ``on``, ``next_to`` and ``has``) and the
bound rule of :mod:`kfsem_csp.precision`.

Values are compared exactly as the schema says: a discrete value (a string or
an integer) matches only a value of the same Python type (``"1"`` is not
``1``, ``True`` is not ``1``); a continuous value must be a real number (not a
string, not a bool); an object without the attribute satisfies no constraint
on it. Every bound (a range end, a linear tolerance) is inclusive with that
one slack, the rule the compiler uses too.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from ..errors import KfsemError, ModelFileError
from ..geometry import relation_matrix
from ..model.task_model import Constraint, TaskModel
from ..precision import at_most, within
from ..records import Scene, natural_key

__all__ = ["violations", "is_valid"]


def _indices(model: TaskModel, scene: Scene, assignment: Mapping[str, str]) -> dict[str, int]:
    """Group -> scene object index; raise when the assignment does not fit."""
    if not isinstance(assignment, Mapping):
        raise KfsemError(f"an assignment is a dict group -> object id, got "
                         f"{type(assignment).__name__}")
    groups = model.object_groups
    unknown = sorted((str(g) for g in assignment if g not in groups), key=natural_key)
    missing = [g for g in groups if g not in assignment]
    if unknown or missing:
        found = []
        if missing:
            found.append(f"it misses {missing}")
        if unknown:
            found.append(f"it names {unknown}, which select no object in this model")
        raise KfsemError(f"the assignment must give one scene object to each of the groups "
                         f"{groups}, but {' and '.join(found)}")
    where = {oid: k for k, oid in enumerate(scene.object_ids)}
    bad = {g: o for g, o in assignment.items() if not isinstance(o, str) or o not in where}
    if bad:
        raise KfsemError(f"the assignment names object(s) the scene does not have: {bad}; "
                         f"the scene's objects are {list(scene.object_ids)}")
    return {g: where[assignment[g]] for g in groups}


def _value(scene: Scene, attribute: str, obj: int) -> Any:
    values = scene.attributes.get(attribute)
    return None if values is None else values[obj]


def _same_value(a: Any, b: Any) -> bool:
    """Discrete equality: both present, same Python type, equal."""
    return a is not None and b is not None and type(a) is type(b) and a == b


def _real(value: Any) -> float | None:
    """The value as a float when it is a real number (bools and strings are not)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        return None
    return float(value)


def _unary_holds(data: Mapping[str, Any], value: Any) -> bool:
    if data["kind"] == "discrete":
        return _same_value(value, data["value"])
    if data["kind"] == "continuous":
        number = _real(value)
        return number is not None and bool(within(number, data["low"], data["high"]))
    raise ModelFileError(f"unary constraint on '{data['attribute']}' has kind "
                         f"{data['kind']!r}; expected 'discrete' or 'continuous'")


def _linear_holds(data: Mapping[str, Any], independent: Any, dependent: Any) -> bool:
    b, a = _real(independent), _real(dependent)
    if a is None or b is None:
        return False
    return bool(at_most(abs(a - (data["slope"] * b + data["intercept"])), data["tolerance"]))


def _relation_holds(model: TaskModel, scene: Scene, relation: str, anchor: int,
                    other: int) -> bool:
    """``anchor`` is the edge's source object, ``other`` its target's."""
    return bool(relation_matrix(relation, scene.positions, scene.orientations, scene.extents,
                                np.array([anchor]), np.array([other]), model.config)[0, 0])


def _holds(model: TaskModel, scene: Scene, constraint: Constraint, chosen: tuple[int, ...]) -> bool:
    kind, data = constraint.kind, constraint.data
    if kind == "unary":
        return _unary_holds(data, _value(scene, data["attribute"], chosen[0]))
    source, target = chosen
    if kind == "same_object":
        return source == target
    if kind == "distinct_object":
        return source != target
    if kind == "relation":
        return _relation_holds(model, scene, data["relation"], source, target)
    if kind in ("equal", "linear"):
        attribute = data["attribute"]
        values = (_value(scene, attribute, source), _value(scene, attribute, target))
        return _same_value(*values) if kind == "equal" else _linear_holds(data, *values)
    raise ModelFileError(f"constraint '{constraint.id}' has unknown kind {kind!r}")


def _checked(model: TaskModel, scene: Scene,
             assignment: Mapping[str, str]) -> Iterator[tuple[str, bool]]:
    """(constraint id, holds) for every constraint, lazily, in model order."""
    index = _indices(model, scene, assignment)
    for constraint in model.constraints():
        outside = [g for g in constraint.groups if g not in index]
        if outside:
            raise ModelFileError(f"constraint '{constraint.id}' constrains {outside}, "
                                 "which select no scene object")
        chosen = tuple(index[g] for g in constraint.groups)
        yield constraint.id, _holds(model, scene, constraint, chosen)


def violations(model: TaskModel, scene: Scene, assignment: Mapping[str, str]) -> list[str]:
    """The ids of every constraint an assignment of scene objects violates.

    Parameters
    ----------
    model
        A learned task model.
    scene
        The scene the objects are taken from.
    assignment
        Group name -> scene object id, for exactly ``model.object_groups``.

    Returns
    -------
    list of str
        Constraint ids (``unary:c2:shape``, ``equal:c2-c3:color``, ...) in
        ``model.constraints()`` order; empty when the assignment is a grouping.

    Raises
    ------
    KfsemError
        When the assignment misses a group, names a group that selects no
        object, or names an object the scene does not have.

    Examples
    --------
    >>> violations(model, scene, {"c2": "O2", "c3": "O1"})  # doctest: +SKIP
    ['equal:c2-c3:color']
    """
    return [cid for cid, holds in _checked(model, scene, assignment) if not holds]


def is_valid(model: TaskModel, scene: Scene, assignment: Mapping[str, str]) -> bool:
    """Whether the assignment violates no constraint (stops at the first violation).

    Raises :class:`KfsemError` for a malformed assignment, like :func:`violations`.
    """
    return all(holds for _, holds in _checked(model, scene, assignment))
