"""Benchmark: the reproduction engine on scenes where constraints only fail together (issue 26).

Prints measured figures and whether each target of issue 26 is met; asserts nothing, but
prints ``MISMATCH`` loudly when an answer disagrees with the numpy floor's.

Shapes, each at N = 100, 1,000, 10,000 and 100,000 objects:

* ``stacking``, ``sorting``, ``serving``: the project's ordinary shapes
  (``bench_scale.task_scene``, from ``bench_reproduction``'s generators);
* ``sorting-joint/none|highest``: toys of shape A only in sizes 8/6/4 cm and of shape B
  only in 7/5/3 cm, and a red table, so with ``models/sorting.json`` every toy has a
  same-shape partner and a partner 1 cm smaller, never one toy that is both; "highest" adds
  one grouping made of the highest ids (three cones of 6/5/4 cm and the table last);
* ``serving-joint/none|highest``: boxes of 8 fruits (4 x 2, neighbours next to each other)
  whose types match the plate's three fruits on instance, colour and size one attribute at
  a time, never on all three; "highest" adds a last box with two fruits, one of which
  matches a fourth fruit on the plate in all three (the plate last): exactly one grouping;
* ``heldout:TASK/VARIANT``: a colleague's generator, ``benchmarks/heldout_scenes.py``
  (``VARIANTS``, ``scene(task, n, variant, seed)``, ``expected(...)``), when it is there;
  otherwise "held-out generator not found" is printed.

Calls, each with ``--time-limit`` (30 s): ``kf.solve``, ``kf.enumerate_groupings`` (the
count, up to ``--count-limit``, 1,000, groupings) and ``kf.explain`` (its core's size and
whether it is minimal); with every engine the installed library accepts (an ``engine=``
keyword: "auto", "cp-sat", "search") as its own column. Times are the least of
``--rounds`` rounds in which the calls take turns (a call faster than 50 ms is run ten
more times in its round, the least kept; one slower than ``--slow`` seconds in the first
round is not repeated). Each child first runs every call once on the task's first bundled
scene, untimed (the library imports its modules on first use), and builds the scene's
typed columns before timing (the library keeps them on the Scene); every call builds
everything else itself.

Peers, given the same CSP built from the project's own masks (``MaskCache``: unary masks,
pair sets), their input building not timed:

* naive CP-SAT: one ``AddAllowedAssignments`` table per pair of groups (the pairs all of
  that pair's constraints allow), groups that must be one object merged into one
  variable, one ``AddAllDifferent`` over the groups that must differ, one worker, solved
  for one solution (the count: every solution, stopped at ``--count-limit``);
* python-constraint (``pip install python-constraint``, or ``.[bench]``): the same tables
  and all-different; "not installed" when it is not;
* the candidate matrix (``kfsem_csp.verify.candidate_matrix``, every grouping, its N x N
  tables included in its time: it builds them itself), not run where they would exceed
  ``MAX_MASK_CELLS``.

A peer's table whose smallest member would list more than ``--peer-max-pairs`` pairs is not
built (said so); a peer is run within ``--peer-timeout`` seconds and not at larger sizes of
a shape once it timed out.

The numpy floor (:class:`Floor`) decides the same question directly, from unary masks and
pair sets of its own (a ``MaskCache``, evaluated in the call): each group's candidates are
the conjunction of its unary masks; for every pair of groups the conjunction of all of its
constraints is evaluated at once (the equalities' value codes and one interval
constraint's ranks combined into one sorted key, so an object has a partner when its key
interval holds one: ``searchsorted``, never N x N; a spatial relation's listed pairs,
walked from the smaller side and filtered by the others; "different objects" by the
partner count; "same object" by intersection), and an object without a partner in some
pair is dropped, until nothing changes (arc consistency over the conjunctions: the pairs
without a spatial relation to a fixpoint first, then the spatial pair over the fewest
candidates, and again). No empty domain left, a search in group order (lowest object
first, the same arc consistency after each choice) finds the first grouping in the
library's lexicographic order, or counts them (a last free group adds all of its
candidates at once). ``explain``'s floor is a deletion filter: drop each constraint in
turn when the rest still have no grouping; what is left is a minimal core. The floor is
the bound of issue 26's targets on the joint-failure scenes; on the ordinary shapes, where
every spatial relation has to be listed among thousands of candidates, it can be slower
than the library. Its answers are checked against the library's and the peers': the
first grouping, the count, feasibility, the scene's count by construction, and that the
library's core has no grouping while the core less any one member has (both by the floor).

``--baseline REF`` times ``solve`` on the ordinary shapes with the library at git ref REF
(``git archive REF src`` extracted to a temporary directory and put first on PYTHONPATH)
beside the installed one, and prints new/old.

Every measurement runs in a child process (this script, hidden ``--child`` mode) with a
hard timeout; a child reports each finished call as one JSON line, so a stalled call loses
only what was still to come.

    python benchmarks/bench_engine.py [--quick] [--sizes 100,1000,10000,100000]
        [--shapes sorting-joint/none,...] [--rounds 3] [--time-limit 30] [--peer-timeout 30]
        [--baseline 5941848]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import inspect
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_reproduction as bench  # noqa: E402  (found through the line above)
import bench_scale  # noqa: E402

import kfsem_csp as kf  # noqa: E402
from kfsem_csp.model.constraints import ObjectConstraint, PairConstraint  # noqa: E402
from kfsem_csp.pair_sets import KeyIntervals, PairSet, SparsePairs  # noqa: E402
from kfsem_csp.reproduce.compiler import selecting_constraints  # noqa: E402
from kfsem_csp.reproduce.masks import MAX_MASK_CELLS, MaskCache  # noqa: E402
from kfsem_csp.reproduce.scene_typing import scene_columns  # noqa: E402
from kfsem_csp.verify.candidate_matrix import reference_groupings  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SIZES = (100, 1_000, 10_000, 100_000)
QUICK_SIZES = (100, 1_000)
ORDINARY = ("stacking", "sorting", "serving")
OWN_JOINT = ("sorting-joint/none", "sorting-joint/highest", "serving-joint/none",
             "serving-joint/highest")
HELDOUT_TASKS = ("sorting", "serving", "stacking")
ENGINES = ("auto", "cp-sat", "search")
CALLS = ("solve", "count", "explain")
PEERS = {"cpsat": "naive CP-SAT", "pc": "python-constraint", "matrix": "candidate matrix"}
#: Issue 26's targets: solve within 10x of the floor and <= 300 ms at 10,000 on the
#: joint-failure scenes; explain within 1 s at 1,000 and 3 s at 10,000.
FLOOR_RATIO = 10.0
SOLVE_SECONDS = {10_000: 0.3}
EXPLAIN_SECONDS = {1_000: 1.0, 10_000: 3.0}
JOINT_SIZES = (1_000, 10_000, 100_000)
#: A call faster than QUICK_CALL seconds is run QUICK_REPEATS more times in its round and
#: its least time kept: a 0.2 ms call varies more than that between two runs.
QUICK_CALL, QUICK_REPEATS = 0.05, 10
CELL_WIDTH = 48  # a table cell's longest reason


# ---------------------------------------------------------------------- the scenes


def _toy(oid: str, k: int, shape: str, size: float) -> dict:
    return bench.box(oid, (k % 50) * 0.2, (k // 50) * 0.2, size / 2,
                   {"category": "toy", "instance": "geometric", "color": "blue", "shape": shape,
                    "size": size}, (size,) * 3)


def sorting_joint(n: int, variant: str, seed: int = 0) -> dict:
    """n objects: toys of shape A (cube) in 8/6/4 cm and B (cylinder) in 7/5/3 cm, in random
    order, then ("highest") three cones of 6/5/4 cm, then the red table, last."""
    rng = np.random.default_rng(seed)
    grouping = [("cone", 0.06), ("cone", 0.05), ("cone", 0.04)] if variant == "highest" else []
    toys = max(0, n - 1 - len(grouping))
    shapes = rng.integers(0, 2, toys)
    sizes = np.array([(0.08, 0.06, 0.04), (0.07, 0.05, 0.03)])[shapes, rng.integers(0, 3, toys)]
    listed = [(("cube", "cylinder")[s], float(z)) for s, z in zip(shapes, sizes)] + grouping
    objects = [_toy(f"O{k + 1}", k, shape, size) for k, (shape, size) in enumerate(listed)]
    objects.append(bench.box(f"O{len(objects) + 1}", -1.0, -1.0, 0.0025,
                           {"category": "furniture", "instance": "table", "color": "red",
                            "shape": "rectangle", "size": 0.3}, (0.3, 0.12, 0.005)))
    return {"format": "kfsem.scene/1", "objects": objects}


#: Plate fruits (instance, colour, size); a box fruit of type k takes instance k, colour k+1
#: and size k+2, so it matches three plate fruits on one attribute each, none on all.
_PLATE_FRUITS = (("lemon", "yellow", 0.04), ("apple", "red", 0.045), ("orange", "orange", 0.05))
_MATCH = ("plum", "purple", 0.042)
_BOX = {"category": "furniture", "instance": "box", "color": "light brown", "shape": "rectangle",
        "size": 0.21}
_PER_BOX = 8  # fruits in a box: 4 x 2, 5.2 cm apart, so neighbours are next to each other


def _fruit(oid: str, x: float, y: float, z: float, kind: tuple[str, str, float]) -> dict:
    instance, color, size = kind
    return bench.box(oid, x, y, z + size / 2, {"category": "fruit", "instance": instance,
                                             "color": color, "shape": "sphere", "size": size},
                   (size,) * 3)


def serving_joint(n: int, variant: str, seed: int = 0) -> dict:
    """Boxes of 8 fruits (about n objects in all), each of a random mismatched type, then the
    plate's three fruits; "highest" then adds a last box with a mismatched fruit beside a
    matching one, and its match on the plate; the plate is last."""
    rng = np.random.default_rng(seed)
    mismatched = [(_PLATE_FRUITS[k][0], _PLATE_FRUITS[(k + 1) % 3][1], _PLATE_FRUITS[(k + 2) % 3][2])
                  for k in range(3)]
    objects: list[dict] = []

    def add(make: Callable[[str], dict]) -> None:
        objects.append(make(f"O{len(objects) + 1}"))

    def add_box(b: int, fruits: list[tuple[str, str, float]]) -> None:
        x, y = (b % 10) * 1.0 + 2.0, (b // 10) * 1.0 + 2.0
        add(lambda oid: bench.box(oid, x, y, 0.04, _BOX, (0.21, 0.15, 0.08)))
        for f, kind in enumerate(fruits):  # resting on the box's floor, 1 cm up
            add(lambda oid: _fruit(oid, x - 0.078 + 0.052 * (f % 4), y - 0.03 + 0.06 * (f // 4),
                                   0.01, kind))

    boxes = max(1, round((n - 8) / (_PER_BOX + 1)))
    for b in range(boxes):
        add_box(b, [mismatched[k] for k in rng.integers(0, 3, _PER_BOX)])
    for k, kind in enumerate(_PLATE_FRUITS):
        add(lambda oid: _fruit(oid, 0.44 + 0.06 * k, 0.27, 0.02, kind))
    if variant == "highest":
        add_box(boxes, [mismatched[0], _MATCH])
        add(lambda oid: _fruit(oid, 0.5, 0.34, 0.02, _MATCH))
    add(lambda oid: bench.box(oid, 0.5, 0.3, 0.01, {"category": "kitchen tool", "instance": "plate",
                                                  "color": "green", "shape": "rectangle",
                                                  "size": 0.26}, (0.26, 0.26, 0.02)))
    return {"format": "kfsem.scene/1", "objects": objects}


def heldout_module() -> Any | None:
    """benchmarks/heldout_scenes.py, or None when it is not there."""
    try:
        return importlib.import_module("heldout_scenes")
    except ModuleNotFoundError as error:
        if error.name != "heldout_scenes":
            raise
        return None


def all_shapes() -> list[str]:
    shapes = [*ORDINARY, *OWN_JOINT]
    heldout = heldout_module()
    if heldout is not None:
        shapes += [f"heldout:{task}/{variant}" for task in HELDOUT_TASKS
                   for variant in heldout.VARIANTS]
    return shapes


def task_of(shape: str) -> str:
    return shape.removeprefix("heldout:").split("/")[0].removesuffix("-joint")


def is_joint(shape: str) -> bool:
    """A joint-failure scene (issue 26's targets): ours and the held-out "none"/"highest"."""
    return shape in OWN_JOINT or (shape.startswith("heldout:")
                                  and shape.endswith(("/none", "/highest")))


def build_scene(shape: str, n: int, seed: int = 0) -> tuple[kf.Scene, int | None]:
    """The scene and how many groupings it has by construction (None: not known)."""
    if shape in ORDINARY:
        return bench_scale.task_scene(shape, n), None
    task, variant = shape.removeprefix("heldout:").split("/")
    if shape.startswith("heldout:"):
        heldout = heldout_module()
        if heldout is None:
            raise SystemExit("held-out generator not found (benchmarks/heldout_scenes.py)")
        return (kf.scene_from_dict(heldout.scene(task, n, variant, seed)),
                heldout.expected(task, n, variant, seed))
    make = sorting_joint if task == "sorting-joint" else serving_joint
    return kf.scene_from_dict(make(n, variant, seed)), {"none": 0, "highest": 1}[variant]


def load_model(task: str) -> kf.TaskModel:
    return kf.load_model(ROOT / "models" / f"{task}.json")


# ---------------------------------------------------------------------- the numpy floor


class FloorGaveUp(Exception):
    """The floor's search passed its deadline."""


def _combined(targets: list[np.ndarray], sources: list[np.ndarray], n_t: int, n_s: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """One int64 code per tuple of codes (one array per attribute, targets' and sources'),
    equal for equal tuples on both sides; renumbered when the product would overflow."""
    code_t, code_s = np.zeros(n_t, dtype=np.int64), np.zeros(n_s, dtype=np.int64)
    bound = 1
    for t, s in zip(targets, sources):
        radix = int(max(t.max(initial=0), s.max(initial=0))) + 1
        if bound * radix > 2**40:
            _, inverse = np.unique(np.concatenate([code_t, code_s]), return_inverse=True)
            code_t, code_s = inverse[:n_t].astype(np.int64), inverse[n_t:].astype(np.int64)
            bound = int(inverse.max(initial=0)) + 1
        code_t = code_t * radix + np.maximum(t, 0)
        code_s = code_s * radix + np.maximum(s, 0)
        bound *= radix
    return code_t, code_s


def _covered(start: np.ndarray, stop: np.ndarray, length: int, weights: np.ndarray | None = None
             ) -> np.ndarray:
    """Per position of a sorted column: how many [start, stop) ranges hold it (or the sum of
    their weights)."""
    opened = (np.bincount(start, weights, minlength=length + 1)
              - np.bincount(stop, weights, minlength=length + 1))
    return np.cumsum(opened[:-1])


@dataclass
class _Pair:
    """The constraints between two groups (a, b), as the floor evaluates them together."""

    a: str
    b: str
    masks: MaskCache
    members: list[tuple[PairConstraint, bool]] = field(default_factory=list)  # (c, reversed)
    same: bool = False
    distinct: bool = False
    keyed: list[KeyIntervals] = field(default_factory=list)  # oriented a -> b
    filters: list[tuple[PairSet, bool]] = field(default_factory=list)  # (set, reversed)

    @property
    def dear(self) -> bool:
        """Whether a spatial relation is among them: its pairs come from a k-d tree search,
        the dearest to list, so the floor narrows by the other pairs first."""
        return any(c.tag == "relation" for c, _ in self.members)

    def _sets(self, rows: np.ndarray, cols: np.ndarray) -> None:
        """The members' pair sets for these candidates (the cache lists a spatial relation's
        pairs once, among the candidates first asked about, and again only for others)."""
        self.keyed, self.filters = [], []
        for c, reverse in self.members:
            pairs = self.masks.pair_set(c, cols, rows) if reverse else self.masks.pair_set(
                c, rows, cols)
            if isinstance(pairs, KeyIntervals) and not reverse:
                self.keyed.append(pairs)
            else:
                self.filters.append((pairs, reverse))
        self.filters.sort(key=lambda f: not isinstance(f[0], SparsePairs))  # listed ones first

    def supported(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The candidates of a and of b that keep a partner under every constraint."""
        if rows.size == 0 or cols.size == 0:
            return rows[:0], cols[:0]
        if not self.members and not self.same:
            return self._distinct_only(rows, cols)
        self._sets(rows, cols)
        ranges = [k for k in self.keyed if k.low is not k.high]
        if self.same or self.filters or len(ranges) > 1:
            return self._listed(rows, cols)
        return self._keyed(rows, cols)

    def _distinct_only(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.distinct:
            return rows, cols
        if cols.size == 1:
            rows = rows[rows != cols[0]]
        if rows.size == 1:
            cols = cols[cols != rows[0]]
        return (rows, cols) if rows.size and cols.size else (rows[:0], cols[:0])

    def _keys(self, rows: np.ndarray, cols: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per target among cols one int64 key, per source among rows the [low, high] of keys
        it accepts, and which targets and sources have every value read (valid)."""
        equal = [k for k in self.keyed if k.low is k.high]
        ranged = [k for k in self.keyed if k.low is not k.high]
        targets, sources = [k.key[cols] for k in equal], [k.low[rows] for k in equal]
        valid_t = np.logical_and.reduce([t >= 0 for t in targets] + [np.ones(cols.size, bool)])
        valid_s = np.logical_and.reduce([s >= 0 for s in sources] + [np.ones(rows.size, bool)])
        code_t, code_s = _combined(targets, sources, cols.size, rows.size)
        if not ranged:
            return code_t, code_s, code_s, valid_t, valid_s
        r = ranged[0]
        key, low, high = r.key[cols], r.low[rows], r.high[rows]
        width = int(max(key.max(initial=0), 0)) + 2  # past every rank and every low
        high = np.minimum(high, width - 1)
        return (code_t * width + key, code_s * width + low, code_s * width + high,
                valid_t & (key >= 0), valid_s & (low >= 0))

    def _keyed(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key, low, high, valid_t, valid_s = self._keys(rows, cols)
        order = np.argsort(key[valid_t], kind="stable")
        by_key, keys = cols[valid_t][order], key[valid_t][order]
        start = np.searchsorted(keys, low, side="left")
        stop = np.maximum(start, np.searchsorted(keys, high, side="right"))
        stop = np.where(valid_s, stop, start)
        count = stop - start
        if not self.distinct:
            return rows[count > 0], np.sort(by_key[_covered(start, stop, keys.size) > 0])
        first = by_key[np.minimum(start, max(keys.size - 1, 0))] if keys.size else rows
        row_ok = (count >= 2) | ((count == 1) & (first != rows))
        cover = _covered(start, stop, keys.size)
        who = _covered(start, stop, keys.size, rows.astype(float))  # the one coverer's id
        col_ok = (cover >= 2) | ((cover == 1) & (who != by_key))
        return rows[row_ok], np.sort(by_key[col_ok])

    def _listed(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.same:
            a = b = np.intersect1d(rows, cols)
        elif self.filters:  # listed from the smaller side when the set is sorted by it
            first, reverse = self.filters[0]
            if not reverse and rows.size <= cols.size:
                which, b = first.partners(rows, cols)
                a = rows[which]
            elif reverse and cols.size <= rows.size:
                which, a = first.partners(cols, rows)
                b = cols[which]
            else:
                a, b = first.pairs(rows, cols) if not reverse else first.pairs(cols, rows)[::-1]
        else:
            which, b = self.keyed[0].partners(rows, cols)
            a = rows[which]
        keep = np.ones(a.size, dtype=bool)
        for k in self.keyed:
            keep &= k.contains(a, b)
        for pairs, reverse in self.filters:
            keep &= pairs.contains(b, a) if reverse else pairs.contains(a, b)
        if self.distinct:
            keep &= a != b
        return np.unique(a[keep]), np.unique(b[keep])


class Floor:
    """The numpy floor of one model and scene (see the module docstring), for any subset of
    its constraints (``only``: the deletion filter's case).

    Unary masks and pair sets come from a :class:`MaskCache` of its own, on demand: a pair
    set is only evaluated when arc consistency reaches its pair.
    """

    def __init__(self, model: kf.TaskModel, scene: kf.Scene, deadline: float = 30.0):
        self.groups = tuple(model.object_groups)
        self.constraints = selecting_constraints(model)
        self._n = scene.n_objects
        self._deadline = time.perf_counter() + deadline
        self._masks = MaskCache(model, scene)

    def _problem(self, only: set[str] | None) -> tuple[dict[str, np.ndarray], list[_Pair]]:
        chosen = [c for c in self.constraints if only is None or c.id in only]
        domains = {g: np.ones(self._n, dtype=bool) for g in self.groups}
        pairs: dict[frozenset[str], _Pair] = {}
        for c in chosen:
            if isinstance(c, ObjectConstraint):
                domains[c.group] &= self._masks.unary(c)
                continue
            assert isinstance(c, PairConstraint)
            pair = pairs.setdefault(frozenset(c.groups), _Pair(c.source, c.target, self._masks))
            if c.identity == "same":
                pair.same = True
            elif c.identity == "distinct":
                pair.distinct = True
            else:
                pair.members.append((c, (c.source, c.target) != (pair.a, pair.b)))
        return {g: np.flatnonzero(m) for g, m in domains.items()}, list(pairs.values())

    def _narrowed(self, domains: dict[str, np.ndarray], pairs: list[_Pair], touched: set[str]
                  ) -> set[str] | None:
        """One sweep over the pairs touching ``touched``: the groups it narrowed, in place
        (None: a domain emptied)."""
        changed: set[str] = set()
        for pair in pairs:
            if pair.a not in touched and pair.b not in touched:
                continue
            rows, cols = pair.supported(domains[pair.a], domains[pair.b])
            for group, new in ((pair.a, rows), (pair.b, cols)):
                if new.size == 0:
                    return None
                if new.size != domains[group].size:
                    domains[group] = new
                    changed.add(group)
        return changed

    def _consistent(self, domains: dict[str, np.ndarray], pairs: list[_Pair],
                    changed: set[str]) -> bool:
        """Arc consistency over the pairs' conjunctions from the ``changed`` groups' domains,
        in place: the pairs without spatial relations to a fixpoint, then the one pair with
        a spatial relation over the fewest candidates, and so on while anything is left to
        narrow (a relation is only listed when the cheaper pairs have not decided);
        False: a domain emptied."""
        if time.perf_counter() > self._deadline:
            raise FloorGaveUp
        cheap = [p for p in pairs if not p.dear]
        dear = [p for p in pairs if p.dear]
        due: list[_Pair] = []
        touched: set[str] | None = set(changed)
        while True:
            since: set[str] = set()
            while touched:
                since |= touched
                touched = self._narrowed(domains, cheap, touched)
                if touched is None:
                    return False
            due += [p for p in dear if p not in due and {p.a, p.b} & since]
            if not due:
                return all(d.size for d in domains.values())
            pair = min(due, key=lambda p: domains[p.a].size * domains[p.b].size)
            due.remove(pair)
            touched = self._narrowed(domains, [pair], {pair.a, pair.b})
            if touched is None:
                return False

    def _search(self, domains: dict[str, np.ndarray], pairs: list[_Pair], limit: int,
                changed: set[str]) -> Iterator[np.ndarray]:
        if not self._consistent(domains, pairs, changed):
            return
        free = [g for g in self.groups if domains[g].size > 1]
        if len(free) <= 1:  # every candidate of the one free group completes a grouping
            values = domains[free[0]] if free else np.zeros(1, dtype=np.int64)
            for value in values[:limit]:
                yield np.array([value if g in free else domains[g][0] for g in self.groups])
            return
        group = free[0]
        for value in domains[group]:
            if limit <= 0:
                return
            trial = dict(domains)
            trial[group] = np.array([value])
            for row in self._search(trial, pairs, limit, {group}):
                limit -= 1
                yield row

    def groupings(self, limit: int, only: set[str] | None = None) -> np.ndarray:
        """Up to ``limit`` groupings, lexicographic, as rows of object indices."""
        domains, pairs = self._problem(only)
        rows = list(self._search(domains, pairs, limit, set(self.groups)))
        return np.array(rows, dtype=np.int64).reshape(len(rows), len(self.groups))

    def feasible(self, only: set[str] | None = None) -> bool:
        return len(self.groupings(1, only)) > 0

    def core(self) -> list[str]:
        """A minimal core (deletion filter), or [] when there is a grouping."""
        kept = [c.id for c in self.constraints]
        if self.feasible(set(kept)):
            return []
        for cid in list(kept):
            rest = [k for k in kept if k != cid]
            if not self.feasible(set(rest)):
                kept = rest
        return kept


def floor_call(call: str, model: kf.TaskModel, scene: kf.Scene, count_limit: int,
               time_limit: float) -> Any:
    """The floor's answer to one call (its masks and pair sets built in the call)."""
    floor = Floor(model, scene, time_limit)
    if call == "solve":
        return floor.groupings(1)
    if call == "count":
        return len(floor.groupings(count_limit))
    return floor.core()


# ---------------------------------------------------------------------- the peers


@dataclass(frozen=True)
class PeerCsp:
    """The CSP the peers get: one variable per group (groups that must be one object
    share one), candidates, one table per pair of variables, the pairs that must differ."""

    variables: tuple[str, ...]
    candidates: dict[str, np.ndarray]
    tables: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]
    differ: frozenset[frozenset[str]]


class TooLarge(Exception):
    """A peer's input would list too many pairs."""


def _listed_pairs(constraints: list[tuple[PairConstraint, bool]], masks: MaskCache,
                  rows: np.ndarray, cols: np.ndarray, max_pairs: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The (row, col) pairs every constraint allows: the smallest one's pairs, listed in
    blocks of rows, filtered by the others."""
    sets = [(masks.pair_set(c, cols, rows) if reverse else masks.pair_set(c, rows, cols), reverse)
            for c, reverse in constraints]
    sizes = [s.count(cols, rows) if reverse else s.count(rows, cols) for s, reverse in sets]
    first = int(np.argmin(sizes))
    if sizes[first] > max_pairs:
        c = constraints[first][0]
        raise TooLarge(f"the smallest table of {c.source}-{c.target}, '{c.id}', has "
                       f"{sizes[first]:,} pairs (> --peer-max-pairs {max_pairs:,})")
    smallest, reverse = sets[first]
    if reverse:
        b, a = smallest.pairs(cols, rows)
    else:
        a, b = smallest.pairs(rows, cols)
    keep = np.ones(a.size, dtype=bool)
    for k, (pairs, backwards) in enumerate(sets):
        if k != first:
            keep &= pairs.contains(b, a) if backwards else pairs.contains(a, b)
    return a[keep], b[keep]


def peer_csp(model: kf.TaskModel, scene: kf.Scene, max_pairs: int) -> PeerCsp:
    masks = MaskCache(model, scene)
    constraints = selecting_constraints(model)
    groups = list(model.object_groups)
    merged = {g: g for g in groups}

    def root(g: str) -> str:
        while merged[g] != g:
            g = merged[g]
        return g

    for c in constraints:
        if isinstance(c, PairConstraint) and c.identity == "same":
            a, b = sorted((root(c.source), root(c.target)), key=groups.index)
            merged[b] = a
    variables = tuple(g for g in groups if root(g) == g)
    every = np.ones(scene.n_objects, dtype=bool)
    mask = {v: every.copy() for v in variables}
    for c in constraints:
        if isinstance(c, ObjectConstraint):
            mask[root(c.group)] &= masks.unary(c)
    candidates = {v: np.flatnonzero(m) for v, m in mask.items()}
    by_pair: dict[tuple[str, str], list[tuple[PairConstraint, bool]]] = {}
    differ: set[frozenset[str]] = set()
    for c in constraints:
        if not isinstance(c, PairConstraint) or c.identity == "same":
            continue
        a, b = root(c.source), root(c.target)
        if c.identity == "distinct":
            differ.add(frozenset((a, b)))
            continue
        if a == b:
            raise SystemExit(f"'{c.id}' binds two groups that are one object; not benchmarked")
        key = (a, b) if groups.index(a) < groups.index(b) else (b, a)
        by_pair.setdefault(key, []).append((c, key != (a, b)))
    tables = {key: _listed_pairs(listed, masks, candidates[key[0]], candidates[key[1]], max_pairs)
              for key, listed in by_pair.items()}
    return PeerCsp(variables, candidates, tables, frozenset(differ))


def _cliques(csp: PeerCsp) -> list[list[str]]:
    """The groups that must differ: one all-different over all of them when every pair of
    them must, else one per pair."""
    members = sorted({g for pair in csp.differ for g in pair}, key=csp.variables.index)
    complete = all(frozenset((a, b)) in csp.differ for i, a in enumerate(members)
                   for b in members[i + 1:])
    return [members] if complete else [sorted(p, key=csp.variables.index) for p in csp.differ]


class NaiveCpSat:
    """Naive CP-SAT: built once (not timed), solved per call."""

    def __init__(self, csp: PeerCsp, time_limit: float) -> None:
        from ortools.sat.python import cp_model

        self._cp_model, self._time_limit = cp_model, time_limit
        model = self.model = cp_model.CpModel()
        self.x = {v: model.NewIntVarFromDomain(
            cp_model.Domain.FromValues(csp.candidates[v].tolist()), v) for v in csp.variables}
        for (a, b), (rows, cols) in csp.tables.items():
            model.AddAllowedAssignments([self.x[a], self.x[b]],
                                        list(zip(rows.tolist(), cols.tolist())))
        for clique in _cliques(csp):
            model.AddAllDifferent([self.x[v] for v in clique])

    def _solver(self, every: bool) -> Any:
        solver = self._cp_model.CpSolver()
        solver.parameters.num_workers = 1
        solver.parameters.max_time_in_seconds = self._time_limit
        solver.parameters.enumerate_all_solutions = every
        return solver

    def solve(self) -> bool | None:
        status = self._solver(False).Solve(self.model)
        cp = self._cp_model
        return True if status in (cp.FEASIBLE, cp.OPTIMAL) else (
            False if status == cp.INFEASIBLE else None)

    def count(self, limit: int) -> int | None:
        cp = self._cp_model

        class Counter(cp.CpSolverSolutionCallback):
            def __init__(self) -> None:
                super().__init__()
                self.found = 0

            def on_solution_callback(self) -> None:
                self.found += 1
                if self.found >= limit:
                    self.StopSearch()

        counter = Counter()
        status = self._solver(True).Solve(self.model, counter)
        return counter.found if status != cp.UNKNOWN or counter.found >= limit else None


class PythonConstraint:
    """python-constraint on the same CSP: built once (not timed), solved per call."""

    def __init__(self, csp: PeerCsp) -> None:
        problem = self.problem = bench.python_constraint.Problem()
        for v in csp.variables:
            problem.addVariable(v, csp.candidates[v].tolist())
        for (a, b), (rows, cols) in csp.tables.items():
            allowed = set(zip(rows.tolist(), cols.tolist()))
            problem.addConstraint(lambda x, y, ok=allowed: (x, y) in ok, [a, b])
        for clique in _cliques(csp):
            problem.addConstraint(bench.python_constraint.AllDifferentConstraint(), clique)

    def solve(self) -> bool:
        return self.problem.getSolution() is not None

    def count(self, limit: int) -> int:
        found = 0
        for _ in self.problem.getSolutionIter():
            found += 1
            if found >= limit:
                break
        return found


# ---------------------------------------------------------------------- the child


class Alarm(Exception):
    """A peer's call passed --peer-timeout."""


@contextlib.contextmanager
def alarm(seconds: float) -> Iterator[None]:
    """Interrupt pure-Python work (python-constraint) after ``seconds``."""
    def ring(signum: int, frame: Any) -> None:
        raise Alarm

    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def engines() -> tuple[str, ...]:
    """The engines the installed library takes (``("",)``: it has no ``engine=``), those
    of ``--engines`` only when given (handed to the children through the environment)."""
    if "engine" not in inspect.signature(kf.solve).parameters:
        return ("",)
    chosen = os.environ.get(_ENGINES_VARIABLE)
    return tuple(chosen.split(",")) if chosen else ENGINES


_ENGINES_VARIABLE = "BENCH_ENGINE_ENGINES"


def emit(**report: Any) -> None:
    print(json.dumps(report), flush=True)


def kfsem_call(call: str, engine: str, model: kf.TaskModel, scene: kf.Scene,
               args: argparse.Namespace) -> Callable[[], dict]:
    """One timed library call, answering a dict of what it found."""
    extra = {"engine": engine} if engine else {}
    limit = args.time_limit

    def solve() -> dict:
        solution = kf.solve(model, scene, time_limit=limit, **extra)
        row = None
        if solution.feasible:
            row = [solution.assignment[g] for g in model.object_groups]
        return {"status": solution.status.value, "grouping": row}

    def count() -> dict:
        found = kf.enumerate_groupings(model, scene, limit=args.count_limit, time_limit=limit,
                                       **extra)
        return {"status": found.status.value, "count": len(found.indices())}

    def explain() -> dict:
        explanation = kf.explain(model, scene, time_limit=limit, **extra)
        return {"status": explanation.status.value, "core": [c.id for c in explanation.core],
                "minimal": explanation.minimal}

    return {"solve": solve, "count": count, "explain": explain}[call]


def floor_answer(call: str, model: kf.TaskModel, scene: kf.Scene,
                 args: argparse.Namespace) -> Callable[[], dict]:
    def run() -> dict:
        found = floor_call(call, model, scene, args.count_limit, args.time_limit)
        if call == "solve":
            row = [scene.object_ids[i] for i in found[0]] if len(found) else None
            return {"status": "feasible" if row else "infeasible", "grouping": row}
        if call == "count":
            return {"status": "feasible" if found else "infeasible", "count": found}
        return {"status": "infeasible" if found else "feasible", "core": found, "minimal": True}
    return run


def rounds_of(jobs: list[tuple[dict, Callable[[], dict]]], args: argparse.Namespace) -> None:
    """Run the jobs in turn for --rounds rounds, one JSON line per finished call (a fast one
    at its least of QUICK_REPEATS more); a job slower than --slow in a round, or that gave up,
    is not run again."""
    active = list(jobs)
    for round_ in range(args.rounds):
        still = []
        for label, job in active:
            start = time.perf_counter()
            try:
                answer = job()
            except FloorGaveUp:
                emit(**label, round=round_, problem=f"gave up (> {args.time_limit:g} s)")
                continue
            except Alarm:
                emit(**label, round=round_, problem=f"timed out (> {args.peer_timeout:g} s)")
                continue
            except kf.KfsemError as error:
                emit(**label, round=round_, problem=f"gave up: {str(error).split(';')[0]}")
                continue
            seconds = time.perf_counter() - start
            for _ in range(QUICK_REPEATS if seconds < QUICK_CALL else 0):  # a fast call's least
                start = time.perf_counter()
                job()
                seconds = min(seconds, time.perf_counter() - start)
            emit(**label, round=round_, seconds=seconds, answer=answer)
            if seconds <= args.slow:
                still.append((label, job))
        active = still


def warm_up(task: str, jobs: list[tuple[dict, Callable[[kf.TaskModel, kf.Scene],
                                                      Callable[[], dict]]]],
            args: argparse.Namespace) -> None:
    """Each job once on the task's first bundled scene, untimed: the library imports its
    modules on first use, which no round should pay."""
    model = load_model(task)
    scene = kf.load_scene(sorted((ROOT / "instances" / task / "scenes").glob("*.json"))[0])
    small = argparse.Namespace(**{**vars(args), "rounds": 1, "slow": 0.0})
    with contextlib.redirect_stdout(None):
        rounds_of([(label, make(model, scene)) for label, make in jobs], small)


def child_kfsem(shape: str, n: int, args: argparse.Namespace) -> None:
    """The library's calls with every engine, and the floor's (solve only in a baseline run)."""
    task = task_of(shape)
    model, (scene, expected) = load_model(task), build_scene(shape, n)
    columns = scene_columns(model, scene)
    if any(getattr(c, "relation", None) for c in selecting_constraints(model)):
        columns.boxes  # noqa: B018  (built once, as the typed columns: the scene keeps them)
    emit(objects=scene.n_objects, expected=expected, library=kf.__file__)
    calls = ["solve"] if args.solve_only else list(CALLS)
    makers: list[tuple[dict, Callable[[kf.TaskModel, kf.Scene], Callable[[], dict]]]] = []
    for call in calls:
        if not args.solve_only:
            makers.append(({"series": "floor", "call": call},
                           lambda m, s, call=call: floor_answer(call, m, s, args)))
        for engine in engines():
            makers.append(({"series": f"kfsem:{engine}", "call": call},
                           lambda m, s, call=call, engine=engine: kfsem_call(call, engine, m, s,
                                                                             args)))
    warm_up(task, makers, args)
    rounds_of([(label, make(model, scene)) for label, make in makers], args)


def child_peers(shape: str, n: int, args: argparse.Namespace) -> None:
    """The peers asked for (--peers), each call under --peer-timeout."""
    model, (scene, _) = load_model(task_of(shape)), build_scene(shape, n)
    emit(objects=scene.n_objects)
    wanted = args.peers.split(",")
    jobs: list[tuple[dict, Callable[[], dict]]] = []
    if "pc" in wanted and bench.python_constraint is None:
        for call in ("solve", "count"):
            emit(series="pc", call=call, round=0,
                 problem="not installed (pip install python-constraint)")
        wanted.remove("pc")
    built = args.peer_timeout * 4
    tabled = [p for p in ("cpsat", "pc") if p in wanted]
    try:
        with alarm(built):
            csp = peer_csp(model, scene, args.peer_max_pairs) if tabled else None
    except (TooLarge, Alarm) as error:
        reason = (f"input not built: {error}" if isinstance(error, TooLarge)
                  else f"input not built within {built:g} s")
        for peer in tabled:
            for call in ("solve", "count"):
                emit(series=peer, call=call, round=0, problem=reason)
        tabled = []
    for peer in tabled:
        try:
            with alarm(built):
                solver: Any = (NaiveCpSat(csp, args.peer_timeout) if peer == "cpsat"
                               else PythonConstraint(csp))
        except Alarm:
            for call in ("solve", "count"):
                emit(series=peer, call=call, round=0,
                     problem=f"input not built within {built:g} s")
            continue
        jobs += [({"series": peer, "call": "solve"},
                  _alarmed(lambda s=solver: {"status": _status(s.solve())}, args)),
                 ({"series": peer, "call": "count"},
                  _alarmed(lambda s=solver: _counted(s.count(args.count_limit)), args))]
    if "matrix" in wanted:
        cells = scene.n_objects ** 2
        if cells > MAX_MASK_CELLS:
            for call in ("solve", "count"):
                emit(series="matrix", call=call, round=0,
                     problem=f"not run (N x N tables of {cells:,} cells)")
        else:
            matrix = _alarmed(lambda: _counted(len(reference_groupings(model, scene))), args)
            jobs += [({"series": "matrix", "call": "solve"}, matrix),
                     ({"series": "matrix", "call": "count"}, matrix)]
    rounds_of(jobs, args)


def _alarmed(job: Callable[[], dict], args: argparse.Namespace) -> Callable[[], dict]:
    def run() -> dict:
        with alarm(args.peer_timeout):
            return job()
    return run


def _status(found: bool | None) -> str:
    return "unknown" if found is None else "feasible" if found else "infeasible"


def _counted(count: int | None) -> dict:
    return {"status": _status(None if count is None else count > 0), "count": count}


# ---------------------------------------------------------------------- the parent


@dataclass
class Measured:
    """The least time of the rounds one series' call reported, its answer, or why not."""

    seconds: float | None = None
    rounds: int = 0
    answer: dict | None = None
    problem: str | None = None


Table = dict[tuple[str, int], dict[tuple[str, str], Measured]]  # (shape, n) -> (series, call)


def run_child(kind: str, shape: str, n: int, args: argparse.Namespace, timeout: float,
              extra: list[str] | None = None, env: dict | None = None) -> list[dict]:
    """This script in --child mode; its JSON lines, also those before a timeout."""
    command = [sys.executable, str(Path(__file__).resolve()), "--child", kind, shape, str(n),
               "--rounds", str(args.rounds), "--time-limit", str(args.time_limit),
               "--peer-timeout", str(args.peer_timeout), "--count-limit", str(args.count_limit),
               "--slow", str(args.slow), "--peer-max-pairs", str(args.peer_max_pairs),
               *(extra or [])]
    problem = None
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              check=False, env=env)
        out, err = done.stdout, done.stderr
        if done.returncode != 0:
            problem = bench_scale.describe_death(done.returncode, err)
    except subprocess.TimeoutExpired as expired:
        out = (expired.stdout or b"").decode() if isinstance(expired.stdout, bytes) else (
            expired.stdout or "")
        problem = f"timed out (child killed after {timeout:g} s)"
    lines = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    if problem is not None:
        lines.append({"problem": problem})
    return lines


def collect(lines: list[dict], into: dict[tuple[str, str], Measured]) -> dict:
    """Fold a child's lines into per-(series, call) measurements; returns its header line."""
    header: dict = {}
    for line in lines:
        if "series" not in line:
            header.update(line)
            continue
        slot = into.setdefault((line["series"], line["call"]), Measured())
        if "problem" in line:
            slot.problem = slot.problem or line["problem"]
            continue
        slot.rounds += 1
        if slot.seconds is None or line["seconds"] < slot.seconds:
            slot.seconds, slot.answer = line["seconds"], line["answer"]
        slot.problem = None
    return header


def cell(m: Measured | None) -> str:
    if m is None:
        return "-"
    if m.seconds is None:  # the whole reason is in the "measured" line above the tables
        problem = m.problem or "-"
        return problem if len(problem) <= CELL_WIDTH else problem[:CELL_WIDTH - 3] + "..."
    status = (m.answer or {}).get("status", "")
    shown = bench_scale.milliseconds(m.seconds)
    if status == "unknown":
        return f"UNKNOWN {shown}"
    if "count" in (m.answer or {}):
        shown += f" ({m.answer['count']:,})"
    if "core" in (m.answer or {}) and status == "infeasible":
        core = m.answer["core"]
        shown += f" (core {len(core)}{'' if m.answer.get('minimal') else ', NOT minimal'})"
    return shown


def answered(m: Measured | None) -> bool:
    """A real answer (not UNKNOWN, not a failure)."""
    return (m is not None and m.seconds is not None
            and (m.answer or {}).get("status") not in (None, "unknown"))


def mismatches(shape: str, n: int, row: dict[tuple[str, str], Measured], expected: int | None,
               count_limit: int) -> list[str]:
    """Where an answer disagrees with the floor's (or the scene's construction)."""
    found = []
    for call in CALLS:
        floor = row.get(("floor", call))
        if not answered(floor):
            continue
        assert floor is not None and floor.answer is not None
        if call == "count" and expected is not None and floor.answer["count"] != min(
                expected, count_limit):
            found.append(f"{shape} N={n}: the floor counts {floor.answer['count']} groupings, "
                         f"the scene was built with {expected}")
        for (series, which), m in row.items():
            if which != call or series == "floor" or not answered(m):
                continue
            assert m.answer is not None
            if m.answer["status"] != floor.answer["status"]:
                found.append(f"{shape} N={n} {call}: {series} says {m.answer['status']}, "
                             f"the floor {floor.answer['status']}")
            elif call == "solve" and series.startswith("kfsem") and (
                    m.answer.get("grouping") != floor.answer["grouping"]):
                found.append(f"{shape} N={n} solve: {series} gives {m.answer.get('grouping')}, "
                             f"the floor's first grouping is {floor.answer['grouping']}")
            elif call == "count" and min(m.answer.get("count") or 0, count_limit) != min(
                    floor.answer["count"], count_limit):  # the candidate matrix counts all
                found.append(f"{shape} N={n} count: {series} counts {m.answer.get('count')}, "
                             f"the floor {floor.answer['count']}")
    return found


def check_cores(shape: str, n: int, row: dict[tuple[str, str], Measured]) -> list[str]:
    """The library's cores, checked by the floor: no grouping, and one without any member."""
    cores = {series: m.answer["core"] for (series, call), m in row.items()
             if call == "explain" and series.startswith("kfsem") and answered(m)
             and m.answer and m.answer["status"] == "infeasible"}
    if not cores:
        return []
    model, (scene, _) = load_model(task_of(shape)), build_scene(shape, n)
    floor = Floor(model, scene, deadline=300)
    found = []
    for series, core in cores.items():
        if floor.feasible(set(core)):
            found.append(f"{shape} N={n} explain: {series}'s core {core} has a grouping")
        spare = [cid for cid in core if not floor.feasible(set(core) - {cid})]
        if spare and row[(series, "explain")].answer.get("minimal"):
            found.append(f"{shape} N={n} explain: {series}'s core {core} is called minimal, "
                         f"but stays infeasible without {spare}")
    return found


def measure(args: argparse.Namespace) -> tuple[Table, dict[tuple[str, int], dict]]:
    table: Table = {}
    headers: dict[tuple[str, int], dict] = {}
    timed_out: dict[str, set[str]] = {}
    library_timeout = args.child_timeout
    for shape in args.shapes:
        for n in args.sizes:
            row = table.setdefault((shape, n), {})
            headers[(shape, n)] = collect(run_child("kfsem", shape, n, args, library_timeout), row)
            skipped = timed_out.setdefault(shape, set())
            peers = [p for p in PEERS if p not in skipped]
            for p in skipped:
                for call in ("solve", "count"):
                    row[(p, call)] = Measured(problem="not run (timed out at a smaller size)")
            peers_header: dict = {}
            if peers:
                timeout = args.peer_timeout * (8 + 2 * len(peers) * args.rounds) + 60
                peers_header = collect(run_child("peers", shape, n, args, timeout,
                                                 ["--peers", ",".join(peers)]), row)
            for p in peers:
                for call in ("solve", "count"):
                    m = row.get((p, call))
                    if m is not None and ((m.problem and "timed out" in m.problem) or (
                            m.answer or {}).get("status") == "unknown"):  # its own time limit
                        skipped.add(p)
                    elif m is None:
                        row[(p, call)] = Measured(problem=peers_header.get(
                            "problem", "not reported (the child failed)"))
            header = headers[(shape, n)]
            problems = mismatches(shape, n, row, header.get("expected"), args.count_limit)
            problems += check_cores(shape, n, row)
            for problem in problems:
                print(f"!!! MISMATCH: {problem}", flush=True)
            shown = "; ".join(f"{series} {call} {cell(m)}" for (series, call), m in row.items())
            print(f"  measured {shape} N={n:,} ({header.get('objects', '?')} objects)"
                  + (f": {header['problem']}" if "problem" in header else "") + f": {shown}",
                  flush=True)
    return table, headers


def kfsem_series(table: Table) -> list[str]:
    return sorted({s for row in table.values() for s, _ in row if s.startswith("kfsem")})


def ratio(a: Measured | None, b: Measured | None) -> str:
    if a is None or b is None or a.seconds is None or b.seconds is None or b.seconds == 0:
        return "-"
    return f"{a.seconds / b.seconds:,.1f}x"


def best_peer(row: dict[tuple[str, str], Measured], call: str) -> Measured | None:
    done = [row[(p, call)] for p in PEERS if answered(row.get((p, call)))]
    return min(done, key=lambda m: m.seconds or 0.0) if done else None


def print_tables(table: Table, headers: dict[tuple[str, int], dict], count_limit: int) -> None:
    ours = kfsem_series(table)
    for call in CALLS:
        peers = [] if call == "explain" else list(PEERS)
        columns = [*ours, *peers, "floor"]
        names = [s.replace("kfsem:", "kfsem ").strip() for s in ours]
        names += [PEERS[p] for p in peers] + ["numpy floor"]
        for s in ours:
            names.append(f"{s.replace('kfsem:', 'kfsem ').strip()}/floor")
            if peers:
                names.append(f"{s.replace('kfsem:', 'kfsem ').strip()}/best peer")
        print(f"\n{call} (least of the rounds; count up to {count_limit:,} groupings)")
        print("| shape | N | " + " | ".join(names) + " |")
        print("|" + " --- |" * (len(names) + 2))
        for (shape, n), row in table.items():
            cells = [cell(row.get((s, call))) for s in columns]
            for s in ours:
                cells.append(ratio(row.get((s, call)), row.get(("floor", call))))
                if peers:
                    cells.append(ratio(row.get((s, call)), best_peer(row, call)))
            objects = headers[(shape, n)].get("objects", n)
            print(f"| {shape} | {objects:,} | " + " | ".join(cells) + " |")


def print_targets(table: Table) -> None:
    print("\nTargets (issue 26):")
    for series in kfsem_series(table):
        name = series.replace("kfsem:", "kfsem ").strip()

        def line(what: str, failures: list[str], checked: int) -> None:
            verdict = "met" if not failures and checked else "not met" if failures else "n/a"
            detail = "; ".join(failures[:6]) + (f"; ... {len(failures) - 6} more"
                                                if len(failures) > 6 else "")
            print(f"  [{name}] {what}: {verdict} ({checked} checked)"
                  + (f": {detail}" if detail else ""))

        failures, checked = [], 0
        for (shape, n), row in table.items():
            if is_joint(shape) and n in JOINT_SIZES:
                checked += 1
                m, floor = row.get((series, "solve")), row.get(("floor", "solve"))
                if not answered(m) or not answered(floor) or (
                        m.seconds > FLOOR_RATIO * floor.seconds):
                    failures.append(f"{shape} N={n:,} {cell(m)} vs floor {cell(floor)}")
        line(f"solve within {FLOOR_RATIO:g}x of the floor on joint-failure scenes at 1,000, "
             "10,000, 100,000", failures, checked)
        failures, checked = [], 0
        for (shape, n), row in table.items():
            if is_joint(shape) and n in SOLVE_SECONDS:
                checked += 1
                m = row.get((series, "solve"))
                if not answered(m) or m.seconds > SOLVE_SECONDS[n]:
                    failures.append(f"{shape} N={n:,} {cell(m)}")
        line("solve <= 300 ms at 10,000 on joint-failure scenes", failures, checked)
        failures, checked = [], 0
        for (shape, n), row in table.items():
            floor = row.get(("floor", "solve"))
            if answered(floor) and floor.answer["status"] == "feasible":
                for call in ("solve", "count"):
                    checked += 1
                    m = row.get((series, call))
                    if not answered(m):
                        failures.append(f"{shape} N={n:,} {call} {cell(m)}")
        line("never UNKNOWN within the time limit where a grouping exists", failures, checked)
        failures, checked = [], 0
        for (shape, n), row in table.items():
            if n in EXPLAIN_SECONDS and answered(row.get(("floor", "explain"))) and row[
                    ("floor", "explain")].answer["status"] == "infeasible":
                checked += 1
                m = row.get((series, "explain"))
                if (not answered(m) or not m.answer.get("minimal")
                        or m.seconds > EXPLAIN_SECONDS[n]):
                    failures.append(f"{shape} N={n:,} {cell(m)}")
        line("explain gives a minimal core within 1 s at 1,000 and 3 s at 10,000", failures,
             checked)
        failures, checked = [], 0
        for (shape, n), row in table.items():
            for call in ("solve", "count"):
                peer = best_peer(row, call)
                if peer is None:
                    continue
                checked += 1
                m = row.get((series, call))
                if not answered(m) or m.seconds >= peer.seconds:
                    failures.append(f"{shape} N={n:,} {call} {cell(m)} vs best peer {cell(peer)}")
        line("ahead of every peer that answered, on every shape and size", failures, checked)


def baseline(args: argparse.Namespace) -> None:
    """solve on the ordinary shapes, the installed library beside the one at --baseline."""
    ordinary = [s for s in args.shapes if s in ORDINARY] or list(ORDINARY)
    with tempfile.TemporaryDirectory() as temporary:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline, "src"],
                                 capture_output=True, check=False)
        if archive.returncode != 0:
            print(f"baseline: git archive {args.baseline} failed: "
                  f"{archive.stderr.decode().strip()}")
            return
        subprocess.run(["tar", "-x", "-C", temporary], input=archive.stdout, check=True)
        old_env = {**os.environ, "PYTHONPATH": str(Path(temporary) / "src")}
        print(f"\nOrdinary shapes, solve, this library against {args.baseline} (new/old; "
              "target <= 1.0 within noise):")
        print("| shape | N | new | old | new/old |")
        print("| --- | --- | --- | --- | --- |")
        for shape in ordinary:
            for n in args.sizes:
                new: dict[tuple[str, str], Measured] = {}
                old: dict[tuple[str, str], Measured] = {}
                header: dict = {}
                for _ in range(2):  # new, old, new, old: the machine's drift falls on both
                    header = collect(run_child("kfsem", shape, n, args, args.child_timeout,
                                               ["--solve-only"]), new) or header
                    old_header = collect(run_child("kfsem", shape, n, args, args.child_timeout,
                                                   ["--solve-only"], old_env), old)
                if not str(old_header.get("library", "")).startswith(temporary):
                    print(f"baseline: the old run imported {old_header.get('library')}, not "
                          f"the archive; no comparison")
                    return
                a = next((m for (s, c), m in new.items() if c == "solve"), None)
                b = next((m for (s, c), m in old.items() if c == "solve"), None)
                print(f"| {shape} | {header.get('objects', n):,} | {cell(a)} | {cell(b)} | "
                      f"{ratio(a, b)} |", flush=True)


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    sizes = lambda text: [int(p.replace("_", "")) for p in bench_scale.comma_list(text)]
    parser.add_argument("--sizes", type=sizes,
                        default=None, help="comma list of object counts (default "
                        "100,1000,10000,100000; --quick 100,1000)")
    parser.add_argument("--shapes", type=bench_scale.comma_list, default=None,
                        help="comma list of shapes (default: all; see the docstring)")
    parser.add_argument("--rounds", type=int, default=None,
                        help="interleaved rounds, least time kept (default 3; --quick 1)")
    parser.add_argument("--time-limit", type=float, default=30.0,
                        help="time_limit of each library call and the floor's (default 30)")
    parser.add_argument("--peer-timeout", type=float, default=30.0,
                        help="seconds per peer call (default 30)")
    parser.add_argument("--peer-max-pairs", type=int, default=20_000_000,
                        help="largest table listed for a peer (default 20,000,000 pairs)")
    parser.add_argument("--count-limit", type=int, default=1_000,
                        help="groupings counted at most (default 1,000)")
    parser.add_argument("--slow", type=float, default=5.0,
                        help="a call slower than this (s) in a round is not repeated (default 5)")
    parser.add_argument("--child-timeout", type=float, default=900.0,
                        help="hard timeout of the library's child process (default 900 s)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: sizes 100,1000, one round")
    parser.add_argument("--engines", default=None, metavar="LIST",
                        help="comma list of the library's engines to time (default: all)")
    parser.add_argument("--baseline", metavar="REF", default=None,
                        help="also time solve on the ordinary shapes with the library at git REF")
    parser.add_argument("--child", nargs=3, metavar=("KIND", "SHAPE", "N"), help=argparse.SUPPRESS)
    parser.add_argument("--peers", default=",".join(PEERS), help=argparse.SUPPRESS)
    parser.add_argument("--solve-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.engines:
        unknown = set(args.engines.split(",")) - set(ENGINES)
        if unknown:
            parser.error(f"--engines: unknown {', '.join(sorted(unknown))}; give some of "
                         + ", ".join(ENGINES))
        os.environ[_ENGINES_VARIABLE] = args.engines
    if args.sizes is None:
        args.sizes = list(QUICK_SIZES if args.quick else DEFAULT_SIZES)
    if args.rounds is None:
        args.rounds = 1 if args.quick else 3
    known = all_shapes()
    if args.shapes is None:
        args.shapes = known
    unknown = [s for s in args.shapes if s not in known]
    if unknown:
        parser.error(f"unknown shapes {unknown}; give some of {','.join(known)}")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_arguments(argv)
    if args.child is not None:
        kind, shape, n = args.child
        (child_kfsem if kind == "kfsem" else child_peers)(shape, int(n), args)
        return
    print(f"machine: {bench_scale.machine()}")
    shown = ", ".join(engines()) if engines()[0] else "one (the library has no engine= keyword)"
    print(f"library: {kf.__file__}; engines: {shown}")
    if heldout_module() is None:
        print("held-out generator not found (benchmarks/heldout_scenes.py): its shapes are left out")
    if bench.python_constraint is None:
        print("python-constraint: not installed (pip install python-constraint)")
    table, headers = measure(args)
    print_tables(table, headers, args.count_limit)
    print_targets(table)
    if args.baseline:
        baseline(args)


if __name__ == "__main__":
    main()
