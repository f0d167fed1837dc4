"""models/ stays in step with instances/: each saved model is what learning gives now.

Models are compared field by field, floats within the tolerance of tests/model_compare.py,
so that another CPU's BLAS kernels cannot fail the suite.
"""

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from model_compare import REL_TOL, differences

from kfsem_csp import demonstrations_from_dict, learn, load_demonstrations

ROOT = Path(__file__).resolve().parent.parent
TASKS = sorted(p.parent.name for p in (ROOT / "instances").glob("*/demonstrations.json"))


def test_every_instance_has_a_model():
    assert TASKS == sorted(p.stem for p in (ROOT / "models").glob("*.json"))
    assert set(TASKS) == {"figure2", "serving", "sorting", "stacking"}


@pytest.mark.parametrize("task", TASKS)
def test_model_equals_a_fresh_learning(task, bundled_models):
    fresh = learn(load_demonstrations(ROOT / "instances" / task / "demonstrations.json"))
    saved = bundled_models[task]
    found = differences(saved.to_dict(), fresh.to_dict())
    assert not found, (f"models/{task}.json differs from a fresh learning (floats compared "
                       f"within a relative {REL_TOL}) at:\n  " + "\n  ".join(found[:20])
                       + "\nIf learning or the instance changed on purpose, regenerate the "
                       "models as models/README.md says.")


def _one_ulp_away(value):
    """Every float of a JSON tree moved by one unit in the last place, alternately up and down."""
    if isinstance(value, float):
        direction = math.inf if hash(value) % 2 else -math.inf
        return float(np.nextafter(value, direction))
    if isinstance(value, dict):
        return {k: _one_ulp_away(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_one_ulp_away(v) for v in value]
    return value


@pytest.mark.parametrize("task", TASKS)
def test_inputs_one_ulp_away_learn_the_same_model(task, bundled_models):
    """What a CPU's last bit can change never changes the model beyond the tolerance."""
    path = ROOT / "instances" / task / "demonstrations.json"
    nudged = _one_ulp_away(json.loads(path.read_text(encoding="utf-8")))
    fresh = learn(demonstrations_from_dict(nudged))
    assert differences(bundled_models[task].to_dict(), fresh.to_dict()) == []


def test_the_comparison_names_the_field_and_the_difference(bundled_models):
    saved = bundled_models["stacking"].to_dict()
    edited = json.loads(json.dumps(saved))
    edited["nodes"][1]["pose"]["position"][0] += 1e-6
    [found] = differences(saved, edited)
    assert found.startswith("model.nodes[1].pose.position[0]: ") and "differ by 1e-06" in found


def _generator():
    spec = importlib.util.spec_from_file_location("generate", ROOT / "instances" / "generate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look themselves up there
    spec.loader.exec_module(module)
    return module


def test_instances_are_what_their_generator_writes(tmp_path, monkeypatch):
    generate = _generator()
    monkeypatch.setattr(generate, "HERE", tmp_path)
    generate.main()
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.json"))
    bundled = sorted(p.relative_to(ROOT / "instances") for p in (ROOT / "instances").rglob("*.json"))
    assert written == bundled
    for relative in written:
        assert (tmp_path / relative).read_text() == (ROOT / "instances" / relative).read_text()
