"""A second scripted teacher, written from the task descriptions alone.

The project's scripted demonstrator and its generalization benchmark share their authors'
assumptions with the learning code. This teacher was written without reading either, nor
the learning code: only the file formats (docs/formats.md) and the public API (docs/api.md).
It has its own conventions, on purpose different from the project's:

- metres, the table top at z = 0; toys and fruits stand with a tilt of up to 2 degrees
  about a random horizontal axis and any yaw; areas, plates and boxes lie flat, any yaw;
- the hand points down: its orientation is a half turn about the y axis followed by the
  yaw of the object it grasps (the hand turns with the object it carries); it grasps an
  object at a height above the object's centre drawn per demonstration from 0.5-2 cm;
- "next to" is a gap of 1 cm between faces (fruits in a box, a fruit put beside the
  plate's fruit, sorted toys side by side); unrelated objects stand 4-8 cm apart (the gap
  between neighbouring world-aligned footprints);
- sizes come from a grid (3-7 cm), so equal sizes and repeated pairs happen; colours are
  uniform over seven names, a fruit's over its kind's palette;
- the noise at each level (position sigma, every object and the hand in every keyframe)
  is its own independent draw, not one pattern scaled;
- object ids are shuffled numbers, so their order says nothing about roles;
- stacking and the increasing tower write ``held``; sorting and serving leave it to be
  derived from the gripper.

Two teachers: ``random`` draws every attribute the task leaves free independently in each
demonstration (so values repeat by chance), ``constant`` shows the same objects (the same
colours, sizes, kinds and distractors) in every demonstration, only laid out anew.

The intent of each task is written once more, as predicates over a scene document
(``intended``), and checked by brute force over every assignment of objects to roles. The
scorer learns with the default ``LearningConfig`` through the public API only and compares
the groupings of ``kfsem_csp.enumerate_groupings``, read as role tuples (the objects the
keyframe targets refer to, in keyframe order), with the brute force's set.

    python benchmarks/heldout_teacher.py --seeds 20 --scenes 20 --jobs 2
    python benchmarks/heldout_teacher.py --quick

It prints the machine and one table row per task, teacher, noise level and number of
demonstrations; it asserts nothing.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from multiprocessing import Pool
from typing import Any

import numpy as np

import kfsem_csp as kf

# --- conventions --------------------------------------------------------------------------

SIZES = (0.03, 0.04, 0.05, 0.06, 0.07)
COLOURS = ("red", "green", "blue", "yellow", "purple", "orange", "white")
TOY_SHAPES = ("cube", "cylinder", "prism")
TOY_INSTANCES = ("wooden", "plastic", "foam")
FRUIT_PALETTES = {
    "apple": ("red", "green", "yellow"),
    "pear": ("green", "yellow"),
    "lemon": ("yellow", "green"),
    "plum": ("purple", "red"),
    "orange": ("orange",),
}
FRUIT_SHAPES = {"apple": "round", "pear": "ovoid", "lemon": "ovoid", "plum": "round", "orange": "round"}
BOX_COLOURS = ("light-brown", "dark-brown", "white")
AREA_LENGTHS = (0.24, 0.27, 0.30, 0.33)
AREA_WIDTH = 0.12
AREA_THICKNESS = 0.004
PLATE_SIZES = (0.20, 0.22, 0.24, 0.26)
PLATE_HEIGHT = 0.02
BOX_LENGTHS = (0.26, 0.29, 0.32, 0.35)
BOX_WIDTH = 0.13
BOX_HEIGHT = 0.08
BOX_FLOOR = 0.005
NEXT_GAP = 0.01
APART = (0.04, 0.08)
TILT = math.radians(2.0)
GRASP_HEIGHT = (0.005, 0.02)
HOME = (0.35, 0.0, 0.40)
ROW_LENGTH = 0.9
SIZE_STEP = 0.01
SIZE_TOLERANCE = 1e-4
# Whether an object rests on or in another is read from centres and extents; scene poses
# are exact (a tilt turns an object about its centre), so 3 mm only keeps rounding out.
REST_TOLERANCE = 0.003
NEGATIVE_ATTEMPTS = 20

ATTRIBUTES = {"category": "discrete", "instance": "discrete", "color": "discrete",
              "shape": "discrete", "size": "continuous"}
TASKS = ("stacking", "sorting", "serving", "increasing_tower")
TEACHERS = ("random", "constant")
NOISE_MM = (0.0, 1.0, 5.0, 10.0)
DEMO_COUNTS = (2, 3, 5, 8)
ROLES = {
    "stacking": ("cube", "cylinder"),
    "sorting": ("largest", "area", "middle", "area", "smallest", "area"),
    "serving": ("fruit", "plate"),
    "increasing_tower": ("middle", "largest", "smallest", "middle"),
}
# The tasks whose demonstrations write `held` on every object; the others leave the grasp
# to be derived from the gripper (docs/formats.md, "Grasp state").
WRITES_HELD = {"stacking": True, "sorting": False, "serving": False, "increasing_tower": True}

# Streams of the random generator, so that one setting never shifts another's draws.
_STREAM_DEMOS, _STREAM_CONSTANT, _STREAM_NOISE, _STREAM_SCENE = 1, 2, 3, 4


def _rng(*key: int) -> np.random.Generator:
    return np.random.default_rng(list(key))


# --- objects and poses --------------------------------------------------------------------

Quaternion = tuple[float, float, float, float]
Vector = tuple[float, float, float]


@dataclass(frozen=True)
class Spec:
    """What an object is: its attributes, from which its extent follows."""

    category: str
    instance: str
    color: str
    shape: str
    size: float

    @property
    def extent(self) -> Vector:
        s = self.size
        if self.category == "area":
            return (s, AREA_WIDTH, AREA_THICKNESS)
        if self.category == "tableware":
            return (s, s, PLATE_HEIGHT)
        if self.category == "container":
            return (s, BOX_WIDTH, BOX_HEIGHT)
        if self.shape == "prism":
            return (s, 0.8 * s, 0.8 * s)
        if self.shape == "ovoid":
            return (0.8 * s, 0.8 * s, s)
        if self.shape == "round":
            return (s, s, 0.9 * s)
        return (s, s, s)

    @property
    def kind(self) -> tuple[str, str]:
        return (self.instance, self.color)


@dataclass(frozen=True)
class Body:
    """One object at one moment: what it is and where it stands."""

    id: str
    spec: Spec
    position: Vector
    yaw: float
    tilt: Quaternion

    @property
    def orientation(self) -> Quaternion:
        return quat_mul(yaw_quat(self.yaw), self.tilt)


def quat_mul(a: Quaternion, b: Quaternion) -> Quaternion:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def yaw_quat(yaw: float) -> Quaternion:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def rotation_matrix(q: Sequence[float]) -> np.ndarray:
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


# The hand points down: a half turn about y, then the grasped object's yaw.
_HAND_DOWN: Quaternion = (0.0, 1.0, 0.0, 0.0)


def hand_orientation(yaw: float) -> Quaternion:
    return quat_mul(yaw_quat(yaw), _HAND_DOWN)


def draw_tilt(rng: np.random.Generator) -> Quaternion:
    axis = rng.uniform(0.0, 2 * math.pi)
    angle = rng.uniform(0.0, TILT)
    s = math.sin(angle / 2)
    return (math.cos(axis) * s, math.sin(axis) * s, 0.0, math.cos(angle / 2))


def resting_tilt(rng: np.random.Generator, spec: Spec) -> Quaternion:
    """Toys and fruits stand slightly tilted; areas, plates and boxes lie flat."""
    return draw_tilt(rng) if spec.category in ("toy", "fruit") else (0.0, 0.0, 0.0, 1.0)


def half_footprint(spec: Spec, orientation: Quaternion) -> tuple[float, float]:
    """Half the world-aligned footprint of an object's box, tilt included."""
    hx, hy, _ = np.abs(rotation_matrix(orientation)) @ (np.array(spec.extent) / 2)
    return float(hx), float(hy)


def support_height(spec: Spec) -> float:
    """Where an object put on or in this one has its bottom."""
    if spec.category == "container":
        return BOX_FLOOR
    return spec.extent[2]


# --- attribute draws ----------------------------------------------------------------------


def _pick(rng: np.random.Generator, values: Sequence[Any]) -> Any:
    return values[int(rng.integers(len(values)))]


def toy(rng: np.random.Generator, shape: str | None = None, color: str | None = None,
        size: float | None = None) -> Spec:
    return Spec("toy", _pick(rng, TOY_INSTANCES), color or _pick(rng, COLOURS),
                shape or _pick(rng, TOY_SHAPES), size if size is not None else _pick(rng, SIZES))


def fruit(rng: np.random.Generator, kind: tuple[str, str] | None = None,
          size: float | None = None) -> Spec:
    if kind is None:
        instance = _pick(rng, sorted(FRUIT_PALETTES))
        kind = (instance, _pick(rng, FRUIT_PALETTES[instance]))
    return Spec("fruit", kind[0], kind[1], FRUIT_SHAPES[kind[0]],
                size if size is not None else _pick(rng, SIZES))


def other_kind(rng: np.random.Generator, kind: tuple[str, str]) -> tuple[str, str]:
    """A fruit kind other than kind, half the time of the same instance if it has colours."""
    same_instance = [c for c in FRUIT_PALETTES[kind[0]] if c != kind[1]]
    if same_instance and rng.random() < 0.5:
        return (kind[0], _pick(rng, same_instance))
    while True:
        candidate = fruit(rng).kind
        if candidate != kind:
            return candidate


def area(rng: np.random.Generator, color: str) -> Spec:
    return Spec("area", "table_area", color, "rectangle", _pick(rng, AREA_LENGTHS))


def plate(rng: np.random.Generator, color: str) -> Spec:
    return Spec("tableware", "plate", color, "round", _pick(rng, PLATE_SIZES))


def box(rng: np.random.Generator, color: str) -> Spec:
    return Spec("container", "box", color, "box", _pick(rng, BOX_LENGTHS))


def not_(rng: np.random.Generator, values: Sequence[str], excluded: str) -> str:
    return str(_pick(rng, [v for v in values if v != excluded]))


# --- layout -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cluster:
    """An object standing on the table with what lies on or in it, at offsets in its frame.

    ``contents`` are (name, spec, local x, local y); ``name`` lets a task find the body.
    """

    name: str
    spec: Spec
    contents: tuple[tuple[str, Spec, float, float], ...] = ()


def row_offsets(sizes: Sequence[float]) -> list[float]:
    """Centres along a line of objects 1 cm apart, the line centred on 0."""
    total = sum(sizes) + NEXT_GAP * (len(sizes) - 1)
    offsets, edge = [], -total / 2
    for size in sizes:
        offsets.append(edge + size / 2)
        edge += size + NEXT_GAP
    return offsets


def in_box(name: str, spec: Spec, fruits: Sequence[tuple[str, Spec]]) -> Cluster:
    offsets = row_offsets([f.extent[0] for _, f in fruits])
    return Cluster(name, spec, tuple((n, f, x, 0.0) for (n, f), x in zip(fruits, offsets)))


def plate_pair(sizes: tuple[float, float], direction: float) -> tuple[np.ndarray, np.ndarray]:
    """Local centres of the plate's fruit and of the one to be put 1 cm beside it."""
    first, second = row_offsets(sizes)
    axis = np.array([math.cos(direction), math.sin(direction)])
    return first * axis, second * axis


def lay_out(rng: np.random.Generator, clusters: Sequence[Cluster],
            ids: Iterable[str]) -> tuple[dict[str, Body], dict[str, str]]:
    """Place clusters in rows on the table, 4-8 cm apart; returns bodies and name -> id.

    Neighbours in a row are 4-8 cm apart, and so are the rows; a row of one cluster would
    leave it farther than 8 cm from everything, so a last lone cluster joins the row before.
    """
    poses = []
    for index in rng.permutation(len(clusters)):
        cluster = clusters[int(index)]
        poses.append((float(rng.uniform(-math.pi, math.pi)), resting_tilt(rng, cluster.spec), cluster))
    halves = [half_footprint(c.spec, quat_mul(yaw_quat(yaw), tilt)) for yaw, tilt, c in poses]
    rows: list[list[int]] = [[]]
    length = 0.0
    for k, (_, hy) in enumerate(halves):
        if rows[-1] and length + 2 * hy > ROW_LENGTH:
            rows.append([])
            length = 0.0
        rows[-1].append(k)
        length += 2 * hy + APART[1]
    if len(rows) > 1 and len(rows[-1]) == 1:
        lone = rows.pop()
        rows[-1] += lone
    id_iter = iter(ids)
    bodies: dict[str, Body] = {}
    names: dict[str, str] = {}
    row_x = 0.25
    for members in rows:
        cursor = -0.45
        for k in members:
            yaw, tilt, cluster = poses[k]
            hx, hy = halves[k]
            centre = np.array([row_x + hx, cursor + hy])
            cursor += 2 * hy + float(rng.uniform(*APART))
            base_id = next(id_iter)
            position = (float(centre[0]), float(centre[1]), cluster.spec.extent[2] / 2)
            bodies[base_id] = Body(base_id, cluster.spec, position, yaw, tilt)
            names[cluster.name] = base_id
            for name, body in _contents(rng, cluster, centre, yaw, id_iter):
                bodies[body.id] = body
                names[name] = body.id
        row_x += 2 * max(halves[k][0] for k in members) + float(rng.uniform(*APART))
    return bodies, names


def _contents(rng: np.random.Generator, cluster: Cluster, centre: np.ndarray, yaw: float,
              ids: Iterator[str]) -> list[tuple[str, Body]]:
    """The bodies lying on or in a cluster's base, turned with it (give or take 3 degrees)."""
    rotation = rotation_matrix(yaw_quat(yaw))[:2, :2]
    floor = support_height(cluster.spec)
    placed = []
    for name, spec, lx, ly in cluster.contents:
        xy = centre + rotation @ np.array([lx, ly])
        tilt = resting_tilt(rng, spec)
        body = Body(next(ids), spec, (float(xy[0]), float(xy[1]), floor + spec.extent[2] / 2),
                    yaw + float(rng.uniform(-0.05, 0.05)), tilt)
        placed.append((name, body))
    return placed


def shuffled_ids(rng: np.random.Generator, count: int) -> list[str]:
    return [f"ob{k + 1}" for k in rng.permutation(count)]


def object_count(clusters: Sequence[Cluster]) -> int:
    return sum(1 + len(c.contents) for c in clusters)


# --- performing a demonstration -----------------------------------------------------------


@dataclass(frozen=True)
class Keyframe:
    hand: Vector
    hand_orientation: Quaternion
    gripper: str
    held: str | None
    bodies: tuple[Body, ...]


Placement = Callable[[dict[str, Body]], tuple[Vector, float]]


def perform(rng: np.random.Generator, bodies: dict[str, Body],
            plan: Sequence[tuple[str, Placement]]) -> list[Keyframe]:
    """The keyframes of picking and placing, in order; pre-grasps and a retreat included."""
    height = float(rng.uniform(*GRASP_HEIGHT))
    world = dict(bodies)
    frames = [Keyframe(HOME, hand_orientation(0.0), "open", None, tuple(world.values()))]

    def record(hand: Vector, yaw: float, gripper: str, held: str | None) -> None:
        frames.append(Keyframe(hand, hand_orientation(yaw), gripper, held, tuple(world.values())))

    for object_id, place in plan:
        body = world[object_id]
        x, y, z = body.position
        if rng.random() < 0.5:
            record((x, y, z + height + 0.08), body.yaw, "open", None)
        record((x, y, z + height), body.yaw, "closed", object_id)
        (tx, ty, tz), target_yaw = place(world)
        lifted = ((x + tx) / 2, (y + ty) / 2, max(z, tz) + 0.10)
        world[object_id] = replace(body, position=lifted)
        record((lifted[0], lifted[1], lifted[2] + height), body.yaw, "closed", object_id)
        world[object_id] = replace(body, position=(tx, ty, tz), yaw=target_yaw, tilt=draw_tilt(rng))
        record((tx, ty, tz + height), target_yaw, "open", None)
    last = frames[-1]
    record((last.hand[0], last.hand[1], last.hand[2] + 0.10), 0.0, "open", None)
    return frames


def on_top(rng: np.random.Generator, mover: str, support: str, jitter: float = 0.003) -> Placement:
    """Put mover centred (within a few mm) on support, as it stands then."""

    def place(world: dict[str, Body]) -> tuple[Vector, float]:
        base = world[support]
        dx, dy = rng.uniform(-jitter, jitter, size=2)
        top = base.position[2] + base.spec.extent[2] / 2
        return ((base.position[0] + float(dx), base.position[1] + float(dy),
                 top + world[mover].spec.extent[2] / 2), float(rng.uniform(-math.pi, math.pi)))

    return place


def at_local(base_id: str, mover: str, local: np.ndarray) -> Placement:
    """Put mover at a point of base's frame, resting on (or in) base."""

    def place(world: dict[str, Body]) -> tuple[Vector, float]:
        base = world[base_id]
        xy = np.array(base.position[:2]) + rotation_matrix(yaw_quat(base.yaw))[:2, :2] @ local
        bottom = base.position[2] - base.spec.extent[2] / 2 + support_height(base.spec)
        return ((float(xy[0]), float(xy[1]), bottom + world[mover].spec.extent[2] / 2), base.yaw)

    return place


# --- the tasks ----------------------------------------------------------------------------
#
# A task draws its nuisance (what the intent leaves free, distractors included) in one
# function, called once per demonstration by the random teacher and once per seed by the
# constant one; its roles are the clusters the intent uses, its plan the pick-and-place
# steps, and its scene builder adds near misses and fillers to planted roles (positive) or
# to none (negative).

Nuisance = dict[str, Any]
Plan = list[tuple[str, Placement]]


@dataclass(frozen=True)
class Task:
    nuisance: Callable[[np.random.Generator], Nuisance]
    roles: Callable[[Nuisance], list[Cluster]]
    plan: Callable[[np.random.Generator, Nuisance, dict[str, str]], Plan]
    scene: Callable[[np.random.Generator, Nuisance | None, int], list[Cluster]]


def loose(name: str, specs: Sequence[Spec]) -> list[Cluster]:
    return [Cluster(f"{name}{k}", s) for k, s in enumerate(specs)]


def stacking_nuisance(rng: np.random.Generator) -> Nuisance:
    colour = _pick(rng, COLOURS)
    return {"cube": toy(rng, "cube", colour), "cylinder": toy(rng, "cylinder", colour),
            "others": loose("other", [toy(rng) for _ in range(int(rng.integers(2, 6)))])}


def stacking_roles(nu: Nuisance) -> list[Cluster]:
    return [Cluster("cube", nu["cube"]), Cluster("cylinder", nu["cylinder"])]


def stacking_plan(rng: np.random.Generator, nu: Nuisance, ids: dict[str, str]) -> Plan:
    return [(ids["cube"], on_top(rng, ids["cube"], ids["cylinder"]))]


def stacking_scene(rng: np.random.Generator, nu: Nuisance | None, size: int) -> list[Cluster]:
    clusters = stacking_roles(nu) if nu else []
    # Near misses: a cube and a cylinder of different colours, a prism of the cylinder's.
    a, b = (str(c) for c in rng.choice(COLOURS, size=2, replace=False))
    clusters += [Cluster("miss-cube", toy(rng, "cube", a)), Cluster("miss-cylinder", toy(rng, "cylinder", b)),
                 Cluster("miss-prism", toy(rng, "prism", b))]
    colours = {"cube": {a}, "cylinder": {b}}
    while object_count(clusters) < size:
        spec = toy(rng)
        partner = {"cube": "cylinder", "cylinder": "cube"}.get(spec.shape)
        if nu is None and partner and spec.color in colours[partner]:
            continue
        colours.setdefault(spec.shape, set()).add(spec.color)
        clusters.append(Cluster(f"toy{len(clusters)}", spec))
    return clusters


SORTED = ("largest", "middle", "smallest")


def sorting_nuisance(rng: np.random.Generator) -> Nuisance:
    shape = _pick(rng, TOY_SHAPES)
    largest = _pick(rng, SIZES[2:])
    others = [area(rng, not_(rng, COLOURS, "red")) for _ in range(int(rng.integers(0, 2)))]
    others += [toy(rng) for _ in range(int(rng.integers(1, 4)))]
    return {"area": area(rng, "red"), "others": loose("other", others),
            "toys": [toy(rng, shape, size=round(largest - k * SIZE_STEP, 2)) for k in range(3)]}


def sorting_roles(nu: Nuisance) -> list[Cluster]:
    return [Cluster("area", nu["area"])] + [Cluster(n, s) for n, s in zip(SORTED, nu["toys"])]


def sorting_plan(rng: np.random.Generator, nu: Nuisance, ids: dict[str, str]) -> Plan:
    slots = row_offsets([s.extent[0] for s in nu["toys"]])
    return [(ids[name], leftwards(ids["area"], ids[name], slot)) for name, slot in zip(SORTED, slots)]


def leftwards(area_id: str, mover: str, slot: float) -> Placement:
    """A slot along the area's long axis, the axis pointed to the left (+y) whatever its yaw."""

    def place(world: dict[str, Body]) -> tuple[Vector, float]:
        sign = 1.0 if math.sin(world[area_id].yaw) >= 0 else -1.0
        return at_local(area_id, mover, np.array([sign * slot, 0.0]))(world)

    return place


def sorting_scene(rng: np.random.Generator, nu: Nuisance | None, size: int) -> list[Cluster]:
    clusters = sorting_roles(nu) if nu else []
    clusters.append(Cluster("other-area", area(rng, not_(rng, COLOURS, "red"))))
    # A negative scene lacks a red area half the time; else it has no chain of 1 cm steps.
    has_red = nu is not None or rng.random() < 0.5
    if nu is None and has_red:
        clusters.append(Cluster("area", area(rng, "red")))
    clusters.append(Cluster("red-toy", toy(rng, color="red")))
    shape = _pick(rng, TOY_SHAPES)
    # Near misses: a chain stepping by 2 cm; a 1 cm chain whose smallest has another shape.
    clusters += loose("wide", [toy(rng, shape, size=s) for s in (0.07, 0.05, 0.03)])
    odd = not_(rng, TOY_SHAPES, shape)
    clusters += loose("mixed", [toy(rng, shape, size=0.06), toy(rng, shape, size=0.05),
                                toy(rng, odd, size=0.04)])
    while object_count(clusters) < size:
        clusters.append(Cluster(f"toy{len(clusters)}", toy(rng)))
    return clusters


def serving_nuisance(rng: np.random.Generator) -> Nuisance:
    kind = fruit(rng).kind
    mates = [fruit(rng, kind)] + [fruit(rng) for _ in range(int(rng.integers(0, 2)))]
    others: list[Cluster] = []
    for k in range(int(rng.integers(1, 3))):
        choice = int(rng.integers(3))
        if choice == 0:
            others.append(Cluster(f"loose{k}", fruit(rng)))
        elif choice == 1:
            others.append(Cluster(f"plate{k}", plate(rng, not_(rng, COLOURS, "green")),
                                  ((f"plate{k}-fruit", fruit(rng), 0.0, 0.0),)))
        else:
            others.append(in_box(f"box{k}", box(rng, not_(rng, BOX_COLOURS, "light-brown")),
                                 [(f"box{k}-fruit", fruit(rng))]))
    return {"plate": plate(rng, "green"), "served": fruit(rng, kind), "picked": fruit(rng),
            "mates": mates, "position": int(rng.integers(len(mates) + 1)), "box": box(rng, "light-brown"),
            "direction": float(rng.uniform(-math.pi, math.pi)), "others": others}


def serving_places(nu: Nuisance) -> tuple[np.ndarray, np.ndarray]:
    """Where the plate's fruit lies and where the picked one goes, in the plate's frame."""
    return plate_pair((nu["served"].extent[0], nu["picked"].extent[0]), nu["direction"])


def serving_roles(nu: Nuisance) -> list[Cluster]:
    row: list[tuple[str, Spec]] = [(f"mate{k}", s) for k, s in enumerate(nu["mates"])]
    row.insert(nu["position"], ("picked", nu["picked"]))
    (x, y), _ = serving_places(nu)
    return [Cluster("plate", nu["plate"], (("served", nu["served"], float(x), float(y)),)),
            in_box("box", nu["box"], row)]


def serving_plan(rng: np.random.Generator, nu: Nuisance, ids: dict[str, str]) -> Plan:
    return [(ids["picked"], at_local(ids["plate"], ids["picked"], serving_places(nu)[1]))]


def serving_scene(rng: np.random.Generator, nu: Nuisance | None, size: int) -> list[Cluster]:
    if nu:
        kind = nu["served"].kind
        clusters = serving_roles(nu)
    else:
        kind = fruit(rng).kind
        clusters = [Cluster("plate", plate(rng, "green"), (("served", fruit(rng, kind), -0.04, 0.0),)),
                    in_box("box", box(rng, "light-brown"), [("near", fruit(rng, other_kind(rng, kind))),
                                                           ("picked", fruit(rng, other_kind(rng, kind)))])]
    # Near misses, two or three of: the plate's kind loose on the table, or in a box of
    # another colour; an empty green plate; a plate of another colour holding a fruit.
    misses = [
        Cluster("loose", fruit(rng, kind)),
        in_box("dark", box(rng, not_(rng, BOX_COLOURS, "light-brown")),
               [("dark-mate", fruit(rng, kind)), ("dark-other", fruit(rng))]),
        Cluster("empty", plate(rng, "green")),
        Cluster("other", plate(rng, not_(rng, COLOURS, "green")), (("other-fruit", fruit(rng), 0.0, 0.0),)),
    ]
    for index in rng.permutation(len(misses))[: int(rng.integers(2, 4))]:
        clusters.append(misses[int(index)])
    while object_count(clusters) < size:
        clusters.append(Cluster(f"fruit{len(clusters)}", fruit(rng, other_kind(rng, kind))))
    return clusters


def tower_nuisance(rng: np.random.Generator) -> Nuisance:
    sizes = sorted(float(s) for s in rng.choice(SIZES, size=3, replace=False))
    return {"cubes": [toy(rng, "cube", size=s) for s in sizes],
            "others": loose("other", [toy(rng) for _ in range(int(rng.integers(1, 5)))])}


def tower_roles(nu: Nuisance) -> list[Cluster]:
    return [Cluster(n, s) for n, s in zip(("smallest", "middle", "largest"), nu["cubes"])]


def tower_plan(rng: np.random.Generator, nu: Nuisance, ids: dict[str, str]) -> Plan:
    return [(ids["middle"], on_top(rng, ids["middle"], ids["largest"])),
            (ids["smallest"], on_top(rng, ids["smallest"], ids["middle"]))]


def tower_scene(rng: np.random.Generator, nu: Nuisance | None, size: int) -> list[Cluster]:
    clusters = tower_roles(nu) if nu else []
    allowed = list(SIZES)
    if nu is None:
        # Cubes of two sizes only, so equal sizes repeat.
        allowed = [float(s) for s in rng.choice(SIZES, size=2, replace=False)]
        clusters += loose("cube", [toy(rng, "cube", size=allowed[k % 2]) for k in range(3)])
    # Near misses: three distinct sizes in other shapes.
    clusters += loose("shape", [toy(rng, not_(rng, TOY_SHAPES, "cube"), size=float(s))
                                for s in rng.choice(SIZES, size=3, replace=False)])
    while object_count(clusters) < size:
        spec = toy(rng)
        if spec.shape != "cube" or spec.size in allowed:
            clusters.append(Cluster(f"toy{len(clusters)}", spec))
    return clusters


TASK = {
    "stacking": Task(stacking_nuisance, stacking_roles, stacking_plan, stacking_scene),
    "sorting": Task(sorting_nuisance, sorting_roles, sorting_plan, sorting_scene),
    "serving": Task(serving_nuisance, serving_roles, serving_plan, serving_scene),
    "increasing_tower": Task(tower_nuisance, tower_roles, tower_plan, tower_scene),
}


def constant_nuisance(task: str, seed: int) -> Nuisance:
    """What the constant teacher shows in every demonstration of one seed."""
    return TASK[task].nuisance(_rng(seed, TASKS.index(task), _STREAM_CONSTANT))


def clean_demonstrations(task: str, teacher: str, seed: int, count: int) -> list[list[Keyframe]]:
    """The noise-free demonstrations; a prefix of a longer set, so 2 are the first of 8."""
    spec = TASK[task]
    demos = []
    for k in range(count):
        rng = _rng(seed, TASKS.index(task), TEACHERS.index(teacher), _STREAM_DEMOS, k)
        nu = constant_nuisance(task, seed) if teacher == "constant" else spec.nuisance(rng)
        clusters = spec.roles(nu) + nu["others"]
        bodies, names = lay_out(rng, clusters, shuffled_ids(rng, object_count(clusters)))
        demos.append(perform(rng, bodies, spec.plan(rng, nu, names)))
    return demos


# --- documents ----------------------------------------------------------------------------


def pose_dict(position: Sequence[float], orientation: Sequence[float]) -> dict[str, Any]:
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in orientation)
    return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def object_dict(body: Body, position: Sequence[float], held: bool | None) -> dict[str, Any]:
    spec = body.spec
    ex, ey, ez = spec.extent
    record: dict[str, Any] = {
        "id": body.id, "pose": pose_dict(position, body.orientation),
        "extent": {"x": ex, "y": ey, "z": ez},
        "attributes": {"category": spec.category, "instance": spec.instance, "color": spec.color,
                       "shape": spec.shape, "size": spec.size},
    }
    if held is not None:
        record["held"] = held
    return record


def demonstrations_document(task: str, teacher: str, seed: int, count: int,
                            noise_mm: float) -> dict[str, Any]:
    """A ``kfsem.demonstrations/1`` document; noise drawn afresh for each level."""
    sigma = noise_mm / 1000.0
    level_code = int(round(noise_mm * 1000))
    noise = _rng(seed, TASKS.index(task), TEACHERS.index(teacher), _STREAM_NOISE, level_code)
    demos = []
    for k, frames in enumerate(clean_demonstrations(task, teacher, seed, count)):
        keyframes = []
        for frame in frames:
            objects = []
            for body in frame.bodies:
                position = np.array(body.position) + noise.normal(0.0, sigma, 3)
                held = (body.id == frame.held) if WRITES_HELD[task] else None
                objects.append(object_dict(body, position, held))
            hand = np.array(frame.hand) + noise.normal(0.0, sigma, 3)
            keyframes.append({"end_effector": pose_dict(hand, frame.hand_orientation),
                              "gripper": frame.gripper, "objects": objects})
        demos.append({"name": f"{teacher} {k + 1}", "keyframes": keyframes})
    return {"format": "kfsem.demonstrations/1", "frame": "world", "attributes": dict(ATTRIBUTES),
            "demonstrations": demos}


def scene_document(bodies: Iterable[Body]) -> dict[str, Any]:
    return {"format": "kfsem.scene/1", "frame": "world",
            "objects": [object_dict(b, b.position, None) for b in bodies]}


# --- the intent, by brute force over a scene document -------------------------------------


@dataclass(frozen=True)
class Thing:
    """An object of a scene document, as the intent predicates read it."""

    id: str
    attributes: dict[str, Any]
    centre: np.ndarray
    rotation: np.ndarray
    extent: np.ndarray

    def is_(self, **values: Any) -> bool:
        return all(self.attributes.get(k) == v for k, v in values.items())

    @property
    def bottom(self) -> float:
        return float(self.centre[2] - self.extent[2] / 2)

    @property
    def size(self) -> float:
        return float(self.attributes["size"])

    @property
    def kind(self) -> tuple[Any, Any]:
        return (self.attributes.get("instance"), self.attributes.get("color"))


def things(scene: dict[str, Any]) -> list[Thing]:
    found = []
    for record in scene["objects"]:
        position = record["pose"]["position"]
        orientation = record["pose"]["orientation"]
        extent = record["extent"]
        found.append(Thing(str(record["id"]), dict(record.get("attributes", {})),
                           np.array([position[a] for a in "xyz"], dtype=float),
                           rotation_matrix([orientation[a] for a in "xyzw"]),
                           np.array([extent[a] for a in "xyz"], dtype=float)))
    return found


def rests_on_or_in(item: Thing, holder: Thing) -> bool:
    """item stands on holder's top, or on its floor when holder is a box."""
    local = holder.rotation.T @ (item.centre - holder.centre)
    if np.any(np.abs(local[:2]) > holder.extent[:2] / 2):
        return False
    holder_bottom = holder.bottom
    top = holder_bottom + holder.extent[2]
    floor = holder_bottom + BOX_FLOOR
    return (abs(item.bottom - top) <= REST_TOLERANCE
            or (holder.is_(category="container") and abs(item.bottom - floor) <= REST_TOLERANCE))


def _steps_down(larger: Thing, smaller: Thing) -> bool:
    return abs(larger.size - smaller.size - SIZE_STEP) <= SIZE_TOLERANCE


def intended(task: str, scene: dict[str, Any]) -> set[tuple[str, ...]]:
    """Every assignment of scene objects to the task's roles that meets the intent."""
    objects = things(scene)
    toys = [t for t in objects if t.is_(category="toy")]
    found: set[tuple[str, ...]] = set()
    if task == "stacking":
        for cube, cylinder in itertools.permutations(toys, 2):
            if (cube.is_(shape="cube") and cylinder.is_(shape="cylinder")
                    and cube.attributes.get("color") == cylinder.attributes.get("color")):
                found.add((cube.id, cylinder.id))
    elif task == "sorting":
        areas = [t for t in objects if t.is_(category="area", color="red")]
        for large, middle, small in itertools.permutations(toys, 3):
            shapes = {t.attributes.get("shape") for t in (large, middle, small)}
            if len(shapes) == 1 and _steps_down(large, middle) and _steps_down(middle, small):
                found.update((large.id, a.id, middle.id, a.id, small.id, a.id) for a in areas)
    elif task == "serving":
        fruits = [t for t in objects if t.is_(category="fruit")]
        plates = [t for t in objects if t.is_(category="tableware", instance="plate", color="green")]
        boxes = [t for t in objects if t.is_(category="container", instance="box", color="light-brown")]
        for dish in plates:
            kinds = {q.kind for q in fruits if rests_on_or_in(q, dish)}
            for picked, container in itertools.product(fruits, boxes):
                if rests_on_or_in(picked, container) and any(
                        mate.id != picked.id and mate.kind in kinds and rests_on_or_in(mate, container)
                        for mate in fruits):
                    found.add((picked.id, dish.id))
    elif task == "increasing_tower":
        cubes = [t for t in toys if t.is_(shape="cube")]
        for middle, large, small in itertools.permutations(cubes, 3):
            if small.size + SIZE_TOLERANCE < middle.size < large.size - SIZE_TOLERANCE:
                found.add((middle.id, large.id, small.id, middle.id))
    else:
        raise ValueError(f"unknown task {task!r}; choose from {', '.join(TASKS)}")
    return found


# --- test scenes --------------------------------------------------------------------------


def test_scenes(task: str, teacher: str, seed: int, count: int) -> list[dict[str, Any]]:
    """count scene documents of 5-15 objects, exact poses, every other one meant to be positive.

    A positive scene plants the task's roles as the teacher would show them: the constant
    teacher's own objects, or a fresh random draw. Negative scenes are the same for both.
    """
    scenes = []
    for k in range(count):
        rng = _rng(seed, TASKS.index(task), _STREAM_SCENE, k)
        planted: Nuisance | None = None
        if k % 2 == 0:
            planted = constant_nuisance(task, seed) if teacher == "constant" else TASK[task].nuisance(rng)
        # Random fillers can complete an intended grouping by chance: draw a meant-negative
        # scene again (a few times at most; the brute force has the last word anyway).
        for _ in range(NEGATIVE_ATTEMPTS):
            clusters = TASK[task].scene(rng, planted, int(rng.integers(5, 16)))
            bodies, _ = lay_out(rng, clusters, shuffled_ids(rng, object_count(clusters)))
            document = scene_document(bodies.values())
            if planted or not intended(task, document):
                break
        scenes.append(document)
    return scenes


# --- scoring ------------------------------------------------------------------------------


def model_groupings(model: Any, scene: Any) -> tuple[set[tuple[str, ...]], bool]:
    """The model's groupings as role tuples, and whether the enumeration was complete."""
    groupings = kf.enumerate_groupings(model, scene)
    found = set()
    for solution in groupings:
        targets = solution.to_dict()["targets"]
        found.add(tuple(t["reference"] for t in targets if t["reference"] is not None))
    return found, bool(groupings.complete)


@dataclass(frozen=True)
class Tally:
    """Counts of one setting (task, teacher, noise, demonstrations) over seeds and scenes."""

    scenes: int = 0
    exact: int = 0
    proposed: int = 0
    intended: int = 0
    agreed: int = 0
    learn_errors: int = 0
    scene_errors: int = 0
    seed_exact: tuple[float, ...] = ()

    def __add__(self, other: Tally) -> Tally:
        return Tally(self.scenes + other.scenes, self.exact + other.exact, self.proposed + other.proposed,
                     self.intended + other.intended, self.agreed + other.agreed,
                     self.learn_errors + other.learn_errors, self.scene_errors + other.scene_errors,
                     self.seed_exact + other.seed_exact)


def score_seed(task: str, teacher: str, seed: int, count: int, noise_mm: float,
               scenes: Sequence[tuple[Any, set[tuple[str, ...]]]]) -> Tally:
    document = demonstrations_document(task, teacher, seed, count, noise_mm)
    try:
        model = kf.learn(kf.demonstrations_from_dict(document))
    except kf.KfsemError:
        return Tally(learn_errors=1)
    tally = Tally()
    exact = 0
    for scene, want in scenes:
        try:
            got, complete = model_groupings(model, scene)
        except kf.KfsemError:
            tally += Tally(scenes=1, scene_errors=1, intended=len(want))
            continue
        hit = complete and got == want
        exact += hit
        tally += Tally(scenes=1, exact=int(hit), proposed=len(got), intended=len(want),
                       agreed=len(got & want), scene_errors=int(not complete))
    return tally + Tally(seed_exact=(exact / max(len(scenes), 1),))


Setting = tuple[str, str, float, int]


def score_unit(job: tuple[str, str, int, int, Sequence[float], Sequence[int]]) -> list[tuple[Setting, Tally]]:
    """One task, teacher and seed over every noise level and number of demonstrations."""
    task, teacher, seed, scene_count, noises, counts = job
    scenes = [(kf.scene_from_dict(doc), intended(task, doc))
              for doc in test_scenes(task, teacher, seed, scene_count)]
    return [((task, teacher, noise, count), score_seed(task, teacher, seed, count, noise, scenes))
            for noise in noises for count in counts]


def run(tasks: Sequence[str], teachers: Sequence[str], noises: Sequence[float], counts: Sequence[int],
        seeds: int, scene_count: int, jobs: int) -> dict[Setting, Tally]:
    units = [(task, teacher, seed, scene_count, tuple(noises), tuple(counts))
             for task in tasks for teacher in teachers for seed in range(seeds)]
    if jobs > 1:
        with Pool(jobs) as pool:
            parts = pool.map(score_unit, units, chunksize=1)
    else:
        parts = [score_unit(unit) for unit in units]
    totals: dict[Setting, Tally] = {}
    for part in parts:
        for setting, tally in part:
            totals[setting] = totals.get(setting, Tally()) + tally
    return totals


def percent(part: int, whole: int) -> float | None:
    return 100.0 * part / whole if whole else None


def row(setting: Setting, tally: Tally) -> dict[str, Any]:
    task, teacher, noise, count = setting
    spread = np.array(tally.seed_exact)
    error = float(100 * spread.std(ddof=1) / math.sqrt(len(spread))) if len(spread) > 1 else None
    return {"task": task, "teacher": teacher, "noise_mm": noise, "demonstrations": count,
            "scenes": tally.scenes, "scene_exact": percent(tally.exact, tally.scenes),
            "scene_exact_stderr": error,
            "precision": percent(tally.agreed, tally.proposed),
            "recall": percent(tally.agreed, tally.intended),
            "learn_errors": tally.learn_errors, "scene_errors": tally.scene_errors}


def machine() -> dict[str, Any]:
    return {"processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "platform": platform.platform(), "python": platform.python_version()}


def _figure(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def print_table(rows: Sequence[dict[str, Any]], seeds: int) -> None:
    print(f"{'task':<17}{'teacher':<9}{'noise':>6}{'demos':>6}{'exact %':>9}{'+-':>6}"
          f"{'prec %':>8}{'recall %':>9}{'learn err':>10}{'scene err':>10}")
    for r in rows:
        print(f"{r['task']:<17}{r['teacher']:<9}{r['noise_mm']:>6g}{r['demonstrations']:>6}"
              f"{_figure(r['scene_exact']):>9}{_figure(r['scene_exact_stderr']):>6}"
              f"{_figure(r['precision']):>8}{_figure(r['recall']):>9}"
              f"{r['learn_errors']:>6}/{seeds:<3}{r['scene_errors']:>10}")


def _listed(text: str, allowed: Sequence[str], what: str) -> list[str]:
    values = [v.strip() for v in text.split(",") if v.strip()]
    unknown = [v for v in values if v not in allowed]
    if unknown or not values:
        raise argparse.ArgumentTypeError(f"unknown {what} {', '.join(unknown) or '(none)'}; "
                                         f"choose from {', '.join(allowed)}")
    return values


def _numbers(text: str, kind: type, allowed: Sequence[Any]) -> list[Any]:
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from error
    unknown = [v for v in values if v not in allowed]
    if unknown or not values:
        raise argparse.ArgumentTypeError(f"{text!r}: choose from {', '.join(f'{a:g}' for a in allowed)}")
    return values


def parse(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per task and teacher (default: 10)")
    parser.add_argument("--scenes", type=int, default=20, help="test scenes per task and seed (default: 20)")
    parser.add_argument("--tasks", type=lambda t: _listed(t, TASKS, "task"), default=",".join(TASKS),
                        help="comma-separated tasks (default: %(default)s)")
    parser.add_argument("--teachers", type=lambda t: _listed(t, TEACHERS, "teacher"),
                        default=",".join(TEACHERS),
                        help="comma-separated teachers (default: %(default)s)")
    parser.add_argument("--noise", type=lambda t: _numbers(t, float, NOISE_MM), default="1,5,10",
                        help="position sigmas in mm, from 0, 1, 5, 10 (default: %(default)s)")
    parser.add_argument("--demos", type=lambda t: _numbers(t, int, DEMO_COUNTS), default="2,3,5,8",
                        help="numbers of demonstrations, from 2, 3, 5, 8 (default: %(default)s)")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="worker processes; the figures do not depend on it (default: %(default)s)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 2 seeds, 6 scenes, 3 demonstrations at 5 mm")
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of the table")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.scenes < 1 or args.jobs < 1:
        parser.error("--seeds, --scenes and --jobs must be at least 1")
    if args.quick:
        args.seeds, args.scenes, args.noise, args.demos = 2, 6, [5.0], [3]
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse(argv)
    started = time.perf_counter()
    totals = run(args.tasks, args.teachers, args.noise, args.demos, args.seeds, args.scenes, args.jobs)
    rows = [row(setting, totals[setting]) for setting in sorted(
        totals, key=lambda s: (TASKS.index(s[0]), TEACHERS.index(s[1]), s[2], s[3]))]
    elapsed = time.perf_counter() - started
    settings = {"seeds": args.seeds, "scenes": args.scenes, "jobs": args.jobs}
    if args.json:
        json.dump({"machine": machine(), "settings": settings, "seconds": round(elapsed, 1), "rows": rows},
                  sys.stdout, indent=1)
        print()
    else:
        info = machine()
        print(f"machine: {info['processor']}, {info['cpus']} CPUs, {info['platform']}, "
              f"Python {info['python']}")
        print(f"{args.seeds} seeds x {args.scenes} scenes per task and teacher; {elapsed:.0f} s "
              f"with {args.jobs} job(s)")
        print("roles in keyframe order: " + "; ".join(f"{t} ({', '.join(ROLES[t])})" for t in args.tasks))
        print_table(rows, args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
