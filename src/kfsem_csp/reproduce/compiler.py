"""Stage 7: compile a task model and a scene into a CP-SAT problem.

One integer variable per object-selecting group, over scene-object indices
(objects sorted by id). Every learned constraint becomes one CP-SAT
constraint guarded by its own enforcement literal, so that a core of
literals maps straight back to graph elements.

Real numbers never reach the solver. Every predicate (a unary range, a
discrete equality, a linear relation within its tolerance, a spatial
relation) is evaluated in floating point with numpy, as a mask over objects
(unary) or over object pairs; CP-SAT receives only the allowed values
or allowed pairs, each as an auxiliary whose domain is the allowed values,
equal to ``x`` (unary) or to the flat pair index ``N*x_a + x_b`` (pairwise)
(``docs/reproduction.md``; measured faster than tables, element constraints
or domain constraints on the expression). Groups that must differ get guarded pairwise ``!=`` and, for
propagation, a redundant all-different over each clique of them enforced by
all of that clique's literals.

Each variable's domain is cut to the objects that pass its unary
constraints and survive arc consistency over the pairwise masks
(:func:`propagate`), and pair masks are computed only between such
candidates; this is exact while the compiled constraints hold. To explain, a
problem is compiled for a chosen subset of the constraints (``only``), so
switching a constraint off widens the domains instead of leaving a stale cut;
a shared :class:`MaskCache` computes each mask once and slices it.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import networkx as nx
import numpy as np
from ortools.sat.python import cp_model
from ortools.sat.python.cp_model_helper import IntVar

from ..deadline import Deadline
from ..errors import KfsemError, ProblemTooLargeError, SceneError
from ..geometry import relation_matrix
from ..model.task_model import Constraint, TaskModel
from ..precision import at_most, within
from ..records import Scene

__all__ = ["Guard", "CompiledProblem", "MaskCache", "SceneColumns", "scene_columns",
           "unary_mask", "pair_mask", "propagate", "encode", "compile_problem", "selecting_constraints",
           "MAX_MASK_CELLS", "MAX_ALLOWED_PAIRS"]

#: Largest pairwise mask (object pairs) built at once; a larger one is refused, not tried.
MAX_MASK_CELLS = 150_000_000
#: Largest number of allowed pairs handed to CP-SAT for one constraint.
MAX_ALLOWED_PAIRS = 30_000_000
#: Peak bytes per mask cell: the boolean mask and its block's temporaries.
_BYTES_PER_CELL = 2
#: Pair cells evaluated per block, so float temporaries stay small whatever the mask's size.
_BLOCK_CELLS = 4_000_000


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
    if not isinstance(model, TaskModel):
        raise KfsemError(f"expected a TaskModel, got {type(model).__name__}; learn one with "
                         "kfsem_csp.learn or read a model file with kfsem_csp.load_model(path)")
    if not isinstance(scene, Scene):
        raise KfsemError(f"expected a Scene, got {type(scene).__name__}; read a scene file "
                         "with kfsem_csp.load_scene(path)")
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
    return within(columns.numbers[name], data["low"], data["high"])


def pair_mask(columns: SceneColumns, constraint: Constraint, config, rows: np.ndarray,
              cols: np.ndarray) -> np.ndarray:
    """(len(rows), len(cols)) boolean: which object pairs satisfy a pairwise constraint.

    Rows are candidates of the constraint's source group, columns of its target.
    Attribute masks are evaluated in blocks of rows, so their temporaries stay
    a few megabytes whatever the scene's size.
    """
    data, scene = constraint.data, columns.scene
    if constraint.kind == "relation":
        return relation_matrix(data["relation"], scene.positions, scene.orientations,
                               scene.extents, rows, cols, config)
    mask = np.zeros((rows.size, cols.size), dtype=bool)
    step = max(1, _BLOCK_CELLS // max(1, cols.size))
    for start in range(0, rows.size, step):
        block = rows[start:start + step]
        mask[start:start + block.size] = _attribute_pairs(columns, constraint, block, cols)
    return mask


def _attribute_pairs(columns: SceneColumns, constraint: Constraint, rows: np.ndarray,
                     cols: np.ndarray) -> np.ndarray:
    data = constraint.data
    if constraint.kind == "equal":
        code = columns.codes[data["attribute"]]
        a, b = code[rows][:, None], code[cols][None, :]
        return (a == b) & (a >= 0)
    values = columns.numbers[data["attribute"]]
    b, a = values[rows][:, None], values[cols][None, :]
    with np.errstate(invalid="ignore", over="ignore"):
        residual = np.abs(a - (data["slope"] * b + data["intercept"]))
    return at_most(residual, data["tolerance"])


@dataclass(frozen=True, eq=False)
class Guard:
    """A compiled constraint: the model element, its literal and its mask."""

    constraint: Constraint
    literal: IntVar
    mask: np.ndarray | None  # unary (N,); pairwise (candidates of source, of target)


@dataclass(frozen=True, eq=False)
class CompiledProblem:
    """A CP-SAT model for one task model and scene."""

    cp_model: cp_model.CpModel
    groups: tuple[str, ...]
    variables: dict[str, IntVar]
    guards: tuple[Guard, ...]
    candidates: dict[str, np.ndarray]  # group -> object indices its domain allows
    columns: SceneColumns
    pruned_by: frozenset[str] = frozenset()  # ids of the constraints that cut the domains

    @property
    def literals(self) -> list[IntVar]:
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


class MaskCache:
    """Constraint masks for one scene, computed on demand and reused.

    A unary mask covers all N objects. A pairwise mask is computed for the
    candidate rows and columns asked for and kept; a later request within
    them is a slice, one outside them recomputes over the union. Compiling
    many constraint subsets of one scene (explanations) shares one cache.
    """

    def __init__(self, model: TaskModel, scene: Scene) -> None:
        self.columns = scene_columns(model, scene)
        self._config = model.config
        self._unary: dict[str, np.ndarray] = {}
        self._pairs: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def unary(self, constraint: Constraint) -> np.ndarray:
        """(N,) boolean mask of a unary constraint."""
        if constraint.id not in self._unary:
            self._unary[constraint.id] = unary_mask(self.columns, constraint)
        return self._unary[constraint.id]

    def pair(self, constraint: Constraint, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(len(rows), len(cols)) mask of a pairwise constraint; rows, cols sorted indices.

        Raises
        ------
        ProblemTooLargeError
            Before allocating, when the mask would exceed :data:`MAX_MASK_CELLS`.
        """
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        if rows.size == 0 or cols.size == 0:
            return np.zeros((rows.size, cols.size), dtype=bool)
        cached = self._pairs.get(constraint.id)
        if cached is None or not (np.isin(rows, cached[0]).all() and np.isin(cols, cached[1]).all()):
            if cached is not None:
                rows_all, cols_all = np.union1d(rows, cached[0]), np.union1d(cols, cached[1])
            else:
                rows_all, cols_all = rows, cols
            _refuse_if_too_large(self.columns.scene, constraint, rows_all.size, cols_all.size)
            mask = pair_mask(self.columns, constraint, self._config, rows_all, cols_all)
            cached = self._pairs[constraint.id] = (rows_all, cols_all, mask)
        all_rows, all_cols, mask = cached
        return mask[np.ix_(np.searchsorted(all_rows, rows), np.searchsorted(all_cols, cols))]


def _refuse_if_too_large(scene: Scene, constraint: Constraint, rows: int, cols: int) -> None:
    """Predict a mask's memory from its pair count and refuse it before allocating."""
    if rows * cols <= MAX_MASK_CELLS:
        return
    a, b = constraint.groups
    raise ProblemTooLargeError(
        f"scene '{scene.source or '<memory>'}' has {rows:,} candidate objects for {a} and "
        f"{cols:,} for {b}, so constraint '{constraint.id}' would compare {rows * cols:,} "
        f"object pairs (more than {MAX_MASK_CELLS:,}, about "
        f"{rows * cols * _BYTES_PER_CELL / 2**30:.0f} GiB); crop the scene to the objects "
        "the robot can reach, or remove objects that cannot be the task's")


def selecting_constraints(model: TaskModel) -> list[Constraint]:
    """The constraints a scene is searched with: those on object-selecting groups."""
    groups = set(model.object_groups)
    return [c for c in model.constraints() if set(c.groups) <= groups]


def propagate(groups, constraints: list[Constraint], masks: MaskCache,
              deadline: Deadline | None = None
              ) -> tuple[dict[str, np.ndarray], frozenset[str]]:
    """Candidate objects per group: unary filters, then arc consistency to a fixpoint.

    An object is dropped from a group when some constraint leaves it no
    partner among the other group's candidates, so the pair masks CP-SAT
    receives stay small (a plate with one fruit on it makes that fruit the
    only candidate for "the fruit on the plate" before any 2,000 x 2,000
    mask is built). Sound: only objects no grouping can use are dropped.

    Returns the candidates and the ids of the constraints that dropped any
    object: those alone reach the same domains, so with them an explanation
    needs none of the others to account for the pruning.
    """
    n = masks.columns.scene.n_objects
    alive = {g: np.ones(n, dtype=bool) for g in groups}
    pruned_by: set[str] = set()
    for c in constraints:
        if c.kind == "unary":
            mask = masks.unary(c)
            if not mask[alive[c.groups[0]]].all():
                pruned_by.add(c.id)
            alive[c.groups[0]] &= mask
    candidates = {g: np.flatnonzero(mask) for g, mask in alive.items()}
    pairs = [c for c in constraints if c.kind in ("equal", "linear", "relation")]
    same = [c for c in constraints if c.kind == "same_object"]
    changed = True
    while changed and all(v.size for v in candidates.values()):
        changed = False
        for c in sorted(pairs, key=lambda c: candidates[c.groups[0]].size
                        * candidates[c.groups[1]].size):
            if deadline is not None:
                deadline.check()
            a, b = c.groups
            mask = masks.pair(c, candidates[a], candidates[b])
            keep_a, keep_b = mask.any(axis=1), mask.any(axis=0)
            if not (keep_a.all() and keep_b.all()):
                candidates[a], candidates[b] = candidates[a][keep_a], candidates[b][keep_b]
                pruned_by.add(c.id)
                changed = True
        for c in same:
            a, b = c.groups
            both = np.intersect1d(candidates[a], candidates[b])
            if both.size < candidates[a].size or both.size < candidates[b].size:
                candidates[a] = candidates[b] = both
                pruned_by.add(c.id)
                changed = True
    return candidates, frozenset(pruned_by)


def _add_allowed(problem: cp_model.CpModel, expression, allowed: np.ndarray, name: str,
                 literal) -> None:
    """``literal => expression in allowed``, as ``aux == expression`` with aux over allowed.

    The auxiliary is determined by the group variables whenever the literal is
    true, so enumeration never repeats a grouping; a domain constraint on the
    expression itself was measured 100 to 1,000 times slower on scattered
    domains.
    """
    if allowed.size == 0:  # nothing allowed: the constraint can only be switched off
        problem.add_bool_or([literal.Not()])
        return
    aux = problem.new_int_var_from_domain(_domain(allowed), f"allowed:{name}")
    problem.add(aux == expression).only_enforce_if(literal)


def _add_pairwise(problem: cp_model.CpModel, variables, constraint: Constraint, mask: np.ndarray,
                  rows: np.ndarray, cols: np.ndarray, scene: Scene, literal) -> None:
    """Allowed object pairs in the flat encoding ``N*a + b``."""
    n = scene.n_objects
    a, b = (variables[g] for g in constraint.groups)
    count = int(np.count_nonzero(mask))
    if count > MAX_ALLOWED_PAIRS:
        raise ProblemTooLargeError(
            f"scene '{scene.source or '<memory>'}': constraint '{constraint.id}' allows "
            f"{count:,} object pairs (more than {MAX_ALLOWED_PAIRS:,}), too many to hand to "
            "the solver; crop the scene to the objects the robot can reach, or remove "
            "objects that cannot be the task's")
    ia, ib = np.nonzero(mask)
    allowed = np.sort(rows[ia].astype(np.int64) * n + cols[ib])
    _add_allowed(problem, n * a + b, allowed, constraint.id, literal)


def compile_problem(model: TaskModel, scene: Scene, *, only: set[str] | None = None,
                    masks: MaskCache | None = None,
                    deadline: Deadline | None = None) -> CompiledProblem:
    """Build the CP-SAT model: variables, guarded constraints, redundant all-different.

    Domains are cut by arc consistency over the compiled constraints
    (:func:`propagate`): exact while all of them hold, which is what search
    needs; ``CompiledProblem.pruned_by`` names the constraints that cut them,
    which an unsat core over the literals must be taken together with.

    Parameters
    ----------
    only
        Compile just the constraints with these ids (default: all of them).
    masks
        Reuse this cache of masks (its scene must be ``scene``).
    deadline
        Checked between masks; :class:`~kfsem_csp.deadline.TimeLimitReached`
        when it passes.
    """
    masks = masks or MaskCache(model, scene)
    if deadline is not None:
        deadline.check()
    constraints = [c for c in selecting_constraints(model) if only is None or c.id in only]
    groups = tuple(model.object_groups)
    candidates, pruned_by = propagate(groups, constraints, masks, deadline)
    return encode(groups, constraints, candidates, masks, deadline, pruned_by=pruned_by)


def encode(groups: tuple[str, ...], constraints: list[Constraint],
           candidates: dict[str, np.ndarray], masks: MaskCache,
           deadline: Deadline | None = None, *,
           pruned_by: frozenset[str] = frozenset()) -> CompiledProblem:
    """The CP-SAT encoding of constraints over groups whose domains are ``candidates``.

    The last pass of :func:`compile_problem`, for callers that pruned the
    domains themselves; ``candidates`` must not drop an object any grouping
    of ``constraints`` uses.
    """
    scene = masks.columns.scene
    problem = cp_model.CpModel()
    variables = {g: problem.new_int_var_from_domain(_domain(candidates[g]), g) for g in groups}
    guards = []
    for constraint in constraints:
        if deadline is not None:
            deadline.check()
        literal = problem.new_bool_var(constraint.id)
        mask = None
        if constraint.kind == "unary":
            mask = masks.unary(constraint)
            _add_allowed(problem, variables[constraint.groups[0]], np.flatnonzero(mask),
                         constraint.id, literal)
        elif constraint.kind in ("equal", "linear", "relation"):
            rows, cols = (candidates[g] for g in constraint.groups)
            mask = masks.pair(constraint, rows, cols)
            _add_pairwise(problem, variables, constraint, mask, rows, cols, scene, literal)
        elif constraint.kind == "same_object":
            a, b = (variables[g] for g in constraint.groups)
            problem.add(a == b).only_enforce_if(literal)
        else:
            a, b = (variables[g] for g in constraint.groups)
            problem.add(a != b).only_enforce_if(literal)
        guards.append(Guard(constraint, literal, mask))
    _add_all_different(problem, variables, guards)
    return CompiledProblem(problem, groups, variables, tuple(guards), candidates, masks.columns,
                           pruned_by)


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
