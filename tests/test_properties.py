"""Invariants of reproduction on seeded random tasks (tests/random_tasks.py).

CP-SAT's groupings equal the paper's candidate-matrix reference (with the
identity relations, see kfsem_csp.verify.candidate_matrix); every grouping passes an
independent checker; every core is infeasible and minimal by brute force of
the reference; object order and repetition never change a result.
"""

import copy

import numpy as np
import pytest
from ortools.sat.python import cp_model
from random_tasks import random_case

from kfsem_csp import SceneError, SolveStatus, TaskModel, enumerate_groupings, explain, solve
from kfsem_csp.deadline import Deadline
from kfsem_csp.io.inputs import scene_from_dict
from kfsem_csp.reproduce.compiler import compile_problem, selecting_constraints
from kfsem_csp.reproduce.explanation import _first_core
from kfsem_csp.verify.candidate_matrix import reference_groupings
from kfsem_csp.verify.checker import violations

SEEDS = range(60)


def case(seed):
    return random_case(np.random.default_rng(seed))


def has_non_number(model, scene):
    return any(v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)))
               for name, kind in model.attributes.items() if kind == "continuous"
               for v in scene.attributes.get(name, ()))


def restricted(model: TaskModel, keep: set[str]) -> TaskModel:
    """The model with only the constraints named in ``keep``."""
    graph = copy.deepcopy(model.graph)
    for name, node in graph.nodes(data=True):
        if "unary" in node:
            node["unary"] = {a: e for a, e in node["unary"].items() if f"unary:{name}:{a}" in keep}
    graph.remove_edges_from([(u, v, k) for u, v, k in graph.edges(keys=True) if k not in keep])
    return TaskModel(graph)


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


@pytest.mark.parametrize("seed", SEEDS)
def test_cp_sat_equals_the_reference_and_every_grouping_checks(seed):
    model, scene = case(seed)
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


def infeasible_case(seed):
    """The first case drawn from ``seed``'s generator that has numbers only and no grouping."""
    rng = np.random.default_rng(seed)
    while True:
        model, scene = random_case(rng)
        if (not has_non_number(model, scene) and scene.n_objects and model.object_groups
                and not reference_groupings(model, scene)):
            return model, scene


def search_needed_case(seed):
    """An infeasible case that arc consistency cannot decide, so only CP-SAT's core can.

    Such scenes are rare among random ones (about 1 in 70), so they are made:
    objects are taken away from a feasible scene, in a random order, until no
    grouping is left; the case is kept when arc consistency still leaves every
    group an object (typically two groups that must differ left one object).
    """
    rng = np.random.default_rng(seed)
    while True:
        model, scene = random_case(rng)
        if (has_non_number(model, scene) or len(model.object_groups) < 2
                or not reference_groupings(model, scene)):
            continue
        for _ in range(20):
            kept = list(rng.permutation(scene.n_objects))
            while kept:
                kept.pop(0)
                smaller = scene_from_dict(as_document(scene, sorted(kept)))
                if not reference_groupings(model, smaller):
                    if kept and _propagation_leaves_every_group_an_object(model, smaller):
                        return model, smaller
                    break


def clean_case(seed):
    """The first case drawn from ``seed``'s generator whose continuous values are numbers."""
    rng = np.random.default_rng(seed)
    while True:
        model, scene = random_case(rng)
        if not has_non_number(model, scene):
            return model, scene


class _CoreSpy:
    """Counts CP-SAT's unsat-core requests, to prove the first core comes from CP-SAT."""

    def __init__(self, monkeypatch):
        self.calls = 0
        original = cp_model.CpSolver.sufficient_assumptions_for_infeasibility

        def counted(solver):
            self.calls += 1
            return original(solver)

        monkeypatch.setattr(cp_model.CpSolver, "sufficient_assumptions_for_infeasibility", counted)


def _propagation_leaves_every_group_an_object(model, scene):
    candidates = compile_problem(model, scene).candidates
    return all(candidates[g].size for g in model.object_groups)


def _assert_minimal_core_from_cp_sat(model, scene, monkeypatch):
    spy = _CoreSpy(monkeypatch)
    explanation = explain(model, scene)
    assert explanation.status is SolveStatus.INFEASIBLE and explanation.minimal
    if _propagation_leaves_every_group_an_object(model, scene):
        assert spy.calls >= 1  # the first core is CP-SAT's, not a guess
    core = {c.id for c in explanation.core}
    assert core and explanation.reasons
    assert reference_groupings(restricted(model, core), scene) == []
    for member in sorted(core):
        assert reference_groupings(restricted(model, core - {member}), scene) != [], member
    return explanation


@pytest.mark.parametrize("seed", SEEDS)
def test_every_core_is_infeasible_and_minimal(seed, monkeypatch):
    _assert_minimal_core_from_cp_sat(*infeasible_case(seed), monkeypatch)


SEARCH_SEEDS = range(20)


@pytest.mark.parametrize("seed", SEARCH_SEEDS)
def test_cores_that_need_a_search_are_cp_sat_cores_made_minimal(seed, monkeypatch):
    model, scene = search_needed_case(seed)
    explanation = _assert_minimal_core_from_cp_sat(model, scene, monkeypatch)
    assert len(explanation.core) >= 2  # no single constraint can be the reason here


def test_the_core_tests_see_cores_of_several_constraints():
    """The random cases are not all trivial: many of their cores have two or more members."""
    sizes = [len(explain(*infeasible_case(seed)).core) for seed in SEEDS]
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
    assert clean_case(seed)[0] == model  # learning is deterministic too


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
