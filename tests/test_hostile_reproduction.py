"""Hostile input to reproduction (issue 24, items 2 and 3).

Objective costs must be exact or refused by name, never wrapped around int64; every repair
returned must repair the scene it describes.
"""

from pathlib import Path

import pytest

import kfsem_csp as kf
from kfsem_csp.reproduce.objectives import MAX_COST_METRES, RESOLUTION, cost_table

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "models" / "stacking.json"
TWO_PAIRS = ROOT / "instances" / "stacking" / "scenes" / "two_pairs.json"


@pytest.fixture(scope="module")
def stacking():
    return kf.load_model(STACKING), kf.load_scene(TWO_PAIRS)


HUGE = [
    kf.Weights(objects={"O1": 1e15}),
    kf.Weights(objects={"O1": -1e15}),
    kf.Weights(values={"color": {"red": 1e13}}),
    kf.Travel((1e300, 0, 0)),
    kf.Travel((1.0, 0, 0), weight=1e300),
    kf.BaseDistance((0, 1e200, 0)),
    kf.NotInGoal(1e16),
    # Each term fits alone; their sum over a grouping does not.
    [kf.Travel((4e11, 0, 0)), kf.Travel((4e11, 0, 0)), kf.Travel((4e11, 0, 0))],
]


@pytest.mark.parametrize("objective", HUGE, ids=repr)
@pytest.mark.parametrize("call", ["solve", "enumerate_groupings", "plan_repetitions"])
def test_costs_past_exact_integers_are_refused_by_name(stacking, objective, call):
    model, scene = stacking
    run = {"solve": lambda: kf.solve(model, scene, objective=objective),
           "enumerate_groupings": lambda: list(kf.enumerate_groupings(
               model, scene, order="cost", objective=objective)),
           "plan_repetitions": lambda: kf.plan_repetitions(model, scene, objective=objective)}
    with pytest.raises(kf.ObjectiveError, match="counted exactly") as caught:
        run[call]()
    named = objective[0] if isinstance(objective, list) else objective
    assert type(named).__name__ in str(caught.value)


def test_the_penalised_object_is_never_ranked_cheapest(stacking):
    """1e15 used to wrap to -9.2e14 and rank the penalised grouping first."""
    model, scene = stacking
    weight = MAX_COST_METRES / 4
    costs = [(g.assignment, g.cost) for g in kf.enumerate_groupings(
        model, scene, order="cost", objective=kf.Weights(objects={"O1": weight}))]
    assert len(costs) == 2
    assert "O1" not in costs[0][0].values() and costs[0][1] == 0
    assert "O1" in costs[1][0].values() and costs[1][1] == pytest.approx(weight)


def test_the_largest_allowed_costs_are_exact(stacking):
    model, scene = stacking
    # A weight counts once for each of the two groups that may select O1: 2 x 4e11 m fits.
    table = cost_table(model, scene, kf.Weights(objects={"O1": 4e11}))
    units = table.unary[model.object_groups[0]]
    assert units.max() == round(4e11 / RESOLUTION)  # exact: below 2**53
    assert kf.solve(model, scene, objective=kf.Weights(objects={"O1": 4e11})).status \
        == kf.SolveStatus.FEASIBLE
    with pytest.raises(kf.ObjectiveError, match="the objective up to Weights"):
        cost_table(model, scene, kf.Weights(objects={"O1": 5e11}))


def test_cli_refuses_a_huge_weight_with_exit_2(stacking, capsys):
    assert kf.cli.main(["solve", str(STACKING), str(TWO_PAIRS), "--weight", "O1=1e15"]) == 2
    err = capsys.readouterr().err
    assert "the weight of object 'O1'" in err and "Traceback" not in err
