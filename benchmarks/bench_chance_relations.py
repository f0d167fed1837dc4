"""Benchmark: how often learning invents a linear relation between independent sizes, and
how often it still learns the paper's sorting chain.

In the scripted demonstrator's stacking task (scripted_demonstrator.py, random teacher, 1 mm
of noise) the cube's and the cylinder's sizes are drawn independently (uniform, nominal
+- ``variation`` x 1 cm, whole millimetres), so every linear relation learned between them is
false. Its sorting task steps the toys' sizes down by exactly 1 cm, so its two lines (largest
-> middle -> smallest) are true; there the varied teacher is used, so that the chain's place
on the size ladder changes between demonstrations, as in the paper's demonstrations, and the
sizes vary at all. For 3, 5 and 8 demonstrations it prints, with the default
``LearningConfig`` and with ``LearningConfig.paper()``, the share of stacking runs with a
false linear relation and of sorting runs with both lines, each with its 95 % Wilson
interval. Asserts nothing.

    python benchmarks/bench_chance_relations.py [--runs 1000] [--jobs 2]   # about 5 min
"""

from __future__ import annotations

import argparse
import datetime
import math
import multiprocessing
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run as a script from anywhere

from scripted_demonstrator import Settings, demonstrations  # noqa: E402

import kfsem_csp as kf  # noqa: E402
from kfsem_csp.model.constraints import LinearRelation  # noqa: E402

DEMONSTRATIONS = (3, 5, 8)
CONFIGS = {"default": kf.LearningConfig(), "paper": kf.LearningConfig.paper()}


def size_lines(task: str, teacher: str, count: int, seed: int, config: str) -> int:
    """How many linear relations on size one learning run keeps (-1: learning failed)."""
    settings = Settings(demonstrations=count, teacher=teacher)
    try:
        model = kf.learn(kf.demonstrations_from_dict(demonstrations(task, settings, seed)),
                         config=CONFIGS[config])
    except kf.KfsemError:
        return -1
    return sum(isinstance(c, LinearRelation) and c.attribute == "size" for c in model.constraints())


def unit(job: tuple[str, str, int, int, str]) -> int:
    return size_lines(*job)


def wilson(hits: int, runs: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a share."""
    if runs == 0:
        return 0.0, 1.0
    share = hits / runs
    centre = (share + z * z / (2 * runs)) / (1 + z * z / runs)
    half = z * math.sqrt(share * (1 - share) / runs + z * z / (4 * runs * runs)) / (1 + z * z / runs)
    return max(0.0, centre - half), min(1.0, centre + half)


def share(hits: int, runs: int) -> str:
    low, high = wilson(hits, runs)
    return f"{100 * hits / runs:5.1f} % [{100 * low:4.1f}, {100 * high:4.1f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="seeds per (task, demonstrations, rules)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    args = parser.parse_args()
    jobs = [(task, teacher, count, seed, config)
            for task, teacher in (("stacking", "random"), ("sorting", "varied"))
            for count in DEMONSTRATIONS for config in CONFIGS for seed in range(args.runs)]
    start = time.perf_counter()
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            lines = pool.map(unit, jobs, chunksize=50)  # ordered: deterministic
    else:
        lines = [unit(job) for job in jobs]
    elapsed = time.perf_counter() - start
    found = dict(zip(jobs, lines))

    now = datetime.datetime.now(datetime.timezone.utc)
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"{now:%Y-%m-%d} (UTC); {args.runs} runs per cell, {args.jobs} jobs, {elapsed:.0f} s")
    print("\nshare of runs (95 % Wilson interval):")
    print("| demonstrations | rules | stacking: a false line between independent sizes "
          "| sorting: both true lines | learning failed (stacking / sorting) |")
    print("| --- | --- | --- | --- | --- |")
    for count in DEMONSTRATIONS:
        for config in CONFIGS:
            def values(task: str, teacher: str) -> list[int]:
                return [found[task, teacher, count, seed, config] for seed in range(args.runs)]

            stacking, sorting = values("stacking", "random"), values("sorting", "varied")
            learned_stacking = [v for v in stacking if v >= 0]
            learned_sorting = [v for v in sorting if v >= 0]
            false_lines = sum(v > 0 for v in learned_stacking)
            chains = sum(v >= 2 for v in learned_sorting)
            print(f"| {count} | {config} | {share(false_lines, max(1, len(learned_stacking)))} "
                  f"| {share(chains, max(1, len(learned_sorting)))} "
                  f"| {args.runs - len(learned_stacking)} / {args.runs - len(learned_sorting)} |")


if __name__ == "__main__":
    main()
