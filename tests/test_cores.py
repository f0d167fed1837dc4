"""Every minimal core, with the correction sets, by MARCO (reproduce/cores.py).

Judged by the paper's candidate matrix on the model with constraints removed: every core
is infeasible and minimal, every correction set's complement has a grouping and is
maximal, cores differ, and every correction set meets every core (hitting-set duality).
"""

from __future__ import annotations

import pytest
from random_tasks import failing_seeds, restricted, seeded_case

from kfsem_csp import SolveStatus, all_cores
from kfsem_csp.verify.candidate_matrix import reference_groupings


def feasible_with(model, scene, ids) -> bool:
    return bool(reference_groupings(restricted(model, set(ids)), scene))


def check(model, scene, found):
    every = [c.id for c in model.constraints() if set(c.groups) <= set(model.object_groups)]
    cores = [frozenset(c.id for c in core) for core in found.cores]
    assert len(set(cores)) == len(cores)
    for core in cores:
        assert not feasible_with(model, scene, core)
        assert all(feasible_with(model, scene, core - {i}) for i in core)  # minimal
    for mcs in (frozenset(c.id for c in m) for m in found.corrections):
        kept = set(every) - mcs
        assert feasible_with(model, scene, kept)
        assert not any(feasible_with(model, scene, kept | {i}) for i in mcs)  # maximal
        assert all(mcs & core for core in cores)  # it meets every core


def test_stacking_case1_has_five_independent_reasons(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "case1")
    found = all_cores(model, scene, limit=20)
    assert found.status is SolveStatus.INFEASIBLE and found.complete
    assert sorted(sorted(c.id for c in core) for core in found.cores) == [
        ["distinct:c2-c3", "equal:c2-c3:color"],
        ["equal:c2-c3:color", "unary:c2:shape", "unary:c3:shape"],
        ["equal:c2-c3:color", "unary:c2:shape", "unary:c3:size"],
        ["equal:c2-c3:color", "unary:c2:size", "unary:c3:shape"],
        ["equal:c2-c3:color", "unary:c2:size", "unary:c3:size"]]
    check(model, scene, found)


def test_a_limit_cuts_the_list_and_says_so(bundled_models, bundled_scene):
    found = all_cores(bundled_models["serving"], bundled_scene("serving", "banana_on_plate"),
                      limit=3)
    assert len(found.cores) == 3 and not found.complete


def test_a_feasible_scene_has_no_core(bundled_models, bundled_scene):
    found = all_cores(bundled_models["stacking"], bundled_scene("stacking", "two_pairs"))
    assert found.status is SolveStatus.FEASIBLE and found.cores == ()


@pytest.mark.parametrize("seed", failing_seeds(6))
def test_random_cores_are_minimal_and_the_corrections_meet_them(seed):
    model, scene = seeded_case(seed)
    found = all_cores(model, scene, limit=4)
    assert found.status is SolveStatus.INFEASIBLE and found.cores
    check(model, scene, found)
