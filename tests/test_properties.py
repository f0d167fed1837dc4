"""Invariants of reproduction on seeded random tasks (tests/random_tasks.py).

CP-SAT's groupings equal the paper's candidate-matrix reference (with the
identity relations, see kfsem_csp.reference); every grouping passes an
independent checker; every core is infeasible and minimal by brute force of
the reference; object order and repetition never change a result.
"""

import copy

import numpy as np
import pytest
from random_tasks import random_case

from kfsem_csp import SceneError, SolveStatus, TaskModel, enumerate_groupings, explain, solve
from kfsem_csp.checker import violations
from kfsem_csp.loading import scene_from_dict
from kfsem_csp.reference import reference_groupings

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


@pytest.mark.parametrize("seed", SEEDS)
def test_every_core_is_infeasible_and_minimal(seed):
    model, scene = case(seed)
    if has_non_number(model, scene):
        return
    explanation = explain(model, scene)
    if reference_groupings(model, scene):
        assert explanation.empty
        return
    core = {c.id for c in explanation.core}
    if not core:  # only an empty scene has no core
        assert scene.n_objects == 0
        return
    assert reference_groupings(restricted(model, core), scene) == []
    for member in sorted(core):
        assert reference_groupings(restricted(model, core - {member}), scene) != [], member


@pytest.mark.parametrize("seed", range(0, 60, 3))
def test_object_order_never_changes_a_result(seed):
    model, scene = case(seed)
    if has_non_number(model, scene):
        return
    rng = np.random.default_rng(1000 + seed)
    shuffled = scene_from_dict(as_document(scene, rng.permutation(scene.n_objects)))
    original = [s.to_dict() for s in enumerate_groupings(model, scene)]
    assert [s.to_dict() for s in enumerate_groupings(model, shuffled)] == original
    assert explain(model, shuffled).to_dict() == explain(model, scene).to_dict()


@pytest.mark.parametrize("seed", range(0, 60, 5))
def test_the_same_input_gives_the_same_output(seed):
    model, scene = case(seed)
    if has_non_number(model, scene):
        return
    first = solve(model, scene).to_dict()
    assert solve(model, scene).to_dict() == first
    assert case(seed)[0] == model  # learning is deterministic too


@pytest.mark.parametrize("seed", range(0, 60, 2))
def test_the_first_core_keeps_assumption_literals_only(seed):
    """google/or-tools#5141: with presolve on, a core may name literals never assumed."""
    from kfsem_csp.compiler import compile_problem
    from kfsem_csp.explanation import _first_core

    model, scene = case(seed)
    if has_non_number(model, scene):
        return
    problem = compile_problem(model, scene)
    seed_core = _first_core(problem)
    if reference_groupings(model, scene):
        assert seed_core is None
    else:
        assert seed_core is not None
        assert seed_core <= {g.constraint.id for g in problem.guards}
