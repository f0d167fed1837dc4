"""What would make a failed scene work: the fewest changes to the scene.

A repair changes some objects' attribute values, each to a value that some object of the
scene or the model already has, and may add objects, so that the scene has a grouping
with every learned constraint kept. CP-SAT finds the cheapest repairs by optimisation,
not by trying edits one at a time. Each group selects an object (``x``, as in
:mod:`.encoding`) or an object to be added; for each attribute the model reads, the
group's value is its object's value (an element constraint over the scene's values),
unless the repair changes it. Every constraint that reads an attribute allows exactly the
values or value pairs its own mask allows on a table of the candidate values; constraints
on geometry keep the objects' poses as they are, and identities keep which groups share
an object. Groups that may share an object share its values, and a shared change is
counted once.

A repair costs one per changed value and ``addition_cost`` per added object. An added
object has a value for every attribute the model reads, and is put where the one
geometric constraint of its group wants it (each kind says how: on or next to the
other group's object, :meth:`~kfsem_csp.model.constraints.PairConstraint.placement`), or
clear of the scene when its group has none; a group with two or more geometric
constraints is never given an added object, and neither is a relation between two added
objects. Further repairs are found cheapest first, each after forbidding the earlier ones' changes
and additions (and every repair containing them); the ones returned are listed by cost,
then by the objects they change in id order. Which of several equally cheap repairs
beyond ``limit`` are left out is the solver's (deterministic) choice.

The grouping a repair gives is :func:`~kfsem_csp.solve`'s on the repaired scene, so
applying the repair (:meth:`Repair.applied`) and solving gives exactly that grouping; a
repair whose placed objects do not give one (a placement can fail where geometry is
tight) is forbidden and the next is looked for.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Collection
from typing import TYPE_CHECKING, Any

import numpy as np
from ortools.sat.python import cp_model

from ..config import LearningConfig
from ..deadline import Deadline, TimeLimitReached
from ..errors import KfsemError
from ..geometry import world_half_extents
from ..model.constraints import Constraint, ObjectConstraint, PairConstraint
from ..model.task_model import TaskModel
from ..records import Scene, natural_key
from ..results import AddedObject, AttributeChange, Repair, Repairs, SolveStatus
from .compiler import selecting_constraints
from .masks import MaskCache
from .rules import Rules
from .scene_typing import SceneColumns
from .search import check_limit, new_solver, optimum, run_solver
from .solving import solve

if TYPE_CHECKING:
    from .session import Reproduction

__all__ = ["repairs"]

#: The extent given to an added object when the scene has none to take a median of (m).
DEFAULT_EXTENT = 0.05
#: Past this many objects a repair may use, the first repair (``limit=1``) is looked for
#: among a few of them, STAGED_PER_GROUP a group and their geometric partners, and then
#: proven the cheapest over all (:func:`_cheapest_from_few`).
STAGED_FROM = 200
STAGED_PER_GROUP = 4
#: Clusters of geometrically related objects up to this size are compared for
#: interchangeable ones (by trying every numbering of the smaller: 3! = 6 each).
COMPARED_CLUSTER = 3
#: How far beyond the scene's objects an object with no geometric constraint is put (m).
CLEARANCE = 0.5


def repairs(model: TaskModel, scene: Scene, *, limit: int = 1, additions: bool = True,
            addition_cost: int = 2, rules: Rules | None = None,
            time_limit: float | None = None, engine: str = "auto") -> Repairs:
    """The cheapest changes to ``scene`` that give it a grouping.

    Parameters
    ----------
    limit
        How many repairs to find (cheapest first).
    additions
        Whether a repair may add objects to the scene.
    addition_cost
        What adding one object costs, against 1 per changed value (default 2: a single
        changed value is offered before an added object, an added object before three
        changed values).
    rules
        The operator's :class:`~kfsem_csp.Rules` (pins, exclusions, relaxed constraints,
        a workspace), applied to the model for this call.
    time_limit
        Seconds for the whole call.
    engine
        What searches the repaired scene for its grouping (:func:`~kfsem_csp.solve`); the
        cheapest repair is a CP-SAT optimum whatever the engine.

    Returns
    -------
    Repairs
        Each with its changes (object, attribute, value now, value wanted), the objects
        it adds (with their attributes and place), its cost, and the grouping the
        repaired scene then has.
    """
    from .session import Reproduction

    return Reproduction(model, scene, rules=rules, engine=engine).repairs(
        limit=limit, additions=additions, addition_cost=addition_cost, time_limit=time_limit)


def repairs_in(session: Reproduction, limit: int, additions: bool,
               addition_cost: int) -> Repairs:
    """:meth:`Reproduction.repairs <kfsem_csp.reproduce.session.Reproduction.repairs>`."""
    check_limit(limit)
    if isinstance(addition_cost, bool) or not isinstance(addition_cost, int) or addition_cost < 1:
        raise KfsemError(f"addition_cost is {addition_cost!r}; give a positive whole number")
    deadline, model, scene = session.deadline, session.model, session.scene
    try:
        if session.first()[2] is SolveStatus.FEASIBLE:  # (no explanation needed)
            return Repairs(SolveStatus.FEASIBLE, needed=False)
        masks = session.masks()
        problem = deadline.within(  # (its CP-SAT model grows with the scene)
            lambda: _RepairProblem(model, masks, additions, addition_cost))
        if limit == 1 and problem.pool.size > STAGED_FROM:
            quick = _cheapest_from_few(problem, additions, addition_cost, deadline)
            if quick is not None:
                return Repairs(SolveStatus.FEASIBLE, (quick,))
        found: list[Repair] = []
        while len(found) < limit:
            deadline.check()
            # Presolve was measured to take half of the time on a 2,002-object scene.
            solver = optimum(problem.cp, deadline, presolve=False)
            if solver is None:
                break  # no (further) repair gives a grouping
            repair = problem.read(solver)
            problem.forbid(solver)
            left = deadline.remaining()  # read once: 0.0 is no time limit solve() takes
            if left == 0.0:
                raise TimeLimitReached
            solution = solve(model, repair.applied(scene), time_limit=left,
                             engine=session.engine)
            if solution.status is SolveStatus.UNKNOWN:
                raise TimeLimitReached
            if solution.feasible:
                found.append(Repair(repair.changes, repair.additions, repair.cost, solution))
    except TimeLimitReached:
        return Repairs(SolveStatus.UNKNOWN, complete=False)
    if not found:
        return Repairs(SolveStatus.INFEASIBLE)
    return Repairs(SolveStatus.FEASIBLE, tuple(sorted(found, key=_order)))


def _cheapest_from_few(problem: _RepairProblem, additions: bool, addition_cost: int,
                       deadline: Deadline) -> Repair | None:
    """The cheapest repair, found among a few of the objects ``problem`` may use
    (:func:`_few`) and proven the cheapest on all of them; None where that fails.

    On a large scene CP-SAT finds a repair slowly and refutes cheaper ones quickly (a
    1,002-object serving scene: 12.7 s to find the cost-2 repair, 0.35 s to show that no
    single change works), so the repair is looked for among a few objects, and only the
    feasibility of a cheaper one over all of them. None (the caller optimises over all
    objects as before) when the few objects give no repair, a cheaper one exists, or the
    repair's placed objects give no grouping.
    """
    model, scene, masks = problem.model, problem.scene, problem.masks
    few = deadline.within(lambda: _RepairProblem(model, masks, additions, addition_cost,
                                                 pool=_few(problem)))
    solver = optimum(few.cp, deadline, presolve=False)
    if solver is None:
        return None
    repair = few.read(solver)
    if repair.cost > 1:  # (none costs less than one: the scene has no grouping)
        cheaper = problem.cp.clone()
        terms = list(zip(cheaper.proto.objective.vars, cheaper.proto.objective.coeffs))
        cheaper.clear_objective()  # (which empties the proto's objective: read it before)
        cheaper.add(sum(int(c) * cheaper.get_int_var_from_proto_index(v)
                        for v, c in terms) <= repair.cost - 1)
        checker = new_solver(deadline)
        checker.parameters.cp_model_presolve = False
        status = run_solver(checker, cheaper, deadline)
        if status == cp_model.UNKNOWN:
            raise TimeLimitReached
        if status != cp_model.INFEASIBLE:
            return None
    left = deadline.remaining()
    if left == 0.0:
        raise TimeLimitReached
    solution = solve(model, repair.applied(scene), time_limit=left)
    if solution.status is SolveStatus.UNKNOWN:
        raise TimeLimitReached
    if not solution.feasible:
        return None
    return Repair(repair.changes, repair.additions, repair.cost, solution)


def _few(problem: _RepairProblem) -> np.ndarray:
    """The objects a staged repair starts from: for each group the first
    :data:`STAGED_PER_GROUP` objects that its domains allow (as they are, unrepaired),
    with every object a geometric constraint pairs them with."""
    masks, pool = problem.masks, problem.pool
    domains = [c for c in selecting_constraints(problem.model) if isinstance(c, ObjectConstraint)]
    chosen = []
    for g in problem.groups:
        allowed = np.ones(problem.n, dtype=bool)
        for c in domains:
            if c.group == g:
                allowed &= masks.unary(c)
        chosen.append(pool[allowed[pool]][:STAGED_PER_GROUP])
    few = np.unique(np.concatenate(chosen))
    everything = np.arange(problem.n)
    partners = [few]
    for relation in problem.geometry:
        sources, targets = masks.pair_set(relation, everything, everything).pairs(pool, pool)
        partners += [targets[np.isin(sources, few)], sources[np.isin(targets, few)]]
    return np.unique(np.concatenate(partners))


def _order(repair: Repair) -> tuple:
    """Cheapest first; equally cheap ones by what they change, in the scene's id order."""
    return (repair.cost, [(natural_key(c.object_id), c.attribute, repr(c.wanted))
                          for c in repair.changes], [repr(a.attributes) for a in repair.additions])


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


def _value_codes(scene: Scene, attribute: str, values: list[Any]) -> list[int]:
    """Each object's value as a position in ``values`` (``len(values)``: no value)."""
    position = {(type(v).__name__, v): i for i, v in enumerate(values)}
    column = scene.attributes.get(attribute, (None,) * scene.n_objects)
    return [position.get((type(v).__name__, v), len(values)) for v in column]


class _RepairProblem:
    """One CP-SAT model of every repair of one scene, with what reads a solution back."""

    def __init__(self, model: TaskModel, masks: MaskCache, additions: bool,
                 addition_cost: int, pool: np.ndarray | None = None) -> None:
        scene = masks.columns.scene
        self.model, self.scene, self.masks = model, scene, masks
        self.groups = groups = tuple(model.object_groups)
        constraints = selecting_constraints(model)
        self.attributes = sorted({a for c in constraints if (a := _reads_an_attribute(c))})
        self.values = {a: _candidates(model, scene, a) for a in self.attributes}
        self.addition_cost = addition_cost
        n = self.n = scene.n_objects
        geometry = [c for c in constraints if isinstance(c, PairConstraint)
                    and _reads_an_attribute(c) is None and c.identity is None]
        self.geometry = geometry
        addable = {g for g in groups if additions
                   and sum(g in c.groups for c in geometry) <= 1
                   and all(c.placement(c.source == g) for c in geometry if g in c.groups)}
        self.cp = cp = cp_model.CpModel()
        # An added object is numbered n + i after the i-th group, the first to select it;
        # a later group may share it only with that group (one numbering per repair).
        self.slot = {g: n + i for i, g in enumerate(groups)}
        self.slots = {g: [self.slot[h] for h in groups[:i + 1] if g in addable and h in addable]
                      for i, g in enumerate(groups)}
        marks = [c for c in constraints if isinstance(c, ObjectConstraint)
                 and _reads_an_attribute(c) is None]
        self.pool = pool = (_pool(scene, masks, geometry, marks, self.attributes, len(groups))
                            if pool is None else pool)
        self.x = {g: cp.new_int_var_from_domain(cp_model.Domain.from_values(
            [*pool.tolist(), *self.slots[g]]), g) for g in groups}
        self.added = {g: cp.new_bool_var(f"added:{g}") for g in groups}
        for g in groups:
            cp.add(self.x[g] >= n).only_enforce_if(self.added[g])
            cp.add(self.x[g] < n).only_enforce_if(self.added[g].Not())
            for slot in self.slots[g][:-1]:  # a shared added object is its first group's
                owner = groups[slot - n]
                cp.add(self.x[owner] == slot).only_enforce_if(self._is(self.x[g], slot))
        self.at: dict[tuple[str, str], Any] = {}
        self.changed: dict[tuple[str, str], Any] = {}
        self.own: dict[tuple[str, str], Any] = {}
        for a in self.attributes:
            missing = len(self.values[a])
            codes = _value_codes(scene, a, self.values[a]) + [missing] * len(groups)
            for g in groups:
                own = cp.new_int_var(0, missing, f"{a}[{g}]")
                cp.add_element(self.x[g], codes, own)
                at = cp.new_int_var(0, missing, f"{a}@{g}")
                changed = cp.new_bool_var(f"changed:{a}@{g}")
                cp.add(at == own).only_enforce_if([changed.Not(), self.added[g].Not()])
                cp.add(at != own).only_enforce_if(changed)
                cp.add(at != missing).only_enforce_if(changed)
                cp.add(at != missing).only_enforce_if(self.added[g])
                cp.add_implication(self.added[g], changed.Not())
                self.at[g, a], self.changed[g, a], self.own[g, a] = at, changed, own
        distinct = self._encode(constraints)
        self._count_once(distinct)

    # ------------------------------------------------------------------ building

    def _encode(self, constraints: list[Constraint]) -> set[frozenset[str]]:
        """Every constraint, hard; returns the group pairs that must differ."""
        distinct: set[frozenset[str]] = set()
        tables = {a: _value_table(self.masks.columns, a, self.values[a]) for a in self.attributes}
        encoder = _Encoder(self, tables, distinct)
        for c in constraints:
            if isinstance(c, ObjectConstraint):
                encoder.allow_objects(c)
            else:
                assert isinstance(c, PairConstraint)
                c.encode(encoder, None)
        return distinct

    def _count_once(self, distinct: set[frozenset[str]]) -> None:
        """Groups on one object share its values; each change is paid by the first."""
        cp, groups = self.cp, self.groups
        cost = []
        for i, g in enumerate(groups):
            sharing = []
            for h in groups[:i]:
                if frozenset((g, h)) in distinct:
                    continue
                same = cp.new_bool_var("")
                cp.add(self.x[g] == self.x[h]).only_enforce_if(same)
                cp.add(self.x[g] != self.x[h]).only_enforce_if(same.Not())
                for a in self.attributes:
                    cp.add(self.at[g, a] == self.at[h, a]).only_enforce_if(same)
                    cp.add(self.changed[g, a] == self.changed[h, a]).only_enforce_if(same)
                sharing.append(same)
            first = cp.new_bool_var(f"first:{g}")
            cp.add_bool_and([s.Not() for s in sharing]).only_enforce_if(first)
            cp.add_bool_or([first, *sharing])
            for literal, weight in [*((self.changed[g, a], 1) for a in self.attributes),
                                    (self.added[g], self.addition_cost)]:
                paid = cp.new_bool_var("")
                cp.add_bool_or([literal.Not(), first.Not(), paid])
                cost.append(weight * paid)
        cp.minimize(sum(cost))

    # ------------------------------------------------------------------ reading

    def read(self, solver: cp_model.CpSolver) -> Repair:
        """The repair in a solution (its grouping not yet known)."""
        scene, n = self.scene, self.n
        chosen = {g: solver.value(self.x[g]) for g in self.groups}
        changes: dict[tuple[str, str], AttributeChange] = {}
        for g in self.groups:
            for a in self.attributes:
                if chosen[g] < n and solver.boolean_value(self.changed[g, a]):
                    now = solver.value(self.own[g, a])
                    values = self.values[a]
                    oid = scene.object_ids[chosen[g]]
                    changes[oid, a] = AttributeChange(
                        oid, a, None if now == len(values) else values[now],
                        values[solver.value(self.at[g, a])])
        owners = [g for g in self.groups if chosen[g] == self.slot[g]]
        ids = self._new_ids(len(owners))
        additions = tuple(self._added(g, oid, chosen, solver) for g, oid in zip(owners, ids))
        ordered = tuple(changes[k] for k in sorted(changes, key=lambda k: (
            scene.index_of(k[0]), k[1])))
        cost = len(ordered) + self.addition_cost * len(additions)
        return Repair(ordered, additions, cost, None)

    def _new_ids(self, count: int) -> list[str]:
        taken, k = set(self.scene.object_ids), 0
        ids: list[str] = []
        while len(ids) < count:
            k += 1
            if f"added{k}" not in taken:
                ids.append(f"added{k}")
        return ids

    def _added(self, owner: str, object_id: str, chosen: dict[str, int],
               solver: cp_model.CpSolver) -> AddedObject:
        """The added object of ``owner``'s slot, placed by its group's geometric constraint."""
        attributes = tuple((a, self.values[a][solver.value(self.at[owner, a])])
                           for a in self.attributes)
        sharing = [g for g in self.groups if chosen[g] == self.slot[owner]]
        scene = self.scene
        extent = (np.median(scene.extents, axis=0) if scene.n_objects
                  else np.full(3, DEFAULT_EXTENT))
        size = (float(extent[0]), float(extent[1]), float(extent[2]))
        for c in self.geometry:
            for g in sharing:
                if g in c.groups:
                    partner = chosen[c.target if g == c.source else c.source]
                    placed = c.placement(g == c.source)
                    position = _placed(scene, partner, placed, extent, self.model.config)
                    return AddedObject(object_id, attributes, placed,
                                       scene.object_ids[partner], position,
                                       (0.0, 0.0, 0.0, 1.0), size)
        return AddedObject(object_id, attributes, None, None,
                           _clear_of(scene, extent, self.groups.index(owner)),
                           (0.0, 0.0, 0.0, 1.0), size)

    def forbid(self, solver: cp_model.CpSolver) -> None:
        """Not this solution's changes and additions again, nor any repair holding them.

        A change is the object's new value, whichever group selects the object; an
        addition is the added object's values for the group it was added for.
        """
        cp, n = self.cp, self.n
        chosen = {g: solver.value(self.x[g]) for g in self.groups}
        made = []
        for g, o in chosen.items():
            wanted = {a: solver.value(self.at[g, a]) for a in self.attributes}
            if o == self.slot[g]:
                made.append(self._implied_by([[self._is(self.x[g], o)],
                                              [self._is(self.at[g, a], v)
                                               for a, v in wanted.items()]]))
            elif o < n:
                made += [self._implied_by([[self.changed[h, a], self._is(self.x[h], o),
                                            self._is(self.at[h, a], wanted[a])]
                                           for h in self.groups])
                         for a in self.attributes if solver.boolean_value(self.changed[g, a])]
        cp.add_bool_or([m.Not() for m in made])

    def _is(self, variable: Any, value: int) -> Any:
        """A literal that is true whenever ``variable == value``."""
        literal = self.cp.new_bool_var("")
        self.cp.add(variable != value).only_enforce_if(literal.Not())
        return literal

    def _implied_by(self, conjunctions: list[list[Any]]) -> Any:
        """A literal that is true whenever every literal of one of ``conjunctions`` is."""
        implied = self.cp.new_bool_var("")
        for literals in conjunctions:
            self.cp.add_bool_or([implied, *(literal.Not() for literal in literals)])
        return implied


class _Encoder:
    """The constraints on a repair, through the encoding each kind chooses."""

    def __init__(self, problem: _RepairProblem, tables: dict[str, SceneColumns],
                 distinct: set[frozenset[str]]) -> None:
        self._p, self._tables, self._distinct = problem, tables, distinct

    def allow_objects(self, constraint: ObjectConstraint) -> None:
        p = self._p
        attribute = _reads_an_attribute(constraint)
        if attribute is None:  # a domain on geometry or identity: the objects its mask allows
            allowed = np.flatnonzero(p.masks.unary(constraint)).tolist()
            if constraint.admits_added_object:
                allowed += p.slots[constraint.group]
            p.cp.add_allowed_assignments([p.x[constraint.group]], [(o,) for o in allowed])
            return
        allowed = np.flatnonzero(constraint.object_mask(self._tables[attribute]))
        p.cp.add_allowed_assignments([p.at[constraint.group, attribute]],
                                     [(int(v),) for v in allowed])

    def allow_pairs(self, constraint: PairConstraint, literal: Any) -> None:
        p = self._p
        attribute = _reads_an_attribute(constraint)
        if attribute is not None:  # judged on the candidate values, as the kind's mask says
            table = self._tables[attribute]
            every = np.arange(len(p.values[attribute]) + 1)
            ia, ib = np.nonzero(constraint.pair_mask(table, every, every, p.model.config))
            p.cp.add_allowed_assignments([p.at[constraint.source, attribute],
                                          p.at[constraint.target, attribute]],
                                         list(zip(ia.tolist(), ib.tolist())))
            return
        # Geometry: the poses there are; an added object goes where the kind places it.
        pool = p.pool
        everything = np.arange(p.n)
        sources, targets = p.masks.pair_set(constraint, everything, everything).pairs(pool, pool)
        pairs = list(zip(sources.tolist(), targets.tolist()))
        for s in constraint.groups:
            if constraint.placement(s == constraint.source) is not None:
                added = [(v, o) for v in p.slots[s] for o in pool.tolist()]
                pairs += added if s == constraint.source else [(o, v) for v, o in added]
        p.cp.add_allowed_assignments([p.x[constraint.source], p.x[constraint.target]], pairs)

    def same_object(self, constraint: PairConstraint, literal: Any) -> None:
        a, b = (self._p.x[g] for g in constraint.groups)
        self._p.cp.add(a == b)

    def different_objects(self, constraint: PairConstraint, literal: Any) -> None:
        a, b = (self._p.x[g] for g in constraint.groups)
        self._p.cp.add(a != b)
        self._distinct.add(frozenset(constraint.groups))


def _pool(scene: Scene, masks: MaskCache, geometry: list[PairConstraint],
          domains: list[ObjectConstraint], attributes: list[str], groups: int) -> np.ndarray:
    """The objects a repair may use: all but the interchangeable ones.

    Objects joined by the geometric constraints' pairs make clusters (an object no such
    pair relates to another is a cluster of its own). Two clusters of at most
    :data:`COMPARED_CLUSTER` objects are interchangeable when one maps onto the other
    keeping every attribute the model reads, every domain that reads none (an operator's
    pin) and every geometric pair: nothing else relates them, so a repair uses at most
    ``groups`` clusters of each kind, and the first ``groups`` of each (by id) stand for
    all of them at the same cost. Larger clusters are all kept.
    """
    n = scene.n_objects
    everything = np.arange(n)
    links = [masks.pair_set(c, everything, everything).pairs(everything, everything)
             for c in geometry]
    columns = [scene.attributes.get(a, (None,) * n) for a in attributes]
    marks = [masks.unary(c) for c in domains]
    kinds: dict[tuple, int] = {}
    kind = [kinds.setdefault((*((type(column[o]).__name__, column[o]) for column in columns),
                              *(bool(mark[o]) for mark in marks)), len(kinds))
            for o in range(n)]
    sources = np.concatenate([np.zeros(0, dtype=np.int64), *(a for a, _ in links)])
    targets = np.concatenate([np.zeros(0, dtype=np.int64), *(b for _, b in links)])
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, cluster = connected_components(coo_matrix(
        (np.ones(sources.size), (sources, targets)), shape=(n, n)), directed=False)
    members: dict[int, list[int]] = {}
    for o in range(n):
        members.setdefault(int(cluster[o]), []).append(o)
    inside: dict[int, list[tuple[int, int, int]]] = {}
    for k, (a, b) in enumerate(links):
        for s, t in zip(a.tolist(), b.tolist()):
            inside.setdefault(int(cluster[s]), []).append((k, s, t))
    seen: dict[tuple, int] = {}
    keep = []
    for c, objects in members.items():  # clusters in the id order of their first object
        if len(objects) > COMPARED_CLUSTER:
            keep += objects
            continue
        shape = min(_cluster_form(order, kind, inside.get(c, ()))
                    for order in itertools.permutations(objects))
        seen[shape] = seen.get(shape, 0) + 1
        if seen[shape] <= groups:
            keep += objects
    return np.array(sorted(keep), dtype=np.int64)


def _cluster_form(order: tuple[int, ...], kind: list[int],
                  pairs: Collection[tuple[int, int, int]]) -> tuple:
    """A cluster's kinds and geometric pairs, its objects numbered in ``order``."""
    at = {o: i for i, o in enumerate(order)}
    return (tuple(kind[o] for o in order), tuple(sorted((k, at[s], at[t]) for k, s, t in pairs)))


def _placed(scene: Scene, partner: int, placed: str | None, extent: np.ndarray,
            config: LearningConfig) -> tuple[float, float, float]:
    """Where an added object of ``extent`` goes to be ``placed`` against ``partner``."""
    half = world_half_extents(scene.orientations[partner:partner + 1],
                              scene.extents[partner:partner + 1])[0]
    x, y, z = (float(v) for v in scene.positions[partner])
    if placed == "on":
        return x, y, z + float(half[2]) + float(extent[2]) / 2
    gap = config.geometry.next_to_distance / 2
    return (x + float(half[0]) + gap + float(extent[0]) / 2, y,
            z - float(half[2]) + float(extent[2]) / 2)


def _clear_of(scene: Scene, extent: np.ndarray, index: int) -> tuple[float, float, float]:
    """A place beyond every object of the scene, on the level of the lowest one."""
    if not scene.n_objects:
        return float(index) * CLEARANCE, 0.0, float(extent[2]) / 2
    half = world_half_extents(scene.orientations, scene.extents)
    right = float(np.max(scene.positions[:, 0] + half[:, 0]))
    floor = float(np.min(scene.positions[:, 2] - half[:, 2]))
    return (right + CLEARANCE * (index + 1), float(np.min(scene.positions[:, 1])),
            floor + float(extent[2]) / 2)
