"""Pair sets (kfsem_csp.pair_sets) allow exactly the pairs of each kind's float test.

Each kind's ``pair_mask`` is its dense definition, evaluated with numpy over every
pair; its ``pair_set`` must allow the same pairs in O(N + allowed pairs). Values are
drawn to sit on the bounds: exactly at a linear relation's tolerance or an ordering's
margin, one float step either side, and missing.
"""

import numpy as np
import pytest
from builders import scene_of, toy
from test_properties import clean_case

from kfsem_csp import LearningConfig, enumerate_groupings
from kfsem_csp.model.constraints import (
    EqualityChain,
    LinearRelation,
    OrderRelation,
    SpatialRelation,
)
from kfsem_csp.pair_sets import KeyIntervals, SparsePairs, first_true, value_ranks
from kfsem_csp.records import Scene
from kfsem_csp.reproduce import encoding
from kfsem_csp.reproduce.scene_typing import SceneColumns
from kfsem_csp.verify.candidate_matrix import reference_groupings

CONFIG = LearningConfig()
SEEDS = range(40)


def columns_of(numbers=None, codes=None, n=None, scene=None):
    n = n or len(next(iter((numbers or codes).values())))
    if scene is None:
        scene = Scene(tuple(f"O{i}" for i in range(n)), np.zeros((n, 3)),
                      np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), np.full((n, 3), 0.05), {}, "world")
    return SceneColumns(scene, codes or {}, {}, numbers or {})


def edge_values(rng, slope, intercept, tolerance, n=40):
    """Sources on a grid; targets at their centre, at the tolerance and one step beyond."""
    sources = rng.choice([0.02, 0.03, 0.04, 0.05, np.nan], size=n // 2)
    centre = slope * sources + intercept
    offsets = rng.choice([0.0, tolerance, -tolerance], size=n // 2)
    targets = centre + offsets
    steps = rng.integers(-3, 4, size=n // 2)
    targets = np.array([np.nextafter(t, np.inf * np.sign(s)) if s else t
                        for t, s in zip(targets, steps)])
    return rng.permutation(np.concatenate([sources, targets]))


def assert_same_pairs(constraint, columns, rng):
    n = columns.scene.n_objects
    every = np.arange(n)
    dense = constraint.pair_mask(columns, every, every, CONFIG)
    pairs = constraint.pair_set(columns, every, every, CONFIG)
    assert np.array_equal(pairs.dense(every, every), dense)
    for _ in range(5):  # random candidate subsets
        rows = np.flatnonzero(rng.random(n) < 0.5)
        cols = np.flatnonzero(rng.random(n) < 0.5)
        sub = dense[np.ix_(rows, cols)]
        assert np.array_equal(pairs.dense(rows, cols), sub)
        assert pairs.count(rows, cols) == int(sub.sum())
        a, b = pairs.pairs(rows, cols)
        ia, ib = np.nonzero(sub)
        assert a.tolist() == rows[ia].tolist() and b.tolist() == cols[ib].tolist()
        assert pairs.contains(rows[ia], cols[ib]).all()
        for r, c in ((rows, cols), (rows[:1], cols), (rows, cols[:1])):  # also one chosen
            part = dense[np.ix_(r, c)]
            kept_rows, kept_cols = pairs.narrow(r, c)
            assert kept_rows.tolist() == r[part.any(axis=1)].tolist()
            assert kept_cols.tolist() == c[part.any(axis=0)].tolist()
    return dense


@pytest.mark.parametrize("seed", range(30))
def test_a_linear_relation_allows_exactly_its_float_test(seed):
    rng = np.random.default_rng(seed)
    slope = float(rng.choice([1.0, -0.75, 0.0, 2.5, 1e-3]))
    intercept, tolerance = float(rng.uniform(-0.05, 0.1)), float(rng.choice([0.0, 0.005, 0.01]))
    values = edge_values(rng, slope, intercept, tolerance)
    relation = LinearRelation(groups=("a", "b"), attribute="size", slope=slope,
                              intercept=intercept, tolerance=tolerance, correlation=0.9)
    dense = assert_same_pairs(relation, columns_of({"size": values}), rng)
    assert dense.any()  # the draw puts targets on the relation


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("larger", [True, False])
def test_an_ordering_allows_exactly_its_float_test(seed, larger):
    rng = np.random.default_rng(seed)
    margin = float(rng.choice([0.0, 0.002, 0.01]))
    values = edge_values(rng, 1.0, margin if larger else -margin, 0.0)
    order = OrderRelation(groups=("a", "b"), attribute="size", larger=larger, margin=margin)
    dense = assert_same_pairs(order, columns_of({"size": values}), rng)
    assert dense.any() and not dense.all()


@pytest.mark.parametrize("seed", range(10))
def test_equal_values_allow_exactly_the_pairs_of_one_code(seed):
    rng = np.random.default_rng(seed)
    codes = rng.integers(-1, 4, size=30)  # -1: the value is missing
    equal = EqualityChain(groups=("a", "b"), attribute="color", chain=("a", "b"))
    dense = assert_same_pairs(equal, columns_of(codes={"color": codes}), rng)
    assert not dense[codes == -1].any() and not dense[:, codes == -1].any()


@pytest.mark.parametrize("relation", ["on", "has", "next_to"])
def test_a_spatial_relation_lists_exactly_its_mask(relation):
    rng = np.random.default_rng(3)
    objects = []
    for i in range(40):  # small boxes on, beside and away from a few large ones
        if i % 8 == 0:
            x, y = (float(v) for v in rng.uniform(0, 0.6, size=2).round(2))
            objects.append(toy(f"O{i}", x, y, color="red", shape="cube", size=0.2))
        elif i % 8 < 3:  # on the last large one
            dx, dy = (float(v) for v in rng.uniform(-0.08, 0.08, size=2).round(3))
            objects.append(toy(f"O{i}", x + dx, y + dy, z=0.22, color="red", shape="cube",
                               size=0.04))
        else:
            u, v = (float(w) for w in rng.uniform(0, 0.6, size=2).round(2))
            objects.append(toy(f"O{i}", u, v, color="red", shape="cube", size=0.04))
    scene = scene_of(*objects)
    spatial = SpatialRelation(groups=("a", "b"), relation=relation)
    dense = assert_same_pairs(spatial, columns_of(n=scene.n_objects, scene=scene), rng)
    assert dense.any()


def test_first_true_is_a_binary_search_per_source():
    distinct = np.array([0.0, 1.0, 2.0, 3.0])
    thresholds = np.array([-1.0, 0.5, 3.0, 9.0])
    found = first_true(distinct, np.arange(4), lambda v, who: v >= thresholds[who])
    assert found.tolist() == [0, 1, 3, 4]


def test_ranks_skip_missing_values():
    distinct, ranks = value_ranks(np.array([0.3, np.nan, 0.1, 0.3]))
    assert distinct.tolist() == [0.1, 0.3] and ranks.tolist() == [1, -1, 0, 1]


def test_an_empty_pair_list_contains_nothing():
    empty = SparsePairs.of([], [])
    assert not empty.contains(np.array([0]), np.array([0])).any()
    assert empty.narrow(np.array([0, 1]), np.array([2]))[0].size == 0


def test_key_intervals_name_their_arrays_for_sharing():
    equal = EqualityChain(groups=("a", "b"), attribute="color", chain=("a", "b"))
    pairs = equal.pair_set(columns_of(codes={"color": np.array([0, 1, -1])}),
                           np.arange(3), np.arange(3), CONFIG)
    assert isinstance(pairs, KeyIntervals) and pairs.low is pairs.high
    assert pairs.key_name == pairs.bound_name == "code:color"


@pytest.mark.parametrize("seed", SEEDS)
def test_the_element_encoding_finds_exactly_the_reference_groupings(seed, monkeypatch):
    """With every key interval handed to CP-SAT as elements (never listed pairs), the
    groupings are still exactly the candidate matrix's, in the same order."""
    model, scene = clean_case(seed)
    monkeypatch.setattr(encoding, "LISTED_PAIRS", -1)
    found = [s.assignment for s in enumerate_groupings(model, scene)]
    assert found == reference_groupings(model, scene)


def test_many_equal_pairs_are_handed_over_as_elements(stacking, monkeypatch):
    monkeypatch.setattr(encoding, "LISTED_PAIRS", 399)
    cubes = [toy(f"O{i}", 0.3 * i, 0, color="red", shape="cube", size=0.04) for i in range(20)]
    cylinders = [toy(f"P{i}", 0.3 * i, 1, color="red", shape="cylinder", size=0.03)
                 for i in range(20)]
    scene = scene_of(*cubes, *cylinders)
    from kfsem_csp.reproduce.compiler import compile_problem
    names = [v.name for v in compile_problem(stacking, scene).cp_model.proto.variables]
    assert "code:color[c2]" in names and "code:color[c3]" in names
    assert "allowed:equal:c2-c3:color" not in names
    assert len(list(enumerate_groupings(stacking, scene))) == 400
