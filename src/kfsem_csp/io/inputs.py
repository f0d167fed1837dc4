"""Read and validate the canonical JSON input (``docs/formats.md``).

Every check names where it failed (file, demonstration, keyframe, object),
what it found and what it expected; nothing is guessed or silently changed,
and every failure is an :class:`~kfsem_csp.errors.InputFormatError`. Files
are only ever read.

A list of objects is read in bulk first (:func:`_bulk_objects` checks its
structure and JSON types with set-of-types passes, fast enough for 100,000
objects) and the values are left to the record (:mod:`kfsem_csp.records`),
which checks them vectorised. When either refuses, the list is read again
object by object (:func:`_checked_objects`), which finds and names the
problem. Both readings give the same records (tests/test_fuzz_inputs.py
checks this), so nothing is validated twice on the common path.
"""

from __future__ import annotations

import contextlib
import math
import os
import reprlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from itertools import chain
from operator import itemgetter
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..errors import InputFormatError, KfsemError, Place
from ..records import (
    CONTINUOUS_LIMIT,
    COORDINATE_LIMIT,
    DEFAULT_EXTENT,
    DISCRETE_INTEGER_LIMIT,
    QUATERNION_TOLERANCE,
    AttributeType,
    Demonstration,
    DemonstrationSet,
    Scene,
    implied_extent,
    is_utf8,
    natural_key,
    quaternion_norms,
)
from .json_text import JsonTextProblem, decode_utf8, parse_json, read_input_text
from .yaml_text import YAML_SUFFIXES, parse_yaml, yaml_line

__all__ = [
    "CONTINUOUS_LIMIT",
    "COORDINATE_LIMIT",
    "DEFAULT_EXTENT",
    "DEMONSTRATIONS_FORMAT",
    "DISCRETE_INTEGER_LIMIT",
    "SCENE_FORMAT",
    "QUATERNION_TOLERANCE",
    "load_demonstrations",
    "load_scene",
    "demonstrations_from_dict",
    "parse_document",
    "scene_from_bytes",
    "scene_from_dict",
]

DEMONSTRATIONS_FORMAT = "kfsem.demonstrations/1"
SCENE_FORMAT = "kfsem.scene/1"
_OBJECT_KEYS = {"id", "pose", "extent", "held", "attributes"}
_NO_ATTRIBUTES: dict = {}


# --------------------------------------------------------------------------- messages


class _Short(reprlib.Repr):
    """A bounded ``repr`` for messages: no recursion on deep input, no huge ints."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel, self.maxstring, self.maxother, self.maxlist, self.maxdict = 2, 60, 60, 4, 4

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 64:  # repr() of a 5000-digit int raises ValueError
            return f"an integer of about {int(x.bit_length() * math.log10(2)) + 1} digits"
        return repr(x)


_show = _Short().repr


def _printable(text: str) -> str:
    """``text`` safe to print: a lone surrogate (e.g. from a file name) as ``\\udcff``."""
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def _at(file: object) -> Place:
    """The place of an input file, where every problem is an :class:`InputFormatError`."""
    return Place(file=file, error=InputFormatError)


# --------------------------------------------------------------------------- reading


def parse_document(text: str, source: str) -> Any:
    """The JSON of a demonstrations or scene file's text; every problem an InputFormatError."""
    try:
        return parse_json(text)
    except JsonTextProblem as problem:
        raise _unreadable(problem, source) from None


def _unreadable(problem: JsonTextProblem, source: str) -> InputFormatError:
    """The error for a file whose text is not a JSON document."""
    at = f" at line {problem.line}, column {problem.column}" if problem.line else ""
    messages = {
        "repeated_key": f"has the key {_show(problem.key)} twice in one JSON object (keys "
                        f"{_show(list(problem.keys))}). Keep one of them",
        "bom": "starts with a byte-order mark. Save it as UTF-8 without BOM",
        "syntax": f"is not valid JSON: {problem.detail}{at}. Fix the JSON syntax there.",
        "depth": f"nests JSON arrays or objects too deeply to read ({problem.detail}{at}). "
                 "Demonstration and scene files nest at most 9 levels; check the file's "
                 "structure",
        "digits": f"has a number with too many digits{at} ({problem.detail}). Write "
                  "plausible numbers (see the format's limits)",
        "encoding": f"is not UTF-8 text: byte 0x{problem.byte:02x}{at} cannot be decoded. "
                    "Save the file as UTF-8",
        "size": f"is {problem.detail}. Check that it is the right file",
    }
    return InputFormatError(f"file '{source}' {messages[problem.reason]}")


def _read_json(path: str | os.PathLike) -> tuple[Any, str]:
    """The document of a file: JSON, or YAML for a ``.yaml`` / ``.yml`` file."""
    data, source, _ = _read_document(path)
    return data, source


def _read_document(path: str | os.PathLike) -> tuple[Any, str, str]:
    """The document of a file, its name and its text (read once: it may be a pipe)."""
    if not isinstance(path, (str, os.PathLike)):
        raise InputFormatError(f"expected a file path (str or pathlib.Path), got "
                               f"{type(path).__name__}. Pass the file's path; for an "
                               "already parsed document use *_from_dict")
    source = str(path)
    shown = _printable(source)
    try:
        text = read_input_text(path)
    except FileNotFoundError:
        raise InputFormatError(f"file '{shown}' does not exist. Check the path.") from None
    except KfsemError:  # a bad input limit in the environment
        raise
    except (OSError, ValueError) as error:  # ValueError: e.g. a NUL in the path
        raise InputFormatError(f"file '{shown}' cannot be read: {error}. Check the path "
                               "and its permissions.") from None
    except JsonTextProblem as problem:
        raise _unreadable(problem, shown) from None
    return _parsed(text, source, shown), source, text


def _parsed(text: str, path: str, shown: str) -> Any:
    """A file's text as a document: YAML for a ``.yaml`` / ``.yml`` path, else JSON."""
    if Path(path).suffix.lower() in YAML_SUFFIXES:
        return parse_yaml(text, shown)
    return parse_document(text, shown)


def scene_from_bytes(data: bytes, *, source: str) -> Scene:
    """A scene file's bytes, read as :func:`load_scene` reads the file ``source`` (JSON,
    or YAML when its name ends so); for a file read elsewhere, as a batch worker is sent."""
    shown = _printable(source)
    try:
        text = decode_utf8(data)
    except JsonTextProblem as problem:
        raise _unreadable(problem, shown) from None
    document = _parsed(text, source, shown)
    with _yaml_lines(source, text):
        return scene_from_dict(document, source=source)


@contextlib.contextmanager
def _yaml_lines(path: str | os.PathLike, text: str) -> Iterator[None]:
    """For a YAML file, add to an error the line of the demonstration, keyframe or object
    it names (JSON files are read by position-free parsing: their errors name the place)."""
    try:
        yield
    except InputFormatError as error:
        place = error.place
        named = (place.demonstration, place.keyframe, place.object_id)
        if named == (None, None, None) or Path(path).suffix.lower() not in YAML_SUFFIXES:
            raise
        line = yaml_line(text, *named)
        if line is None:
            raise
        raise InputFormatError(f"{error} (line {line} of the YAML file)", place=place) from None


# --------------------------------------------------------------------------- values


def _mapping(value: Any, where: Place, what: str, keys: set[str], required: set[str]) -> dict:
    if not isinstance(value, Mapping):
        raise where.fail(f"{what} is {type(value).__name__}, expected a JSON object",
                         f"Write {what} as {{...}} with keys {sorted(required)}")
    odd = [k for k in value if type(k) is not str]
    if odd:
        raise where.fail(f"{what} has the non-string key {_show(odd[0])}",
                         "JSON object keys are strings")
    unknown = sorted(set(value) - keys)
    if unknown:
        raise where.fail(f"{what} has unknown key(s) {unknown}",
                         f"Allowed keys are {sorted(keys)}; check the spelling")
    missing = sorted(required - set(value))
    if missing:
        raise where.fail(f"{what} lacks {missing}", f"Add {missing} to {what}")
    return dict(value)


def _number(value: Any, where: Place, what: str, limit: float = COORDINATE_LIMIT,
            fix: str = "Write a plausible number of metres; check the units") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise where.fail(f"{what} is {_show(value)}, expected a number", "Write a plain number")
    if isinstance(value, float) and not math.isfinite(value):
        raise where.fail(f"{what} is {value!r}", "Write a finite number (no NaN or infinity)")
    if abs(value) > limit:  # exact for ints of any size: no float conversion yet
        raise where.fail(f"{what} is {_show(value)}, beyond +-{limit:g}", fix)
    return float(value)


def _text(value: Any, where: Place, what: str, *, allow_int: bool = False,
          allow_empty: bool = False) -> str:
    """A non-empty string of valid Unicode (or, if allowed, an integer written as one)."""
    if allow_int and type(value) is int and abs(value) <= DISCRETE_INTEGER_LIMIT:
        return str(value)
    if not isinstance(value, str) or not (value or allow_empty):
        kind = "string or integer" if allow_int else "string"
        raise where.fail(f"{what} is {_show(value)}", f"Write a non-empty {kind}")
    if not is_utf8(value):
        raise where.fail(f"{what} {_show(value)} contains a lone surrogate",
                         "Write it as valid Unicode text (no unpaired \\ud800-\\udfff escapes)")
    return str(value)


def _vector(value: Any, where: Place, what: str, axes: str) -> list[float]:
    data = _mapping(value, where, what, set(axes), set(axes))
    if axes == "xyzw":
        fix = "Write a unit quaternion (x, y, z, w)"
    else:
        fix = "Write a plausible number of metres; check the units"
    return [_number(data[axis], where, f"{what}.{axis}", fix=fix) for axis in axes]


def _pose(value: Any, where: Place, what: str) -> tuple[list[float], list[float]]:
    """Position and the quaternion as written (the records normalise it)."""
    data = _mapping(value, where, what, {"position", "orientation"}, {"position", "orientation"})
    position = _vector(data["position"], where, f"{what}.position", "xyz")
    quaternion = _vector(data["orientation"], where, f"{what}.orientation", "xyzw")
    norm = float(quaternion_norms(np.array(quaternion)))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise where.fail(
            f"{what}.orientation has length {norm:.6g}, expected a unit quaternion "
            f"(length 1 within {QUATERNION_TOLERANCE})",
            "Normalise the quaternion (x, y, z, w) before writing it",
        )
    return position, quaternion


def _attributes(value: Any, where: Place, schema: Mapping[str, AttributeType] | None) -> dict:
    if not isinstance(value, Mapping):
        raise where.fail(f"attributes is {type(value).__name__}, expected a JSON object",
                         "Write attributes as {\"name\": value, ...}")
    result: dict[str, Any] = {}
    for name, raw in value.items():
        name = _text(name, where, "an attribute name")
        kind = None if schema is None else schema.get(name)
        if schema is not None and kind is None:
            raise where.fail(f"attribute '{name}' is not declared",
                             f"Declare it in the file's \"attributes\" (declared: {sorted(schema)})")
        if kind == "continuous":
            result[name] = _number(raw, where, f"attribute '{name}'", CONTINUOUS_LIMIT,
                                   "Write a plausible value in the attribute's unit")
            continue
        allowed = (str, int) if kind == "discrete" else (str, int, float)
        if isinstance(raw, bool) or not isinstance(raw, allowed):
            label = "discrete attribute" if kind == "discrete" else "attribute"
            raise where.fail(f"{label} '{name}' is {_show(raw)}",
                             "A discrete value is a string or an integer" if kind == "discrete"
                             else "A value is a string, an integer or a number")
        if isinstance(raw, str):
            _text(raw, where, f"attribute '{name}'", allow_empty=True)
        elif isinstance(raw, int) and abs(raw) > DISCRETE_INTEGER_LIMIT:
            raise where.fail(f"attribute '{name}' is {_show(raw)}",
                             f"An integer value must be within +-{DISCRETE_INTEGER_LIMIT}")
        elif isinstance(raw, float) and not (abs(raw) <= CONTINUOUS_LIMIT):
            raise where.fail(f"attribute '{name}' is {raw!r}",
                             f"Write a finite number within +-{CONTINUOUS_LIMIT:g}")
        result[name] = raw
    return result


def _extent(data: dict, attributes: dict, where: Place) -> list[float]:
    if "extent" in data:
        extent = _vector(data["extent"], where, "extent", "xyz")
        if min(extent) <= 0:
            raise where.fail(f"extent is {extent}", "Every extent must be positive (metres)")
        return extent
    edge = implied_extent(attributes.get("size"))
    if edge[0] > COORDINATE_LIMIT:
        raise where.fail(f"attribute 'size' is {edge[0]:g} and stands for the missing extent, "
                         f"beyond {COORDINATE_LIMIT:g} m",
                         "Give an explicit extent or a plausible size in metres")
    return list(edge)


# --------------------------------------------------------------------------- objects


@dataclass
class _Columns:
    """One list of objects as columns, in the list's order."""

    ids: list[str]
    positions: np.ndarray  # (n, 3)
    orientations: np.ndarray  # (n, 4) as written
    extents: np.ndarray  # (n, 3)
    extent_given: np.ndarray  # (n,) bool: False where the box follows the size
    held: list[bool | None]
    attributes: dict[str, list]  # name (sorted) -> n values, None where missing


def _object(value: Any, where: Place, schema: Mapping[str, AttributeType] | None) -> dict:
    data = _mapping(value, where, "object", _OBJECT_KEYS, {"id", "pose"})
    object_id = data["id"]
    if isinstance(object_id, bool) or not isinstance(object_id, (str, int)):
        raise where.fail(f"object id is {_show(object_id)}",
                         "Give every object a string id like \"O2\"")
    object_id = _text(object_id, where, "object id", allow_int=True)
    where = where.at(object_id=object_id)
    attributes = _attributes(data.get("attributes", {}), where, schema)
    position, orientation = _pose(data["pose"], where, "pose")
    held = data.get("held")
    if held is not None and not isinstance(held, bool):
        raise where.fail(f"held is {_show(held)}", "Write held as true or false")
    return {"id": object_id, "position": position, "orientation": orientation,
            "extent": _extent(data, attributes, where), "held": held,
            "attributes": attributes}


def _checked_objects(value: Any, where: Place, schema: Mapping[str, AttributeType] | None
                     ) -> _Columns:
    """The reference reading: object by object, naming the first problem."""
    if not isinstance(value, list):
        raise where.fail(f"objects is not a list but {type(value).__name__}",
                         "Write objects as [ {object}, ... ]")
    objects = [_object(item, where, schema) for item in value]
    seen: set[str] = set()
    for obj in objects:
        if obj["id"] in seen:
            raise where.fail(f"object id '{obj['id']}' appears twice",
                             "Ids must be unique within one keyframe or scene")
        seen.add(obj["id"])
    n = len(objects)
    names = sorted({name for obj in objects for name in obj["attributes"]})
    return _Columns(
        ids=[obj["id"] for obj in objects],
        positions=np.array([o["position"] for o in objects], dtype=float).reshape(n, 3),
        orientations=np.array([o["orientation"] for o in objects], dtype=float).reshape(n, 4),
        extents=np.array([o["extent"] for o in objects], dtype=float).reshape(n, 3),
        extent_given=np.array(["extent" in item for item in value], dtype=bool).reshape(n),
        held=[o["held"] for o in objects],
        attributes={name: [o["attributes"].get(name) for o in objects] for name in names},
    )


_XYZ = itemgetter("x", "y", "z")
_XYZW = itemgetter("x", "y", "z", "w")
_NUMBER = {int, float}
_VALUE_TYPES: dict[AttributeType | None, set[type]] = {
    "discrete": {str, int}, "continuous": _NUMBER, None: {str, int, float}}


def _dicts_of(values: list, size: int) -> bool:
    return set(map(type, values)) <= {dict} and set(map(len, values)) <= {size}


def _bulk_array(rows: list[tuple], width: int) -> np.ndarray | None:
    """Rows of plain numbers (no bool, no text) as an (n, width) array, else None."""
    if not set(map(type, chain.from_iterable(rows))) <= _NUMBER:
        return None
    try:
        return np.array(rows, dtype=float).reshape(len(rows), width)
    except (OverflowError, ValueError):  # an int beyond the float range
        return None


def _bulk_column(values: list, kind: AttributeType | None) -> list | None:
    """One attribute's values (None where missing) if of the kind's types, else None.

    Values are judged by the record; only what it lets pass or what must be
    sound before the record is built is checked here: the JSON types, NaN
    (the records take it for "missing" in a continuous column and for "not a
    number" in a scene; a file may not hold it), and integers too large to
    become floats.
    """
    types = set(map(type, values)) - {type(None)}
    if not types <= _VALUE_TYPES[kind]:
        return None
    if float in types and not bool(np.isfinite(np.array(
            [v for v in values if type(v) is float], dtype=float)).all()):
        return None
    limit = CONTINUOUS_LIMIT if kind == "continuous" else DISCRETE_INTEGER_LIMIT
    if int in types and not all([abs(v) <= limit for v in values if type(v) is int]):
        return None
    if kind == "continuous" and int in types:
        return [float(v) if type(v) is int else v for v in values]
    return values


def _bulk_objects(value: Any, schema: Mapping[str, AttributeType] | None) -> _Columns | None:
    """The common case read in bulk: None as soon as the structure is unusual.

    Checks the structure and JSON types (keys, nesting, numbers are numbers)
    with set-of-types passes; the values themselves (finite, limits, unit
    quaternions, positive extents, distinct valid ids and text) are left to
    the record, which checks them vectorised. Objects whose structure passes
    here are read exactly as :func:`_checked_objects` reads them.
    """
    if type(value) is not list or not set(map(type, value)) <= {dict}:
        return None
    objects: list[dict] = value
    if not set().union(*objects) <= _OBJECT_KEYS:
        return None
    try:
        ids = list(map(itemgetter("id"), objects))
        poses = list(map(itemgetter("pose"), objects))
        if not _dicts_of(poses, 2):
            return None
        positions = list(map(itemgetter("position"), poses))
        orientations = list(map(itemgetter("orientation"), poses))
        if not (_dicts_of(positions, 3) and _dicts_of(orientations, 4)):
            return None
        xyz, xyzw = list(map(_XYZ, positions)), list(map(_XYZW, orientations))
        boxes = [o["extent"] for o in objects if "extent" in o]
        if not _dicts_of(boxes, 3):
            return None
        box_xyz = list(map(_XYZ, boxes))
    except (KeyError, TypeError):
        return None
    if not set(map(type, ids)) <= {str} or len(set(ids)) != len(ids) or "" in ids \
            or not is_utf8("".join(ids)):
        return None  # integer ids are read one by one; bad ones are named there
    position_array, quaternion_array = _bulk_array(xyz, 3), _bulk_array(xyzw, 4)
    box_array = _bulk_array(box_xyz, 3)
    if position_array is None or quaternion_array is None or box_array is None:
        return None
    held = [o.get("held") for o in objects]
    if not set(map(type, held)) <= {bool, type(None)}:
        return None
    tables = [o.get("attributes", _NO_ATTRIBUTES) for o in objects]
    if not set(map(type, tables)) <= {dict}:
        return None
    if type(None) in set(map(type, chain.from_iterable(map(dict.values, tables)))):
        return None  # a written null: None below means "missing"
    names = set().union(*tables)
    if not set(map(type, names)) <= {str}:
        return None
    if schema is not None and not names <= schema.keys():
        return None
    columns = {}
    for name in sorted(names):
        column = _bulk_column([t.get(name) for t in tables],
                              None if schema is None else schema[name])
        if column is None:
            return None
        columns[name] = column
    given = np.array(["extent" in o for o in objects], dtype=bool).reshape(len(objects))
    return _Columns(ids=ids, positions=position_array, orientations=quaternion_array,
                    extents=_bulk_extents(given, box_array, columns.get("size")),
                    extent_given=given, held=held, attributes=columns)


def _bulk_extents(given: np.ndarray, boxes: np.ndarray, sizes: list | None) -> np.ndarray:
    """Given extents, else a cube of a positive ``size``, else the default (vectorised).

    A ``size`` beyond the coordinate limit is kept: the record refuses it, and
    the per-object reading then names it.
    """
    n = len(given)
    extents = np.full((n, 3), DEFAULT_EXTENT)
    extents[given] = boxes
    if sizes is not None:
        size = np.array([v if type(v) is float or type(v) is int else np.nan for v in sizes],
                        dtype=float).reshape(n)
        with np.errstate(invalid="ignore"):
            cube = ~given & (size > 0)
        extents[cube] = size[cube, None]
    return extents


def _objects(value: Any, where: Place, schema: Mapping[str, AttributeType] | None,
             checked: bool) -> _Columns:
    """The objects' columns: in bulk if it can, else (or if ``checked``) one by one."""
    columns = None if checked else _bulk_objects(value, schema)
    return columns if columns is not None else _checked_objects(value, where, schema)


# --------------------------------------------------------------------------- documents


def _frame(data: dict, where: Place) -> str:
    frame = data.get("frame", "world")
    if not isinstance(frame, str) or not frame:
        raise where.fail(f"frame is {_show(frame)}",
                         "Write the frame's name as a string, e.g. \"world\"")
    return _text(frame, where, "frame")


def _check_format(data: Any, where: Place, expected: str, keys: set[str]) -> dict:
    if isinstance(data, Mapping) and "format" in data and data["format"] != expected:
        other = {DEMONSTRATIONS_FORMAT: "a demonstrations file (load_demonstrations)",
                 SCENE_FORMAT: "a scene file (load_scene)"}.get(data["format"]) \
            if isinstance(data["format"], str) else None
        raise where.fail(f"format is {_show(data['format'])}, expected {expected!r}",
                         f"This is {other}" if other else
                         "This version of kfsem-csp reads only that format here")
    return _mapping(data, where, "the file", keys, {"format"})


def _schema(value: Any, where: Place) -> dict[str, AttributeType]:
    if not isinstance(value, Mapping) or not value:
        raise where.fail("attributes is missing or empty",
                         "Declare every object attribute, e.g. {\"color\": \"discrete\"}")
    schema = {}
    for name, kind in value.items():
        name = _text(name, where, "a declared attribute name")
        if kind not in ("discrete", "continuous"):
            raise where.fail(f"attribute '{name}' has kind {_show(kind)}",
                             "Use \"discrete\" or \"continuous\"")
        schema[name] = kind
    return schema


def _record(where: Place, build: Callable[..., Any], fields: dict[str, Any]) -> Any:
    """Build a record from input read object by object; if it still refuses, say where."""
    try:
        return build(**fields)
    except InputFormatError as error:  # a rule only the record checks
        raise where.fail(str(error).rstrip("."), "Fix the input there") from None


def _demonstration(value: Any, where: Place, schema: dict[str, AttributeType],
                   number: int) -> Demonstration:
    try:
        return _read_demonstration(value, where, schema, number, checked=False)
    except InputFormatError:
        # The bulk reading leaves values to the record, so it may meet a later
        # problem first: read again object by object, which names the first.
        return _read_demonstration(value, where, schema, number, checked=True)


def _read_demonstration(value: Any, where: Place, schema: dict[str, AttributeType],
                        number: int, checked: bool) -> Demonstration:
    data = _mapping(value, where, "demonstration", {"name", "keyframes", "tool_frame"},
                    {"keyframes"})
    name = _text(data.get("name", f"#{number}"), where.at(demonstration=f"#{number}"),
                 "name", allow_int=True)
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
            raise at.fail(f"gripper is {_show(frame['gripper'])}", "Write \"open\" or \"closed\"")
        gripper.append(frame["gripper"] == "closed")
        per_frame.append(_objects(frame["objects"], at, schema, checked))
    fields = {"name": name, **_stack(ee, gripper, per_frame, schema, where)}
    return _record(where, Demonstration, fields) if checked else Demonstration(**fields)


def _stack(ee: list, gripper: list[bool], per_frame: list[_Columns],
           schema: dict[str, AttributeType], where: Place) -> dict[str, Any]:
    """Keyframes' columns aligned on the first keyframe's objects (the record sorts them)."""
    ids = per_frame[0].ids
    orders = []
    for k, columns in enumerate(per_frame, start=1):
        row_of = {oid: i for i, oid in enumerate(columns.ids)}
        if row_of.keys() != set(ids):
            missing = sorted(set(ids) - row_of.keys(), key=natural_key)
            extra = sorted(row_of.keys() - set(ids), key=natural_key)
            raise where.at(keyframe=k).fail(
                f"the objects differ from the first keyframe's (missing {missing}, new {extra})",
                "Every keyframe of a demonstration must list the same objects with the same ids",
            )
        orders.append(np.array([row_of[i] for i in ids], dtype=np.intp))
    shape = (len(per_frame), len(ids))

    def stacked(field: str, width: int) -> np.ndarray:
        rows = [getattr(c, field)[order] for c, order in zip(per_frame, orders)]
        return np.array(rows, dtype=float).reshape(*shape, width)

    def column(name: str, dtype: type) -> np.ndarray:
        missing = [None] * len(ids)
        rows = [[c.attributes.get(name, missing)[i] for i in order]
                for c, order in zip(per_frame, orders)]
        return np.array(rows, dtype=dtype).reshape(shape)  # float: None -> NaN

    any_held = any(h is not None for c in per_frame for h in c.held)
    return {
        "object_ids": tuple(ids),
        "ee_positions": np.array([p for p, _ in ee], dtype=float),
        "ee_orientations": np.array([q for _, q in ee], dtype=float),
        "gripper_closed": np.array(gripper, dtype=bool),
        "positions": stacked("positions", 3),
        "orientations": stacked("orientations", 4),
        "extents": stacked("extents", 3),
        "held": np.array([[bool(c.held[i]) for i in order] for c, order in zip(per_frame, orders)],
                         dtype=bool).reshape(shape) if any_held else None,
        "discrete": {n: column(n, object) for n, kind in schema.items() if kind == "discrete"},
        "continuous": {n: column(n, float) for n, kind in schema.items()
                       if kind == "continuous"},
    }


def _source(source: Any) -> str:
    if source is not None and not isinstance(source, str):
        raise InputFormatError(f"source is {type(source).__name__}. Pass the file name as a "
                               "string, or nothing")
    return _printable(source or "<memory>")


def demonstrations_from_dict(data: Any, *, source: str | None = None) -> DemonstrationSet:
    """Validate a parsed demonstrations document (see :func:`load_demonstrations`)."""
    where = _at(_source(source))
    data = _check_format(data, where, DEMONSTRATIONS_FORMAT,
                         {"format", "frame", "tool_frame", "attributes", "demonstrations"})
    schema = _schema(data.get("attributes"), where)
    frame = _frame(data, where)
    demos = data.get("demonstrations")
    if not isinstance(demos, list) or not demos:
        raise where.fail("demonstrations is missing or empty", "Record at least one demonstration")
    parsed = tuple(_demonstration(d, where, schema, i) for i, d in enumerate(demos, start=1))
    names = [d.name for d in parsed]
    duplicates = sorted({n for n in names if names.count(n) > 1}, key=natural_key)
    if duplicates:
        raise where.fail(f"demonstration name(s) {duplicates} appear more than once",
                         "Give every demonstration its own name")
    tool_frame = _tool_frame(data, [d.name for d in parsed], where)
    return _record(where, DemonstrationSet, {"demonstrations": parsed, "attributes": schema,
                                             "frame": frame, "source": source,
                                             "tool_frame": tool_frame})


def _tool_frame(data: dict, names: list[str], where: Place) -> str | None:
    """The one tool frame of every demonstration: the file's ``tool_frame``, unless a
    demonstration names its own; None when none is named.

    A demonstration's own ``tool_frame`` exists for files put together from several imports:
    all are learned as one task, so they must name one frame, and a demonstration that
    names none while another does is refused rather than guessed.
    """
    default = None if "tool_frame" not in data else _text(data["tool_frame"], where, "tool_frame")
    frames = {}
    for name, entry in zip(names, data["demonstrations"]):
        # each entry was read as a mapping already
        frames[name] = default if "tool_frame" not in entry else _text(
            entry["tool_frame"], where.at(demonstration=name), "tool_frame")
    named = sorted({f for f in frames.values() if f is not None})
    if len(named) > 1 or (named and None in frames.values()):
        shown = ", ".join(f"'{n}': {'none' if f is None else repr(f)}"
                          for n, f in frames.items())
        raise where.fail(
            f"the demonstrations' end-effector poses are of different tool frames ({shown})",
            "Demonstrations with different tool frames cannot be learned together: record "
            "them all with one tool frame (the file's tool_frame), or learn each tool "
            "frame's demonstrations on their own")
    return named[0] if named else None


def load_demonstrations(path: str | os.PathLike) -> DemonstrationSet:
    """Read a demonstrations file in the canonical JSON format.

    Parameters
    ----------
    path
        A ``kfsem.demonstrations/1`` JSON file (``docs/formats.md``).

    Raises
    ------
    InputFormatError
        When the file is unreadable or breaks the format; the message names
        the file, demonstration, keyframe and object, and how to fix it.
    """
    data, source, text = _read_document(path)
    with _yaml_lines(path, text):
        return demonstrations_from_dict(data, source=source)


def scene_from_dict(data: Any, *, source: str | None = None) -> Scene:
    """Validate a parsed scene document (see :func:`load_scene`)."""
    where = _at(_source(source))
    data = _check_format(data, where, SCENE_FORMAT,
                         {"format", "frame", "stamp", "objects", "transform"})
    if "objects" not in data:
        raise where.fail("the file lacks 'objects'",
                         "List the scene's objects, or write \"objects\": [] for an empty scene")
    frame = _frame(data, where)
    transform = _transform(data["transform"], where) if "transform" in data else None
    stamp = _stamp(data["stamp"], where) if "stamp" in data else None
    objects = data["objects"]
    columns = _bulk_objects(objects, None)
    if columns is not None:
        try:
            return Scene(**_scene_fields(columns, frame, source, transform), stamp_ns=stamp)
        except InputFormatError:
            pass  # read again object by object, which names the place
    return _record(where, Scene, {**_scene_fields(_checked_objects(objects, where, None), frame,
                                                  source, transform), "stamp_ns": stamp})


def _stamp(value: Any, where: Place) -> int:
    """A scene's ``stamp`` as ROS writes a time (``{"sec": .., "nanosec": ..}``), in
    nanoseconds."""
    data = _mapping(value, where, "stamp", {"sec", "nanosec"}, {"sec", "nanosec"})
    sec, nanosec = data["sec"], data["nanosec"]
    if type(sec) is not int or sec < 0 or type(nanosec) is not int \
            or not 0 <= nanosec < 1_000_000_000:
        raise where.fail(f"stamp is {_show(value)}",
                         "Write the instant the scene was seen as ROS time: whole seconds "
                         "since 1970 (sec >= 0) and nanoseconds (0 <= nanosec < 1000000000)")
    return sec * 1_000_000_000 + nanosec


class _Transform(NamedTuple):
    """The pose of a file's frame in another frame (``to``)."""

    to: str
    position: list[float]
    orientation: list[float]


def _transform(value: Any, where: Place) -> _Transform:
    data = _mapping(value, where, "transform", {"to", "pose"}, {"to", "pose"})
    to = data["to"]
    if not isinstance(to, str) or not to:
        raise where.fail(f"transform.to is {_show(to)}", "Name the frame the scene is turned "
                         "into (the model's frame), e.g. \"base\"")
    position, orientation = _pose(data["pose"], where, "transform.pose")
    return _Transform(_text(to, where, "transform.to"), position, orientation)


def _scene_fields(columns: _Columns, frame: str, source: str | None,
                  transform: _Transform | None = None) -> dict[str, Any]:
    positions, orientations = columns.positions, columns.orientations
    if transform is not None:  # every pose moved into the frame the transform names
        # scipy.spatial costs ~0.5 s of CPU to import: only a scene with a transform pays it
        from scipy.spatial.transform import Rotation

        turn = Rotation.from_quat(np.asarray(transform.orientation, dtype=float))
        positions = np.asarray(positions, dtype=float).reshape(-1, 3)
        orientations = np.asarray(orientations, dtype=float).reshape(-1, 4)
        if len(positions):
            positions = turn.apply(positions) + np.asarray(transform.position)
            orientations = (turn * Rotation.from_quat(orientations)).as_quat()
        frame = transform.to
    return {
        "object_ids": tuple(columns.ids),  # in the file's order: the record sorts them
        "positions": positions,
        "orientations": orientations,
        "extents": columns.extents,
        "attributes": {name: tuple(values) for name, values in columns.attributes.items()},
        "frame": frame,
        "source": source,
        "extent_given": columns.extent_given,
    }


def load_scene(path: str | os.PathLike) -> Scene:
    """Read a scene file (``kfsem.scene/1``); ``held`` is checked and ignored.

    Raises
    ------
    InputFormatError
        When the file is unreadable or breaks the format (``docs/formats.md``).
    """
    data, source, text = _read_document(path)
    with _yaml_lines(path, text):
        return scene_from_dict(data, source=source)
