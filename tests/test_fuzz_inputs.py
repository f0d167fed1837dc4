"""Fuzzing the demonstration and scene readers with mutated bundled inputs (Hypothesis).

Every mutation of ``instances/*/demonstrations.json`` and
``instances/*/scenes/*.json`` (a value at a random place replaced by a wrong
type, NaN, infinity, a huge integer, deep nesting, a lone surrogate or
another value of the document; a key removed or renamed; quaternions zeroed,
stretched or cut short; extents negative or huge; ids duplicated; lists
emptied; objects shuffled; the file's bytes damaged) either loads or is
rejected with a :class:`KfsemError` whose message names a place; never
another exception. Both readings of an object list (in bulk, and object by
object) give the same records or the same error. A demonstrations document
that loads is learned from, which may only succeed or raise a KfsemError.

Profiles (registered here, applied per test, not loaded globally): the
default is derandomized and small (60 examples per test, under a second each);
``KFSEM_HYPOTHESIS_PROFILE=fuzz-long`` runs 5,000 random examples per test.
"""

from __future__ import annotations

import contextlib
import copy
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from builders import nested
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from kfsem_csp import (
    KfsemError,
    demonstrations_from_dict,
    learn,
    load_demonstrations,
    load_scene,
    scene_from_dict,
)
from kfsem_csp.io import inputs  # its two readings of an object list, compared on purpose

ROOT = Path(__file__).resolve().parent.parent
# As text: json.loads gives a fresh copy faster than copy.deepcopy.
DEMONSTRATIONS = {p.parent.name: p.read_text(encoding="utf-8")
                  for p in sorted((ROOT / "instances").glob("*/demonstrations.json"))}
SCENES = {f"{p.parent.parent.name}/{p.stem}": p.read_text(encoding="utf-8")
          for p in sorted((ROOT / "instances").glob("*/scenes/*.json"))}
FILES = {str(p.relative_to(ROOT)): p.read_bytes()
         for p in sorted((ROOT / "instances").glob("*/demonstrations.json"))
         + sorted((ROOT / "instances").glob("*/scenes/*.json"))}

_HEALTH = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much]
settings.register_profile("inputs-fuzz-default", derandomize=True, max_examples=60,
                          deadline=None, database=None, suppress_health_check=_HEALTH)
settings.register_profile("inputs-fuzz-long", derandomize=False, max_examples=5000,
                          deadline=None, database=None, suppress_health_check=_HEALTH)
PROFILE = settings.get_profile(
    "inputs-fuzz-long" if os.environ.get("KFSEM_HYPOTHESIS_PROFILE") == "fuzz-long"
    else "inputs-fuzz-default")

#: Every loader message starts with the file, then where in it, or what is wrong with it.
PLACE = re.compile(r"file '(?P<file>[^']*)'(?::|, (?:demonstration|keyframe|object) "
                   r"| (?:is|nests|has|starts|does|cannot) )")


# --------------------------------------------------------------------------- values


VOCABULARY = [
    "", "x", "O1", "O01", "O1 ", "O²", "A01", "red", "cube", "toy", "open", "closed", "half",
    "discrete", "continuous", "world", "base", "kfsem.scene/1", "kfsem.demonstrations/1",
    "kfsem.model/1", "size", "color", "\ud800", "O\udfff", "\udc80\udc80", "0.04", "1e999",
]
KEYS = ["x", "y", "z", "w", "id", "pose", "position", "orientation", "extent", "held",
        "attributes", "format", "frame", "name", "keyframes", "objects", "gripper",
        "end_effector", "size", "color", "colour", "\ud800", ""]
BIG = [2**53 - 1, 2**53, 10**6, 10**6 + 1, 10**12 + 1, 2**63, -(2**64), 10**20, 10**400,
       -(10**400), 10**5000]
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 3), st.sampled_from(BIG),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e6, 1e6 + 1, 1e12, 1e13, 1e308, -1e308, 0.5]),
    st.sampled_from(VOCABULARY), st.text(max_size=4),
)
QUATERNIONS = [
    {"x": 0, "y": 0, "z": 0, "w": 0}, {"x": 0, "y": 0, "z": 0, "w": 2},
    {"x": 0.0, "y": 1.0}, {"x": 0, "y": 0, "z": 0, "w": 1.0009}, {"x": 0, "y": 0, "z": 0, "w": 1.0011},
    {"x": 0.5, "y": 0.5, "z": 0.5, "w": 0.5}, {"x": 0, "y": 0, "z": 0, "w": -1},
    {"x": float("nan"), "y": 0, "z": 0, "w": 1}, {"x": 1e300, "y": 1e300, "z": 0, "w": 0},
    {"x": 0, "y": 0, "z": 0, "w": 1, "v": 0}, [0, 0, 0, 1], {"x": 0, "y": 0, "z": 0, "w": True},
]
EXTENTS = [{"x": -0.1, "y": 0.1, "z": 0.1}, {"x": 0, "y": 0.1, "z": 0.1},
           {"x": 1e7, "y": 1, "z": 1}, {"x": 1e308, "y": 1e308, "z": 1e308},
           {"x": 5e-324, "y": 0.1, "z": 0.1}, {"x": 0.1, "y": 0.1}, None]
VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.dictionaries(st.sampled_from(KEYS), SCALARS, max_size=4),
    st.sampled_from(QUATERNIONS + EXTENTS).map(copy.deepcopy),
    st.just([]), st.just({}),
)


# --------------------------------------------------------------------------- paths


def places(document: Any) -> list[tuple[tuple, Any]]:
    """(path, value) of every value below the root, in document order.

    Not below 10 levels (the formats nest 9): a 100,000-deep list would
    otherwise give 100,000 paths of up to 100,000 keys each.
    """
    found: list[tuple[tuple, Any]] = []
    stack: list[tuple[tuple, Any]] = [((), document)]
    while stack:
        path, value = stack.pop()
        if len(path) >= 10:
            continue
        for key, child in (value.items() if isinstance(value, dict) else enumerate(value)):
            entry = (path + (key,), child)
            found.append(entry)
            if isinstance(child, (dict, list)):  # only containers have children to visit
                stack.append(entry)
    return found


def parent(document: Any, path: tuple) -> Any:
    for key in path[:-1]:
        document = document[key]
    return document


def get(document: Any, path: tuple) -> Any:
    return parent(document, path)[path[-1]]


def _path(data, document, where: Callable[[tuple, Any], bool] | None = None) -> tuple | None:
    pool = [p for p, v in places(document) if where is None or where(p, v)]
    return pool[data.draw(st.integers(0, len(pool) - 1), label="path")] if pool else None


def _object_lists(document: Any) -> list[list]:
    """Every "objects" list (one per keyframe, or the scene's)."""
    return [v for p, v in places(document) if p[-1] == "objects" and isinstance(v, list)]


# ----------------------------------------------------------------------- mutations


def replace(data, document) -> None:
    path = _path(data, document)
    if path is not None:
        parent(document, path)[path[-1]] = data.draw(VALUES, label="new value")


def deepen(data, document) -> None:
    """Nesting far beyond any format level (drawn as a depth, built afterwards)."""
    path = _path(data, document)
    if path is not None:
        depth = data.draw(st.sampled_from([40, 1500, 100_000]), label="depth")
        parent(document, path)[path[-1]] = nested(depth)


def remove(data, document) -> None:
    path = _path(data, document)
    if path is not None:
        del parent(document, path)[path[-1]]


def rename(data, document) -> None:
    path = _path(data, document)
    if path is not None and isinstance(parent(document, path), dict):
        holder = parent(document, path)
        holder[data.draw(st.sampled_from(KEYS), label="new key")] = holder.pop(path[-1])


def copy_value(data, document) -> None:
    """Another value of the same document: plausible types, wrong places."""
    path, source = _path(data, document), _path(data, document)
    if path is not None and source is not None and path[:len(source)] != source \
            and source[:len(path)] != path:
        parent(document, path)[path[-1]] = copy.deepcopy(get(document, source))


def nudge(data, document) -> None:
    """A number scaled or shifted: often still valid, so learning sees odd numbers."""
    path = _path(data, document, lambda p, v: type(v) in (int, float))
    if path is not None:
        value = get(document, path)
        factor = data.draw(st.sampled_from([-1, 0, 0.5, 2, 1e3, 1e6, 1e300]), label="factor")
        shift = data.draw(st.sampled_from([0, 0.01, -0.01, 1, 1e-12]), label="shift")
        parent(document, path)[path[-1]] = value * factor + shift


def quaternion(data, document) -> None:
    path = _path(data, document, lambda p, v: p[-1] == "orientation")
    if path is not None:
        parent(document, path)[path[-1]] = copy.deepcopy(
            data.draw(st.sampled_from(QUATERNIONS), label="quaternion"))


def extent(data, document) -> None:
    path = _path(data, document, lambda p, v: p[-1] == "extent")
    if path is not None:
        value = copy.deepcopy(data.draw(st.sampled_from(EXTENTS), label="extent"))
        if value is None:
            del parent(document, path)[path[-1]]  # falls back on size, then the default
        else:
            parent(document, path)[path[-1]] = value


def duplicate_id(data, document) -> None:
    lists = [objects for objects in _object_lists(document) if len(objects) >= 2]
    if lists:
        objects = lists[data.draw(st.integers(0, len(lists) - 1), label="list")]
        i, j = data.draw(st.lists(st.integers(0, len(objects) - 1), min_size=2, max_size=2,
                                  unique=True), label="objects")
        if isinstance(objects[i], dict) and isinstance(objects[j], dict) and "id" in objects[j]:
            objects[i]["id"] = objects[j]["id"]


def duplicate_object(data, document) -> None:
    lists = [objects for objects in _object_lists(document) if objects]
    if lists:
        objects = lists[data.draw(st.integers(0, len(lists) - 1), label="list")]
        item = copy.deepcopy(objects[data.draw(st.integers(0, len(objects) - 1), label="item")])
        objects.insert(data.draw(st.integers(0, len(objects)), label="at"), item)


def empty(data, document) -> None:
    path = _path(data, document, lambda p, v: isinstance(v, (list, dict)))
    if path is not None:
        holder = get(document, path)
        holder.clear()


def surrogate(data, document) -> None:
    """A lone surrogate in a string value or a key."""
    path = _path(data, document, lambda p, v: isinstance(v, str) or isinstance(p[-1], str))
    if path is None:
        return
    bad = data.draw(st.sampled_from(["\ud800", "\udfff", "x\udc80"]), label="surrogate")
    holder, key = parent(document, path), path[-1]
    if isinstance(holder[key], str) and data.draw(st.booleans(), label="in the value"):
        holder[key] = holder[key] + bad
    elif isinstance(key, str):
        holder[key + bad] = holder.pop(key)


def shuffle(data, document) -> None:
    """Objects in another order: valid, and must give the same records."""
    lists = _object_lists(document)
    if lists:
        objects = lists[data.draw(st.integers(0, len(lists) - 1), label="list")]
        objects[:] = data.draw(st.permutations(objects), label="order")


MUTATIONS = [replace, replace, replace, deepen, remove, remove, rename, copy_value, nudge,
             nudge, quaternion, quaternion, extent, duplicate_id, duplicate_object, empty,
             surrogate, shuffle]


def mutated(data, text: str) -> Any:
    document = json.loads(text)
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        mutation = data.draw(st.sampled_from(MUTATIONS), label="mutation")
        try:
            mutation(data, document)
        except (LookupError, TypeError, AttributeError):
            pass  # an earlier mutation took away what this one edits
        except RecursionError:
            pass  # copy.deepcopy of a deep nesting an earlier mutation made
    return document


# --------------------------------------------------------------------------- checks


def assert_names_a_place(error: KfsemError, source: str) -> None:
    message = str(error)
    match = PLACE.match(message)
    assert match and match["file"] == source, message
    message.encode("utf-8")  # printable: lone surrogates are escaped, never copied


@contextlib.contextmanager
def object_by_object() -> Iterator[None]:
    """Force the per-object reading (the reference) instead of the bulk one."""
    bulk = inputs._bulk_objects
    inputs._bulk_objects = lambda value, schema: None
    try:
        yield
    finally:
        inputs._bulk_objects = bulk


def outcome(read: Callable[[Any], Any], document: Any) -> Any:
    try:
        return read(document)
    except KfsemError as error:
        return error


def _same_array(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is b
    return a.shape == b.shape and a.dtype == b.dtype and bool(
        np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))


def same_scene(a, b) -> bool:
    return (a.object_ids == b.object_ids and a.frame == b.frame and a.attributes == b.attributes
            and all(_same_array(getattr(a, f), getattr(b, f))
                    for f in ("positions", "orientations", "extents")))


def same_demonstrations(a, b) -> bool:
    if (a.attributes, a.frame, len(a.demonstrations)) != (b.attributes, b.frame,
                                                          len(b.demonstrations)):
        return False
    for x, y in zip(a.demonstrations, b.demonstrations):
        if (x.name, x.object_ids) != (y.name, y.object_ids):
            return False
        fields = ("ee_positions", "ee_orientations", "gripper_closed", "positions",
                  "orientations", "extents", "held")
        if not all(_same_array(getattr(x, f), getattr(y, f)) for f in fields):
            return False
        for table in ("discrete", "continuous"):
            tx, ty = getattr(x, table), getattr(y, table)
            if tx.keys() != ty.keys() or not all(_same_array(tx[k], ty[k]) for k in tx):
                return False
    return True


def read_both_ways(read: Callable[[Any], Any], document: Any, same: Callable) -> Any:
    """The bulk and the per-object readings agree; returns the record or the error."""
    fast = outcome(read, document)
    with object_by_object():
        reference = outcome(read, document)
    if isinstance(reference, KfsemError):
        assert isinstance(fast, KfsemError), f"bulk reading accepted: {reference}"
        assert str(fast) == str(reference)
    else:
        assert not isinstance(fast, KfsemError), f"bulk reading refused: {fast}"
        assert same(fast, reference)
    return fast


# --------------------------------------------------------------------------- tests


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory() as name:
        yield Path(name)


@PROFILE
@given(name=st.sampled_from(sorted(DEMONSTRATIONS)), data=st.data())
def test_mutated_demonstrations_load_or_name_a_place(name, data):
    document = mutated(data, DEMONSTRATIONS[name])
    result = read_both_ways(demonstrations_from_dict, document, same_demonstrations)
    if isinstance(result, KfsemError):
        assert_names_a_place(result, "<memory>")
        event("rejected")
        return
    event("loaded")
    try:
        learn(result)  # loaded-but-odd input: only a KfsemError may come out
    except KfsemError:
        event("learning refused")


@PROFILE
@given(name=st.sampled_from(sorted(SCENES)), data=st.data())
def test_mutated_scenes_load_or_name_a_place(name, data):
    document = mutated(data, SCENES[name])
    result = read_both_ways(scene_from_dict, document, same_scene)
    if isinstance(result, KfsemError):
        assert_names_a_place(result, "<memory>")
        event("rejected")
    else:
        event("loaded")


@PROFILE
@given(name=st.sampled_from(sorted(SCENES)), data=st.data())
def test_object_order_never_changes_a_scene(name, data):
    document = json.loads(SCENES[name])
    shuffled = json.loads(SCENES[name])
    shuffled["objects"] = data.draw(st.permutations(shuffled["objects"]), label="order")
    assert same_scene(scene_from_dict(shuffled), scene_from_dict(document))


def _damaged(data, text: bytes) -> bytes:
    start = data.draw(st.integers(0, len(text)), label="start")
    end = data.draw(st.integers(start, min(len(text), start + 40)), label="end")
    insert = data.draw(st.one_of(
        st.binary(max_size=8),
        st.sampled_from([b"NaN", b"Infinity", b"-Infinity", b"1e999", b"-1e400", b"9" * 5000,
                         b'"\\ud800"', b'"\\udfff\\ud800"', b"\xff\xfe", b"\xc3", b"\xed\xa0\x80",
                         b"[" * 2000, b"[" * 100_000, b"{}", b"[]", b"null", b"true", b'""',
                         b"0", b"1e308", b"\xef\xbb\xbf"])),
        label="insert")
    return text[:start] + insert + text[end:]


@PROFILE
@given(name=st.sampled_from(sorted(FILES)), data=st.data())
def test_damaged_files_load_or_name_a_place(name, data, folder):
    text = FILES[name]
    for _ in range(data.draw(st.integers(1, 2), label="damages")):
        text = _damaged(data, text)
    path = folder / "damaged.json"
    path.write_bytes(text)
    read = load_demonstrations if name.endswith("demonstrations.json") else load_scene
    try:
        result = read(path)
    except KfsemError as error:
        assert_names_a_place(error, str(path))
        event("rejected")
        return
    event("loaded")
    if read is load_demonstrations:
        try:
            learn(result)
        except KfsemError:
            event("learning refused")


@PROFILE
@given(name=st.sampled_from(sorted(FILES)), data=st.data())
def test_loading_never_modifies_a_file(name, data, folder):
    path = folder / Path(name).name
    text = _damaged(data, FILES[name]) if data.draw(st.booleans(), label="damage") else FILES[name]
    path.write_bytes(text)
    before = (path.read_bytes(), path.stat().st_mtime_ns)
    read = load_demonstrations if name.endswith("demonstrations.json") else load_scene
    with contextlib.suppress(KfsemError):
        read(path)
    assert (path.read_bytes(), path.stat().st_mtime_ns) == before
