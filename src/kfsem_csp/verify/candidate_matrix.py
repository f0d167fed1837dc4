"""The paper's own reproduction: a candidate-object matrix, filtered in numpy.

Section 3.6 and Supplementary Algorithm S1 of Sen et al. (2024): the objects
of a new scene that satisfy each group's unary constraints are that group's
candidates; every combination of candidates is a row of the candidate matrix
(one column per object group, in ``model.object_groups`` order); rows are
then removed by the spatial relations between reference and situational
objects, then by the discrete equalities, then by the linear relations of
continuous attributes. The rows left are the groupings.

This module is a reference for tests, written apart from the CP-SAT
compiler: every pairwise constraint becomes an (n, n) table over scene
objects, and a constraint filters the matrix by indexing its table with two
columns at once. The matrix is built group by group and each constraint is
applied as soon as both of its groups have a column (relations, equalities,
linear relations, identities, in that order at each step), so intermediate
matrices stay small; the result does not depend on that order. Bounds are
inclusive with the one slack of :mod:`kfsem_csp.precision`, and the spatial
relations are :func:`kfsem_csp.geometry.relation_matrix`, as in the compiler
and the checker.

Difference from the published method
------------------------------------
The paper has no identity relations. With ``identity=False`` this is the
method as published: a grouping may use one scene object for two groups
(pick a cube and place it on itself, when the attributes allow it), or give
two groups that were one object in every demonstration different objects
(place two pieces on two different "red areas"). With ``identity=True`` (the
default) the model's ``same_object`` and ``distinct_object`` edges filter the
matrix too, so the result is exactly the groupings of ``docs/model-schema.md``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import KfsemError, ModelFileError
from ..geometry import relation_matrix
from ..model.task_model import Constraint, TaskModel
from ..precision import at_most, within
from ..records import Scene

__all__ = [
    "DEFAULT_MAX_ROWS",
    "candidate_objects",
    "reference_matrix",
    "reference_groupings",
]

#: Largest candidate matrix (rows) built before giving up.
DEFAULT_MAX_ROWS = 2_000_000

#: The order in which pairwise constraints filter the matrix at each step (paper: relations,
#: discrete, continuous; the identities the paper does not have come last).
_STAGES = ("relation", "equal", "linear", "same_object", "distinct_object")
_IDENTITY = ("same_object", "distinct_object")


def _raw(scene: Scene, attribute: str) -> tuple:
    return scene.attributes.get(attribute, (None,) * scene.n_objects)


def _codes(values: Sequence[Any]) -> np.ndarray:
    """One integer per distinct (type, value), -1 for a missing value (or a NaN)."""
    table: dict[tuple[type, Any], int] = {}
    return np.array([-1 if v is None or v != v else table.setdefault((type(v), v), len(table))
                     for v in values], dtype=np.int64)


def _numbers(values: Sequence[Any]) -> np.ndarray:
    """Real numbers as floats; NaN for a missing value, a bool or a non-number."""
    return np.array([float(v) if isinstance(v, numbers.Real)
                     and not isinstance(v, (bool, np.bool_)) else math.nan
                     for v in values], dtype=float)


def _unary_mask(scene: Scene, data: Mapping[str, Any]) -> np.ndarray:
    """(n,) boolean: which scene objects satisfy one unary constraint."""
    values = _raw(scene, data["attribute"])
    if data["kind"] == "discrete":
        codes = _codes([data["value"], *values])
        return codes[1:] == codes[0]
    if data["kind"] == "continuous":
        x = _numbers(values)
        return within(x, data["low"], data["high"])
    raise ModelFileError(f"unary constraint on '{data['attribute']}' has kind {data['kind']!r}")


def candidate_objects(model: TaskModel, scene: Scene) -> dict[str, np.ndarray]:
    """Per object group, the indices of the scene objects meeting its unary constraints."""
    masks = {g: np.ones(scene.n_objects, dtype=bool) for g in model.object_groups}
    for constraint in model.constraints():
        if constraint.kind != "unary":
            continue
        group = constraint.groups[0]
        if group not in masks:
            raise ModelFileError(f"constraint '{constraint.id}' constrains '{group}', "
                                 "which selects no scene object")
        masks[group] &= _unary_mask(scene, constraint.data)
    return {g: np.flatnonzero(mask) for g, mask in masks.items()}


def _relation_table(model: TaskModel, scene: Scene, relation: str) -> np.ndarray:
    """(n, n) boolean over every object pair, from geometry's one relation dispatch."""
    every = np.arange(scene.n_objects)
    return relation_matrix(relation, scene.positions, scene.orientations, scene.extents,
                           every, every, model.config)


def _pair_table(model: TaskModel, scene: Scene, constraint: Constraint) -> np.ndarray:
    """(n, n) boolean: does the constraint hold with its source on object i, target on j?"""
    kind, data = constraint.kind, constraint.data
    if kind == "relation":
        return _relation_table(model, scene, data["relation"])
    if kind == "equal":
        codes = _codes(_raw(scene, data["attribute"]))
        return (codes[:, None] == codes[None, :]) & (codes >= 0)[:, None]
    if kind == "linear":
        x = _numbers(_raw(scene, data["attribute"]))
        b, a = x[:, None], x[None, :]  # source: independent b, target: dependent a
        with np.errstate(invalid="ignore"):  # a missing value (NaN) passes nothing
            residual = np.abs(a - (data["slope"] * b + data["intercept"]))
        return at_most(residual, data["tolerance"])
    same = np.eye(scene.n_objects, dtype=bool)
    if kind in _IDENTITY:
        return same if kind == "same_object" else ~same
    raise ModelFileError(f"constraint '{constraint.id}' has unknown kind {kind!r}")


def _schedule(model: TaskModel, *, identity: bool) -> list[list[Constraint]]:
    """Pairwise constraints per step: applied once both of their groups have a column."""
    columns = {g: k for k, g in enumerate(model.object_groups)}
    steps: list[list[Constraint]] = [[] for _ in columns]
    for constraint in model.constraints():
        if constraint.kind == "unary" or (not identity and constraint.kind in _IDENTITY):
            continue
        outside = [g for g in constraint.groups if g not in columns]
        if outside:
            raise ModelFileError(f"constraint '{constraint.id}' constrains {outside}, "
                                 "which select no scene object")
        steps[max(columns[g] for g in constraint.groups)].append(constraint)
    rank = {kind: k for k, kind in enumerate(_STAGES)}
    return [sorted(step, key=lambda c: rank.get(c.kind, len(rank))) for step in steps]


def _extend(rows: np.ndarray, candidates: np.ndarray, group: str, max_rows: int) -> np.ndarray:
    """Every row combined with every candidate of the next group (a new last column)."""
    size = rows.shape[0] * candidates.size
    if size > max_rows:
        raise KfsemError(
            f"the candidate matrix would have {size} rows when group '{group}' is added "
            f"({rows.shape[0]} rows so far x {candidates.size} candidates), more than "
            f"max_rows={max_rows}; the reference enumeration is meant for small scenes: "
            "pass a larger max_rows or use the CP-SAT solver")
    return np.column_stack([np.repeat(rows, candidates.size, axis=0),
                            np.tile(candidates, rows.shape[0])]).astype(np.int64)


def reference_matrix(model: TaskModel, scene: Scene, *, identity: bool = True,
                     max_rows: int = DEFAULT_MAX_ROWS) -> np.ndarray:
    """The filtered candidate-object matrix: one row of object indices per grouping.

    Columns follow ``model.object_groups``; rows are sorted lexicographically.
    See :func:`reference_groupings` for the parameters.
    """
    columns = {g: k for k, g in enumerate(model.object_groups)}
    candidates = candidate_objects(model, scene)
    rows = np.zeros((1, 0), dtype=np.int64)
    for group, step in zip(columns, _schedule(model, identity=identity)):
        rows = _extend(rows, candidates[group], group, max_rows)
        for constraint in step:
            source, target = (columns[g] for g in constraint.groups)
            table = _pair_table(model, scene, constraint)
            rows = rows[table[rows[:, source], rows[:, target]]]
        if rows.shape[0] == 0:
            return np.zeros((0, len(columns)), dtype=np.int64)
    order = np.lexsort(rows.T[::-1]) if rows.shape[1] else np.arange(rows.shape[0])
    return rows[order]


def reference_groupings(model: TaskModel, scene: Scene, *, identity: bool = True,
                        max_rows: int = DEFAULT_MAX_ROWS) -> list[dict[str, str]]:
    """Every grouping of a scene, by the paper's candidate-matrix method.

    Parameters
    ----------
    model
        A learned task model.
    scene
        The scene to reproduce the task in.
    identity
        Also apply the ``same_object`` / ``distinct_object`` edges (default).
        ``False`` gives the method as published, which has no identity
        relations (see the module docstring).
    max_rows
        Largest candidate matrix built at any step before giving up.

    Returns
    -------
    list of dict
        Group -> scene object id, one per grouping, in lexicographic order of
        the object indices (columns in ``model.object_groups`` order). A model
        with no object group has one, empty, grouping.

    Raises
    ------
    KfsemError
        When the matrix would exceed ``max_rows`` rows at some step.
    """
    groups = model.object_groups
    matrix = reference_matrix(model, scene, identity=identity, max_rows=max_rows)
    return [{g: scene.object_ids[int(k)] for g, k in zip(groups, row)} for row in matrix]
