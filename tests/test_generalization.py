"""Learning recovers the intent from noisy, fumbled demonstrations: a drop here is a bug.

A small slice of ``benchmarks/bench_generalization.py``: the paper's three tasks, three
demonstrations with 5 mm of position noise, one of them with a regrasp, three seeds of
eight test scenes each, scored scene-exact against the hand-written intent. With these
seeds the default rules get 24, 20 and 22 of 24 scenes exact; the paper's rules get none
(noise and the regrasp stop learning). The floors leave two scenes of room for another
CPU's last-bit differences, no more: a real regression fails.

A second slice, 10 mm of noise with six distractors (half of them 1-4 cm from a task object),
checks the rules for clutter and for disagreeing releases: 24, 20, 20 and 24 of 24 scenes
exact (stacking, sorting, serving, red_next_to_blue_box) against 16, 20, 15 and 18 before
the neighbour, link, relation and situational agreement rules.

A third slice, the increasing tower from eight demonstrations at 5 mm with the varied
teacher, checks that more demonstrations do not narrow a size range below what the task takes.

The demonstrator's varied teacher (``Settings.teacher``) is checked here too: it shows two
values of every attribute the intent leaves free, deterministically, without touching the
test scenes or the default (random) teacher's output. So is the benchmark's bound on what a
learner keeping the paper's discrete rule can reach: no learned model is exact on a scene
that the intent narrowed by the demonstrations' shared values refuses.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import replace
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from bench_generalization import run  # noqa: E402
from scripted_demonstrator import (  # noqa: E402
    TASKS,
    Body,
    Settings,
    area_body,
    demonstrations,
    intended_groupings,
    lies_on,
    shared_by_all,
    toy,
)
from scripted_demonstrator import test_scenes as scenes_of  # noqa: E402  (not a test)

NOISY_WITH_A_REGRASP = Settings(position_noise=0.005, regrasp=True)
NOISY_IN_CLUTTER = Settings(position_noise=0.010, distractors=6)
SEEDS, SCENES = range(3), 8


@pytest.mark.parametrize("task, floor", [("stacking", 22), ("sorting", 18), ("serving", 20)])
def test_noisy_demonstrations_with_a_regrasp_still_teach_the_intent(task, floor):
    exact = [e for seed in SEEDS for e in run(task, "noisy", NOISY_WITH_A_REGRASP, seed, SCENES).exact]
    assert len(exact) == 24 and sum(exact) >= floor, f"{task}: {sum(exact)} of 24 scenes exact"


@pytest.mark.parametrize("task, floor", [("stacking", 22), ("sorting", 18), ("serving", 18),
                                         ("red_next_to_blue_box", 22)])
def test_very_noisy_demonstrations_among_distractors_still_teach_the_intent(task, floor):
    exact = [e for seed in SEEDS for e in run(task, "cluttered", NOISY_IN_CLUTTER, seed, SCENES).exact]
    assert len(exact) == 24 and sum(exact) >= floor, f"{task}: {sum(exact)} of 24 scenes exact"


MANY_TOWERS = Settings(demonstrations=8, position_noise=0.005, teacher="varied")


def test_eight_towers_teach_no_more_than_three_do():
    # Eight demonstrations mostly put the tower on the ladder's largest cube: a normal size
    # range from them refused lower towers (39 of 48 scenes exact); ranges a normality test
    # rejects now take Chebyshev's factor (48 of 48), as three demonstrations (48 of 48) do.
    exact = [e for seed in range(6) for e in run("increasing_tower", "many", MANY_TOWERS, seed, SCENES).exact]
    assert len(exact) == 48 and sum(exact) >= 46, f"{sum(exact)} of 48 scenes exact"


# --------------------------------------------------------------------------- the varied teacher
#
# Settings.teacher = "varied" stands for a teacher who shows two values of everything the intent
# leaves free. The role objects are found here from the demonstration dicts alone (no
# distractors, no noise), independently of the demonstrator's own bookkeeping.

FREE = {  # (role, attribute) pairs the intent leaves free, written from the intents
    "stacking": [("cube", "color"), ("cylinder", "color")],
    "sorting": [(role, name) for role in ("largest", "middle", "smallest")
                for name in ("shape", "color", "size")],
    "serving": [(role, name) for role in ("fruit", "plate's fruit")
                for name in ("instance", "color", "shape")],
    "red_next_to_blue_box": [("red object", name) for name in ("category", "instance", "shape")],
    "increasing_tower": [(role, name) for role in ("largest", "middle", "smallest")
                         for name in ("color", "size")],
}
UNLINKED = {  # (role, role, attribute): equalities the intent leaves free
    "sorting": [("largest", "middle", "color"), ("largest", "smallest", "color"),
                ("middle", "smallest", "color")],
    "increasing_tower": [("largest", "middle", "color"), ("largest", "smallest", "color"),
                         ("middle", "smallest", "color"), ("largest", "middle", "size"),
                         ("largest", "smallest", "size"), ("middle", "smallest", "size")],
}
EXACT = Settings(position_noise=0.0)
TEACHER_SEEDS, TEACHER_DEMOS = range(4), (2, 3)


def roles_of(task: str, demo: dict) -> dict[str, dict]:
    """The role objects of one demonstration, by role, from its first and last keyframes."""
    first, last = demo["keyframes"][0]["objects"], demo["keyframes"][-1]["objects"]
    toys = sorted((o for o in first if o["attributes"]["category"] == "toy"),
                  key=lambda o: o["attributes"]["size"], reverse=True)
    if task == "stacking":
        return {o["attributes"]["shape"]: o for o in toys}
    if task in ("sorting", "increasing_tower"):
        return dict(zip(("largest", "middle", "smallest"), toys))
    if task == "red_next_to_blue_box":
        (item,) = [o for o in first if o["attributes"]["category"] != "furniture"]
        return {"red object": item}
    (plate,) = [o for o in first if o["attributes"]["instance"] == "plate"]
    fruits = [o for o in first if o["attributes"]["category"] == "fruit"]
    on_plate = {o["id"] for o in fruits if lies_on(o, plate)}
    (served,) = [o for o in last if o["attributes"]["category"] == "fruit"
                 and lies_on(o, plate) and o["id"] not in on_plate]
    (plate_fruit,) = [o for o in fruits if o["id"] in on_plate]
    return {"fruit": served, "plate's fruit": plate_fruit}


def single_valued(task: str, doc: dict) -> list[tuple[str, str]]:
    roles = [roles_of(task, demo) for demo in doc["demonstrations"]]
    single = [(role, name) for role, name in FREE[task]
              if len({str(r[role]["attributes"][name]) for r in roles}) < 2]
    agreeing = [(f"{a}={b}", name) for a, b, name in UNLINKED.get(task, [])
                if name != "size" and all(r[a]["attributes"][name] == r[b]["attributes"][name]
                                          for r in roles)]
    on_a_line = [(f"{a}~{b}", name) for a, b, name in UNLINKED.get(task, [])
                 if name == "size" and len(roles) >= 3 and collinear(
                     [(r[a]["attributes"][name], r[b]["attributes"][name]) for r in roles])]
    return single + agreeing + on_a_line


def collinear(points: list[tuple[float, float]]) -> bool:
    """Whether every point lies within 0.5 mm of the line through the first two distinct ones
    (one x only: no line, as learning relates nothing that does not vary)."""
    other = [p for p in points if p[0] != points[0][0]]
    if not other:
        return False
    (x0, y0), (x1, y1) = points[0], other[0]
    slope = (y1 - y0) / (x1 - x0)
    return all(abs(y - (y0 + slope * (x - x0))) <= 0.0005 for x, y in points)


@pytest.mark.parametrize("task", list(TASKS))
def test_the_varied_teacher_shows_two_values_of_every_free_attribute(task):
    random_failed = 0
    for seed in TEACHER_SEEDS:
        for count in TEACHER_DEMOS:
            settings = replace(EXACT, demonstrations=count)
            varied = demonstrations(task, replace(settings, teacher="varied"), seed)
            assert len(varied["demonstrations"]) == count
            assert single_valued(task, varied) == [], (task, seed, count)
            random_doc = demonstrations(task, settings, seed)
            if single_valued(task, random_doc):
                random_failed += 1
            else:  # the first draw is the random teacher's, kept when it already varies
                assert varied == random_doc
    assert random_failed, f"{task}: the random teacher varied everything: these seeds test nothing"


def test_the_varied_teacher_is_deterministic_and_leaves_test_scenes_alone():
    varied = Settings(teacher="varied")
    for task in TASKS:
        first = json.dumps(demonstrations(task, varied, 1), sort_keys=True)
        assert json.dumps(demonstrations(task, varied, 1), sort_keys=True) == first
        assert list(scenes_of(task, varied, 1, 3)) == list(scenes_of(task, Settings(), 1, 3))


# The default teacher's world (ids, attributes, extents, grippers, held flags) for seeds 0-1 of
# every task, digested before the teacher existed: the default output must not move. Poses are
# left out, so that another CPU's last-bit differences in sin/cos cannot fail this.
DEFAULT_WORLDS = "f2a045193a31525047a54d34ebef87f4b7874a07415c7b24679cda84d8eb4f4c"


def world_digest(settings: Settings) -> str:
    worlds = [[[(o["id"], o["attributes"], o["extent"], o.get("held")) for o in keyframe["objects"]]
               + [keyframe["gripper"]]
               for demo in demonstrations(task, settings, seed)["demonstrations"]
               for keyframe in demo["keyframes"]]
              for task in TASKS for seed in range(2)]
    return hashlib.sha256(json.dumps(worlds, sort_keys=True).encode()).hexdigest()


def test_the_default_teacher_is_the_random_teacher_and_unchanged():
    assert Settings().teacher == "random"
    for task in TASKS:
        assert demonstrations(task, Settings(), 2) == demonstrations(task, Settings(teacher="random"), 2)
    assert world_digest(Settings()) == DEFAULT_WORLDS


def test_teacher_errors():
    with pytest.raises(ValueError, match="teacher must be one of random, varied"):
        Settings(teacher="careful")
    with pytest.raises(ValueError, match="at least 2 demonstrations"):
        demonstrations("stacking", Settings(demonstrations=1, teacher="varied"), 0)


# --------------------------------------------------------------------------- what any learner can reach
#
# The paper's discrete rule (kept by the issue) fixes a value every demonstration showed and an
# equality every demonstration showed, wanted or not; scripted_demonstrator.Shared is that, and
# bench_generalization's "reachable" table scores the intent narrowed by it.

def toy_object(ident: str, color: str, shape: str, size: float) -> dict:
    return {"id": ident, "attributes": {"category": "toy", "instance": "geometric", "color": color,
                                        "shape": shape, "size": size}}


def sorting_roles(colors: list[str], shape: str = "cube") -> dict[str, Body]:
    return {"largest": toy(colors[0], shape, 0.05), "middle": toy(colors[1], shape, 0.04),
            "smallest": toy(colors[2], shape, 0.03), "area": area_body("red")}


def test_what_every_demonstration_shared_narrows_the_intent():
    task = TASKS["sorting"]
    all_blue = shared_by_all(task, [sorting_roles(["blue"] * 3, shape) for shape in ("cube", "cone", "cube")])
    assert ("largest", "color", "blue") in all_blue.values
    assert ("area", "color", "red") in all_blue.values
    assert not any(role != "area" and name == "shape" for role, name, _ in all_blue.values)
    assert ("largest", "middle", "shape") in all_blue.equal  # one shape per demonstration
    assert ("largest", "middle", "color") not in all_blue.equal  # fixed, so not an equality too

    area = {"id": "A", "attributes": {"category": "furniture", "instance": "table", "color": "red",
                                      "shape": "rectangle", "size": 0.3}}
    green_chain = [area, toy_object("T1", "green", "cone", 0.05), toy_object("T2", "green", "cone", 0.04),
                   toy_object("T3", "green", "cone", 0.03)]
    assert intended_groupings(task, green_chain) == {("T1", "A", "T2", "A", "T3", "A")}
    assert intended_groupings(task, green_chain, all_blue) == set()

    varied = shared_by_all(task, [sorting_roles(["blue", "red", "blue"], "cube"),
                                  sorting_roles(["green", "red", "blue"], "cone"),
                                  sorting_roles(["red", "green", "yellow"], "cylinder")])
    assert not any(name in ("color", "shape") and role != "area" for role, name, _ in varied.values)
    assert varied.equal == (("largest", "middle", "shape"), ("largest", "smallest", "shape"),
                            ("middle", "smallest", "shape"))
    assert intended_groupings(task, green_chain, varied) == intended_groupings(task, green_chain)


@pytest.mark.parametrize("task", ["stacking", "sorting", "serving"])
def test_no_learned_model_beats_what_the_shared_values_leave_reachable(task):
    runs = [run(task, "1 mm", Settings(), seed, SCENES) for seed in range(6)]
    beaten = [(r.seed, i) for r in runs for i, (exact, ok) in enumerate(zip(r.exact, r.reachable))
              if exact and not ok]
    assert beaten == [], f"{task}: scenes exact although what the demonstrations shared refuses them"
    if task != "stacking":  # the random teacher fixes sorting's colours and serving's shapes
        assert not all(ok for r in runs for ok in r.reachable), f"{task}: every scene reachable"
