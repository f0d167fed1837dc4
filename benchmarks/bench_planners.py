"""Benchmark: the planners beside the direct numpy methods that bound or decide them.

Prints measured figures; asserts nothing. Target (issue 26): each planner within 10x of
its direct method, or the reason it cannot be in ``docs/limitations.md``.

* ``plan_repetitions`` on stacking (a cube on a cylinder of the same colour), objects
  alternately cubes and cylinders of ten random colours on a grid
  (``bench_reproduction.stacking_scene``). The direct method is the per-colour bound:
  numpy counts of each colour's cubes and cylinders, ``min`` of the two, summed. With
  every same-coloured pair stackable the bound is the answer, so the plan must meet it.
* ``repairs`` on serving with no grouping because a spatial relation fails: a lemon on the
  plate and boxes a metre apart holding one random fruit each, so no fruit is next to
  another. The direct method reads the scene's geometry with scipy k-d trees: which
  fruits stand on or in a box (a fruit's centre over the box, its bottom between the
  box's bottom and top, 2 cm either way) and which fruits are next to each other
  (centres within a fruit's size plus ``next_to_distance``); with no such pair the
  cheapest repair adds a fruit next to a fruit on a box (cost 2), which is what
  ``repairs`` must find. And on
  ``bench_scale.py``'s serving explain scene (boxes of 19 touching fruits, a banana on the
  plate), where the same trees show that the fruit on the plate matches no fruit next to
  a fruit on a box, so the cheapest repair adds one that does onto the plate (cost 2).

Beside each, one ``solve()`` of the same scene: what a single grouping (or proving there is
none) costs. Each call is timed in this process, the scene built beforehand (not timed): the minimum of
``--repeat`` runs up to 10,000 objects (one for the banana scene, whose repair takes
seconds), one run above; 100,000 objects only with
``--large``, under a 60 s time limit. The held-out scenes of
``benchmarks/heldout_scenes.py`` (``repetitions_scene``, ``spatial_failure_scene``), if
that module is there, are measured the same way.

    python benchmarks/bench_planners.py [--sizes 1000,10000] [--repeat 3] [--large]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_reproduction as bench  # noqa: E402  (found through the line above)

import kfsem_csp as kf  # noqa: E402
from kfsem_csp.io.inputs import scene_from_dict  # noqa: E402

try:
    import heldout_scenes  # noqa: E402  (a colleague's generator, when it is there)
except ImportError:
    heldout_scenes = None

ROOT = Path(__file__).resolve().parent.parent
LARGE = 100_000
LARGE_LIMIT = 60.0  # seconds for one call at LARGE objects


def spread_serving(n: int, seed: int = 3) -> kf.Scene:
    """A lemon on a plate and boxes a metre apart holding one random fruit each."""
    rng = np.random.default_rng(seed)
    sphere = {"category": "fruit", "shape": "sphere", "size": 0.05}
    objects = [bench.box("O1", 0.5, 0.3, 0.01, {"category": "kitchen tool", "instance": "plate",
                                                "color": "green", "shape": "rectangle",
                                                "size": 0.26}, (0.26, 0.26, 0.02)),
               bench.box("O2", 0.5, 0.3, 0.045, {**sphere, "instance": "lemon",
                                                 "color": "lemon"}, (0.05,) * 3)]
    b = 0
    while len(objects) < n:
        x, y = (b % 100) * 1.0 + 2.0, (b // 100) * 1.0 + 2.0
        objects.append(bench.box(f"O{len(objects) + 1}", x, y, 0.04,
                                 {"category": "furniture", "instance": "box",
                                  "color": "light brown", "shape": "rectangle", "size": 0.21},
                                 (0.21, 0.15, 0.08)))
        kind = str(rng.choice(["lemon", "apple", "orange"]))
        objects.append(bench.box(f"O{len(objects) + 1}", x, y, 0.035,
                                 {**sphere, "instance": kind, "color": kind}, (0.05,) * 3))
        b += 1
    return scene_from_dict({"format": "kfsem.scene/1", "objects": objects})


def per_colour_bound(scene: kf.Scene) -> int:
    """The most towers: per colour, min(cubes, cylinders), summed (numpy counts)."""
    colours = np.asarray(scene.attributes["color"], dtype=object)
    shapes = np.asarray(scene.attributes["shape"], dtype=object)
    names, codes = np.unique(colours, return_inverse=True)
    cubes = np.bincount(codes[shapes == "cube"], minlength=names.size)
    cylinders = np.bincount(codes[shapes == "cylinder"], minlength=names.size)
    return int(np.minimum(cubes, cylinders).sum())


def direct_repair_cost(scene: kf.Scene, next_to: float) -> int | None:
    """The cheapest repair's cost for the two serving shapes, read off k-d trees (see the
    module doc): 2 when no fruit on a box has a fruit next to it (one is added next to
    it), or when the fruit on the plate matches none of those neighbours in instance,
    colour and size (a matching one is added onto the plate); None for another shape."""
    category = np.asarray(scene.attributes["category"], dtype=object)
    fruit, boxes = category == "fruit", category == "furniture"
    top = scene.positions[boxes, 2] + scene.extents[boxes, 2] / 2
    floor = scene.positions[boxes, 2] - scene.extents[boxes, 2] / 2
    reach = float(np.max(scene.extents[boxes, :2])) / 2
    bottoms = scene.positions[fruit, 2] - scene.extents[fruit, 2] / 2
    near = cKDTree(scene.positions[boxes, :2]).query_ball_point(scene.positions[fruit, :2],
                                                                reach)
    on_box = np.array([any(floor[j] - 0.02 <= bottoms[k] <= top[j] + 0.02 for j in near[k])
                       for k in range(len(near))], dtype=bool)
    size = float(np.max(scene.extents[fruit]))
    pairs = cKDTree(scene.positions[fruit]).query_pairs(size + next_to, output_type="ndarray")
    grasped = on_box[pairs[:, 0]] | on_box[pairs[:, 1]]
    if not grasped.any():
        return 2 if on_box.any() else None
    kinds = list(zip(*(np.asarray(scene.attributes[a], dtype=object)[fruit]
                       for a in ("instance", "color", "size"))))
    neighbours = {kinds[k] for k in np.concatenate([pairs[grasped & on_box[pairs[:, 0]], 1],
                                                    pairs[grasped & on_box[pairs[:, 1]], 0]])}
    served = [kinds[k] for k in np.flatnonzero(~on_box)]  # the fruit on the plate
    return 2 if served and not set(served) & neighbours else None


def timed(function: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """Minimum seconds of ``repeat`` calls, and the last result."""
    best, result = float("inf"), None
    for _ in range(max(1, repeat)):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def row(what: str, n: int, ours: float, direct: float, detail: str) -> None:
    print(f"{what:38s} N={n:<7,} {ours * 1000:10.1f} ms  direct {direct * 1000:8.2f} ms  "
          f"ratio {ours / direct:8.1f}x  {detail}", flush=True)


def measure_repetitions(model: kf.TaskModel, scene: kf.Scene, what: str, repeat: int,
                        expected: int | None = None) -> None:
    n = scene.n_objects
    limit = LARGE_LIMIT if n >= LARGE else None
    seconds, plan = timed(lambda: kf.plan_repetitions(model, scene, time_limit=limit),
                          repeat if n < LARGE else 1)
    direct, bound = timed(lambda: per_colour_bound(scene), max(repeat, 5))
    once, _ = timed(lambda: kf.solve(model, scene, time_limit=limit), repeat if n < LARGE else 1)
    wanted = bound if expected is None else expected
    row(f"plan_repetitions, {what}", n, seconds, direct,
        f"{len(plan)} repetitions (bound {bound}, expected {wanted}), "
        f"{plan.status.value}{', proven' if plan.optimal else ', not proven'}; "
        f"one solve() {once * 1000:.1f} ms")


def measure_repairs(model: kf.TaskModel, scene: kf.Scene, what: str, repeat: int) -> None:
    n = scene.n_objects
    limit = LARGE_LIMIT if n >= LARGE else None
    seconds, found = timed(lambda: kf.repairs(model, scene, time_limit=limit),
                           repeat if n < LARGE else 1)
    next_to = model.config.geometry.next_to_distance
    direct, cost = timed(lambda: direct_repair_cost(scene, next_to), max(repeat, 5))
    first = found.items[0].cost if found.items else None
    once, _ = timed(lambda: kf.solve(model, scene, time_limit=limit), repeat if n < LARGE else 1)
    row(f"repairs, {what}", n, seconds, direct,
        f"{found.status.value}, cost {first} (direct method: {cost}); "
        f"solve() proving none {once * 1000:.1f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="1000,10000")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--large", action="store_true",
                        help=f"also {LARGE:,} objects, each call limited to {LARGE_LIMIT:.0f} s")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")] + ([LARGE] if args.large else [])
    print(f"python {platform.python_version()}, {platform.machine()}, "
          f"{_cpu()}; min of {args.repeat} runs below {LARGE:,} objects")
    stacking = kf.load_model(ROOT / "models" / "stacking.json")
    serving = kf.load_model(ROOT / "models" / "serving.json")
    kf.plan_repetitions(stacking, bench.stacking_scene(100, bench.COLORS, bench.COLORS))
    kf.repairs(serving, spread_serving(100))  # (imports ortools and scipy once, untimed)
    for n in sizes:
        measure_repetitions(stacking, bench.stacking_scene(n, bench.COLORS, bench.COLORS),
                            "stacking", args.repeat)
    for n in sizes:
        measure_repairs(serving, spread_serving(n), "serving, nothing next to", args.repeat)
    for n in sizes:  # (bench_scale's explain scene; one run each: seconds)
        measure_repairs(serving, bench.serving_scene(max(1, round((n - 2) / 20)), 19, "banana"),
                        "serving, banana on the plate", 1)
    if heldout_scenes is None:
        print("(no benchmarks/heldout_scenes.py: held-out scenes not measured)")
        return
    for n in sizes:
        scene = scene_from_dict(heldout_scenes.repetitions_scene(n, 0))
        measure_repetitions(stacking, scene, "held-out stacking", args.repeat,
                            heldout_scenes.expected_repetitions(n, 0))
    for n in sizes:
        scene = scene_from_dict(heldout_scenes.spatial_failure_scene(n, 0))
        measure_repairs(serving, scene, "held-out spatial failure", args.repeat)


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


if __name__ == "__main__":
    main()
