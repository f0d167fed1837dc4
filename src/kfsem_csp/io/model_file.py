"""The task-model file: versioned, human-readable JSON, lossless, checked.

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
5. the raw node and edge lists (ids, keys, endpoints), before any model is
   built, because a graph would silently merge duplicates and invent missing
   endpoints;
6. each node by its kind (:data:`NODE_CHECKS`), then each domain and each
   edge by its constraint kind's ``check_json``
   (:mod:`kfsem_csp.model.constraints`): self-contained checks that read only
   the item and the read-only :class:`~kfsem_csp.io.document_checks.ModelIndex`.

Saving serialises and validates the whole model before touching any file,
then writes it atomically (:func:`write_text_atomically`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Collection, Mapping
from pathlib import Path
from typing import Any

from ..config import LearningConfig
from ..errors import KfsemError, ModelFileError
from ..geometry import RELATIONS
from ..model.constraints import SpatialRelation, domain_kind, domain_kinds, edge_kind, edge_kinds
from ..model.task_model import MODEL_FORMAT, TaskModel
from .document_checks import (
    SHOWN_CHARACTERS,
    ModelIndex,
    Place,
    check_keys,
    choice_field,
    choices,
    document,
    evidence_field,
    list_field,
    number_field,
    numbers_field,
    object_field,
    show,
    text_field,
    whole_field,
    wrong,
)
from .inputs import DEMONSTRATIONS_FORMAT, QUATERNION_TOLERANCE, SCENE_FORMAT
from .json_text import JsonTextProblem, decode_utf8, parse_json, read_input
from .outputs import write_text_atomically

__all__ = [
    "MAX_DEPTH",
    "NODE_CHECKS",
    "load_model",
    "model_from_dict",
    "model_from_bytes",
    "model_from_text",
    "save_model",
]

#: Deepest nesting of JSON arrays and objects accepted (a learned model needs 8).
MAX_DEPTH = 32
_DOCUMENT_KEYS = ("format", "directed", "multigraph", "graph", "nodes", "edges")
_GRAPH_KEYS = ("format_version", "frame", "attributes", "config", "demonstrations")
_ATTRIBUTE_KINDS = ("discrete", "continuous")
_ACTIONS = ("grasp", "release", "change")
_GRIPPERS = ("open", "closed")
_FRAMES = ("object", "base")
_EFFECTS = {"grasp": "grasping", "release": "on the table"}
_OTHER_FORMATS = {
    SCENE_FORMAT: "this is a scene file, not a task model; the model comes first: "
                  "kfsem solve MODEL SCENE",
    DEMONSTRATIONS_FORMAT: "this is a demonstrations file, not a task model; learn a "
                           "model from it first: kfsem learn DEMONSTRATIONS -o MODEL",
}
_LOAD_ADVICE = ("Fix that field, or learn the model again with `kfsem learn` "
                "(or kfsem_csp.learn and save_model).")


# --------------------------------------------------------------------------- messages


def _loading(source: str) -> Place:
    return document(f"model file '{source}'", _LOAD_ADVICE)


def _saving(path: object) -> Place:
    return document(f"the model cannot be saved to '{path}'", "Nothing was written.")


# --------------------------------------------------------------------- JSON hygiene


def _path(path: tuple) -> str:
    """``('evidence', 'poses', 0)`` -> ``'evidence.poses[0]'`` (quoted; repr escapes oddities)."""
    if not path:
        return "it"
    text = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")
    return repr(text if len(text) <= SHOWN_CHARACTERS else "..." + text[-SHOWN_CHARACTERS:])


def _encodable(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:  # a lone surrogate (JSON "\ud800") has no UTF-8 form
        return False
    return True


def _check_tree(value: Any, place: Place, path: tuple, depth: int = 0) -> None:
    """Every value is JSON that can be written back exactly (recursion bounded by depth)."""
    if depth > MAX_DEPTH:
        raise place.fail(f"{_path(path)} nests arrays or objects more than {MAX_DEPTH} deep")
    kind = type(value)
    if kind is dict:
        for key, item in value.items():
            if type(key) is not str:
                raise place.fail(f"{_path(path)} has the key {show(key)}, expected a string")
            if not _encodable(key):
                raise place.fail(f"{_path(path)} has the key {show(key)}, which holds a lone "
                                 "surrogate (not text UTF-8 can store)")
            _check_tree(item, place, path + (key,), depth + 1)
    elif kind is list:
        for i, item in enumerate(value):
            _check_tree(item, place, path + (i,), depth + 1)
    elif kind is str:
        if not _encodable(value):
            raise place.fail(f"{_path(path)} is {show(value)}, which holds a lone surrogate "
                             "(not text UTF-8 can store)")
    elif kind is float:
        if not math.isfinite(value):
            raise place.fail(f"{_path(path)} is {show(value)}, expected a finite number "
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
    return f"group {show(name)}" if isinstance(name, str) else f"node #{index + 1} of 'nodes'"


def _edge_label(edge: Any, index: int) -> str:
    key = edge.get("key") if isinstance(edge, dict) else None
    return f"constraint {show(key)}" if isinstance(key, str) else f"edge #{index + 1} of 'edges'"


# ------------------------------------------------------------------- the document


def _check_format(data: Any, place: Place) -> None:
    if not isinstance(data, dict):
        raise place.fail(f"it is {show(data)}, not a JSON object; it is not a kfsem task model")
    if "format" not in data:
        raise place.fail("it has no 'format' field; it is not a kfsem task model")
    fmt = data["format"]
    if isinstance(fmt, str) and fmt in _OTHER_FORMATS:
        raise ModelFileError(f"{place.header}: {_OTHER_FORMATS[fmt]}", place=place)
    if not (isinstance(fmt, str) and fmt == MODEL_FORMAT):
        raise wrong(place, "format", fmt, f"{MODEL_FORMAT!r} (the only format this "
                                            "version of kfsem-csp reads)")


def _check_document(data: dict, place: Place) -> None:
    check_keys(data, place, _DOCUMENT_KEYS)
    for key in ("directed", "multigraph"):
        if data[key] is not True:
            raise wrong(place, key, data[key], "true (a task model is a directed multigraph)")
    object_field(data, "graph", place)
    list_field(data, "nodes", place)
    list_field(data, "edges", place)


def _check_hygiene(data: dict, place: Place) -> None:
    _check_tree(data["graph"], place.at("the graph attributes"), (), 1)
    for i, node in enumerate(data["nodes"]):
        _check_tree(node, place.at(_node_label(node, i)), (), 2)
    for i, edge in enumerate(data["edges"]):
        _check_tree(edge, place.at(_edge_label(edge, i)), (), 2)


# ---------------------------------------------------------------- graph attributes


def _check_schema(graph: dict, place: Place) -> dict[str, str]:
    schema = object_field(graph, "attributes", place)
    for name, kind in schema.items():
        if kind not in _ATTRIBUTE_KINDS:
            raise wrong(place.at("'attributes'"), name, kind, choices(_ATTRIBUTE_KINDS))
    return schema


def _check_config(graph: dict, place: Place) -> None:
    config = object_field(graph, "config", place)
    place = place.at("'config'")
    defaults = LearningConfig().to_dict()  # the geometry's settings among the others
    for name in LearningConfig.stored_names():
        if name not in config:
            continue  # as when it was learned: see LearningConfig.from_stored
        value, default = config[name], defaults.get(name)
        if name == "attributes":  # per-attribute overrides: LearningConfig checks them
            object_field(config, "attributes", place)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise wrong(place, name, value, "true or false")
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise wrong(place, name, value, "a string")
        elif not (value is None and name in LearningConfig.UNBOUNDED):
            number_field(config, name, place, low=0.0)  # LearningConfig takes 1.0 for 1
    try:
        LearningConfig.from_stored(config)
    except (KfsemError, TypeError, ValueError) as error:
        raise place.fail(f"LearningConfig rejects it ({error})") from None


def _check_demonstrations(graph: dict, place: Place) -> None:
    demonstrations = list_field(graph, "demonstrations", place)
    for i, entry in enumerate(demonstrations):
        where = place.at(f"demonstration #{i + 1}")
        if not isinstance(entry, dict):
            raise where.fail(f"it is {show(entry)}, expected a JSON object")
        check_keys(entry, where, ("name", "keyframes", "kept"))
        if not isinstance(entry["name"], str):
            raise wrong(where, "name", entry["name"], "a string")
        whole_field(entry, "keyframes", where, low=1)
        whole_field(entry, "kept", where, low=1)


def _check_graph(graph: dict, place: Place) -> dict[str, str]:
    """The graph attributes; returns the attribute schema."""
    place = place.at("the graph attributes")
    check_keys(graph, place, _GRAPH_KEYS, ("tool_frame", "doubtful", "answers"))
    version = graph["format_version"]
    if isinstance(version, bool) or version != 1 or not isinstance(version, int):
        raise wrong(place, "format_version", version, "1")
    text_field(graph, "frame", place)
    if "tool_frame" in graph:  # optional: a model learned before it was recorded has none
        text_field(graph, "tool_frame", place)
    schema = _check_schema(graph, place)
    _check_config(graph, place)
    _check_demonstrations(graph, place)
    _check_doubtful(graph, place)
    _check_answers(graph, place)
    return schema


def _check_doubtful(graph: dict, place: Place) -> None:
    """``doubtful``: what chance could have shown, each named once, with its chance (the
    names are checked against the groups and constraints once they are read)."""
    seen: set[str] = set()
    for i, entry in enumerate(list_field(graph, "doubtful", place) if "doubtful" in graph else ()):
        where = place.at(f"doubtful #{i + 1}")
        if not isinstance(entry, dict):
            raise where.fail(f"it is {show(entry)}, expected a JSON object")
        check_keys(entry, where, ("about", "chance"))
        about = text_field(entry, "about", where)
        if about in seen:
            raise where.fail(f"{show(about)} is listed twice; list each doubtful constraint once")
        seen.add(about)
        number_field(entry, "chance", where, low=0.0, high=1.0)


def _check_answers(graph: dict, place: Place) -> None:
    """``answers``: the teacher's answers, each with what it settled and its provenance."""
    for i, entry in enumerate(list_field(graph, "answers", place) if "answers" in graph else ()):
        where = place.at(f"answer #{i + 1}")
        if not isinstance(entry, dict):
            raise where.fail(f"it is {show(entry)}, expected a JSON object")
        check_keys(entry, where, ("about", "question", "answer", "kept", "chance"),
                   ("grouping", "removed", "also"))
        text_field(entry, "about", where)
        if "also" in entry:
            also = list_field(entry, "also", where)
            if not also or not all(isinstance(a, str) and a for a in also):
                raise wrong(where, "also", also, "a non-empty list of constraint or group ids")
            if "grouping" not in entry:
                raise where.fail("an answer about several doubts ('also') records the "
                                 "'grouping' they refused")
        text_field(entry, "question", where)
        choice_field(entry, "answer", where, ("yes", "no"))
        if not isinstance(entry["kept"], bool):
            raise wrong(where, "kept", entry["kept"], "true or false")
        number_field(entry, "chance", where, low=0.0, high=1.0)
        if "grouping" in entry:
            grouping = object_field(entry, "grouping", where)
            if not all(isinstance(v, str) for v in grouping.values()):
                raise wrong(where, "grouping", grouping, "group -> object id (strings)")
        if "removed" in entry:
            object_field(entry, "removed", where)
        elif not entry["kept"]:
            raise where.fail("a dropped constraint's answer records what it 'removed'")


def _removed_groups(graph: dict) -> set[str]:
    """The situational groups the teacher's answers removed (gaps allowed in c1, c2, ...)."""
    return {str(node.get("id")) for entry in graph.get("answers", ())
            for node in entry.get("removed", {}).get("nodes", ()) if isinstance(node, dict)}


def _check_doubtful_names(graph: dict, nodes: Mapping[str, dict], edges: list[dict],
                          place: Place) -> None:
    known = set(nodes) | {e["key"] for e in edges} | {
        f"unary:{name}:{attribute}" for name, node in nodes.items()
        for attribute in node.get("unary", {})}
    for i, entry in enumerate(graph.get("doubtful", ())):
        if entry["about"] not in known:
            raise place.at(f"the graph attributes, doubtful #{i + 1}").fail(
                f"it names {show(entry['about'])}, which is no group or constraint of the "
                "model; remove the entry or learn the model again")


# ------------------------------------------------------------ the raw node and edge lists


def _index_nodes(nodes: list, place: Place, removed: Collection[str] = ()) -> dict[str, dict]:
    """Group id -> node; ids unique and ``c<order>``, orders 1..n but for the ``removed``
    groups (dropped by the teacher's answers), c1 the initial group."""
    index: dict[str, dict] = {}
    for i, node in enumerate(nodes):
        where = place.at(_node_label(node, i))
        if not isinstance(node, dict):
            raise where.fail(f"it is {show(node)}, expected a JSON object")
        for key in ("id", "kind", "order"):
            if key not in node:
                raise where.fail(f"{key!r} is missing")
        name = node["id"]
        if not isinstance(name, str):
            raise wrong(where, "id", name, "a group name like 'c2'")
        if name in index:
            raise where.fail(f"the id {show(name)} appears twice in 'nodes'; every group "
                             "needs its own id")
        choice_field(node, "kind", where, tuple(NODE_CHECKS))
        order = whole_field(node, "order", where, low=1)
        if name != f"c{order}":
            raise where.fail(f"its order is {order}, so its id must be 'c{order}' "
                             "(groups are named c1, c2, ... in order)")
        index[name] = node
    orders = sorted(node["order"] for node in index.values())
    missing = [f"c{k}" for k in range(1, orders[-1] + 1 if orders else 1)
               if k not in set(orders) and f"c{k}" not in removed]
    if missing:
        raise place.fail(f"the groups are not numbered c1, c2, ... without gaps (no "
                         f"group '{missing[0]}', and no answer removed it)")
    initial = [name for name, node in index.items() if node["kind"] == "initial"]
    if initial != ["c1"]:
        raise place.fail("group 'c1', and no other, must be the initial group (kind "
                         f"'initial'); found {initial or 'none'}")
    return index


def _index_edges(edges: list, nodes: Mapping[str, dict], place: Place) -> list[dict]:
    """Edges with existing, distinct endpoints, unique keys and a known kind."""
    seen: set[str] = set()
    for i, edge in enumerate(edges):
        where = place.at(_edge_label(edge, i))
        if not isinstance(edge, dict):
            raise where.fail(f"it is {show(edge)}, expected a JSON object")
        for key in ("key", "source", "target", "kind"):
            if key not in edge:
                raise where.fail(f"{key!r} is missing")
        if not isinstance(edge["key"], str):
            raise wrong(where, "key", edge["key"], "a constraint id (a string)")
        if edge["key"] in seen:
            raise where.fail("this key appears twice in 'edges'; every constraint needs its "
                             "own id")
        seen.add(edge["key"])
        for end in ("source", "target"):
            if not isinstance(edge[end], str) or edge[end] not in nodes:
                raise wrong(where, end, edge[end], "the id of a group in 'nodes'")
        if edge["source"] == edge["target"]:
            raise where.fail(f"it joins group {show(edge['source'])} to itself; a constraint "
                             "is between two groups")
        if "c1" in (edge["source"], edge["target"]):
            raise where.fail("it involves the initial group 'c1', which selects no object")
        choice_field(edge, "kind", where, tuple(edge_kinds()))
    return edges


# ------------------------------------------------------------------ unary domains


def _check_unary(node: dict, place: Place, model: ModelIndex) -> None:
    unary = object_field(node, "unary", place)
    for attribute, entry in unary.items():
        where = place.at(f"unary {show(attribute)}")
        if attribute not in model.attributes:
            raise where.fail(f"the attribute is not declared in the graph's 'attributes' "
                             f"({', '.join(map(repr, model.attributes)) or 'none'})")
        if not isinstance(entry, dict):
            raise where.fail(f"it is {show(entry)}, expected a JSON object")
        if "kind" not in entry:
            raise where.fail("'kind' is missing")
        declared = model.attributes[attribute]
        kinds = [tag for tag, kind in domain_kinds().items() if kind.attribute_kind == declared]
        if entry["kind"] not in kinds:
            raise wrong(where, "kind", entry["kind"],
                        f"{' or '.join(map(repr, kinds))}, the kind the graph's 'attributes' "
                        "declare")
        domain_kind(entry["kind"]).check_json(entry, where, model)


# ------------------------------------------------------------------------ node kinds


def _initial_node(node: dict, place: Place, model: ModelIndex) -> None:
    """``c1``, the scene before the demonstration: no pose, no object, no domain."""
    if "unary" in node:
        raise place.fail("the initial group selects no object, so it has no 'unary' domains")
    check_keys(node, place, ("id", "kind", "order", "evidence"))
    evidence_field(node, place)


def _check_pose(node: dict, place: Place) -> None:
    pose = object_field(node, "pose", place)
    place = place.at("'pose'")
    check_keys(pose, place, ("position", "orientation", "position_std", "angular_std_deg"))
    numbers_field(pose, "position", place, 3)
    quaternion = numbers_field(pose, "orientation", place, 4)
    length = math.hypot(*quaternion)
    if abs(length - 1.0) > QUATERNION_TOLERANCE:
        raise place.fail(f"'orientation' has length {length:.6g}, expected a unit quaternion "
                         f"[x, y, z, w] (length 1 within {QUATERNION_TOLERANCE:g})")
    numbers_field(pose, "position_std", place, 3, low=0.0)
    number_field(pose, "angular_std_deg", place, low=0.0, high=180.0)


def _check_effect(node: dict, action: str, place: Place, model: ModelIndex) -> None:
    effect = object_field(node, "effect", place)
    place = place.at("'effect'")
    if action in _EFFECTS:
        check_keys(effect, place, ("grasp",))
        if effect["grasp"] != _EFFECTS[action]:
            raise wrong(place, "grasp", effect["grasp"],
                         f"{_EFFECTS[action]!r} for a {action!r} keyframe")
        return
    check_keys(effect, place, ("changed",))
    for i, name in enumerate(list_field(effect, "changed", place)):
        if not isinstance(name, str) or name not in model.attributes:
            raise wrong(place, f"changed[{i}]", name, "a declared attribute's name")


def _keyframe_node(node: dict, place: Place, model: ModelIndex) -> None:
    """A robot keyframe: action, gripper command, pose in its frame, effect, domain."""
    check_keys(node, place, ("id", "kind", "order", "action", "gripper", "frame", "pose", "effect",
                        "unary", "evidence"))
    action = choice_field(node, "action", place, _ACTIONS)
    choice_field(node, "gripper", place, _GRIPPERS)
    frame = choice_field(node, "frame", place, _FRAMES)
    _check_pose(node, place)
    _check_effect(node, action, place, model)
    if frame == "base" and object_field(node, "unary", place):
        raise place.fail("a base-frame group selects no object, so its 'unary' must be {}")
    _check_unary(node, place, model)
    evidence_field(node, place)


def _situational_node(node: dict, place: Place, model: ModelIndex) -> None:
    """An object related to its anchor's object, with one relation edge from the anchor."""
    check_keys(node, place, ("id", "kind", "order", "anchor", "relation", "unary", "evidence"))
    anchor = node["anchor"]
    if not isinstance(anchor, str) or anchor not in model.nodes:
        raise wrong(place, "anchor", anchor, "the id of a group in 'nodes'")
    if (model.nodes[anchor]["kind"] not in ("keyframe", "situational")
            or not model.selects_object(anchor)):
        raise place.fail(f"its anchor {show(anchor)} is neither a keyframe group with frame "
                         "'object' nor a situational group")
    if model.order(anchor) >= node["order"]:
        raise place.fail(f"its anchor {show(anchor)} must come before it")
    relation = choice_field(node, "relation", place, RELATIONS)
    incoming = [e["key"] for e in model.edges
                if e["kind"] == SpatialRelation.tag and e["target"] == node["id"]]
    expected = SpatialRelation.key(anchor, relation, node["id"])
    if incoming != [expected]:
        raise place.fail(f"it needs exactly one relation constraint, {expected!r}; "
                         f"'edges' have {incoming or 'none'}")
    _check_unary(node, place, model)
    evidence_field(node, place)


#: Node checks by ``kind``: ``(node, place, model) -> None``, raising ModelFileError.
NODE_CHECKS: dict[str, Callable[[dict, Place, ModelIndex], None]] = {
    "initial": _initial_node,
    "keyframe": _keyframe_node,
    "situational": _situational_node,
}


# ---------------------------------------------------------------------- the checker


def _validate(data: Any, place: Place) -> dict:
    """Check a whole document; returns it (the same object) when it is a valid model."""
    _check_format(data, place)
    _check_document(data, place)
    _check_hygiene(data, place)
    schema = _check_graph(data["graph"], place)
    nodes = _index_nodes(data["nodes"], place, _removed_groups(data["graph"]))
    edges = _index_edges(data["edges"], nodes, place)
    model = ModelIndex(schema, nodes, edges)
    for name in sorted(nodes, key=model.order):
        NODE_CHECKS[nodes[name]["kind"]](nodes[name], place.at(f"group {show(name)}"), model)
    for edge in edges:
        where = place.at(f"constraint {show(edge['key'])}")
        kind = edge_kind(edge["kind"])
        kind.check_json(edge, where, model)
        built = kind.from_json((edge["source"], edge["target"]), edge).id
        if built != edge["key"]:  # a kind's own check may not say so: every id must
            raise where.fail(f"its key must be {built!r}: a constraint's id names its kind "
                             "and groups")
    _check_doubtful_names(data["graph"], nodes, edges, place)
    return data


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
    return TaskModel.from_document(_validate(data, _loading(source)))


# ------------------------------------------------------------------------- reading


def _parse(text: str, place: Place) -> Any:
    try:
        return parse_json(text)
    except JsonTextProblem as problem:
        raise _unreadable(problem, place) from None


def _unreadable(problem: JsonTextProblem, place: Place) -> KfsemError:
    """The error for a model file whose text is not a JSON document."""
    messages = {
        "syntax": f"it is not valid JSON ({problem.detail} at line {problem.line}, column "
                  f"{problem.column})",
        "bom": f"it is not valid JSON ({problem.detail} at line {problem.line}, column "
               f"{problem.column}); save it as UTF-8 without a byte-order mark",
        "depth": "it is not valid JSON here: its arrays or objects nest too deeply "
                 f"({problem.detail} at line {problem.line}, column {problem.column}; a task "
                 f"model nests at most {MAX_DEPTH} levels)",
        "repeated_key": f"one of its JSON objects has the key {show(problem.key)} twice",
        "digits": f"it is not valid JSON here ({problem.detail})",
        "encoding": f"it is not UTF-8 text (byte {problem.offset} cannot be decoded)",
        "size": f"it is {problem.detail}",
    }
    return place.fail(messages[problem.reason])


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
        data = read_input(path)
    except OSError as error:
        raise ModelFileError(f"cannot read model file '{source}': "
                             f"{error.strerror or error}") from None
    except JsonTextProblem as problem:
        raise _unreadable(problem, _loading(source)) from None
    return model_from_bytes(data, source=source)


def model_from_bytes(data: bytes, *, source: str = "<memory>") -> TaskModel:
    """A model file's bytes, read as :func:`load_model` reads the file ``source``."""
    try:
        text = decode_utf8(data)
    except JsonTextProblem as problem:
        raise _unreadable(problem, _loading(source)) from None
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


def model_text(model: TaskModel, path: str | Path = "<memory>") -> str:
    """The model file's text for ``model``, validated completely first (exactly as
    :func:`load_model` will check it); ``path`` names it in a :class:`ModelFileError`."""
    place = _saving(path)
    if not isinstance(model, TaskModel):
        raise place.fail(f"save_model takes a TaskModel, got {type(model).__name__}")
    try:
        document = model.to_dict()
    except (KeyError, TypeError, ValueError) as error:  # a hand-built graph without orders
        raise place.fail(f"its graph cannot be serialised ({error!r})") from None
    _validate(document, place)
    try:
        return dumps(document) + "\n"
    except (TypeError, ValueError) as error:  # unreachable after _validate; kept as a guard
        raise place.fail(f"it cannot be written as JSON ({error})") from None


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
    text = model_text(model, path)
    try:
        write_text_atomically(path, text)
    except KfsemError as error:
        raise ModelFileError(str(error)) from None
