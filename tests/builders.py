"""Tiny builders for demonstration and scene documents used across the tests."""

from __future__ import annotations

import copy
from typing import Any

from kfsem_csp import Scene, scene_from_dict

SCHEMA = {"category": "discrete", "instance": "discrete", "color": "discrete",
          "shape": "discrete", "size": "continuous"}
DOWN = {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}
IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def pose(x: float, y: float, z: float, orientation: dict | None = None) -> dict:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": dict(orientation or IDENTITY)}


def toy(oid: str, x: float, y: float, *, color: str, shape: str, size: float,
        z: float | None = None, held: bool | None = None, extent: tuple | None = None,
        **extra: Any) -> dict:
    """A toy standing on the table (z = size / 2 unless given)."""
    attributes = {"category": "toy", "instance": "geometric", "color": color,
                  "shape": shape, "size": size, **extra}
    obj = {"id": oid, "pose": pose(x, y, size / 2 if z is None else z),
           "attributes": attributes}
    if extent is not None:
        obj["extent"] = {"x": extent[0], "y": extent[1], "z": extent[2]}
    if held is not None:
        obj["held"] = held
    return obj


def keyframe(ee: tuple[float, float, float], gripper: str, objects: list[dict]) -> dict:
    return {"end_effector": pose(*ee, DOWN), "gripper": gripper,
            "objects": copy.deepcopy(objects)}


def moved(objects: list[dict], oid: str, x: float, y: float, z: float) -> list[dict]:
    """A copy of ``objects`` with one object moved."""
    result = copy.deepcopy(objects)
    for obj in result:
        if obj["id"] == oid:
            obj["pose"]["position"] = {"x": x, "y": y, "z": z}
    return result


def _half_height(obj: dict) -> float:
    if "extent" in obj:
        return obj["extent"]["z"] / 2
    return obj["attributes"]["size"] / 2


def pick_and_place(objects: list[dict], pick: str, onto: str, *, extra: int = 0) -> list[dict]:
    """Keyframes of picking ``pick`` and putting it on top of ``onto``.

    ``extra`` task-unimportant keyframes (the hand hovering) follow the grasp.
    Grasp state is left to the gripper (no ``held`` key).
    """
    by_id = {o["id"]: o for o in objects}
    p, t = by_id[pick], by_id[onto]
    px, py, pz = (p["pose"]["position"][k] for k in "xyz")
    tx, ty, tz = (t["pose"]["position"][k] for k in "xyz")
    half_p, half_t = _half_height(p), _half_height(t)
    frames = [keyframe((0.3, 0.0, 0.4), "open", objects)]
    frames.append(keyframe((px, py, pz + 0.01), "closed", objects))
    lifted = moved(objects, pick, px, py, pz + 0.2)
    frames += [keyframe((px, py, pz + 0.21), "closed", lifted) for _ in range(extra)]
    placed = moved(objects, pick, tx, ty, tz + half_t + half_p)
    frames.append(keyframe((tx, ty, tz + half_t + half_p + 0.01), "open", placed))
    return frames


def demonstrations(*demos: list[dict], schema: dict | None = None) -> dict:
    return {"format": "kfsem.demonstrations/1", "frame": "world",
            "attributes": dict(schema or SCHEMA),
            "demonstrations": [{"name": f"demo {i}", "keyframes": frames}
                               for i, frames in enumerate(demos, start=1)]}


def scene(objects: list[dict]) -> dict:
    return {"format": "kfsem.scene/1", "frame": "world", "objects": copy.deepcopy(objects)}


def stacking_document() -> dict:
    """Three cube-on-cylinder demonstrations in red, blue and green."""
    demos = []
    for i, color in enumerate(["red", "blue", "green"]):
        objects = [toy("A", 0.4, -0.2 + 0.05 * i, color=color, shape="cube", size=0.04),
                   toy("B", 0.5, 0.2, color=color, shape="cylinder", size=0.03)]
        demos.append(pick_and_place(objects, "A", "B", extra=i))
    return demonstrations(*demos)


def scene_of(*objects: dict) -> Scene:
    """A loaded scene of the given objects."""
    return scene_from_dict(scene(list(objects)))


def cube(oid: str, color: str, x: float = 0.4, y: float = -0.2, **extra: Any) -> dict:
    return toy(oid, x, y, color=color, shape="cube", size=0.04, **extra)


def cylinder(oid: str, color: str, x: float = 0.6, y: float = 0.2, **extra: Any) -> dict:
    return toy(oid, x, y, color=color, shape="cylinder", size=0.03, **extra)


def nested(depth: int) -> list:
    """``depth`` lists inside each other: JSON nested that deep."""
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


def red_cube_document() -> dict:
    """Three demonstrations picking the red cube A, with a blue and a green cube beside it,
    onto the cylinder B (blue, green, yellow): the cube's colour was red by chance."""
    demos = []
    for i in range(3):
        objects = [toy("A", 0.4, -0.2 + 0.02 * i, color="red", shape="cube", size=0.04),
                   toy("C", 0.3, -0.3, color="blue", shape="cube", size=0.04),
                   toy("D", 0.2, -0.4, color="green", shape="cube", size=0.04),
                   toy("B", 0.6, 0.2, color=["blue", "green", "yellow"][i], shape="cylinder",
                       size=0.03)]
        demos.append(pick_and_place(objects, "A", "B"))
    return demonstrations(*demos)


def sorting_objects() -> list[dict]:
    """A red area with a 4 cm toy M on it, and a 3 cm toy S on the table to put beside M."""
    return [toy("R", 0.5, 0.0, color="red", shape="rectangle", size=0.27, z=0.0025,
                extent=(0.27, 0.12, 0.005), category="area", instance="table_area"),
            toy("M", 0.45, 0.0, color="blue", shape="cube", size=0.04, z=0.025),
            toy("S", 0.3, -0.3, color="green", shape="cube", size=0.03)]


def put_beside(objects: list[dict], gap: float, lift: float) -> list[dict]:
    """S grasped and released on the area, ``gap`` m beside M, recorded ``lift`` m too high."""
    x, z = 0.45 + 0.02 + gap + 0.015, 0.005 + 0.015 + lift
    return [keyframe((0.3, 0, 0.4), "open", objects),
            keyframe((0.3, -0.3, 0.03), "closed", objects),
            keyframe((x, 0.0, z + 0.02), "open", moved(objects, "S", x, 0.0, z))]

