"""Stage 1: read and validate the canonical JSON input of ``FORMAT.md``.

Every check names where it failed (file, demonstration, keyframe, object),
what it found and what it expected. Files are only ever read.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputFormatError, location
from .records import AttributeKind, Demonstration, DemonstrationSet, Scene, natural_key

__all__ = [
    "DEFAULT_EXTENT",
    "DEMONSTRATIONS_FORMAT",
    "SCENE_FORMAT",
    "QUATERNION_TOLERANCE",
    "load_demonstrations",
    "load_scene",
    "demonstrations_from_dict",
    "scene_from_dict",
]

DEMONSTRATIONS_FORMAT = "kfsem.demonstrations/1"
SCENE_FORMAT = "kfsem.scene/1"
#: A quaternion is accepted when its length is within this of 1, then normalised.
QUATERNION_TOLERANCE = 1e-3
#: Edge (m) of the cube assumed for an object with neither extent nor size.
DEFAULT_EXTENT = 0.05

_OBJECT_KEYS = {"id", "pose", "extent", "held", "attributes"}


class _Where:
    """Where the parser is, to put into error messages."""

    def __init__(self, file: object, **parts: Any) -> None:
        self.file = file
        self.parts = parts

    def at(self, **parts: Any) -> "_Where":
        return _Where(self.file, **{**self.parts, **parts})

    def fail(self, problem: str, fix: str) -> InputFormatError:
        return InputFormatError(f"{location(file=self.file, **self.parts)}: {problem}. {fix}")


def _read_json(path: str | Path) -> tuple[Any, str]:
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFormatError(f"file '{source}' does not exist. Check the path.") from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputFormatError(f"file '{source}' cannot be read: {error}.") from None
    try:
        return json.loads(text), source
    except json.JSONDecodeError as error:
        raise InputFormatError(
            f"file '{source}' is not valid JSON: {error.msg} at line {error.lineno}, "
            f"column {error.colno}. Fix the JSON syntax there."
        ) from None


def _mapping(value: Any, where: _Where, what: str, keys: set[str], required: set[str]) -> dict:
    if not isinstance(value, Mapping):
        raise where.fail(f"{what} is {type(value).__name__}, expected a JSON object",
                         f"Write {what} as {{...}} with keys {sorted(required)}")
    unknown = sorted(set(value) - keys)
    if unknown:
        raise where.fail(f"{what} has unknown key(s) {unknown}",
                         f"Allowed keys are {sorted(keys)}; check the spelling")
    missing = sorted(required - set(value))
    if missing:
        raise where.fail(f"{what} lacks {missing}", f"Add {missing} to {what}")
    return dict(value)


def _number(value: Any, where: _Where, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise where.fail(f"{what} is {value!r}, expected a number", "Write a plain number")
    if not math.isfinite(value):
        raise where.fail(f"{what} is {value!r}", "Write a finite number (no NaN or infinity)")
    return float(value)


def _vector(value: Any, where: _Where, what: str, axes: str) -> list[float]:
    data = _mapping(value, where, what, set(axes), set(axes))
    return [_number(data[axis], where, f"{what}.{axis}") for axis in axes]


def _pose(value: Any, where: _Where, what: str) -> tuple[list[float], list[float]]:
    data = _mapping(value, where, what, {"position", "orientation"}, {"position", "orientation"})
    position = _vector(data["position"], where, f"{what}.position", "xyz")
    quaternion = _vector(data["orientation"], where, f"{what}.orientation", "xyzw")
    norm = math.sqrt(sum(c * c for c in quaternion))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise where.fail(
            f"{what}.orientation has length {norm:.6g}, expected a unit quaternion "
            f"(length 1 within {QUATERNION_TOLERANCE})",
            "Normalise the quaternion (x, y, z, w) before writing it",
        )
    return position, [c / norm for c in quaternion]


def _attributes(value: Any, where: _Where, schema: Mapping[str, AttributeKind] | None) -> dict:
    if not isinstance(value, Mapping):
        raise where.fail(f"attributes is {type(value).__name__}, expected a JSON object",
                         "Write attributes as {\"name\": value, ...}")
    result = {}
    for name, raw in value.items():
        kind = None if schema is None else schema.get(name)
        if schema is not None and kind is None:
            raise where.fail(f"attribute '{name}' is not declared",
                             f"Declare it in the file's \"attributes\" (declared: {sorted(schema)})")
        if kind == "continuous":
            result[name] = _number(raw, where, f"attribute '{name}'")
        elif kind == "discrete" and (isinstance(raw, bool) or not isinstance(raw, (str, int))):
            raise where.fail(f"discrete attribute '{name}' is {raw!r}",
                             "A discrete value is a string or an integer")
        elif kind is None and (isinstance(raw, bool) or not isinstance(raw, (str, int, float))):
            raise where.fail(f"attribute '{name}' is {raw!r}",
                             "A value is a string, an integer or a number")
        elif kind is None and isinstance(raw, float) and not math.isfinite(raw):
            raise where.fail(f"attribute '{name}' is {raw!r}", "Write a finite number")
        else:
            result[name] = raw
    return result


def _extent(data: dict, attributes: dict, where: _Where) -> list[float]:
    if "extent" in data:
        extent = _vector(data["extent"], where, "extent", "xyz")
        if min(extent) <= 0:
            raise where.fail(f"extent is {extent}", "Every extent must be positive (metres)")
        return extent
    size = attributes.get("size")
    if isinstance(size, (int, float)) and not isinstance(size, bool) and size > 0:
        return [float(size)] * 3
    return [DEFAULT_EXTENT] * 3


def _object(value: Any, where: _Where, schema: Mapping[str, AttributeKind] | None,
            allow_held: bool) -> dict:
    data = _mapping(value, where, "object", _OBJECT_KEYS, {"id", "pose"})
    object_id = data["id"]
    if isinstance(object_id, bool) or not isinstance(object_id, (str, int)):
        raise where.fail(f"object id is {object_id!r}", "Give every object a string id like \"O2\"")
    object_id = str(object_id)
    where = where.at(object_id=object_id)
    attributes = _attributes(data.get("attributes", {}), where, schema)
    position, orientation = _pose(data["pose"], where, "pose")
    held = data.get("held")
    if held is not None and not isinstance(held, bool):
        raise where.fail(f"held is {held!r}", "Write held as true or false")
    return {"id": object_id, "position": position, "orientation": orientation,
            "extent": _extent(data, attributes, where), "held": held if allow_held else None,
            "attributes": attributes}


def _objects(value: Any, where: _Where, schema, allow_held: bool) -> list[dict]:
    if not isinstance(value, list):
        raise where.fail("objects is not a list", "Write objects as [ {object}, ... ]")
    objects = [_object(item, where, schema, allow_held) for item in value]
    seen: set[str] = set()
    for obj in objects:
        if obj["id"] in seen:
            raise where.fail(f"object id '{obj['id']}' appears twice",
                             "Ids must be unique within one keyframe or scene")
        seen.add(obj["id"])
    return objects


def _frame(data: dict, where: _Where) -> str:
    frame = data.get("frame", "world")
    if not isinstance(frame, str) or not frame:
        raise where.fail(f"frame is {frame!r}", "Write the frame's name as a string, e.g. \"world\"")
    return frame


def _check_format(data: Any, where: _Where, expected: str, keys: set[str]) -> dict:
    if isinstance(data, Mapping) and "format" in data and data["format"] != expected:
        raise where.fail(f"format is {data['format']!r}, expected {expected!r}",
                         "This version of kfsem-csp reads only that format here")
    return _mapping(data, where, "the file", keys, {"format"})


def _schema(value: Any, where: _Where) -> dict[str, AttributeKind]:
    if not isinstance(value, Mapping) or not value:
        raise where.fail("attributes is missing or empty",
                         "Declare every object attribute, e.g. {\"color\": \"discrete\"}")
    for name, kind in value.items():
        if kind not in ("discrete", "continuous"):
            raise where.fail(f"attribute '{name}' has kind {kind!r}",
                             "Use \"discrete\" or \"continuous\"")
    return dict(value)


def _demonstration(value: Any, where: _Where, schema: dict[str, AttributeKind],
                   number: int) -> Demonstration:
    data = _mapping(value, where, "demonstration", {"name", "keyframes"}, {"keyframes"})
    name = str(data.get("name", f"#{number}"))
    where = where.at(demonstration=name)
    frames = data["keyframes"]
    if not isinstance(frames, list) or not frames:
        raise where.fail("keyframes is empty or not a list",
                         "A demonstration needs at least its first keyframe (the scene before it)")
    ee, gripper, per_frame = [], [], []
    for k, frame_value in enumerate(frames, start=1):
        at = where.at(keyframe=k)
        frame = _mapping(frame_value, at, "keyframe", {"end_effector", "gripper", "objects"},
                         {"end_effector", "gripper", "objects"})
        ee.append(_pose(frame["end_effector"], at, "end_effector"))
        if frame["gripper"] not in ("open", "closed"):
            raise at.fail(f"gripper is {frame['gripper']!r}", "Write \"open\" or \"closed\"")
        gripper.append(frame["gripper"] == "closed")
        per_frame.append(_objects(frame["objects"], at, schema, allow_held=True))
    return _stack(name, ee, gripper, per_frame, schema, where)


def _stack(name, ee, gripper, per_frame, schema, where: _Where) -> Demonstration:
    ids = tuple(sorted((obj["id"] for obj in per_frame[0]), key=natural_key))
    order = []
    for k, objects in enumerate(per_frame, start=1):
        by_id = {obj["id"]: obj for obj in objects}
        if set(by_id) != set(ids):
            missing = sorted(set(ids) - set(by_id), key=natural_key)
            extra = sorted(set(by_id) - set(ids), key=natural_key)
            raise where.at(keyframe=k).fail(
                f"the objects differ from the first keyframe's (missing {missing}, new {extra})",
                "Every keyframe of a demonstration must list the same objects with the same ids",
            )
        order.append([by_id[i] for i in ids])
    any_held = any(obj["held"] is not None for objects in order for obj in objects)
    discrete = {n: np.array([[o["attributes"].get(n) for o in objs] for objs in order],
                            dtype=object).reshape(len(order), len(ids))
                for n, kind in schema.items() if kind == "discrete"}
    continuous = {n: np.array([[o["attributes"].get(n, np.nan) for o in objs] for objs in order],
                              dtype=float).reshape(len(order), len(ids))
                  for n, kind in schema.items() if kind == "continuous"}
    shape = (len(order), len(ids))
    return Demonstration(
        name=name,
        object_ids=ids,
        ee_positions=np.array([p for p, _ in ee], dtype=float),
        ee_orientations=np.array([q for _, q in ee], dtype=float),
        gripper_closed=np.array(gripper, dtype=bool),
        positions=np.array([[o["position"] for o in objs] for objs in order], dtype=float).reshape(*shape, 3),
        orientations=np.array([[o["orientation"] for o in objs] for objs in order], dtype=float).reshape(*shape, 4),
        extents=np.array([[o["extent"] for o in objs] for objs in order], dtype=float).reshape(*shape, 3),
        held=np.array([[bool(o["held"]) for o in objs] for objs in order], dtype=bool).reshape(shape)
        if any_held else None,
        discrete=discrete,
        continuous=continuous,
    )


def demonstrations_from_dict(data: Any, *, source: str | None = None) -> DemonstrationSet:
    """Validate a parsed demonstrations document (see :func:`load_demonstrations`)."""
    where = _Where(source or "<memory>")
    data = _check_format(data, where, DEMONSTRATIONS_FORMAT,
                         {"format", "frame", "attributes", "demonstrations"})
    schema = _schema(data.get("attributes"), where)
    demos = data.get("demonstrations")
    if not isinstance(demos, list) or not demos:
        raise where.fail("demonstrations is missing or empty", "Record at least one demonstration")
    parsed = tuple(_demonstration(d, where, schema, i) for i, d in enumerate(demos, start=1))
    names = [d.name for d in parsed]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise where.fail(f"demonstration name(s) {duplicates} appear more than once",
                         "Give every demonstration its own name")
    return DemonstrationSet(demonstrations=parsed, attributes=schema,
                            frame=_frame(data, where), source=source)


def load_demonstrations(path: str | Path) -> DemonstrationSet:
    """Read a demonstrations file in the canonical JSON format.

    Parameters
    ----------
    path
        A ``kfsem.demonstrations/1`` JSON file.

    Raises
    ------
    InputFormatError
        When the file breaks ``FORMAT.md``; the message names the file,
        demonstration, keyframe and object, and how to fix it.
    """
    data, source = _read_json(path)
    return demonstrations_from_dict(data, source=source)


def scene_from_dict(data: Any, *, source: str | None = None) -> Scene:
    """Validate a parsed scene document (see :func:`load_scene`)."""
    where = _Where(source or "<memory>")
    data = _check_format(data, where, SCENE_FORMAT, {"format", "frame", "objects"})
    objects = sorted(_objects(data.get("objects", []), where, None, allow_held=False),
                     key=lambda obj: natural_key(obj["id"]))
    names = sorted({name for obj in objects for name in obj["attributes"]})
    n = len(objects)
    return Scene(
        object_ids=tuple(obj["id"] for obj in objects),
        positions=np.array([o["position"] for o in objects], dtype=float).reshape(n, 3),
        orientations=np.array([o["orientation"] for o in objects], dtype=float).reshape(n, 4),
        extents=np.array([o["extent"] for o in objects], dtype=float).reshape(n, 3),
        attributes={name: tuple(o["attributes"].get(name) for o in objects) for name in names},
        frame=_frame(data, where),
        source=source,
    )


def load_scene(path: str | Path) -> Scene:
    """Read a scene file (``kfsem.scene/1``); ``held`` is accepted and ignored."""
    data, source = _read_json(path)
    return scene_from_dict(data, source=source)
