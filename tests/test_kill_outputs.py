"""Issue 24, item 8 and "every outputs-writing command survives kill -9": the kill tests.

Each command that writes an output (``learn -o``, ``solve --bag``, ``show -o``, ``show --3d
-o``, ``show -o FILE.mcap``, ``import-bag -o``, ``batch -o``; ``explain``, ``validate`` and
``demo`` write nothing) is started as a real process and killed with SIGKILL at three
moments: at once, as soon as anything appears or changes in its output folder (the write has
begun), and after a seeded random delay. After each kill the output path holds the old bytes
(an existing file replaced with ``--force``), nothing (a bag, never overwritten), or the
complete new output, read back by its own reader, never a part of one, and no file but the
output is in sight (a killed write may leave a hidden ``.NAME.*.tmp``). A bag is never
overwritten, so after its kills a rerun must succeed and write the complete bag. A batch
appends: every complete line is a record, and the rerun finishes the jobs that are missing,
each once.

The runs start before the first test of the session, two at a time in threads (see
:func:`start_early`), so they overlap the rest of the suite.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from kfsem_csp import load_demonstrations, load_model

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "instances" / "stacking"
MODEL = ROOT / "models" / "stacking.json"
SCENE = STACKING / "scenes" / "case2.json"
OLD = b"old bytes, kept unless the new output is complete\n"


@dataclass(frozen=True)
class Scenario:
    """A command writing ``output`` (in the test's folder) and how to check its result."""

    arguments: tuple[str, ...]
    output: str
    complete: Callable[[Path], None]  # raises AssertionError unless the output is whole
    old: bytes | None = OLD  # pre-created before each run (None: the output must not exist)
    needs: str | None = None  # the optional package the command needs
    appends: bool = False  # a batch output: kept across runs, complete lines only


def _model_file(path: Path) -> None:
    load_model(path)


def _png(path: Path) -> None:
    data = path.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")


def _html(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert "plotly" in text and text.rstrip().endswith("</html>")


def _demonstrations(path: Path) -> None:
    assert len(load_demonstrations(path).demonstrations) == 1


def _bag(path: Path) -> None:
    from rosbags.highlevel import AnyReader

    from kfsem_csp.io.bags import GRIPPER_COMMAND_TOPIC, TARGET_TOPIC, TARGETS_TOPIC

    with AnyReader([path]) as reader:
        counts = {topic: info.msgcount for topic, info in reader.topics.items()}
        assert sum(1 for _ in reader.messages()) == sum(counts.values())
    assert counts == {TARGETS_TOPIC: 1, TARGET_TOPIC: 2, GRIPPER_COMMAND_TOPIC: 2,
                      "/tf_static": 1}


def _recording(path: Path) -> None:
    from rosbags.highlevel import AnyReader

    from kfsem_csp.recording import MARKERS_TOPIC

    with AnyReader([path]) as reader:  # 13 keyframes, the scene, its grouping, 2 targets
        assert reader.topics[MARKERS_TOPIC].msgcount == 16
        assert sum(1 for _ in reader.messages()) == sum(
            info.msgcount for info in reader.topics.values())


def _records(path: Path) -> list[str]:
    """The job keys of the complete lines of a batch output (a cut last line is not one)."""
    if not path.exists():
        return []
    lines = path.read_bytes().split(b"\n")[:-1]
    keys = [json.loads(line)["job"] for line in lines]
    assert len(keys) == len(set(keys)), "a job recorded twice"
    return keys


def _scenarios(folder: Path) -> dict[str, Scenario]:
    scenes = folder / "scenes"
    scenes.mkdir()
    for scene in sorted((STACKING / "scenes").glob("*.json")):
        shutil.copy(scene, scenes / scene.name)
    n_scenes = len(list(scenes.iterdir()))

    def batch_complete(path: Path) -> None:
        assert len(_records(path)) == n_scenes

    scenarios = {
        "learn": Scenario(("learn", str(STACKING / "demonstrations.json"), "-o", "model.json",
                           "--force"), "model.json", _model_file),
        "solve_bag": Scenario(("solve", str(MODEL), str(SCENE), "--bag", "targets"),
                              "targets", _bag, old=None, needs="rosbags"),
        "show_png": Scenario(("show", str(MODEL), "--scene", str(SCENE), "-o", "picture.png",
                              "--force"), "picture.png", _png, needs="matplotlib"),
        "show_3d": Scenario(("show", str(MODEL), "--scene", str(SCENE), "--3d", "-o",
                             "view.html", "--force"), "view.html", _html, needs="plotly"),
        "show_mcap": Scenario(("show", str(MODEL), "--demonstrations",
                               str(STACKING / "demonstrations.json"), "--scene", str(SCENE),
                               "-o", "recording.mcap", "--force"), "recording.mcap",
                              _recording, needs="rosbags"),
        "batch": Scenario(("batch", str(MODEL), "--scenes", str(scenes), "-o", "out.jsonl",
                           "--jobs", "1"), "out.jsonl", batch_complete, old=None,
                          appends=True),
    }
    if _importable("rosbags"):
        scenarios["import_bag"] = _import_bag(folder)
    return scenarios


def _importable(module: str | None) -> bool:
    if module is None:
        return True
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def _import_bag(folder: Path) -> Scenario:
    from test_bags import replay, sidecar_of  # the bag writer of the bag tests

    stacking = json.loads((STACKING / "demonstrations.json").read_text(encoding="utf-8"))
    demonstration = stacking["demonstrations"][0]
    replay(demonstration, folder / "demo", "mcap")
    (folder / "sidecar.json").write_text(json.dumps(sidecar_of(demonstration)))
    (folder / "schema.json").write_text(json.dumps(stacking["attributes"]))
    return Scenario(("import-bag", str(folder / "demo"), "-o", "demos.json", "--force",
                     "--base-frame", "world", "--tool-frame", "tool", "--gripper-topic",
                     "/gripper", "--gripper-threshold", "0.04", "--keyframes", "topic",
                     "--keyframe-topic", "/keyframe", "--attributes",
                     str(folder / "sidecar.json"), "--schema", str(folder / "schema.json")),
                    "demos.json", _demonstrations, needs="rosbags")


def _listing(folder: Path) -> dict[str, int]:
    """Name -> size of what is in ``folder`` (a folder counts its files' sizes)."""
    seen = {}
    for entry in os.scandir(folder):
        try:
            if entry.is_dir(follow_symlinks=False):
                seen[entry.name] = sum(f.stat().st_size for f in Path(entry.path).rglob("*")
                                       if f.is_file())
            else:
                seen[entry.name] = entry.stat(follow_symlinks=False).st_size
        except FileNotFoundError:  # renamed or removed while we looked
            seen[entry.name] = -1
    return seen


# One thread at a time starts a process: once in about ten runs, two threads starting
# processes together here made one exec fail with EFAULT ("Bad address").
_SPAWNING = threading.Lock()


def _start(scenario: Scenario, folder: Path) -> subprocess.Popen:
    with _SPAWNING:
        return subprocess.Popen([sys.executable, "-m", "kfsem_csp.cli", *scenario.arguments],
                                cwd=folder, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _kill(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.kill(process.pid, signal.SIGKILL)
    process.communicate(timeout=60)


def _kill_when_writing(process: subprocess.Popen, folder: Path, jitter: float) -> float:
    """Kill ``process`` ``jitter`` s after its folder first changes; the seconds that took."""
    started, before = time.monotonic(), _listing(folder)
    while process.poll() is None and _listing(folder) == before:
        time.sleep(0.002)
    time.sleep(jitter)
    _kill(process)
    return time.monotonic() - started


def _check(scenario: Scenario, folder: Path, moment: str) -> None:
    """The output is the old bytes, absent (when there were none), or complete."""
    output = folder / scenario.output
    visible = {name for name in os.listdir(folder) if not name.startswith(".")}
    assert visible <= {scenario.output}, f"killed {moment}: stray files {visible}"
    if scenario.appends:
        _records(output)  # complete lines only, each job once
        return
    if output.exists() and (output.is_dir() or output.read_bytes() != scenario.old):
        try:
            scenario.complete(output)
        except Exception as error:
            raise AssertionError(f"killed {moment}: '{scenario.output}' is neither the old "
                                 f"bytes nor a complete output ({error!r})") from None
    else:
        assert output.exists() == (scenario.old is not None), f"killed {moment}"


def _reset(scenario: Scenario, folder: Path) -> None:
    """Put the old bytes back before the next kill (a complete bag is removed instead)."""
    output = folder / scenario.output
    if scenario.old is not None:
        output.write_bytes(scenario.old)
    elif output.is_dir():
        shutil.rmtree(output)


def run_kills(name: str, scenario: Scenario, folder: Path) -> None:
    """Three kills at seeded moments; then, where a leftover could block or spoil the next
    run (a bag is never overwritten, a batch resumes), a rerun that must complete."""
    rng = random.Random(f"kill -9 {name}")
    _reset(scenario, folder)
    _kill(_start(scenario, folder))  # right at the start
    _check(scenario, folder, "at the start")
    _reset(scenario, folder)
    took = _kill_when_writing(_start(scenario, folder), folder, rng.uniform(0, 0.003))
    _check(scenario, folder, "as it began writing")
    _reset(scenario, folder)
    process = _start(scenario, folder)
    time.sleep(rng.uniform(0.0, 1.2 * took))
    _kill(process)
    _check(scenario, folder, "after a random delay")
    if scenario.old is not None:  # --force replaces the file: nothing can stand in the way
        return
    _reset(scenario, folder)
    rerun = _start(scenario, folder)
    _, err = rerun.communicate(timeout=120)
    assert rerun.returncode == 0, f"the rerun after the kills failed: {err.decode()}"
    scenario.complete(folder / scenario.output)


COMMANDS = ("learn", "solve_bag", "show_png", "show_3d", "show_mcap", "import_bag", "batch")
_RUNS: dict[str, Future] = {}


def start_early(early) -> None:
    """Start every kill run, two at a time, before the first test (``conftest.Early``).

    Each run mostly waits on its own process, so the runs use the core the test run
    leaves idle, and the tests below only collect their results.
    """
    folder = early.folder / "kills"
    folder.mkdir()
    pool = ThreadPoolExecutor(max_workers=2)
    for name, scenario in _scenarios(folder).items():
        if _importable(scenario.needs):
            (folder / name).mkdir()
            _RUNS[name] = pool.submit(run_kills, name, scenario, folder / name)
    pool.shutdown(wait=False)


@pytest.mark.parametrize("command", COMMANDS)
def test_kill_minus_nine_leaves_old_or_complete_output(command: str) -> None:
    if command not in _RUNS:
        pytest.skip(f"'{command}' needs an optional package that is not installed")
    _RUNS[command].result(timeout=300)
