"""Invariants of reproduction on seeded random tasks (tests/random_tasks.py).

CP-SAT's groupings equal the paper's candidate-matrix reference (with the
identity relations, see kfsem_csp.verify.candidate_matrix); every grouping passes an
independent checker; every core is infeasible and minimal by the reference; object
order and repetition never change a result.

Cases are memoised (``random_tasks.seeded_draw``; models and scenes are immutable), and
so is each infeasible case's explanation, with the number of CP-SAT core requests it
made: the modules and tests that read one seed learn and explain it once.
"""

import functools

import numpy as np
import pytest
from ortools.sat.python import cp_model
from random_tasks import random_scene, restricted, seeded_case, seeded_draw

from kfsem_csp import (
    Scene,
    SceneError,
    SolveStatus,
    demonstrations_from_dict,
    enumerate_groupings,
    explain,
    learn,
    scene_from_dict,
    solve,
    violations,
)
from kfsem_csp.deadline import Deadline
from kfsem_csp.reproduce import propagation_search
from kfsem_csp.reproduce.compiler import compile_problem, selecting_constraints
from kfsem_csp.reproduce.explanation import _first_core
from kfsem_csp.reproduce.masks import MaskCache
from kfsem_csp.reproduce.propagation_search import Undecided, first_grouping
from kfsem_csp.reproduce.pruning import propagate
from kfsem_csp.verify.candidate_matrix import reference_groupings

SEEDS = range(60)


def has_non_number(model, scene):
    return any(v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)))
               for name, kind in model.attributes.items() if kind == "continuous"
               for v in scene.attributes.get(name, ()))


def as_document(scene, order):
    objects = []
    for i in order:
        attributes = {a: values[i] for a, values in scene.attributes.items()
                      if values[i] is not None}
        objects.append({"id": scene.object_ids[i], "attributes": attributes,
                        "pose": {"position": dict(zip("xyz", scene.positions[i].tolist())),
                                 "orientation": dict(zip("xyzw", scene.orientations[i].tolist()))},
                        "extent": dict(zip("xyz", scene.extents[i].tolist()))})
    return {"format": "kfsem.scene/1", "frame": scene.frame, "objects": objects}


def subset(scene: Scene, kept: list[int]) -> Scene:
    """The scene with only the objects at the (sorted) indices ``kept``."""
    return Scene(tuple(scene.object_ids[i] for i in kept), scene.positions[kept],
                 scene.orientations[kept], scene.extents[kept],
                 {a: tuple(values[i] for i in kept) for a, values in scene.attributes.items()},
                 scene.frame)


@functools.cache
def infeasible_case(seed):
    """The first case of ``seed``'s stream that has numbers only and no grouping."""
    for k in range(1000):
        model, scene = seeded_case(seed, k)
        if (not has_non_number(model, scene) and scene.n_objects and model.object_groups
                and not reference_groupings(model, scene)):
            return model, scene
    raise AssertionError(f"seed {seed} draws no infeasible case")  # pragma: no cover


def clean_draw(seed):
    """The first draw of ``seed``'s stream whose continuous values are numbers."""
    for k in range(1000):
        draw = seeded_draw(seed, k)
        if not has_non_number(draw.model, draw.scene):
            return draw
    raise AssertionError(f"seed {seed} draws no clean case")  # pragma: no cover


def clean_case(seed):
    draw = clean_draw(seed)
    return draw.model, draw.scene


def arc_consistency_leaves_every_group_an_object(model, scene):
    candidates, _ = propagate(tuple(model.object_groups), selecting_constraints(model),
                              MaskCache(model, scene))
    return all(v.size for v in candidates.values())


SCENES_PER_MODEL = 5
REMOVAL_ORDERS = 5


@functools.cache
def search_needed_case(seed):
    """An infeasible case that arc consistency cannot decide, so only CP-SAT's core can.

    Such scenes are rare among random ones (about 1 in 70), so they are made:
    objects are taken away from a feasible scene, in a random order, until no
    grouping is left; the case is kept when arc consistency still leaves every
    group an object (typically two groups that must differ left one object).
    Each model of the seed's stream with two or more object groups is tried on its
    own scene and on a few more drawn for it, so fewer models need learning; every
    seed still gives a case of its own model.
    """
    for k in range(1000):
        draw = seeded_draw(seed, k)
        model = draw.model
        if len(model.object_groups) < 2:
            continue
        rng = np.random.default_rng((seed, k))
        for j in range(SCENES_PER_MODEL):
            scene = draw.scene if j == 0 else random_scene(rng, model, draw.document)
            if has_non_number(model, scene) or not reference_groupings(model, scene):
                continue
            for _ in range(REMOVAL_ORDERS):
                kept = list(rng.permutation(scene.n_objects))
                while kept:
                    kept.pop(0)
                    smaller = subset(scene, sorted(kept))
                    if not reference_groupings(model, smaller):
                        if kept and arc_consistency_leaves_every_group_an_object(model, smaller):
                            return model, smaller
                        break
    raise AssertionError(f"seed {seed} makes no case that needs a search")  # pragma: no cover


CASES = {"infeasible": infeasible_case, "search": search_needed_case}


def explain_counting_cores(model, scene):
    """``explain`` of a scene, and how many unsat cores it asked CP-SAT for."""
    calls = 0
    original = cp_model.CpSolver.sufficient_assumptions_for_infeasibility

    def counted(solver):
        nonlocal calls
        calls += 1
        return original(solver)

    cp_model.CpSolver.sufficient_assumptions_for_infeasibility = counted
    try:
        explanation = explain(model, scene)
    finally:
        cp_model.CpSolver.sufficient_assumptions_for_infeasibility = original
    return explanation, calls


@functools.cache
def explained(kind, seed):
    """:func:`explain_counting_cores` of a case (``CASES[kind](seed)``)."""
    return explain_counting_cores(*CASES[kind](seed))


@pytest.mark.parametrize("seed", SEEDS)
def test_cp_sat_equals_the_reference_and_every_grouping_checks(seed):
    model, scene = seeded_case(seed)
    if has_non_number(model, scene):
        with pytest.raises(SceneError, match="continuous attribute"):
            solve(model, scene)
        return
    found = [s.assignment for s in enumerate_groupings(model, scene)]
    assert found == reference_groupings(model, scene)
    for assignment in found:
        assert violations(model, scene, assignment) == []
    solution = solve(model, scene)
    if found:
        assert solution.status is SolveStatus.FEASIBLE and solution.assignment == found[0]
        assert solution.explanation is None
    else:
        assert solution.status is SolveStatus.INFEASIBLE
        assert solution.explanation is not None and solution.explanation.reasons


def proved_by_propagation(model, scene):
    """Whether the propagation search, within its budget, proves there is no grouping."""
    try:
        return first_grouping(compile_problem(model, scene)) is None
    except Undecided:
        return False


def _assert_minimal_core_from_cp_sat(kind, seed, explanation=None, core_requests=None):
    model, scene = CASES[kind](seed)
    if explanation is None:
        explanation, core_requests = explained(kind, seed)
    assert explanation.status is SolveStatus.INFEASIBLE and explanation.minimal
    if arc_consistency_leaves_every_group_an_object(model, scene):
        # the first core is CP-SAT's, or the propagation search proved none exists: never
        # a guess
        assert core_requests >= 1 or proved_by_propagation(model, scene)
    core = {c.id for c in explanation.core}
    assert core and explanation.reasons
    assert reference_groupings(restricted(model, core), scene) == []
    for member in sorted(core):
        assert reference_groupings(restricted(model, core - {member}), scene) != [], member
    return explanation


@pytest.mark.parametrize("seed", SEEDS)
def test_every_core_is_infeasible_and_minimal(seed):
    _assert_minimal_core_from_cp_sat("infeasible", seed)


#: Twelve distinct models whose cores arc consistency alone cannot find (a search must:
#: the propagation search, or CP-SAT when it gives up): each case costs a search for it
#: (about 0.4 s); twelve give cores of three to seven members over domains, relations,
#: linear relations and distinct objects.
SEARCH_SEEDS = range(12)


@pytest.mark.parametrize("seed", SEARCH_SEEDS)
def test_cores_that_need_a_search_are_cp_sat_cores_made_minimal(seed):
    explanation = _assert_minimal_core_from_cp_sat("search", seed)
    assert len(explanation.core) >= 2  # no single constraint can be the reason here


@pytest.mark.parametrize("seed", range(4))
def test_when_propagation_gives_up_the_first_core_is_cp_sat_s(seed, monkeypatch):
    """The same cases with the propagation search given no budget: CP-SAT names the first
    core, and the explanation is the same."""
    by_propagation = explained("search", seed)[0]  # before the budget is taken away
    monkeypatch.setattr(propagation_search, "DEAD_ENDS", -1)
    explanation, calls = explain_counting_cores(*CASES["search"](seed))
    assert calls >= 1
    _assert_minimal_core_from_cp_sat("search", seed, explanation, calls)
    assert [c.id for c in explanation.core] == [c.id for c in by_propagation.core]


def test_the_search_cases_are_undecided_by_arc_consistency_and_of_distinct_models():
    cases = [search_needed_case(seed) for seed in SEARCH_SEEDS]
    assert all(arc_consistency_leaves_every_group_an_object(*case) for case in cases)
    models = [model.to_dict() for model, _ in cases]
    assert all(models.count(m) == 1 for m in models)


def test_the_core_tests_see_cores_of_several_constraints():
    """The random cases are not all trivial: many of their cores have two or more members."""
    sizes = [len(explained("infeasible", seed)[0].core) for seed in SEEDS]
    assert sum(size >= 2 for size in sizes) >= len(SEEDS) // 4, sizes


@pytest.mark.parametrize("seed", range(0, 60, 3))
def test_object_order_never_changes_a_result(seed):
    model, scene = clean_case(seed)
    rng = np.random.default_rng(1000 + seed)
    shuffled = scene_from_dict(as_document(scene, rng.permutation(scene.n_objects)))
    original = [s.to_dict() for s in enumerate_groupings(model, scene)]
    assert [s.to_dict() for s in enumerate_groupings(model, shuffled)] == original
    assert explain(model, shuffled).to_dict() == explain(model, scene).to_dict()


@pytest.mark.parametrize("seed", range(0, 60, 5))
def test_the_same_input_gives_the_same_output(seed):
    model, scene = clean_case(seed)
    first = solve(model, scene).to_dict()
    assert solve(model, scene).to_dict() == first
    relearned = learn(demonstrations_from_dict(clean_draw(seed).document))
    assert relearned == model  # learning is deterministic too


@pytest.mark.parametrize("seed", range(0, 60, 2))
def test_the_first_core_is_a_true_reason_of_assumption_literals(seed):
    """google/or-tools#5141: with presolve on, a core may name literals never assumed."""
    model, scene = infeasible_case(seed)
    first = _first_core(compile_problem(model, scene), Deadline())
    assert first is not None
    assert first <= {c.id for c in selecting_constraints(model)}
    assert reference_groupings(restricted(model, first), scene) == []


@pytest.mark.parametrize("seed", range(0, 60, 4))
def test_a_feasible_scene_has_no_first_core(seed):
    model, scene = clean_case(seed)
    if reference_groupings(model, scene):
        assert _first_core(compile_problem(model, scene), Deadline()) is None
    else:
        assert _first_core(compile_problem(model, scene), Deadline())
