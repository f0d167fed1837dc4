"""Repeat the task until nothing is left: the most repetitions one scene allows.

One CP-SAT packing model. When the scene has at most :data:`MAX_PACKED_GROUPINGS`
groupings, they are enumerated and packed: one Boolean per grouping, at most one grouping
per consumed object (a set packing, whose LP relaxation CP-SAT bounds well). Where each
grouping consumes one object, or one of each of two sets of objects, that packing is a
bipartite matching: past :data:`MATCHED_FROM` groupings, with no objective and no
``max_repetitions`` below the most, it is solved as one (scipy's sparse assignment), not
by CP-SAT, with the same number of repetitions and the same sum of positions (a session
with ``engine="cp-sat"`` packs them with CP-SAT still). Beyond that,
the compiled task is copied once per possible repetition, each copy switched on by its own
literal (every guard of the copy equals it), the copies' consumed objects kept apart (an
all-different over those that differ within a repetition, pairwise otherwise), and the
number of copies switched on is maximised, starting from a greedy plan (each repetition
the first grouping of the objects left), which is also what a time limit, or a scene of
more than :data:`MAX_PACKED_COPIES` possible repetitions, returns. Objects are consumed or
shared by group:

* a group is **shared** when the task reuses its object anyway, so that more repetitions
  may use it too: a group that is the same object as another group of the task (sorting's
  red area, released onto three times) or a situational group (context the task leaves
  where it is, such as the box the fruit is taken from), unless it is also moved;
* every other group **consumes** its object: an object that is grasped (moved), or that a
  release puts something on once (stacking's cylinder, serving's plate), is used by one
  repetition only, in any role.

Repetitions are listed in execution order: by the id of the object their first consuming
group takes (this also breaks the copies' symmetry). With an objective each repetition's
cost is counted on its own (the hand starts from ``Travel.start`` for each) and the total
is minimised among the plans with the most repetitions. Packing groupings, ties are broken
by the groupings' positions in the documented order (the smallest sum wins); plans of
equal sum, by the solver's (deterministic) choice, CP-SAT's or the assignment's, which may
differ; packing copies, by the solver's (deterministic) choice.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection
from typing import TYPE_CHECKING

import numpy as np

from ..deadline import Deadline, TimeLimitReached
from ..errors import KfsemError
from ..model.task_model import TaskModel
from ..records import Scene
from ..results import RepetitionPlan, SolveStatus, TargetMaker
from .compiler import selecting_constraints
from .encoding import CompiledProblem, encode
from .masks import MaskCache
from .objectives import CostTable, Objective, cost_table
from .optimizing import add_cost
from .propagation_search import Undecided, first_grouping
from .rules import Rules
from .search import CP_SAT, check_limit, load_cp_sat, new_solver, optimum, run_solver, search

if TYPE_CHECKING:  # ortools only when the packing runs CP-SAT
    from ortools.sat.python import cp_model

    from .session import Reproduction

__all__ = ["plan_repetitions", "shared_groups", "MAX_PACKED_GROUPINGS", "MAX_PACKED_COPIES",
           "MATCHED_FROM"]

#: Up to this many groupings, the plan packs the groupings themselves (one Boolean each);
#: beyond, it packs copies of the task's variables.
MAX_PACKED_GROUPINGS = 200_000
#: Beyond this many listed groupings, a packing that is a bipartite matching (see
#: :func:`_matched`) is solved as one (LAPJV, milliseconds) instead of by CP-SAT (2.8 s
#: for 10,000 groupings of 100 red cubes and 100 red cylinders); up to it CP-SAT keeps
#: choosing among equally good plans as it always has, and the plans stay what they were.
MATCHED_FROM = 100
#: Beyond, at most this many copies of the task are packed; a scene that could hold more
#: repetitions gets the greedy plan, proven the most only when consumed objects allow no
#: more (a model of thousands of copies would not fit in memory).
MAX_PACKED_COPIES = 64
#: Dead ends a greedy repetition's numpy search may meet before CP-SAT is asked instead:
#: more than a single solve's, since at 10,000 objects one CP-SAT search costs about a
#: second and a dead end about a millisecond.
GREEDY_DEAD_ENDS = 1024
#: Listed groupings the greedy plan looks through at once (numpy over the block, Python
#: per repetition taken: 0.45 s for 25,000 groupings one by one before).
FIT_CHUNK = 1024
#: Seconds a greedy plan keeps free before the deadline for each repetition it has, to
#: build their Solutions in (measured about 50 us each: 1.5 s for 28,000 repetitions).
SOLUTION_SECONDS = 1e-4


def shared_groups(model: TaskModel) -> tuple[str, ...]:
    """The groups whose objects several repetitions may use (see the module doc)."""
    groups = model.object_groups
    moved = {g for g in groups if model.group(g).action == "grasp"}
    shared = []
    for component in model.one_object(groups):
        if component & moved:
            continue
        for g in component:
            if len(component) > 1 or model.group(g).role == "situational":
                shared.append(g)
    return tuple(g for g in groups if g in shared)


def plan_repetitions(model: TaskModel, scene: Scene, *, max_repetitions: int | None = None,
                     objective: Objective | None = None, rules: Rules | None = None,
                     shared: Collection[str] | None = None,
                     time_limit: float | None = None, engine: str = "auto") -> RepetitionPlan:
    """The largest number of repetitions of the task in ``scene``, in execution order.

    Parameters
    ----------
    max_repetitions
        At most this many (default: as many as the scene allows).
    objective
        Among the plans with the most repetitions, the one of least total cost
        (as for :func:`~kfsem_csp.solve`; each repetition costed on its own).
    rules
        Operator rules, as for :func:`~kfsem_csp.solve`, for every repetition.
    shared
        The groups whose objects repetitions may share (default: :func:`shared_groups`).
    time_limit
        Seconds for the whole call; when it runs out, the best plan found so far (at
        least the greedy one, once a grouping is found) is returned with status
        ``UNKNOWN`` and ``optimal`` false.
    engine
        What lists the groupings and searches the greedy plan (:func:`~kfsem_csp.solve`);
        with ``"cp-sat"`` CP-SAT also packs a plan that a matching would.

    Returns
    -------
    RepetitionPlan
        Each repetition a :class:`Solution` (its grouping and targets, and its
        ``cost`` under ``objective``). Past :data:`MAX_PACKED_GROUPINGS` groupings a
        scene that could hold more than :data:`MAX_PACKED_COPIES` repetitions gets the
        greedy plan, ``optimal`` only when consumed objects allow no more.
    """
    from .session import Reproduction

    return Reproduction(model, scene, rules=rules, engine=engine).plan_repetitions(
        max_repetitions=max_repetitions, objective=objective, shared=shared,
        time_limit=time_limit)


def plan_in(session: Reproduction, max_repetitions: int | None, objective: Objective | None,
            shared: Collection[str] | None) -> RepetitionPlan:
    """:meth:`Reproduction.plan_repetitions
    <kfsem_csp.reproduce.session.Reproduction.plan_repetitions>`."""
    check_limit(max_repetitions)
    deadline, model, scene = session.deadline, session.model, session.scene
    groups = tuple(model.object_groups)
    shared = _checked(shared_groups(model) if shared is None else shared, groups)
    consumed = [g for g in groups if g not in shared]
    if not consumed:
        raise KfsemError("every group of the task may share its object, so it could be "
                         "repeated without end; give shared= without at least one group")
    greedy: list[list[int]] = []  # the plan a time limit falls back on
    table = None
    try:
        table = None if objective is None else deadline.within(
            lambda: cost_table(model, scene, objective))
        masks = session.masks()
        problem = session.problem()
        # One search both tells whether there is a grouping and lists them for packing.
        rows, status = search(problem, limit=MAX_PACKED_GROUPINGS + 1, deadline=deadline,
                              engine=session.engine)
        if status is SolveStatus.UNKNOWN:
            raise TimeLimitReached
        if status is SolveStatus.INFEASIBLE:  # not even one (solve says why)
            return RepetitionPlan(status, shared=shared, optimal=True)
        bound = _most(problem, model, consumed)
        if max_repetitions is not None:
            bound = min(bound, max_repetitions)
        most = _most_by_values(problem, consumed, bound)  # no plan has more
        listed = len(rows) <= MAX_PACKED_GROUPINGS
        if listed and session.engine != CP_SAT:  # (engine="cp-sat": CP-SAT packs them)
            matched = _matched(problem, rows, model, table, consumed, shared, bound)
            if matched is not None:  # the packing's own optimum, without CP-SAT
                return _plan(model, scene, matched, table, shared, SolveStatus.FEASIBLE, True)
        greedy = _greedy(problem, rows, masks, consumed, shared, most, deadline)
        deadline.check()
        # As many as consumed objects allow: proven. Packing listed groupings would pick
        # another plan of as many only for ties in its order, none with one repetition.
        if len(greedy) == most and table is None and (most == 1 or not listed):
            return _plan(model, scene, greedy, table, shared, SolveStatus.FEASIBLE, True)
        if _building_time_only(deadline, len(greedy)):
            raise TimeLimitReached  # the greedy plan stopped to leave time to build it
        if listed:  # (its model as measured: with the bound of candidates alone)
            return _pack_groupings(model, scene, problem, rows, table, consumed, shared, bound,
                                   deadline)
        if most > MAX_PACKED_COPIES:  # too many copies of the task to pack: unproven
            return _plan(model, scene, greedy, table, shared, SolveStatus.FEASIBLE, False)
        return _pack(model, scene, problem, masks, table, consumed, shared, most, greedy,
                     deadline)
    except TimeLimitReached:
        return _plan(model, scene, greedy, table, shared, SolveStatus.UNKNOWN, False)


def _plan(model: TaskModel, scene: Scene, rows: list[list[int]], table: CostTable | None,
          shared: tuple[str, ...], status: SolveStatus, optimal: bool) -> RepetitionPlan:
    """A plan of the given groupings, in execution order as given."""
    maker = TargetMaker(model, scene)
    array = np.array(rows, dtype=np.int64).reshape(len(rows), len(model.object_groups))
    maker.prepare(array)
    costs = None if table is None else [table.metres(int(c)) for c in table.of(array)]
    repetitions = tuple(maker.solutions_of_rows(array, costs=costs))
    total = None if costs is None else sum(costs)
    return RepetitionPlan(status, repetitions, shared, optimal, total)


def _checked(shared: Collection[str], groups: tuple[str, ...]) -> tuple[str, ...]:
    if isinstance(shared, str):
        shared = [shared]
    unknown = [g for g in shared if g not in groups]
    if unknown:
        raise KfsemError(f"shared names {unknown}, which select no object of the task; "
                         f"choose among {list(groups)}")
    return tuple(g for g in groups if g in set(shared))


def _most(problem: CompiledProblem, model: TaskModel, consumed: list[str]) -> int:
    """An upper bound on the repetitions: consumed objects run out."""
    classes = model.one_object(consumed)
    pool = np.unique(np.concatenate([problem.candidates[g] for g in consumed]))
    fewest = min(int(problem.candidates[g].size) for g in consumed)
    return max(1, min(fewest, int(pool.size) // len(classes)))


def _most_by_values(problem: CompiledProblem, consumed: list[str], bound: int) -> int:
    """``bound``, tightened by the equalities between consumed groups: each repetition
    takes objects of its own for them, so a value's repetitions need one object of that
    value in each of the two groups."""
    for c in problem.constraints:
        attribute = c.equal_values_of()
        if attribute is not None and set(c.groups) <= set(consumed):
            codes = problem.columns.codes[attribute]
            a, b = (codes[problem.candidates[g]] for g in c.groups)
            a, b = a[a >= 0], b[b >= 0]  # an object with no value equals none
            size = int(max(a.max(initial=-1), b.max(initial=-1))) + 1
            bound = min(bound, int(np.minimum(np.bincount(a, minlength=size),
                                              np.bincount(b, minlength=size)).sum()))
    return max(1, bound)


def _matched(problem: CompiledProblem, rows: np.ndarray, model: TaskModel,
             table: CostTable | None, consumed: list[str], shared: tuple[str, ...],
             bound: int) -> list[list[int]] | None:
    """:func:`_pack_groupings`' plan as a bipartite matching, or None where it is not one.

    When each grouping consumes one object, or two that lie on two sides no object is on
    both of, and no shared role takes a consumed object, the set packing is a matching
    between the two sides (one side the groupings themselves for one object), and its
    optimum (most repetitions, then the smallest sum of positions) a minimum-weight one:
    LAPJV on the listed groupings (scipy's sparse assignment) instead of CP-SAT.
    A cost table, or a ``bound`` below the largest matching, is left to CP-SAT.
    """
    if table is not None or len(rows) <= MATCHED_FROM:
        return None
    owners = [problem.groups.index(g) for g in model.one_per_object(consumed)]
    if len(owners) > 2:
        return None  # a set packing of three sets or more: no matching
    columns = [problem.groups.index(g) for g in consumed]
    left = rows[:, owners[0]]
    right = rows[:, owners[1]] if len(owners) == 2 else np.arange(len(rows))
    if len(owners) == 2 and np.isin(left, right).any():
        return None  # an object on both sides: a general matching, left to CP-SAT
    taken = rows[:, columns]
    one = (taken == left[:, None]) if len(owners) == 1 else (
        (taken == left[:, None]) | (taken == right[:, None]))
    if not one.all():
        return None  # a consumed group on an object of its own: not one per owner
    used = np.unique(taken)
    if np.isin(rows[:, [problem.groups.index(g) for g in shared]], used).any():
        return None  # a shared role on a consumed object: not a matching
    # Dense numbering of each side's objects, a dummy partner per left object so that a
    # full matching always exists, dearer than any real edges: the fewest dummies first
    # (most repetitions), then the smallest sum of positions. Weights are whole numbers
    # far below 2**53, so exact in floating point; none is zero (a zero is no edge).
    a, ia = np.unique(left, return_inverse=True)
    b, ib = np.unique(right, return_inverse=True)
    # Groupings that differ in shared roles only consume the same pair: the first counts.
    pairs, first = np.unique(ia * b.size + ib, return_index=True)
    ia, ib = ia[first], ib[first]
    dummy = float(len(rows)) * a.size + 1
    if dummy * a.size >= 2.0 ** 52:
        return None
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import min_weight_full_bipartite_matching

    graph = csr_matrix((np.concatenate([first + 1.0, np.full(a.size, dummy)]),
                        (np.concatenate([ia, np.arange(a.size)]),
                         np.concatenate([ib, b.size + np.arange(a.size)]))),
                       shape=(a.size, b.size + a.size))
    matched, partner = min_weight_full_bipartite_matching(graph)
    real = partner < b.size
    picked = first[np.searchsorted(pairs, matched[real] * b.size + partner[real])]
    if picked.size > bound:
        return None  # max_repetitions below the largest matching: CP-SAT counts them
    order = np.argsort(rows[picked, problem.groups.index(consumed[0])], kind="stable")
    return rows[picked[order]].tolist()


def _pack_groupings(model: TaskModel, scene: Scene, problem: CompiledProblem, rows: np.ndarray,
                    table: CostTable | None, consumed: list[str], shared: tuple[str, ...],
                    bound: int, deadline: Deadline) -> RepetitionPlan:
    """Set packing over every grouping: one Boolean each, one use per consumed object."""
    groups = problem.groups
    mine = [sorted({int(row[groups.index(g)]) for g in consumed}) for row in rows]
    consuming: dict[int, list[int]] = {}
    for k, objects in enumerate(mine):
        for o in objects:
            consuming.setdefault(o, []).append(k)
    load_cp_sat(deadline)
    from ortools.sat.python import cp_model

    cp = cp_model.CpModel()
    chosen = [cp.new_bool_var(f"grouping {k}") for k in range(len(rows))]
    for users in consuming.values():
        cp.add_at_most_one(chosen[k] for k in users)
    for k, row in enumerate(rows):  # a shared role may not take another's consumed object
        for o in {int(row[groups.index(g)]) for g in shared} - set(mine[k]):
            others = [chosen[j] for j in consuming.get(o, ()) if j != k]
            if others:
                cp.add(sum(others) + chosen[k] <= 1)
    cp.add(sum(chosen) <= bound)
    costs = table.of(rows) if table is not None else np.zeros(len(rows), dtype=np.int64)
    # Most repetitions, then least cost, then the groupings earliest in the documented order.
    positions = int(len(rows)) * bound + 1
    spread = (int(np.abs(costs).max(initial=0)) * bound + 1) * positions
    cp.maximize(sum(chosen) * spread * 2 - sum(int(c) * positions * x
                                               for c, x in zip(costs, chosen) if c)
                - sum(k * x for k, x in enumerate(chosen)))
    solver = optimum(cp, deadline)
    if solver is None:  # cannot happen: one grouping alone is a packing
        raise RuntimeError("no repetition plan although a grouping exists; please report this")
    picked = [k for k in range(len(rows)) if solver.boolean_value(chosen[k])]
    picked.sort(key=lambda k: int(rows[k][groups.index(consumed[0])]))
    return _plan(model, scene, [rows[k].tolist() for k in picked], table, shared,
                 SolveStatus.FEASIBLE, True)


def _pack(model: TaskModel, scene: Scene, problem: CompiledProblem, masks: MaskCache,
          table: CostTable | None, consumed: list[str], shared: tuple[str, ...], bound: int,
          greedy: list[list[int]], deadline: Deadline) -> RepetitionPlan:
    """Copies of the task, one per possible repetition, packed from the greedy plan."""
    load_cp_sat(deadline)
    from ortools.sat.python import cp_model

    cp = cp_model.CpModel()
    constraints = selecting_constraints(model)
    groups = problem.groups
    copies: list[CompiledProblem] = []
    active = [cp.new_bool_var(f"repetition {r + 1}") for r in range(bound)]
    costs = []
    for r in range(bound):
        copy = encode(groups, constraints, problem.candidates, masks, deadline,
                      into=cp, prefix=f"r{r + 1}/")
        for literal in copy.literals:
            cp.add(literal == active[r])
        copies.append(copy)
        if table is not None:
            cost, _ = add_cost(cp, copy.variables, problem, table, name=f"r{r + 1}/")
            paid = cp.new_int_var(min(0, _lowest(table, problem)), _highest(table, problem),
                                  f"r{r + 1}/paid")
            cp.add(paid == cost).only_enforce_if(active[r])
            cp.add(paid == 0).only_enforce_if(active[r].Not())
            costs.append(paid)
    for r in range(1, bound):  # repetitions in order, by their first consumed object
        cp.add_implication(active[r], active[r - 1])
        cp.add(copies[r - 1].variables[consumed[0]] < copies[r].variables[consumed[0]]
               ).only_enforce_if(active[r])
    # A consumed object is used by one repetition only: one all-different over every
    # repetition's consumed objects (an inactive one takes a value of its own instead),
    # and no shared group of another repetition may take one.
    owners = model.one_per_object(consumed)
    apart = {frozenset(c.groups) for c in model.constraints() if c.identity == "distinct"}
    clique: list[str] = []  # consumed groups that are different objects in one repetition
    for g in owners:
        if all(frozenset((g, h)) in apart for h in clique):
            clique.append(g)
    rest = [g for g in owners if g not in clique]  # may share an object within a repetition
    taken = []
    n = masks.columns.scene.n_objects
    for r, copy in enumerate(copies):
        for k, g in enumerate(clique):
            spare = n + r * len(clique) + k
            y = cp.new_int_var_from_domain(cp_model.Domain.from_values(
                [*problem.candidates[g].tolist(), spare]), f"r{r + 1}/uses:{g}")
            cp.add(y == copy.variables[g]).only_enforce_if(active[r])
            cp.add(y == spare).only_enforce_if(active[r].Not())
            taken.append(y)
    cp.add_all_different(taken)
    for r in range(bound):
        for s in range(bound):
            if r == s:
                continue
            for g in owners:
                for h in (*shared, *(rest if g in clique else owners)):
                    if np.intersect1d(problem.candidates[g], problem.candidates[h]).size:
                        cp.add(copies[r].variables[g] != copies[s].variables[h]
                               ).only_enforce_if([active[r], active[s]])
    _hint(cp, greedy, active, copies)
    count = sum(active)
    if costs:
        spread = (_highest(table, problem) - min(0, _lowest(table, problem)) + 1) * bound
        cp.maximize(count * spread - sum(costs))
    else:
        cp.maximize(count)
    solver = new_solver(deadline)
    status = run_solver(solver, cp, deadline)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        raise TimeLimitReached  # (the greedy plan is a hint, so this is rare)
    rows = []
    for r in range(bound):
        if not solver.boolean_value(active[r]):
            break
        rows.append([solver.value(copies[r].variables[g]) for g in groups])
    if status != cp_model.OPTIMAL and len(rows) < len(greedy):
        raise TimeLimitReached  # stopped short of the greedy plan it was handed
    return _plan(model, scene, rows, table, shared,
                 SolveStatus.FEASIBLE if status == cp_model.OPTIMAL else SolveStatus.UNKNOWN,
                 status == cp_model.OPTIMAL)


def _greedy(problem: CompiledProblem, rows: np.ndarray, masks: MaskCache,
            consumed: list[str], shared: tuple[str, ...], bound: int,
            deadline: Deadline) -> list[list[int]]:
    """Repetitions found one at a time, each the first grouping (in the documented order) of
    the objects left: the plan a time limit falls back on, and the packing's hint.

    ``rows`` are the first groupings in that order (all of them, unless there are more than
    :data:`MAX_PACKED_GROUPINGS`): the first repetitions are read off them, each the first
    row whose objects the repetitions before left free; the rest, if the rows ran out, by
    a search each. Ends early, with what it has, at the deadline.
    """
    groups = problem.groups
    consuming = [groups.index(g) for g in consumed]
    n = problem.columns.scene.n_objects
    # what each group may still take: a consumed group no object of a repetition, a shared
    # group no consumed one
    unused, kept = np.ones(n, dtype=bool), np.ones(n, dtype=bool)
    free = [kept if g in shared else unused for g in groups]
    plan: list[list[int]] = []

    def take(row: list[int]) -> None:
        plan.append(row)
        unused[row] = False
        kept[[row[c] for c in consuming]] = False

    for start in range(0, len(rows), FIT_CHUNK):  # first fit, a block of rows at a time
        block = rows[start:start + FIT_CHUNK]
        at = 0
        while len(plan) < bound:
            # rows of the block whose objects are free, from ``at`` on (each take only
            # takes objects away, so rows skipped stay skipped)
            fits = np.logical_and.reduce([free[k][block[at:, k]] for k in range(len(groups))])
            hits = np.flatnonzero(fits)
            if not hits.size:
                break
            at += int(hits[0])
            take(block[at].tolist())
            at += 1
    if len(rows) > MAX_PACKED_GROUPINGS:  # the rows ran out: a search per repetition
        left = dict(problem.candidates)
        try:
            while len(plan) < bound and not _building_time_only(deadline, len(plan)):
                left = {g: left[g][free[k][left[g]]] for k, g in enumerate(groups)}
                if not all(c.size for c in left.values()):
                    break
                found = _first_of(problem, left, masks, deadline)
                if found is None:
                    break
                take(found)
                # The first group's objects before the one found have no grouping left,
                # and fewer objects give none either: never try them again.
                first = left[groups[0]]
                left[groups[0]] = first[first >= found[0]]
        except TimeLimitReached:
            pass
    return sorted(plan, key=lambda row: row[consuming[0]])  # in execution order


def _building_time_only(deadline: Deadline, repetitions: int) -> bool:
    """Whether what is left of the time limit is needed to build the plan found so far."""
    remaining = deadline.remaining()
    return remaining is not None and remaining < SOLUTION_SECONDS * repetitions


def _first_of(problem: CompiledProblem, candidates: dict[str, np.ndarray], masks: MaskCache,
              deadline: Deadline) -> list[int] | None:
    """The first grouping of ``problem`` with its groups' candidates narrowed as given."""
    try:  # numpy search over the compiled pair sets, which the narrowed candidates keep valid
        row = first_grouping(dataclasses.replace(problem, candidates=candidates), deadline,
                             budget=GREEDY_DEAD_ENDS)
        return None if row is None else row.tolist()
    except Undecided:
        found, status = search(encode(problem.groups, problem.constraints, candidates, masks,
                                      deadline),
                               limit=1, deadline=deadline)
        if status is SolveStatus.UNKNOWN:
            raise TimeLimitReached from None
        return found[0].tolist() if len(found) else None


def _hint(cp: cp_model.CpModel, rows: list[list[int]], active: list, copies: list) -> None:
    for r, literal in enumerate(active):
        cp.add_hint(literal, r < len(rows))
        if r < len(rows):
            for g, value in zip(copies[r].groups, rows[r]):
                cp.add_hint(copies[r].variables[g], value)


def _highest(table: CostTable | None, problem: CompiledProblem) -> int:
    """No grouping of ``problem`` costs more than this."""
    if table is None:
        return 0
    total = abs(table.constant)
    for g, costs in table.unary.items():
        total += int(np.abs(costs[problem.candidates[g]]).max(initial=0))
    for pair in table.pairs:
        a = np.repeat(problem.candidates[pair.source], problem.candidates[pair.target].size)
        b = np.tile(problem.candidates[pair.target], problem.candidates[pair.source].size)
        total += int(np.abs(pair.between(a, b)).max(initial=0))
    return total


def _lowest(table: CostTable | None, problem: CompiledProblem) -> int:
    return -_highest(table, problem)
