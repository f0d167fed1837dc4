"""The solve / enumerate API, statuses and JSON output (reproduce/solving.py)."""

import json

import pytest
from builders import scene, toy

from kfsem_csp import (
    KfsemError,
    SolveStatus,
    enumerate_groupings,
    explain,
    scene_from_dict,
    solve,
    violations,
)


@pytest.fixture(scope="module")
def model(stacking):
    return stacking


def pairs_scene(n, colors=("red",)):
    objects = []
    for i in range(n):
        color = colors[i % len(colors)]
        objects.append(toy(f"O{2 * i + 1}", 0.2 * i, 0.0, color=color, shape="cube", size=0.04))
        objects.append(toy(f"O{2 * i + 2}", 0.2 * i, 0.5, color=color, shape="cylinder",
                           size=0.03))
    return scene_from_dict(scene(objects))


def test_to_dict_is_json_in_the_format_layout(model):
    solution = solve(model, pairs_scene(1))
    data = json.loads(json.dumps(solution.to_dict()))
    assert data["feasible"] is True and data["status"] == "feasible"
    assert data["assignment"] == {"c2": "O1", "c3": "O2"}
    assert [t["group"] for t in data["targets"]] == ["c2", "c3"]
    assert set(data["targets"][0]["pose"]) == {"position", "orientation"}
    assert set(data["targets"][0]["pose"]["orientation"]) == {"x", "y", "z", "w"}
    assert data["explanation"] is None


def test_infeasible_solution_carries_its_explanation(model):
    solution = solve(model, scene_from_dict(scene(
        [toy("O1", 0, 0, color="red", shape="cube", size=0.04)])))
    assert solution.status is SolveStatus.INFEASIBLE
    data = solution.to_dict()
    assert data["feasible"] is False and data["assignment"] == {} and data["targets"] == []
    assert data["explanation"]["core"] and data["explanation"]["reasons"]
    assert data["explanation"] == explain(model, scene_from_dict(scene(
        [toy("O1", 0, 0, color="red", shape="cube", size=0.04)]))).to_dict()


def test_enumeration_is_lexicographic_and_limited(model):
    groupings = enumerate_groupings(model, pairs_scene(3))
    assert groupings.status is SolveStatus.FEASIBLE and len(groupings) == 9
    assignments = [(s.assignment["c2"], s.assignment["c3"]) for s in groupings]
    assert assignments == [(f"O{a}", f"O{b}") for a in (1, 3, 5) for b in (2, 4, 6)]
    limited = enumerate_groupings(model, pairs_scene(3), limit=4)
    assert len(limited) == 4 and limited.status is SolveStatus.FEASIBLE
    assert [s.assignment for s in limited] == [s.assignment for s in
                                               list(enumerate_groupings(model, pairs_scene(3)))[:4]]


def test_solve_returns_the_first_enumerated_grouping(model):
    scene_ = pairs_scene(4, colors=("red", "blue"))
    assert solve(model, scene_).assignment == next(enumerate_groupings(model, scene_)).assignment


def test_no_grouping_enumerates_nothing(model):
    empty = enumerate_groupings(model, scene_from_dict(scene([])))
    assert len(empty) == 0 and empty.status is SolveStatus.INFEASIBLE
    explanation = explain(model, scene_from_dict(scene([])))
    assert "no objects" in explanation.reasons[0] and not explanation.core


def test_time_limit_cut_short_is_unknown_never_infeasible(model, monkeypatch):
    from kfsem_csp.reproduce import search as search_module

    big = pairs_scene(250)  # 62,500 groupings
    assert enumerate_groupings(model, big, time_limit=1e-6).status is SolveStatus.UNKNOWN
    monkeypatch.setattr(search_module, "_by_propagation", lambda *args: None)  # CP-SAT
    groupings = enumerate_groupings(model, big, time_limit=0.3)
    assert groupings.status is SolveStatus.UNKNOWN  # incomplete, not "no grouping"
    assert len(groupings) < 62_500
    for solution in list(groupings)[:50]:
        assert violations(model, big, solution.assignment) == []


@pytest.mark.parametrize("kwargs, message", [
    ({"limit": 0}, "limit is 0"), ({"limit": 2.5}, "limit is 2.5"),
    ({"time_limit": -1}, "time_limit is -1"),
])
def test_bad_limits_are_kfsem_errors(model, kwargs, message):
    with pytest.raises(KfsemError, match=message):
        enumerate_groupings(model, pairs_scene(1), **kwargs)


def test_feasible_scene_has_an_empty_explanation(model):
    explanation = explain(model, pairs_scene(1))
    assert explanation.empty and explanation.to_dict() == {"status": "feasible", "minimal": True,
                                                           "reasons": [], "why": [], "core": [],
                                                           "closest": {}}


@pytest.mark.parametrize("call", [solve, enumerate_groupings, explain])
def test_wrong_argument_types_say_what_to_call(model, call):
    with pytest.raises(KfsemError, match=r"load_scene\(path\)"):
        call(model, "instances/stacking/scenes/case1.json")
    with pytest.raises(KfsemError, match=r"load_model\(path\)"):
        call("models/stacking.json", pairs_scene(1))


def test_groupings_come_out_as_an_index_array_in_the_same_order(bundled_models, bundled_scene):
    import numpy as np

    model, scene = bundled_models["stacking"], bundled_scene("stacking", "two_pairs")
    groupings = enumerate_groupings(model, scene)
    rows = groupings.indices()
    assert rows.shape == (len(groupings), len(model.object_groups)) and not rows.flags.writeable
    solutions = list(groupings)
    assert [{g: scene.object_ids[i] for g, i in zip(model.object_groups, row)} for row in rows] \
        == [s.assignment for s in solutions]
    assert np.array_equal(groupings.indices(), rows)  # iterating does not consume them
