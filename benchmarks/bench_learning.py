"""Benchmark: learning 100 demonstrations x 30 keyframes x 200 objects.

Prints measured figures; asserts nothing (targets belong here, not in tests).
Target on the 2-core reference machine: learning under 2 s.

    python benchmarks/bench_learning.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from kfsem_csp import learn
from kfsem_csp.records import Demonstration, DemonstrationSet

COLORS = np.array(["red", "green", "blue", "yellow", "purple"], dtype=object)
SHAPES = np.array(["cube", "cylinder", "sphere", "cone"], dtype=object)
SCHEMA = {"category": "discrete", "color": "discrete", "shape": "discrete",
          "size": "continuous"}


def synthetic_demonstration(rng: np.random.Generator, name: str, keyframes: int,
                            objects: int, steps: int) -> Demonstration:
    """``steps`` pick-and-place actions among ``keyframes`` frames; the rest hover."""
    grid = np.stack(np.meshgrid(np.arange(15), np.arange(15)), -1).reshape(-1, 2)[:objects]
    base = np.column_stack([grid * 0.15, np.full(objects, 0.02)])
    positions = np.repeat(base[None], keyframes, axis=0)
    held = np.zeros((keyframes, objects), dtype=bool)
    gripper = np.zeros(keyframes, dtype=bool)
    ee = np.tile([0.3, 0.0, 0.5], (keyframes, 1))
    action_frames = np.sort(rng.choice(np.arange(1, keyframes), 2 * steps, replace=False))
    for step in range(steps):
        grasp, release = action_frames[2 * step], action_frames[2 * step + 1]
        picked, target = 2 * step, 2 * step + 1
        held[grasp:release, picked] = True
        gripper[grasp:release] = True
        positions[grasp:release, picked] = ee[grasp:release] - [0, 0, 0.01]
        positions[release:, picked] = base[target] + [0, 0, 0.04]
        ee[release] = positions[release, picked] + [0, 0, 0.01]
        ee[grasp] = positions[grasp, picked] + [0, 0, 0.01]
    positions = positions + rng.normal(0, 0.0007, positions.shape)
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (keyframes, objects, 1))
    down = np.tile([1.0, 0.0, 0.0, 0.0], (keyframes, 1))
    colors = np.repeat(rng.choice(COLORS, objects)[None], keyframes, axis=0)
    shapes = np.repeat(rng.choice(SHAPES, objects)[None], keyframes, axis=0)
    category = np.full((keyframes, objects), "toy", dtype=object)
    sizes = np.repeat(np.full(objects, 0.04)[None], keyframes, axis=0)
    return Demonstration(
        name=name, object_ids=tuple(f"O{i}" for i in range(objects)), ee_positions=ee,
        ee_orientations=down, gripper_closed=gripper, positions=positions,
        orientations=quats, extents=np.full((keyframes, objects, 3), 0.04), held=held,
        discrete={"category": category, "color": colors, "shape": shapes},
        continuous={"size": sizes})


#: Seconds, by number of demonstrations (30 keyframes x 200 objects each).
TARGETS = {100: 2, 1000: 5}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demonstrations", type=int, default=100)
    parser.add_argument("--keyframes", type=int, default=30)
    parser.add_argument("--objects", type=int, default=200)
    parser.add_argument("--steps", type=int, default=5, help="pick-and-place actions per demo")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    demos = DemonstrationSet(
        demonstrations=tuple(synthetic_demonstration(rng, f"demo {i}", args.keyframes,
                                                     args.objects, args.steps)
                             for i in range(args.demonstrations)),
        attributes=SCHEMA)
    times = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        model = learn(demos)
        times.append(time.perf_counter() - start)
    print(f"machine: {platform.machine()}, {platform.python_implementation()} "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"learning {args.demonstrations} demonstrations x {args.keyframes} keyframes x "
          f"{args.objects} objects ({len(model.groups)} groups, "
          f"{sum(1 for _ in model.constraints())} constraints)")
    target = TARGETS.get(args.demonstrations)
    print(f"  median {statistics.median(times):.3f} s, min {min(times):.3f} s over "
          f"{args.repeat} runs" + ("" if target is None else f" (target < {target} s)"))


if __name__ == "__main__":
    main()
