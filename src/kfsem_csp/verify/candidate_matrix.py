"""The paper's own reproduction: a candidate-object matrix, filtered in numpy.

Section 3.6 and Supplementary Algorithm S1 of Sen et al. (2024): the objects
of a new scene that satisfy each group's unary constraints are that group's
candidates; every combination of candidates is a row of the candidate matrix
(one column per object group, in ``model.object_groups`` order); rows are
then removed by the spatial relations between reference and situational
objects, then by the discrete equalities, then by the linear relations of
continuous attributes. The rows left are the groupings.

This module is a reference for tests, written apart from the CP-SAT search:
every pair constraint becomes an (n, n) table over scene objects (its kind's
mask over every object pair), and a constraint filters the matrix by indexing
its table with two columns at once. The matrix is built group by group and each
constraint is applied as soon as both of its groups have a column (in the order
of its kind's ``matrix_stage`` at each step: relations, equalities, linear
relations, identities), so intermediate matrices stay small; the result does
not depend on that order. Unlike the solver, it reads a continuous attribute
that is not a number as missing (the object is no candidate) rather than
refusing the scene, as the paper's filter would.

Difference from the published method
------------------------------------
The paper has no identity relations. With ``identity=False`` this is the
method as published: kinds the paper does not have (``in_paper`` false, the
``same_object`` and ``distinct_object`` edges) are left out, so a grouping may
use one scene object for two groups (pick a cube and place it on itself, when
the attributes allow it), or give two groups that were one object in every
demonstration different objects (place two pieces on two different "red
areas"). With ``identity=True`` (the default) every constraint filters the
matrix, so the result is exactly the groupings of ``docs/model-schema.md``.
"""

from __future__ import annotations

import numpy as np

from ..errors import KfsemError, ModelFileError
from ..model.constraints import ObjectConstraint, PairConstraint
from ..model.task_model import TaskModel
from ..records import Scene
from ..reproduce.scene_typing import SceneColumns, scene_columns

__all__ = [
    "DEFAULT_MAX_ROWS",
    "candidate_objects",
    "reference_matrix",
    "reference_groupings",
]

#: Largest candidate matrix (rows) built before giving up.
DEFAULT_MAX_ROWS = 2_000_000
#: The paper's filter order of a pair constraint's kind, by tag (relations, discrete,
#: continuous, then the identities); a kind not listed is filtered first.
MATRIX_STAGES = {"relation": 0, "equal": 1, "linear": 2, "order": 2, "same_object": 3,
                 "distinct_object": 4}
#: The kinds the paper's method does not have, which the matrix leaves out unless asked.
NOT_IN_PAPER = frozenset({"order", "same_object", "distinct_object"})


def _outside(model: TaskModel, groups: tuple[str, ...], constraint_id: str) -> None:
    outside = [g for g in groups if g not in model.object_groups]
    if outside:
        raise ModelFileError(f"constraint '{constraint_id}' constrains {outside}, "
                             "which select no scene object")


def _candidates(model: TaskModel, columns: SceneColumns) -> dict[str, np.ndarray]:
    masks = {g: np.ones(columns.scene.n_objects, dtype=bool) for g in model.object_groups}
    for constraint in model.constraints():
        if isinstance(constraint, ObjectConstraint):
            _outside(model, constraint.groups, constraint.id)
            masks[constraint.group] &= constraint.object_mask(columns)
    return {g: np.flatnonzero(mask) for g, mask in masks.items()}


def candidate_objects(model: TaskModel, scene: Scene) -> dict[str, np.ndarray]:
    """Per object group, the indices of the scene objects meeting its unary constraints."""
    return _candidates(model, scene_columns(model, scene, strict=False))


def _schedule(model: TaskModel, *, identity: bool) -> list[list[PairConstraint]]:
    """Pair constraints per step: applied once both of their groups have a column."""
    columns = {g: k for k, g in enumerate(model.object_groups)}
    steps: list[list[PairConstraint]] = [[] for _ in columns]
    for constraint in model.constraints():
        if not isinstance(constraint, PairConstraint) or not (
                identity or constraint.tag not in NOT_IN_PAPER):
            continue
        _outside(model, constraint.groups, constraint.id)
        steps[max(columns[g] for g in constraint.groups)].append(constraint)
    return [sorted(step, key=lambda c: MATRIX_STAGES.get(c.tag, 0)) for step in steps]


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
    typed = scene_columns(model, scene, strict=False)
    columns = {g: k for k, g in enumerate(model.object_groups)}
    candidates = _candidates(model, typed)
    every = np.arange(scene.n_objects)
    rows = np.zeros((1, 0), dtype=np.int64)
    for group, step in zip(columns, _schedule(model, identity=identity)):
        rows = _extend(rows, candidates[group], group, max_rows)
        for constraint in step:
            source, target = (columns[g] for g in constraint.groups)
            table = constraint.pair_mask(typed, every, every, model.config)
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
        Also apply the kinds the paper does not have (the ``same_object`` /
        ``distinct_object`` edges; default). ``False`` gives the method as
        published (see the module docstring).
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
