"""Compilation pass 2: the cache of constraint masks over objects and pairs (reproduce/masks.py)."""

import numpy as np
import pytest
from builders import scene_of, toy

from kfsem_csp import ProblemTooLargeError, load_scene
from kfsem_csp.reproduce import masks as masks_module
from kfsem_csp.reproduce.masks import MaskCache
from kfsem_csp.reproduce.scene_typing import scene_columns

EVERYTHING = np.arange(4)


def four_objects():
    """Yellow cube, green cube, yellow cylinder, blue cylinder."""
    return scene_of(toy("O1", 0.0, 0.0, color="yellow", shape="cube", size=0.04),
                    toy("O2", 0.3, 0.0, color="green", shape="cube", size=0.04),
                    toy("O3", 0.0, 0.3, color="yellow", shape="cylinder", size=0.03),
                    toy("O4", 0.3, 0.3, color="blue", shape="cylinder", size=0.03))


def test_a_unary_mask_is_the_kinds_own_mask_over_every_object(stacking):
    cache = MaskCache(stacking, four_objects())
    columns = scene_columns(stacking, four_objects())
    for constraint in stacking.constraints():
        if constraint.kind == "unary":
            assert np.array_equal(cache.unary(constraint), constraint.object_mask(columns))
    assert cache.unary(stacking.constraint("unary:c2:shape")).tolist() == [True, True, False, False]


def test_a_pair_mask_is_the_kinds_own_mask(stacking):
    cache = MaskCache(stacking, four_objects())
    columns = scene_columns(stacking, four_objects())
    for constraint in stacking.constraints():
        if constraint.kind != "unary":
            expected = constraint.pair_mask(columns, EVERYTHING, EVERYTHING, stacking.config)
            assert np.array_equal(cache.pair(constraint, EVERYTHING, EVERYTHING), expected)


def test_the_cache_slices_within_and_recomputes_outside(stacking):
    cache = MaskCache(stacking, four_objects())
    equal = stacking.constraint("equal:c2-c3:color")
    # yellow, green, yellow, blue
    assert cache.pair(equal, [0, 1], [2, 3]).tolist() == [[True, False], [False, False]]
    assert cache.pair(equal, [1], [3]).tolist() == [[False]]
    assert cache.pair(equal, EVERYTHING, EVERYTHING).tolist() == [
        [True, False, True, False], [False, True, False, False],
        [True, False, True, False], [False, False, False, True]]


@pytest.mark.parametrize("rows, cols", [([0, 2], [2]), ([3], [0, 1, 3]), ([0, 1, 2, 3], [1])])
def test_a_slice_of_the_cache_equals_a_fresh_computation(stacking, rows, cols):
    cache = MaskCache(stacking, four_objects())
    for constraint in stacking.constraints():
        if constraint.kind != "unary":
            cache.pair(constraint, EVERYTHING, EVERYTHING)
            fresh = MaskCache(stacking, four_objects()).pair(constraint, rows, cols)
            assert np.array_equal(cache.pair(constraint, rows, cols), fresh)


def test_each_pair_set_is_computed_once(stacking, monkeypatch):
    cache = MaskCache(stacking, four_objects())
    equal = stacking.constraint("equal:c2-c3:color")
    calls = []
    original = type(equal).pair_set

    def counted(self, columns, rows, cols, config):
        calls.append((rows.tolist(), cols.tolist()))
        return original(self, columns, rows, cols, config)

    monkeypatch.setattr(type(equal), "pair_set", counted)
    cache.pair(equal, [0, 1], [2, 3])
    cache.pair(equal, [1], [2])  # within: a slice
    assert calls == [([0, 1], [2, 3])]
    cache.pair(equal, [2], [3])  # outside, but key intervals cover every object: reused
    assert calls == [([0, 1], [2, 3])]


def test_listed_pairs_are_computed_again_over_every_object_outside_what_they_cover(
        bundled_models, monkeypatch):
    serving = bundled_models["serving"]
    relation = serving.constraint("relation:c2-on-c4")
    cache = MaskCache(serving, load_scene("instances/serving/scenes/scene1.json"))
    calls = []
    original = type(relation).pair_set

    def counted(self, columns, rows, cols, config):
        calls.append((rows.tolist(), cols.tolist()))
        return original(self, columns, rows, cols, config)

    monkeypatch.setattr(type(relation), "pair_set", counted)
    cache.pair(relation, [0, 1], [2, 3])
    cache.pair(relation, [1], [2])  # within: a slice
    assert calls == [([0, 1], [2, 3])]
    cache.pair(relation, [4], [3])  # outside: computed once more, over every object
    everything = list(range(cache.columns.scene.n_objects))
    assert calls[1:] == [(everything, everything)]
    cache.pair(relation, [0], [4])
    assert len(calls) == 2


def test_an_empty_side_gives_an_empty_mask(stacking):
    cache = MaskCache(stacking, four_objects())
    equal = stacking.constraint("equal:c2-c3:color")
    assert cache.pair(equal, [], EVERYTHING).shape == (0, 4)
    assert cache.pair(equal, [1], []).shape == (1, 0)


def test_a_mask_too_large_is_refused_before_it_is_built(stacking, monkeypatch):
    monkeypatch.setattr(masks_module, "MAX_MASK_CELLS", 6)
    equal = stacking.constraint("equal:c2-c3:color")
    built = []
    original = type(equal).pair_set
    monkeypatch.setattr(type(equal), "pair_set",
                        lambda self, *args: built.append(1) or original(self, *args))
    cache = MaskCache(stacking, four_objects())
    assert cache.pair(equal, [0, 1, 2], [2, 3]).shape == (3, 2)  # 6 cells: allowed
    with pytest.raises(ProblemTooLargeError, match=r"4 candidate objects for c2 and 4 for c3.*"
                                                   r"'equal:c2-c3:color' would compare 16"):
        cache.pair(equal, EVERYTHING, EVERYTHING)
    assert len(built) == 1
    with pytest.raises(ProblemTooLargeError, match="crop the scene"):
        MaskCache(stacking, four_objects()).pair(equal, [0, 1, 2, 3], [0, 1])


def test_masks_are_computed_on_demand(stacking, monkeypatch):
    """Building a cache types the scene and evaluates no constraint yet."""
    shape = stacking.constraint("unary:c2:shape")
    monkeypatch.setattr(type(shape), "object_mask", lambda self, columns: pytest.fail("built"))
    cache = MaskCache(stacking, four_objects())
    assert cache.columns.scene.n_objects == 4


def test_a_one_object_scene(stacking):
    cache = MaskCache(stacking, scene_of(toy("O1", 0, 0, color="red", shape="ball", size=0.5)))
    assert cache.unary(stacking.constraint("unary:c2:shape")).tolist() == [False]
    assert cache.pair(stacking.constraint("distinct:c2-c3"), [0], [0]).tolist() == [[False]]
