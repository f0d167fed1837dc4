"""kfsem_csp.reproduce.session: one reproduction session per scene, its parts built once."""

from pathlib import Path

import pytest

import kfsem_csp as kf
import kfsem_csp.deadline as deadline
from kfsem_csp.reproduce import scene_typing, session

ROOT = Path(__file__).resolve().parent.parent


def bundled(task: str, scene: str) -> tuple[kf.TaskModel, kf.Scene]:
    return (kf.load_model(ROOT / "models" / f"{task}.json"),
            kf.load_scene(ROOT / "instances" / task / "scenes" / f"{scene}.json"))


@pytest.fixture
def counts(monkeypatch):
    """How often a scene is typed, masks are made and the whole problem compiled, per
    scene (a repair is solved on a scene of its own)."""
    counted: dict[str, dict[int, int]] = {"typed": {}, "masks": {}, "compiled": {}}

    def counting(key, function, position):
        def wrapper(*args, **kwargs):
            scene = id(args[position])
            counted[key][scene] = counted[key].get(scene, 0) + 1
            return function(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(scene_typing, "_typed", counting("typed", scene_typing._typed, 0))
    monkeypatch.setattr(session, "MaskCache", counting("masks", session.MaskCache, 1))
    monkeypatch.setattr(session, "compile_problem",
                        counting("compiled", session.compile_problem, 1))
    return lambda scene: {key: by_scene.get(id(scene), 0) for key, by_scene in counted.items()}


def every_call(reproduction: kf.Reproduction) -> list:
    travel = kf.Travel((0.3, 0.0, 0.3))
    return [reproduction.solve(), reproduction.solve(objective=travel),
            list(reproduction.groupings()),
            list(reproduction.groupings(order="cost", objective=travel)),
            reproduction.explain(), reproduction.cores(), reproduction.corrections(limit=2),
            reproduction.repairs(limit=2), reproduction.plan_repetitions()]


@pytest.mark.parametrize("task, scene", [("stacking", "case1"), ("stacking", "two_pairs"),
                                         ("serving", "banana_on_plate")])
def test_every_call_of_a_session_shares_one_typing_one_set_of_masks_one_compile(
        counts, task, scene):
    reproduction = kf.Reproduction(*bundled(task, scene))
    every_call(reproduction)
    assert counts(reproduction.scene) == {"typed": 1, "masks": 1, "compiled": 1}


def to_dicts(answers: list) -> list:
    return [[a.to_dict() for a in answer] if isinstance(answer, list) else answer.to_dict()
            for answer in answers]


@pytest.mark.parametrize("task, scene", [("stacking", "case1"), ("sorting", "scene1"),
                                         ("serving", "banana_on_plate")])
def test_a_session_answers_as_the_module_functions_do(task, scene):
    model, where = bundled(task, scene)
    travel = kf.Travel((0.3, 0.0, 0.3))
    alone = [kf.solve(model, where), kf.solve(model, where, objective=travel),
             list(kf.enumerate_groupings(model, where)),
             list(kf.enumerate_groupings(model, where, order="cost", objective=travel)),
             kf.explain(model, where), kf.all_cores(model, where),
             kf.corrections(model, where, limit=2), kf.repairs(model, where, limit=2),
             kf.plan_repetitions(model, where)]
    assert to_dicts(every_call(kf.Reproduction(model, where))) == to_dicts(alone)


def test_a_scene_keeps_its_typed_columns_for_every_session(counts):
    model, where = bundled("stacking", "two_pairs")
    kf.solve(model, where)
    kf.Reproduction(model, where).explain()
    assert counts(where) == {"typed": 1, "masks": 2, "compiled": 2}


def test_the_session_s_rules_hold_for_every_call():
    model, where = bundled("stacking", "two_pairs")
    pinned = kf.Reproduction(model, where, rules=kf.Rules(pins={"c2": "O4"}))
    assert pinned.solve().assignment["c2"] == "O4"
    assert [g.assignment["c2"] for g in pinned.groupings()] == ["O4"]


def test_a_call_cut_short_leaves_the_session_whole_for_the_next(monkeypatch):
    """The first call's clock runs out at once; the next, without a limit, answers in full
    from the same session (nothing half-built was kept)."""
    model, where = bundled("serving", "banana_on_plate")
    reproduction = kf.Reproduction(model, where)
    readings = iter(range(10**6))
    monkeypatch.setattr(deadline, "now", lambda: float(next(readings)))
    assert reproduction.solve(time_limit=1.5).status is kf.SolveStatus.UNKNOWN
    monkeypatch.undo()
    assert reproduction.solve().to_dict() == kf.solve(model, where).to_dict()


def test_a_session_time_limit_is_each_call_s_and_checked():
    model, where = bundled("stacking", "two_pairs")
    with pytest.raises(kf.KfsemError, match="time_limit is -1"):
        kf.Reproduction(model, where, time_limit=-1)
    limited = kf.Reproduction(model, where, time_limit=60)
    assert limited.solve().feasible and limited.solve(time_limit=30).feasible


def test_the_session_s_example_runs_as_written(monkeypatch):
    import doctest

    monkeypatch.chdir(ROOT)  # the example's paths are the repository's
    failed, tried = doctest.testmod(session)
    assert tried >= 3 and failed == 0
