"""Benchmark: loading a large scene file costs about what parsing its JSON does.

Prints the CPU time of ``json.loads`` alone, of ``scene_from_dict`` on the parsed
document, and of ``load_scene`` on the file, for a 100,000-object scene. Asserts nothing.

    python benchmarks/bench_loading.py [--objects 100000]
"""

from __future__ import annotations

import argparse
import json
import platform
import random
import tempfile
import time
from pathlib import Path

from kfsem_csp import load_scene
from kfsem_csp.io.inputs import scene_from_dict


def _scene(n: int) -> dict:
    rng = random.Random(0)
    objects = [{"id": f"O{i}",
                "pose": {"position": {"x": rng.random(), "y": rng.random(), "z": 0.02},
                         "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                "attributes": {"color": rng.choice("rgb"), "shape": "cube", "size": 0.04}}
               for i in range(n)]
    rng.shuffle(objects)
    return {"format": "kfsem.scene/1", "frame": "world", "objects": objects}


def _cpu(function, *args):
    best, result = float("inf"), None
    for _ in range(3):
        start = time.process_time()
        result = function(*args)
        best = min(best, time.process_time() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=100_000)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, Python {platform.python_version()}")
    text = json.dumps(_scene(args.objects))
    parse, parsed = _cpu(json.loads, text)
    build, _ = _cpu(scene_from_dict, parsed)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scene.json"
        path.write_text(text, encoding="utf-8")
        whole, _ = _cpu(load_scene, path)
    print(f"{args.objects:,} objects ({len(text) / 1e6:.0f} MB): json.loads {parse:.2f} s, "
          f"scene_from_dict {build:.2f} s, load_scene {whole:.2f} s (CPU, best of 3)")


if __name__ == "__main__":
    main()
