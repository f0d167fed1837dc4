"""Records of loaded input: demonstrations and scenes as read-only arrays.

Arrays, not per-object records, because every later stage is vectorised over
objects and keyframes. Quaternions are (x, y, z, w), the order scipy and ROS
use. Discrete attribute values are kept as given (strings or integers) in
object arrays, with ``None`` where an object does not have the attribute;
continuous values are floats with NaN where missing.

Every record validates itself on construction, whoever builds it (the loader
or a caller), and keeps its own read-only, C-contiguous float64 copies: the
caller's arrays are never frozen or aliased. Objects are stored in the total
order of :func:`natural_key`. A record that breaks a rule raises
:class:`~kfsem_csp.errors.InputFormatError` naming the record, the field and,
where there is one, the object and keyframe.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal, TypeVar

import numpy as np

from .errors import InputFormatError, KfsemError, Place

__all__ = [
    "AttributeType",
    "COORDINATE_LIMIT",
    "CONTINUOUS_LIMIT",
    "DISCRETE_INTEGER_LIMIT",
    "QUATERNION_TOLERANCE",
    "Demonstration",
    "DemonstrationSet",
    "Scene",
    "keyframe_scene",
    "natural_key",
]

AttributeType = Literal["discrete", "continuous"]
_T = TypeVar("_T")

#: Largest plausible magnitude (m) of a position coordinate or an extent. Far
#: beyond any robot cell; larger values are recording errors, and values near
#: the float limit break the spatial index (k-d tree) later.
COORDINATE_LIMIT = 1e6
#: Largest magnitude of a continuous attribute value (in the attribute's unit).
CONTINUOUS_LIMIT = 1e12
#: Largest magnitude of an integer discrete value: 2**53 - 1, the largest
#: integer every JSON reader (and a float) holds exactly.
DISCRETE_INTEGER_LIMIT = 2**53 - 1
#: A quaternion is accepted when its length is within this of 1, then normalised.
QUATERNION_TOLERANCE = 1e-3
#: Edge (m) of the cube assumed for an object with neither extent nor size.
DEFAULT_EXTENT = 0.05


def implied_extent(size: Any) -> tuple[float, float, float]:
    """The box of an object whose file gives no extent: a cube of its ``size`` when that is
    a positive number, else :data:`DEFAULT_EXTENT` on every side."""
    if isinstance(size, bool) or not isinstance(size, (int, float)) or not size > 0:
        return (DEFAULT_EXTENT,) * 3
    return (float(size),) * 3

# Only ASCII digits: '\d' also matches e.g. '²', which int() cannot read.
_DIGITS = re.compile(r"([0-9]+)")


def natural_key(text: str) -> tuple:
    """Total-order sort key that puts 'O2' before 'O10'.

    The id is split into text and runs of ASCII digits; each run compares by
    its value, as (number of significant digits, digits) so there is no int
    conversion and no length limit, and text compares by code point. The key
    is ``((text, n_digits, digits, text, ...), id)``: ties between equal
    values written differently ('O01', 'O1') are broken by the raw id, so
    distinct ids never compare equal. Flat, because sorting 100,000 ids by
    nested keys is twice as slow.
    """
    parts = _DIGITS.split(text)
    if len(parts) == 3:  # the usual 'O12': one run of digits
        digits = parts[1].lstrip("0")
        return ((parts[0], len(digits), digits, parts[2]), text)
    flat: list[Any] = [parts[0]]
    for i in range(1, len(parts), 2):  # re.split alternates text and digit runs
        digits = parts[i].lstrip("0")
        flat += (len(digits), digits, parts[i + 1])
    return (tuple(flat), text)


# --------------------------------------------------------------------------- checks


def _fail(record: str, field: str, problem: str, fix: str) -> KfsemError:
    return Place(header=record, field=field, error=InputFormatError).fail(problem, fix)


def is_utf8(text: str) -> bool:
    """Whether ``text`` can be written as UTF-8 (no lone surrogate such as '\\ud800')."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _first_repeat(items: Iterable[Any]) -> Any:
    """The first item seen twice (the caller knows there is one)."""
    seen = set()
    for item in items:
        if item in seen:
            return item
        seen.add(item)
    raise ValueError("no item repeats")


def _text(value: Any, record: str, field: str) -> str:
    if type(value) is not str or not value:
        raise _fail(record, field, f"is {value!r}", "Expected a non-empty string")
    if not is_utf8(value):
        raise _fail(record, field, f"{value!r} contains a lone surrogate",
                    "Write the string as valid Unicode text")
    return value


def _object_ids(value: Any, record: str) -> tuple[str, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise _fail(record, "object_ids", f"is {type(value).__name__}",
                    "Expected a sequence of distinct non-empty strings")
    ids = tuple(value)
    if not set(map(type, ids)) <= {str} or "" in ids:
        bad = next(i for i in ids if type(i) is not str or not i)
        raise _fail(record, "object_ids", f"contains {bad!r}",
                    "Expected a sequence of distinct non-empty strings")
    if not is_utf8("".join(ids)):
        bad = next(i for i in ids if not is_utf8(i))
        raise _fail(record, "object_ids", f"{bad!r} contains a lone surrogate",
                    "Write ids as valid Unicode text")
    if len(set(ids)) != len(ids):
        raise _fail(record, "object_ids", f"'{_first_repeat(ids)}' appears twice",
                    "Ids must be distinct")
    return ids


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number: not a string, and not a boolean (True is no 1.0)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def point(value: Any, what: str, error: type[KfsemError]) -> tuple[float, float, float]:
    """Three finite real numbers (x, y, z) as floats: the one point rule of every input.

    Workspaces, objectives and the CLI's points all go through here, so a string such as
    ``'1'`` or a boolean is refused the same way everywhere (see ``docs/conventions.md``).

    Parameters
    ----------
    value
        Any iterable of three numbers (a tuple, a list, a numpy array).
    what
        What the point is, to start the message, e.g. ``"Travel.start"``.
    error
        The :class:`KfsemError` subclass raised for a value that is no point.
    """
    try:  # bytes iterate as small integers, which is no point
        items = None if isinstance(value, (bytes, bytearray)) else list(value)
    except TypeError:
        items = None
    if items is None or len(items) != 3 or not all(map(is_real, items)):
        raise error(f"{what} is {value!r}; give three numbers (x, y, z) in the model's frame, "
                    "in metres")
    x, y, z = (float(v) for v in items)
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise error(f"{what} is ({x}, {y}, {z}); every coordinate must be a finite number")
    return x, y, z


def read_as(read: Callable[[Any], Any], **default: Any) -> Any:
    """A record's field that declares how its value is read: ``read`` checks what it is
    given and returns the value to store, or raises a :class:`KfsemError` that names it.

    ``default`` is ``default=`` or ``default_factory=`` of :func:`dataclasses.field`;
    :func:`read_fields` in the record's ``__post_init__`` applies the readers.
    """
    return dataclasses.field(**default, metadata={"read": read})


def read_fields(record: Any) -> None:
    """Store in each field of a frozen record what its declared reader makes of the value
    (in field order, so the first bad field is the one named)."""
    for field in dataclasses.fields(record):
        read = field.metadata.get("read")
        if read is not None:
            object.__setattr__(record, field.name, read(getattr(record, field.name)))


def _where(index: tuple[int, ...], ids: tuple[str, ...], keyed: bool) -> str:
    """' (object 'O2')' or ' (keyframe 3, object 'O2')' for an index into an array."""
    keyframe = index[0] + 1 if keyed and index else None
    index = index[1:] if keyed and index else index
    place = Place(keyframe=keyframe, object_id=ids[index[0]] if index and ids else None)
    return "" if place == Place() else f" ({place.describe()})"


def _numbers(value: Any, shape: tuple[int, ...], record: str, field: str,
             layout: str) -> np.ndarray:
    """A float64 C-contiguous copy of ``value``, of exactly ``shape`` and of numbers."""
    try:
        source = np.asarray(value)
    except (TypeError, ValueError, RecursionError) as error:  # e.g. ragged rows
        raise _fail(record, field, f"cannot be read as an array ({error})",
                    f"Expected numbers of shape {shape} ({layout})") from None
    if source.dtype.kind not in "iuf":
        raise _fail(record, field, f"holds {source.dtype} values",
                    f"Expected numbers of shape {shape} ({layout})")
    if source.size == 0 and math.prod(shape) == 0:
        source = source.reshape(shape)  # e.g. [] for a scene without objects
    array = np.array(source, dtype=np.float64, order="C", copy=True)
    if array.shape != shape:
        raise _fail(record, field, f"has shape {array.shape}",
                    f"Expected shape {shape} ({layout})")
    return array


def _first(mask: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(mask)[0])


def _bounded(array: np.ndarray, limit: float, record: str, field: str,
             ids: tuple[str, ...], keyed: bool, *, allow_nan: bool = False) -> None:
    bad = np.isinf(array) if allow_nan else ~np.isfinite(array)
    if bad.any():
        at = _first(bad)
        raise _fail(record, field, f"holds {array[at]}{_where(at, ids, keyed)}",
                    "Every value must be a finite number")
    with np.errstate(invalid="ignore"):  # NaN compares False: it passes here
        big = np.abs(array) > limit
    if big.any():
        at = _first(big)
        raise _fail(record, field, f"holds {array[at]:g}{_where(at, ids, keyed)}",
                    f"Values beyond +-{limit:g} are not plausible; check the units")


def _positions(value: Any, shape: tuple[int, ...], record: str, field: str,
               ids: tuple[str, ...], keyed: bool) -> np.ndarray:
    array = _numbers(value, shape, record, field, "x, y, z in metres")
    _bounded(array, COORDINATE_LIMIT, record, field, ids, keyed)
    return _frozen(array)


def _extents(value: Any, shape: tuple[int, ...], record: str, ids: tuple[str, ...],
             keyed: bool) -> np.ndarray:
    array = _numbers(value, shape, record, "extents", "full box size x, y, z in metres")
    _bounded(array, COORDINATE_LIMIT, record, "extents", ids, keyed)
    small = array <= 0
    if small.any():
        at = _first(small)
        raise _fail(record, "extents", f"holds {array[at]:g}{_where(at, ids, keyed)}",
                    "Every extent must be positive (metres)")
    return _frozen(array)


def quaternion_norms(q: np.ndarray) -> np.ndarray:
    """Lengths of quaternions on the last axis, summed in x, y, z, w order.

    Written out (not ``np.linalg.norm``) so the result is bit for bit what
    summing the four squares in order gives, whatever numpy's reduction does.
    """
    with np.errstate(over="ignore"):
        x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        return np.sqrt(((x * x + y * y) + z * z) + w * w)


def _orientations(value: Any, shape: tuple[int, ...], record: str, field: str,
                  ids: tuple[str, ...], keyed: bool) -> np.ndarray:
    array = _numbers(value, shape, record, field, "unit quaternions x, y, z, w")
    _bounded(array, math.inf, record, field, ids, keyed)
    norms = quaternion_norms(array)
    off = np.abs(norms - 1.0) > QUATERNION_TOLERANCE
    if off.any():
        at = _first(off)
        raise _fail(record, field, f"holds a quaternion of length {norms[at]:.6g}"
                    f"{_where(at, ids, keyed)}",
                    f"Expected unit quaternions (length 1 within {QUATERNION_TOLERANCE})")
    return _frozen(array / norms[..., None])


def _booleans(value: Any, shape: tuple[int, ...], record: str, field: str) -> np.ndarray:
    try:
        source = np.asarray(value)
    except (TypeError, ValueError, RecursionError) as error:
        raise _fail(record, field, f"cannot be read as an array ({error})",
                    f"Expected booleans of shape {shape}") from None
    if source.dtype.kind != "b":
        raise _fail(record, field, f"holds {source.dtype} values",
                    f"Expected booleans of shape {shape}")
    if source.size == 0 and math.prod(shape) == 0:
        source = source.reshape(shape)
    array = np.array(source, dtype=bool, order="C", copy=True)
    if array.shape != shape:
        raise _fail(record, field, f"has shape {array.shape}", f"Expected shape {shape}")
    return _frozen(array)


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _check_values(values: Sequence[Any], allowed: set[type], record: str, field: str,
                  ids: tuple[str, ...], keyed: bool, *, allow_nan: bool = False) -> None:
    """Raw attribute values: only ``allowed`` (exact) types, bounded numbers, valid text.

    Integers must be within :data:`DISCRETE_INTEGER_LIMIT`, floats finite (or
    NaN if ``allow_nan``) and within :data:`CONTINUOUS_LIMIT`. ``values`` is
    flat, keyframe-major when ``keyed`` (index // n is the keyframe);
    set-of-types checks keep this fast for 100,000 objects.
    """
    def where(k: int) -> str:
        n = max(len(ids), 1)
        return _where((k // n, k % n) if keyed else (k,), ids, keyed)

    types = set(map(type, values))
    if not types <= allowed:
        k = next(k for k, v in enumerate(values) if type(v) not in allowed)
        names = ", ".join(sorted(t.__name__ for t in allowed))
        raise _fail(record, field, f"holds {values[k]!r}{where(k)}",
                    f"Expected values of type {names}")
    # Comprehensions first (fast), the located loop only once something is wrong.
    def bad_float(v: float) -> bool:
        return not (abs(v) <= CONTINUOUS_LIMIT or (allow_nan and v != v))

    if float in types and any([bad_float(v) for v in values if type(v) is float]):
        k = next(k for k, v in enumerate(values) if type(v) is float and bad_float(v))
        raise _fail(record, field, f"holds {values[k]!r}{where(k)}",
                    f"A number must be finite and within +-{CONTINUOUS_LIMIT:g}")
    if int in types and not all([abs(v) <= DISCRETE_INTEGER_LIMIT for v in values
                                 if type(v) is int]):
        k = next(k for k, v in enumerate(values)
                 if type(v) is int and abs(v) > DISCRETE_INTEGER_LIMIT)
        raise _fail(record, field, f"holds an integer of {values[k].bit_length()} bits"
                    f"{where(k)}", f"An integer must be within +-{DISCRETE_INTEGER_LIMIT}")
    if str in types:
        texts = [v for v in values if type(v) is str]
        if not is_utf8("".join(texts)):
            k = next(k for k, v in enumerate(values) if type(v) is str and not is_utf8(v))
            raise _fail(record, field, f"{values[k]!r} contains a lone surrogate{where(k)}",
                        "Write values as valid Unicode text")


def _attribute_name(name: Any, record: str, field: str) -> str:
    if type(name) is not str or not name or not is_utf8(name):
        raise _fail(record, field, f"has the attribute name {name!r}",
                    "Name attributes with non-empty valid Unicode strings")
    return name


def _mapping(value: Any, record: str, field: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise _fail(record, field, f"is {type(value).__name__}",
                    "Expected a mapping from attribute name to values")
    return value


def _string_key(text: str) -> str:
    """:func:`natural_key`'s order as one string (for ids without NUL).

    Each text part ends in NUL (lower than any other character, so a shorter
    part comes first, as in the tuple); a digit run is chr(1 + its number of
    significant digits) then those digits; then NUL NUL and the raw id break
    ties. Python sorts strings several times faster than nested tuples.
    """
    parts = _DIGITS.split(text)
    if len(parts) == 3:  # the usual 'O12'
        digits = parts[1].lstrip("0")
        return f"{parts[0]}\0{chr(len(digits) + 1)}{digits}{parts[2]}\0\0{text}"
    out = [parts[0], "\0"]
    for i in range(1, len(parts), 2):
        digits = parts[i].lstrip("0")
        out += (chr(len(digits) + 1), digits, parts[i + 1], "\0")
    out += ("\0", text)
    return "".join(out)


def _order(ids: tuple[str, ...]) -> np.ndarray | None:
    """The permutation that sorts ``ids`` by :func:`natural_key`, or None if sorted."""
    longest = max(map(len, ids), default=0)
    # chr(1 + n) must stay below the surrogates; NUL is the part terminator.
    fast = longest < 0xD000 and "\0" not in "".join(ids)
    keys: list[Any] = list(map(_string_key if fast else natural_key, ids))
    if all(a < b for a, b in zip(keys, keys[1:])):
        return None
    return np.array(sorted(range(len(ids)), key=keys.__getitem__), dtype=np.intp)


# --------------------------------------------------------------------------- records


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration: m keyframes over the same n objects.

    ``object_ids[k]`` names the object on axis 1 of every per-object array.
    ``held`` is ``None`` when no object of the demonstration said ``held``
    (the grasp state is then derived from the gripper).

    On construction every field is checked (shapes (m, 3), (m, 4), (m,),
    (m, n, 3), (m, n, 4), (m, n, 3), (m, n); m >= 1; finite coordinates
    within :data:`COORDINATE_LIMIT`; unit quaternions within
    :data:`QUATERNION_TOLERANCE`, then normalised; positive extents; distinct
    string ids; discrete values ``None``, strings or integers; continuous
    values finite or NaN (missing) within :data:`CONTINUOUS_LIMIT`), copied
    read-only, and the objects are put in :func:`natural_key` order.
    """

    name: str
    object_ids: tuple[str, ...]
    ee_positions: np.ndarray  # (m, 3)
    ee_orientations: np.ndarray  # (m, 4)
    gripper_closed: np.ndarray  # (m,) bool
    positions: np.ndarray  # (m, n, 3)
    orientations: np.ndarray  # (m, n, 4)
    extents: np.ndarray  # (m, n, 3)
    held: np.ndarray | None  # (m, n) bool
    discrete: Mapping[str, np.ndarray]  # name -> (m, n) object
    continuous: Mapping[str, np.ndarray]  # name -> (m, n) float

    def __post_init__(self) -> None:
        name = _text(self.name, "Demonstration", "name")
        record = f"demonstration '{name}'"
        ids = _object_ids(self.object_ids, record)
        try:
            m = len(self.ee_positions)
        except TypeError:
            raise _fail(record, "ee_positions", f"is {type(self.ee_positions).__name__}",
                        "Expected an (m, 3) array, one row per keyframe") from None
        if m < 1:
            raise _fail(record, "ee_positions", "has no keyframes",
                        "A demonstration needs at least its first keyframe")
        n = len(ids)
        keyframes = (m, n)
        fields: dict[str, Any] = {
            "name": name,
            "ee_positions": _positions(self.ee_positions, (m, 3), record, "ee_positions",
                                       (), True),
            "ee_orientations": _orientations(self.ee_orientations, (m, 4), record,
                                             "ee_orientations", (), True),
            "gripper_closed": _booleans(self.gripper_closed, (m,), record, "gripper_closed"),
            "positions": _positions(self.positions, (*keyframes, 3), record, "positions",
                                    ids, True),
            "orientations": _orientations(self.orientations, (*keyframes, 4), record,
                                          "orientations", ids, True),
            "extents": _extents(self.extents, (*keyframes, 3), record, ids, True),
            "held": None if self.held is None
            else _booleans(self.held, keyframes, record, "held"),
            "discrete": self._discrete(record, ids, keyframes),
            "continuous": self._continuous(record, ids, keyframes),
        }
        overlap = sorted(set(fields["discrete"]) & set(fields["continuous"]))
        if overlap:
            raise _fail(record, "continuous", f"repeats the discrete attribute(s) {overlap}",
                        "An attribute is either discrete or continuous")
        order = _order(ids)
        if order is not None:
            ids = tuple(ids[i] for i in order)
            fields = _permuted(fields, order, axis=1)
        object.__setattr__(self, "object_ids", ids)
        for key, value in fields.items():
            frozen = MappingProxyType(value) if isinstance(value, dict) else value
            object.__setattr__(self, key, frozen)

    def _discrete(self, record: str, ids: tuple[str, ...],
                  shape: tuple[int, int]) -> dict[str, np.ndarray]:
        table = {}
        for name, value in _mapping(self.discrete, record, "discrete").items():
            field = f"discrete.{_attribute_name(name, record, 'discrete')}"
            try:
                array = np.array(value, dtype=object, order="C", copy=True)
            except (TypeError, ValueError, RecursionError) as error:
                raise _fail(record, field, f"cannot be read as an array ({error})",
                            f"Expected values of shape {shape}") from None
            if array.size == 0 and math.prod(shape) == 0:
                array = array.reshape(shape).copy()  # a copy owns its data, a view not
            if array.shape != shape:
                raise _fail(record, field, f"has shape {array.shape}",
                            f"Expected shape {shape} (keyframes, objects)")
            _check_values(array.ravel().tolist(), {type(None), str, int}, record, field,
                          ids, True)
            table[name] = _frozen(array)
        return table

    def _continuous(self, record: str, ids: tuple[str, ...],
                    shape: tuple[int, int]) -> dict[str, np.ndarray]:
        table = {}
        for name, value in _mapping(self.continuous, record, "continuous").items():
            field = f"continuous.{_attribute_name(name, record, 'continuous')}"
            array = _numbers(value, shape, record, field, "keyframes, objects; NaN: missing")
            _bounded(array, CONTINUOUS_LIMIT, record, field, ids, True, allow_nan=True)
            table[name] = _frozen(array)
        return table

    @property
    def n_keyframes(self) -> int:
        return int(self.ee_positions.shape[0])

    @property
    def n_objects(self) -> int:
        return len(self.object_ids)

    def attribute(self, name: str, keyframe: int, obj: int) -> object:
        """The value of one attribute (``None`` when missing)."""
        if name in self.discrete:
            return self.discrete[name][keyframe, obj]
        value = float(self.continuous[name][keyframe, obj])
        return None if np.isnan(value) else value


def _flags(value: Any, n: int, record: str, field: str) -> np.ndarray:
    """One bool per object, all True when ``value`` is None (read-only)."""
    if value is None:
        return _frozen(np.ones(n, dtype=bool))
    array = np.asarray(value)
    if array.shape != (n,) or array.dtype != bool:
        raise _fail(record, field, f"has shape {array.shape} and dtype {array.dtype}",
                    f"Expected {n} bools, one per object")
    return _frozen(array.copy())


def _permuted(fields: dict[str, Any], order: np.ndarray, axis: int) -> dict[str, Any]:
    """Every per-object array of ``fields`` reordered along ``axis`` (read-only copies)."""
    def take(value: Any) -> Any:
        if isinstance(value, np.ndarray) and value.ndim > axis:
            return _frozen(np.ascontiguousarray(np.take(value, order, axis=axis)))
        return value

    result = {}
    for key, value in fields.items():
        if key.startswith("ee_") or key == "gripper_closed":
            result[key] = value
        elif isinstance(value, dict):
            result[key] = {name: take(column) for name, column in value.items()}
        else:
            result[key] = take(value)
    return result


@dataclass(frozen=True, eq=False)
class DemonstrationSet:
    """A demonstrations file: the attribute schema and every demonstration.

    On construction: at least one :class:`Demonstration`, distinct names,
    every attribute kind ``"discrete"`` or ``"continuous"``, each
    demonstration's ``discrete``/``continuous`` tables holding exactly the
    declared attributes of that kind, a non-empty ``frame`` string (the base frame of every
    pose) and ``tool_frame`` a non-empty string or None (the frame whose poses the
    end-effector poses are; None: not recorded).
    """

    demonstrations: tuple[Demonstration, ...]
    attributes: Mapping[str, AttributeType]
    frame: str = "world"
    source: str | None = None
    tool_frame: str | None = None

    def __post_init__(self) -> None:
        record = "DemonstrationSet"
        demos = self.demonstrations
        if isinstance(demos, (str, bytes)) or not isinstance(demos, Sequence) or not demos:
            problem = "is empty" if isinstance(demos, Sequence) else f"is {type(demos).__name__}"
            raise _fail(record, "demonstrations", problem,
                        "Expected a non-empty sequence of Demonstration")
        demos = tuple(demos)
        for demo in demos:
            if not isinstance(demo, Demonstration):
                raise _fail(record, "demonstrations", f"holds a {type(demo).__name__}",
                            "Build each one as kfsem_csp.Demonstration(...)")
        names = [d.name for d in demos]
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise _fail(record, "demonstrations", f"repeats the name(s) {twice}",
                        "Give every demonstration its own name")
        schema = {}
        for name, kind in _mapping(self.attributes, record, "attributes").items():
            _attribute_name(name, record, "attributes")
            if kind not in ("discrete", "continuous"):
                raise _fail(record, "attributes", f"gives '{name}' the kind {kind!r}",
                            "Use \"discrete\" or \"continuous\"")
            schema[name] = kind
        for demo in demos:
            for kind, table in (("discrete", demo.discrete), ("continuous", demo.continuous)):
                declared = {n for n, k in schema.items() if k == kind}
                if set(table) != declared:
                    raise _fail(f"demonstration '{demo.name}'", kind,
                                f"has {sorted(table)}, but the set declares {sorted(declared)}",
                                f"Give every demonstration one column per declared {kind} "
                                "attribute")
        if self.source is not None and not isinstance(self.source, str):
            raise _fail(record, "source", f"is {type(self.source).__name__}",
                        "Expected a string (the file name) or None")
        object.__setattr__(self, "demonstrations", demos)
        object.__setattr__(self, "attributes", MappingProxyType(schema))
        object.__setattr__(self, "frame", _text(self.frame, record, "frame"))
        if self.tool_frame is not None:
            _text(self.tool_frame, record, "tool_frame")

    @property
    def discrete_attributes(self) -> tuple[str, ...]:
        return tuple(n for n, kind in self.attributes.items() if kind == "discrete")

    @property
    def continuous_attributes(self) -> tuple[str, ...]:
        return tuple(n for n, kind in self.attributes.items() if kind == "continuous")


@dataclass(frozen=True, eq=False)
class Scene:
    """A scene to reproduce a task in.

    Objects are stored sorted by id in the total order of :func:`natural_key`
    (O2 before O10; O01 before O1), so the order of the file's list never
    changes a result: a Scene built with ids in another order is sorted, with
    every array and attribute column permuted alike. Attribute values are kept
    raw (``None`` where missing; else a string, an integer within
    :data:`DISCRETE_INTEGER_LIMIT` or a finite float within
    :data:`CONTINUOUS_LIMIT`): the task model's schema decides their kind.

    On construction every field is checked (shapes (n, 3), (n, 4), (n, 3);
    finite coordinates within :data:`COORDINATE_LIMIT`; unit quaternions
    within :data:`QUATERNION_TOLERANCE`, then normalised; positive extents;
    distinct non-empty string ids; one value per object in each attribute
    column; a non-empty ``frame`` string; ``stamp_ns`` None or a whole number of
    nanoseconds >= 0) and copied read-only. ``stamp_ns`` is the instant the scene was seen
    (ROS time, nanoseconds since 1970), when its file gives one.
    """

    object_ids: tuple[str, ...]
    positions: np.ndarray  # (n, 3)
    orientations: np.ndarray  # (n, 4)
    extents: np.ndarray  # (n, 3)
    attributes: Mapping[str, tuple]  # name -> n raw values
    frame: str = "world"
    source: str | None = None
    #: (n,) bool: False where the file gave no extent, so the box follows the object's
    #: ``size`` (:func:`implied_extent`) and changes with it. None: every extent given.
    extent_given: np.ndarray | None = None
    stamp_ns: int | None = None

    def __post_init__(self) -> None:
        record = "Scene" if self.source is None else f"Scene '{self.source}'"
        if self.source is not None and not isinstance(self.source, str):
            raise _fail("Scene", "source", f"is {type(self.source).__name__}",
                        "Expected a string (the file name) or None")
        ids = _object_ids(self.object_ids, record)
        n = len(ids)
        fields: dict[str, Any] = {
            "positions": _positions(self.positions, (n, 3), record, "positions", ids, False),
            "orientations": _orientations(self.orientations, (n, 4), record, "orientations",
                                          ids, False),
            "extents": _extents(self.extents, (n, 3), record, ids, False),
            "extent_given": _flags(self.extent_given, n, record, "extent_given"),
        }
        columns = {}
        for name, column in _mapping(self.attributes, record, "attributes").items():
            field = f"attributes.{_attribute_name(name, record, 'attributes')}"
            if isinstance(column, (str, bytes, Mapping)) or not isinstance(
                    column, (Sequence, np.ndarray)):
                raise _fail(record, field, f"is {type(column).__name__}",
                            f"Expected a tuple of {n} values, one per object")
            values = tuple(column)
            if len(values) != n:
                raise _fail(record, field, f"has {len(values)} values",
                            f"Expected {n}, one per object")
            # bool and NaN are raw "not a number" values a caller may test the
            # model with; the loader never makes them (files may not hold them).
            _check_values(values, {type(None), bool, str, int, float}, record, field, ids,
                          False, allow_nan=True)
            columns[name] = values
        order = _order(ids)
        if order is not None:
            ids = tuple(ids[i] for i in order)
            fields = _permuted(fields, order, axis=0)
            rows = order.tolist()
            columns = {name: tuple(map(values.__getitem__, rows))
                       for name, values in columns.items()}
        object.__setattr__(self, "object_ids", ids)
        for key, value in fields.items():
            object.__setattr__(self, key, value)
        object.__setattr__(self, "attributes", MappingProxyType(columns))
        object.__setattr__(self, "frame", _text(self.frame, record, "frame"))
        if self.stamp_ns is not None and (type(self.stamp_ns) is not int or self.stamp_ns < 0):
            raise _fail(record, "stamp_ns", f"is {self.stamp_ns!r}",
                        "Expected a whole number of nanoseconds >= 0 (ROS time), or None")
        object.__setattr__(self, "_derived", {})

    @property
    def n_objects(self) -> int:
        return len(self.object_ids)

    def derived(self, key: Hashable, make: Callable[[], _T]) -> _T:
        """``make()``, made once per ``key`` for this scene and kept: what depends on the
        scene's values alone (its columns typed by a schema), which a scene never changes."""
        kept: dict[Hashable, Any] = self._derived  # type: ignore[attr-defined]
        if key not in kept:
            kept[key] = make()
        return kept[key]

    def index_of(self, object_id: str) -> int:
        return self.object_ids.index(object_id)


def keyframe_scene(demonstrations: DemonstrationSet, index: int, keyframe: int) -> Scene:
    """The objects of one keyframe of one demonstration, as a :class:`Scene` (the first
    keyframe's is the scene the teacher chose from)."""
    demo = demonstrations.demonstrations[index]
    n = demo.n_objects
    values = {name: tuple(demo.attribute(name, keyframe, i) for i in range(n))
              for name in demonstrations.attributes}
    return Scene(demo.object_ids, demo.positions[keyframe], demo.orientations[keyframe],
                 demo.extents[keyframe], values, frame=demonstrations.frame)
