"""Repeating the task until nothing is left (reproduce/repetitions.py).

Checked against exhaustive search: on seeded random tasks, the number of repetitions equals
the largest set of groupings (from the paper's candidate matrix) in which no consumed
object is used twice, found by trying every set; every repetition passes the checker.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from builders import cube, cylinder, scene_of, toy
from random_tasks import seeded_case

import kfsem_csp as kf
from kfsem_csp.reproduce import repetitions
from kfsem_csp.reproduce.repetitions import plan_repetitions, shared_groups
from kfsem_csp.verify.candidate_matrix import reference_groupings


def most_repetitions(model, scene, shared) -> int:
    """The largest packing of groupings, by trying every set (small scenes only)."""
    groupings = reference_groupings(model, scene)
    consumed = [g for g in model.object_groups if g not in shared]

    def fits(chosen, candidate):
        mine = {candidate[g] for g in consumed}
        for other in chosen:
            if mine & set(other.values()) or {other[g] for g in consumed} & set(candidate.values()):
                return False
        return True

    best = 0

    def grow(chosen, start):
        nonlocal best
        best = max(best, len(chosen))
        for k in range(start, len(groupings)):
            if fits(chosen, groupings[k]):
                grow([*chosen, groupings[k]], k + 1)

    grow([], 0)
    return best


def check_plan(model, scene, plan):
    consumed = [g for g in model.object_groups if g not in plan.shared]
    used: dict[str, int] = {}
    for k, repetition in enumerate(plan.repetitions):
        assert kf.is_valid(model, scene, repetition.assignment)
        for g, o in repetition.assignment.items():
            if g in consumed or o in used:
                assert used.setdefault(o, k) == k  # a consumed object: this repetition only
    firsts = [scene.index_of(r.assignment[consumed[0]]) for r in plan.repetitions]
    assert firsts == sorted(firsts)  # execution order: by the first consumed object


@functools.cache  # collected by several tests: worked out once
def small_cases(count):
    found = []
    for seed in range(300):
        try:
            model, scene = seeded_case(seed)
            if scene.n_objects <= 8 and len(kf.enumerate_groupings(model, scene)) >= 2 \
                    and len(reference_groupings(model, scene)) <= 60:
                found.append(seed)
        except kf.KfsemError:
            continue
        if len(found) == count:
            break
    return found


@pytest.mark.parametrize("seed", small_cases(10))
def test_the_number_of_repetitions_is_the_largest_exhaustive_search_finds(seed):
    model, scene = seeded_case(seed)
    plan = plan_repetitions(model, scene)
    assert plan.status is kf.SolveStatus.FEASIBLE and plan.optimal
    assert len(plan) == most_repetitions(model, scene, plan.shared)
    check_plan(model, scene, plan)


@pytest.mark.parametrize("seed", small_cases(10))
def test_packing_copies_of_the_task_finds_as_many_as_packing_groupings(seed, monkeypatch):
    model, scene = seeded_case(seed)
    by_groupings = plan_repetitions(model, scene, objective=kf.BaseDistance())
    monkeypatch.setattr(repetitions, "MAX_PACKED_GROUPINGS", 0)  # the large-scene model
    by_copies = plan_repetitions(model, scene, objective=kf.BaseDistance())
    assert by_copies.optimal and len(by_copies) == len(by_groupings)
    assert by_copies.cost == pytest.approx(by_groupings.cost, abs=1e-9)
    check_plan(model, scene, by_copies)


def greedy_by_search(model, scene, shared):
    """The greedy plan spelled out: each repetition the first grouping of the objects left."""
    consumed = [g for g in model.object_groups if g not in shared]
    used, gone, plan = set(), set(), []
    for assignment in reference_groupings(model, scene):  # the documented order
        if any(assignment[g] in used for g in consumed) or any(
                assignment[g] in gone for g in shared):
            continue
        plan.append(assignment)
        used.update(assignment.values())
        gone.update(assignment[g] for g in consumed)
    return sorted(plan, key=lambda a: scene.index_of(a[consumed[0]]))


@pytest.mark.parametrize("seed", small_cases(10))
def test_a_packing_out_of_time_leaves_the_greedy_plan(seed, monkeypatch):
    model, scene = seeded_case(seed)

    def out_of_time(*args, **kwargs):
        raise repetitions.TimeLimitReached

    monkeypatch.setattr(repetitions, "optimum", out_of_time)  # packing groupings
    monkeypatch.setattr(repetitions, "run_solver", out_of_time)  # packing copies
    for max_packed in (repetitions.MAX_PACKED_GROUPINGS, 0):  # from the rows; by searches
        monkeypatch.setattr(repetitions, "MAX_PACKED_GROUPINGS", max_packed)
        plan = plan_repetitions(model, scene, objective=kf.BaseDistance())
        assert plan.status is kf.SolveStatus.UNKNOWN and not plan.optimal
        assert [r.assignment for r in plan.repetitions] == greedy_by_search(model, scene,
                                                                             plan.shared)
        assert plan.cost == pytest.approx(sum(r.cost for r in plan.repetitions))
        check_plan(model, scene, plan)


@pytest.mark.parametrize("chunk", [1, 2, 5])
@pytest.mark.parametrize("seed", small_cases(10)[:5])
def test_the_greedy_plan_reads_the_rows_in_blocks_as_one_by_one(seed, chunk, monkeypatch):
    """The first fit over the listed groupings, a block of rows at a time (blocks ending
    anywhere, even inside one object's rows), is the greedy plan spelled out."""
    model, scene = seeded_case(seed)

    def out_of_time(*args, **kwargs):
        raise repetitions.TimeLimitReached

    monkeypatch.setattr(repetitions, "optimum", out_of_time)
    monkeypatch.setattr(repetitions, "FIT_CHUNK", chunk)
    plan = plan_repetitions(model, scene)
    assert [r.assignment for r in plan.repetitions] == greedy_by_search(model, scene,
                                                                         plan.shared)


@pytest.mark.parametrize("seed", small_cases(10))
def test_too_many_copies_to_pack_give_the_greedy_plan_proven_only_at_the_bound(
        seed, monkeypatch):
    model, scene = seeded_case(seed)
    most = len(plan_repetitions(model, scene))
    monkeypatch.setattr(repetitions, "MAX_PACKED_GROUPINGS", 0)
    monkeypatch.setattr(repetitions, "MAX_PACKED_COPIES", 0)
    plan = plan_repetitions(model, scene)
    assert plan.status is kf.SolveStatus.FEASIBLE
    assert [r.assignment for r in plan.repetitions] == greedy_by_search(model, scene,
                                                                         plan.shared)
    assert len(plan) <= most and (len(plan) == most or not plan.optimal)
    check_plan(model, scene, plan)


def repeated_cases(count):
    """Small cases whose greedy plan has two repetitions or more."""
    found = []
    for seed in small_cases(40):
        model, scene = seeded_case(seed)
        if len(greedy_by_search(model, scene, shared_groups(model))) >= 2:
            found.append(seed)
    return found[:count]


@pytest.mark.parametrize("seed", repeated_cases(8))
def test_a_greedy_plan_stops_in_time_to_build_its_solutions(seed, monkeypatch):
    """Past the listed groupings, the greedy plan keeps free the time its Solutions take
    to build; made to take forever, it stops after the first repetition, as cut short
    (one repetition of a plan that has more cannot reach the bound)."""
    model, scene = seeded_case(seed)
    monkeypatch.setattr(repetitions, "MAX_PACKED_GROUPINGS", 0)
    monkeypatch.setattr(repetitions, "MAX_PACKED_COPIES", 0)
    whole = greedy_by_search(model, scene, shared_groups(model))
    monkeypatch.setattr(repetitions, "SOLUTION_SECONDS", 1e9)
    plan = plan_repetitions(model, scene, time_limit=1000)
    assert plan.status is kf.SolveStatus.UNKNOWN and not plan.optimal
    assert [r.assignment for r in plan.repetitions] == [kf.solve(model, scene).assignment]
    assert len(plan_repetitions(model, scene)) == len(whole)  # no limit, no reserve


def test_an_equality_bounds_the_repetitions_by_each_value_s_objects(bundled_models,
                                                                    monkeypatch):
    # three red cubes and one red cylinder, one blue cube and two blue cylinders: the
    # candidates allow three repetitions, the colours two (one red tower, one blue)
    model = bundled_models["stacking"]
    room = scene_of(*(cube(f"R{i}", "red", x=0.2 * i) for i in range(3)),
                    cylinder("S0", "red", y=0.5), cube("B0", "blue", x=0.8),
                    *(cylinder(f"T{i}", "blue", x=0.2 * i, y=0.9) for i in range(2)))
    monkeypatch.setattr(repetitions, "MAX_PACKED_GROUPINGS", 0)  # no packing of groupings
    monkeypatch.setattr(repetitions, "MAX_PACKED_COPIES", 0)  # nor of copies: the bound
    plan = plan_repetitions(model, room)  # alone can prove the greedy plan the most
    assert len(plan) == 2 and plan.optimal and plan.status is kf.SolveStatus.FEASIBLE
    check_plan(model, room, plan)


def test_stacking_makes_one_tower_per_pair(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    plan = plan_repetitions(model, scene)
    assert plan.shared == () and len(plan) == 2
    assert plan.sentences() == ("repetition 1: c2 = O1, c3 = O3", "repetition 2: c2 = O4, c3 = O2")
    assert [t.group for t in plan.repetitions[0].targets] == ["c2", "c3"]
    assert len(plan_repetitions(model, scene, max_repetitions=1)) == 1
    assert plan_repetitions(model, bundled_scene("stacking", "case1")).status is \
        kf.SolveStatus.INFEASIBLE


def toys_on_an_area(shape_sizes):
    area = {"id": "A", "pose": {"position": {"x": 0.5, "y": 0.0, "z": 0.0025},
                                "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
            "extent": {"x": 0.3, "y": 0.12, "z": 0.005},
            "attributes": {"category": "furniture", "instance": "table", "color": "red",
                           "shape": "rectangle", "size": 0.3}}
    toys = [toy(f"T{k}", 0.2 + 0.1 * k, 0.4, color="blue", shape=shape, size=size)
            for k, (shape, size) in enumerate(shape_sizes, start=1)]
    return scene_of(area, *toys)


def test_sorting_puts_every_chain_of_toys_on_the_one_red_area(bundled_models):
    model = bundled_models["sorting"]
    assert shared_groups(model) == ("c3", "c5", "c7")  # the area, released onto three times
    scene = toys_on_an_area([("cube", 0.06), ("cube", 0.05), ("cube", 0.04),
                             ("cube", 0.05), ("cube", 0.04), ("cube", 0.03),
                             ("sphere", 0.05)])
    plan = plan_repetitions(model, scene)
    assert len(plan) == 2 and plan.optimal  # six cubes in two chains; the sphere is left
    check_plan(model, scene, plan)
    assert {r.assignment["c3"] for r in plan.repetitions} == {"A"}
    moved = [r.assignment[g] for r in plan.repetitions for g in ("c2", "c4", "c6")]
    assert sorted(moved) == ["T1", "T2", "T3", "T4", "T5", "T6"]


def test_serving_every_fruit_needs_a_plate_each_unless_the_plate_is_shared(
        bundled_models, bundled_scene):
    model, scene = bundled_models["serving"], bundled_scene("serving", "scene1")
    assert "c3" not in shared_groups(model)  # a plate takes one served fruit
    once = plan_repetitions(model, scene)
    assert len(once) == 1
    together = plan_repetitions(model, scene, shared=["c3", "c4", "c5", "c6"])
    servable = {s.assignment["c2"] for s in kf.enumerate_groupings(model, scene)}
    assert len(together) == len(servable)  # every fruit that can be served, onto one plate
    check_plan(model, scene, together)


def test_an_objective_chooses_among_the_largest_plans(bundled_models):
    model = bundled_models["stacking"]
    scene = scene_of(cube("O1", "red", 0.3, 0.0), cube("O2", "red", 0.9, 0.0),
                     cylinder("O3", "red", 0.4, 0.2), cylinder("O4", "red", 1.0, 0.2),
                     cube("O5", "blue", 2.0, 0.0))
    near = plan_repetitions(model, scene, objective=kf.Travel((0.35, 0.1, 0.2)),
                            max_repetitions=1)
    assert len(near) == 1 and near.repetitions[0].assignment == {"c2": "O1", "c3": "O3"}
    both = plan_repetitions(model, scene, objective=kf.Travel((0.35, 0.1, 0.2)))
    assert len(both) == 2 and both.cost == pytest.approx(sum(r.cost for r in both.repetitions))
    pairs = {tuple(r.assignment.values()) for r in both.repetitions}
    assert pairs == {("O1", "O3"), ("O2", "O4")}  # not O1 with O4 and O2 with O3: farther


def test_bad_arguments_are_refused(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    with pytest.raises(kf.KfsemError, match="repeated without end"):
        plan_repetitions(model, scene, shared=["c2", "c3"])
    with pytest.raises(kf.KfsemError, match="select no object"):
        plan_repetitions(model, scene, shared=["c9"])
    with pytest.raises(kf.KfsemError, match="positive whole number"):
        plan_repetitions(model, scene, max_repetitions=0)


def test_the_plan_is_json(bundled_models, bundled_scene):
    plan = plan_repetitions(bundled_models["stacking"], bundled_scene("stacking", "two_pairs"))
    data = plan.to_dict()
    assert data["status"] == "feasible" and data["optimal"] and len(data["repetitions"]) == 2
    assert data["repetitions"][0]["assignment"] == {"c2": "O1", "c3": "O3"}


def stacking_room(seed, n, colors):
    """n cubes and cylinders of random colours, spread on a grid: every same-coloured
    cube and cylinder make a tower, so the colours alone decide the repetitions."""
    rng = np.random.default_rng(seed)
    objects = [(cube if rng.random() < 0.5 else cylinder)(
        f"O{k + 1}", str(rng.choice(colors)), x=0.2 * (k % 8), y=0.2 * (k // 8))
        for k in range(n)]
    return scene_of(*objects)


def per_colour_bound(scene):
    """At most one tower per cube and per cylinder of each colour."""
    colours, shapes = scene.attributes["color"], scene.attributes["shape"]
    return sum(min(sum(1 for c, s in zip(colours, shapes) if c == colour and s == "cube"),
                   sum(1 for c, s in zip(colours, shapes) if c == colour and s == "cylinder"))
               for colour in set(colours))


def positions(model, scene, plan):
    """Each repetition's position among the groupings in the documented order."""
    order = [s.assignment for s in kf.enumerate_groupings(model, scene)]
    return [order.index(r.assignment) for r in plan.repetitions]


def by_cp_sat(monkeypatch, *args, **kwargs):
    """The plan with the matching switched off: CP-SAT packs the listed groupings."""
    with monkeypatch.context() as patch:
        patch.setattr(repetitions, "_matched", lambda *a, **k: None)
        return plan_repetitions(*args, **kwargs)


@pytest.mark.parametrize("seed", range(8))
def test_the_matching_plans_as_many_and_as_early_as_cp_sat(seed, bundled_models, monkeypatch):
    """Forced on small scenes, the matching gives CP-SAT's number of repetitions and its
    sum of positions (the documented tie-break), every repetition valid, and meets the
    per-colour bound."""
    model = bundled_models["stacking"]
    scene = stacking_room(seed, 10 + seed % 12, ["red", "blue", "green"][:1 + seed % 3])
    monkeypatch.setattr(repetitions, "MATCHED_FROM", 0)
    matched = plan_repetitions(model, scene)
    packed = by_cp_sat(monkeypatch, model, scene)
    assert matched.optimal and matched.status is packed.status is kf.SolveStatus.FEASIBLE
    assert len(matched) == len(packed) == per_colour_bound(scene)
    assert sum(positions(model, scene, matched)) == sum(positions(model, scene, packed))
    check_plan(model, scene, matched)


@pytest.mark.parametrize("seed", small_cases(10))
def test_the_matching_agrees_with_cp_sat_on_random_tasks(seed, monkeypatch):
    model, scene = seeded_case(seed)
    monkeypatch.setattr(repetitions, "MATCHED_FROM", 0)
    matched, packed = plan_repetitions(model, scene), by_cp_sat(monkeypatch, model, scene)
    assert (matched.status, matched.optimal, len(matched)) == (
        packed.status, packed.optimal, len(packed))
    assert sum(positions(model, scene, matched)) == sum(positions(model, scene, packed))
    check_plan(model, scene, matched)


def test_one_consumed_object_a_grouping_is_matched_too(bundled_models, bundled_scene,
                                                       monkeypatch):
    model, scene = bundled_models["serving"], bundled_scene("serving", "scene1")
    shared = ["c3", "c4", "c5", "c6"]  # only the served fruit is used up
    monkeypatch.setattr(repetitions, "MATCHED_FROM", 0)
    matched = plan_repetitions(model, scene, shared=shared)
    packed = by_cp_sat(monkeypatch, model, scene, shared=shared)
    assert len(matched) == len(packed) and matched.optimal
    assert positions(model, scene, matched) == positions(model, scene, packed)
    check_plan(model, scene, matched)


def test_a_large_one_to_one_stacking_plan_needs_no_cp_sat(bundled_models, monkeypatch):
    """Hundreds of groupings of cubes on cylinders: a matching, solved without CP-SAT
    (which took 2.8 s on 10,000 groupings), of the per-colour bound's size."""
    model = bundled_models["stacking"]
    scene = stacking_room(3, 120, ["red", "blue"])

    def no_cp_sat(*args, **kwargs):
        raise AssertionError("CP-SAT was asked to pack a matching")

    monkeypatch.setattr(repetitions, "optimum", no_cp_sat)
    assert len(kf.enumerate_groupings(model, scene)) > repetitions.MATCHED_FROM
    plan = plan_repetitions(model, scene)
    assert plan.optimal and len(plan) == per_colour_bound(scene)
    check_plan(model, scene, plan)


def test_an_objective_or_a_lower_maximum_still_packs_by_cp_sat(bundled_models, monkeypatch):
    model = bundled_models["stacking"]
    scene = stacking_room(3, 40, ["red"])
    monkeypatch.setattr(repetitions, "MATCHED_FROM", 0)
    most = per_colour_bound(scene)
    capped = plan_repetitions(model, scene, max_repetitions=most - 1)
    assert len(capped) == most - 1 and capped.optimal
    assert positions(model, scene, capped) == positions(
        model, scene, by_cp_sat(monkeypatch, model, scene, max_repetitions=most - 1))
    costed = plan_repetitions(model, scene, objective=kf.BaseDistance())
    assert len(costed) == most and costed.cost == pytest.approx(
        by_cp_sat(monkeypatch, model, scene, objective=kf.BaseDistance()).cost, abs=1e-9)


def test_a_cp_sat_session_packs_a_matching_with_cp_sat(bundled_models, monkeypatch):
    from kfsem_csp.reproduce.session import Reproduction

    model = bundled_models["stacking"]
    scene = stacking_room(3, 40, ["red", "blue"])
    monkeypatch.setattr(repetitions, "MATCHED_FROM", 0)
    packed = []
    optimum = repetitions.optimum
    monkeypatch.setattr(repetitions, "optimum", lambda *a, **k: packed.append(1) or optimum(
        *a, **k))
    plan = Reproduction(model, scene, engine="cp-sat").plan_repetitions()
    assert packed and len(plan) == per_colour_bound(scene) and plan.optimal
    assert positions(model, scene, plan) == positions(model, scene,
                                                      by_cp_sat(monkeypatch, model, scene))
