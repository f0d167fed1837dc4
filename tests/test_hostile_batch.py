"""Hostile input to ``kfsem batch`` (kfsem_csp.batch), from issue 24: item 6.

- 6: a batch killed with ``kill -9`` leaves no worker process (nor resource tracker) behind.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "models" / "stacking.json"
STACKING_SCENES = ROOT / "instances" / "stacking" / "scenes"


# ------------------------------------------------------------- 6: kill -9 of a batch

def _stat(pid: int) -> tuple[int, str, int] | None:
    """(parent pid, state, start time) of a process from /proc, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after "pid (command) "
    return int(fields[1]), fields[0], int(fields[19])


def _descendants(root: int) -> dict[int, int]:
    """pid -> start time of every living process whose parent chain leads to ``root``."""
    parents: dict[int, tuple[int, int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (found := _stat(int(entry))) is not None:
            parents[int(entry)] = (found[0], found[2])
    below: dict[int, int] = {}
    frontier = [root]
    while frontier:
        parent = frontier.pop()
        for pid, (ppid, started) in parents.items():
            if ppid == parent and pid not in below:
                below[pid] = started
                frontier.append(pid)
    return below


def _alive(pid: int, started: int) -> bool:
    found = _stat(pid)
    return found is not None and found[1] != "Z" and found[2] == started


def _wait_for(condition, seconds: float, step: float = 0.05) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(step)
    return condition()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_batch_killed_by_kill_9_leaves_no_worker_behind(tmp_path):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for copy in range(250):  # far more work than the seconds before the kill
        for scene in STACKING_SCENES.glob("*.json"):
            shutil.copy(scene, scenes / f"{copy:03d}-{scene.name}")
    output = tmp_path / "results.jsonl"
    program = "import sys; from kfsem_csp.cli import main; sys.exit(main(sys.argv[1:]))"
    batch = subprocess.Popen([sys.executable, "-c", program, "batch", str(STACKING),
                              "--scenes", str(scenes), "-o", str(output), "--jobs", "2"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    below: dict[int, int] = {}
    try:
        def running() -> bool:  # both workers solving: a record is out
            below.update(_descendants(batch.pid))
            return output.exists() and output.read_bytes().count(b"\n") >= 1
        assert _wait_for(running, 60), "the batch wrote no record"
        below.update(_descendants(batch.pid))
        assert len(below) >= 3  # two workers and multiprocessing's resource tracker
        batch.send_signal(signal.SIGKILL)
        batch.wait(10)
        _wait_for(lambda: not any(_alive(p, s) for p, s in below.items()), 15)
        survivors = [pid for pid, started in below.items() if _alive(pid, started)]
        assert survivors == []
    finally:
        if batch.poll() is None:
            batch.kill()
            batch.wait(10)
        for pid, started in below.items():
            if _alive(pid, started):
                os.kill(pid, signal.SIGKILL)
