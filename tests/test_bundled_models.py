"""models/ stays in step with instances/: each saved model is what learning gives now."""

import importlib.util
import sys
from pathlib import Path

import pytest

from kfsem_csp import learn, load_demonstrations, load_model

ROOT = Path(__file__).resolve().parent.parent
TASKS = sorted(p.parent.name for p in (ROOT / "instances").glob("*/demonstrations.json"))


def test_every_instance_has_a_model():
    assert TASKS == sorted(p.stem for p in (ROOT / "models").glob("*.json"))
    assert set(TASKS) == {"figure2", "serving", "sorting", "stacking"}


@pytest.mark.parametrize("task", TASKS)
def test_model_equals_a_fresh_learning(task):
    fresh = learn(load_demonstrations(ROOT / "instances" / task / "demonstrations.json"))
    saved = load_model(ROOT / "models" / f"{task}.json")
    assert saved == fresh, (f"models/{task}.json is stale; regenerate it as models/README.md "
                            "says")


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
