"""Every engine gives the same answers (engine="auto" | "cp-sat" | "search"), and the
exported CP-SAT model is a valid, self-contained model of the task in the scene.

On seeded random tasks (tests/random_tasks.py) and on scenes whose constraints between
two groups fail only together: the same groupings in the same order, the same first
grouping, and cores that CP-SAT itself, on the exported model, finds infeasible and
minimal.
"""

import functools
import json

import numpy as np
import pytest
from builders import scene_of, toy
from ortools.sat.python import cp_model
from random_tasks import seeded_case

import kfsem_csp as kf
from kfsem_csp import KfsemError, SceneError, SolveStatus
from kfsem_csp.verify.candidate_matrix import reference_groupings

ENGINES = ("auto", "cp-sat", "search")


def joint_failure_scene(seed: int, n_toys: int = 24, one_grouping: bool = False):
    """Sorting toys: shape A only in 8/6/4 cm, shape B only in 7/5/3 cm (every toy has a
    same-shape partner and a partner 1 cm smaller, never both), shuffled; with
    ``one_grouping``, also one chain 9/8/7 cm of shape C among the last ids."""
    rng = np.random.default_rng(seed)
    table = toy("O1", 0.5, -0.3, color="red", shape="rectangle", size=0.3, z=0.0025,
                extent=(0.3, 0.12, 0.005))
    table["attributes"].update(category="furniture", instance="table")
    drawn = [("A", float(rng.choice([0.08, 0.06, 0.04]))) if rng.random() < 0.5
             else ("B", float(rng.choice([0.07, 0.05, 0.03]))) for _ in range(n_toys)]
    if one_grouping:
        drawn += [("C", 0.09), ("C", 0.08), ("C", 0.07)]
    toys = [toy(f"O{k + 2}", 0.12 * (k % 8), 0.3 + 0.12 * (k // 8), color="blue",
                shape=shape, size=size) for k, (shape, size) in enumerate(drawn)]
    return scene_of(table, *toys)


@functools.cache
def sorting():
    return kf.load_model("models/sorting.json")


@functools.cache
def answers(kind: str, seed: int, engine: str):
    model, scene = case(kind, seed)
    try:
        groupings = kf.enumerate_groupings(model, scene, engine=engine)
    except SceneError as error:  # a size written as a string: refused alike by every engine
        return model, scene, str(error), None, None, None, None
    solution = kf.solve(model, scene, engine=engine)
    return (model, scene, [g.assignment for g in groupings], groupings.status,
            solution.status, solution.assignment, solution.explanation)


def case(kind: str, seed: int):
    if kind == "random":
        return seeded_case(seed)
    return sorting(), joint_failure_scene(seed, one_grouping=kind == "joint, one grouping")


CASES = ([("random", seed) for seed in range(30)]
         + [("joint, none", seed) for seed in range(4)]
         + [("joint, one grouping", seed) for seed in range(4)])


@pytest.mark.parametrize("kind,seed", CASES)
def test_every_engine_gives_the_same_groupings_in_the_same_order(kind, seed):
    model, scene, rows, status, solved, assignment, _ = answers(kind, seed, "auto")
    if kind == "random" and status is not None:
        assert rows == reference_groupings(model, scene)
    elif kind != "random":  # the chain C 9/8/7 cm: one grouping (c3 = c5 = c7, the table)
        assert len(rows) == (1 if kind == "joint, one grouping" else 0)
    for engine in ENGINES[1:]:
        other = answers(kind, seed, engine)
        assert other[2:6] == (rows, status, solved, assignment), engine


def _core_checked_by_cp_sat(model, scene, core_ids):
    """CP-SAT on the exported model: the core's literals alone (the others free) leave no
    grouping, and without any one of them there is one."""
    exported = kf.cp_model(model, scene)
    literal = {v.name: i for i, v in enumerate(exported.proto.variables)}

    def status_with(ids):
        trial = exported.clone()
        trial.clear_assumptions()
        trial.add_assumptions([trial.get_bool_var_from_proto_index(literal[i]) for i in ids])
        solver = cp_model.CpSolver()
        solver.parameters.num_workers = 1
        return solver.solve(trial)

    assert status_with(core_ids) == cp_model.INFEASIBLE
    for dropped in core_ids:
        assert status_with([i for i in core_ids if i != dropped]) in (
            cp_model.OPTIMAL, cp_model.FEASIBLE), dropped


INFEASIBLE = [(kind, seed) for kind, seed in CASES if kind != "joint, one grouping"]


@pytest.mark.parametrize("kind,seed", sorted(set(INFEASIBLE[::3]) | {
    c for c in INFEASIBLE if c[0] == "joint, none"}))
def test_every_engine_explains_with_the_same_minimal_core_and_cp_sat_agrees(kind, seed):
    model, scene, rows, status, *_ = answers(kind, seed, "auto")
    if rows or status is None:
        return  # a grouping exists, or the scene is refused: nothing to explain
    cores = {}
    for engine in ENGINES:
        explanation = kf.explain(model, scene, engine=engine)
        assert explanation.status is SolveStatus.INFEASIBLE and explanation.minimal
        cores[engine] = [c.id for c in explanation.core]
    assert cores["cp-sat"] == cores["auto"] == cores["search"]
    _core_checked_by_cp_sat(model, scene, cores["auto"])


def test_the_random_cases_include_infeasible_ones_to_explain():
    explained = [seed for kind, seed in INFEASIBLE[::3] if kind == "random"
                 and answers(kind, seed, "auto")[3] is SolveStatus.INFEASIBLE]
    assert len(explained) >= 3


def test_the_joint_failure_core_is_the_pair_that_fails_together():
    model, scene = case("joint, none", 0)
    assert {c.id for c in kf.explain(model, scene, engine="cp-sat").core} in (
        {"equal:c2-c4:shape", "linear:c2-c4:size"}, {"equal:c4-c6:shape", "linear:c4-c6:size"})


# ------------------------------------------------------------------ the exported model

def _solve(exported, *, fixed=False):
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    if fixed:  # the documented settings for kfsem's order
        solver.parameters.search_branching = cp_model.FIXED_SEARCH
        solver.parameters.cp_model_presolve = False
    return solver, solver.solve(exported)


def test_an_infeasible_scene_exports_a_valid_model_whose_own_core_names_constraints(tmp_path):
    model, scene = case("joint, none", 1)
    path = tmp_path / "task.pbtxt"
    kf.export_cp_model(model, scene, path)
    loaded = cp_model.CpModel()  # as a user without kfsem loads it
    loaded.proto.parse_text_format(path.read_text())
    assert loaded.validate() == ""
    solver, status = _solve(loaded)
    assert status == cp_model.INFEASIBLE
    names = [loaded.proto.variables[i].name for i in solver.sufficient_assumptions_for_infeasibility()]
    header = json.loads(loaded.proto.name)
    assert names and set(names) <= set(header["assumptions"])
    ids = {c.id for c in kf.explain(model, scene).core}
    assert set(names) >= ids or not ids.isdisjoint(names)


def test_a_feasible_export_solves_to_kfsem_s_first_grouping():
    for kind, seed in [("joint, one grouping", 0)] + [("random", s) for s in range(8)]:
        model, scene = case(kind, seed)
        if not scene.n_objects or not model.object_groups or answers(kind, seed, "auto")[3] is None:
            continue
        exported = kf.cp_model(model, scene)
        header = json.loads(exported.proto.name)
        assert header["objects"] == list(scene.object_ids)
        solver, status = _solve(exported, fixed=True)
        solution = kf.solve(model, scene)
        if not solution.feasible:
            assert status == cp_model.INFEASIBLE
            continue
        index = {v.name: i for i, v in enumerate(exported.proto.variables)}
        found = {g: header["objects"][solver.value(exported.get_int_var_from_proto_index(index[g]))]
                 for g in header["groups"]}
        assert found == solution.assignment, (kind, seed)


def test_the_exported_domains_are_not_cut():
    model, scene = case("joint, none", 2)
    exported = kf.cp_model(model, scene)
    for group in model.object_groups:
        (variable,) = [v for v in exported.proto.variables if v.name == group]
        assert list(variable.domain) == [0, scene.n_objects - 1]


def test_the_export_is_the_same_on_every_run():
    model, scene = case("random", 3)
    assert str(kf.cp_model(model, scene).proto) == str(kf.cp_model(model, scene).proto)


def test_a_scene_without_objects_cannot_be_exported():
    with pytest.raises(KfsemError, match="has no objects"):
        kf.cp_model(sorting(), kf.scene_from_dict({"format": "kfsem.scene/1", "objects": []}))


@pytest.mark.parametrize("engine", ["cp_sat", "", None, 3])
def test_an_unknown_engine_is_refused_by_name(engine):
    model, scene = case("joint, one grouping", 0)
    with pytest.raises(KfsemError, match="engine is"):
        kf.solve(model, scene, engine=engine)
    if engine is not None:  # a method's None: the session's engine
        with pytest.raises(KfsemError, match="engine is"):
            kf.Reproduction(model, scene).groupings(engine=engine)
    with pytest.raises(KfsemError, match="engine is"):
        kf.Reproduction(model, scene, engine=engine)


def test_engine_search_refuses_an_objective():
    model, scene = case("joint, one grouping", 0)
    with pytest.raises(KfsemError, match="engine 'search'"):
        kf.solve(model, scene, engine="search", objective=kf.Travel())


def test_a_session_keeps_one_compiled_problem_per_kind_of_domain():
    model, scene = case("joint, one grouping", 1)
    session = kf.Reproduction(model, scene)
    first = session.solve(engine="cp-sat")
    assert first.decided_by == "cp-sat"
    assert session.solve().decided_by == "propagation"  # the session's own engine again
    assert session.solve(engine="search").assignment == first.assignment
    assert session.solve(engine="cp-sat").assignment == first.assignment


CALLS = {"solve": kf.solve, "enumerate_groupings": kf.enumerate_groupings,
         "explain": kf.explain, "all_cores": kf.all_cores, "corrections": kf.corrections,
         "repairs": kf.repairs, "plan_repetitions": kf.plan_repetitions}


@pytest.mark.parametrize("name", CALLS)
def test_every_reproduction_call_takes_an_engine_and_refuses_an_unknown_one(name):
    model = kf.load_model("models/stacking.json")
    scene = kf.load_scene("instances/stacking/scenes/two_pairs.json")
    with pytest.raises(KfsemError, match="engine is"):
        CALLS[name](model, scene, engine="numpy")
    session = kf.Reproduction(model, scene)
    method = {"enumerate_groupings": "groupings", "all_cores": "cores"}.get(name, name)
    with pytest.raises(KfsemError, match="engine is"):
        getattr(session, method)(engine="numpy")


@pytest.mark.parametrize("engine", ENGINES)
def test_the_operator_s_helpers_answer_alike_with_every_engine(engine):
    model = kf.load_model("models/stacking.json")
    failing = kf.load_scene("instances/stacking/scenes/case1.json")
    repairs = kf.repairs(model, failing, engine=engine, limit=2)
    assert [r.sentences() for r in repairs.items] == [
        r.sentences() for r in kf.repairs(model, failing, limit=2).items]
    fixes = kf.corrections(model, failing, engine=engine)
    assert [[c.id for c in f.relaxed] for f in fixes.items] == [
        [c.id for c in f.relaxed] for f in kf.corrections(model, failing).items]
    cores = kf.all_cores(model, failing, engine=engine)
    assert [[c.id for c in core] for core in cores.cores] == [
        [c.id for c in core] for core in kf.all_cores(model, failing).cores]
    two = kf.load_scene("instances/stacking/scenes/two_pairs.json")
    plan = kf.plan_repetitions(model, two, engine=engine)
    assert [s.assignment for s in plan.repetitions] == [
        s.assignment for s in kf.plan_repetitions(model, two).repetitions]
    assert len(plan) == 2
