"""Benchmark: the CPU a fresh process spends to import kfsem_csp, and to run ``kfsem solve``.

Prints the CPU time (user + system, from ``resource.getrusage(RUSAGE_CHILDREN)``) of fresh
interpreters running ``import kfsem_csp`` (beside its floors: nothing, numpy, and
scipy.spatial.transform, which reproducing no longer loads) and ``kfsem solve`` (as
``python -m kfsem_csp.cli``) on a bundled scene of each paper task and on one with no
grouping, the median of ``--runs``; then the packages and the modules whose own import time
(``python -X importtime``, wall clock) is largest in one ``kfsem solve``. The load average
is printed before and after: the figures are only comparable at a like load.

``--against SRC`` also measures the ``src`` folder of another checkout (say, main's: ``git
worktree add /tmp/main main``, then ``--against /tmp/main/src``) on this checkout's models
and scenes, put first on ``PYTHONPATH``; the two take turns run by run, so that both see
the same load. Asserts nothing; ``tests/test_startup.py`` checks which modules load.

    python benchmarks/bench_startup.py [--runs 5] [--top 8] [--against SRC]
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: What the imports cost alone: the interpreter and numpy, which kfsem_csp cannot do without,
#: and scipy.spatial.transform (Rotation), which reproducing loaded until issue 26.
FLOORS = ("pass", "import numpy", "import scipy.spatial.transform")
#: (task, bundled scene): one with a grouping of each task, and one with none (serving: it
#: explains why, with its spatial relations)
SCENES = (("stacking", "two_pairs.json"), ("sorting", "scene1.json"), ("serving", "scene1.json"),
          ("serving", "banana_on_plate.json"))


def _solve(task: str, scene: str) -> list[str]:
    return ["-m", "kfsem_csp.cli", "solve", str(ROOT / "models" / f"{task}.json"),
            str(ROOT / "instances" / task / "scenes" / scene)]


def _child_cpu(arguments: list[str], source: Path | None) -> float:
    """CPU seconds (user + system) of one fresh interpreter run with ``arguments``, with
    the package from ``source`` (a ``src`` folder) or, for None, the installed one."""
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(source), env.get("PYTHONPATH")]))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    # kfsem solve exits 1 on a scene with no grouping: only a crash (exit 2 or more) fails
    done = subprocess.run([sys.executable, *arguments], stdout=subprocess.DEVNULL, env=env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode > 1:
        raise SystemExit(f"{' '.join(arguments)} exited {done.returncode}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _median_cpu(arguments: list[str], runs: int,
                sources: tuple[Path | None, ...]) -> list[float]:
    """For each of ``sources``: the median CPU of ``runs`` runs, the sources taking turns."""
    times: list[list[float]] = [[] for _ in sources]
    for _ in range(runs):
        for taken, source in zip(times, sources):
            taken.append(_child_cpu(arguments, source))
    return [statistics.median(taken) for taken in times]


def _import_times(arguments: list[str]) -> dict[str, float]:
    """Module -> the seconds it took to import itself (self time, its imports excluded)."""
    done = subprocess.run([sys.executable, "-X", "importtime", *arguments], check=True,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return {name: int(own) / 1e6 for own, name in re.findall(
        r"^import time:\s+(\d+) \|\s+\d+ \|\s*(\S+)$", done.stderr, re.M)}


def _load() -> str:
    """The load averages over 1, 5 and 15 minutes."""
    return ", ".join(f"{load:.2f}" for load in os.getloadavg())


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
    parser.add_argument("--against", type=Path, metavar="SRC",
                        help="also measure the src folder of another checkout, in turns")
    args = parser.parse_args()
    sources: tuple[Path | None, ...] = (None,)
    columns = "this checkout"
    if args.against is not None:
        sources = (args.against.resolve(), None)
        columns = f"{sources[0]}, then this checkout"
    print(f"machine: {_model_name()}, Python {platform.python_version()}; "
          f"CPU seconds of a fresh process, median of {args.runs} ({columns}); "
          f"load average {_load()}")
    runs = [(f"python -c '{statement}'", ["-c", statement])
            for statement in FLOORS + ("import kfsem_csp",)]
    runs += [(f"kfsem solve models/{task}.json .../{scene}", _solve(task, scene))
             for task, scene in SCENES]
    for label, arguments in runs:
        figures = _median_cpu(arguments, args.runs, sources)
        print(f"  {label}: {', '.join(f'{seconds:.2f}' for seconds in figures)} s")
    print(f"load average {_load()}")
    times = _import_times(_solve(*SCENES[0]))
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
