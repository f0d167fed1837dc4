"""Benchmark: a batch of the bundled models x scenes in 1 process and in 2 processes.

Copies every bundled scene ``--repeat`` times into one folder (so each of the 4 bundled
models meets 12 x repeat scenes, its own task's and the others'), then times
``solve_many`` with ``jobs=1`` and ``jobs=2``: the wall time of the whole batch, the time
to the first record (for 2 processes: starting the "spawn" workers, each importing
ortools), and the rate of jobs after it. Prints the machine and the figures; asserts
nothing. The records of both runs are checked to be the same (apart from ``seconds``).

    python benchmarks/bench_batch.py [--repeat 20] [--jobs 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

from kfsem_csp.batch import solve_many

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("figure2", "serving", "sorting", "stacking")


def _scenes(folder: Path, repeat: int) -> None:
    for task in TASKS:
        for scene in sorted((ROOT / "instances" / task / "scenes").glob("*.json")):
            for k in range(repeat):
                shutil.copy(scene, folder / f"{task}-{scene.stem}-{k:03d}.json")


def _timed(models: list[Path], folder: Path, jobs: int) -> tuple[float, float, list[dict]]:
    started = time.perf_counter()
    first = None
    records = []
    for record in solve_many(models, folder, jobs=jobs):
        if first is None:
            first = time.perf_counter() - started
        records.append(record)
    return time.perf_counter() - started, first or 0.0, records


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="copies of each bundled scene")
    parser.add_argument("--jobs", type=int, default=2, help="processes of the parallel run")
    args = parser.parse_args()
    models = [ROOT / "models" / f"{task}.json" for task in TASKS]
    print(f"machine: {platform.machine()}, {_cpus()} CPUs available, {platform.system()} "
          f"{platform.release()}, Python {platform.python_version()}")
    if hasattr(os, "getloadavg"):  # another program's load makes the figures meaningless
        print("load average before: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    with tempfile.TemporaryDirectory() as folder:
        _scenes(Path(folder), args.repeat)
        count = len(models) * len(list(Path(folder).iterdir()))
        print(f"batch: {len(models)} models x {count // len(models)} scenes = {count} jobs")
        results = {}
        for jobs in (1, args.jobs):
            wall, first, records = _timed(models, Path(folder), jobs)
            rate = (len(records) - 1) / max(wall - first, 1e-9)
            solving = sum(r["seconds"] for r in records)
            results[jobs] = (wall, records)
            print(f"{jobs} process{'es' if jobs > 1 else ''}: {wall:6.2f} s wall, first record "
                  f"after {first:5.2f} s, then {rate:6.1f} jobs/s; jobs' own seconds add up "
                  f"to {solving:.2f} s")
    (wall_1, serial), (wall_n, parallel) = results[1], results[args.jobs]
    strip = [[{k: v for k, v in r.items() if k != "seconds"} for r in rs]
             for rs in (serial, parallel)]
    if hasattr(os, "getloadavg"):
        print("load average after: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    print(f"speed-up of {args.jobs} processes over 1: {wall_1 / wall_n:.2f}x "
          f"(records identical apart from seconds: {strip[0] == strip[1]})")


if __name__ == "__main__":
    main()
