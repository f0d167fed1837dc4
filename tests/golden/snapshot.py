"""What kfsem-csp answers on every bundled instance and on seeded random tasks.

``snapshot()`` collects, as one JSON tree: every learned model's document and its
summary; per scene, the first grouping with its targets, every grouping in order (the
first ``SHOWN`` of them, and their count), the explanation when there is none, the
paper's candidate-matrix groupings, the checker's verdict on a few assignments, the
cheapest grouping by travel and the groupings in order of cost, the repetition plan, and
for a scene with no grouping every core, three corrections and three repairs; and the
text ``kfsem demo`` prints. ``tests/test_golden.py`` compares it with ``outputs.json``,
floats within a relative 1e-9 (numbers printed in text within their printed digits).

Regenerate only when a change of behaviour is intended, and say so in the commit:

    python tests/golden/snapshot.py --write
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # the test helpers, when run as a script

from random_tasks import seeded_case

from kfsem_csp import (
    KfsemError,
    Travel,
    all_cores,
    corrections,
    enumerate_groupings,
    explain,
    learn,
    load_demonstrations,
    load_scene,
    plan_repetitions,
    repairs,
    solve,
)
from kfsem_csp.cli import main
from kfsem_csp.model.describe import model_summary
from kfsem_csp.verify.candidate_matrix import reference_groupings
from kfsem_csp.verify.checker import violations

ROOT = HERE.parent.parent
OUTPUTS = HERE / "outputs.json"
SHOWN = 20  # groupings stored per scene (all are counted)
SEEDS = range(40)


def _checked(model, scene) -> list:
    """The checker's verdict on the first few assignments in object-id order."""
    groups = model.object_groups
    ids = list(scene.object_ids)
    verdicts = []
    for objects in itertools.islice(itertools.product(ids, repeat=len(groups)), 6):
        assignment = dict(zip(groups, objects))
        verdicts.append([list(objects), violations(model, scene, assignment)])
    return verdicts


def _scene_outputs(model, scene) -> dict:
    try:
        return _answers(model, scene)
    except KfsemError as error:  # a refused scene is an answer too
        return {"error": f"{type(error).__name__}: {error}"}


def _answers(model, scene) -> dict:
    groupings = enumerate_groupings(model, scene)
    listed = [s.to_dict() for s in itertools.islice(groupings, SHOWN)]
    return {
        "solve": solve(model, scene).to_dict(),
        "count": len(groupings),
        "status": groupings.status.value,
        "groupings": listed,
        "explain": explain(model, scene).to_dict(),
        "reference": reference_groupings(model, scene)[:SHOWN],
        "checked": _checked(model, scene),
        **_beyond(model, scene, groupings.status.value == "feasible"),
    }


def _beyond(model, scene, feasible: bool) -> dict:
    """The cheapest grouping, groupings by cost, the repetition plan, and for a scene with
    no grouping its cores, corrections and repairs."""
    travel = Travel(start=(0.3, 0.0, 0.3))
    by_cost = enumerate_groupings(model, scene, order="cost", objective=travel)
    answers = {"cheapest": solve(model, scene, objective=travel).to_dict(),
               "by_cost": [s.to_dict() for s in itertools.islice(by_cost, SHOWN)],
               "plan": plan_repetitions(model, scene).to_dict()}
    if not feasible:
        answers |= {"cores": all_cores(model, scene).to_dict(),
                    "corrections": corrections(model, scene, limit=3).to_dict(),
                    "repairs": repairs(model, scene, limit=3).to_dict()}
    return answers


def _bundled() -> dict:
    tasks = {}
    for task in sorted((ROOT / "instances").glob("*/demonstrations.json")):
        model = learn(load_demonstrations(task))
        scenes = {path.stem: _scene_outputs(model, load_scene(path))
                  for path in sorted((task.parent / "scenes").glob("*.json"))}
        tasks[task.parent.name] = {"model": model.to_dict(), "summary": model_summary(model),
                                   "scenes": scenes}
    return tasks


def _random() -> dict:
    cases = {}
    for seed in SEEDS:
        model, scene = seeded_case(seed)  # random_case(default_rng(seed)), learned once
        cases[str(seed)] = {"model": model.to_dict(), "summary": model_summary(model),
                            **_scene_outputs(model, scene)}
    return cases


def _demo_text() -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["demo"])
    return f"exit {code}\n{out.getvalue()}"


def snapshot() -> dict:
    return {"bundled": _bundled(), "random": _random(), "demo": _demo_text()}


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/golden/snapshot.py --write")
    OUTPUTS.write_text(json.dumps(snapshot(), indent=1, ensure_ascii=False) + "\n",
                       encoding="utf-8")
    print(f"wrote {OUTPUTS}")
