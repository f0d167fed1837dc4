"""Black-box benchmark of the bag import: held-out robot bags through the ``kfsem`` command line.

For every variant, storage and seed, a generator writes one task (benchmarks/heldout_bags.py
by default: bags, ``objects.yaml``, ``truth.json``), then this script runs, as a user would::

    kfsem import-bag FOLDER -o demos.json --base-frame world --tool-frame tool0 \\
        --gripper-topic /joint_states --gripper-joint finger_left_joint \\
        --gripper-joint finger_right_joint --attributes FOLDER/objects.yaml \\
        --schema color=discrete --schema shape=discrete --schema size=continuous
    kfsem learn demos.json -o model.json

and compares with the truth: the import's exit code (2 when the truth says the bags must be
refused, 0 otherwise), the keyframes of each demonstration, and the learned grasp pose (the
model's grasp group, relative to its reference object; docs/model-schema.md) in mm and
degrees, with the grasp's and the release's reference objects. Nothing of kfsem is imported:
only its command line runs, in a subprocess of this interpreter.

    python benchmarks/bench_bags.py                     # every variant, storage, seeds 0-2
    python benchmarks/bench_bags.py --variants clean nan --storages mcap --seeds 0 --json
    python benchmarks/bench_bags.py --generator mymodule:write_task   # another generator
    python benchmarks/bench_bags.py --generator project_bags:write_task --storages mcap

``project_bags`` is the project's own generator (the realistic gripper signals of
tests/test_gripper_signals.py over the bundled stacking demonstrations); a truth may carry its
own ``import_options``.

Exit status: 0 when every run matched its truth, 1 otherwise (the table says where).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

HERE = Path(__file__).resolve().parent
DEFAULT_GENERATOR = "heldout_bags:write_task"
DEFAULT_STORAGES = ("mcap", "sqlite3", "ros1")
DEFAULT_SEEDS = (0, 1, 2)
TIMEOUT = 600.0  # seconds per command; a hung import is a failure, not a hung benchmark
IMPORT_OPTIONS = ("--base-frame", "world", "--tool-frame", "tool0",
                  "--gripper-topic", "/joint_states",
                  "--gripper-joint", "finger_left_joint", "--gripper-joint", "finger_right_joint",
                  "--schema", "color=discrete", "--schema", "shape=discrete",
                  "--schema", "size=continuous")


def kfsem_command() -> list[str]:
    """The ``kfsem`` script beside this interpreter, else ``python -m kfsem_csp.cli``."""
    script = Path(sys.executable).with_name("kfsem")
    return [str(script)] if script.exists() else [sys.executable, "-m", "kfsem_csp.cli"]


def load_generator(spec: str) -> tuple[Callable[..., dict[str, Any]], Any]:
    """``MODULE:FUNCTION`` (a module on sys.path or beside this script, or a ``.py`` path)."""
    module_name, _, function = spec.rpartition(":")
    if not module_name or not function:
        raise ValueError(f"--generator {spec!r}: expected MODULE:FUNCTION")
    if module_name.endswith(".py"):
        path = Path(module_name).resolve()
        loaded = importlib.util.spec_from_file_location(path.stem, path)
        if loaded is None or loaded.loader is None:
            raise ValueError(f"--generator: cannot load {path}")
        module = importlib.util.module_from_spec(loaded)
        sys.modules[path.stem] = module
        loaded.loader.exec_module(module)
    else:
        sys.path.insert(0, str(HERE))
        module = importlib.import_module(module_name)
    if not callable(getattr(module, function, None)):
        raise ValueError(f"--generator: {module_name} has no function {function!r}")
    return getattr(module, function), module


@dataclass
class Run:
    """One task through import and learning, against its truth."""

    variant: str
    storage: str
    seed: int
    must_refuse: bool
    import_exit: int | None = None  # None: timed out
    import_seconds: float = 0.0
    import_message: str = ""  # the gist of what it said (gist())
    import_stderr: str = ""  # all it said
    exit_ok: bool = False
    keyframes: list[int] | None = None
    true_keyframes: list[int] = field(default_factory=list)
    keyframes_ok: bool | None = None  # None: nothing imported to compare
    learn_exit: int | None = None
    learn_message: str = ""
    grasp_position_mm: float | None = None
    grasp_angle_deg: float | None = None
    grasp_reference: list[str] | None = None
    release_reference: list[str] | None = None
    references_ok: bool | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def run_command(command: Sequence[str], cwd: Path) -> tuple[int | None, str, float]:
    start = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return None, f"no answer within {TIMEOUT:.0f} s", time.perf_counter() - start
    message = (done.stderr.strip() or done.stdout.strip())
    return done.returncode, message, time.perf_counter() - start


def gist(text: str, count: int = 2) -> str:
    """What a command said, in short: its error lines first (a refusal comes after the notes
    it printed on the way), with how many notes were left out."""
    lines = [line for line in text.splitlines() if line.strip()]
    notes = [line for line in lines if line.startswith("kfsem: note:")]
    said = [line for line in lines if not line.startswith("kfsem: note:")] or notes
    left = len(lines) - min(count, len(said))
    return " | ".join(said[:count]) + (f" | (+{left} more line(s))" if left else "")


def true_grasp(truth: dict[str, Any]) -> tuple[np.ndarray, Rotation] | None:
    """The truth's grasp pose of the tool relative to the cube (the task's, else the mean of the
    demonstrations')."""
    poses = [truth["grasp_pose"]] if "grasp_pose" in truth else [
        d["grasp_pose"] for d in truth.get("demonstrations", []) if "grasp_pose" in d]
    if not poses:
        return None
    position = np.mean([p["position"] for p in poses], axis=0)
    return position, Rotation.from_quat([p["orientation"] for p in poses]).mean()


def group_references(node: dict[str, Any]) -> list[str] | None:
    """The reference object of each demonstration, as the group's evidence lists them."""
    objects = node.get("evidence", {}).get("objects")
    if isinstance(objects, dict):
        objects = list(objects.values())
    if isinstance(objects, list) and all(isinstance(o, str | int) for o in objects):
        return [str(o) for o in objects]
    return None


def judge_model(run: Run, model: dict[str, Any], truth: dict[str, Any]) -> None:
    """The learned grasp group's pose and the grasp's and release's reference objects."""
    groups = [n for n in model.get("nodes", []) if n.get("kind") == "keyframe"
              and n.get("frame") == "object"]
    grasps = [n for n in groups if n.get("action") == "grasp"]
    releases = [n for n in groups if n.get("action") == "release"]
    if not grasps:
        run.problems.append("the model has no grasp group relative to an object")
        return
    grasp = grasps[0]
    expected = true_grasp(truth)
    if expected is not None:
        position = np.array(grasp["pose"]["position"], dtype=float)
        rotation = Rotation.from_quat(grasp["pose"]["orientation"])
        run.grasp_position_mm = float(np.linalg.norm(position - expected[0]) * 1000)
        run.grasp_angle_deg = float(np.degrees((rotation.inv() * expected[1]).magnitude()))
    run.grasp_reference = group_references(grasp)
    run.release_reference = group_references(releases[0]) if releases else None
    if "grasped" in truth and run.grasp_reference is not None:
        run.references_ok = set(run.grasp_reference) == {truth["grasped"]} and (
            run.release_reference is None or set(run.release_reference) == {truth["placed_on"]})
        if not run.references_ok:
            run.problems.append(f"references: grasp {run.grasp_reference}, release "
                                f"{run.release_reference}; truth {truth['grasped']} on "
                                f"{truth.get('placed_on')}")
    if len(grasps) > 1:
        run.problems.append(f"{len(grasps)} grasp groups, the task has one grasp")


def bench_one(write: Callable[..., dict[str, Any]], variant: str, storage: str, seed: int,
              work: Path, tolerance_mm: float, tolerance_deg: float) -> Run:
    folder = work / "task"
    truth = write(folder, seed, variant, storage)
    demos = truth.get("demonstrations", [])
    run = Run(variant, storage, seed, bool(truth.get("refuse")),
              true_keyframes=[int(d["keyframes"]) for d in demos])
    out = work / "demos.json"
    # A generator of another layout says how its bags are imported ("{folder}" is its folder).
    options = [o.replace("{folder}", str(folder)) for o in truth.get("import_options", [
        "--attributes", "{folder}/objects.yaml", *IMPORT_OPTIONS])]
    code, message, seconds = run_command(
        kfsem_command() + ["import-bag", str(folder), "-o", str(out), *options], work)
    run.import_exit, run.import_message, run.import_seconds = code, gist(message), seconds
    run.import_stderr = message
    run.exit_ok = code == (2 if run.must_refuse else 0)
    if not run.exit_ok:
        wanted = "refused (exit 2)" if run.must_refuse else "accepted (exit 0)"
        run.problems.append(f"import exit {code}, truth: {wanted}")
    elif run.must_refuse:
        # Exit 2 is also a usage error: a refusal counts when it says what and where.
        missing = [w for w in truth.get("refuse_must_mention", [])
                   if w.lower() not in message.lower()]
        if message.startswith("usage:") or missing:
            run.exit_ok = False
            run.problems.append("refused, but not for the truth's reason ("
                                + "; ".join(truth.get("refuse_reasons", [])) + "): "
                                + ("a usage error" if message.startswith("usage:") else
                                   f"the message does not name {', '.join(missing)}"))
    if code != 0 or not out.exists():
        return run
    imported = json.loads(out.read_text())
    run.keyframes = [len(d["keyframes"]) for d in imported.get("demonstrations", [])]
    run.keyframes_ok = run.keyframes == run.true_keyframes
    if not run.keyframes_ok:
        run.problems.append(f"keyframes {run.keyframes}, truth {run.true_keyframes}")
    model = work / "model.json"
    code, message, _ = run_command(kfsem_command() + ["learn", str(out), "-o", str(model)], work)
    run.learn_exit, run.learn_message = code, gist(message)
    if code != 0:
        run.problems.append(f"learn exit {code}")
        return run
    judge_model(run, json.loads(model.read_text()), truth)
    if run.grasp_position_mm is not None and run.grasp_position_mm > tolerance_mm:
        run.problems.append(f"grasp position off by {run.grasp_position_mm:.1f} mm")
    if run.grasp_angle_deg is not None and run.grasp_angle_deg > tolerance_deg:
        run.problems.append(f"grasp orientation off by {run.grasp_angle_deg:.1f} deg")
    return run


def summary(runs: Sequence[Run]) -> list[dict[str, Any]]:
    """Per variant: how many runs matched the truth, and the worst grasp errors."""
    out = []
    for variant in dict.fromkeys(r.variant for r in runs):
        mine = [r for r in runs if r.variant == variant]
        imported = [r for r in mine if r.keyframes_ok is not None]
        mm = [r.grasp_position_mm for r in mine if r.grasp_position_mm is not None]
        deg = [r.grasp_angle_deg for r in mine if r.grasp_angle_deg is not None]
        exits = sorted({str(r.import_exit) for r in mine})
        out.append({
            "variant": variant, "runs": len(mine), "ok": sum(r.ok for r in mine),
            "exit_as_truth": sum(r.exit_ok for r in mine), "exit_codes": exits,
            "must_refuse": sum(r.must_refuse for r in mine),
            "keyframes_as_truth": sum(bool(r.keyframes_ok) for r in imported),
            "imported": len(imported), "learned": sum(r.learn_exit == 0 for r in mine),
            "grasp_mm_max": max(mm) if mm else None, "grasp_deg_max": max(deg) if deg else None,
            "import_seconds_median": float(np.median([r.import_seconds for r in mine])),
        })
    return out


def table(rows: Sequence[dict[str, Any]]) -> str:
    def figure(value: float | None) -> str:
        return "-" if value is None else f"{value:.1f}"

    head = ("variant", "runs", "ok", "exit as truth", "exits", "keyframes as truth", "learned",
            "grasp mm (max)", "grasp deg (max)", "import s (median)")
    body = [(r["variant"], str(r["runs"]), str(r["ok"]),
             f"{r['exit_as_truth']}/{r['runs']}" + (f" ({r['must_refuse']} to refuse)"
                                                   if r["must_refuse"] else ""),
             ",".join(r["exit_codes"]), f"{r['keyframes_as_truth']}/{r['imported']}",
             str(r["learned"]), figure(r["grasp_mm_max"]), figure(r["grasp_deg_max"]),
             f"{r['import_seconds_median']:.1f}") for r in rows]
    widths = [max(len(row[i]) for row in (head, *body)) for i in range(len(head))]
    lines = [" | ".join(c.ljust(w) for c, w in zip(row, widths)) for row in (head, *body)]
    lines.insert(1, "-+-".join("-" * w for w in widths))
    return "\n".join(lines)


def failures(runs: Sequence[Run]) -> str:
    """Each failed run's problems, then each distinct message of the commands once, with the
    runs that got it (a missing option fails every run alike)."""
    lines, said = [], {}
    for r in runs:
        if r.ok:
            continue
        name = f"{r.variant}/{r.storage}/seed {r.seed}"
        lines.append(f"{name}: " + "; ".join(r.problems))
        if r.import_message and (not r.exit_ok or r.import_exit != 0):
            said.setdefault(f"import said: {r.import_message}", []).append(name)
        if r.learn_exit not in (None, 0):
            said.setdefault(f"learn said: {r.learn_message}", []).append(name)
    for message, names in said.items():
        lines.append(f"{message}\n    ({len(names)} run(s): {', '.join(names)})")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--generator", default=DEFAULT_GENERATOR,
                        help="MODULE:FUNCTION with write_task's signature "
                             f"(folder, seed, variant, storage) -> truth; default: {DEFAULT_GENERATOR}")
    parser.add_argument("--variants", nargs="+",
                        help="default: the generator's VARIANTS")
    parser.add_argument("--storages", nargs="+", default=list(DEFAULT_STORAGES),
                        help=f"default: {' '.join(DEFAULT_STORAGES)}")
    parser.add_argument("--seeds", nargs="+", type=int, default=list(DEFAULT_SEEDS),
                        help=f"default: {' '.join(map(str, DEFAULT_SEEDS))}")
    parser.add_argument("--tolerance-mm", type=float, default=3.0,
                        help="largest grasp position error that passes; default: 3.0")
    parser.add_argument("--tolerance-deg", type=float, default=2.0,
                        help="largest grasp orientation error that passes; default: 2.0")
    parser.add_argument("--keep", type=Path,
                        help="keep every task's folder, demos.json and model.json under this "
                             "(new) folder; default: temporary, deleted")
    parser.add_argument("--json", action="store_true", help="print the runs and summary as JSON")
    args = parser.parse_args(argv)

    try:
        write, module = load_generator(args.generator)
    except (ValueError, ImportError, OSError) as exc:
        parser.error(str(exc))
    variants = args.variants or list(getattr(module, "VARIANTS", ()))
    if not variants:
        parser.error(f"{args.generator} has no VARIANTS; name them with --variants")
    known = getattr(module, "VARIANTS", None)
    if known is not None and set(variants) - set(known):
        parser.error(f"--variants: {', '.join(sorted(set(variants) - set(known)))} not among "
                     f"the generator's {', '.join(known)}")
    if args.keep is not None and args.keep.exists():
        parser.error(f"--keep {args.keep}: exists; give a new folder")

    runs = []
    with tempfile.TemporaryDirectory(prefix="bench_bags_") as tmp:
        root = args.keep or Path(tmp)
        for variant in variants:
            for storage in args.storages:
                for seed in args.seeds:
                    work = root / f"{variant}_{storage}_{seed}"
                    work.mkdir(parents=True)
                    run = bench_one(write, variant, storage, seed, work, args.tolerance_mm,
                                    args.tolerance_deg)
                    runs.append(run)
                    if not args.json:
                        print(f"{variant}/{storage}/seed {seed}: "
                              + ("ok" if run.ok else "; ".join(run.problems)),
                              file=sys.stderr, flush=True)
    rows = summary(runs)
    if args.json:
        print(json.dumps({"generator": args.generator, "command": kfsem_command(),
                          "summary": rows, "runs": [asdict(r) | {"ok": r.ok} for r in runs]},
                         indent=1))
    else:
        print(f"generator {args.generator}; kfsem: {' '.join(kfsem_command())}")
        print(table(rows))
        text = failures(runs)
        print("\nfailures:\n" + text if text else "\nevery run matched its truth")
    return 0 if all(r.ok for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
