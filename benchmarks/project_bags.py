"""The project's own bag generator, in the shape ``bench_bags.py`` takes (``write_task``).

The realistic gripper signals of ``tests/test_gripper_signals.py`` (combined joint states, two
fingers with 0.3 or 4 mm of noise, fingers stopped by a cube, a slow close, a jittery open
plateau, one bag closing empty) over the bundled stacking demonstrations, each keyframe's
poses held for 2 s. Its blind spots are the tests' own, which is why ``bench_bags.py`` runs
it beside ``heldout_bags.py``, written apart from the code:

    python benchmarks/bench_bags.py --generator project_bags:write_task --storages mcap ros1

The truth: one keyframe per gripper event plus the start and the end, and the grasp pose the
equivalent JSON demonstrations learn. ``seed`` offsets the noise draws.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # the tests' bag writers

from test_bags import STACKING, bag_path, sidecar_of  # noqa: E402
from test_gripper_signals import FINGERS, equivalent, realistic_replay  # noqa: E402
from test_gripper_signals import VARIANTS as SIGNALS  # noqa: E402

import kfsem_csp as kf  # noqa: E402

VARIANTS = tuple(SIGNALS)


def _truth_grasp(stacking: dict[str, Any]) -> dict[str, Any]:
    """The grasp group's pose in the model the equivalent JSON demonstrations learn."""
    document = {**stacking, "tool_frame": "tool",
                "demonstrations": [equivalent(d) for d in stacking["demonstrations"]]}
    model = kf.learn(kf.demonstrations_from_dict(document)).to_dict()
    grasp = next(n for n in model["nodes"] if n.get("action") == "grasp")
    return {"position": grasp["pose"]["position"], "orientation": grasp["pose"]["orientation"]}


def write_task(folder: Path, seed: int, variant: str, storage: str) -> dict[str, Any]:
    """The stacking demonstrations as bags of ``storage`` with gripper signal ``variant``."""
    folder = Path(folder)
    folder.mkdir(parents=True)
    stacking = json.loads((STACKING / "demonstrations.json").read_text(encoding="utf-8"))
    sidecars, demonstrations = {}, []
    for k, demonstration in enumerate(stacking["demonstrations"]):
        options = {key: value[k] if isinstance(value, tuple) else value
                   for key, value in SIGNALS[variant].items()}  # a tuple: one per bag
        name = f"demo_{k + 1}"
        realistic_replay(demonstration, bag_path(folder, name, storage), seed=1000 * seed + k,
                         kind=storage, **options)
        sidecars[name] = sidecar_of(demonstration)
        demonstrations.append({"name": name,
                               "keyframes": len(equivalent(demonstration)["keyframes"])})
    (folder / "sidecars.json").write_text(json.dumps(sidecars), encoding="utf-8")
    topic = "/joint_states" if SIGNALS[variant].get("combined") else "/gripper/joint_states"
    schema = [f"--schema={name}={kind}" for name, kind in stacking["attributes"].items()]
    return {"variant": variant, "storage": storage, "seed": seed, "refuse": False,
            "demonstrations": demonstrations, "grasp_pose": _truth_grasp(stacking),
            "import_options": ["--bag-attributes", "{folder}/sidecars.json", "--base-frame",
                               "world", "--tool-frame", "tool", "--gripper-topic", topic,
                               *(f"--gripper-joint={j}" for j in FINGERS), *schema]}
