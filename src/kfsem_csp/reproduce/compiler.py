"""Compile a task model and a scene into a CP-SAT problem, as four passes.

1. :mod:`.scene_typing`: the scene's values typed by the model's schema;
2. :mod:`.masks`: each constraint's mask over objects or object pairs (solver-free);
3. :mod:`.pruning`: each group's domain cut by arc consistency over the masks;
4. :mod:`.encoding`: the CP-SAT model, every constraint guarded by its own literal.

To explain, a problem is compiled for a chosen subset of the constraints (``only``), so
switching a constraint off widens the domains instead of leaving a stale cut; a shared
:class:`~.masks.MaskCache` computes each mask once and slices it.
"""

from __future__ import annotations

import numpy as np

from ..deadline import Deadline, TimeLimitReached
from ..model.constraints import Constraint
from ..model.task_model import TaskModel
from ..records import Scene
from ..results import SolveStatus
from .encoding import CompiledProblem, encode
from .masks import MaskCache
from .pruning import propagate
from .search import CP_SAT, search

__all__ = ["compile_problem", "selecting_constraints", "first_grouping", "first_of"]


def selecting_constraints(model: TaskModel) -> list[Constraint]:
    """The constraints a scene is searched with: those on object-selecting groups."""
    groups = set(model.object_groups)
    return [c for c in model.constraints() if set(c.groups) <= groups]


def compile_problem(model: TaskModel, scene: Scene, *, only: set[str] | None = None,
                    masks: MaskCache | None = None,
                    deadline: Deadline | None = None, engine: str = "auto") -> CompiledProblem:
    """Build the CP-SAT model: variables, guarded constraints, redundant all-different.

    Domains are cut by arc consistency over the compiled constraints: exact while all
    of them hold, which is what search needs; ``CompiledProblem.pruned_by`` names the
    constraints that cut them, which an unsat core over the literals must be taken
    together with.

    Parameters
    ----------
    only
        Compile just the constraints with these ids (default: all of them).
    masks
        Reuse this cache of masks (its scene must be ``scene``).
    deadline
        Checked between masks; :class:`~kfsem_csp.deadline.TimeLimitReached`
        when it passes.
    engine
        ``"cp-sat"``: the domains are cut by the unary constraints only, and the rest is
        left to CP-SAT; otherwise by arc consistency too.
    """
    masks = masks or MaskCache(model, scene, deadline)
    if deadline is not None:
        deadline.check()
    constraints = [c for c in selecting_constraints(model) if only is None or c.id in only]
    groups = tuple(model.object_groups)
    candidates, pruned_by = propagate(groups, constraints, masks, deadline,
                                      arcs=engine != CP_SAT)
    return encode(groups, constraints, candidates, masks, deadline, pruned_by=pruned_by)


def first_grouping(model: TaskModel, scene: Scene, *, masks: MaskCache, deadline: Deadline,
                   only: set[str] | None = None, engine: str = "auto"
                   ) -> tuple[CompiledProblem, np.ndarray, SolveStatus]:
    """The scene compiled (with the ``only`` constraints), its first grouping as a row of
    object indices (none when there is no grouping), and whether there is one.

    Raises
    ------
    TimeLimitReached
        When the deadline comes before the search ends.
    """
    problem = compile_problem(model, scene, only=only, masks=masks, deadline=deadline,
                              engine=engine)
    return (problem, *first_of(problem, deadline, engine))


def first_of(problem: CompiledProblem, deadline: Deadline,
             engine: str = "auto") -> tuple[np.ndarray, SolveStatus]:
    """A compiled problem's first grouping (a row of object indices, none when there is no
    grouping) and whether there is one.

    Raises
    ------
    TimeLimitReached
        When the deadline comes before the search ends.
    """
    rows, status = search(problem, limit=1, deadline=deadline, engine=engine)
    if status is SolveStatus.UNKNOWN:
        raise TimeLimitReached
    return rows, status
