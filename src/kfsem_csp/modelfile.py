"""Stage 6b: the task-model file: versioned, human-readable JSON, lossless.

The document is networkx's node-link form of the graph with a ``format``
field (``kfsem.model/1``) in front; see ``docs/model-schema.md``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import networkx as nx

from .config import LearningConfig
from .errors import KfsemError, ModelFileError
from .taskmodel import MODEL_FORMAT, TaskModel

__all__ = ["save_model", "load_model", "model_from_dict"]

_NODE_KINDS = {"initial", "keyframe", "situational"}
_EDGE_KINDS = {"relation", "equal", "linear", "same_object", "distinct_object"}
_EDGE_FIELDS = {
    "relation": {"relation"},
    "equal": {"attribute", "chain"},
    "linear": {"attribute", "slope", "intercept", "tolerance"},
    "same_object": set(),
    "distinct_object": set(),
}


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
        items = [f"{inner}{json.dumps(k)}: {dumps(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and value and not _is_flat(value):
        inner = indent + " "
        return "[\n" + ",\n".join(inner + dumps(v, inner) for v in value) + "\n" + indent + "]"
    return json.dumps(value, ensure_ascii=False, allow_nan=False)


def save_model(model: TaskModel, path: str | Path) -> None:
    """Write a task model as human-readable JSON (``kfsem.model/1``)."""
    try:
        text = dumps(model.to_dict())
    except ValueError as error:  # NaN or infinity cannot be written losslessly
        raise ModelFileError(f"the model cannot be written as JSON: {error}") from None
    try:
        Path(path).write_text(text + "\n", encoding="utf-8")
    except OSError as error:
        raise ModelFileError(f"cannot write the model to '{path}': {error}") from None


def _fail(source: str, problem: str) -> ModelFileError:
    return ModelFileError(f"model file '{source}': {problem}. Learn the model again with "
                          "`kfsem learn` (or kfsem_csp.learn and save_model).")


def _validate(graph: nx.MultiDiGraph, source: str) -> None:
    for key in ("frame", "attributes", "config"):
        if key not in graph.graph:
            raise _fail(source, f"the graph lacks '{key}'")
    try:
        LearningConfig.from_dict(graph.graph["config"])
    except (KfsemError, TypeError) as error:
        raise _fail(source, f"its learning config is invalid ({error})") from None
    orders = []
    for name, data in graph.nodes(data=True):
        if data.get("kind") not in _NODE_KINDS or not isinstance(data.get("order"), int):
            raise _fail(source, f"group '{name}' has no valid kind and order")
        orders.append(data["order"])
        for attribute, entry in data.get("unary", {}).items():
            if attribute not in graph.graph["attributes"]:
                raise _fail(source, f"group '{name}' constrains undeclared attribute '{attribute}'")
            needed = {"value"} if entry.get("kind") == "discrete" else {"low", "high"}
            if not needed <= set(entry):
                raise _fail(source, f"unary constraint on {name}.{attribute} lacks {sorted(needed)}")
        if data["kind"] == "keyframe" and data.get("frame") not in ("object", "base"):
            raise _fail(source, f"group '{name}' has no frame 'object' or 'base'")
    if sorted(orders) != list(range(1, len(orders) + 1)):
        raise _fail(source, "the groups' order numbers are not 1, 2, ...")
    for u, v, key, data in graph.edges(keys=True, data=True):
        kind = data.get("kind")
        if kind not in _EDGE_KINDS:
            raise _fail(source, f"constraint '{key}' has unknown kind {kind!r}")
        missing = _EDGE_FIELDS[kind] - set(data)
        if missing:
            raise _fail(source, f"constraint '{key}' lacks {sorted(missing)}")


def model_from_dict(data: Any, *, source: str = "<memory>") -> TaskModel:
    """Rebuild a task model from the document :meth:`TaskModel.to_dict` gives."""
    if not isinstance(data, dict) or "format" not in data:
        raise _fail(source, "it has no 'format' field; it is not a kfsem task model")
    if data["format"] != MODEL_FORMAT:
        raise _fail(source, f"its format is {data['format']!r}; this version reads "
                            f"{MODEL_FORMAT!r}")
    body = {k: v for k, v in data.items() if k != "format"}
    try:
        graph = nx.node_link_graph(body, directed=True, multigraph=True, edges="edges")
    except (KeyError, TypeError, nx.NetworkXError) as error:
        raise _fail(source, f"its graph is malformed ({error!r})") from None
    _validate(graph, source)
    return TaskModel(graph)


def load_model(path: str | Path) -> TaskModel:
    """Read a task model written by :func:`save_model`.

    Raises
    ------
    ModelFileError
        When the file is missing, not JSON, of another format version, or
        its graph is inconsistent.
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ModelFileError(f"cannot read model file '{source}': {error}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise _fail(source, f"it is not valid JSON ({error.msg} at line {error.lineno})") from None
    return model_from_dict(data, source=source)
