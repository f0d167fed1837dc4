"""Fixtures shared by the test modules: learned and bundled models, bundled scenes.

Session-scoped, because a TaskModel is immutable and a Scene read-only (arrays and
attribute tables): no test can change what another one gets. The test helpers
(``builders``, ``random_tasks``, ``model_compare``) sit beside this file and are imported
by name.
"""

from __future__ import annotations

import functools
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from builders import stacking_document

from kfsem_csp import (
    LearningConfig,
    Scene,
    TaskModel,
    demonstrations_from_dict,
    learn,
    load_model,
    load_scene,
)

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
def stacking_lean() -> TaskModel:
    """:func:`stacking` without the equalities its domains imply (category, instance): one
    equality, the colour's, for the tests of how each constraint is encoded."""
    return learn(demonstrations_from_dict(stacking_document()),
                 config=LearningConfig(implied_equalities=False))


@pytest.fixture(scope="session")
def bundled_models() -> dict[str, TaskModel]:
    """Task name -> the model saved in models/."""
    return {task: load_model(ROOT / "models" / f"{task}.json") for task in TASKS}


@pytest.fixture(scope="session")
def bundled_scene():
    """``bundled_scene("stacking", "case1")``: a scene of instances/, read once per session."""
    @functools.cache
    def read(task: str, name: str) -> Scene:
        return load_scene(ROOT / "instances" / task / "scenes" / f"{name}.json")

    return read


class Background:
    """A real process started early, its output going to files (a pipe could fill and stall it)."""

    def __init__(self, command: list, folder: Path, name: str, terminal: bool = False,
                 **options: Any) -> None:
        self._out = open(folder / f"{name}.out", "w+b")  # noqa: SIM115 (closed in result())
        self._leader = None
        if terminal:  # standard error on a terminal of its own, as a person at a shell sees it
            import pty

            self._leader, follower = pty.openpty()
            err: Any = follower
        else:
            self._err = open(folder / f"{name}.err", "w+b")  # noqa: SIM115
            err = self._err
        self.process = subprocess.Popen([str(c) for c in command], stdin=subprocess.DEVNULL,
                                        stdout=self._out, stderr=err, **options)
        if terminal:
            os.close(follower)
        self._result: subprocess.CompletedProcess | None = None

    def result(self) -> subprocess.CompletedProcess:
        """Wait for the process; its exit code, standard output and standard error as text."""
        if self._result is None:
            self.process.wait(timeout=120)
            self._out.seek(0)
            out = self._out.read().decode()
            if self._leader is None:
                self._err.seek(0)
                err = self._err.read().decode()
            else:
                err = _drain(self._leader).decode()
            self._result = subprocess.CompletedProcess(self.process.args, self.process.returncode,
                                                       out, err)
        return self._result

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


def _drain(leader: int) -> bytes:
    """Everything written to a terminal whose process has ended."""
    seen = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # EIO: the last reader of a closed terminal
            break
        if not chunk:
            break
        seen += chunk
    os.close(leader)
    return seen


class Early:
    """Real processes of the selected tests, started before the first test runs.

    The test run itself is one process on one core; a test that waits for a subprocess
    leaves the other core idle. So a test module may define ``start_early(early)``, which
    starts its processes with :meth:`run`; it is called before the first test when any
    of the module's tests is selected, and the tests fetch the same processes by name.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self._runs: dict[str, Background] = {}

    def run(self, name: str, command: list, **options: Any) -> Background:
        """The process called ``name``, started now unless it runs already."""
        if name not in self._runs:
            self._runs[name] = Background(command, self.folder, name, **options)
        return self._runs[name]

    def __getitem__(self, name: str) -> Background:
        return self._runs[name]

    def stop(self) -> None:
        for run in self._runs.values():
            run.stop()


@pytest.fixture(scope="session", autouse=True)
def early(request, tmp_path_factory) -> Iterator[Early]:
    """The :class:`Early` processes: started at once for every selected module that has some."""
    starter = Early(tmp_path_factory.mktemp("early"))
    modules = {item.module for item in request.session.items if hasattr(item, "module")}
    for module in sorted(modules, key=lambda m: m.__name__):
        if hasattr(module, "start_early"):
            module.start_early(starter)
    yield starter
    starter.stop()
