"""The cheapest grouping: a compiled problem with a cost, minimised by CP-SAT.

A group's own cost is an element constraint over the scene's objects; a cost between two
groups (a leg of travel) is a table over the object pairs the two groups may still take
together, the pairs every compiled constraint between them allows. The optimum is proven
by a depth-first branch and bound in the documented order (groups in model order, objects
in id order), each grouping found cheaper than the last, so that the optimum found is the
lexicographically first of several equally cheap groupings, on every machine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..deadline import Deadline, TimeLimitReached
from ..errors import ProblemTooLargeError
from ..results import SolveStatus
from .encoding import CompiledProblem
from .objectives import CostTable
from .search import load_cp_sat, optimum, search, search_copy

if TYPE_CHECKING:
    from ortools.sat.python import cp_model

__all__ = ["add_cost", "cheapest", "MAX_COST_PAIRS"]

#: Most object pairs one cost between two groups may hand to the solver.
MAX_COST_PAIRS = 5_000_000


def _pairs_allowed(problem: CompiledProblem, source: str, target: str
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Object index pairs (a, b) source and target may take together, by source then target:
    those their relation allows (every pair of candidates, when none links them)."""
    rows, cols = problem.candidates[source], problem.candidates[target]
    relation = next((r for r in problem.relations
                     if r.has_pair_set and set(r.groups) == {source, target}), None)
    forward = relation is None or relation.source == source
    if relation is None:
        fewest = rows.size * cols.size
    else:
        pairs = problem.pair_sets[relation.id]
        fewest = pairs.count(rows, cols) if forward else pairs.count(cols, rows)
    if fewest > MAX_COST_PAIRS:
        raise ProblemTooLargeError(
            f"the cost between {source} and {target} would need {fewest:,} object pairs "
            f"(more than {MAX_COST_PAIRS:,}); crop the scene to the objects the robot can "
            "reach, or pin or exclude objects")
    if relation is None:
        return np.repeat(rows, cols.size), np.tile(cols, rows.size)
    a, b = pairs.pairs(rows, cols) if forward else pairs.pairs(cols, rows)[::-1]
    order = np.lexsort((b, a))
    return a[order], b[order]


def add_cost(cp: cp_model.CpModel, variables: dict[str, cp_model.IntVar],
             problem: CompiledProblem, table: CostTable, name: str = "",
             bound: int | None = None) -> tuple[cp_model.LinearExpr, list[cp_model.IntVar]]:
    """The grouping's cost in ``cp`` (over ``variables``, the groups' copies there), and
    the cost variables it sums.

    ``bound``: the cost of a grouping known to exist. An object, or a pair of objects, whose
    own cost plus the least every other term can cost exceeds it is in no grouping that
    costs as little, so it is left out (the tables shrink; the optimum stays).
    """
    from ortools.sat.python import cp_model

    unary = {g: (c, c[problem.candidates[g]]) for g, c in table.unary.items()
             if problem.candidates[g].size}
    pairs = []
    for pair in table.pairs:
        a, b = _pairs_allowed(problem, pair.source, pair.target)
        if a.size:
            pairs.append((pair, a, b, pair.between(a, b)))
    least = table.constant + sum(int(v.min()) for _, v in unary.values()) \
        + sum(int(c.min()) for *_, c in pairs)
    terms: list[cp_model.IntVar] = []
    for group, (costs, values) in unary.items():
        if bound is not None:
            keep = problem.candidates[group][values + (least - int(values.min())) <= bound]
            cp.add_allowed_assignments([variables[group]], [(int(o),) for o in keep])
        cost = cp.new_int_var(int(values.min()), int(values.max()), f"{name}cost:{group}")
        cp.add_element(variables[group], costs.tolist(), cost)
        terms.append(cost)
    for pair, a, b, costs in pairs:
        if bound is not None:
            keep = costs + (least - int(costs.min())) <= bound
            a, b, costs = a[keep], b[keep], costs[keep]
        cost = cp.new_int_var(int(costs.min()), int(costs.max()),
                              f"{name}cost:{pair.source}-{pair.target}")
        cp.add_allowed_assignments([variables[pair.source], variables[pair.target], cost],
                                   np.column_stack([a, b, costs]).tolist())
        terms.append(cost)
    return cp_model.LinearExpr.sum(terms) + table.constant, terms


def cheapest(problem: CompiledProblem, table: CostTable, deadline: Deadline | None
             ) -> tuple[np.ndarray, SolveStatus, int | None]:
    """The first (lexicographic) of the cheapest groupings, its status and its cost.

    Raises
    ------
    TimeLimitReached
        When the deadline comes before the optimum is proven.
    """
    width = len(problem.groups)
    if any(problem.candidates[g].size == 0 for g in problem.groups):
        return np.zeros((0, width), dtype=np.int64), SolveStatus.INFEASIBLE, None
    first, status = search(problem, limit=1, deadline=deadline)  # the first grouping's cost
    if status is not SolveStatus.FEASIBLE:                        # bounds the optimum's
        if status is SolveStatus.UNKNOWN:
            raise TimeLimitReached
        return np.zeros((0, width), dtype=np.int64), SolveStatus.INFEASIBLE, None
    load_cp_sat(deadline)
    # Depth first in the documented order (search_copy's strategy), each grouping found
    # cheaper than the last: the last one found, the optimum, is the lexicographically
    # first of the cheapest.
    cp, variables = search_copy(problem)
    total, costs = add_cost(cp, variables, problem, table, bound=int(table.of(first)[0]))
    cp.minimize(total)
    solver = optimum(cp, deadline, own_strategy=True)
    if solver is None:
        return np.zeros((0, width), dtype=np.int64), SolveStatus.INFEASIBLE, None
    row = [solver.value(variables[g]) for g in problem.groups]
    return np.array([row], dtype=np.int64), SolveStatus.FEASIBLE, round(solver.objective_value)
