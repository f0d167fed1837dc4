"""Stage 7: compile a task model and a scene into a CP-SAT problem.

One integer variable per object-selecting group, over scene-object indices
(objects sorted by id). Every learned constraint becomes one CP-SAT
constraint guarded by its own enforcement literal, so that a core of
literals maps straight back to graph elements.

Real numbers never reach the solver. Every predicate (a unary range, a
discrete equality, a linear relation within its tolerance, a spatial
relation) is evaluated in floating point with numpy, as a mask over objects
(unary) or over object pairs; CP-SAT receives only the allowed values
(``x in D``) or allowed pairs, in the flat encoding ``N*x_a + x_b in D``
(``docs/reproduction.md``; measured faster than tables or element
constraints). Groups that must differ get guarded pairwise ``!=`` and, for
propagation, a redundant all-different over each clique of them enforced by
all of that clique's literals.

Two modes. For solving (``full=False``) each variable's domain is already cut
to the objects that pass its unary constraints and pair masks are computed
only between such candidates, which is exact while every literal is true.
For explaining (``full=True``) domains and masks cover every object, so any
subset of constraints can be switched off soundly.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import networkx as nx
import numpy as np
from ortools.sat.python import cp_model

from .errors import SceneError
from .geometry import next_to_matrix, on_matrix
from .records import Scene
from .taskmodel import Constraint, TaskModel

__all__ = ["Guard", "CompiledProblem", "SceneColumns", "scene_columns", "unary_mask",
           "pair_mask", "compile_problem"]


@dataclass(frozen=True, eq=False)
class SceneColumns:
    """A scene's attribute values typed by the model's schema.

    Discrete values become integer codes (-1: missing); continuous values
    floats (NaN: missing).
    """

    scene: Scene
    codes: dict[str, np.ndarray]
    vocabulary: dict[str, dict]
    numbers: dict[str, np.ndarray]

    def code_of(self, attribute: str, value: object) -> int:
        return self.vocabulary[attribute].get((type(value).__name__, value), -2)


def scene_columns(model: TaskModel, scene: Scene) -> SceneColumns:
    """Type the scene's attributes by the model's schema; reject what cannot fit."""
    if scene.frame != model.frame:
        raise SceneError(
            f"scene '{scene.source or '<memory>'}' is in frame '{scene.frame}' but the model "
            f"was learned in frame '{model.frame}'; express the scene in '{model.frame}'")
    codes, vocabulary, numbers = {}, {}, {}
    n = scene.n_objects
    for name, kind in model.attributes.items():
        raw = scene.attributes.get(name, (None,) * n)
        if kind == "discrete":
            table: dict = {}
            column = np.full(n, -1, dtype=np.int64)
            for i, value in enumerate(raw):
                if value is not None:
                    column[i] = table.setdefault((type(value).__name__, value), len(table))
            codes[name], vocabulary[name] = column, table
        else:
            for i, value in enumerate(raw):
                if value is not None and (isinstance(value, bool)
                                          or not isinstance(value, (int, float))):
                    raise SceneError(
                        f"scene '{scene.source or '<memory>'}', object '{scene.object_ids[i]}': "
                        f"attribute '{name}' is {value!r}, but the model learned it as a "
                        "continuous attribute; write a number")
            numbers[name] = np.array([np.nan if v is None else float(v) for v in raw], dtype=float)
    return SceneColumns(scene, codes, vocabulary, numbers)


def unary_mask(columns: SceneColumns, constraint: Constraint) -> np.ndarray:
    """(N,) boolean: which objects satisfy a unary constraint."""
    data, name = constraint.data, constraint.data["attribute"]
    if data["kind"] == "discrete":
        return columns.codes[name] == columns.code_of(name, data["value"])
    values = columns.numbers[name]
    with np.errstate(invalid="ignore"):
        return (values >= data["low"]) & (values <= data["high"])


def pair_mask(columns: SceneColumns, constraint: Constraint, config, rows: np.ndarray,
              cols: np.ndarray) -> np.ndarray:
    """(len(rows), len(cols)) boolean: which object pairs satisfy a pairwise constraint.

    Rows are candidates of the constraint's source group, columns of its target.
    """
    data, scene = constraint.data, columns.scene
    if constraint.kind == "equal":
        code = columns.codes[data["attribute"]]
        a, b = code[rows][:, None], code[cols][None, :]
        return (a == b) & (a >= 0)
    if constraint.kind == "linear":
        values = columns.numbers[data["attribute"]]
        b, a = values[rows][:, None], values[cols][None, :]
        with np.errstate(invalid="ignore"):
            return np.abs(a - (data["slope"] * b + data["intercept"])) <= data["tolerance"]
    geometry = (scene.positions, scene.orientations, scene.extents)
    if data["relation"] == "on":
        return on_matrix(*geometry, rows, cols, tolerance=config.on_top_tolerance)
    if data["relation"] == "has":
        return on_matrix(*geometry, cols, rows, tolerance=config.on_top_tolerance).T
    return next_to_matrix(*geometry, rows, cols, distance=config.next_to_distance,
                          tolerance=config.on_top_tolerance)


@dataclass(frozen=True, eq=False)
class Guard:
    """A compiled constraint: the model element, its literal and its mask."""

    constraint: Constraint
    literal: cp_model.IntVar
    mask: np.ndarray | None  # unary (N,), pairwise (rows, cols) over candidates


@dataclass(frozen=True, eq=False)
class CompiledProblem:
    """A CP-SAT model for one task model and scene."""

    cp_model: cp_model.CpModel
    groups: tuple[str, ...]
    variables: dict[str, cp_model.IntVar]
    guards: tuple[Guard, ...]
    candidates: dict[str, np.ndarray]  # group -> object indices its domain allows
    columns: SceneColumns
    full: bool

    @property
    def n_objects(self) -> int:
        return self.columns.scene.n_objects

    @property
    def literals(self) -> list[cp_model.IntVar]:
        return [guard.literal for guard in self.guards]


def _domain(values: np.ndarray) -> cp_model.Domain:
    """A CP-SAT domain from sorted integers, as runs of consecutive values."""
    values = np.asarray(values, dtype=np.int64)
    if values.size == 0:
        return cp_model.Domain.from_values([])
    breaks = np.flatnonzero(np.diff(values) != 1)
    starts = np.concatenate([[values[0]], values[breaks + 1]])
    ends = np.concatenate([values[breaks], [values[-1]]])
    return cp_model.Domain.from_flat_intervals(np.column_stack([starts, ends]).ravel().tolist())


def _candidates(model: TaskModel, columns: SceneColumns, full: bool) -> dict[str, np.ndarray]:
    n = columns.scene.n_objects
    allowed = {g: np.ones(n, dtype=bool) for g in model.object_groups}
    if not full:
        for constraint in model.constraints():
            if constraint.kind == "unary" and constraint.groups[0] in allowed:
                allowed[constraint.groups[0]] &= unary_mask(columns, constraint)
    return {g: np.flatnonzero(mask) for g, mask in allowed.items()}


def _add_pairwise(problem: cp_model.CpModel, variables, constraint: Constraint, mask: np.ndarray,
                  rows: np.ndarray, cols: np.ndarray, n: int, literal) -> None:
    a, b = (variables[g] for g in constraint.groups)
    ia, ib = np.nonzero(mask)
    allowed = np.sort(rows[ia].astype(np.int64) * n + cols[ib])
    problem.add_linear_expression_in_domain(n * a + b, _domain(allowed)).only_enforce_if(literal)


def compile_problem(model: TaskModel, scene: Scene, *, full: bool = False) -> CompiledProblem:
    """Build the CP-SAT model: variables, guarded constraints, redundant all-different.

    Parameters
    ----------
    full
        ``False`` to solve and enumerate (domains cut to unary candidates),
        ``True`` to explain (every object in every domain and mask).
    """
    columns = scene_columns(model, scene)
    n = scene.n_objects
    candidates = _candidates(model, columns, full)
    problem = cp_model.CpModel()
    groups = tuple(model.object_groups)
    variables = {g: problem.new_int_var_from_domain(_domain(candidates[g]), g) for g in groups}
    guards = []
    for constraint in model.constraints():
        if not set(constraint.groups) <= set(groups):
            continue  # a base-frame group selects no object
        literal = problem.new_bool_var(constraint.id)
        mask = None
        if constraint.kind == "unary":
            mask = unary_mask(columns, constraint)
            var = variables[constraint.groups[0]]
            problem.add_linear_expression_in_domain(var, _domain(np.flatnonzero(mask))
                                                    ).only_enforce_if(literal)
        elif constraint.kind in ("equal", "linear", "relation"):
            rows, cols = (candidates[g] for g in constraint.groups)
            mask = pair_mask(columns, constraint, model.config, rows, cols)
            _add_pairwise(problem, variables, constraint, mask, rows, cols, n, literal)
        elif constraint.kind == "same_object":
            a, b = (variables[g] for g in constraint.groups)
            problem.add(a == b).only_enforce_if(literal)
        else:
            a, b = (variables[g] for g in constraint.groups)
            problem.add(a != b).only_enforce_if(literal)
        guards.append(Guard(constraint, literal, mask))
    _add_all_different(problem, variables, guards)
    return CompiledProblem(problem, groups, variables, tuple(guards), candidates, columns, full)


def _add_all_different(problem: cp_model.CpModel, variables, guards: list[Guard]) -> None:
    distinct = nx.Graph()
    literal_of = {}
    for guard in guards:
        if guard.constraint.kind == "distinct_object":
            a, b = guard.constraint.groups
            distinct.add_edge(a, b)
            literal_of[frozenset((a, b))] = guard.literal
    order = list(variables)
    cliques = sorted((sorted(c, key=order.index) for c in nx.find_cliques(distinct)),
                     key=lambda c: [order.index(g) for g in c])
    for members in cliques:
        if len(members) < 3:
            continue  # a pair is its own != already
        literals = [literal_of[frozenset(p)] for p in combinations(members, 2)]
        problem.add_all_different([variables[g] for g in members]).only_enforce_if(literals)
