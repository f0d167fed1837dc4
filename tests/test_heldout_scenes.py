"""The held-out scene generator (benchmarks/heldout_scenes.py): its scenes load, and the
number of groupings it claims by construction is what the library finds."""

import importlib.util
import sys
from pathlib import Path

import pytest

import kfsem_csp as kf

ROOT = Path(__file__).resolve().parent.parent


def _load_generator():
    spec = importlib.util.spec_from_file_location("heldout_scenes", ROOT / "benchmarks" / "heldout_scenes.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look the module up by name
    spec.loader.exec_module(module)
    return module


heldout = _load_generator()

@pytest.fixture(scope="module")
def models():
    return {task: kf.load_model(ROOT / "models" / f"{task}.json") for task in heldout.TASKS}


@pytest.mark.parametrize("variant", heldout.VARIANTS)
@pytest.mark.parametrize("task", heldout.TASKS)
def test_expected_count_is_what_the_library_enumerates(models, task, variant):
    n = 100
    document = heldout.scene(task, n, variant, seed=1)
    scene = kf.scene_from_dict(document)
    assert scene.n_objects == n
    found = kf.enumerate_groupings(models[task], scene, time_limit=20)
    assert found.complete
    assert len(found.indices()) == heldout.expected(task, n, variant, seed=1)


@pytest.mark.parametrize("task", heldout.TASKS)
def test_highest_grouping_uses_the_highest_ids(models, task):
    n = 100
    scene = kf.scene_from_dict(heldout.scene(task, n, "highest", seed=2))
    (grouping,) = list(kf.enumerate_groupings(models[task], scene, time_limit=20))
    used = {int(object_id[1:]) for object_id in grouping.assignment.values()}
    assert used == set(range(n - len(used) + 1, n + 1))


def test_scenes_are_deterministic_for_a_seed_and_differ_between_seeds():
    assert heldout.scene("serving", 60, "none", seed=4) == heldout.scene("serving", 60, "none", seed=4)
    assert heldout.scene("serving", 60, "none", seed=4) != heldout.scene("serving", 60, "none", seed=5)


def test_repetitions_scene_packs_its_per_colour_bound(models):
    scene = kf.scene_from_dict(heldout.repetitions_scene(60, seed=3))
    plan = kf.plan_repetitions(models["stacking"], scene, time_limit=20)
    assert plan.optimal
    assert len(plan.repetitions) == heldout.expected_repetitions(60, seed=3)


def test_spatial_failure_scene_fails_on_a_spatial_relation(models):
    scene = kf.scene_from_dict(heldout.spatial_failure_scene(60, seed=3))
    explanation = kf.explain(models["serving"], scene, time_limit=20)
    assert explanation.status == kf.SolveStatus.INFEASIBLE
    assert any(member["kind"] == "relation" for member in explanation.to_dict()["core"])
