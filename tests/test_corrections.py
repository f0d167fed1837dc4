"""The fewest learned constraints to relax so that a scene has a grouping (reproduce/corrections.py).

Checked against the paper's candidate matrix on the model with constraints removed
(``random_tasks.restricted``), on every infeasible one of 40 seeded random tasks: a
returned set, relaxed, leaves a grouping (the first one is the correction's); relaxing any
proper subset leaves none; and (where that takes at most 60 checks) no set of one
constraint fewer works, so none smaller does.
"""

from __future__ import annotations

import itertools
import math

import pytest
from random_tasks import failing_seeds, restricted, seeded_case

from kfsem_csp import KfsemError, SolveStatus, corrections
from kfsem_csp.verify.candidate_matrix import reference_groupings


def relaxable(model):
    return [c for c in model.constraints() if c.kind not in ("same_object", "distinct_object")
            and set(c.groups) <= set(model.object_groups)]


def without(model, ids):
    return restricted(model, {c.id for c in model.constraints()} - set(ids))


def test_stacking_case1_relaxes_the_colour_and_uses_the_blue_cube_with_the_green_cylinder(
        bundled_models, bundled_scene):
    found = corrections(bundled_models["stacking"], bundled_scene("stacking", "case1"), limit=3)
    assert found.status is SolveStatus.FEASIBLE and found.needed and found.complete
    (only,) = found.items  # every other relaxation still leaves the cube or cylinder missing
    assert [c.id for c in only.relaxed] == ["equal:c2-c3:color"]
    assert only.solution.assignment == {"c2": "O2", "c3": "O1"}
    assert only.sentences() == ("relax: c2 and c3 must have the same color (equal:c2-c3:color)",
                                "then the scene has a grouping: c2 = O2, c3 = O1")
    assert [t.group for t in only.solution.targets] == ["c2", "c3"]


def test_a_feasible_scene_needs_no_correction(bundled_models, bundled_scene):
    found = corrections(bundled_models["stacking"], bundled_scene("stacking", "two_pairs"))
    assert found.status is SolveStatus.FEASIBLE and not found.needed and found.items == ()


@pytest.mark.parametrize("seed", failing_seeds())
def test_each_correction_works_is_minimal_and_none_is_smaller(seed):
    model, scene = seeded_case(seed)
    found = corrections(model, scene, limit=3)
    if found.status is SolveStatus.INFEASIBLE:  # only identities explain it: nothing to relax
        assert reference_groupings(without(model, [c.id for c in relaxable(model)]), scene) == []
        return
    assert found.status is SolveStatus.FEASIBLE and found.items
    sets = [frozenset(c.id for c in item.relaxed) for item in found.items]
    assert all(a == b or not a <= b for a in sets for b in sets)  # none contains another
    for item, relaxed in zip(found.items, sets):
        groupings = reference_groupings(without(model, relaxed), scene)
        assert groupings and groupings[0] == item.solution.assignment
        for member in relaxed:  # minimal: keep any one of them and nothing is left
            assert reference_groupings(without(model, relaxed - {member}), scene) == []
    # The first has the fewest: relaxing more never removes a grouping, so it is enough that
    # no set of one constraint fewer works (checked where there are at most 60 such sets).
    candidates = [c.id for c in relaxable(model)]
    if math.comb(len(candidates), len(sets[0]) - 1) <= 60:
        for subset in itertools.combinations(candidates, len(sets[0]) - 1):
            assert reference_groupings(without(model, subset), scene) == []
    assert [len(s) for s in sets] == sorted(len(s) for s in sets)


def test_weights_make_a_costly_constraint_the_last_to_relax(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "case1")
    costly = corrections(model, scene, weights={"equal:c2-c3:color": 100.0}, limit=2)
    assert [c.id for c in costly.items[0].relaxed] == ["equal:c2-c3:color"]  # still the only way
    with pytest.raises(KfsemError, match="the weight of 'equal:c2-c3:color' is -1"):
        corrections(model, scene, weights={"equal:c2-c3:color": -1})


def test_a_heavier_constraint_is_kept_when_a_lighter_set_will_do(bundled_models, bundled_scene):
    model, scene = bundled_models["serving"], bundled_scene("serving", "banana_on_plate")
    plain = corrections(model, scene)
    heavy = {c.id: 50.0 for c in plain.items[0].relaxed}
    other = corrections(model, scene, weights=heavy)
    assert other.items and set(c.id for c in other.items[0].relaxed) != set(heavy)
