"""The constraints between two groups taken together (pair_sets.conjunction, reproduce/relations.py).

Each pair constraint alone may leave every object a partner while together they leave
none; a relation's pair set must be exactly the conjunction of its members' and narrow
to what the conjunction allows, not to what each allows.
"""

import numpy as np
import pytest
from builders import scene_of, toy

import kfsem_csp as kf
from kfsem_csp import pair_sets
from kfsem_csp.pair_sets import Filtered, KeyIntervals, SparsePairs, conjunction
from kfsem_csp.reproduce.compiler import compile_problem, selecting_constraints
from kfsem_csp.reproduce.masks import MaskCache
from kfsem_csp.reproduce.pruning import arc_consistency, propagate
from kfsem_csp.reproduce.relations import all_different_possible, cliques, relations_of

N = 30


def _codes(rng, name):
    key = rng.integers(-1, 4, N)
    bound = np.where(rng.random(N) < 0.1, -2, rng.integers(0, 4, N))
    return KeyIntervals(key, bound, bound, f"code:{name}", f"code:{name}")


def _interval(rng, name, bound_name, key=None):
    key = rng.integers(-1, 8, N) if key is None else key  # equal key names, equal keys
    low = rng.integers(0, 9, N)
    return KeyIntervals(key, low, low + rng.integers(-2, 5, N), f"rank:{name}", bound_name)


def _listed(rng):
    sources, targets = rng.integers(0, N, 300), rng.integers(0, N, 300)
    return SparsePairs.of(*np.unique(np.column_stack([sources, targets]), axis=0).T)


def _parts(rng, shape):
    sizes = rng.integers(-1, 8, N)
    make = {"codes": lambda k: _codes(rng, f"a{k}"),
            "same key": lambda k: _interval(rng, "size", f"line{k}", sizes),
            "other key": lambda k: _interval(rng, f"b{k}", f"order{k}"),
            "listed": lambda k: _listed(rng)}
    return [(make[kind](k), bool(backwards)) for k, (kind, backwards) in enumerate(shape)]


def _dense(part, backwards, rows, cols):
    return part.dense(cols, rows).T if backwards else part.dense(rows, cols)


SHAPES = [
    [("codes", 0), ("codes", 0)],
    [("codes", 0), ("same key", 0)],
    [("codes", 0), ("codes", 0), ("same key", 0), ("same key", 0)],
    [("same key", 0), ("other key", 0)],
    [("codes", 0), ("same key", 0), ("other key", 0)],
    [("listed", 0), ("codes", 0), ("same key", 0)],
    [("codes", 0), ("listed", 1)],
    [("codes", 1), ("same key", 0)],
    [("codes", 1), ("same key", 1)],
    [("codes", 0)],
]


@pytest.mark.parametrize("listing", ["listed", "filtered"])
@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: "+".join(f"{k}{'<' * b}" for k, b in s))
def test_a_conjunction_allows_exactly_the_pairs_every_part_allows(shape, listing, monkeypatch):
    if listing == "filtered":  # nothing may be listed to intersect: Filtered where it must
        monkeypatch.setattr(pair_sets, "MAX_LISTED", 0)
    for seed in range(8):
        rng = np.random.default_rng(seed)
        parts = _parts(rng, shape)
        rows = np.sort(rng.choice(N, 20, replace=False))
        cols = np.sort(rng.choice(N, 20, replace=False))
        together = conjunction(parts, rows, cols)
        expected = np.logical_and.reduce([_dense(p, b, rows, cols) for p, b in parts])
        assert np.array_equal(together.dense(rows, cols), expected)
        a, b = np.nonzero(expected)
        assert np.array_equal(np.column_stack(together.pairs(rows, cols)),
                              np.column_stack([rows[a], cols[b]]))
        assert together.contains(rows[a], cols[b]).all()
        kept_rows, kept_cols = together.narrow(rows, cols)
        if not isinstance(together, Filtered):  # exact: arc consistency on the conjunction
            assert np.array_equal(kept_rows, rows[expected.any(axis=1)])
            assert np.array_equal(kept_cols, cols[expected.any(axis=0)])
        else:  # sound: never drops an object with a partner
            assert set(rows[expected.any(axis=1)]) <= set(kept_rows)
            assert set(cols[expected.any(axis=0)]) <= set(kept_cols)
        which, partners = together.partners(rows, cols)
        assert np.array_equal(np.sort(rows[which] * N + partners), np.sort(rows[a] * N + cols[b]))


def test_key_intervals_of_equal_values_and_one_line_fold_into_key_intervals():
    rng = np.random.default_rng(0)
    parts = _parts(rng, [("codes", 0), ("codes", 0), ("same key", 0), ("same key", 0)])
    every = np.arange(N)
    assert isinstance(conjunction(parts, every, every), KeyIntervals)


def _joint_failure_scene():
    """Shape A only in sizes 8/6/4 cm, shape B only in 7/5/3 cm: every toy has a
    same-shape partner and a partner 1 cm smaller, never one toy that is both."""
    toys = [toy(f"O{k + 2}", 0.1 * k, 0.5, color="blue", shape=shape, size=size)
            for k, (shape, size) in enumerate([("A", 0.08), ("A", 0.06), ("A", 0.04),
                                               ("B", 0.07), ("B", 0.05), ("B", 0.03)])]
    table = toy("O1", 0.5, -0.3, color="red", shape="rectangle", size=0.3, z=0.0025,
                extent=(0.3, 0.12, 0.005))
    table["attributes"].update(category="furniture", instance="table")
    return scene_of(table, *toys)


def test_constraints_that_only_fail_together_empty_a_domain_before_any_search():
    model = kf.load_model("models/sorting.json")
    scene = _joint_failure_scene()
    masks = MaskCache(model, scene)
    constraints = [c for c in selecting_constraints(model)  # c2-c4 alone joins the two
                   if c.id not in ("equal:c4-c6:shape", "linear:c4-c6:size")]
    for dropped in ("equal:c2-c4:shape", "linear:c2-c4:size"):  # each alone: every toy kept
        candidates, _ = propagate(model.object_groups,
                                  [c for c in constraints if c.id != dropped], masks)
        assert all(v.size for v in candidates.values())
    candidates, pruned_by = propagate(model.object_groups, constraints, masks)
    assert any(v.size == 0 for v in candidates.values())
    assert {"equal:c2-c4:shape", "linear:c2-c4:size"} <= pruned_by
    explanation = kf.explain(model, scene)
    assert explanation.minimal
    assert {c.id for c in explanation.core} == {"equal:c2-c4:shape", "linear:c2-c4:size"}


def test_one_relation_per_pair_of_groups_and_one_per_identity():
    model = kf.load_model("models/sorting.json")
    relations = relations_of(selecting_constraints(model))
    with_sets = [r.ids for r in relations if r.has_pair_set]
    # the toys' category and instance equalities are implied by their domains, and kept
    assert with_sets == [("equal:c2-c4:category", "equal:c2-c4:instance", "equal:c2-c4:shape",
                          "linear:c2-c4:size"),
                         ("equal:c4-c6:category", "equal:c4-c6:instance", "equal:c4-c6:shape",
                          "linear:c4-c6:size")]
    identities = [r.ids for r in relations if not r.has_pair_set]
    assert all(len(ids) == 1 for ids in identities)
    assert len(identities) == sum(c.identity is not None for c in selecting_constraints(model))


def test_the_compiled_problem_holds_the_conjunction_of_each_pair():
    model = kf.load_model("models/sorting.json")
    scene = _joint_failure_scene()
    only = {"equal:c2-c4:shape", "linear:c2-c4:size"}
    problem = compile_problem(model, scene, only=only)
    # pruned to nothing by the two together (each alone leaves every toy a partner)
    assert problem.candidates["c2"].size == 0 or problem.candidates["c4"].size == 0
    assert problem.pruned_by == frozenset(only)


def test_all_different_is_possible_exactly_when_hall_s_condition_holds():
    rng = np.random.default_rng(0)
    for _ in range(300):
        k = int(rng.integers(1, 6))
        domains = [np.unique(rng.integers(0, 6, int(rng.integers(0, 5)))) for _ in range(k)]
        by_brute_force = any(len(set(choice)) == k for choice in
                             np.array(np.meshgrid(*domains)).reshape(k, -1).T) \
            if all(d.size for d in domains) else False
        assert all_different_possible(domains) == by_brute_force, domains


def test_groups_that_must_differ_among_too_few_objects_are_refuted_before_any_search():
    from kfsem_csp.model.constraints import DistinctObject

    groups = ("c2", "c3", "c4", "c5")
    distinct = [DistinctObject(groups=(a, b)) for k, a in enumerate(groups) for b in groups[k + 1:]]
    relations = relations_of(distinct)
    four_groups_three_objects = {g: np.array([3, 5, 8]) for g in groups}
    candidates, narrowed_by = arc_consistency(four_groups_three_objects, relations, masks=None)
    assert any(v.size == 0 for v in candidates.values())
    assert narrowed_by == {c.id for c in distinct}
    enough = {**four_groups_three_objects, "c5": np.array([3, 5, 8, 9])}
    candidates, narrowed_by = arc_consistency(enough, relations, masks=None)
    assert all(v.size for v in candidates.values()) and not narrowed_by


def test_the_cliques_of_groups_that_must_differ_are_networkx_s_maximal_cliques():
    import itertools

    import networkx as nx

    rng = np.random.default_rng(1)
    for _ in range(300):
        order = [f"c{k}" for k in range(int(rng.integers(1, 9)))]
        neighbours = {g: set() for g in order}
        graph = nx.Graph()
        graph.add_nodes_from(order)
        for a, b in itertools.combinations(order, 2):
            if rng.random() < 0.5:
                neighbours[a].add(b)
                neighbours[b].add(a)
                graph.add_edge(a, b)
        expected = sorted((sorted(c, key=order.index) for c in nx.find_cliques(graph)
                           if len(c) >= 2), key=lambda c: [order.index(g) for g in c])
        assert cliques(neighbours, order) == expected
