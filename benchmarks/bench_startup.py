"""Benchmark: the CPU a fresh process spends to import kfsem_csp, and to run ``kfsem solve``.

Prints the CPU time (user + system, from ``resource.getrusage(RUSAGE_CHILDREN)``) of fresh
interpreters running ``import kfsem_csp`` (beside its floors: nothing, numpy,
scipy.spatial) and ``kfsem solve`` (as ``python -m kfsem_csp.cli``) on a bundled scene of
each paper task, the median of ``--runs``; then the packages and the modules whose own
import time (``python -X importtime``, wall clock) is largest in one ``kfsem solve``.
Asserts nothing; ``tests/test_startup.py`` checks which modules load.

    python benchmarks/bench_startup.py [--runs 5] [--top 8]
"""

from __future__ import annotations

import argparse
import platform
import re
import resource
import statistics
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: What the imports kfsem_csp cannot do without cost alone: the interpreter, numpy, and
#: scipy.spatial (Rotation for poses, the k-d tree of the spatial relations).
FLOORS = ("pass", "import numpy", "import scipy.spatial.transform")
#: task -> a feasible bundled scene of it
SCENES = {"stacking": "two_pairs.json", "sorting": "scene1.json", "serving": "scene1.json"}


def _solve(task: str) -> list[str]:
    return ["-m", "kfsem_csp.cli", "solve", str(ROOT / "models" / f"{task}.json"),
            str(ROOT / "instances" / task / "scenes" / SCENES[task])]


def _child_cpu(arguments: list[str]) -> float:
    """CPU seconds (user + system) of one fresh interpreter run with ``arguments``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, *arguments], check=True, stdout=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _median_cpu(arguments: list[str], runs: int) -> float:
    return statistics.median(_child_cpu(arguments) for _ in range(runs))


def _import_times(arguments: list[str]) -> dict[str, float]:
    """Module -> the seconds it took to import itself (self time, its imports excluded)."""
    done = subprocess.run([sys.executable, "-X", "importtime", *arguments], check=True,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return {name: int(own) / 1e6 for own, name in re.findall(
        r"^import time:\s+(\d+) \|\s+\d+ \|\s*(\S+)$", done.stderr, re.M)}


def _model_name() -> str:
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.processor() or platform.machine()
    return next((line.split(":", 1)[1].strip() for line in lines
                 if line.startswith("model name")), platform.machine())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--top", type=int, default=8)
    args = parser.parse_args()
    print(f"machine: {_model_name()}, Python {platform.python_version()}; "
          f"CPU seconds of a fresh process, median of {args.runs}")
    for statement in FLOORS + ("import kfsem_csp",):
        print(f"  python -c '{statement}': {_median_cpu(['-c', statement], args.runs):.2f} s")
    for task, scene in SCENES.items():
        print(f"  kfsem solve models/{task}.json .../{scene}: "
              f"{_median_cpu(_solve(task), args.runs):.2f} s")
    times = _import_times(_solve("stacking"))
    packages: Counter[str] = Counter()
    for module, seconds in times.items():
        packages[module.split(".")[0]] += seconds
    print(f"own import time (wall) in one kfsem solve (stacking), {sum(times.values()):.2f} s "
          "in all; by package:")
    for package, seconds in packages.most_common(args.top):
        print(f"  {package}: {seconds:.3f} s")
    print("by module:")
    for module, seconds in Counter(times).most_common(args.top):
        print(f"  {module}: {seconds:.3f} s")

if __name__ == "__main__":
    main()
