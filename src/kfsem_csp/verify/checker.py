"""An independent checker: which learned constraints does one assignment break?

It looks at one assignment and one constraint at a time, through each constraint
kind's ``holds``: plain Python on the scene's raw values, written straight from
``docs/model-schema.md`` beside (and apart from) the kind's numpy mask that the
CP-SAT compiler and the candidate matrix use, so that it can judge both. It shares
with them only the spatial relations of :mod:`kfsem_csp.geometry` (which the schema
names as the definition of ``on``, ``next_to`` and ``has``) and the bound rule of
:mod:`kfsem_csp.precision`.

Values are compared exactly as the schema says: a discrete value (a string or
an integer) matches only a value of the same Python type (``"1"`` is not
``1``, ``True`` is not ``1``); a continuous value must be a real number (not a
string, not a bool); an object without the attribute satisfies no constraint
on it. Every bound (a range end, a linear tolerance) is inclusive with that
one slack, the rule the compiler uses too.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from ..errors import KfsemError, ModelFileError
from ..model.task_model import TaskModel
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


def _checked(model: TaskModel, scene: Scene,
             assignment: Mapping[str, str]) -> Iterator[tuple[str, bool]]:
    """(constraint id, holds) for every constraint, lazily, in model order."""
    index = _indices(model, scene, assignment)
    config = model.config
    for constraint in model.constraints():
        outside = [g for g in constraint.groups if g not in index]
        if outside:
            raise ModelFileError(f"constraint '{constraint.id}' constrains {outside}, "
                                 "which select no scene object")
        chosen = tuple(index[g] for g in constraint.groups)
        yield constraint.id, constraint.holds(scene, chosen, config)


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
