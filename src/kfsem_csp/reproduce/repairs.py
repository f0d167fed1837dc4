"""What would make a failed scene work: the fewest changes to the scene's attribute values.

A repair changes some objects' attribute values, each to a value that some object of the
scene or the model already has, so that the scene has a grouping with every learned
constraint kept. CP-SAT finds the repairs with the fewest changes by optimisation, not by
trying edits one at a time: each object's value of each attribute the model constrains is
a variable (its present value, or any candidate value), a group's value is the value of
the object it selects (an element constraint), and every constraint that reads one
attribute allows exactly the values or value pairs its own mask allows on a table of the
candidate values. Constraints on geometry (spatial relations) and identity keep the
objects' poses as they are. Further repairs come fewest changes first, each found after
forbidding the earlier ones' exact changes.

The grouping a repair gives is :func:`~kfsem_csp.solve`'s on the repaired scene, so
applying the repair (:meth:`Repair.applied`) and solving gives exactly that grouping.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from ortools.sat.python import cp_model

from ..deadline import Deadline, TimeLimitReached
from ..model.constraints import Constraint, ObjectConstraint, PairConstraint
from ..model.task_model import TaskModel
from ..records import Scene
from .compiler import compile_problem, selecting_constraints
from .masks import MaskCache
from .results import AttributeChange, Repair, Repairs, SolveStatus
from .scene_typing import SceneColumns
from .search import check_limit, optimum, search
from .solving import solve

__all__ = ["repairs"]

def _reads_an_attribute(constraint: Constraint) -> str | None:
    attribute = getattr(constraint, "attribute", None)
    return attribute if isinstance(attribute, str) and attribute else None


def _candidates(model: TaskModel, scene: Scene, attribute: str) -> list[Any]:
    """Every value an object could be given: the scene's values and the model's."""
    values = {v for v in scene.attributes.get(attribute, ()) if v is not None}
    for c in model.constraints():
        if _reads_an_attribute(c) == attribute:
            for name in ("value", "mean"):
                if hasattr(c, name):
                    values.add(getattr(c, name))
    return sorted(values, key=lambda v: (type(v).__name__, v if not isinstance(v, str) else 0,
                                         str(v)))


def _value_table(columns: SceneColumns, attribute: str, values: list[Any]) -> SceneColumns:
    """Typed columns whose 'objects' are the candidate values (the last one: missing)."""
    if attribute in columns.codes:
        vocabulary = {(type(v).__name__, v): i for i, v in enumerate(values)}
        codes = np.arange(len(values) + 1, dtype=np.int64)
        codes[-1] = -1
        return SceneColumns(columns.scene, {attribute: codes}, {attribute: vocabulary}, {})
    numbers = np.array([*map(float, values), math.nan])
    return SceneColumns(columns.scene, {}, {}, {attribute: numbers})


def repairs(model: TaskModel, scene: Scene, *, limit: int = 1,
            time_limit: float | None = None) -> Repairs:
    """The fewest changes of attribute values that give ``scene`` a grouping.

    Parameters
    ----------
    limit
        How many repairs to find (fewest changes first).
    time_limit
        Seconds for the whole call.

    Returns
    -------
    Repairs
        Each with its changes (object, attribute, value now, value wanted) and the
        grouping the repaired scene then has.
    """
    check_limit(limit)
    deadline = Deadline(time_limit)
    try:
        masks = MaskCache(model, scene)  # is there a grouping as it is? (no explanation needed)
        as_it_is = compile_problem(model, scene, masks=masks, deadline=deadline)
        if search(as_it_is, limit=1, deadline=deadline)[1] is SolveStatus.FEASIBLE:
            return Repairs(SolveStatus.FEASIBLE, needed=False)
        return _find(model, scene, masks, deadline, limit)
    except TimeLimitReached:
        return Repairs(SolveStatus.UNKNOWN, complete=False)


def _find(model: TaskModel, scene: Scene, masks: MaskCache, deadline: Deadline,
          limit: int) -> Repairs:
    constraints = selecting_constraints(model)
    groups = tuple(model.object_groups)
    attributes = sorted({a for c in constraints if (a := _reads_an_attribute(c))})
    pool = _pool(scene, constraints, attributes, len(groups))
    n = pool.size
    cp = cp_model.CpModel()
    x = {g: cp.new_int_var(0, n - 1, g) for g in groups}  # a position in the pool
    values = {a: _candidates(model, scene, a) for a in attributes}
    tables = {a: _value_table(masks.columns, a, values[a]) for a in attributes}
    value_of: dict[tuple[int, str], cp_model.IntVar] = {}
    changed: list[tuple[cp_model.IntVar, int, str, int]] = []
    for a in attributes:
        missing = len(values[a])
        column = scene.attributes.get(a, (None,) * scene.n_objects)
        for o in range(n):
            raw = column[pool[o]]
            now = values[a].index(raw) if raw is not None and raw in values[a] else missing
            value = cp.new_int_var(0, missing, f"{a}[{o}]")
            flag = cp.new_bool_var(f"changed:{a}[{o}]")
            cp.add(value == now).only_enforce_if(flag.Not())
            cp.add(value != missing).only_enforce_if(flag)  # a change sets a real value
            value_of[o, a] = value
            changed.append((flag, o, a, now))
    at = {(g, a): cp.new_int_var(0, len(values[a]), f"{a}@{g}") for g in groups for a in attributes}
    for (g, a), var in at.items():
        cp.add_element(x[g], [value_of[o, a] for o in range(n)], var)
    for c in constraints:
        _encode(cp, c, x, at, tables, masks, model, pool)
    cp.minimize(sum(flag for flag, *_ in changed))
    found: list[Repair] = []
    while len(found) < limit:
        solver = optimum(cp, deadline)
        if solver is None:
            break  # no (further) change of values gives a grouping
        made = [(o, a, now, solver.value(value_of[o, a])) for flag, o, a, now in changed
                if solver.boolean_value(flag)]
        changes = tuple(AttributeChange(scene.object_ids[pool[o]], a,
                                        None if now == len(values[a]) else values[a][now],
                                        values[a][new]) for o, a, now, new in made)
        repaired = Repair(changes, None).applied(scene)
        found.append(Repair(changes, solve(model, repaired)))
        _forbid(cp, [(value_of[o, a], new) for o, a, _, new in made])
    if not found:
        return Repairs(SolveStatus.INFEASIBLE)
    return Repairs(SolveStatus.FEASIBLE, tuple(found))


def _forbid(cp: cp_model.CpModel, made: list[tuple[cp_model.IntVar, int]]) -> None:
    """Not these changes again: at least one of the values must differ."""
    differs = []
    for variable, value in made:
        literal = cp.new_bool_var("")
        cp.add(variable != value).only_enforce_if(literal)
        differs.append(literal)
    cp.add_bool_or(differs)


def _pool(scene: Scene, constraints: list[Constraint], attributes: list[str],
          groups: int) -> np.ndarray:
    """The objects a repair may use and change.

    When no constraint looks at geometry, objects with the same values of every attribute
    the model reads are interchangeable: a repair uses at most one per group of each such
    kind, so the first ``groups`` of each kind (by id) stand for all of them, and the
    fewest changes are the same. Otherwise every object may be needed.
    """
    geometry = [c for c in constraints if _reads_an_attribute(c) is None
                and getattr(c, "searched_for_cores", True)]  # not an identity
    if geometry:
        return np.arange(scene.n_objects)
    columns = [scene.attributes.get(a, (None,) * scene.n_objects) for a in attributes]
    seen: dict[tuple, int] = {}
    keep = []
    for o in range(scene.n_objects):
        kind = tuple((type(column[o]).__name__, column[o]) for column in columns)
        seen[kind] = seen.get(kind, 0) + 1
        if seen[kind] <= groups:
            keep.append(o)
    return np.array(keep, dtype=np.int64)


def _encode(cp: cp_model.CpModel, constraint: Constraint, x: dict, at: dict, tables: dict,
            masks: MaskCache, model: TaskModel, pool: np.ndarray) -> None:
    attribute = _reads_an_attribute(constraint)
    if attribute is not None:  # judged on the candidate values, as the kind's mask says
        table = tables[attribute]
        count = next(iter(table.codes.values() or table.numbers.values())).size
        every = np.arange(count)
        if isinstance(constraint, ObjectConstraint):
            allowed = np.flatnonzero(constraint.object_mask(table))
            cp.add_allowed_assignments([at[constraint.group, attribute]],
                                       [(int(v),) for v in allowed])
            return
        assert isinstance(constraint, PairConstraint)
        ia, ib = np.nonzero(constraint.pair_mask(table, every, every, model.config))
        cp.add_allowed_assignments([at[constraint.source, attribute],
                                    at[constraint.target, attribute]],
                                   list(zip(ia.tolist(), ib.tolist())))
        return
    assert isinstance(constraint, PairConstraint)  # geometry and identity: the poses stay
    ia, ib = np.nonzero(masks.pair(constraint, pool, pool))
    cp.add_allowed_assignments([x[constraint.source], x[constraint.target]],
                               list(zip(ia.tolist(), ib.tolist())))

