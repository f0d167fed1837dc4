"""Benchmark: reproduction with CP-SAT beside the paper's candidate matrix and python-constraint.

Prints measured figures; asserts nothing. Targets on the 2-core reference machine:

* paper-size scenes solved in <= 5 ms median, compilation included;
* a 2,000-object scene solved in <= 200 ms;
* a minimal explanation on 2,000 objects in <= 1 s;
* enumeration of 10,000 groupings in <= 1 s.

The peers get the same problem: the candidate-matrix reference of section 3.6
(``kfsem_csp.verify.candidate_matrix``) and python-constraint (``pip install
python-constraint``, optional), which is handed each group's unary candidates
and each pairwise constraint as its set of allowed pairs (numpy masks, as
CP-SAT gets them), so all three solve the same CSP.

    python benchmarks/bench_reproduction.py [--repeat 20]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import kfsem_csp as kf
from kfsem_csp.io.inputs import scene_from_dict
from kfsem_csp.model.constraints import DistinctObject, ObjectConstraint, PairConstraint, SameObject
from kfsem_csp.reproduce.compiler import selecting_constraints
from kfsem_csp.reproduce.masks import MaskCache
from kfsem_csp.verify.candidate_matrix import reference_groupings

try:
    import constraint as python_constraint
except ImportError:  # an optional peer
    python_constraint = None

ROOT = Path(__file__).resolve().parent.parent
COLORS = ["red", "green", "blue", "yellow", "purple", "orange", "pink", "white", "black", "grey"]


def timed(function, repeat: int) -> tuple[float, object]:
    """Median seconds of ``repeat`` calls, and the last result."""
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def toy(oid: str, x: float, y: float, color: str, shape: str, size: float) -> dict:
    return {"id": oid, "pose": {"position": {"x": x, "y": y, "z": size / 2},
                                "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
            "attributes": {"category": "toy", "instance": "geometric", "color": color,
                           "shape": shape, "size": size}}


def stacking_scene(n: int, cube_colors: list[str], cylinder_colors: list[str], seed: int = 0):
    """n objects on a grid, alternately cubes and cylinders of random colours."""
    rng = np.random.default_rng(seed)
    objects = []
    for i in range(n):
        cube = i % 2 == 0
        colors = cube_colors if cube else cylinder_colors
        objects.append(toy(f"O{i + 1}", (i % 50) * 0.2, (i // 50) * 0.2,
                           str(rng.choice(colors)), "cube" if cube else "cylinder",
                           0.04 if cube else 0.03))
    return scene_from_dict({"format": "kfsem.scene/1", "objects": objects})


def box(oid: str, x: float, y: float, z: float, attributes: dict, extent: tuple) -> dict:
    return {"id": oid, "pose": {"position": {"x": x, "y": y, "z": z},
                                "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
            "extent": dict(zip("xyz", extent)), "attributes": attributes}


def sorting_scene(n: int, seed: int = 1):
    """One red area and n toys of random shape and size (0.02 to 0.08 m)."""
    rng = np.random.default_rng(seed)
    objects = [box("O1", 12.0, 12.0, 0.0025, {"category": "furniture", "instance": "table",
                                              "color": "red", "shape": "rectangle", "size": 0.3},
                   (0.3, 0.12, 0.005))]
    shapes = ["octagon", "rectangle prism", "cylinder", "cube", "cone"]
    for i in range(n):
        size = float(rng.choice([0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08]))
        objects.append(box(f"O{i + 2}", (i % 50) * 0.2, (i // 50) * 0.2, size / 2,
                           {"category": "toy", "instance": "geometric", "color": "blue",
                            "shape": str(rng.choice(shapes)), "size": size}, (size,) * 3))
    return scene_from_dict({"format": "kfsem.scene/1", "objects": objects})


def serving_scene(boxes: int, fruits_per_box: int, plate_fruit: str, seed: int = 2):
    """A plate with one fruit and many boxes of random spherical fruit."""
    rng = np.random.default_rng(seed)
    sphere = {"category": "fruit", "shape": "sphere", "size": 0.05}
    objects = [box("O1", 0.5, 0.3, 0.01, {"category": "kitchen tool", "instance": "plate",
                                          "color": "green", "shape": "rectangle", "size": 0.26},
                   (0.26, 0.26, 0.02)),
               box("O2", 0.5, 0.3, 0.045, {**sphere, "instance": plate_fruit,
                                           "color": plate_fruit,
                                           "shape": "crescent" if plate_fruit == "banana"
                                           else "sphere"}, (0.05, 0.05, 0.05))]
    for b in range(boxes):
        x, y = (b % 10) * 1.0 + 2.0, (b // 10) * 1.0 + 2.0
        objects.append(box(f"O{len(objects) + 1}", x, y, 0.04,
                           {"category": "furniture", "instance": "box", "color": "light brown",
                            "shape": "rectangle", "size": 0.21}, (0.21, 0.15, 0.08)))
        for f in range(fruits_per_box):
            kind = str(rng.choice(["lemon", "apple", "orange"]))
            objects.append(box(f"O{len(objects) + 1}", x - 0.08 + 0.0085 * f, y, 0.035,
                               {**sphere, "instance": kind, "color": kind}, (0.05, 0.05, 0.05)))
    return scene_from_dict({"format": "kfsem.scene/1", "objects": objects})


def python_constraint_solver(model, scene, *, every: bool):
    """The same CSP for python-constraint: unary candidates, allowed pairs."""
    masks = MaskCache(model, scene)
    groups = model.object_groups
    constraints = selecting_constraints(model)
    candidates = {g: np.ones(scene.n_objects, dtype=bool) for g in groups}
    for c in constraints:
        if isinstance(c, ObjectConstraint):
            candidates[c.group] &= masks.unary(c)
    problem = python_constraint.Problem()
    for g in groups:
        problem.addVariable(g, np.flatnonzero(candidates[g]).tolist())
    for c in constraints:
        if isinstance(c, SameObject):  # python-constraint's own comparisons, not pair sets
            problem.addConstraint(lambda x, y: x == y, list(c.groups))
        elif isinstance(c, DistinctObject):
            problem.addConstraint(lambda x, y: x != y, list(c.groups))
        elif isinstance(c, PairConstraint):
            mask = masks.pair(c, np.arange(scene.n_objects), np.arange(scene.n_objects))
            a, b = c.groups
            sub = mask & candidates[a][:, None] & candidates[b][None, :]
            allowed = set(zip(*(axis.tolist() for axis in np.nonzero(sub))))
            problem.addConstraint(lambda x, y, ok=allowed: (x, y) in ok, list(c.groups))
    return problem.getSolutions() if every else problem.getSolution()


def peers(label: str, model, scene, repeat: int, *, every: bool) -> None:
    try:
        reference_time, found = timed(lambda: reference_groupings(model, scene), repeat)
        print(f"    candidate matrix (reference): {reference_time * 1000:9.2f} ms "
              f"({len(found)} groupings)")
    except kf.KfsemError as error:  # the matrix outgrew its row limit
        print(f"    candidate matrix (reference): gave up: {str(error).split(';')[0]}")
    if python_constraint is None:
        print("    python-constraint: not installed (pip install python-constraint)")
        return
    pc_time, result = timed(lambda: python_constraint_solver(model, scene, every=every), repeat)
    shown = f"{len(result)} groupings" if every else ("a grouping" if result else "none")
    print(f"    python-constraint:            {pc_time * 1000:9.2f} ms ({shown})")


def paper_scenes(repeat: int) -> None:
    print("Paper-size scenes (bundled instances), solve() incl. compilation, median:")
    for model_path in sorted((ROOT / "models").glob("*.json")):
        model = kf.load_model(model_path)
        for scene_path in sorted((ROOT / "instances" / model_path.stem / "scenes").glob("*.json")):
            scene = kf.load_scene(scene_path)
            seconds, solution = timed(lambda: kf.solve(model, scene), repeat)
            extra = "" if solution.feasible else " (infeasible: includes the explanation)"
            print(f"  {model_path.stem}/{scene_path.stem:16s} {seconds * 1000:7.2f} ms "
                  f"{solution.status.value}{extra}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="runs per small measurement")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
          f"Python {platform.python_version()}, ortools {__import__('ortools').__version__}")
    paper_scenes(args.repeat)
    stacking = kf.load_model(ROOT / "models" / "stacking.json")
    big = stacking_scene(2000, COLORS, COLORS)
    seconds, solution = timed(lambda: kf.solve(stacking, big), 5)
    print(f"2,000-object stacking scene, solve(): {seconds * 1000:.1f} ms median "
          f"({solution.status.value}; target <= 200 ms)")
    peers("solve", stacking, big, 1, every=False)
    for name, model_name, scene in [("sorting", "sorting", sorting_scene(2000)),
                                    ("serving", "serving", serving_scene(100, 19, "lemon"))]:
        model = kf.load_model(ROOT / "models" / f"{model_name}.json")
        seconds, solution = timed(lambda: kf.solve(model, scene), 5)
        print(f"{scene.n_objects:,}-object {name} scene, solve(): {seconds * 1000:.1f} ms median "
              f"({solution.status.value})")
        peers("solve", model, scene, 1, every=False)
    hopeless = stacking_scene(2000, COLORS[:3], COLORS[3:6])
    seconds, explanation = timed(lambda: kf.explain(stacking, hopeless), 3)
    print(f"2,000-object infeasible scene, explain(): {seconds * 1000:.1f} ms median, "
          f"core {[c.id for c in explanation.core]} (target <= 1 s)")
    peers("prove infeasible", stacking, hopeless, 1, every=False)
    seconds, fixes = timed(lambda: kf.corrections(stacking, hopeless), 3)
    relaxed = [c.id for c in fixes.items[0].relaxed] if fixes.items else []
    print(f"2,000-object infeasible scene, corrections(): {seconds * 1000:.1f} ms median, "
          f"relax {relaxed} (target <= 1 s)")
    seconds, changes = timed(lambda: kf.repairs(stacking, hopeless), 1)
    changed = [c.sentence() for c in changes.items[0].changes] if changes.items else []
    print(f"2,000-object infeasible scene, repairs(): {seconds * 1000:.1f} ms, {changed} "
          "(target <= 1 s)")
    serving = kf.load_model(ROOT / "models" / "serving.json")
    no_sphere = serving_scene(100, 19, "banana")
    no_sphere_objects = no_sphere.n_objects
    seconds, explanation = timed(lambda: kf.explain(serving, no_sphere), 3)
    print(f"{no_sphere_objects:,}-object serving scene, banana on the plate, explain(): "
          f"{seconds * 1000:.1f} ms median, core {[c.id for c in explanation.core]}")
    seconds, fixes = timed(lambda: kf.corrections(serving, no_sphere), 1)
    relaxed = [c.id for c in fixes.items[0].relaxed] if fixes.items else []
    print(f"{no_sphere_objects:,}-object serving scene, corrections(): {seconds * 1000:.1f} ms, "
          f"relax {relaxed}")
    seconds, changes = timed(lambda: kf.repairs(serving, no_sphere), 1)
    first = changes.items[0].sentences()[:-1] if changes.items else []
    print(f"{no_sphere_objects:,}-object serving scene, repairs(): {seconds * 1000:.1f} ms, "
          f"{list(first)}")
    for task, scene in [("stacking", big), ("sorting", sorting_scene(2000)),
                        ("serving", serving_scene(100, 19, "lemon"))]:
        model = kf.load_model(ROOT / "models" / f"{task}.json")
        for objective in (kf.Travel((0.0, 0.0, 0.3)), kf.BaseDistance()):
            name = type(objective).__name__
            seconds, solution = timed(lambda: kf.solve(model, scene, objective=objective,
                                                       time_limit=60), 1)
            print(f"{scene.n_objects:,}-object {task} scene, solve(objective={name}): "
                  f"{seconds * 1000:.1f} ms, cost {solution.cost} m (target <= 1 s; plain "
                  "solve above)")
    from kfsem_csp.reproduce.repetitions import plan_repetitions
    for name, model_name, scene in [("stacking", "stacking", stacking_scene(200, COLORS, COLORS)),
                                    ("sorting", "sorting", sorting_scene(200))]:
        model = kf.load_model(ROOT / "models" / f"{model_name}.json")
        plain, _ = timed(lambda: kf.solve(model, scene), 3)
        seconds, plan = timed(lambda: plan_repetitions(model, scene, time_limit=10), 1)
        print(f"{scene.n_objects}-object {name} scene, plan_repetitions(time_limit=10): "
              f"{seconds * 1000:.0f} ms, {len(plan)} repetitions, proven {plan.optimal} "
              f"(target <= 2 s; solve() {plain * 1000:.1f} ms)")
    many = stacking_scene(200, ["red"], ["red"])
    seconds, count = timed(lambda: sum(1 for _ in kf.enumerate_groupings(stacking, many)), 3)
    print(f"enumerate_groupings() of {count} groupings (Solutions built): {seconds * 1000:.1f} ms "
          f"median, {count / seconds:,.0f} groupings/s (target 10,000 in <= 1 s)")
    peers("enumerate", stacking, many, 1, every=True)


if __name__ == "__main__":
    main()
