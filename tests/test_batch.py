"""Batch reproduction (kfsem_csp.batch): every model x every scene, in job order, the same
records however the jobs run (here, in one process, in two processes, on a Dask
LocalCluster), resumable JSON Lines output, and a job's bad input kept to its own record.

Process pools start slowly (each worker imports ortools): one two-process run serves the
whole module.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import kfsem_csp
from kfsem_csp import KfsemError
from kfsem_csp.batch import STATUSES, Job, job_list, run_batch, solve_many

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("figure2", "serving", "sorting", "stacking")
MODELS = [ROOT / "models" / f"{task}.json" for task in TASKS]


def _without_seconds(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in records]


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> Path:
    """Every bundled scene in one folder, named '<task>-<scene>.json'."""
    folder = tmp_path_factory.mktemp("scenes")
    for task in TASKS:
        for scene in (ROOT / "instances" / task / "scenes").glob("*.json"):
            shutil.copy(scene, folder / f"{task}-{scene.name}")
    return folder


@pytest.fixture(scope="module")
def serial(scenes) -> list[dict]:
    """Every bundled model x every bundled scene, solved in this process."""
    return list(solve_many(MODELS, scenes))


def test_the_jobs_are_every_model_by_every_scene_file_sorted(tmp_path):
    folder = tmp_path / "scenes"
    (folder / "sub").mkdir(parents=True)
    for name in ("b.json", "a.yaml", "C.yml", "d.JSON", ".hidden.json", "notes.txt",
                 "sub/e.json"):
        (folder / name).write_text("{}")
    (tmp_path / "m2.json").write_text("{}")
    (tmp_path / "m1.json").write_text("{}")
    models = [tmp_path / "m2.json", tmp_path / "m1.json", tmp_path / "m2.json"]
    jobs = job_list(models, folder)
    names = ["C.yml", "a.yaml", "b.json", "d.JSON"]
    assert jobs == [Job(str(tmp_path / m), str(folder / s)) for m in ("m1.json", "m2.json")
                    for s in names]
    assert jobs[0].key == "m1.json::C.yml"


def test_job_keys_cannot_clash(tmp_path):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "model.json").write_text("{}")
    (tmp_path / "s.json").write_text("{}")
    with pytest.raises(KfsemError, match="two models have the file name 'model.json'"):
        job_list([tmp_path / "a/model.json", tmp_path / "b/model.json"], tmp_path)
    (tmp_path / "x::y.json").write_text("{}")
    with pytest.raises(KfsemError, match="holds '::'"):
        job_list([tmp_path / "x::y.json"], tmp_path)


def test_a_batch_that_cannot_start_says_why(tmp_path):
    with pytest.raises(KfsemError, match="does not exist"):
        solve_many(MODELS, tmp_path / "missing")
    with pytest.raises(KfsemError, match="holds no scene files"):
        solve_many(MODELS, tmp_path)
    with pytest.raises(KfsemError, match="no task model"):
        solve_many([], tmp_path)
    (tmp_path / "s.json").write_text("{}")
    with pytest.raises(KfsemError, match="jobs must be"):
        solve_many(MODELS, tmp_path, jobs=0)
    with pytest.raises(KfsemError, match="positive number of seconds"):
        solve_many(MODELS, tmp_path, time_limit_per_job=0)
    with pytest.raises(KfsemError, match="not both"):
        solve_many(MODELS, tmp_path, jobs=2, dask="tcp://127.0.0.1:1")


def test_serial_records_are_the_solutions_in_job_order(serial, scenes):
    jobs = job_list(MODELS, scenes)
    assert [r["job"] for r in serial] == [j.key for j in jobs]
    assert [(r["model"], r["scene"]) for r in serial] == [(j.model, j.scene) for j in jobs]
    assert json.loads(json.dumps(serial)) == serial  # JSON-ready as it is
    for record in serial:
        assert set(record) == {"job", "model", "scene", "input_sha256", "status", "solution",
                               "error", "seconds"}
        assert record["seconds"] >= 0
    own = {(r["model"], r["scene"]): r for r in serial
           if Path(r["scene"]).name.startswith(Path(r["model"]).stem + "-")}
    assert len(own) == 12
    for (model, scene), record in own.items():
        solution = kfsem_csp.solve(kfsem_csp.load_model(model), kfsem_csp.load_scene(scene))
        assert record["solution"] == solution.to_dict()
        assert record["status"] == solution.status.value and record["error"] is None
    assert {r["status"] for r in own.values()} == {"feasible", "infeasible"}


def test_two_processes_give_the_serial_records(serial, scenes):
    seen = []
    records = list(solve_many(MODELS, scenes, jobs=2,
                              progress=lambda done, total: seen.append((done, total))))
    assert _without_seconds(records) == _without_seconds(serial)
    assert seen == [(k, len(serial)) for k in range(len(serial) + 1)]


def test_a_dask_cluster_gives_the_serial_records(serial, scenes):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        by_address = list(solve_many(MODELS, scenes, dask=cluster.scheduler_address))
        with distributed.Client(cluster) as client:
            done = {r["input_sha256"] for r in serial[:5]}
            by_client = list(solve_many(MODELS, scenes, dask=client, done=done))
            assert client.status == "running"  # a client passed in is left open
    assert _without_seconds(by_address) == _without_seconds(serial)
    assert _without_seconds(by_client) == _without_seconds(serial[5:])


def test_done_jobs_are_skipped_and_progress_counts_the_rest(serial, scenes):
    done = [r["input_sha256"] for r in serial[::2]]
    seen = []
    records = list(solve_many(MODELS, scenes, done=done,
                              progress=lambda k, total: seen.append((k, total))))
    assert _without_seconds(records) == _without_seconds(serial[1::2])
    assert seen == [(k, len(records)) for k in range(len(records) + 1)]
    assert list(solve_many(MODELS, scenes, done=[r["input_sha256"] for r in serial])) == []


def test_bad_input_of_one_job_is_its_record_only(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    shutil.copy(ROOT / "instances/stacking/scenes/case2.json", folder / "a_good.json")
    (folder / "b_broken.json").write_text('{"format": "kfsem.scene/1", "objects": [')
    (folder / "c_not_a_scene.yaml").write_text("- just\n- a list\n")
    shutil.copy(ROOT / "instances/stacking/scenes/case3.json", folder / "d_good.json")
    broken_model = tmp_path / "broken.json"
    broken_model.write_text("not json")
    records = list(solve_many([ROOT / "models/stacking.json", broken_model], folder))
    assert [r["job"] for r in records] == [
        f"{m}::{s}" for m in ("broken.json", "stacking.json")
        for s in ("a_good.json", "b_broken.json", "c_not_a_scene.yaml", "d_good.json")]
    status = {r["job"]: r["status"] for r in records}
    assert [status[f"stacking.json::{s}"] for s in ("a_good.json", "d_good.json")] == [
        "feasible", "feasible"]
    errors = [r for r in records if r["status"] == "error"]
    assert len(errors) == 6  # the broken model's four, and the two bad scenes'
    for record in errors:
        assert record["solution"] is None and isinstance(record["error"], str)
        assert "kfsem-batch-" not in record["error"]  # the paths as given, not the copies
    assert all("broken.json" in r["error"] for r in records[:4])
    for name in ("b_broken.json", "c_not_a_scene.yaml"):
        assert status[f"stacking.json::{name}"] == "error"
        assert name in next(r["error"] for r in records if r["job"] == f"stacking.json::{name}")


def test_the_time_limit_per_job_reaches_each_solve(serial, scenes, monkeypatch):
    import kfsem_csp.reproduce.solving as solving

    limits = []
    real = solving.solve

    def spy(model, scene, *, time_limit=None, **options):
        limits.append(time_limit)
        return real(model, scene, time_limit=time_limit, **options)

    monkeypatch.setattr(solving, "solve", spy)
    records = list(solve_many(MODELS[3:], scenes, time_limit_per_job=1e-6))
    assert limits == [1e-6] * len(records)
    for record in records:  # "unknown" is likely at a microsecond; its timing is not asserted
        assert record["status"] in STATUSES and record["error"] is None
        assert record["solution"]["status"] == record["status"]


def _lines(path: Path) -> list[bytes]:
    return path.read_bytes().splitlines(keepends=True)


def test_a_batch_file_resumes_after_a_kill(serial, scenes, tmp_path):
    output = tmp_path / "results.jsonl"
    written = []
    assert run_batch(MODELS, scenes, output, on_record=written.append) == (len(serial), 0)
    assert _without_seconds(written) == _without_seconds(serial)
    complete = _lines(output)
    assert [json.loads(line) for line in complete] == written
    # A kill after three records, in the middle of writing the fourth:
    killed = tmp_path / "killed.jsonl"
    killed.write_bytes(b"".join(complete[:3]) + complete[3][:25])
    assert run_batch(MODELS, scenes, killed) == (len(serial) - 3, 3)
    lines = _lines(killed)
    assert lines[:3] == complete[:3]  # never rewritten
    assert _without_seconds([json.loads(line) for line in lines]) == _without_seconds(serial)
    assert run_batch(MODELS, scenes, killed) == (0, len(serial))
    assert _lines(killed) == lines


def test_a_resumed_batch_runs_only_the_jobs_missing(serial, scenes, tmp_path):
    output = tmp_path / "results.jsonl"
    kept = [serial[1], serial[7]]
    output.write_text("".join(json.dumps(r) + "\n" for r in kept))
    assert run_batch(MODELS, scenes, output, jobs=1) == (len(serial) - 2, 2)
    records = [json.loads(line) for line in _lines(output)]
    assert records[:2] == kept
    rest = [r for k, r in enumerate(serial) if k not in (1, 7)]
    assert _without_seconds(records[2:]) == _without_seconds(rest)


def test_a_batch_never_appends_to_another_file_or_writes_over_an_input(scenes, tmp_path):
    other = tmp_path / "notes.jsonl"
    other.write_text('{"a": 1}\n')
    with pytest.raises(KfsemError, match="line 1 is no kfsem batch record"):
        run_batch(MODELS, scenes, other)
    other.write_text("some notes, no newline")
    with pytest.raises(KfsemError, match="no kfsem batch record"):
        run_batch(MODELS, scenes, other)
    assert other.read_text() == "some notes, no newline"
    with pytest.raises(KfsemError, match="one of the models"):
        run_batch(MODELS, scenes, MODELS[0])
    with pytest.raises(KfsemError, match="would be read as a scene"):
        run_batch(MODELS, scenes, scenes / "results.json")
    assert not (scenes / "results.json").exists()
    with pytest.raises(TypeError, match="done"):
        run_batch(MODELS, scenes, tmp_path / "r.jsonl", done=())


def test_importing_the_batch_module_loads_neither_ortools_nor_dask():
    program = ("import sys, kfsem_csp.batch; "
               "print(sorted({m.split('.')[0] for m in sys.modules} & "
               "{'ortools', 'dask', 'distributed'}))")
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "[]"


def test_kfsem_batch_runs_resumes_and_says_which_jobs_had_bad_input(tmp_path, capsys):
    from kfsem_csp.cli import main

    root = Path(__file__).resolve().parent.parent
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for name in ("case1", "two_pairs"):
        shutil.copy(root / "instances" / "stacking" / "scenes" / f"{name}.json", scenes)
    out = tmp_path / "results.jsonl"
    model = str(root / "models" / "stacking.json")
    assert main(["batch", model, "--scenes", str(scenes), "-o", str(out), "--jobs", "1"]) == 0
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["job"] for r in lines] == ["stacking.json::case1.json",
                                         "stacking.json::two_pairs.json"]
    assert [r["status"] for r in lines] == ["infeasible", "feasible"]
    (scenes / "zbroken.json").write_text("{", encoding="utf-8")
    capsys.readouterr()
    assert main(["batch", model, "--scenes", str(scenes), "-o", str(out), "--jobs", "1"]) == 2
    captured = capsys.readouterr()
    assert "1 job(s) run, 2 already there, 1 with bad input" in captured.out
    assert "stacking.json::zbroken.json" in captured.err
    assert len(out.read_text().splitlines()) == 3  # appended, nothing rewritten
