"""Why no grouping exists: a minimal core, given as structured reasons.

1. The first core: the problem is compiled once, its domains cut by arc
   consistency. When that leaves a group no object, the constraints that cut
   the domains are the first core. When the propagation search
   (:mod:`.propagation_search`) proves there is no grouping, every compiled
   constraint is. Only when that search gives up is the problem solved with every
   guard literal as an assumption; CP-SAT's core
   (``sufficient_assumptions_for_infeasibility``), kept to assumption
   literals only (google/or-tools#5141: presolve may add others), together
   with the constraints that cut the domains, is.
2. That first core is shrunk to a minimal one by QuickXplain (Junker 2004)
   over the core plus every attribute and relation constraint, ordered most
   informative first (each kind's ``informative`` rank: domains, relations,
   equalities, linear relations, identities). A scene can have many minimal cores; this finds the one that
   explains the failure with attributes and relations wherever it can ("the
   only object on the plate is not a sphere" rather than "three groups cannot
   share two objects").
3. Each subset QuickXplain asks about is first checked by arc consistency
   over just those constraints (masks shared,
   :class:`~kfsem_csp.reproduce.masks.MaskCache`), which settles most subsets with no
   CP-SAT model at all; the others are searched for one grouping, by propagation
   first (CP-SAT only when it gives up). The final
   core is checked once more the same way to confirm it is infeasible
   (google/or-tools#2649: a reported core has been satisfiable). Minimal:
   dropping any one member makes the scene feasible.

A time limit covers all of it. When it runs out after the first core, that
core is returned marked ``minimal=False`` (it is a true reason, perhaps with
members to spare); when it runs out before, the status is ``UNKNOWN``.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from ..deadline import Deadline, TimeLimitReached
from ..model.constraints import Constraint, ObjectConstraint, PairConstraint
from ..model.task_model import TaskModel
from ..records import Scene
from ..results import (
    SHOWN_OBJECTS,
    Candidate,
    Explanation,
    GroupOptions,
    ObjectLabel,
    Partners,
    Reason,
    SolveStatus,
)
from .compiler import compile_problem, selecting_constraints
from .encoding import CompiledProblem, encode
from .masks import MaskCache
from .propagation_search import Undecided, first_grouping
from .pruning import propagate
from .rules import Rules
from .search import CP_SAT, load_cp_sat, new_solver, run_solver, search

if TYPE_CHECKING:
    from .session import Reproduction

__all__ = ["explain", "explain_within", "minimal_core", "consistency", "quickxplain"]

_T = TypeVar("_T")
_PARTNERS_SHOWN = 3  # objects of a relation's first group whose partners a reason lists


def _first_core(problem: CompiledProblem, deadline: Deadline,
                proven: bool = False, engine: str = "auto") -> set[str] | None:
    """A first infeasible set of constraint ids; ``None`` when the problem is feasible.

    When arc consistency alone left a group no object, the constraints that
    pruned are such a set. When the propagation search proves there is no
    grouping, every compiled constraint is (QuickXplain then shrinks it, its
    checks decided by propagation too). Otherwise CP-SAT solves the compiled
    problem with every literal as an assumption; its core, with the constraints
    that cut the domains it was solved over, is. ``proven``: the propagation search has
    already found no grouping of ``problem``. ``engine`` ``"cp-sat"``: CP-SAT at once;
    ``"search"``: the propagation search without a budget, never CP-SAT.
    """
    if any(problem.candidates[g].size == 0 for g in problem.groups):
        return set(problem.pruned_by)
    if proven:
        return {c.id for c in problem.constraints}
    if engine != CP_SAT:
        try:
            budget = sys.maxsize if engine == "search" else None
            if first_grouping(problem, deadline, budget=budget) is not None:
                return None
            return {c.id for c in problem.constraints}
        except Undecided:
            pass  # CP-SAT decides, and names a core
    load_cp_sat(deadline)
    from ortools.sat.python import cp_model

    solver = new_solver(deadline)
    assumed = problem.cp_model.clone()  # the compiled problem stays as it was
    assumed.add_assumptions(problem.literals)
    status = run_solver(solver, assumed, deadline)
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None
    if status == cp_model.UNKNOWN:
        raise TimeLimitReached
    if status != cp_model.INFEASIBLE:
        raise RuntimeError(f"CP-SAT ended with {solver.status_name(status)} while explaining; "
                           "please report this as a bug")
    by_index = {g.literal.index: g.constraint.id for g in problem.guards}
    core = {by_index[i] for i in solver.sufficient_assumptions_for_infeasibility()
            if i in by_index}
    return core | problem.pruned_by


def quickxplain(consistent, background: list[str], delta: list[str],
                 constraints: list[str]) -> list[str]:
    """Junker's QuickXplain: the minimal conflict preferring earlier ``constraints``."""
    if delta and not consistent(background):
        return []
    if len(constraints) == 1:
        return list(constraints)
    half = len(constraints) // 2
    first, second = constraints[:half], constraints[half:]
    later = quickxplain(consistent, background + first, first, second)
    earlier = quickxplain(consistent, background + later, later, first)
    return earlier + later


def consistency(model: TaskModel, scene: Scene, masks: MaskCache, deadline: Deadline,
                engine: str = "auto") -> Callable[[list[str]], bool]:
    """Whether a subset of constraints admits a grouping: arc consistency over its
    relations, then a search for one grouping with ``engine`` (``"cp-sat"``: the unary
    domains, then CP-SAT's search model)."""
    by_id = {c.id: c for c in selecting_constraints(model)}
    groups = tuple(model.object_groups)

    def consistent(ids: list[str]) -> bool:
        subset = [by_id[i] for i in ids]
        candidates, _ = propagate(groups, subset, masks, deadline, arcs=engine != CP_SAT)
        if any(v.size == 0 for v in candidates.values()):
            return False
        problem = encode(groups, subset, candidates, masks, deadline)
        status = search(problem, limit=1, deadline=deadline, engine=engine)[1]
        if status is SolveStatus.UNKNOWN:
            raise TimeLimitReached
        return status is SolveStatus.FEASIBLE

    return consistent


def minimal_core(model: TaskModel, scene: Scene, masks: MaskCache | None = None,
                 deadline: Deadline | None = None, problem: CompiledProblem | None = None,
                 *, only: set[str] | None = None, proven: bool = False,
                 engine: str = "auto") -> tuple[list[Constraint], bool] | None:
    """A set of constraints no grouping meets, in model order, and whether it is minimal.

    ``None`` when a grouping exists. The set is minimal (dropping any member
    makes the scene feasible) unless the deadline passed while shrinking it.
    ``problem``: the scene already compiled with every constraint (as
    :func:`~kfsem_csp.solve` has it), so that it is not compiled twice.
    ``only``: look among the constraints with these ids alone (the others relaxed).
    ``proven``: the propagation search has already found no grouping of ``problem``, so
    it is not searched again. ``engine``: what decides the first core and the subsets
    (:func:`consistency`); with ``"cp-sat"`` the first core is CP-SAT's, from its
    assumptions, and ``problem`` must have been compiled for it.

    Raises
    ------
    TimeLimitReached
        When the deadline passes before any infeasible set is known.
    """
    deadline = deadline or Deadline()
    masks = masks or MaskCache(model, scene, deadline)
    problem = problem or compile_problem(model, scene, only=only, masks=masks,
                                         deadline=deadline, engine=engine)
    seed = _first_core(problem, deadline, proven, engine)
    if seed is None:
        return None
    by_id = {c.id: c for c in selecting_constraints(model) if only is None or c.id in only}
    order = list(by_id)

    def most_informative_first(i: str) -> tuple[int, int]:
        return -by_id[i].informative, order.index(i)

    # Identities are searched among only when CP-SAT's first core has them: they record how
    # many objects the task used, which every core takes for granted.
    universe = sorted((i for i in order if i in seed or by_id[i].identity is None),
                      key=most_informative_first)
    consistent = consistency(model, scene, masks, deadline, engine)
    try:
        if consistent(universe):  # the seed holds only identity constraints outside it
            universe = sorted(order, key=most_informative_first)
        core = set(quickxplain(consistent, [], [], universe))
        if consistent(sorted(core, key=order.index)):
            raise RuntimeError("a minimal core did not re-solve as infeasible; "
                               "please report this")
    except TimeLimitReached:
        return [by_id[i] for i in order if i in seed], False
    return [by_id[i] for i in order if i in core], True


def _label(scene: Scene, index: int, attributes: Sequence[str]) -> ObjectLabel:
    present = (scene.attributes[a][index] for a in attributes if a in scene.attributes)
    return ObjectLabel(scene.object_ids[index], tuple(str(v) for v in present if v is not None))


def _labels(scene: Scene, indices: np.ndarray, attributes: Sequence[str]) -> tuple[ObjectLabel, ...]:
    return tuple(_label(scene, int(i), attributes) for i in indices[:SHOWN_OBJECTS])


def _domains_by_group(constraints: Sequence[Constraint], groups: Sequence[str]
                      ) -> dict[str, list[ObjectConstraint]]:
    return {g: [c for c in constraints if isinstance(c, ObjectConstraint) and c.group == g]
            for g in groups}


def _allowed(domains: dict[str, list[ObjectConstraint]], masks: MaskCache) -> dict[str, np.ndarray]:
    n = masks.columns.scene.n_objects
    return {g: np.flatnonzero(np.logical_and.reduce([masks.unary(c) for c in cs]
                                                    or [np.ones(n, dtype=bool)]))
            for g, cs in domains.items()}


def _options(group: str, domains: list[ObjectConstraint], indices: np.ndarray, scene: Scene,
             attributes: Sequence[str]) -> GroupOptions:
    condition = " and ".join(c.condition() for c in domains)
    return GroupOptions(group, condition, _labels(scene, indices, attributes), int(indices.size))


def _partners(constraint: PairConstraint, allowed: dict[str, np.ndarray], masks: MaskCache,
              shown: Mapping[str, Sequence[str]]) -> tuple[Partners, ...]:
    """What actually stands in the relation to the first group's possible objects."""
    form = constraint.partner_form()
    if form is None:
        return ()
    scene = masks.columns.scene
    everything = np.arange(scene.n_objects)
    listed = allowed[constraint.source][:_PARTNERS_SHOWN]
    # One mask for all the listed objects: each row apart grew the cached pair set anew
    # (seconds per row on a 100,000-object scene).
    mask = masks.pair(constraint, listed, everything)
    found = []
    for row, obj in enumerate(listed):
        partners = everything[mask[row]]
        found.append(Partners(scene.object_ids[int(obj)],
                              _labels(scene, partners, shown[constraint.target]),
                              int(partners.size), form))
    return tuple(found)


def _domain_reason(constraint: ObjectConstraint, alone: bool, masks: MaskCache) -> Reason | None:
    """A domain no object meets; or, when the core is one group's domains, each of them."""
    if not masks.unary(constraint).any():
        values = masks.columns.scene.attributes.get(constraint.attribute, ()) \
            if constraint.attribute else ()  # an operator's rule reads no attribute
        present = sorted({str(v) for v in values if v is not None})
        return Reason(constraint.sentence(), constraint.id, scene_values=tuple(present))
    if alone:
        return Reason(constraint.sentence(), constraint.id)
    return None  # it shows as a condition in the reasons of the pair constraints


def _unless_out_of_time(deadline: Deadline, detail: Callable[[], _T]) -> _T | None:
    """A detail of an explanation found already (its closest objects, a relation's
    partners): ``detail()``, or None once the deadline has passed."""
    if deadline.expired():
        return None
    try:
        return detail()
    except TimeLimitReached:
        return None


def _reasons(core: list[Constraint], groups: Sequence[str], masks: MaskCache,
             deadline: Deadline) -> tuple[Reason, ...]:
    """The core's reasons; the objects in each relation (``partners``, a mask over the
    whole scene each) only while the deadline has not passed."""
    scene = masks.columns.scene
    domains = _domains_by_group(core, groups)
    allowed = _allowed(domains, masks)
    reasons = []
    for constraint in core:
        if isinstance(constraint, ObjectConstraint):
            reason = _domain_reason(constraint, len(domains[constraint.group]) == len(core), masks)
            if reason is not None:
                reasons.append(reason)
            continue
        assert isinstance(constraint, PairConstraint)
        attributes = constraint.shown_attributes()
        shown = {g: attributes or tuple(c.attribute for c in domains[g])
                 for g in constraint.groups}
        options = tuple(_options(g, domains[g], allowed[g], scene, shown[g])
                        for g in constraint.groups)
        partners = _unless_out_of_time(deadline, functools.partial(
            _partners, constraint, allowed, masks, shown)) or ()
        reasons.append(Reason(constraint.sentence(), constraint.id, options=options,
                              partners=partners))
    return tuple(reasons) or tuple(Reason(c.sentence(), c.id) for c in core)


def _pair_rejects(constraint: PairConstraint, group: str, obj: int,
                  allowed: dict[str, np.ndarray], masks: MaskCache) -> bool:
    """Does a pair constraint leave ``obj`` in ``group`` no partner at all?"""
    as_source = group == constraint.source
    partners = allowed[constraint.target if as_source else constraint.source]
    return constraint.rejects(obj, as_source, partners, masks)


def _closest(constraints: list[Constraint], core: list[Constraint], groups: Sequence[str],
             masks: MaskCache, per_group: int = 3) -> dict[str, tuple[Candidate, ...]]:
    """Per group, the objects failing fewest unary constraints, and what rejects each."""
    scene = masks.columns.scene
    n = scene.n_objects
    domains = _domains_by_group(constraints, groups)
    allowed = _allowed(domains, masks)
    pairs = [c for c in constraints if isinstance(c, PairConstraint)]
    core_ids = tuple(c.id for c in core)
    closest = {}
    for group in groups:
        failures = np.zeros(n, dtype=np.int64)
        for c in domains[group]:
            failures += ~masks.unary(c)
        candidates = []
        for obj in np.lexsort((np.arange(n), failures))[:per_group]:
            obj = int(obj)
            failed: list[Constraint] = [c for c in domains[group] if not masks.unary(c)[obj]]
            failed = failed or [c for c in pairs if group in c.groups
                                and _pair_rejects(c, group, obj, allowed, masks)]
            if failed:
                candidates.append(Candidate(scene.object_ids[obj], tuple(c.id for c in failed),
                                            "; ".join(c.sentence() for c in failed)))
            else:
                candidates.append(Candidate(scene.object_ids[obj], core_ids,
                                            "it fits every constraint alone, but no complete "
                                            "grouping uses it"))
        closest[group] = tuple(candidates)
    return closest


def explain(model: TaskModel, scene: Scene, *, rules: Rules | None = None,
            time_limit: float | None = None, engine: str = "auto") -> Explanation:
    """Explain why ``scene`` has no grouping for ``model``.

    Parameters
    ----------
    rules
        The operator's :class:`~kfsem_csp.Rules` (pins, exclusions, relaxed constraints,
        a workspace), applied to the model for this call.
    time_limit
        Seconds for the whole call, set-up included. When it runs out, the
        explanation found so far is returned: a true but perhaps not minimal
        core (``minimal=False``), or status ``UNKNOWN`` when none was found yet.
    engine
        ``"auto"`` (default), ``"cp-sat"`` (the first core from CP-SAT's assumptions, each
        subset checked by CP-SAT) or ``"search"`` (the propagation search alone); every
        engine gives the same core.

    Returns
    -------
    Explanation
        ``why``: structured reasons naming groups, attributes, relations and
        objects, and ``reasons`` their sentences; ``core``: the minimal set of
        model constraints behind them; ``closest``: per group, the objects that
        came closest and the constraints that rejected each. Empty (status
        ``FEASIBLE``) when a grouping exists.
    """
    from .session import Reproduction

    return Reproduction(model, scene, rules=rules, engine=engine).explain(time_limit=time_limit)


def explain_in(session: Reproduction) -> Explanation:
    """:meth:`Reproduction.explain <kfsem_csp.reproduce.session.Reproduction.explain>`."""
    session.model  # noqa: B018  (the rules applied first, as they are checked first)
    try:
        session.masks()  # checks the arguments' types first
    except TimeLimitReached:
        return _UNEXPLAINED
    return explain_within(session)


_UNEXPLAINED = Explanation(SolveStatus.UNKNOWN, why=(Reason(
    "The time limit was reached before the failure could be explained; explain it again "
    "with a longer time limit"),))


def explain_within(session: Reproduction, *, proven: bool = False) -> Explanation:
    """:func:`explain` in a session whose call has started (its masks and compiled problem
    may be built already); ``proven``: the propagation search has already found no grouping
    of the whole problem."""
    model, scene, deadline = session.model, session.scene, session.deadline
    masks = session.masks()
    groups = tuple(model.object_groups)
    if not groups:
        return Explanation(SolveStatus.FEASIBLE)
    if scene.n_objects == 0:
        return Explanation(SolveStatus.INFEASIBLE, why=(Reason(
            f"The scene has no objects, but the task needs one for each of "
            f"{', '.join(groups)}"),))
    try:
        found = minimal_core(model, scene, masks, deadline, session.problem(), proven=proven,
                             engine=session.engine)
    except TimeLimitReached:
        return _UNEXPLAINED
    if found is None:
        return Explanation(SolveStatus.FEASIBLE)
    core, minimal = found
    why = _reasons(core, groups, masks, deadline)  # the reasons before the closest objects
    closest = _unless_out_of_time(deadline, lambda: _closest(selecting_constraints(model),
                                                             core, groups, masks)) or {}
    return Explanation(SolveStatus.INFEASIBLE, why=why, core=tuple(core), closest=closest,
                       minimal=minimal)
