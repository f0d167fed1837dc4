"""Stage 6b: the task-model file: versioned, human-readable JSON, lossless, checked.

The document is networkx's node-link form of the graph with a ``format``
field (``kfsem.model/1``) in front; ``docs/model-schema.md`` specifies every
field. Loading validates a document completely before any of it reaches
reproduction: every field's type and range and every cross-reference, each
problem reported as a :class:`~kfsem_csp.ModelFileError` that names the
group, constraint or graph attribute and the field. The checks run in this
order:

1. reading: UTF-8, JSON syntax, nesting, repeated object keys;
2. the document's own fields (``format`` first, so a scene or demonstrations
   file given in place of a model is named as such);
3. JSON hygiene of every value (types, finite numbers, encodable strings,
   bounded nesting), so that whatever loads can also be saved;
4. the graph attributes (schema, learning config, demonstrations);
5. the raw node and edge lists (ids, keys, endpoints), before any graph is
   built, because networkx silently merges duplicates and invents missing
   endpoints;
6. each node and each edge by its kind (:data:`NODE_CHECKS`,
   :data:`EDGE_CHECKS`, :data:`UNARY_CHECKS`): self-contained functions
   that read only the item and the read-only :class:`_Model` index.

Saving serialises and validates the whole model before touching any file,
then writes it atomically (:func:`write_text_atomically`).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

import networkx as nx

from ..config import LearningConfig
from ..errors import KfsemError, ModelFileError
from ..io.inputs import DEMONSTRATIONS_FORMAT, QUATERNION_TOLERANCE, SCENE_FORMAT
from ..io.outputs import write_text_atomically
from ..model.task_model import MODEL_FORMAT, TaskModel

__all__ = [
    "EDGE_CHECKS",
    "MAX_DEPTH",
    "MAX_EXACT_INTEGER",
    "NODE_CHECKS",
    "UNARY_CHECKS",
    "load_model",
    "model_from_dict",
    "model_from_text",
    "save_model",
]

#: Deepest nesting of JSON arrays and objects accepted (a learned model needs 8).
MAX_DEPTH = 32
#: Largest magnitude of a whole number where a number is expected: beyond it an
#: integer has no exact float, and numpy's arithmetic on it fails or rounds.
MAX_EXACT_INTEGER = 2 ** 53

_DOCUMENT_KEYS = ("format", "directed", "multigraph", "graph", "nodes", "edges")
_GRAPH_KEYS = ("format_version", "frame", "attributes", "config", "demonstrations")
_ATTRIBUTE_KINDS = ("discrete", "continuous")
_ACTIONS = ("grasp", "release", "change")
_GRIPPERS = ("open", "closed")
_FRAMES = ("object", "base")
_RELATIONS = ("on", "next_to", "has")
_EFFECTS = {"grasp": "grasping", "release": "on the table"}
_OTHER_FORMATS = {
    SCENE_FORMAT: "this is a scene file, not a task model; the model comes first: "
                  "kfsem solve MODEL SCENE",
    DEMONSTRATIONS_FORMAT: "this is a demonstrations file, not a task model; learn a "
                           "model from it first: kfsem learn DEMONSTRATIONS -o MODEL",
}
_LOAD_ADVICE = (" Fix that field, or learn the model again with `kfsem learn` "
                "(or kfsem_csp.learn and save_model).")
_SHOWN_CHARACTERS = 60


# --------------------------------------------------------------------------- messages


def _show(value: Any) -> str:
    """A value for an error message: short, printable, JSON words for true/false/null."""
    if value is True or value is False or value is None:
        return json.dumps(value)
    try:
        text = repr(value)  # repr escapes lone surrogates, so the message always prints
    except (ValueError, RecursionError):  # an int over Python's digit limit, a cycle
        return f"a {type(value).__name__} too large to print"
    if len(text) > _SHOWN_CHARACTERS:
        text = text[:_SHOWN_CHARACTERS - 3] + "..."
    return text


@dataclass(frozen=True)
class _Place:
    """Where in a model document a check is: the file, then group/constraint/field."""

    header: str
    advice: str = ""
    parts: tuple[str, ...] = ()

    def at(self, *parts: str) -> _Place:
        return dataclasses.replace(self, parts=self.parts + parts)

    def fail(self, problem: str) -> ModelFileError:
        where = ", ".join(self.parts)
        return ModelFileError(f"{self.header}: {where + ': ' if where else ''}{problem}."
                              f"{self.advice}")


def _loading(source: str) -> _Place:
    return _Place(f"model file '{source}'", _LOAD_ADVICE)


def _saving(path: object) -> _Place:
    return _Place(f"the model cannot be saved to '{path}'", " Nothing was written.")


def _wrong(place: _Place, key: str, value: Any, expected: str) -> ModelFileError:
    return place.fail(f"{_show(key)} is {_show(value)}, expected {expected}")


def _choices(options: Sequence[str]) -> str:
    return "one of " + ", ".join(repr(o) for o in options)


# ----------------------------------------------------------------- field checkers


def _keys(data: Mapping[str, Any], place: _Place, required: Sequence[str],
          optional: Sequence[str] = ()) -> None:
    """Exactly the ``required`` keys, plus any ``optional`` ones: nothing misspelt or lost."""
    missing = [k for k in required if k not in data]
    if missing:
        raise place.fail(f"{_show(missing[0])} is missing" if len(missing) == 1
                         else f"{', '.join(map(_show, missing))} are missing")
    allowed = set(required) | set(optional)
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise place.fail(f"it has the unknown key(s) {', '.join(map(_show, unknown))}; "
                         f"allowed are {', '.join(map(repr, sorted(allowed)))}")


def _object(data: Mapping[str, Any], key: str, place: _Place) -> dict:
    value = data[key]
    if not isinstance(value, dict):
        raise _wrong(place, key, value, "a JSON object")
    return value


def _list(data: Mapping[str, Any], key: str, place: _Place, *, length: int | None = None,
          nonempty: bool = False) -> list:
    value = data[key]
    if not isinstance(value, list):
        raise _wrong(place, key, value, "a JSON array")
    if length is not None and len(value) != length:
        raise _wrong(place, key, value, f"an array of {length} numbers")
    if nonempty and not value:
        raise _wrong(place, key, value, "a non-empty array")
    return value


def _text(data: Mapping[str, Any], key: str, place: _Place) -> str:
    value = data[key]
    if not isinstance(value, str) or not value:
        raise _wrong(place, key, value, "a non-empty string")
    return value


def _choice(data: Mapping[str, Any], key: str, place: _Place, options: Sequence[str]) -> str:
    value = data[key]
    if not isinstance(value, str) or value not in options:
        raise _wrong(place, key, value, _choices(options))
    return value


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float))


def _number_problem(value: Any) -> str | None:
    """Why ``value`` cannot serve as a number, or None when it can."""
    if not _is_number(value):
        return "a number"
    if isinstance(value, int) and abs(value) > MAX_EXACT_INTEGER:
        return ("a number; a whole number must be at most 2**53 in size (write a "
                "larger one with a decimal point or an exponent, e.g. 1e20)")
    if not math.isfinite(value):
        return "a finite number (JSON has no NaN or infinity)"
    return None


def _number(data: Mapping[str, Any], key: str, place: _Place, *, low: float | None = None,
            high: float | None = None) -> float:
    """A finite number (int or float, never bool) within ``[low, high]`` when given."""
    value = data[key]
    problem = _number_problem(value)
    if problem is None and low is not None and value < low:
        problem = f"a number of at least {low:g}"
    if problem is None and high is not None and value > high:
        problem = f"a number of at most {high:g}"
    if problem is not None:
        raise _wrong(place, key, value, problem)
    return value


def _whole(data: Mapping[str, Any], key: str, place: _Place, *, low: int) -> int:
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise _wrong(place, key, value, f"a whole number of at least {low}")
    return value


def _numbers(data: Mapping[str, Any], key: str, place: _Place, length: int, *,
             low: float | None = None) -> list:
    values = _list(data, key, place, length=length)
    for i, value in enumerate(values):
        problem = _number_problem(value)
        if problem is None and low is not None and value < low:
            problem = f"a number of at least {low:g}"
        if problem is not None:
            raise _wrong(place, f"{key}[{i}]", value, problem)
    return values


def _discrete_value(value: Any) -> bool:
    """A discrete attribute value: a string or a whole number (never bool, never float)."""
    return isinstance(value, str) or (isinstance(value, int) and not isinstance(value, bool))


# --------------------------------------------------------------------- JSON hygiene


def _path(path: tuple) -> str:
    """``('evidence', 'poses', 0)`` -> ``'evidence.poses[0]'`` (quoted; repr escapes oddities)."""
    if not path:
        return "it"
    text = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")
    return repr(text if len(text) <= _SHOWN_CHARACTERS else "..." + text[-_SHOWN_CHARACTERS:])


def _encodable(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:  # a lone surrogate (JSON "\ud800") has no UTF-8 form
        return False
    return True


def _check_tree(value: Any, place: _Place, path: tuple, depth: int = 0) -> None:
    """Every value is JSON that can be written back exactly (recursion bounded by depth)."""
    if depth > MAX_DEPTH:
        raise place.fail(f"{_path(path)} nests arrays or objects more than {MAX_DEPTH} deep")
    kind = type(value)
    if kind is dict:
        for key, item in value.items():
            if type(key) is not str:
                raise place.fail(f"{_path(path)} has the key {_show(key)}, expected a string")
            if not _encodable(key):
                raise place.fail(f"{_path(path)} has the key {_show(key)}, which holds a lone "
                                 "surrogate (not text UTF-8 can store)")
            _check_tree(item, place, path + (key,), depth + 1)
    elif kind is list:
        for i, item in enumerate(value):
            _check_tree(item, place, path + (i,), depth + 1)
    elif kind is str:
        if not _encodable(value):
            raise place.fail(f"{_path(path)} is {_show(value)}, which holds a lone surrogate "
                             "(not text UTF-8 can store)")
    elif kind is float:
        if not math.isfinite(value):
            raise place.fail(f"{_path(path)} is {_show(value)}, expected a finite number "
                             "(JSON has no NaN or infinity)")
    elif kind is int:
        try:
            str(value)
        except ValueError:  # over Python's limit on digits: json could not write it
            raise place.fail(f"{_path(path)} is a whole number too long to write") from None
    elif kind is not bool and value is not None:
        raise place.fail(f"{_path(path)} is a {kind.__name__}, which is not a JSON value")


def _node_label(node: Any, index: int) -> str:
    name = node.get("id") if isinstance(node, dict) else None
    return f"group {_show(name)}" if isinstance(name, str) else f"node #{index + 1} of 'nodes'"


def _edge_label(edge: Any, index: int) -> str:
    key = edge.get("key") if isinstance(edge, dict) else None
    return f"constraint {_show(key)}" if isinstance(key, str) else f"edge #{index + 1} of 'edges'"


# ------------------------------------------------------------------- the document


def _check_format(data: Any, place: _Place) -> None:
    if not isinstance(data, dict):
        raise place.fail(f"it is {_show(data)}, not a JSON object; it is not a kfsem task model")
    if "format" not in data:
        raise place.fail("it has no 'format' field; it is not a kfsem task model")
    fmt = data["format"]
    if isinstance(fmt, str) and fmt in _OTHER_FORMATS:
        raise ModelFileError(f"{place.header}: {_OTHER_FORMATS[fmt]}")
    if not (isinstance(fmt, str) and fmt == MODEL_FORMAT):
        raise _wrong(place, "format", fmt, f"{MODEL_FORMAT!r} (the only format this "
                                            "version of kfsem-csp reads)")


def _check_document(data: dict, place: _Place) -> None:
    _keys(data, place, _DOCUMENT_KEYS)
    for key in ("directed", "multigraph"):
        if data[key] is not True:
            raise _wrong(place, key, data[key], "true (a task model is a directed multigraph)")
    _object(data, "graph", place)
    _list(data, "nodes", place)
    _list(data, "edges", place)


def _check_hygiene(data: dict, place: _Place) -> None:
    _check_tree(data["graph"], place.at("the graph attributes"), (), 1)
    for i, node in enumerate(data["nodes"]):
        _check_tree(node, place.at(_node_label(node, i)), (), 2)
    for i, edge in enumerate(data["edges"]):
        _check_tree(edge, place.at(_edge_label(edge, i)), (), 2)


# ---------------------------------------------------------------- graph attributes


def _check_schema(graph: dict, place: _Place) -> dict[str, str]:
    schema = _object(graph, "attributes", place)
    for name, kind in schema.items():
        if kind not in _ATTRIBUTE_KINDS:
            raise _wrong(place.at("'attributes'"), name, kind, _choices(_ATTRIBUTE_KINDS))
    return schema


def _check_config(graph: dict, place: _Place) -> None:
    config = _object(graph, "config", place)
    place = place.at("'config'")
    for field in dataclasses.fields(LearningConfig):
        if field.name not in config:
            continue  # LearningConfig's default applies, as when it was learned
        if isinstance(field.default, str):
            if not isinstance(config[field.name], str):
                raise _wrong(place, field.name, config[field.name], "a string")
        else:  # whole-number settings too: LearningConfig itself accepts 1.0 for 1
            _number(config, field.name, place, low=0.0)
    try:
        LearningConfig.from_dict(config)
    except (KfsemError, TypeError, ValueError) as error:
        raise place.fail(f"LearningConfig rejects it ({error})") from None


def _check_demonstrations(graph: dict, place: _Place) -> None:
    demonstrations = _list(graph, "demonstrations", place)
    for i, entry in enumerate(demonstrations):
        where = place.at(f"demonstration #{i + 1}")
        if not isinstance(entry, dict):
            raise where.fail(f"it is {_show(entry)}, expected a JSON object")
        _keys(entry, where, ("name", "keyframes", "kept"))
        if not isinstance(entry["name"], str):
            raise _wrong(where, "name", entry["name"], "a string")
        _whole(entry, "keyframes", where, low=1)
        _whole(entry, "kept", where, low=1)


def _check_graph(graph: dict, place: _Place) -> dict[str, str]:
    """The graph attributes; returns the attribute schema."""
    place = place.at("the graph attributes")
    _keys(graph, place, _GRAPH_KEYS)
    version = graph["format_version"]
    if isinstance(version, bool) or version != 1 or not isinstance(version, int):
        raise _wrong(place, "format_version", version, "1")
    _text(graph, "frame", place)
    schema = _check_schema(graph, place)
    _check_config(graph, place)
    _check_demonstrations(graph, place)
    return schema


# ------------------------------------------------------------ the raw node and edge lists


@dataclass(frozen=True)
class _Model:
    """The read-only index every kind check may consult.

    ``nodes`` maps each group id to its raw node, whose ``kind`` and ``order``
    are checked; ``edges`` are the raw edges, each with checked ``source``,
    ``target``, ``key`` and ``kind``. Kind checks run nodes first, in group
    order, then edges, so an edge check may rely on its groups' fields.
    """

    attributes: Mapping[str, str]
    nodes: Mapping[str, Mapping[str, Any]]
    edges: Sequence[Mapping[str, Any]]

    def selects_object(self, name: str) -> bool:
        """Whether a group is one CP-SAT variable: an object-frame keyframe or situational."""
        node = self.nodes[name]
        return node["kind"] == "situational" or (node["kind"] == "keyframe"
                                                 and node.get("frame") == "object")

    def order(self, name: str) -> int:
        return self.nodes[name]["order"]


def _index_nodes(nodes: list, place: _Place) -> dict[str, dict]:
    """Group id -> node; ids unique and ``c<order>``, orders 1..n, c1 the initial group."""
    index: dict[str, dict] = {}
    for i, node in enumerate(nodes):
        where = place.at(_node_label(node, i))
        if not isinstance(node, dict):
            raise where.fail(f"it is {_show(node)}, expected a JSON object")
        for key in ("id", "kind", "order"):
            if key not in node:
                raise where.fail(f"{key!r} is missing")
        name = node["id"]
        if not isinstance(name, str):
            raise _wrong(where, "id", name, "a group name like 'c2'")
        if name in index:
            raise where.fail(f"the id {_show(name)} appears twice in 'nodes'; every group "
                             "needs its own id")
        _choice(node, "kind", where, tuple(NODE_CHECKS))
        order = _whole(node, "order", where, low=1)
        if name != f"c{order}":
            raise where.fail(f"its order is {order}, so its id must be 'c{order}' "
                             "(groups are named c1, c2, ... in order)")
        index[name] = node
    orders = sorted(node["order"] for node in index.values())
    if orders != list(range(1, len(orders) + 1)):
        missing = sorted(set(range(1, len(orders) + 1)) - set(orders))
        raise place.fail(f"the groups are not numbered c1, c2, ... without gaps (no "
                         f"group 'c{missing[0]}')")
    initial = [name for name, node in index.items() if node["kind"] == "initial"]
    if initial != ["c1"]:
        raise place.fail("group 'c1', and no other, must be the initial group (kind "
                         f"'initial'); found {initial or 'none'}")
    return index


def _index_edges(edges: list, nodes: Mapping[str, dict], place: _Place) -> list[dict]:
    """Edges with existing, distinct endpoints, unique keys and a known kind."""
    seen: set[str] = set()
    for i, edge in enumerate(edges):
        where = place.at(_edge_label(edge, i))
        if not isinstance(edge, dict):
            raise where.fail(f"it is {_show(edge)}, expected a JSON object")
        for key in ("key", "source", "target", "kind"):
            if key not in edge:
                raise where.fail(f"{key!r} is missing")
        if not isinstance(edge["key"], str):
            raise _wrong(where, "key", edge["key"], "a constraint id (a string)")
        if edge["key"] in seen:
            raise where.fail("this key appears twice in 'edges'; every constraint needs its "
                             "own id")
        seen.add(edge["key"])
        for end in ("source", "target"):
            if not isinstance(edge[end], str) or edge[end] not in nodes:
                raise _wrong(where, end, edge[end], "the id of a group in 'nodes'")
        if edge["source"] == edge["target"]:
            raise where.fail(f"it joins group {_show(edge['source'])} to itself; a constraint "
                             "is between two groups")
        if "c1" in (edge["source"], edge["target"]):
            raise where.fail("it involves the initial group 'c1', which selects no object")
        _choice(edge, "kind", where, tuple(EDGE_CHECKS))
    return edges


# ------------------------------------------------------------------ unary domains


def _discrete_entry(entry: dict, place: _Place, model: _Model) -> None:
    """``{"kind": "discrete", "value": v, "values": [...]}``; v a string or a whole number."""
    _keys(entry, place, ("kind", "value", "values"))
    if not _discrete_value(entry["value"]):
        raise _wrong(place, "value", entry["value"], "a string or a whole number")
    for i, value in enumerate(_list(entry, "values", place, nonempty=True)):
        if not _discrete_value(value):
            raise _wrong(place, f"values[{i}]", value, "a string or a whole number")


def _continuous_entry(entry: dict, place: _Place, model: _Model) -> None:
    """``{"kind": "continuous", "low", "high", "mean", "std", "values"}``, low <= high."""
    _keys(entry, place, ("kind", "low", "high", "mean", "std", "values"))
    low, high = _number(entry, "low", place), _number(entry, "high", place)
    if low > high:
        raise place.fail(f"'low' is {_show(low)} but 'high' is {_show(high)}; a range needs "
                         "low <= high")
    _number(entry, "mean", place)
    _number(entry, "std", place, low=0.0)
    values = _list(entry, "values", place, nonempty=True)
    _numbers(entry, "values", place, len(values))


#: Unary-domain checks by the entry's ``kind`` (the declared kind of its attribute).
UNARY_CHECKS: dict[str, Callable[[dict, _Place, _Model], None]] = {
    "discrete": _discrete_entry,
    "continuous": _continuous_entry,
}


def _check_unary(node: dict, place: _Place, model: _Model) -> None:
    unary = _object(node, "unary", place)
    for attribute, entry in unary.items():
        where = place.at(f"unary {_show(attribute)}")
        if attribute not in model.attributes:
            raise where.fail(f"the attribute is not declared in the graph's 'attributes' "
                             f"({', '.join(map(repr, model.attributes)) or 'none'})")
        if not isinstance(entry, dict):
            raise where.fail(f"it is {_show(entry)}, expected a JSON object")
        if "kind" not in entry:
            raise where.fail("'kind' is missing")
        declared = model.attributes[attribute]
        if entry["kind"] != declared:
            raise _wrong(where, "kind", entry["kind"], f"{declared!r}, the kind the graph's "
                                                        "'attributes' declare")
        UNARY_CHECKS[declared](entry, where, model)


# ------------------------------------------------------------------------ node kinds


def _evidence(item: Mapping[str, Any], place: _Place) -> None:
    """Evidence is what learning saw; only its JSON form matters (checked already)."""
    _object(item, "evidence", place)


def _initial_node(node: dict, place: _Place, model: _Model) -> None:
    """``c1``, the scene before the demonstration: no pose, no object, no domain."""
    if "unary" in node:
        raise place.fail("the initial group selects no object, so it has no 'unary' domains")
    _keys(node, place, ("id", "kind", "order", "evidence"))
    _evidence(node, place)


def _check_pose(node: dict, place: _Place) -> None:
    pose = _object(node, "pose", place)
    place = place.at("'pose'")
    _keys(pose, place, ("position", "orientation", "position_std", "angular_std_deg"))
    _numbers(pose, "position", place, 3)
    quaternion = _numbers(pose, "orientation", place, 4)
    length = math.hypot(*quaternion)
    if abs(length - 1.0) > QUATERNION_TOLERANCE:
        raise place.fail(f"'orientation' has length {length:.6g}, expected a unit quaternion "
                         f"[x, y, z, w] (length 1 within {QUATERNION_TOLERANCE:g})")
    _numbers(pose, "position_std", place, 3, low=0.0)
    _number(pose, "angular_std_deg", place, low=0.0, high=180.0)


def _check_effect(node: dict, action: str, place: _Place, model: _Model) -> None:
    effect = _object(node, "effect", place)
    place = place.at("'effect'")
    if action in _EFFECTS:
        _keys(effect, place, ("grasp",))
        if effect["grasp"] != _EFFECTS[action]:
            raise _wrong(place, "grasp", effect["grasp"],
                         f"{_EFFECTS[action]!r} for a {action!r} keyframe")
        return
    _keys(effect, place, ("changed",))
    for i, name in enumerate(_list(effect, "changed", place)):
        if not isinstance(name, str) or name not in model.attributes:
            raise _wrong(place, f"changed[{i}]", name, "a declared attribute's name")


def _keyframe_node(node: dict, place: _Place, model: _Model) -> None:
    """A robot keyframe: action, gripper command, pose in its frame, effect, domain."""
    _keys(node, place, ("id", "kind", "order", "action", "gripper", "frame", "pose", "effect",
                        "unary", "evidence"))
    action = _choice(node, "action", place, _ACTIONS)
    _choice(node, "gripper", place, _GRIPPERS)
    frame = _choice(node, "frame", place, _FRAMES)
    _check_pose(node, place)
    _check_effect(node, action, place, model)
    if frame == "base" and _object(node, "unary", place):
        raise place.fail("a base-frame group selects no object, so its 'unary' must be {}")
    _check_unary(node, place, model)
    _evidence(node, place)


def _situational_node(node: dict, place: _Place, model: _Model) -> None:
    """An object related to its anchor's object, with one relation edge from the anchor."""
    _keys(node, place, ("id", "kind", "order", "anchor", "relation", "unary", "evidence"))
    anchor = node["anchor"]
    if not isinstance(anchor, str) or anchor not in model.nodes:
        raise _wrong(place, "anchor", anchor, "the id of a group in 'nodes'")
    if model.nodes[anchor]["kind"] != "keyframe" or not model.selects_object(anchor):
        raise place.fail(f"its anchor {_show(anchor)} is not a keyframe group with frame "
                         "'object'")
    if model.order(anchor) >= node["order"]:
        raise place.fail(f"its anchor {_show(anchor)} must come before it")
    relation = _choice(node, "relation", place, _RELATIONS)
    incoming = [e["key"] for e in model.edges
                if e["kind"] == "relation" and e["target"] == node["id"]]
    expected = f"relation:{anchor}-{relation}-{node['id']}"
    if incoming != [expected]:
        raise place.fail(f"it needs exactly one relation constraint, {expected!r}; "
                         f"'edges' have {incoming or 'none'}")
    _check_unary(node, place, model)
    _evidence(node, place)


#: Node checks by ``kind``: ``(node, place, model) -> None``, raising ModelFileError.
NODE_CHECKS: dict[str, Callable[[dict, _Place, _Model], None]] = {
    "initial": _initial_node,
    "keyframe": _keyframe_node,
    "situational": _situational_node,
}


# ------------------------------------------------------------------------ edge kinds


def _between_objects(edge: dict, place: _Place, model: _Model, expected_key: str) -> None:
    """Both groups select objects, the earlier one is the source, and the key says so."""
    for end in ("source", "target"):
        if not model.selects_object(edge[end]):
            raise place.fail(f"its {end} {_show(edge[end])} selects no scene object (it is "
                             "not a situational or an object-frame keyframe group)")
    if model.order(edge["source"]) > model.order(edge["target"]):
        raise place.fail(f"it runs from {_show(edge['source'])} back to "
                         f"{_show(edge['target'])}; it must run from the earlier group")
    if edge["key"] != expected_key:
        raise place.fail(f"its key must be {expected_key!r}: a constraint's id names its "
                         "kind and groups")


def _attribute(edge: dict, place: _Place, model: _Model, kind: str) -> str:
    name = edge["attribute"]
    if not isinstance(name, str) or model.attributes.get(name) != kind:
        declared = [a for a, k in model.attributes.items() if k == kind]
        raise _wrong(place, "attribute", name, f"a {kind} attribute declared in the graph's "
                                               f"'attributes' ({declared or 'none'})")
    return name


def _relation_edge(edge: dict, place: _Place, model: _Model) -> None:
    """Anchor -> situational group, ``relation`` as the situational node says."""
    _keys(edge, place, ("source", "target", "key", "kind", "relation", "evidence"))
    relation = _choice(edge, "relation", place, _RELATIONS)
    u, v = edge["source"], edge["target"]
    target = model.nodes[v]
    if target["kind"] != "situational":
        raise place.fail(f"its target {_show(v)} is not a situational group")
    if target["anchor"] != u or target["relation"] != relation:
        raise place.fail(f"group {_show(v)} has anchor {_show(target['anchor'])} and "
                         f"relation {target['relation']!r}, but this constraint runs from "
                         f"{_show(u)} with relation {relation!r}")
    _between_objects(edge, place, model, f"relation:{u}-{relation}-{v}")
    _evidence(edge, place)


def _equal_edge(edge: dict, place: _Place, model: _Model) -> None:
    """Equal discrete values; ``chain`` is the whole chain, holding u, v next to each other."""
    _keys(edge, place, ("source", "target", "key", "kind", "attribute", "chain", "evidence"))
    u, v = edge["source"], edge["target"]
    attribute = _attribute(edge, place, model, "discrete")
    _between_objects(edge, place, model, f"equal:{u}-{v}:{attribute}")
    chain = _list(edge, "chain", place)
    for i, name in enumerate(chain):
        if not isinstance(name, str) or name not in model.nodes or not model.selects_object(name):
            raise _wrong(place, f"chain[{i}]", name, "an object-selecting group's id")
    if any(model.order(a) >= model.order(b) for a, b in pairwise(chain)):
        raise _wrong(place, "chain", chain, "groups in order, each once")
    if not any((a, b) == (u, v) for a, b in pairwise(chain)):
        raise _wrong(place, "chain", chain, f"a chain holding {u!r} and {v!r} side by side")
    for a, b in pairwise(chain):
        key = f"equal:{a}-{b}:{attribute}"
        if not any(e["key"] == key and e.get("chain") == chain for e in model.edges):
            raise place.fail(f"its chain needs the constraint {key!r} with the same chain")
    members = set(chain)
    for other in model.edges:
        if (other["kind"] == "equal" and other.get("attribute") == attribute
                and members & {other["source"], other["target"]} and other.get("chain") != chain):
            raise place.fail(f"constraint {_show(other['key'])} shares a group with its chain "
                             "but lists another chain; a chain must list all of its groups")
    _evidence(edge, place)


def _linear_edge(edge: dict, place: _Place, model: _Model) -> None:
    """``target = slope * source + intercept`` within ``tolerance``, on a continuous attribute."""
    _keys(edge, place, ("source", "target", "key", "kind", "attribute", "slope", "intercept",
                        "tolerance", "correlation", "evidence"))
    u, v = edge["source"], edge["target"]
    attribute = _attribute(edge, place, model, "continuous")
    _between_objects(edge, place, model, f"linear:{u}-{v}:{attribute}")
    _number(edge, "slope", place)
    _number(edge, "intercept", place)
    _number(edge, "tolerance", place, low=0.0)
    _number(edge, "correlation", place, low=-1.0, high=1.0)
    _evidence(edge, place)


def _identity_edge(prefix: str, opposite: str) -> Callable[[dict, _Place, _Model], None]:
    def check(edge: dict, place: _Place, model: _Model) -> None:
        _keys(edge, place, ("source", "target", "key", "kind", "evidence"))
        u, v = edge["source"], edge["target"]
        _between_objects(edge, place, model, f"{prefix}:{u}-{v}")
        if any(e["kind"] == opposite and (e["source"], e["target"]) == (u, v)
               for e in model.edges):
            raise place.fail(f"groups {_show(u)} and {_show(v)} cannot also be {opposite}")
        _evidence(edge, place)

    check.__doc__ = f"Groups that select {'one object' if prefix == 'same' else 'two objects'}."
    return check


#: Edge checks by ``kind``: ``(edge, place, model) -> None``, raising ModelFileError.
EDGE_CHECKS: dict[str, Callable[[dict, _Place, _Model], None]] = {
    "relation": _relation_edge,
    "equal": _equal_edge,
    "linear": _linear_edge,
    "same_object": _identity_edge("same", "distinct_object"),
    "distinct_object": _identity_edge("distinct", "same_object"),
}


# ---------------------------------------------------------------------- the checker


def _validate(data: Any, place: _Place) -> dict:
    """Check a whole document; returns it (the same object) when it is a valid model."""
    _check_format(data, place)
    _check_document(data, place)
    _check_hygiene(data, place)
    schema = _check_graph(data["graph"], place)
    nodes = _index_nodes(data["nodes"], place)
    edges = _index_edges(data["edges"], nodes, place)
    model = _Model(schema, nodes, edges)
    for name in sorted(nodes, key=model.order):
        NODE_CHECKS[nodes[name]["kind"]](nodes[name], place.at(f"group {_show(name)}"), model)
    for edge in edges:
        EDGE_CHECKS[edge["kind"]](edge, place.at(f"constraint {_show(edge['key'])}"), model)
    return data


def _graph(data: dict) -> nx.MultiDiGraph:
    """The graph of a valid document, sharing nothing with it.

    Nodes go in in group order, whatever the file's order, so that networkx's
    edge order (by source group) and therefore ``to_dict`` are the same after
    any number of saves and loads.
    """
    data = copy.deepcopy(data)
    graph = nx.MultiDiGraph()
    graph.graph.update(data["graph"])
    for node in sorted(data["nodes"], key=lambda n: n["order"]):
        graph.add_node(node["id"], **{k: v for k, v in node.items() if k != "id"})
    for edge in data["edges"]:
        attributes = {k: v for k, v in edge.items() if k not in ("source", "target", "key")}
        graph.add_edge(edge["source"], edge["target"], key=edge["key"], **attributes)
    return graph


def model_from_dict(data: Any, *, source: str = "<memory>") -> TaskModel:
    """Rebuild a task model from the document :meth:`TaskModel.to_dict` gives.

    The document is validated completely (``docs/model-schema.md``); the model
    shares no mutable data with it.

    Raises
    ------
    ModelFileError
        Naming the group, constraint or graph attribute and the field, on the
        first problem found.
    """
    return TaskModel(_graph(_validate(data, _loading(source))))


# ------------------------------------------------------------------------- reading


class _RepeatedKey(Exception):
    """A JSON object names one key twice (json keeps the last one silently)."""


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict:
    result: dict = {}
    for key, value in pairs:
        if key in result:
            raise _RepeatedKey(key)
        result[key] = value
    return result


def _parse(text: str, place: _Place) -> Any:
    try:
        return json.loads(text, object_pairs_hook=_unique_pairs)
    except json.JSONDecodeError as error:
        raise place.fail(f"it is not valid JSON ({error.msg} at line {error.lineno}, "
                         f"column {error.colno})") from None
    except RecursionError:
        raise place.fail("it is not valid JSON here: its arrays or objects nest too deeply "
                         f"(a task model nests at most {MAX_DEPTH} levels)") from None
    except _RepeatedKey as error:
        raise place.fail(f"one of its JSON objects has the key {_show(error.args[0])} twice"
                         ) from None
    except ValueError as error:  # e.g. an integer of more digits than Python converts
        raise place.fail(f"it is not valid JSON here ({error})") from None


def load_model(path: str | Path) -> TaskModel:
    """Read a task model written by :func:`save_model`, validating it completely.

    Raises
    ------
    ModelFileError
        When the file is missing, not UTF-8 JSON, of another format (a scene or
        demonstrations file is named as such), or breaks ``docs/model-schema.md``;
        the message names the group, constraint or graph attribute and the field.
    """
    source = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as error:
        raise ModelFileError(f"cannot read model file '{source}': "
                             f"{error.strerror or error}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise _loading(source).fail(f"it is not UTF-8 text (byte {error.start} cannot be "
                                    "decoded)") from None
    return model_from_text(text, source=source)


def model_from_text(text: str, *, source: str = "<memory>") -> TaskModel:
    """Rebuild a task model from the JSON text :func:`save_model` writes (validated)."""
    return model_from_dict(_parse(text, _loading(source)), source=source)


# ------------------------------------------------------------------------- writing


def _is_flat(value: Any) -> bool:
    scalars = (str, int, float, bool, type(None))
    return isinstance(value, list) and all(
        isinstance(v, scalars) or (isinstance(v, list) and all(isinstance(x, scalars) for x in v))
        for v in value)


def dumps(value: Any, indent: str = "") -> str:
    """JSON with one key per line but short lists of values on one line, for reading."""
    if isinstance(value, dict):
        if not value:
            return "{}"
        inner = indent + " "
        items = [f"{inner}{json.dumps(k, ensure_ascii=False)}: {dumps(v, inner)}"
                 for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and value and not _is_flat(value):
        inner = indent + " "
        return "[\n" + ",\n".join(inner + dumps(v, inner) for v in value) + "\n" + indent + "]"
    return json.dumps(value, ensure_ascii=False, allow_nan=False)


def save_model(model: TaskModel, path: str | Path) -> None:
    """Write a task model as human-readable JSON (``kfsem.model/1``), atomically.

    The model is serialised and validated completely first, exactly as
    :func:`load_model` will check it, so that nothing is written that cannot
    be read back equal; only then is the file replaced
    (:func:`write_text_atomically`).

    Raises
    ------
    ModelFileError
        When the model is not valid (NaN, infinity, a lone surrogate, any
        broken rule of ``docs/model-schema.md``) or the file cannot be
        written; the existing file is then untouched.
    """
    place = _saving(path)
    if not isinstance(model, TaskModel):
        raise place.fail(f"save_model takes a TaskModel, got {type(model).__name__}")
    try:
        document = model.to_dict()
    except (KeyError, TypeError, ValueError) as error:  # a hand-built graph without orders
        raise place.fail(f"its graph cannot be serialised ({error!r})") from None
    _validate(document, place)
    try:
        text = dumps(document) + "\n"
    except (TypeError, ValueError) as error:  # unreachable after _validate; kept as a guard
        raise place.fail(f"it cannot be written as JSON ({error})") from None
    try:
        write_text_atomically(path, text)
    except KfsemError as error:
        raise ModelFileError(str(error)) from None
