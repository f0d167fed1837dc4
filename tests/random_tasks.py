"""Seeded random task models and scenes for property tests (CP-SAT and reference alike).

``random_case(rng)`` learns a model from three random pick-and-place demonstrations
(``kfsem_csp.learn``, so every model is one learning can produce) and draws a scene for it.
Variety covered:

* 1-3 steps; a later step's target is a new object, the same target as an earlier step in
  every demonstration (a ``same_object`` edge) or in only some (no identity edge); the
  other groups get ``distinct_object`` edges;
* per role, colour, shape, size and ``mark`` (a discrete attribute of ints and strings:
  ``1``, ``2``, ``"1"``) fixed (unary constraints) or free; a target's colour may follow
  its pick's (``equal``) and its size be the pick's plus 0.08 (``linear``); random sizes
  also give chance correlations;
* a situational object next to the first pick or under it (``next_to`` / ``on``);
* scenes of 3-9 objects: in half of them the objects the first demonstration used, in
  their places; the others copies of demonstration objects, free, stacked, or side by side
  at gaps on both sides of the next-to distance; any object now and then with one
  attribute redrawn (or a category no demonstration used), missing, or a size written as
  a string.

Scenes have fewer objects when the model has many object groups, so that
``n_objects ** n_groups`` stays near ``BRUTE_FORCE_LIMIT`` and brute force stays cheap.

``seeded_case(seed, k)`` is the k-th case drawn from ``default_rng(seed)``, memoised for
the session: models and scenes are immutable, so each seed's cases are learned once
however many test modules read them.
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass, field

import numpy as np
from builders import SCHEMA as BASE_SCHEMA
from builders import demonstrations, keyframe, moved, toy

from kfsem_csp import KfsemError, Scene, TaskModel, learn, solve
from kfsem_csp.io.inputs import demonstrations_from_dict, scene_from_dict

__all__ = ["random_case", "random_document", "random_scene", "seeded_case", "seeded_draw",
           "Draw", "restricted", "place_steps", "SCHEMA", "BRUTE_FORCE_LIMIT"]

SCHEMA = {**BASE_SCHEMA, "mark": "discrete"}
COLORS = ("red", "blue", "green")
SHAPES = ("cube", "cylinder", "box")
MARKS = (1, 2, "1")
PICK_SIZES = (0.03, 0.04, 0.05)
TARGET_SIZES = (0.11, 0.12, 0.13)
LINEAR_OFFSET = 0.08  # a "linear" target is its pick's size plus this
OFFSETS = (-0.04, 0.0, 0.04)  # where step s puts its piece on the target (x)
BRUTE_FORCE_LIMIT = 6000
N_DEMOS = 3


def _one(rng: np.random.Generator, options: tuple):
    """A uniformly chosen element as its own Python type (not a numpy scalar)."""
    return options[int(rng.integers(len(options)))]


def _height(obj: dict) -> float:
    return obj["extent"]["z"] if "extent" in obj else obj["attributes"]["size"]


def place_steps(objects: list[dict], steps: list[tuple[str, str, float]]) -> list[dict]:
    """Keyframes of picking each ``pick`` and placing it on ``target`` at x offset ``dx``."""
    frames = [keyframe((0.3, 0.0, 0.4), "open", objects)]
    for pick, target, dx in steps:
        by_id = {o["id"]: o for o in objects}
        p, t = by_id[pick]["pose"]["position"], by_id[target]["pose"]["position"]
        frames.append(keyframe((p["x"], p["y"], p["z"] + 0.01), "closed", objects))
        z = t["z"] + (_height(by_id[target]) + _height(by_id[pick])) / 2
        objects = moved(objects, pick, t["x"] + dx, t["y"], z)
        frames.append(keyframe((t["x"] + dx, t["y"], z + 0.01), "open", objects))
    return frames


def _plan(rng: np.random.Generator) -> dict:
    """What is shared by every demonstration: steps, targets and attribute rules."""
    steps = _one(rng, (1, 1, 2, 2, 3))
    targets = [["T0"] * N_DEMOS]
    for s in range(1, steps):
        earlier = f"T{int(rng.integers(s))}"
        mode = _one(rng, ("new", "same", "some"))
        targets.append([earlier if mode == "same" or (mode == "some" and rng.random() < 0.5)
                        else f"T{s}" for _ in range(N_DEMOS)])
    roles = [f"P{s}" for s in range(steps)] + [f"T{s}" for s in range(steps)]
    situational = _one(rng, (None, "next_to", "on"))
    if situational:
        roles.append("N")

    def rule(role: str, linked: str) -> str:  # linked: the roles that may follow their pick
        return _one(rng, ("fixed", "free", "free") + (("pick",) if role[0] in linked else ()))

    rules = {r: {"color": rule(r, "TN"), "shape": rule(r, ""), "size": rule(r, "T"),
                 "mark": rule(r, "")} for r in roles}
    fixed = {r: {"color": _one(rng, COLORS), "shape": _one(rng, SHAPES), "mark": _one(rng, MARKS),
                 "size": _one(rng, TARGET_SIZES if r[0] == "T" else PICK_SIZES)} for r in roles}
    pick_sizes = [rng.permutation(PICK_SIZES).tolist() for _ in range(steps)]
    return {"steps": steps, "targets": targets, "roles": roles, "rules": rules,
            "fixed": fixed, "pick_sizes": pick_sizes, "situational": situational}


def _attributes(rng: np.random.Generator, plan: dict, d: int) -> dict[str, dict]:
    """Attribute values of every role in demonstration ``d``; picks first."""
    values: dict[str, dict] = {}
    for role in plan["roles"]:
        rule, fixed = plan["rules"][role], plan["fixed"][role]
        pick = values.get("P" + role[1:] if role[0] == "T" else "P0")
        entry = {}
        for name, vocab in (("color", COLORS), ("shape", SHAPES), ("mark", MARKS)):
            entry[name] = {"fixed": fixed[name], "free": _one(rng, vocab),
                           "pick": pick and pick[name]}[rule[name]]
        if rule["size"] == "fixed":
            entry["size"] = fixed["size"]
        elif rule["size"] == "pick":
            entry["size"] = round(pick["size"] + LINEAR_OFFSET, 4)
        elif role[0] == "P":
            entry["size"] = plan["pick_sizes"][int(role[1:])][d]
        else:
            entry["size"] = _one(rng, TARGET_SIZES if role[0] == "T" else PICK_SIZES)
        values[role] = entry
    return values


def _positions(rng: np.random.Generator, plan: dict, values: dict[str, dict]) -> dict:
    """Role -> (x, y, z): roles far apart, the situational object next to or under P0."""
    where = {}
    for role in (r for r in values if r != "N"):
        s = int(role[1:])
        x, y = (0.35, -0.35 + 0.25 * s) if role[0] == "P" else (0.7, -0.35 + 0.3 * s)
        jx, jy = rng.uniform(-0.01, 0.01, 2)
        where[role] = (x + float(jx), y + float(jy), values[role]["size"] / 2)
    if plan["situational"] is not None:
        (x, y, _), p0, n = where["P0"], values["P0"]["size"], values["N"]["size"]
        if plan["situational"] == "next_to":
            where["N"] = (x, y - (p0 + n) / 2 - _one(rng, (0.005, 0.02, 0.035)), n / 2)
        else:
            where["N"], where["P0"] = (x, y, n / 2), (x, y, n + p0 / 2)
    return where


def _demo(rng: np.random.Generator, plan: dict, d: int) -> list[dict]:
    values = _attributes(rng, plan, d)
    where = _positions(rng, plan, values)
    objects = [toy(role, x, y, z=z, extent=(attrs["size"],) * 3, **attrs)
               for role, attrs in values.items() for x, y, z in [where[role]]]
    steps = [(f"P{s}", plan["targets"][s][d], OFFSETS[s]) for s in range(plan["steps"])]
    return place_steps(objects, steps)


def random_document(rng: np.random.Generator) -> dict:
    """A demonstrations document of three random pick-and-place demonstrations."""
    plan = _plan(rng)
    return demonstrations(*(_demo(rng, plan, d) for d in range(N_DEMOS)), schema=SCHEMA)


def _redrawn(rng: np.random.Generator, attrs: dict) -> dict:
    """The attributes, now and then with one changed, dropped or written as a string."""
    attrs = copy.deepcopy(attrs)
    if rng.random() < 0.15:
        name = _one(rng, ("category", "color", "shape", "mark", "size"))
        attrs[name] = {"category": "tool", "color": _one(rng, COLORS), "shape": _one(rng, SHAPES),
                       "mark": _one(rng, MARKS),
                       "size": _one(rng, PICK_SIZES + TARGET_SIZES)}[name]
    if rng.random() < 0.07:
        del attrs[_one(rng, tuple(sorted(attrs)))]
    if "size" in attrs and rng.random() < 0.05:
        attrs["size"] = str(attrs["size"])
    return attrs


def _random_object(rng: np.random.Generator, seen: list[dict], placed: list[dict]) -> dict:
    """A toy like one of the demonstrations', free, on or next to an object placed earlier."""
    obj = copy.deepcopy(seen[int(rng.integers(len(seen)))])
    size = obj["extent"]["z"]
    k = len(placed)
    x, y, z = 0.3 + 0.35 * (k % 3), -0.4 + 0.35 * (k // 3), size / 2
    how = _one(rng, ("free", "on", "next_to")) if placed else "free"
    if how != "free":
        base = placed[int(rng.integers(len(placed)))]
        b, half = base["pose"]["position"], base["extent"]["z"] / 2
        if how == "on":
            x, y, z = b["x"], b["y"], b["z"] + half + size / 2
        else:
            gap = _one(rng, (0.0, 0.02, 0.04, 0.07))
            x, y, z = b["x"], b["y"] + half + size / 2 + gap, b["z"] - half + size / 2
    obj["pose"]["position"] = {"x": x, "y": y, "z": z}
    return obj


def _scene(rng: np.random.Generator, n: int, document: dict, planted: set[str]) -> dict:
    """n objects: the ``planted`` ones of the first demonstration's scene, then random ones."""
    first = document["demonstrations"][0]["keyframes"][0]["objects"]
    seen = [obj for demo in document["demonstrations"] for obj in demo["keyframes"][0]["objects"]]
    objects = [copy.deepcopy(obj) for obj in first if obj["id"] in planted]
    for obj in objects:  # away from the random objects' grid
        obj["pose"]["position"]["x"] += 1.2
    while len(objects) < n:
        objects.append(_random_object(rng, seen, objects))
    for obj, number in zip(objects, rng.permutation(n)):
        obj["id"], obj["attributes"] = f"O{int(number) + 1}", _redrawn(rng, obj["attributes"])
    return {"format": "kfsem.scene/1", "frame": "world", "objects": objects}


def random_scene(rng: np.random.Generator, model: TaskModel, document: dict) -> Scene:
    """A random scene of 3-9 objects for a model learned from ``document``.

    Half the scenes contain the objects the first demonstration used (which satisfy
    the model unless redrawn), so that groupings exist often but not always.
    """
    k = max(1, len(model.object_groups))
    largest = max(3, min(9, math.floor(BRUTE_FORCE_LIMIT ** (1 / k) + 1e-9)))
    n = int(rng.integers(3, largest + 1))
    used = {model.group(g).evidence["objects"][0] for g in model.object_groups}
    planted = used if rng.random() < 0.5 and len(used) <= largest else set()
    return scene_from_dict(_scene(rng, max(n, len(planted)), document, planted))


def random_case(rng: np.random.Generator) -> tuple[TaskModel, Scene]:
    """A learned random task model and a random scene of 3-9 objects for it."""
    document = random_document(rng)
    model = learn(demonstrations_from_dict(document))
    return model, random_scene(rng, model, document)


@dataclass(frozen=True)
class Draw:
    """One case of a seed's stream, with the demonstrations its model was learned from."""

    document: dict = field(repr=False)
    model: TaskModel
    scene: Scene


@functools.cache
def _stream(seed: int) -> tuple[np.random.Generator, list[Draw]]:
    return np.random.default_rng(seed), []


def seeded_draw(seed: int, k: int = 0) -> Draw:
    """The k-th case drawn from ``default_rng(seed)`` by :func:`random_case`, memoised.

    ``seeded_draw(seed, 0)`` is ``random_case(np.random.default_rng(seed))``; the draws
    of one seed are made in order, once per session. The document is shared: read it,
    never change it.
    """
    rng, draws = _stream(seed)
    while len(draws) <= k:
        document = random_document(rng)
        model = learn(demonstrations_from_dict(document))
        draws.append(Draw(document, model, random_scene(rng, model, document)))
    return draws[k]


def seeded_case(seed: int, k: int = 0) -> tuple[TaskModel, Scene]:
    """(model, scene) of :func:`seeded_draw`."""
    draw = seeded_draw(seed, k)
    return draw.model, draw.scene


@functools.cache
def _fails(seed: int) -> bool:
    """Whether the seed's first case has no grouping (False for a scene the model refuses)."""
    model, scene = seeded_case(seed)
    try:
        return not solve(model, scene).feasible
    except KfsemError:  # a size written as text, say
        return False


def failing_seeds(count: int | None = None, *, most_objects: int | None = None,
                  seeds: range = range(40)) -> list[int]:
    """The first ``count`` (default: all) seeds whose :func:`seeded_case` has no grouping,
    among those whose scene has at most ``most_objects`` objects."""
    found: list[int] = []
    for seed in seeds:
        if count is not None and len(found) == count:
            break
        small = most_objects is None or seeded_case(seed)[1].n_objects <= most_objects
        if small and _fails(seed):
            found.append(seed)
    return found


def restricted(model: TaskModel, keep: set[str]) -> TaskModel:
    """The model with only the constraints named in ``keep`` (a subset's own model)."""
    graph = model.graph  # a copy already
    for name, node in graph.nodes(data=True):
        if "unary" in node:
            node["unary"] = {a: e for a, e in node["unary"].items() if f"unary:{name}:{a}" in keep}
    graph.remove_edges_from([(u, v, k) for u, v, k in graph.edges(keys=True) if k not in keep])
    return TaskModel(graph)
