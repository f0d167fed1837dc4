"""A scripted, seeded demonstrator: imperfect keyframe demonstrations and scored test scenes.

For each task of ``TASKS`` it writes N demonstrations (a ``kfsem.demonstrations/1`` dict) and
test scenes (``kfsem.scene/1`` dicts) in the documented file format (docs/formats.md), using
plain dicts and ``numpy.random.default_rng`` only. Every task has a written-down intent, a
hand-written **intent predicate** over a scene's objects (plain Python over the scene dict,
independent of kfsem's learned model) and a **brute-force scorer**: the intended groupings of
a scene are every assignment of distinct scene objects to the task's roles that satisfies
the predicate. ``shared_by_all`` lists the discrete values and equalities a run's
demonstrations all showed on the role objects (``Shared``); the intent narrowed by them is the
most a learner keeping the paper's discrete rule can find. docs/generalization.md describes
the tasks, the parameters and the scoring.

World conventions follow instances/generate.py: metres, table at z = 0, objects lie flat
(yaw only, before noise), the hand points down and grasps or releases 1 cm above the object's
centre, a held object travels with the hand, objects said to be "next to" each other are
1.5 cm apart and unrelated objects at least ``UNRELATED_GAP`` apart (distractors placed
"near" excepted). Demonstrations are noisy (``Settings``); test scenes are exact, because
they stand for what reproduction is asked to handle, not for a recording.

``Settings.teacher`` says who chooses the demonstrations' worlds. ``"random"`` (the default,
and what the benchmark's grid uses) draws every demonstration's world independently, so with
three demonstrations an attribute the intent leaves free (stacking's colour, a sorting toy's
shape) is often equal in all of them by chance, and the learner then fixes it. ``"varied"``
models a teacher who knows the intent and deliberately varies what does not matter, as the
paper's own demonstrations do: the worlds are drawn again (with fresh, labelled generators)
until each free attribute of each role object (``Task.free``: discrete ones, and the sizes of
the ordered tasks, where only the order or the steps matter) shows at least two values across
the demonstrations. Nuisance sizes stay random; test scenes never depend on the teacher.

    from scripted_demonstrator import TASKS, Settings, demonstrations, test_scenes
    doc = demonstrations("stacking", Settings(demonstrations=3, position_noise=0.005), seed=1)
    for scene, intended in test_scenes("stacking", Settings(), seed=1, count=20): ...
"""

from __future__ import annotations

import itertools
import math
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.transform import Rotation

DEMONSTRATIONS_FORMAT = "kfsem.demonstrations/1"
SCENE_FORMAT = "kfsem.scene/1"
SCHEMA = {"category": "discrete", "instance": "discrete", "color": "discrete",
          "shape": "discrete", "size": "continuous"}

PALETTE = ("red", "green", "blue", "yellow", "purple", "orange")
TOY_SHAPES = ("cube", "cylinder", "rectangle prism", "octagon", "cone")
GRASP_HEIGHT = 0.01      # the hand grasps and releases 1 cm above the object's centre
NEXT_GAP = 0.015         # the gap between two objects that are placed next to each other
UNRELATED_GAP = 0.09     # least gap between unrelated objects: far beyond next_to (0.05 m)
NEAR_GAPS = (0.01, 0.04)  # gap range of a distractor placed near a task object
TABLE_X, TABLE_Y = (0.15, 1.15), (-0.6, 0.6)
DECIMALS = 5
POINTING_DOWN = Rotation.from_euler("x", math.pi)
TEACHERS = ("random", "varied")
VARIED_ATTEMPTS = 1000   # draws of a run's demonstration worlds the varied teacher tries
LINE_RESIDUAL = 0.0005   # sizes this close to one line lie on it (ladder sizes: 0 or >= 2.9 mm off)
Attributes = dict[str, object]


@dataclass(frozen=True)
class Settings:
    """How imperfect the demonstrations are, and how much the world varies.

    ``position_noise`` (sigma, metres) and ``orientation_noise`` (sigma per axis of a random
    rotation vector, degrees) are drawn afresh for every recorded object and end-effector
    pose of every keyframe. ``distractors`` random objects join each demonstration, the first
    ``near_fraction`` of them 1-4 cm from a task object. ``variation`` in [0, 1] scales the
    nuisance attributes, those the intent does not mention (a stacking cube's size, a sorting
    toy's colour, the category of the red object; furniture never varies): sizes are
    nominal +- ``variation`` x 1 cm (fruit: x 0.5 cm), colours random with probability
    ``variation`` (else the task's nominal colour), in demonstrations and test scenes alike.
    ``sizes`` is the size ladder (metres) of the ordered tasks (sorting,
    increasing_tower); sorting needs consecutive steps of 0.01 m.

    ``teacher`` is ``"random"`` (every demonstration's world drawn independently: the default
    and the benchmark grid's) or ``"varied"``: a teacher who knows the intent and makes sure
    that, across the demonstrations, each attribute the intent leaves free shows at least two
    values on each role object (``Task.free``; serving also counts the plate's fruit), as the
    paper's demonstrations do. The worlds are redrawn until that holds (the first draw is the
    random teacher's, kept when it already varies). Nuisance sizes stay random, the noise and
    the hand's moves are the random teacher's, and test scenes do not depend on the teacher.
    It needs at least two demonstrations.
    """

    demonstrations: int = 3
    position_noise: float = 0.001
    orientation_noise: float = 0.0
    distractors: int = 0
    unimportant_keyframes: int = 0
    regrasp: bool = False
    near_fraction: float = 0.5
    variation: float = 0.5
    sizes: tuple[float, ...] = (0.03, 0.04, 0.05, 0.06, 0.07)
    teacher: str = "random"

    def __post_init__(self) -> None:
        if self.teacher not in TEACHERS:
            raise ValueError(f"teacher must be one of {', '.join(TEACHERS)}, not {self.teacher!r}")


def rng_for(seed: int, *labels: str) -> np.random.Generator:
    """A generator per (seed, purpose): crc32 is stable across runs, unlike hash()."""
    return np.random.default_rng([seed, *(zlib.crc32(label.encode()) for label in labels)])


# --------------------------------------------------------------------------- bodies and geometry

@dataclass
class Body:
    """One object's true state. ``id`` is given at the end, in a random order."""

    attributes: Attributes
    extent: tuple[float, float, float]
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    id: str = ""


def attrs(category: str, instance: str, color: str, shape: str, size: float) -> Attributes:
    return {"category": category, "instance": instance, "color": color, "shape": shape,
            "size": round(float(size), 4)}


def toy(color: str, shape: str, size: float) -> Body:
    height = 0.4 * size if shape == "torus" else size  # a torus is flat
    return Body(attrs("toy", "geometric", color, shape, size), (size, size, height))


def box_body(color: str, size: float = 0.21) -> Body:
    return Body(attrs("furniture", "box", color, "rectangle", size), (size, size * 5 / 7, 0.08))


FRUITS = {  # kind -> (instance, colour, shape, nominal size); a kind is (instance, colour)
    "lemon": ("lemon", "yellow", "sphere", 0.0475),
    "green apple": ("apple", "green", "sphere", 0.055),
    "red apple": ("apple", "red", "sphere", 0.0625),
    "orange": ("orange", "orange", "sphere", 0.06),
    "banana": ("banana", "yellow", "crescent", 0.07),
}


def fruit(kind: str, size: float) -> Body:
    instance, color, shape, _ = FRUITS[kind]
    extent = (size, 0.04, 0.04) if shape == "crescent" else (size, size, size)
    return Body(attrs("fruit", instance, color, shape, size), extent)


def half_extents(extent: Sequence[float], yaw: float) -> np.ndarray:
    """World-axis-aligned half-extents of a flat box yawed by ``yaw``."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return np.array([c * extent[0] + s * extent[1], s * extent[0] + c * extent[1], extent[2]]) / 2


def xy_gap(a_xy: np.ndarray, a_ext: Sequence[float], a_yaw: float,
           b_xy: np.ndarray, b_ext: Sequence[float], b_yaw: float) -> float:
    """Gap between two world-aligned bounding rectangles (0 when they overlap)."""
    ha, hb = half_extents(a_ext, a_yaw), half_extents(b_ext, b_yaw)
    d = np.maximum(0.0, np.abs(np.asarray(a_xy[:2]) - np.asarray(b_xy[:2])) - ha[:2] - hb[:2])
    return float(math.hypot(d[0], d[1]))


def local_to_world(frame: Body, local_xy: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(frame.yaw), math.sin(frame.yaw)
    return frame.position[:2] + np.array([c * local_xy[0] - s * local_xy[1],
                                          s * local_xy[0] + c * local_xy[1]])


def top(body: Body) -> float:
    return float(body.position[2] + body.extent[2] / 2)


def bottom(body: Body) -> float:
    return float(body.position[2] - body.extent[2] / 2)


def resting(xy: np.ndarray, extent: Sequence[float], base: float = 0.0) -> np.ndarray:
    """Centre of an object standing on a surface at height ``base``."""
    return np.array([float(xy[0]), float(xy[1]), base + extent[2] / 2])


def beside_xy(anchor: Body, extent: Sequence[float], yaw: float, heading: float, gap: float) -> np.ndarray:
    """Where an object goes from ``anchor`` along ``heading`` so that the rectangles' gap is ``gap``."""
    direction = np.array([math.cos(heading), math.sin(heading)])
    lo, hi = 0.0, 2.0
    for _ in range(50):  # the gap grows monotonically along a ray
        mid = (lo + hi) / 2
        if xy_gap(anchor.position[:2] + mid * direction, extent, yaw,
                  anchor.position, anchor.extent, anchor.yaw) < gap:
            lo = mid
        else:
            hi = mid
    return anchor.position[:2] + hi * direction


class Layout:
    """The bodies on the table, and spots kept free for what a demonstration will put down."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.bodies: list[Body] = []
        self.reserved: list[Body] = []
        self.roles: dict[str, Body] = {}  # a demonstration's role objects, by role (Task.free)

    def clear(self, xy: np.ndarray, extent: Sequence[float], yaw: float, gap: float,
              ignore: Sequence[Body] = ()) -> bool:
        inside = (TABLE_X[0] <= xy[0] <= TABLE_X[1]) and (TABLE_Y[0] <= xy[1] <= TABLE_Y[1])
        return inside and all(xy_gap(xy, extent, yaw, other.position, other.extent, other.yaw) >= gap
                              for other in [*self.bodies, *self.reserved]
                              if not any(other is skip for skip in ignore))

    def spot(self, extent: Sequence[float], gap: float = UNRELATED_GAP, ignore: Sequence[Body] = (),
             rng: np.random.Generator | None = None) -> tuple[np.ndarray, float]:
        """A random free (x, y) and yaw; the gap shrinks only if the table is crowded."""
        rng = rng or self.rng
        for attempt in range(4000):
            xy = np.array([rng.uniform(*TABLE_X), rng.uniform(*TABLE_Y)])
            yaw = float(rng.uniform(-math.pi / 4, math.pi / 4))
            if self.clear(xy, extent, yaw, gap * (0.5 if attempt >= 3000 else 1.0), ignore):
                return xy, yaw
        raise RuntimeError("no free spot on the table: fewer objects, or a larger TABLE")

    def place(self, body: Body, gap: float = UNRELATED_GAP) -> Body:
        xy, body.yaw = self.spot(body.extent, gap)
        body.position = resting(xy, body.extent)
        self.bodies.append(body)
        return body

    def add(self, body: Body) -> Body:
        """A body whose pose the caller set (in a box, on a plate, next to another)."""
        self.bodies.append(body)
        return body

    def reserve(self, extent: Sequence[float], xy: np.ndarray, yaw: float) -> None:
        self.reserved.append(Body({}, tuple(extent), resting(xy, extent), yaw))

    def place_near(self, body: Body, anchors: Sequence[Body]) -> Body:
        """A distractor 1-4 cm from a random task object, else anywhere free."""
        for _ in range(200):
            anchor = anchors[int(self.rng.integers(len(anchors)))]
            if bottom(anchor) > 0.005:  # only objects standing on the table have neighbours here
                continue
            yaw = float(self.rng.uniform(-math.pi / 4, math.pi / 4))
            gap = float(self.rng.uniform(*NEAR_GAPS))
            xy = beside_xy(anchor, body.extent, yaw, float(self.rng.uniform(0, 2 * math.pi)), gap)
            if self.clear(xy, body.extent, yaw, 0.008, ignore=[anchor]):
                body.position, body.yaw = resting(xy, body.extent), yaw
                return self.add(body)
        return self.place(body)


def assign_ids(bodies: Sequence[Body], rng: np.random.Generator) -> None:
    """Ids O1..On in a random order: ids mean nothing across demonstrations or scenes."""
    for number, index in enumerate(rng.permutation(len(bodies)), start=1):
        bodies[int(index)].id = f"O{number}"


# --------------------------------------------------------------------------- attribute draws

def pick(rng: np.random.Generator, options: Sequence[str]) -> str:
    return str(options[int(rng.integers(len(options)))])


def nuisance_size(rng: np.random.Generator, s: Settings, nominal: float) -> float:
    return round(nominal + s.variation * float(rng.uniform(-0.01, 0.01)), 3)


def nuisance_color(rng: np.random.Generator, s: Settings, nominal: str) -> str:
    return pick(rng, PALETTE) if rng.random() < s.variation else nominal


def random_object(rng: np.random.Generator) -> Body:
    """A distractor or filler of random attributes: a toy, a fruit or a kitchen tool."""
    family = int(rng.integers(3))
    if family == 0:
        shape = pick(rng, (*TOY_SHAPES, "torus", "ball"))
        return toy(pick(rng, PALETTE), shape, round(float(rng.uniform(0.025, 0.07)), 3))
    if family == 1:
        kind = pick(rng, sorted(FRUITS))
        return fruit(kind, round(FRUITS[kind][3] + float(rng.uniform(-0.005, 0.005)), 4))
    instance = pick(rng, ("cup", "bowl", "jar"))
    size = round(float(rng.uniform(0.05, 0.1)), 3)
    return Body(attrs("kitchen tool", instance, pick(rng, (*PALETTE, "white")), "cylinder", size),
                (size, size, size))


# --------------------------------------------------------------------------- records

def number(value: float) -> float:
    return round(float(value), DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0


def pose_dict(position: np.ndarray, rotation: Rotation) -> dict:
    qx, qy, qz, qw = rotation.as_quat()
    if qw < 0:  # one sign per rotation, so equal rotations print equally
        qx, qy, qz, qw = -qx, -qy, -qz, -qw
    return {"position": {"x": number(position[0]), "y": number(position[1]), "z": number(position[2])},
            "orientation": {"x": number(qx), "y": number(qy), "z": number(qz), "w": number(qw)}}


class Noise:
    """Recording noise. The same standard-normal draws are made whatever the sigmas, so two
    settings with one seed differ in the noise's size only, not in its pattern."""

    def __init__(self, rng: np.random.Generator, s: Settings) -> None:
        self.rng, self.sigma, self.angle = rng, s.position_noise, math.radians(s.orientation_noise)

    def position(self, position: np.ndarray) -> np.ndarray:
        return position + self.sigma * self.rng.standard_normal(3)

    def rotation(self, rotation: Rotation) -> Rotation:
        return Rotation.from_rotvec(self.angle * self.rng.standard_normal(3)) * rotation


def object_dict(body: Body, noise: Noise | None = None, held: bool | None = None) -> dict:
    rotation = Rotation.from_euler("z", body.yaw)
    position = body.position
    if noise is not None:
        position, rotation = noise.position(position), noise.rotation(rotation)
    record: dict = {"id": body.id, "pose": pose_dict(position, rotation),
                    "extent": {axis: number(v) for axis, v in zip("xyz", body.extent)}}
    if held is not None:
        record["held"] = held
    record["attributes"] = dict(body.attributes)
    return record


def scene_dict(bodies: Sequence[Body], rng: np.random.Generator) -> dict:
    """An exact scene, its objects listed in a random order (order never matters)."""
    order = rng.permutation(len(bodies))
    return {"format": SCENE_FORMAT, "frame": "world",
            "objects": [object_dict(bodies[int(i)]) for i in order]}


@dataclass
class Teaching:
    """How one demonstration is taught, apart from its world (the layout).

    ``hovers[i]`` task-unimportant keyframes (the hand moves, nothing changes) come before
    action ``i``, ``hovers[-1]`` after the last. With ``regrasp`` the first grasped object is
    put down on a free spot of the table and grasped again before the task goes on. The hand's
    moves come from ``motion``, not from the layout's generator, so that hovers or a regrasp
    leave the world (objects, attributes, places) of the same seed unchanged.
    """

    name: str
    noise: Noise
    motion: np.random.Generator
    hovers: list[int]
    regrasp: bool


class Recorder:
    """Kinesthetic teaching, one keyframe per call, with the settings' imperfections."""

    def __init__(self, layout: Layout, teaching: Teaching, *, explicit_held: bool) -> None:
        self.name, self.layout, self.noise, self.rng = teaching.name, layout, teaching.noise, teaching.motion
        self.bodies = [layout.bodies[int(i)] for i in self.rng.permutation(len(layout.bodies))]
        self.explicit_held, self.hovers, self.regrasp = explicit_held, teaching.hovers, teaching.regrasp
        self.hand = np.array([0.5 + self.rng.uniform(-0.05, 0.05), self.rng.uniform(-0.05, 0.05), 0.35])
        self.hand_yaw, self.grip_yaw = 0.0, 0.0
        self.gripper, self.held = "open", None
        self.action = 0
        self.keyframes: list[dict] = []
        self.record()

    def record(self) -> None:
        objects = [object_dict(body, self.noise, (body is self.held) if self.explicit_held else None)
                   for body in self.bodies]
        pose = pose_dict(self.noise.position(self.hand),
                         self.noise.rotation(Rotation.from_euler("z", self.hand_yaw) * POINTING_DOWN))
        self.keyframes.append({"end_effector": pose, "gripper": self.gripper, "objects": objects})

    def move(self, position: np.ndarray, yaw: float) -> None:
        self.hand, self.hand_yaw = np.asarray(position, dtype=float), yaw
        if self.held is not None:
            self.held.position = self.hand - [0.0, 0.0, GRASP_HEIGHT]
            self.held.yaw = yaw - self.grip_yaw

    def hover(self) -> None:
        position = [self.rng.uniform(0.3, 0.9), self.rng.uniform(-0.35, 0.35), self.rng.uniform(0.15, 0.35)]
        self.move(np.array(position), self.hand_yaw + float(self.rng.uniform(-0.2, 0.2)))
        self.record()

    def _hovers(self) -> None:
        for _ in range(self.hovers[self.action]):
            self.hover()
        self.action += 1

    def _grasp(self, body: Body) -> None:
        self.grip_yaw = float(self.rng.uniform(-0.05, 0.05))
        self.move(body.position + [0.0, 0.0, GRASP_HEIGHT], body.yaw + self.grip_yaw)
        self.gripper, self.held = "closed", body
        self.record()

    def _release(self, centre: np.ndarray, yaw: float) -> None:
        self.move(np.asarray(centre) + [0.0, 0.0, GRASP_HEIGHT], yaw + self.grip_yaw)
        self.gripper, self.held = "open", None
        self.record()

    def grasp(self, body: Body) -> None:
        self._hovers()
        self._grasp(body)
        if self.regrasp:  # put it down, let go, take it again: a demonstrator's second try
            self.regrasp = False
            xy, yaw = self.layout.spot(body.extent, ignore=[body], rng=self.rng)
            self._release(resting(xy, body.extent), yaw)
            self._grasp(body)

    def release(self, centre: np.ndarray, yaw: float) -> None:
        self._hovers()
        self._release(centre, yaw)

    def finish(self) -> dict:
        for _ in range(self.hovers[-1]):
            self.hover()
        return {"name": self.name, "keyframes": self.keyframes}


# --------------------------------------------------------------------------- scene-dict helpers (intents)

def attr(obj: Mapping, name: str) -> object:
    return obj["attributes"].get(name)


def centre(obj: Mapping) -> tuple[float, float, float]:
    p = obj["pose"]["position"]
    return p["x"], p["y"], p["z"]


def yaw_of(obj: Mapping) -> float:
    q = obj["pose"]["orientation"]  # scenes are flat: a rotation about z
    return 2.0 * math.atan2(q["z"], q["w"])


def extent_of(obj: Mapping) -> tuple[float, float, float]:
    e = obj["extent"]
    return e["x"], e["y"], e["z"]


def inside_footprint(point: Sequence[float], obj: Mapping) -> bool:
    x, y, _ = centre(obj)
    c, s = math.cos(yaw_of(obj)), math.sin(yaw_of(obj))
    dx, dy = point[0] - x, point[1] - y
    ex, ey, _ = extent_of(obj)
    return abs(c * dx + s * dy) <= ex / 2 and abs(-s * dx + c * dy) <= ey / 2


def lies_in(item: Mapping, container: Mapping) -> bool:
    """``item`` rests inside ``container`` (a fruit in a box)."""
    z, height = centre(container)[2], extent_of(container)[2]
    item_bottom = centre(item)[2] - extent_of(item)[2] / 2
    return (inside_footprint(centre(item), container)
            and z - height / 2 - 0.005 <= item_bottom < z + height / 2)


def lies_on(item: Mapping, support: Mapping) -> bool:
    """``item`` rests on ``support``'s top (a fruit on a plate)."""
    support_top = centre(support)[2] + extent_of(support)[2] / 2
    item_bottom = centre(item)[2] - extent_of(item)[2] / 2
    return inside_footprint(centre(item), support) and abs(item_bottom - support_top) <= 0.005


def fruit_kind(obj: Mapping) -> tuple[object, object]:
    return attr(obj, "instance"), attr(obj, "color")


# --------------------------------------------------------------------------- tasks

@dataclass(frozen=True)
class Shared:
    """What every demonstration of a run showed alike on the task's roles, in discrete
    attributes: the values and equalities the paper's discrete rule (section 3.5, Eq. 11-13)
    must learn whether the intent asks for them or not.

    ``values``: (role, attribute, value) where the role's object had that value in every
    demonstration. ``equal``: (role, role, attribute) where neither role's value is fixed but
    the two objects agreed within every demonstration.
    """

    values: tuple[tuple[str, str, object], ...] = ()
    equal: tuple[tuple[str, str, str], ...] = ()

    def admits(self, role: str, obj: Mapping) -> bool:
        return all(attr(obj, name) == value for r, name, value in self.values if r == role)

    def agree(self, chosen: Mapping[str, Mapping]) -> bool:
        """The equalities among the roles ``chosen`` names."""
        return all(attr(chosen[a], name) == attr(chosen[b], name) for a, b, name in self.equal
                   if a in chosen and b in chosen)


Unary = Callable[[str, Mapping], bool]
Joint = Callable[[Mapping[str, Mapping], Sequence[Mapping], Shared], bool]
Free = Callable[[Settings], tuple[tuple[str, str], ...]]
Unlinked = Callable[[Settings], tuple[tuple[str, str, str], ...]]


def nothing_free(s: Settings) -> tuple[tuple[str, str], ...]:
    return ()


def nothing_unlinked(s: Settings) -> tuple[tuple[str, str, str], ...]:
    return ()


@dataclass(frozen=True)
class Task:
    """A task: its intent in words, its roles and a predicate for them.

    ``roles`` name the object the hand grasps or releases onto at each object-centric
    keyframe, in keyframe order (a role may recur: sorting releases onto the area three
    times); ``actions`` the expected action there. The intent predicate is
    ``all(unary(role, obj)) and joint(chosen, scene_objects, Shared())``; the unary part only lets the
    brute force skip hopeless objects early. ``free(settings)`` lists the (role, attribute)
    pairs the intent leaves free and the world varies (discrete attributes, and the ladder
    sizes of the ordered tasks): what the
    varied teacher (``Settings.teacher``) shows two values of. ``unlinked(settings)`` lists
    (role, role, attribute) triples whose tie the intent leaves free (two sorting toys'
    colours, equal or not; two tower cubes' sizes, on a line or not): the varied teacher shows
    them untied (``linked``) in some demonstration. Their roles are
    the keys of ``Layout.roles``, which the demonstration fills.
    """

    name: str
    intent: str
    roles: tuple[str, ...]
    actions: tuple[str, ...]
    unary: Unary
    joint: Joint
    demonstration: Callable[[Layout, Settings, Teaching], dict]
    scene: Callable[[Layout, Settings, bool], None]
    explicit_held: bool = True
    free: Free = nothing_free
    unlinked: Unlinked = nothing_unlinked

    @property
    def distinct_roles(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self.roles))


def shared_by_all(task: Task, roles: Sequence[Mapping[str, Body]]) -> Shared:
    """The discrete values and equalities a run's demonstrations all showed on the objects of
    ``Layout.roles``: the task's roles, and serving's plate fruit, which its joint test reads."""
    discrete = [name for name, kind in SCHEMA.items() if kind == "discrete"]
    names = list(roles[0])
    values = tuple((role, name, roles[0][role].attributes[name]) for role in names for name in discrete
                   if len(values_shown(roles, role, name)) == 1)
    fixed = {(role, name) for role, name, _ in values}
    equal = tuple((a, b, name) for a, b in itertools.combinations(names, 2) for name in discrete
                  if (a, name) not in fixed and (b, name) not in fixed and linked(roles, a, b, name))
    return Shared(values, equal)


def intended_groupings(task: Task, objects: Sequence[Mapping],
                       shared: Shared | None = None) -> set[tuple[str, ...]]:
    """Brute force: every assignment of distinct objects to the roles that meets the intent,
    as a tuple of object ids over ``task.roles`` (a recurring role repeats its object).

    ``shared`` narrows the intent by what the demonstrations all showed alike: the most a
    learner keeping the paper's discrete rule can find.
    """
    shared = shared or Shared()
    roles = task.distinct_roles
    candidates = [[o for o in objects if task.unary(role, o) and shared.admits(role, o)] for role in roles]
    found: set[tuple[str, ...]] = set()
    for combo in itertools.product(*candidates):
        if len({o["id"] for o in combo}) < len(combo):
            continue
        chosen = dict(zip(roles, combo))
        if shared.agree(chosen) and task.joint(chosen, objects, shared):
            found.add(tuple(chosen[role]["id"] for role in task.roles))
    return found


def add_distractors(layout: Layout, s: Settings, anchors: Sequence[Body]) -> None:
    """Random objects; the first ``near_fraction`` of them near a task object, where they can
    be taken for part of the task."""
    near = round(s.distractors * s.near_fraction)
    for k in range(s.distractors):
        body = random_object(layout.rng)
        if k < near:
            layout.place_near(body, anchors)
        else:
            layout.place(body)


def fill(layout: Layout, count: int, make: Callable[[], Body]) -> None:
    for _ in range(count):
        layout.place(make(), gap=0.06)


def object_count(layout: Layout) -> int:
    """How many objects a test scene gets in all (5-15), drawn up front."""
    return int(layout.rng.integers(5, 16))


# ---- stacking: pick a cube, place it on a cylinder of the same colour

def stacking_demo(layout: Layout, s: Settings, teaching: Teaching) -> dict:
    rng = layout.rng
    color = pick(rng, PALETTE)  # the colour is free: only its equality is the intent
    cube = layout.place(toy(color, "cube", nuisance_size(rng, s, 0.04)))
    cylinder = layout.place(toy(color, "cylinder", nuisance_size(rng, s, 0.03)))
    layout.roles.update(cube=cube, cylinder=cylinder)
    add_distractors(layout, s, [cube, cylinder])
    assign_ids(layout.bodies, rng)
    rec = Recorder(layout, teaching, explicit_held=True)
    rec.grasp(cube)
    rec.release(resting(cylinder.position, cube.extent, top(cylinder)), cylinder.yaw)
    return rec.finish()


def stacking_scene(layout: Layout, s: Settings, positive: bool) -> None:
    rng = layout.rng
    total = object_count(layout)
    colors = list(rng.permutation(PALETTE))
    cube_colors, cylinder_colors = colors[:3], colors[3:]  # disjoint: no pair matches
    if positive:
        shared = str(colors[0])
        cylinder_colors = [shared, *cylinder_colors]
        layout.place(toy(shared, "cube", nuisance_size(rng, s, 0.04)), gap=0.06)
        layout.place(toy(shared, "cylinder", nuisance_size(rng, s, 0.03)), gap=0.06)

    def near_miss() -> Body:
        roll = rng.random()
        if roll < 0.35:
            return toy(pick(rng, cube_colors), "cube", nuisance_size(rng, s, 0.04))
        if roll < 0.7:
            return toy(pick(rng, cylinder_colors), "cylinder", nuisance_size(rng, s, 0.03))
        if roll < 0.9:  # right colour, wrong shape
            return toy(pick(rng, PALETTE), pick(rng, ("torus", "cone", "rectangle prism")),
                       nuisance_size(rng, s, 0.04))
        return random_object(rng)

    fill(layout, total - len(layout.bodies), near_miss)


def stacking_unary(role: str, obj: Mapping) -> bool:
    return attr(obj, "category") == "toy" and attr(obj, "shape") == role


def stacking_joint(chosen: Mapping[str, Mapping], objects: Sequence[Mapping],
                   shared: Shared) -> bool:
    return attr(chosen["cube"], "color") == attr(chosen["cylinder"], "color")


def sorting_unlinked(s: Settings) -> tuple[tuple[str, str, str], ...]:
    """Two toys' colours: nuisance, each drawn on its own (none when colours never vary)."""
    if s.variation == 0:
        return ()
    return tuple((a, b, "color") for a, b in itertools.combinations(("largest", "middle", "smallest"), 2))


def tower_unlinked(s: Settings) -> tuple[tuple[str, str, str], ...]:
    """Two cubes' colours, each random, and two cubes' sizes: only their order is the intent, so
    no line relates them (ladder sizes 1 cm apart in every demonstration look like sorting's)."""
    pairs = list(itertools.combinations(("largest", "middle", "smallest"), 2))
    return (*((a, b, "color") for a, b in pairs), *((a, b, "size") for a, b in pairs))


def stacking_free(s: Settings) -> tuple[tuple[str, str], ...]:
    return (("cube", "color"), ("cylinder", "color"))  # one colour per demonstration, any colour


# ---- sorting: three toys of one shape, each 0.01 m smaller, largest first, onto the red area

AREA = (0.30, 0.12, 0.005)
SLOTS = (0.09, 0.0, -0.09)  # area-local x of the largest, middle and smallest toy


def area_body(color: str) -> Body:
    return Body(attrs("furniture", "table", color, "rectangle", 0.3), AREA)


def chain_sizes(rng: np.random.Generator, s: Settings) -> list[float]:
    """Three consecutive ladder sizes, largest first."""
    start = int(rng.integers(2, len(s.sizes)))
    return [s.sizes[start], s.sizes[start - 1], s.sizes[start - 2]]


def sorting_demo(layout: Layout, s: Settings, teaching: Teaching) -> dict:
    rng = layout.rng
    area = layout.place(area_body("red"))
    shape = pick(rng, TOY_SHAPES)
    toys = [layout.place(toy(nuisance_color(rng, s, "blue"), shape, size)) for size in chain_sizes(rng, s)]
    for body, slot in zip(toys, SLOTS):
        layout.reserve(body.extent, local_to_world(area, (slot, 0.0)), area.yaw)
    layout.roles.update(zip(("largest", "middle", "smallest"), toys), area=area)
    add_distractors(layout, s, [area, *toys])
    assign_ids(layout.bodies, rng)
    rec = Recorder(layout, teaching, explicit_held=True)
    for body, slot in zip(toys, SLOTS):
        rec.grasp(body)
        rec.release(resting(local_to_world(area, (slot, 0.0)), body.extent, top(area)), area.yaw)
    return rec.finish()


def sorting_scene(layout: Layout, s: Settings, positive: bool) -> None:
    rng = layout.rng
    total = object_count(layout)
    no_area = not positive and rng.random() < 0.3  # a full chain, but the area is blue
    layout.place(area_body("blue" if no_area else "red"), gap=0.06)
    shapes = list(rng.permutation(TOY_SHAPES))
    if positive or no_area:
        for size in chain_sizes(rng, s):
            layout.place(toy(nuisance_color(rng, s, "blue"), str(shapes[0]), size), gap=0.06)
    if rng.random() < 0.3:  # a red area of the wrong kind (a red box)
        layout.place(box_body("red"), gap=0.06)

    def near_miss() -> Body:
        if rng.random() < 0.8:  # a toy of a random shape and ladder size: may or may not chain
            size = s.sizes[int(rng.integers(len(s.sizes)))]
            return toy(nuisance_color(rng, s, "blue"), pick(rng, shapes), size)
        return random_object(rng)

    fill(layout, max(0, total - len(layout.bodies)), near_miss)


def sorting_unary(role: str, obj: Mapping) -> bool:
    if role == "area":
        return attr(obj, "instance") == "table" and attr(obj, "color") == "red"
    return attr(obj, "category") == "toy"


def step_of(larger: Mapping, smaller: Mapping) -> bool:
    size_a, size_b = attr(larger, "size"), attr(smaller, "size")
    return isinstance(size_a, float) and isinstance(size_b, float) and abs(size_a - size_b - 0.01) <= 0.002


def sorting_joint(chosen: Mapping[str, Mapping], objects: Sequence[Mapping],
                  shared: Shared) -> bool:
    large, middle, small = chosen["largest"], chosen["middle"], chosen["smallest"]
    return (attr(large, "shape") == attr(middle, "shape") == attr(small, "shape")
            and step_of(large, middle) and step_of(middle, small))


def sorting_free(s: Settings) -> tuple[tuple[str, str], ...]:
    """The toys' shape (one per demonstration), their sizes (only the 1 cm steps matter, not
    where on the ladder the chain starts) and, when nuisance colours vary, each toy's colour."""
    toys = ("largest", "middle", "smallest")
    return (*((role, "shape") for role in toys), *((role, "size") for role in toys),
            *((role, "color") for role in toys if s.variation > 0))


# ---- serving: take a fruit from the box that holds the plate's kind, put it next to the plate's fruit

PLATE = (0.26, 0.26, 0.02)
BOX_FLOOR = 0.01


def plate_body() -> Body:
    return Body(attrs("kitchen tool", "plate", "green", "rectangle", 0.26), PLATE)


def fruit_of(rng: np.random.Generator, s: Settings, kind: str) -> Body:
    return fruit(kind, round(FRUITS[kind][3] + s.variation * float(rng.uniform(-0.005, 0.005)), 4))


def fill_box(layout: Layout, container: Body, left: Body, right: Body) -> None:
    """Two fruits side by side along the box's x axis, 1.5 cm apart, on its floor."""
    floor = bottom(container) + BOX_FLOOR
    for body, sign in ((left, -1.0), (right, 1.0)):
        body.yaw = container.yaw
        offset = sign * (NEXT_GAP / 2 + body.extent[0] / 2)
        body.position = resting(local_to_world(container, (offset, 0.0)), body.extent, floor)
        layout.add(body)


def put_on_plate(layout: Layout, dish: Body, item: Body, local_x: float = -0.045) -> Body:
    item.yaw = dish.yaw
    item.position = resting(local_to_world(dish, (local_x, 0.0)), item.extent, top(dish))
    return layout.add(item)


def beside_on_plate(dish: Body, neighbour: Body, item: Body) -> np.ndarray:
    xy = beside_xy(neighbour, item.extent, dish.yaw, dish.yaw, NEXT_GAP)
    return resting(xy, item.extent, top(dish))


def two_kinds(rng: np.random.Generator) -> tuple[str, str]:
    kinds = sorted(FRUITS)
    first, second = rng.choice(len(kinds), 2, replace=False)
    return kinds[int(first)], kinds[int(second)]


def serving_demo(layout: Layout, s: Settings, teaching: Teaching) -> dict:
    rng = layout.rng
    served, other = two_kinds(rng)  # the box holds `other` (the plate's kind) and `served`
    dish = layout.place(plate_body())
    container = layout.place(box_body("light brown"))
    on_dish = put_on_plate(layout, dish, fruit_of(rng, s, other))
    picked, neighbour = fruit_of(rng, s, served), fruit_of(rng, s, other)
    if rng.random() < 0.5:
        fill_box(layout, container, picked, neighbour)
    else:
        fill_box(layout, container, neighbour, picked)
    layout.roles.update({"fruit": picked, "plate": dish, "plate's fruit": on_dish})
    add_distractors(layout, s, [dish, container])
    assign_ids(layout.bodies, rng)
    target = beside_on_plate(dish, on_dish, picked)
    rec = Recorder(layout, teaching, explicit_held=False)
    rec.grasp(picked)
    rec.release(target, dish.yaw)
    return rec.finish()


def serving_scene(layout: Layout, s: Settings, positive: bool) -> None:
    rng = layout.rng
    total = object_count(layout)
    kinds = sorted(FRUITS)
    dish = layout.place(plate_body(), gap=0.06)
    plate_kind = pick(rng, kinds)
    others = [k for k in kinds if k != plate_kind]
    if positive or rng.random() < 0.85:  # else the plate is empty
        put_on_plate(layout, dish, fruit_of(rng, s, plate_kind))
    boxes = 1 if total < 9 else 2
    for number in range(boxes):
        container = layout.place(box_body("light brown"), gap=0.06)
        first, second = (int(i) for i in rng.choice(len(others), 2, replace=False))
        pair = [others[first], others[second]]
        if positive and number == 0:
            pair[int(rng.integers(2))] = plate_kind
        fill_box(layout, container, fruit_of(rng, s, pair[0]), fruit_of(rng, s, pair[1]))

    def loose() -> Body:  # near misses on the table: the plate's kind, not in a box
        kind = plate_kind if rng.random() < 0.5 else pick(rng, kinds)
        return fruit_of(rng, s, kind) if rng.random() < 0.8 else random_object(rng)

    fill(layout, max(0, total - len(layout.bodies)), loose)


def serving_unary(role: str, obj: Mapping) -> bool:
    if role == "plate":
        return attr(obj, "instance") == "plate"
    return attr(obj, "category") == "fruit"


def serving_free(s: Settings) -> tuple[tuple[str, str], ...]:
    """The kinds of the served fruit and of the plate's fruit (the box's neighbour is of the
    plate's kind): instance, colour and shape, so a banana (crescent) is shown in each role."""
    return tuple((role, name) for role in ("fruit", "plate's fruit")
                 for name in ("instance", "color", "shape"))


def serving_joint(chosen: Mapping[str, Mapping], objects: Sequence[Mapping],
                  shared: Shared) -> bool:
    item, dish = chosen["fruit"], chosen["plate"]
    on_dish = {fruit_kind(o) for o in objects if attr(o, "category") == "fruit" and lies_on(o, dish)
               and shared.admits("plate's fruit", o) and shared.agree({**chosen, "plate's fruit": o})}
    for container in objects:
        if attr(container, "instance") != "box" or not lies_in(item, container):
            continue
        if any(o is not item and attr(o, "category") == "fruit" and lies_in(o, container)
               and fruit_kind(o) in on_dish for o in objects):
            return True
    return False


# ---- red_next_to_blue_box: pick any red object and place it next to the blue box

def red_object(rng: np.random.Generator, s: Settings, color: str = "red") -> Body:
    """A red object of a nuisance category: a toy cube unless variation says otherwise."""
    if rng.random() >= s.variation:
        return toy(color, "cube", 0.04)
    family = int(rng.integers(3))
    if family == 0:
        return toy(color, pick(rng, (*TOY_SHAPES, "ball")), nuisance_size(rng, s, 0.04))
    if family == 1:
        size = nuisance_size(rng, s, 0.06)
        return Body(attrs("fruit", "apple", color, "sphere", size), (size, size, size))
    size = nuisance_size(rng, s, 0.07)
    return Body(attrs("kitchen tool", "cup", color, "cylinder", size), (size, size, size))


def red_box_demo(layout: Layout, s: Settings, teaching: Teaching) -> dict:
    rng = layout.rng
    container = layout.place(box_body("blue"))
    item = layout.place(red_object(rng, s))
    for _ in range(100):  # a side of the box with room for the object
        heading = container.yaw + int(rng.integers(4)) * math.pi / 2
        xy = beside_xy(container, item.extent, container.yaw, heading, NEXT_GAP)
        if layout.clear(xy, item.extent, container.yaw, UNRELATED_GAP, ignore=[container, item]):
            break
    layout.reserve(item.extent, xy, container.yaw)
    layout.roles.update({"red object": item, "box": container})
    add_distractors(layout, s, [container, item])
    assign_ids(layout.bodies, rng)
    rec = Recorder(layout, teaching, explicit_held=True)
    rec.grasp(item)
    rec.release(resting(xy, item.extent), container.yaw)
    return rec.finish()


def red_box_scene(layout: Layout, s: Settings, positive: bool) -> None:
    rng = layout.rng
    total = object_count(layout)
    blue_box = positive or rng.random() < 0.5  # a negative has no blue box, or nothing red
    red_items = positive or not blue_box
    layout.place(box_body("blue" if blue_box else pick(rng, ("light brown", "red", "green"))), gap=0.06)
    if rng.random() < 0.4:  # another box of the wrong colour
        layout.place(box_body(pick(rng, ("light brown", "red"))), gap=0.06)
    for _ in range(int(rng.integers(1, 4)) if red_items else 0):
        layout.place(red_object(rng, s), gap=0.06)

    def near_miss() -> Body:
        roll = rng.random()
        if roll < 0.4:  # almost red, or blue but not a box
            return red_object(rng, s, pick(rng, ("orange", "purple", "blue")))
        body = random_object(rng)
        if not red_items and body.attributes["color"] == "red":
            body.attributes["color"] = "white"
        return body

    fill(layout, max(0, total - len(layout.bodies)), near_miss)


def red_box_unary(role: str, obj: Mapping) -> bool:
    if role == "box":
        return attr(obj, "instance") == "box" and attr(obj, "color") == "blue"
    return attr(obj, "color") == "red" and attr(obj, "category") != "furniture"


def no_joint(chosen: Mapping[str, Mapping], objects: Sequence[Mapping],
             shared: Shared) -> bool:
    return True


def red_box_free(s: Settings) -> tuple[tuple[str, str], ...]:
    """The red object's category, instance and shape: nuisance, so fixed when variation is 0."""
    if s.variation == 0:
        return ()
    return tuple(("red object", name) for name in ("category", "instance", "shape"))


# ---- increasing_tower: the middle cube onto the largest, then the smallest onto the middle

def tower_demo(layout: Layout, s: Settings, teaching: Teaching) -> dict:
    rng = layout.rng
    smallest, middle, largest = sorted(float(v) for v in rng.choice(s.sizes, 3, replace=False))
    cubes = {size: layout.place(toy(pick(rng, PALETTE), "cube", size))
             for size in (largest, middle, smallest)}
    layout.roles.update(largest=cubes[largest], middle=cubes[middle], smallest=cubes[smallest])
    add_distractors(layout, s, list(cubes.values()))
    assign_ids(layout.bodies, rng)
    rec = Recorder(layout, teaching, explicit_held=True)
    base, mid, small = cubes[largest], cubes[middle], cubes[smallest]
    rec.grasp(mid)
    rec.release(resting(base.position, mid.extent, top(base)), base.yaw)
    rec.grasp(small)
    rec.release(resting(mid.position, small.extent, top(mid)), mid.yaw)
    return rec.finish()


def tower_scene(layout: Layout, s: Settings, positive: bool) -> None:
    rng = layout.rng
    total = object_count(layout)
    # A negative has cubes of at most two sizes; the other sizes come in other shapes.
    cube_sizes = list(s.sizes) if positive else [float(v) for v in rng.choice(s.sizes, 2, replace=False)]
    if positive:
        for size in rng.choice(s.sizes, 3, replace=False):
            layout.place(toy(pick(rng, PALETTE), "cube", float(size)), gap=0.06)

    def near_miss() -> Body:
        if rng.random() < 0.6:
            return toy(pick(rng, PALETTE), "cube", cube_sizes[int(rng.integers(len(cube_sizes)))])
        return toy(pick(rng, PALETTE), pick(rng, ("cylinder", "rectangle prism")),
                   s.sizes[int(rng.integers(len(s.sizes)))])

    fill(layout, max(0, total - len(layout.bodies)), near_miss)


def tower_unary(role: str, obj: Mapping) -> bool:
    return attr(obj, "category") == "toy" and attr(obj, "shape") == "cube"


def tower_joint(chosen: Mapping[str, Mapping], objects: Sequence[Mapping],
                shared: Shared) -> bool:
    sizes = [attr(chosen[role], "size") for role in ("smallest", "middle", "largest")]
    return (all(isinstance(v, float) for v in sizes)
            and sizes[0] + 0.005 <= sizes[1] and sizes[1] + 0.005 <= sizes[2])


def tower_free(s: Settings) -> tuple[tuple[str, str], ...]:
    """Each cube's colour and size: only the order of the sizes is the intent."""
    return tuple((role, name) for role in ("largest", "middle", "smallest") for name in ("color", "size"))


TASKS: dict[str, Task] = {task.name: task for task in (
    Task("stacking", "pick a cube, place it on a cylinder of the same colour",
         ("cube", "cylinder"), ("grasp", "release"), stacking_unary, stacking_joint,
         stacking_demo, stacking_scene, free=stacking_free),
    Task("sorting", "three toys of one shape, each 0.01 m smaller, placed largest first on the red area",
         ("largest", "area", "middle", "area", "smallest", "area"), ("grasp", "release") * 3,
         sorting_unary, sorting_joint, sorting_demo, sorting_scene, free=sorting_free,
         unlinked=sorting_unlinked),
    Task("serving", "take a fruit from the box holding the same kind (instance and colour) of fruit as the "
         "plate's fruit, put it on the plate next to that fruit",
         ("fruit", "plate"), ("grasp", "release"), serving_unary, serving_joint, serving_demo,
         serving_scene, explicit_held=False, free=serving_free),
    Task("red_next_to_blue_box", "pick any red object (not furniture) and place it next to the blue box",
         ("red object", "box"), ("grasp", "release"), red_box_unary, no_joint, red_box_demo, red_box_scene,
         free=red_box_free),
    Task("increasing_tower", "three cubes of three sizes: put the middle one on the largest, then the "
         "smallest on the middle one (sizes only ordered, never fixed)",
         ("middle", "largest", "smallest", "middle"), ("grasp", "release") * 2, tower_unary, tower_joint,
         tower_demo, tower_scene, free=tower_free, unlinked=tower_unlinked),
)}


# --------------------------------------------------------------------------- the public entry points

def demonstrations(task_name: str, settings: Settings, seed: int) -> dict:
    """A ``kfsem.demonstrations/1`` dict of ``settings.demonstrations`` demonstrations.

    Demonstration k's world comes from its own generator (seed, task, k), so the first three
    of eight demonstrations are the three of a three-demonstration run; the noise comes from
    another, so two noise levels share one noise pattern. The varied teacher
    (``Settings.teacher``) draws the worlds again, from generators labelled with the attempt,
    until every free attribute shows two values; its first attempt is the random teacher's.
    """
    return demonstrations_and_roles(task_name, settings, seed)[0]


def demonstrations_and_roles(task_name: str, settings: Settings,
                             seed: int) -> tuple[dict, list[dict[str, Body]]]:
    """``demonstrations()`` with each demonstration's role objects (``Layout.roles``)."""
    task = TASKS[task_name]
    regrasped = int(rng_for(seed, task_name, "regrasp").integers(settings.demonstrations))
    if settings.teacher == "random":
        demos, roles = draw_demonstrations(task, settings, seed, regrasped, attempt=0)
    else:
        demos, roles = varied_demonstrations(task, settings, seed, regrasped)
    return ({"format": DEMONSTRATIONS_FORMAT, "frame": "world", "attributes": dict(SCHEMA),
             "demonstrations": demos}, roles)


def draw_demonstrations(task: Task, settings: Settings, seed: int, regrasped: int,
                        attempt: int) -> tuple[list[dict], list[dict[str, Body]]]:
    """One draw of a run's demonstrations, with each one's role objects. Attempt 0 is the
    random teacher's; a later attempt draws the worlds from generators labelled with it, and
    keeps the noise and the hand's moves (their generators start afresh at every attempt)."""
    demos, roles = [], []
    for k in range(settings.demonstrations):
        motion = rng_for(seed, task.name, "motion", str(k))
        slots = motion.integers(0, len(task.roles) + 1, settings.unimportant_keyframes)
        hovers = [int(h) for h in np.bincount(slots, minlength=len(task.roles) + 1)]
        teaching = Teaching(f"demo {k + 1}", Noise(rng_for(seed, task.name, "noise", str(k)), settings),
                            motion, hovers, settings.regrasp and k == regrasped)
        labels = ("demo", str(k)) if attempt == 0 else ("demo", str(k), "retry", str(attempt))
        layout = Layout(rng_for(seed, task.name, *labels))
        demos.append(task.demonstration(layout, settings, teaching))
        roles.append(layout.roles)
    return demos, roles


def values_shown(roles: Sequence[Mapping[str, Body]], role: str, name: str) -> set[str]:
    """The values (as text) a role's object showed of an attribute across the demonstrations."""
    return {str(r[role].attributes[name]) for r in roles}


def linked(roles: Sequence[Mapping[str, Body]], a: str, b: str, name: str) -> bool:
    """Whether two roles' attribute is tied in every demonstration: equal, for a discrete one;
    for a continuous one, lying on one line (within ``LINE_RESIDUAL``), which takes three
    demonstrations to show."""
    if SCHEMA[name] == "discrete":
        return all(str(r[a].attributes[name]) == str(r[b].attributes[name]) for r in roles)
    xs = np.array([float(r[a].attributes[name]) for r in roles])
    ys = np.array([float(r[b].attributes[name]) for r in roles])
    if len(roles) < 3 or np.ptp(xs) == 0 or np.ptp(ys) == 0:
        return False
    residuals = ys - np.polyval(np.polyfit(xs, ys, 1), xs)
    return float(np.abs(residuals).max()) <= LINE_RESIDUAL


def unvaried(task: Task, settings: Settings, roles: Sequence[Mapping[str, Body]]) -> list[str]:
    """What the demonstrations fail to vary: free attributes showing a single value, and
    unlinked pairs of roles tied in every demonstration."""
    single = [f"{role}.{name}" for role, name in task.free(settings)
              if len(values_shown(roles, role, name)) < 2]
    tied = [f"{a}.{name} ~ {b}.{name}" for a, b, name in task.unlinked(settings)
            if linked(roles, a, b, name)]
    return single + tied


def varied_demonstrations(task: Task, settings: Settings, seed: int,
                          regrasped: int) -> tuple[list[dict], list[dict[str, Body]]]:
    """The varied teacher: the first draw (of ``VARIED_ATTEMPTS``) whose demonstrations show
    every free attribute of every role object with at least two values."""
    if settings.demonstrations < 2 and (task.free(settings) or task.unlinked(settings)):
        raise ValueError(f"the varied teacher needs at least 2 demonstrations to vary {task.name}'s "
                         f"free attributes, not {settings.demonstrations}")
    for attempt in range(VARIED_ATTEMPTS):
        demos, roles = draw_demonstrations(task, settings, seed, regrasped, attempt)
        missing = unvaried(task, settings, roles)
        if not missing:
            return demos, roles
    raise RuntimeError(f"the varied teacher found no {settings.demonstrations} {task.name} demonstrations "
                       f"(seed {seed}, variation {settings.variation}) in {VARIED_ATTEMPTS} draws that show "
                       "two values of every free attribute and unlinked roles that differ; the last "
                       "draw failed " + ", ".join(missing))


def test_scenes(task_name: str, settings: Settings, seed: int,
                count: int) -> Iterator[tuple[dict, set[tuple[str, ...]]]]:
    """``count`` exact scenes, each with its intended groupings (by brute force).

    Scene i is meant positive (at least one intended grouping) with probability 1/2; it is
    drawn again until the brute force agrees, so a near miss never turns a negative scene
    positive by accident. Only ``variation`` and ``sizes`` of the settings matter here (not
    the teacher).
    """
    task = TASKS[task_name]
    for index in range(count):
        rng = rng_for(seed, task_name, "scene", str(index))
        positive = bool(rng.random() < 0.5)
        for _ in range(100):
            layout = Layout(rng)
            task.scene(layout, settings, positive)
            assign_ids(layout.bodies, rng)
            scene = scene_dict(layout.bodies, rng)
            intended = intended_groupings(task, scene["objects"])
            if bool(intended) == positive:
                break
        yield scene, intended


def scene_settings(settings: Settings) -> Settings:
    """The part of the settings test scenes depend on (so they can be shared across settings)."""
    return replace(Settings(), variation=settings.variation, sizes=settings.sizes)
