"""Hostile input to ``kfsem batch`` (kfsem_csp.batch), from issue 24: items 6, 7 and the
Dask part of item 11.

- 6: a batch killed with ``kill -9`` leaves no worker process (nor resource tracker) behind;
- 7: resume is keyed by content: a replaced model or scene, or another time limit, is
  solved again, an unchanged job is kept, and records written before ``input_sha256``
  existed are run again;
- 11: a bad or dead ``--dask`` address is a KfsemError (exit 2), and a real scheduler with
  worker processes started in another folder, sharing no path with this process, gets the
  serial run's records (the documents are sent, not their paths).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from kfsem_csp import KfsemError
from kfsem_csp.batch import run_batch, solve_many
from kfsem_csp.cli import main

ROOT = Path(__file__).resolve().parent.parent
STACKING = ROOT / "models" / "stacking.json"
STACKING_SCENES = ROOT / "instances" / "stacking" / "scenes"


def _without_seconds(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in records]


def _records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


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


# ------------------------------------------------------------- 7: resume by content

@pytest.fixture()
def small_batch(tmp_path) -> tuple[Path, Path]:
    """m/model.json (the stacking model) and a folder of three stacking scenes."""
    (tmp_path / "m").mkdir()
    model = tmp_path / "m" / "model.json"
    shutil.copy(STACKING, model)
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for name in ("case1", "case2", "two_pairs"):
        shutil.copy(STACKING_SCENES / f"{name}.json", scenes)
    return model, scenes


def test_a_replaced_model_is_solved_again(small_batch, tmp_path, capsys):
    model, scenes = small_batch
    output = tmp_path / "stale.jsonl"
    args = ["batch", str(model), "--scenes", str(scenes), "-o", str(output), "--jobs", "1"]
    assert main(args) == 0
    first = _records(output)
    shutil.copy(ROOT / "models" / "serving.json", model)  # another task, the same name
    capsys.readouterr()
    main(args)
    assert f"{output}: 3 job(s) run, 0 already there" in capsys.readouterr().out
    lines = _records(output)
    assert lines[:3] == first  # never rewritten
    fresh = list(solve_many([model], scenes))
    assert _without_seconds(lines[3:]) == _without_seconds(fresh)
    assert [r["solution"] for r in fresh] != [r["solution"] for r in first]


def test_a_replaced_scene_is_solved_again_and_the_others_kept(small_batch, tmp_path):
    model, scenes = small_batch
    output = tmp_path / "results.jsonl"
    assert run_batch([model], scenes, output) == (3, 0)
    first = _records(output)
    shutil.copy(STACKING_SCENES / "case3.json", scenes / "case2.json")
    kept: list[tuple[str, str]] = []
    assert run_batch([model], scenes, output, on_kept=lambda *k: kept.append(k)) == (1, 2)
    assert kept == [(first[0]["job"], first[0]["status"]), (first[2]["job"], first[2]["status"])]
    lines = _records(output)
    assert lines[:3] == first
    assert _without_seconds(lines[3:]) == _without_seconds(list(solve_many([model], scenes)))[1:2]
    assert lines[3]["input_sha256"] != first[1]["input_sha256"]
    assert run_batch([model], scenes, output) == (0, 3)  # unchanged now: all kept


def test_another_time_limit_per_job_is_solved_again(small_batch, tmp_path):
    model, scenes = small_batch
    output = tmp_path / "results.jsonl"
    assert run_batch([model], scenes, output) == (3, 0)
    assert run_batch([model], scenes, output, time_limit_per_job=30.0) == (3, 0)
    assert run_batch([model], scenes, output, time_limit_per_job=30.0) == (0, 3)
    assert run_batch([model], scenes, output) == (0, 3)  # both kinds of record are there


def test_records_written_before_input_sha256_existed_are_run_again(small_batch, tmp_path):
    model, scenes = small_batch
    output = tmp_path / "old.jsonl"
    old = [{k: v for k, v in r.items() if k != "input_sha256"}
           for r in solve_many([model], scenes)]
    output.write_text("".join(json.dumps(r) + "\n" for r in old), encoding="utf-8")
    assert run_batch([model], scenes, output) == (3, 0)
    lines = _records(output)
    assert lines[:3] == old
    assert [r["job"] for r in lines[3:]] == [r["job"] for r in old]


def test_a_fifo_named_as_model_is_an_error_record_not_a_hang(small_batch, tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    _, scenes = small_batch
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    records = list(solve_many([fifo], scenes))
    assert [r["status"] for r in records] == ["error"] * 3
    assert all("is not a regular file" in r["error"] and str(fifo) in r["error"]
               for r in records)


# ------------------------------------------------------------- 11: Dask addresses

@pytest.mark.parametrize(("address", "message"), [
    ("garbage", "is not a scheduler address"),
    ("tcp://127.0.0.1", "is not a scheduler address"),
    ("tcp://127.0.0.1:99999", "is not a scheduler address"),
    ("tls://127.0.0.1:1", "not tls://"),
    ("ucx://127.0.0.1:1", "not ucx://"),
])
def test_a_bad_dask_address_is_refused_with_exit_2(small_batch, tmp_path, capsys, address,
                                                   message):
    pytest.importorskip("distributed")
    model, scenes = small_batch
    output = tmp_path / "results.jsonl"
    assert main(["batch", str(model), "--scenes", str(scenes), "-o", str(output),
                 "--dask", address]) == 2
    assert message in capsys.readouterr().err
    assert not output.exists() or output.read_bytes() == b""


def test_a_dead_dask_address_is_refused_after_the_connect_timeout(small_batch, tmp_path,
                                                                  capsys, monkeypatch):
    import kfsem_csp.batch as batch

    pytest.importorskip("distributed")
    monkeypatch.setattr(batch, "DASK_CONNECT_TIMEOUT", 0.5)  # kept short for the test
    model, scenes = small_batch
    output = tmp_path / "results.jsonl"
    assert main(["batch", str(model), "--scenes", str(scenes), "-o", str(output),
                 "--dask", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler at 'tcp://127.0.0.1:1' within 0.5 s" in err
    with pytest.raises(KfsemError, match="within 0.5 s"):
        list(solve_many([model], scenes, dask="tcp://127.0.0.1:1"))


# ------------------------------------------------------------- 11: a real Dask cluster

def _stop(processes: list[subprocess.Popen]) -> None:
    """End the cluster's processes: SIGKILL, since a Dask worker told to stop gracefully
    may wait for its thread pool for many seconds, and nothing of theirs is kept."""
    for process in processes:
        if process.poll() is None:
            process.kill()
    for process in processes:
        process.wait(10)


@pytest.fixture(scope="module")
def dask_scheduler(tmp_path_factory) -> Iterator[str]:
    """The address of a ``dask scheduler`` on 127.0.0.1 with two ``dask worker``
    processes, all started in a folder of their own, so that no relative path of the
    client means anything to them."""
    distributed = pytest.importorskip("distributed")
    elsewhere = tmp_path_factory.mktemp("dask-elsewhere")
    scheduler_file = elsewhere / "scheduler.json"
    log = open(elsewhere / "log.txt", "wb")  # noqa: SIM115 (closed below)
    dask = [sys.executable, "-m", "dask"]
    processes = [subprocess.Popen(
        dask + ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                "--scheduler-file", str(scheduler_file)],
        cwd=elsewhere, stdout=log, stderr=log)]
    try:
        assert _wait_for(lambda: scheduler_file.exists() and scheduler_file.stat().st_size,
                         30), "the Dask scheduler did not start"
        address = json.loads(scheduler_file.read_text())["address"]
        for k in range(2):
            processes.append(subprocess.Popen(
                dask + ["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                        "--host", "127.0.0.1", "--local-directory", str(elsewhere / f"w{k}")],
                cwd=elsewhere, stdout=log, stderr=log))
        with distributed.Client(address, timeout="30s", set_as_default=False) as client:
            client.wait_for_workers(2, timeout=30)
        yield address
    finally:
        _stop(processes)
        log.close()


def test_a_dask_cluster_elsewhere_gets_the_documents_not_their_paths(dask_scheduler, tmp_path,
                                                                      monkeypatch):
    monkeypatch.chdir(ROOT)  # relative paths, which mean nothing in the workers' folder
    model, scenes = "models/serving.json", "instances/serving/scenes"
    output = tmp_path / "results.jsonl"
    assert main(["batch", model, "--scenes", scenes, "-o", str(output),
                 "--dask", dask_scheduler]) == 0
    serial = list(solve_many([model], scenes))
    assert [r["status"] for r in serial] != ["error"] * len(serial)
    assert _without_seconds(_records(output)) == _without_seconds(serial)
