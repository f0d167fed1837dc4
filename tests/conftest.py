"""Fixtures shared by the test modules: learned and bundled models, bundled scenes.

Session-scoped, because a TaskModel is immutable: no test can change what another
one gets. The test helpers (``builders``, ``random_tasks``, ``model_compare``) sit
beside this file and are imported by name.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from builders import stacking_document

from kfsem_csp import Scene, TaskModel, demonstrations_from_dict, learn, load_model, load_scene

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("figure2", "serving", "sorting", "stacking")


@pytest.fixture(scope="session")
def root() -> Path:
    """The repository's top folder (instances/, models/, docs/)."""
    return ROOT


@pytest.fixture(scope="session")
def stacking() -> TaskModel:
    """The stacking task learned from the three small demonstrations of ``builders``."""
    return learn(demonstrations_from_dict(stacking_document()))


@pytest.fixture(scope="session")
def bundled_models() -> dict[str, TaskModel]:
    """Task name -> the model saved in models/."""
    return {task: load_model(ROOT / "models" / f"{task}.json") for task in TASKS}


@pytest.fixture(scope="session")
def bundled_scene():
    """``bundled_scene("stacking", "case1")``: a scene of instances/."""
    def read(task: str, name: str) -> Scene:
        return load_scene(ROOT / "instances" / task / "scenes" / f"{name}.json")

    return read
