"""Hostile input to reproduction (issue 24, items 2 and 3).

Objective costs must be exact or refused by name, never wrapped around int64; every repair
returned must repair the scene it describes.
"""

import copy
import json
from pathlib import Path

import pytest
from random_tasks import failing_seeds, seeded_case

import kfsem_csp as kf
from kfsem_csp import cli
from kfsem_csp.reproduce.objectives import MAX_COST_METRES, RESOLUTION, cost_table

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "models" / "stacking.json"
TWO_PAIRS = ROOT / "instances" / "stacking" / "scenes" / "two_pairs.json"
#: A scene of the issue's differential campaign: object 28 has no extent and size 0.065,
#: and the first repair had shrunk it to 0.03 while keeping its old box.
IMPLICIT_EXTENT = Path(__file__).resolve().parent / "data" / "repair-implicit-extent.json"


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
    assert cli.main(["solve", str(STACKING), str(TWO_PAIRS), "--weight", "O1=1e15"]) == 2
    err = capsys.readouterr().err
    assert "the weight of object 'O1'" in err and "Traceback" not in err


def as_a_user_would(document: dict, repair: kf.results.Repair) -> kf.Scene:
    """The scene file edited by hand as the repair says, then loaded."""
    edited = copy.deepcopy(document)
    by_id = {str(o["id"]): o for o in edited["objects"]}
    for change in repair.changes:
        by_id[change.object_id].setdefault("attributes", {})[change.attribute] = change.wanted
    for added in repair.to_dict()["additions"]:
        edited["objects"].append({k: added[k] for k in ("id", "pose", "extent", "attributes")})
    return kf.scene_from_dict(edited)


def assert_every_repair_repairs(model: kf.TaskModel, document: dict, limit: int) -> int:
    found = kf.repairs(model, kf.scene_from_dict(document), limit=limit)
    for repair in found.items:
        repaired = as_a_user_would(document, repair)
        assert kf.violations(model, repaired, repair.solution.assignment) == [], \
            repair.sentences()
        assert kf.solve(model, repaired).assignment == repair.solution.assignment
    return len(found.items)


def test_a_size_change_of_an_object_without_extent_changes_its_box():
    model = kf.load_model(ROOT / "models" / "figure2.json")
    document = json.loads(IMPLICIT_EXTENT.read_text())
    assert not any("extent" in o for o in document["objects"] if o["id"] == "28")
    assert assert_every_repair_repairs(model, document, limit=4) >= 1


def implicit_document(scene: kf.Scene) -> dict:
    """The scene as a file in which every object with a positive size has no extent."""
    objects = []
    for k, object_id in enumerate(scene.object_ids):
        values = {a: v[k] for a, v in scene.attributes.items() if v[k] is not None}
        x, y, z = scene.positions[k].tolist()
        qx, qy, qz, qw = scene.orientations[k].tolist()
        entry = {"id": object_id, "pose": {"position": {"x": x, "y": y, "z": z},
                                           "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}},
                 "attributes": values}
        size = values.get("size")
        if not (isinstance(size, (int, float)) and size > 0):
            ex, ey, ez = scene.extents[k].tolist()
            entry["extent"] = {"x": ex, "y": ey, "z": ez}
        objects.append(entry)
    return {"format": "kfsem.scene/1", "frame": scene.frame, "objects": objects}


@pytest.mark.parametrize("seed", failing_seeds(8))
def test_every_repair_of_a_scene_without_extents_repairs_it_as_edited(seed):
    model, scene = seeded_case(seed)
    document = implicit_document(scene)
    if kf.solve(model, kf.scene_from_dict(document)).feasible:
        pytest.skip("the cubes the sizes stand for already give a grouping")
    assert_every_repair_repairs(model, document, limit=3)
