"""Write the demonstration and scene files of the paper's four worked examples.

This script reconstructs, as ``kfsem.demonstrations/1`` and ``kfsem.scene/1`` JSON files (the
input formats of docs/formats.md), the examples of Sen et al. (2024), "Semantic learning from
keyframe demonstration using object attribute constraints":

* ``stacking/`` (section 5.1): pick a cube, place it on a cylinder of the same colour;
* ``sorting/``  (section 5.2): sort three toys of one shape, each 0.01 m smaller than the
  previous, largest to smallest, right to left, onto a red rectangular area;
* ``serving/``  (section 5.3): take another fruit from the box holding the same fruit as the
  one on the plate and put it on the plate next to that fruit;
* ``figure2/``  (Figure 2, sections 3.5-3.6): pick the rectangle next to the triangle and put
  it on the larger rectangle.

The paper publishes no raw data, so the poses are invented. Objects lie flat on a table at
z = 0 (world frame, metres; orientation = a yaw about z). The hand points straight down; it
grasps an object 1 cm above its centre and releases it the same way, and a held object travels
with it. Objects said to be "next to" each other are 1.5 cm apart, unrelated objects at least
12 cm. Every recorded pose carries motion-capture jitter (positions sigma 0.7 mm, clipped to
2 mm; yaw and hand orientation sigma 0.3 degree, clipped to 0.9 degree), far smaller than the
margins of the "on" and "next to" relations the examples rely on.

The output is deterministic: each task draws its jitter from its own
``numpy.random.default_rng`` with a fixed seed, so ``python instances/generate.py`` rewrites
every file byte for byte identically. Expected outcomes are listed in ``instances/README.md``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

HERE = Path(__file__).resolve().parent

DEMONSTRATIONS_FORMAT = "kfsem.demonstrations/1"
SCENE_FORMAT = "kfsem.scene/1"
SCHEMA = {"category": "discrete", "instance": "discrete", "color": "discrete",
          "shape": "discrete", "size": "continuous"}

POSITION_SIGMA, POSITION_CLIP = 0.0007, 0.002  # metres
ANGLE_SIGMA, ANGLE_CLIP = math.radians(0.3), math.radians(0.9)
GRASP_HEIGHT = 0.01  # end effector above the centre of the object it grasps or releases
DECIMALS = 5

# The end effector points straight down: 180 degrees about x, then a yaw about world z.
POINTING_DOWN = Rotation.from_euler("x", math.pi)


def deg(angle: float) -> float:
    return math.radians(angle)


# --------------------------------------------------------------------------- objects

@dataclass
class Body:
    """One object's true state: attributes, centre, yaw and (optional) explicit extent."""

    id: str
    attributes: dict
    position: np.ndarray
    yaw: float = 0.0
    extent: tuple | None = None  # None: the file omits it (a cube whose edge is `size`)

    @property
    def dims(self) -> np.ndarray:
        if self.extent is not None:
            return np.array(self.extent, dtype=float)
        return np.full(3, float(self.attributes["size"]))


def attrs(category, instance, color, shape, size) -> dict:
    return {"category": category, "instance": instance, "color": color, "shape": shape,
            "size": round(float(size), 4)}


def toy(color, shape, size) -> dict:
    return attrs("toy", "geometric", color, shape, size)


def fruit(instance, color, shape, size) -> dict:
    return attrs("fruit", instance, color, shape, size)


def half_extents(dims, yaw) -> np.ndarray:
    """World-axis-aligned half-extents of a box of full size `dims` yawed by `yaw`."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return np.array([c * dims[0] + s * dims[1], s * dims[0] + c * dims[1], dims[2]]) / 2.0


def xy_gap(pos_a, dims_a, yaw_a, pos_b, dims_b, yaw_b) -> float:
    """Gap between the world-aligned bounding rectangles of two boxes (0 when they overlap)."""
    ha, hb = half_extents(dims_a, yaw_a), half_extents(dims_b, yaw_b)
    d = np.maximum(0.0, np.abs(np.asarray(pos_a[:2]) - np.asarray(pos_b[:2])) - ha[:2] - hb[:2])
    return float(math.hypot(d[0], d[1]))


def on_table(x, y, dims, base=0.0) -> np.ndarray:
    """Centre of an object of height dims[2] standing on a surface at height `base`."""
    return np.array([x, y, base + dims[2] / 2.0])


def beside(anchor: Body, dims, yaw, heading, gap, base=0.0) -> np.ndarray:
    """Centre of an object placed from `anchor` along world heading `heading` (radians)
    so that the gap between their world bounding rectangles is `gap`."""
    direction = np.array([math.cos(heading), math.sin(heading)])
    lo, hi = 0.0, 1.0
    for _ in range(60):  # the gap grows monotonically with the distance along a ray
        mid = (lo + hi) / 2.0
        xy = anchor.position[:2] + mid * direction
        if xy_gap(xy, dims, yaw, anchor.position, anchor.dims, anchor.yaw) < gap:
            lo = mid
        else:
            hi = mid
    xy = anchor.position[:2] + hi * direction
    return on_table(xy[0], xy[1], dims, base)


def local_to_world(frame: Body, local_xy) -> np.ndarray:
    c, s = math.cos(frame.yaw), math.sin(frame.yaw)
    x, y = local_xy
    return frame.position[:2] + np.array([c * x - s * y, s * x + c * y])


def top(body: Body) -> float:
    return float(body.position[2] + body.dims[2] / 2.0)


def bottom(body: Body) -> float:
    return float(body.position[2] - body.dims[2] / 2.0)


# --------------------------------------------------------------------------- noise and JSON

def jitter(rng, size, sigma, clip) -> np.ndarray:
    return np.clip(rng.normal(0.0, sigma, size), -clip, clip)


def number(value: float, decimals: int = DECIMALS) -> float:
    return round(float(value), decimals) + 0.0  # + 0.0 turns -0.0 into 0.0


def canonical(quat) -> np.ndarray:
    """One sign per rotation: the largest component positive (w for objects, x for the hand)."""
    quat = np.asarray(quat, dtype=float)
    return -quat if quat[np.argmax(np.abs(quat))] < 0 else quat


def pose_json(position, rotation: Rotation) -> dict:
    qx, qy, qz, qw = canonical(rotation.as_quat())
    x, y, z = position
    return {"position": {"x": number(x), "y": number(y), "z": number(z)},
            "orientation": {"x": number(qx), "y": number(qy), "z": number(qz), "w": number(qw)}}


def object_json(body: Body, rng, held: bool | None = None) -> dict:
    """A recorded object: its true pose plus jitter (a yaw jitter only: objects lie flat)."""
    position = body.position + jitter(rng, 3, POSITION_SIGMA, POSITION_CLIP)
    yaw = body.yaw + float(jitter(rng, 1, ANGLE_SIGMA, ANGLE_CLIP)[0])
    record = {"id": body.id, "pose": pose_json(position, Rotation.from_euler("z", yaw))}
    if body.extent is not None:
        record["extent"] = {axis: number(v, 4) for axis, v in zip("xyz", body.extent)}
    if held is not None:
        record["held"] = held
    record["attributes"] = dict(body.attributes)
    return record


def ee_rotation(yaw: float) -> Rotation:
    return Rotation.from_euler("z", yaw) * POINTING_DOWN


def scene_json(bodies: list[Body], rng) -> dict:
    return {"format": SCENE_FORMAT, "frame": "world",
            "objects": [object_json(body, rng) for body in bodies]}


def demonstrations_json(demos: list[Demo]) -> dict:
    return {"format": DEMONSTRATIONS_FORMAT, "frame": "world", "attributes": dict(SCHEMA),
            "demonstrations": [{"name": demo.name, "keyframes": demo.keyframes} for demo in demos]}


# --------------------------------------------------------------------------- a demonstration

class Demo:
    """Kinesthetic teaching, one keyframe per call: the hand moves, grasps and releases, and
    a held object travels with the hand. Each recorded keyframe adds fresh jitter."""

    def __init__(self, name, bodies, rng, *, explicit_held, hand_at, hand_yaw_deg=0.0):
        self.name, self.rng, self.explicit_held = name, rng, explicit_held
        self.bodies = list(bodies)  # file order, the same in every keyframe
        self.by_id = {body.id: body for body in self.bodies}
        assert len(self.by_id) == len(self.bodies), "duplicate object id"
        self.hand = np.array(hand_at, dtype=float)
        self.hand_yaw = deg(hand_yaw_deg)
        self.gripper = "open"
        self.held: Body | None = None
        self.grip_yaw = 0.0  # hand yaw minus held object's yaw, fixed at the grasp
        self.keyframes: list[dict] = []
        self.record()  # the scene before the demonstration starts

    def record(self) -> None:
        hand = self.hand + jitter(self.rng, 3, POSITION_SIGMA, POSITION_CLIP)
        wobble = Rotation.from_rotvec(jitter(self.rng, 3, ANGLE_SIGMA, ANGLE_CLIP))
        objects = [object_json(body, self.rng,
                               (body is self.held) if self.explicit_held else None)
                   for body in self.bodies]
        self.keyframes.append({"end_effector": pose_json(hand, wobble * ee_rotation(self.hand_yaw)),
                               "gripper": self.gripper, "objects": objects})

    def _move_hand(self, position, yaw) -> None:
        self.hand, self.hand_yaw = np.array(position, dtype=float), yaw
        if self.held is not None:
            self.held.position = self.hand - [0.0, 0.0, GRASP_HEIGHT]
            self.held.yaw = yaw - self.grip_yaw

    def hover(self, position, yaw_deg) -> None:
        """A task-unimportant keyframe: the hand moves, nothing's state changes."""
        self._move_hand(position, deg(yaw_deg))
        self.record()

    def grasp(self, body_id, grip_yaw_deg=0.0) -> None:
        """Close the gripper on an object, just above its centre."""
        body = self.by_id[body_id]
        self.grip_yaw = deg(grip_yaw_deg)
        self._move_hand(body.position + [0.0, 0.0, GRASP_HEIGHT], body.yaw + self.grip_yaw)
        self.gripper, self.held = "closed", body
        self.record()

    def release(self, centre, yaw_deg) -> None:
        """Put the held object down with its centre at `centre` and open the gripper."""
        yaw = deg(yaw_deg)
        self._move_hand(np.asarray(centre) + [0.0, 0.0, GRASP_HEIGHT], yaw + self.grip_yaw)
        self.gripper, self.held = "open", None
        self.record()


def shuffled(bodies: list[Body], rng) -> list[Body]:
    """The same objects in a random (seeded) file order."""
    return [bodies[i] for i in rng.permutation(len(bodies))]


# --------------------------------------------------------------------------- stacking (5.1)

CUBE, CYLINDER, TORUS = (0.04, 0.04, 0.04), (0.03, 0.03, 0.03), (0.05, 0.05, 0.02)


def cube(id_, color, x, y, yaw_deg=0.0) -> Body:
    return Body(id_, toy(color, "cube", 0.04), on_table(x, y, CUBE), deg(yaw_deg), CUBE)


def cylinder(id_, color, x, y, yaw_deg=0.0) -> Body:
    return Body(id_, toy(color, "cylinder", 0.03), on_table(x, y, CYLINDER), deg(yaw_deg), CYLINDER)


def torus(id_, color, x, y, yaw_deg=0.0) -> Body:
    return Body(id_, toy(color, "torus", 0.05), on_table(x, y, TORUS), deg(yaw_deg), TORUS)


def on_top_of(base: Body, dims) -> np.ndarray:
    """Centre of an object of size `dims` resting centred on top of `base`."""
    return np.array([base.position[0], base.position[1], top(base) + dims[2] / 2.0])


def stacking() -> dict:
    rng = np.random.default_rng(5101)
    demos = []

    # Demo 1, red: 6 keyframes (3 task-unimportant).
    red_cyl, red_cube = cylinder("O1", "red", 0.62, 0.12, 20), cube("O2", "red", 0.44, -0.16, 10)
    d = Demo("demo 1: red cube on red cylinder", [red_cyl, red_cube], rng,
             explicit_held=True, hand_at=(0.50, 0.00, 0.35), hand_yaw_deg=0)
    d.hover((0.47, -0.06, 0.26), 5)                     # approach
    d.hover((0.44, -0.16, 0.14), 12)                    # above the cube
    d.grasp("O2", grip_yaw_deg=2)
    d.hover((0.55, 0.00, 0.22), 15)                     # carry
    d.release(on_top_of(red_cyl, CUBE), 25)
    demos.append(d)

    # Demo 2, blue: 4 keyframes (1 task-unimportant before the grasp).
    blue_cube, blue_cyl = cube("O1", "blue", 0.58, 0.20, -15), cylinder("O2", "blue", 0.40, -0.12, 0)
    d = Demo("demo 2: blue cube on blue cylinder", [blue_cube, blue_cyl], rng,
             explicit_held=True, hand_at=(0.48, 0.02, 0.33), hand_yaw_deg=-5)
    d.hover((0.57, 0.17, 0.15), -12)                    # approach
    d.grasp("O1", grip_yaw_deg=-1)
    d.release(on_top_of(blue_cyl, CUBE), -5)
    demos.append(d)

    # Demo 3, green, with a yellow torus far away: 3 keyframes.
    green_cyl = cylinder("O3", "green", 0.66, 0.04, -10)
    green_cube = cube("O1", "green", 0.48, -0.24, 30)
    yellow_torus = torus("O2", "yellow", 0.34, 0.26, 0)
    d = Demo("demo 3: green cube on green cylinder, yellow torus aside",
             [yellow_torus, green_cube, green_cyl], rng,
             explicit_held=True, hand_at=(0.52, 0.00, 0.34), hand_yaw_deg=10)
    d.grasp("O1", grip_yaw_deg=3)
    d.release(on_top_of(green_cyl, CUBE), 0)
    demos.append(d)

    scenes = {
        "case1": [cylinder("O1", "green", 0.60, 0.15, 5), cube("O2", "blue", 0.42, -0.14, -20)],
        "case2": [cube("O1", "yellow", 0.40, 0.20, 15), cylinder("O2", "blue", 0.42, -0.16),
                  cube("O3", "green", 0.64, -0.20, -10), cylinder("O4", "yellow", 0.66, 0.15)],
        "case3": [torus("O1", "red", 0.36, -0.22, 0), cube("O2", "red", 0.62, -0.10, 25),
                  cylinder("O3", "red", 0.48, 0.20, 0)],
        "two_pairs": [cube("O1", "red", 0.38, -0.20, 0), cylinder("O2", "yellow", 0.66, -0.18),
                      cylinder("O3", "red", 0.40, 0.20), cube("O4", "yellow", 0.64, 0.18, 35)],
    }
    files = {"stacking/demonstrations.json": demonstrations_json(demos)}
    for name, bodies in scenes.items():
        files[f"stacking/scenes/{name}.json"] = scene_json(shuffled(bodies, rng), rng)
    return files


# --------------------------------------------------------------------------- sorting (5.2)

AREA = (0.30, 0.12, 0.005)
SLOTS = (0.09, 0.0, -0.09)  # area-local x of the largest, middle, smallest toy (right to left)


def red_area(id_, x, y, yaw_deg=0.0) -> Body:
    return Body(id_, attrs("furniture", "table", "red", "rectangle", 0.3),
                on_table(x, y, AREA), deg(yaw_deg), AREA)


def block(id_, color, shape, size, x, y, yaw_deg=0.0) -> Body:
    dims = (size, size, size)
    return Body(id_, toy(color, shape, size), on_table(x, y, dims), deg(yaw_deg), dims)


def slot(area: Body, toy_body: Body, index: int) -> np.ndarray:
    xy = local_to_world(area, (SLOTS[index], 0.0))
    return on_table(xy[0], xy[1], toy_body.dims, base=top(area))


def sort_demo(name, area, toys, others, order, rng, plan, hand_at) -> Demo:
    """`toys` largest first; `plan` lists, per toy, extra hover keyframes before its grasp
    ("pre"), between grasp and release ("carry") and after its release ("post")."""
    bodies = {body.id: body for body in [area, *toys, *others]}
    d = Demo(name, [bodies[i] for i in order], rng, explicit_held=True, hand_at=hand_at)
    for index, (body, steps) in enumerate(zip(toys, plan)):
        for pose in steps.get("pre", []):
            d.hover(*pose)
        d.grasp(body.id, grip_yaw_deg=steps.get("grip", 0))
        for pose in steps.get("carry", []):
            d.hover(*pose)
        d.release(slot(area, body, index), math.degrees(area.yaw))
        for pose in steps.get("post", []):
            d.hover(*pose)
    return d


def sorting() -> dict:
    rng = np.random.default_rng(5202)
    demos = []

    # Demo 1: rectangle prisms 0.05 / 0.04 / 0.03, 7 keyframes.
    area = red_area("O4", 0.60, 0.00, 0)
    toys = [block("O2", "blue", "rectangle prism", 0.05, 0.36, 0.24, 10),
            block("O3", "green", "rectangle prism", 0.04, 0.62, -0.25, -20),
            block("O1", "yellow", "rectangle prism", 0.03, 0.78, 0.24, 5)]
    demos.append(sort_demo("demo 1: rectangle prisms 0.05-0.04-0.03", area, toys, [],
                           ["O1", "O2", "O3", "O4"], rng, [{"grip": 2}, {"grip": -3}, {"grip": 1}],
                           hand_at=(0.50, 0.00, 0.35)))

    # Demo 2: cylinders 0.06 / 0.05 / 0.04 and a blue ball far away, 11 keyframes.
    area = red_area("O1", 0.58, -0.02, 4)
    toys = [block("O5", "green", "cylinder", 0.06, 0.74, 0.26, 0),
            block("O2", "yellow", "cylinder", 0.05, 0.40, 0.25, 0),
            block("O4", "purple", "cylinder", 0.04, 0.44, -0.26, 0)]
    ball = Body("O3", attrs("toy", "ball", "blue", "sphere", 0.06),
                on_table(0.80, -0.30, (0.06,) * 3), 0.0)  # no extent: a 0.06 cube is assumed
    demos.append(sort_demo("demo 2: cylinders 0.06-0.05-0.04, blue ball aside", area, toys, [ball],
                           ["O3", "O1", "O5", "O4", "O2"], rng,
                           [{"grip": 0, "carry": [((0.68, 0.12, 0.20), 5)]},
                            {"grip": -2, "pre": [((0.45, 0.20, 0.18), 0)],
                             "carry": [((0.52, 0.10, 0.20), 3)]},
                            {"grip": 1, "pre": [((0.50, -0.18, 0.22), -4)]}],
                           hand_at=(0.55, 0.00, 0.36)))

    # Demo 3: rectangle prisms 0.07 / 0.06 / 0.05, 9 keyframes.
    area = red_area("O2", 0.62, 0.03, -6)
    toys = [block("O3", "yellow", "rectangle prism", 0.07, 0.38, -0.24, 15),
            block("O1", "purple", "rectangle prism", 0.06, 0.70, -0.26, -5),
            block("O4", "blue", "rectangle prism", 0.05, 0.50, 0.28, 30)]
    demos.append(sort_demo("demo 3: rectangle prisms 0.07-0.06-0.05", area, toys, [],
                           ["O1", "O2", "O3", "O4"], rng,
                           [{"grip": 3, "pre": [((0.42, -0.15, 0.25), 10)]},
                            {"grip": -1},
                            {"grip": 2, "carry": [((0.58, 0.12, 0.21), 0)]}],
                           hand_at=(0.52, 0.00, 0.34)))

    # Scenes: the red area at y = -0.30; toys on a grid well apart from it and each other.
    def grid(cells):
        xs, ys = (0.35, 0.56, 0.77), (-0.05, 0.16, 0.37)
        return [block(f"O{n + 2}", color, shape, size, xs[col], ys[row], yaw)
                for n, (row, col, color, shape, size, yaw) in enumerate(cells)]

    scenes = {
        "scene1": grid([(0, 0, "dark green", "octagon", 0.08, 0),
                        (0, 1, "orange", "octagon", 0.07, 10),
                        (0, 2, "blue", "rectangle prism", 0.06, -5),
                        (1, 0, "yellow", "octagon", 0.05, 20),
                        (1, 1, "green", "rectangle prism", 0.05, 0),
                        (1, 2, "purple", "octagon", 0.04, 15),
                        (2, 1, "pink", "octagon", 0.03, -10)]),
        "scene2": grid([(0, 0, "orange", "octagon", 0.07, 5),
                        (0, 2, "green", "rectangle prism", 0.06, 0),
                        (1, 1, "purple", "octagon", 0.06, -15),
                        (1, 0, "yellow", "rectangle prism", 0.05, 10),
                        (2, 2, "blue", "octagon", 0.04, 0),
                        (2, 0, "pink", "rectangle prism", 0.04, 25)]),
        "scene3": grid([(0, 1, "blue", "rectangle prism", 0.07, 0),
                        (1, 2, "yellow", "rectangle prism", 0.06, -20),
                        (0, 0, "green", "octagon", 0.06, 10),
                        (2, 0, "orange", "octagon", 0.05, 0),
                        (1, 0, "purple", "octagon", 0.04, 30)]),
    }
    files = {"sorting/demonstrations.json": demonstrations_json(demos)}
    for name, bodies in scenes.items():
        files[f"sorting/scenes/{name}.json"] = scene_json(
            shuffled([red_area("O1", 0.56, -0.30, 0), *bodies], rng), rng)
    return files


# --------------------------------------------------------------------------- serving (5.3)

PLATE, BOX = (0.26, 0.26, 0.02), (0.21, 0.15, 0.08)
FRUIT_GAP = 0.015  # between two fruits that are next to each other
BOX_FLOOR = 0.01   # fruit in a box rests 1 cm above the box bottom


def plate(id_, x, y, yaw_deg=0.0) -> Body:
    return Body(id_, attrs("kitchen tool", "plate", "green", "rectangle", 0.26),
                on_table(x, y, PLATE), deg(yaw_deg), PLATE)


def box(id_, x, y, yaw_deg=0.0) -> Body:
    return Body(id_, attrs("furniture", "box", "light brown", "rectangle", 0.21),
                on_table(x, y, BOX), deg(yaw_deg), BOX)


def lemon(id_, size):
    return Body(id_, fruit("lemon", "yellow", "sphere", size), np.zeros(3))


def apple(id_, color, size):
    return Body(id_, fruit("apple", color, "sphere", size), np.zeros(3))


def orange(id_, size):
    return Body(id_, fruit("orange", "orange", "sphere", size), np.zeros(3))


def banana(id_, size):
    return Body(id_, fruit("banana", "yellow", "crescent", size), np.zeros(3),
                extent=(size, 0.04, 0.04))


def fill_box(container: Body, left: Body, right: Body) -> None:
    """Two fruits side by side along the box's x axis, FRUIT_GAP apart, on the box floor."""
    left.yaw = right.yaw = container.yaw
    floor = bottom(container) + BOX_FLOOR
    xy = local_to_world(container, (-(FRUIT_GAP / 2 + left.dims[0] / 2), 0.0))
    left.position = on_table(xy[0], xy[1], left.dims, base=floor)
    right.position = beside(left, right.dims, right.yaw, container.yaw, FRUIT_GAP, base=floor)


def put_on_plate(dish: Body, item: Body, local_x=-0.045) -> None:
    """A fruit on the plate near its centre (offset along the plate's x axis)."""
    item.yaw = dish.yaw
    xy = local_to_world(dish, (local_x, 0.0))
    item.position = on_table(xy[0], xy[1], item.dims, base=top(dish))


def beside_on_plate(dish: Body, neighbour: Body, item: Body) -> np.ndarray:
    """Where `item` goes on the plate, FRUIT_GAP from `neighbour` along the plate's x axis."""
    return beside(neighbour, item.dims, dish.yaw, dish.yaw, FRUIT_GAP, base=top(dish))


def serve_demo(name, dish, container, on_dish, other, picked, extras, order, rng, *,
               hand_at, grip_yaw_deg=0.0, carry=()) -> Demo:
    """Initial scene, grasp `picked` in the box, optional carry keyframes, release it on the
    plate next to the fruit already there."""
    put_on_plate(dish, on_dish)
    fill_box(container, other, picked)
    bodies = {body.id: body for body in [*extras, dish, container, on_dish, other, picked]}
    d = Demo(name, [bodies[i] for i in order], rng, explicit_held=False, hand_at=hand_at)
    target = beside_on_plate(dish, on_dish, picked)
    d.grasp(picked.id, grip_yaw_deg=grip_yaw_deg)
    for pose in carry:
        d.hover(*pose)
    d.release(target, math.degrees(dish.yaw))
    return d


def serving() -> dict:
    rng = np.random.default_rng(5303)
    demos = [
        # Demo 1: lemon on the plate; lemon + green apple in the box; serve the green apple.
        serve_demo("demo 1: lemon on plate, serve the green apple",
                   plate("O1", 0.42, 0.25, 5), box("O2", 0.58, -0.22, -8),
                   lemon("O3", 0.0475), lemon("O4", 0.0475), apple("O5", "green", 0.06),
                   [], ["O2", "O5", "O1", "O4", "O3"], rng, hand_at=(0.50, 0.00, 0.34),
                   grip_yaw_deg=4, carry=[((0.50, 0.02, 0.24), 0)]),
        # Demo 2: green apple on the plate; green apple + lemon in the box; serve the lemon.
        serve_demo("demo 2: green apple on plate, serve the lemon",
                   plate("O3", 0.60, 0.23, -3), box("O1", 0.40, -0.24, 12),
                   apple("O2", "green", 0.055), apple("O5", "green", 0.055), lemon("O4", 0.045),
                   [], ["O1", "O2", "O3", "O4", "O5"], rng, hand_at=(0.48, 0.00, 0.33),
                   grip_yaw_deg=-2),
        # Demo 3: red apple on the plate; red apple + banana in the box; serve the banana.
        serve_demo("demo 3: red apple on plate, serve the banana, white cup aside",
                   plate("O4", 0.46, 0.26, 0), box("O2", 0.62, -0.19, 4),
                   apple("O1", "red", 0.0625), apple("O5", "red", 0.0625), banana("O3", 0.075),
                   [Body("O6", attrs("kitchen tool", "cup", "white", "cylinder", 0.08),
                         on_table(0.84, 0.06, (0.08,) * 3), 0.0, (0.08, 0.08, 0.08))],
                   ["O6", "O4", "O3", "O1", "O2", "O5"], rng, hand_at=(0.55, 0.00, 0.35),
                   grip_yaw_deg=2),
    ]

    files = {"serving/demonstrations.json": demonstrations_json(demos)}

    # Scene 1: lemon on the plate; orange + lemon in the box.
    dish, container = plate("O1", 0.45, 0.25, 0), box("O2", 0.58, -0.21, 6)
    on_dish, box_lemon, box_orange = lemon("O3", 0.05), lemon("O4", 0.05), orange("O5", 0.065)
    put_on_plate(dish, on_dish)
    fill_box(container, box_lemon, box_orange)
    files["serving/scenes/scene1.json"] = scene_json(
        shuffled([dish, container, on_dish, box_lemon, box_orange], rng), rng)

    # Scene 2: two boxes; A: red + green apple, B: green apple + orange; orange on the plate.
    dish, box_a, box_b = plate("O1", 0.55, 0.26, 0), box("O2", 0.34, -0.22, -5), box("O3", 0.76, -0.22, 8)
    on_dish = orange("O4", 0.06)
    a_red, a_green = apple("O5", "red", 0.055), apple("O6", "green", 0.05)
    b_orange, b_green = orange("O7", 0.06), apple("O8", "green", 0.055)
    put_on_plate(dish, on_dish)
    fill_box(box_a, a_red, a_green)
    fill_box(box_b, b_orange, b_green)
    files["serving/scenes/scene2.json"] = scene_json(
        shuffled([dish, box_a, box_b, on_dish, a_red, a_green, b_orange, b_green], rng), rng)

    # Scene 3: banana + orange in the box; banana + orange on the table; orange on the plate.
    dish, container = plate("O1", 0.60, 0.26, 0), box("O2", 0.62, -0.22, 0)
    on_dish, box_banana, box_orange = orange("O3", 0.06), banana("O4", 0.07), orange("O5", 0.06)
    table_banana = banana("O6", 0.065)
    table_banana.position, table_banana.yaw = on_table(0.26, -0.02, table_banana.dims), deg(90)
    table_orange = orange("O7", 0.06)
    table_orange.position = beside(table_banana, table_orange.dims, 0.0, deg(90), FRUIT_GAP)
    put_on_plate(dish, on_dish)
    fill_box(container, box_orange, box_banana)
    files["serving/scenes/scene3.json"] = scene_json(
        shuffled([dish, container, on_dish, box_banana, box_orange, table_banana, table_orange],
                 rng), rng)

    # Banana on the plate: the plate fruit must be a sphere, so nothing can be served.
    dish, container = plate("O1", 0.45, 0.25, 0), box("O2", 0.58, -0.21, 0)
    on_dish, box_lemon, box_orange = banana("O3", 0.07), lemon("O4", 0.05), orange("O5", 0.06)
    put_on_plate(dish, on_dish, local_x=-0.03)
    fill_box(container, box_lemon, box_orange)
    files["serving/scenes/banana_on_plate.json"] = scene_json(
        [dish, container, on_dish, box_lemon, box_orange], rng)
    return files


# --------------------------------------------------------------------------- Figure 2

TRIANGLE, CIRCLE = (0.06, 0.06, 0.03), (0.05, 0.05, 0.02)
SHAPE_GAP = 0.015


def rectangle(id_, color, size, x, y, yaw_deg=0.0) -> Body:
    dims = (size, size, 0.02)  # flat square boards
    return Body(id_, toy(color, "rectangle", size), on_table(x, y, dims), deg(yaw_deg), dims)


def triangle(id_, color, anchor: Body, heading_deg, yaw_deg=0.0) -> Body:
    yaw = deg(yaw_deg)
    return Body(id_, toy(color, "triangle", 0.06),
                beside(anchor, TRIANGLE, yaw, deg(heading_deg), SHAPE_GAP), yaw, TRIANGLE)


def circle(id_, color, anchor: Body, heading_deg) -> Body:
    return Body(id_, toy(color, "circle", 0.05),
                beside(anchor, CIRCLE, 0.0, deg(heading_deg), SHAPE_GAP), 0.0, CIRCLE)


def figure2() -> dict:
    rng = np.random.default_rng(3506)
    demos = []

    # Demo 1: blue 0.02 next to a red triangle, onto the red 0.04; 4 keyframes.
    small = rectangle("O1", "blue", 0.02, 0.42, -0.12, 5)
    large = rectangle("O3", "red", 0.04, 0.66, 0.14, 0)
    tri = triangle("O2", "red", small, 90, 0)
    d = Demo("demo 1: blue 0.02 next to red triangle onto red 0.04", [small, tri, large], rng,
             explicit_held=False, hand_at=(0.52, 0.00, 0.32))
    d.hover((0.44, -0.10, 0.15), 5)                     # approach
    d.grasp("O1", grip_yaw_deg=0)
    d.release(on_top_of(large, small.dims), 0)
    demos.append(d)

    # Demo 2: green 0.03 next to a yellow triangle, onto the yellow 0.05; 3 keyframes.
    small = rectangle("O2", "green", 0.03, 0.60, 0.16, -10)
    large = rectangle("O1", "yellow", 0.05, 0.40, -0.16, 5)
    tri = triangle("O3", "yellow", small, 180, 15)
    d = Demo("demo 2: green 0.03 next to yellow triangle onto yellow 0.05", [large, small, tri],
             rng, explicit_held=False, hand_at=(0.50, 0.02, 0.33))
    d.grasp("O2", grip_yaw_deg=3)
    d.release(on_top_of(large, small.dims), 5)
    demos.append(d)

    # Demo 3: yellow 0.04 next to a blue triangle, onto the blue 0.06 (a green circle next
    # to it, an "other" object); 3 keyframes.
    small = rectangle("O4", "yellow", 0.04, 0.40, 0.12, 0)
    large = rectangle("O2", "blue", 0.06, 0.68, -0.14, 10)
    tri = triangle("O1", "blue", small, 0, -5)
    disc = circle("O3", "green", large, -90)
    d = Demo("demo 3: yellow 0.04 next to blue triangle onto blue 0.06, green circle by it",
             [tri, large, disc, small], rng, explicit_held=False, hand_at=(0.54, 0.00, 0.34))
    d.grasp("O4", grip_yaw_deg=-2)
    d.release(on_top_of(large, small.dims), 10)
    demos.append(d)

    # The reproduction scene of section 3.6: expected O2 (pick), O3 (place on), O1 (triangle).
    o2 = rectangle("O2", "blue", 0.02, 0.46, -0.02, 0)
    o1 = triangle("O1", "red", o2, 90, 0)
    scene = [rectangle("O4", "green", 0.05, 0.70, -0.22, 10), o1,
             rectangle("O6", "yellow", 0.03, 0.36, -0.30, -5), o2,
             rectangle("O5", "red", 0.05, 0.44, 0.32, 0), rectangle("O3", "red", 0.04, 0.72, 0.18, 20)]
    return {"figure2/demonstrations.json": demonstrations_json(demos),
            "figure2/scenes/scene.json": scene_json(scene, rng)}


# --------------------------------------------------------------------------- main

LEAF = re.compile(r"\{[^{}\[\]]*\}")  # a JSON object with no nested object or list


def write_json(path: Path, data: dict) -> None:
    """Indented JSON, with each innermost object (a position, orientation, extent or
    attribute set) kept on one line so a keyframe reads at a glance."""
    text = json.dumps(data, indent=1)
    text = LEAF.sub(lambda m: re.sub(r"\s*\n\s*", " ", m.group(0)), text)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n", encoding="utf-8")


def main() -> None:
    for task in (stacking, sorting, serving, figure2):
        for relative, data in task().items():
            write_json(HERE / relative, data)
            print(f"wrote instances/{relative}")


if __name__ == "__main__":
    main()
