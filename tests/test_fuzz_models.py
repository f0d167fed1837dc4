"""Fuzzing the model-file validator with mutated bundled models (Hypothesis).

Every mutation of ``models/*.json`` (a value at a random place replaced by a
wrong type, NaN, infinity, a huge integer, deep nesting, a lone surrogate,
another value of the document; a key removed or renamed; a node or an edge
duplicated; edge endpoints swapped or retargeted; quaternions zeroed or
stretched; the file's bytes damaged) either is rejected with a
:class:`ModelFileError` that names a place, or loads; a model that loads is
solved on every bundled scene of its task without any error but a
:class:`KfsemError`, summarised, and saved and loaded back equal.

Profiles: the default is derandomized and small (60 examples per test, about a
second each); ``KFSEM_HYPOTHESIS_PROFILE=fuzz-long`` runs 4,000 random examples.
"""

from __future__ import annotations

import copy
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import pytest
from builders import nested
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from kfsem_csp import KfsemError, ModelFileError, load_model, model_from_dict, save_model, solve
from kfsem_csp.model.describe import model_summary  # what `kfsem learn` prints: on purpose

ROOT = Path(__file__).resolve().parent.parent
TASKS = ("figure2", "serving", "sorting", "stacking")
TEXTS = {t: (ROOT / "models" / f"{t}.json").read_bytes() for t in TASKS}
# json.loads of the text gives a fresh document to mutate, faster than copy.deepcopy.
DOCUMENTS = {t: text.decode("utf-8") for t, text in TEXTS.items()}
SCENES = {t: [p.stem for p in sorted((ROOT / "instances" / t / "scenes").glob("*.json"))]
          for t in TASKS}

_HEALTH = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much]
settings.register_profile("fuzz-default", derandomize=True, max_examples=60, deadline=None,
                          database=None, suppress_health_check=_HEALTH)
settings.register_profile("fuzz-long", derandomize=False, max_examples=4000, deadline=None,
                          database=None, suppress_health_check=_HEALTH)
# Applied per test, not loaded globally: other test modules keep their own settings.
PROFILE = settings.get_profile(
    "fuzz-long" if os.environ.get("KFSEM_HYPOTHESIS_PROFILE") == "fuzz-long" else "fuzz-default")

#: After "model file '...': " every message starts by naming where the problem is.
PLACE = re.compile(r"(?:(?:group|constraint) '[^']*'|(?:node|edge) #\d+ of '(?:nodes|edges)'"
                   r"|the graph attributes|the groups are not numbered|it has |this is a "
                   r"|'[^']+' )")


VOCABULARY = [
    "", "x", "0.2", "1", "c0", "c1", "c2", "c3", "c4", "c5", "c6", "c7", "c99",
    "initial", "keyframe", "situational", "robot", "relation", "equal", "linear", "same_object",
    "distinct_object", "on", "next_to", "has", "under", "open", "closed", "half", "object",
    "base", "world", "grasp", "release", "change", "discrete", "continuous", "size", "color",
    "shape", "category", "instance", "weight", "grasping", "on the table", "two_sigma",
    "min_max", "kfsem.model/1", "kfsem.scene/1", "kfsem.demonstrations/1",
    "relation:c2-on-c4", "distinct:c2-c3", "equal:c2-c3:color", "same:c3-c5",
    "\ud800", "x\udfff", "\udc80\udc80",
]
KEYS = ["kind", "order", "id", "low", "high", "value", "values", "unary", "anchor", "relation",
        "source", "target", "key", "attribute", "chain", "slope", "tolerance", "evidence", "x",
        "\ud800"]
QUATERNIONS = [[0, 0, 0, 0], [0, 0, 0, 2], [1, 0], [0.5, 0.5, 0.5, 0.5], [0, 0, 0, 1],
               [0.7071, 0, 0, 0.7071], [1, 0, 0, 0, 0], [float("nan"), 0, 0, 1]]
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 3),
    st.sampled_from([2 ** 53, 2 ** 53 + 1, 2 ** 63, -(2 ** 64), 10 ** 20, 10 ** 400]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e308, -1e308, 0.5, 180.5]),
    st.sampled_from(VOCABULARY),
    st.text(max_size=4),
)
VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.dictionaries(st.sampled_from(KEYS), SCALARS, max_size=3),
    st.integers(33, 300).map(nested),
    st.sampled_from(QUATERNIONS).map(list),
)


# --------------------------------------------------------------------------- paths


def places(document: Any) -> tuple[list[tuple], list[tuple]]:
    """Paths to every value below the root: (outside evidence, inside evidence)."""
    outside: list[tuple] = []
    inside: list[tuple] = []
    stack: list[tuple[tuple, Any]] = [((), document)]
    while stack:
        path, value = stack.pop()
        children = (value.items() if isinstance(value, dict)
                    else enumerate(value) if isinstance(value, list) else ())
        for key, child in children:
            child_path = path + (key,)
            (inside if "evidence" in child_path else outside).append(child_path)
            stack.append((child_path, child))
    outside.sort(key=repr)  # a stable order, so derandomized runs repeat exactly
    inside.sort(key=repr)
    return outside, inside


def parent(document: Any, path: tuple) -> Any:
    for key in path[:-1]:
        document = document[key]
    return document


def get(document: Any, path: tuple) -> Any:
    return parent(document, path)[path[-1]]


# ----------------------------------------------------------------------- mutations


def _path(data, document) -> tuple | None:
    outside, inside = places(document)
    pool = inside if inside and data.draw(st.integers(0, 9), label="in evidence") == 0 else outside
    if not pool:
        return None
    return pool[data.draw(st.integers(0, len(pool) - 1), label="path index")]


def replace(data, document) -> None:
    path = _path(data, document)
    if path is not None:
        parent(document, path)[path[-1]] = data.draw(VALUES, label="new value")


def remove(data, document) -> None:
    path = _path(data, document)
    if path is not None:
        del parent(document, path)[path[-1]]


def rename(data, document) -> None:
    path = _path(data, document)
    if path is not None and isinstance(parent(document, path), dict):
        holder = parent(document, path)
        holder[data.draw(st.sampled_from(KEYS + VOCABULARY[:12]), label="new key")] = \
            holder.pop(path[-1])


def copy_value(data, document) -> None:
    """Another value of the same document: plausible types, wrong places."""
    path, source = _path(data, document), _path(data, document)
    if path is not None and source is not None and path[:len(source)] != source:
        value = copy.deepcopy(get(document, source))
        if source[:len(path)] != path:
            parent(document, path)[path[-1]] = value


def nudge(data, document) -> None:
    """A number scaled or shifted: often still valid, so solving sees odd numbers."""
    path = _path(data, document)
    if path is None:
        return
    value = get(document, path)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        factor = data.draw(st.sampled_from([-1, 0, 0.5, 2, 1e6, 1e300]), label="factor")
        shift = data.draw(st.sampled_from([0, 0.01, -0.01, 1, 1e-12]), label="shift")
        try:
            parent(document, path)[path[-1]] = value * factor + shift
        except OverflowError:  # a huge integer times a float: leave it as it is
            pass


def duplicate(data, document) -> None:
    items = document[data.draw(st.sampled_from(["nodes", "edges"]), label="list")]
    if items:
        item = copy.deepcopy(items[data.draw(st.integers(0, len(items) - 1), label="item")])
        items.insert(data.draw(st.integers(0, len(items)), label="at"), item)


def swap_endpoints(data, document) -> None:
    edges = document["edges"]
    if edges:
        edge = edges[data.draw(st.integers(0, len(edges) - 1), label="edge")]
        edge["source"], edge["target"] = edge["target"], edge["source"]
        if data.draw(st.booleans(), label="fix the key too"):
            edge["key"] = edge["key"].replace(edge["target"], "#").replace(
                edge["source"], edge["target"]).replace("#", edge["source"])


def retarget(data, document) -> None:
    edges = document["edges"]
    if edges:
        edge = edges[data.draw(st.integers(0, len(edges) - 1), label="edge")]
        end = data.draw(st.sampled_from(["source", "target"]), label="end")
        edge[end] = data.draw(st.sampled_from([f"c{i}" for i in range(9)]), label="group")


def quaternion(data, document) -> None:
    keyframes = [n for n in document["nodes"] if isinstance(n.get("pose"), dict)]
    if keyframes:
        node = keyframes[data.draw(st.integers(0, len(keyframes) - 1), label="keyframe")]
        node["pose"]["orientation"] = list(data.draw(st.sampled_from(QUATERNIONS), label="q"))


def shuffle(data, document) -> None:
    """Reordered nodes or edges: valid, and must still round-trip."""
    name = data.draw(st.sampled_from(["nodes", "edges"]), label="list")
    document[name] = data.draw(st.permutations(document[name]), label="order")


def swap_orders(data, document) -> None:
    nodes = document["nodes"]
    i, j = (data.draw(st.integers(0, len(nodes) - 1), label="node") for _ in range(2))
    nodes[i]["order"], nodes[j]["order"] = nodes[j]["order"], nodes[i]["order"]


MUTATIONS = [replace, replace, replace, remove, rename, copy_value, nudge, nudge, duplicate,
             swap_endpoints, retarget, quaternion, shuffle, swap_orders]


# --------------------------------------------------------------------------- checks


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory() as name:
        yield Path(name)


def assert_names_a_place(error: ModelFileError, source: str) -> None:
    message = str(error)
    header = f"model file '{source}': "
    assert message.startswith(header), message
    assert PLACE.match(message[len(header):]), message
    message.encode("utf-8")  # printable: lone surrogates are escaped


def assert_usable(task: str, model, folder: Path, bundled_scene) -> None:
    """Solve every scene (only KfsemError may come out), summarise, round-trip the file."""
    for name in SCENES[task]:
        try:
            solve(model, bundled_scene(task, name))
        except KfsemError:
            pass
    model_summary(model)
    path = folder / "model.json"
    save_model(model, path)
    assert load_model(path) == model


@PROFILE
@given(task=st.sampled_from(TASKS), data=st.data())
def test_mutated_models_are_rejected_with_a_place_or_work(task, data, folder, bundled_scene):
    document = json.loads(DOCUMENTS[task])
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        mutation = data.draw(st.sampled_from(MUTATIONS), label="mutation")
        try:
            mutation(data, document)
        except (LookupError, TypeError, AttributeError):
            pass  # an earlier mutation took away what this one edits: it stays partly applied
    try:
        model = model_from_dict(document)
    except ModelFileError as error:
        assert_names_a_place(error, "<memory>")
        event("rejected")
        return
    event("accepted")
    assert_usable(task, model, folder, bundled_scene)


def _damaged(data, text: bytes) -> bytes:
    start = data.draw(st.integers(0, len(text)), label="start")
    end = data.draw(st.integers(start, min(len(text), start + 40)), label="end")
    insert = data.draw(st.one_of(
        st.binary(max_size=8),
        st.sampled_from([b"NaN", b"Infinity", b"-Infinity", b"1e999", b"9" * 5000, b'"\\ud800"',
                         b"\xff\xfe", b"[" * 2000, b"{}", b"null", b"true", b'""', b"0"])),
        label="insert")
    return text[:start] + insert + text[end:]


@PROFILE
@given(task=st.sampled_from(TASKS), data=st.data())
def test_damaged_files_are_rejected_with_a_place_or_work(task, data, folder, bundled_scene):
    text = TEXTS[task]
    for _ in range(data.draw(st.integers(1, 2), label="damages")):
        text = _damaged(data, text)
    path = folder / "damaged.json"
    path.write_bytes(text)
    try:
        model = load_model(path)
    except ModelFileError as error:
        message = str(error)
        assert message.startswith(f"model file '{path}': "), message
        message.encode("utf-8")
        event("rejected")
        return
    event("accepted")
    assert_usable(task, model, folder, bundled_scene)
