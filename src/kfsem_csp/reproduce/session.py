"""One reproduction session: a task model and a scene, and what every call on them shares.

A :class:`Reproduction` owns the operator's rules applied to the model, one
:class:`~kfsem_csp.deadline.Deadline` restarted by each call, the scene's typed columns
(kept by the :class:`~kfsem_csp.Scene` itself), the constraint masks and the compiled
problem. Each is built by the first call that needs it and reused by the calls after, so
``explain`` after ``solve`` on the same session builds no mask again. The module-level
functions (:func:`~kfsem_csp.solve`, :func:`~kfsem_csp.enumerate_groupings`, ...) are
one-line conveniences over a session of their own.

Nothing here imports ortools: the calls load it where CP-SAT runs.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping

import numpy as np

from ..deadline import Deadline, check_time_limit
from ..model.constraints import Constraint
from ..model.task_model import TaskModel
from ..records import Scene
from ..results import (
    Cores,
    Corrections,
    Explanation,
    Groupings,
    Repairs,
    RepetitionPlan,
    Solution,
    SolveStatus,
)
from . import cores, corrections, explanation, repetitions, solving
from .compiler import compile_problem, first_of
from .encoding import CompiledProblem
from .masks import MaskCache
from .objectives import Objective
from .rules import Rules, apply_rules
from .search import CP_SAT, check_engine

__all__ = ["Reproduction"]


class Reproduction:
    """Reproduce ``model`` in ``scene``: solve, list groupings, explain, repair, plan.

    Parameters
    ----------
    model, scene
        The learned task model and the scene to reproduce it in.
    rules
        The operator's :class:`~kfsem_csp.Rules` (pins, exclusions, relaxed constraints,
        a workspace), applied to the model once, for every call.
    time_limit
        Seconds for each call, set-up included (a call's own ``time_limit`` overrides it);
        None: no limit.
    engine
        How groupings are searched for, and subsets of constraints checked, in every call
        (a call's own ``engine`` overrides it): ``"auto"`` (the numpy propagation search,
        CP-SAT when it gives up), ``"cp-sat"`` (CP-SAT alone, its domains cut by the unary
        constraints only) or ``"search"`` (the propagation search alone, without budgets).
        All give the same answers in the same order. Costs, repairs and the map of
        ``cores`` are CP-SAT optimisations whatever the engine; a repetition plan is packed
        by a matching where one suffices (by CP-SAT with ``"cp-sat"``).

    Examples
    --------
    >>> import kfsem_csp as kf
    >>> session = kf.Reproduction(kf.load_model("models/stacking.json"),
    ...                           kf.load_scene("instances/stacking/scenes/case1.json"))
    >>> session.solve().status
    <SolveStatus.INFEASIBLE: 'infeasible'>
    >>> session.repairs().items[0].sentences()[0]  # the masks of solve() reused
    "if O2 had color 'green' (it has 'blue')"
    """

    def __init__(self, model: TaskModel, scene: Scene, *, rules: Rules | None = None,
                 time_limit: float | None = None, engine: str = "auto") -> None:
        self.scene = scene
        self.time_limit = check_time_limit(time_limit)
        self.default_engine = self.engine = check_engine(engine)
        self.deadline = Deadline()
        self._learned, self._rules = model, rules
        self._model: TaskModel | None = None
        self._masks: MaskCache | None = None
        self._problems: dict[bool, CompiledProblem] = {}  # by: are domains arc consistent

    # ------------------------------------------------------------ what calls share

    def start(self, time_limit: float | None, engine: str | None = None) -> Deadline:
        """The session's deadline, restarted for a call (``None``: the session's limit),
        and the call's engine (``None``: the session's)."""
        self.engine = self.default_engine if engine is None else check_engine(engine)
        self.deadline.restart(self.time_limit if time_limit is None else time_limit)
        return self.deadline

    @property
    def model(self) -> TaskModel:
        """The task model with the session's rules applied (once, by the first call)."""
        if self._model is None:
            self._model = apply_rules(self._learned, self._rules, self.scene)
        return self._model

    def masks(self) -> MaskCache:
        """The constraints' masks over the scene, built on demand and kept."""
        if self._masks is None:
            self._masks = MaskCache(self.model, self.scene, self.deadline)
        return self._masks

    def problem(self) -> CompiledProblem:
        """The scene compiled with every constraint for the call's engine (domains cut,
        CP-SAT models on use)."""
        arcs = self.engine != CP_SAT
        if arcs not in self._problems:
            self._problems[arcs] = compile_problem(self.model, self.scene, masks=self.masks(),
                                                   deadline=self.deadline, engine=self.engine)
        return self._problems[arcs]

    def first(self) -> tuple[CompiledProblem, np.ndarray, SolveStatus]:
        """:func:`~.compiler.first_of` the whole compiled problem: the problem, its first
        grouping as a row of object indices, and whether there is one.

        Raises
        ------
        TimeLimitReached
            When the deadline comes before the search ends.
        """
        problem = self.problem()
        return (problem, *first_of(problem, self.deadline, self.engine))

    # ------------------------------------------------------------------ the calls

    def solve(self, *, objective: Objective | None = None, time_limit: float | None = None,
              engine: str | None = None) -> Solution:
        """The first grouping with its targets, or why there is none
        (:func:`~kfsem_csp.solve`)."""
        self.start(time_limit, engine)
        return solving.solve_in(self, objective)

    def groupings(self, *, limit: int | None = None, order: str = "lexicographic",
                  objective: Objective | None = None, time_limit: float | None = None,
                  progress: Callable[[int], None] | None = None,
                  engine: str | None = None) -> Groupings:
        """Every grouping in order (:func:`~kfsem_csp.enumerate_groupings`)."""
        self.start(time_limit, engine)
        return solving.groupings_in(self, limit, order, objective, progress)

    def explain(self, *, time_limit: float | None = None,
                engine: str | None = None) -> Explanation:
        """Why the scene has no grouping (:func:`~kfsem_csp.explain`)."""
        self.start(time_limit, engine)
        return explanation.explain_in(self)

    def cores(self, *, limit: int = 10, time_limit: float | None = None,
              engine: str | None = None) -> Cores:
        """Independent minimal reasons (:func:`~kfsem_csp.all_cores`)."""
        self.start(time_limit, engine)
        return cores.cores_in(self, limit)

    def corrections(self, *, limit: int = 1,
                    weights: Mapping[str, float] | Callable[[Constraint], float] | None = None,
                    time_limit: float | None = None, engine: str | None = None) -> Corrections:
        """The fewest constraints to relax (:func:`~kfsem_csp.corrections`)."""
        self.start(time_limit, engine)
        return corrections.corrections_in(self, limit, weights)

    def repairs(self, *, limit: int = 1, additions: bool = True, addition_cost: int = 2,
                time_limit: float | None = None, engine: str | None = None) -> Repairs:
        """The fewest changes to the scene (:func:`~kfsem_csp.repairs`)."""
        from . import repairs  # ortools: its model is CP-SAT's from the start

        self.start(time_limit, engine)
        return repairs.repairs_in(self, limit, additions, addition_cost)

    def plan_repetitions(self, *, max_repetitions: int | None = None,
                         objective: Objective | None = None,
                         shared: Collection[str] | None = None,
                         time_limit: float | None = None,
                         engine: str | None = None) -> RepetitionPlan:
        """The most repetitions of the task (:func:`~kfsem_csp.plan_repetitions`)."""
        self.start(time_limit, engine)
        return repetitions.plan_in(self, max_repetitions, objective, shared)
