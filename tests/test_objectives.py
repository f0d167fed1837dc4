"""Choosing the cheapest grouping (reproduce/objectives.py, reproduce/optimizing.py).

Checked against brute force: on seeded random tasks with groupings, the cost of the grouping
``solve(..., objective=...)`` returns is the minimum over every enumerated grouping, each
costed here from its Solution's targets and objects (not through the library's cost
table), within the documented rounding; and it is the first of the cheapest in the
lexicographic order (``enumerate_groupings(..., order="cost")``'s first).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from builders import cube, cylinder, scene_of
from random_tasks import seeded_case

import kfsem_csp as kf
from kfsem_csp.reproduce.objectives import (
    RESOLUTION,
    BaseDistance,
    NotInGoal,
    ObjectiveError,
    Travel,
    Weights,
)


def travel_of(solution: kf.results.Solution, start) -> float:
    points = [np.asarray(start), *(np.asarray(t.position) for t in solution.targets)]
    return float(sum(np.linalg.norm(b - a) for a, b in zip(points, points[1:])))


def base_distance_of(model, scene, solution) -> float:
    handled = [g for g in model.keyframe_groups if g in solution.assignment]
    return float(sum(np.linalg.norm(scene.positions[scene.index_of(solution.assignment[g])])
                     for g in handled))


def weights_of(solution, weights: dict[str, float]) -> float:
    return sum(weights.get(o, 0.0) for o in solution.assignment.values())


def feasible_seeds(count: int) -> list[int]:
    seeds = []
    for seed in range(200):
        try:
            model, scene = seeded_case(seed)
            if kf.solve(model, scene).feasible and len(kf.enumerate_groupings(model, scene)) > 1:
                seeds.append(seed)
        except kf.KfsemError:  # a case built to fail learning or loading
            continue
        if len(seeds) == count:
            break
    return seeds


SEEDS = feasible_seeds(8)


@pytest.mark.parametrize("seed", SEEDS)
def test_the_cheapest_grouping_agrees_with_brute_force(seed):
    model, scene = seeded_case(seed)
    every = list(kf.enumerate_groupings(model, scene))
    ids = sorted(scene.object_ids)
    weights = {ids[k]: 0.05 * (k % 3) for k in range(len(ids))}
    start = (0.1, -0.3, 0.4)
    cases = [(Travel(start), lambda s: travel_of(s, start)),
             (BaseDistance(), lambda s: base_distance_of(model, scene, s)),
             (Weights(objects=weights), lambda s: weights_of(s, weights)),
             ([Travel(start, weight=2.0), Weights(objects=weights)],
              lambda s: 2 * travel_of(s, start) + weights_of(s, weights))]
    for objective, cost in cases:
        best = kf.solve(model, scene, objective=objective)
        terms = len(model.keyframe_groups) + 2 * len(model.object_groups) + 1
        slack = terms * RESOLUTION  # each term is rounded to RESOLUTION
        assert best.feasible and math.isclose(best.cost, cost(best), abs_tol=slack)
        assert best.cost <= min(cost(s) for s in every) + slack
        ranked = list(kf.enumerate_groupings(model, scene, order="cost", objective=objective))
        assert len(ranked) == len(every)
        assert ranked[0].assignment == best.assignment
        assert [s.cost for s in ranked] == sorted(s.cost for s in ranked)


@pytest.mark.parametrize("seed", SEEDS[:3])
def test_equal_costs_keep_the_lexicographic_order(seed):
    model, scene = seeded_case(seed)
    flat = Weights()  # every grouping costs 0
    assert kf.solve(model, scene, objective=flat).assignment == kf.solve(model, scene).assignment
    ranked = [s.assignment for s in kf.enumerate_groupings(model, scene, order="cost",
                                                           objective=flat)]
    assert ranked == [s.assignment for s in kf.enumerate_groupings(model, scene)]


def test_a_cube_already_on_its_cylinder_is_passed_over(bundled_models):
    model = bundled_models["stacking"]
    stacked = cube("O1", "blue", x=0.6, y=0.2, z=0.03 + 0.02)  # on O2 already
    scene = scene_of(stacked, cylinder("O2", "blue"), cube("O3", "blue", x=0.3, y=-0.3),
                     cylinder("O4", "blue", x=0.3, y=0.3))
    assert kf.solve(model, scene).assignment == {"c2": "O1", "c3": "O2"}  # the first one
    chosen = kf.solve(model, scene, objective=NotInGoal())
    assert chosen.assignment == {"c2": "O1", "c3": "O4"} and chosen.cost == 0.0
    ranked = list(kf.enumerate_groupings(model, scene, order="cost", objective=NotInGoal()))
    assert ranked[-1].assignment == {"c2": "O1", "c3": "O2"} and ranked[-1].cost == 1.0


def test_travel_prefers_the_pair_near_the_start(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    pairs = [s.assignment for s in kf.enumerate_groupings(model, scene)]
    assert len(pairs) == 2
    for assignment in pairs:  # start the hand right above each pair's cube in turn
        cube_at = scene.positions[scene.index_of(assignment["c2"])]
        chosen = kf.solve(model, scene, objective=Travel(tuple(cube_at + [0, 0, 0.05])))
        assert chosen.assignment == assignment


def test_limit_keeps_the_cheapest(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    weights = Weights(objects={"O1": 1.0})
    (only,) = kf.enumerate_groupings(model, scene, order="cost", objective=weights, limit=1)
    assert "O1" not in only.assignment.values()
    assert only.to_dict()["cost"] == only.cost == 0.0


def test_attribute_value_weights(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    first = kf.solve(model, scene)
    colour = scene.attributes["color"][scene.index_of(first.assignment["c2"])]
    other = kf.solve(model, scene, objective=Weights(values={"color": {colour: 0.5}}))
    assert other.assignment != first.assignment and other.cost == 0.0


def test_bad_objectives_and_orders_are_refused(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    with pytest.raises(ObjectiveError, match="give three numbers"):
        Travel((0, 0))
    with pytest.raises(ObjectiveError, match="finite"):
        BaseDistance((0, math.inf, 0))
    with pytest.raises(ObjectiveError, match="finite number"):
        NotInGoal(weight="heavy")
    with pytest.raises(ObjectiveError, match="give Travel"):
        kf.solve(model, scene, objective="travel")
    with pytest.raises(ObjectiveError, match="does not have"):
        kf.solve(model, scene, objective=Weights(objects={"O99": 1.0}))
    with pytest.raises(kf.KfsemError, match="needs an objective"):
        kf.enumerate_groupings(model, scene, order="cost")
    with pytest.raises(kf.KfsemError, match="'lexicographic' or 'cost'"):
        kf.enumerate_groupings(model, scene, order="fastest")
    assert issubclass(ObjectiveError, kf.KfsemError)


def test_an_infeasible_scene_still_explains_itself(bundled_models, bundled_scene):
    model, scene = bundled_models["stacking"], bundled_scene("stacking", "case1")
    solution = kf.solve(model, scene, objective=Travel())
    assert solution.status is kf.SolveStatus.INFEASIBLE and solution.explanation.core
    assert solution.cost is None
