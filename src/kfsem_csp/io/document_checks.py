"""Field checks for JSON documents, each failure a ModelFileError naming its place.

The model file (:mod:`kfsem_csp.io.model_file`) and every constraint kind's
``check_json`` (:mod:`kfsem_csp.model.constraints`) use these, so that a message reads
the same wherever in a model a field is wrong: the file, then the group or constraint,
then the field, what was found and what was expected.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import KfsemError, ModelFileError, Place

__all__ = [
    "MAX_EXACT_INTEGER",
    "document",
    "ModelIndex",
    "Place",
    "SHOWN_CHARACTERS",
    "attribute_field",
    "check_between_objects",
    "check_keys",
    "choice_field",
    "choices",
    "evidence_field",
    "is_discrete_value",
    "is_number",
    "list_field",
    "number_field",
    "number_problem",
    "numbers_field",
    "object_field",
    "show",
    "text_field",
    "whole_field",
    "wrong",
]

#: Largest magnitude of a whole number where a number is expected: beyond it an
#: integer has no exact float, and numpy's arithmetic on it fails or rounds.
MAX_EXACT_INTEGER = 2 ** 53
#: Longest value shown in a message before it is cut short.
SHOWN_CHARACTERS = 60


def show(value: Any) -> str:
    """A value for an error message: short, printable, JSON words for true/false/null."""
    if value is True or value is False or value is None:
        return json.dumps(value)
    try:
        text = repr(value)  # repr escapes lone surrogates, so the message always prints
    except (ValueError, RecursionError):  # an int over Python's digit limit, a cycle
        return f"a {type(value).__name__} too large to print"
    if len(text) > SHOWN_CHARACTERS:
        text = text[:SHOWN_CHARACTERS - 3] + "..."
    return text


def document(header: str, advice: str = "") -> Place:
    """The place of a model document: messages start with ``header`` and raise a
    :class:`ModelFileError` (``Place`` is :class:`kfsem_csp.errors.Place`, re-exported
    here for the kinds' ``check_json``)."""
    return Place(header=header, advice=advice, error=ModelFileError)


def wrong(place: Place, key: str, value: Any, expected: str) -> KfsemError:
    return place.fail(f"{show(key)} is {show(value)}, expected {expected}")


def choices(options: Sequence[str]) -> str:
    return "one of " + ", ".join(repr(o) for o in options)


def check_keys(data: Mapping[str, Any], place: Place, required: Sequence[str],
          optional: Sequence[str] = ()) -> None:
    """Exactly the ``required`` keys, plus any ``optional`` ones: nothing misspelt or lost."""
    missing = [k for k in required if k not in data]
    if missing:
        raise place.fail(f"{show(missing[0])} is missing" if len(missing) == 1
                         else f"{', '.join(map(show, missing))} are missing")
    allowed = set(required) | set(optional)
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise place.fail(f"it has the unknown key(s) {', '.join(map(show, unknown))}; "
                         f"allowed are {', '.join(map(repr, sorted(allowed)))}")


def object_field(data: Mapping[str, Any], key: str, place: Place) -> dict:
    value = data[key]
    if not isinstance(value, dict):
        raise wrong(place, key, value, "a JSON object")
    return value


def list_field(data: Mapping[str, Any], key: str, place: Place, *, length: int | None = None,
          nonempty: bool = False) -> list:
    value = data[key]
    if not isinstance(value, list):
        raise wrong(place, key, value, "a JSON array")
    if length is not None and len(value) != length:
        raise wrong(place, key, value, f"an array of {length} numbers")
    if nonempty and not value:
        raise wrong(place, key, value, "a non-empty array")
    return value


def text_field(data: Mapping[str, Any], key: str, place: Place) -> str:
    value = data[key]
    if not isinstance(value, str) or not value:
        raise wrong(place, key, value, "a non-empty string")
    return value


def choice_field(data: Mapping[str, Any], key: str, place: Place, options: Sequence[str]) -> str:
    value = data[key]
    if not isinstance(value, str) or value not in options:
        raise wrong(place, key, value, choices(options))
    return value


def is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float))


def number_problem(value: Any) -> str | None:
    """Why ``value`` cannot serve as a number, or None when it can."""
    if not is_number(value):
        return "a number"
    if isinstance(value, int) and abs(value) > MAX_EXACT_INTEGER:
        return ("a number; a whole number must be at most 2**53 in size (write a "
                "larger one with a decimal point or an exponent, e.g. 1e20)")
    if not math.isfinite(value):
        return "a finite number (JSON has no NaN or infinity)"
    return None


def number_field(data: Mapping[str, Any], key: str, place: Place, *, low: float | None = None,
            high: float | None = None) -> float:
    """A finite number (int or float, never bool) within ``[low, high]`` when given."""
    value = data[key]
    problem = number_problem(value)
    if problem is None and low is not None and value < low:
        problem = f"a number of at least {low:g}"
    if problem is None and high is not None and value > high:
        problem = f"a number of at most {high:g}"
    if problem is not None:
        raise wrong(place, key, value, problem)
    return value


def whole_field(data: Mapping[str, Any], key: str, place: Place, *, low: int) -> int:
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise wrong(place, key, value, f"a whole number of at least {low}")
    return value


def numbers_field(data: Mapping[str, Any], key: str, place: Place, length: int, *,
             low: float | None = None) -> list:
    values = list_field(data, key, place, length=length)
    for i, value in enumerate(values):
        problem = number_problem(value)
        if problem is None and low is not None and value < low:
            problem = f"a number of at least {low:g}"
        if problem is not None:
            raise wrong(place, f"{key}[{i}]", value, problem)
    return values


def is_discrete_value(value: Any) -> bool:
    """A discrete attribute value: a string or a whole number (never bool, never float)."""
    return isinstance(value, str) or (isinstance(value, int) and not isinstance(value, bool))


@dataclass(frozen=True)
class ModelIndex:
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


def check_between_objects(edge: Mapping[str, Any], place: Place, model: ModelIndex,
                          expected_key: str) -> None:
    """Both groups select objects, the earlier one is the source, and the key says so."""
    for end in ("source", "target"):
        if not model.selects_object(edge[end]):
            raise place.fail(f"its {end} {show(edge[end])} selects no scene object (it is "
                             "not a situational or an object-frame keyframe group)")
    if model.order(edge["source"]) > model.order(edge["target"]):
        raise place.fail(f"it runs from {show(edge['source'])} back to "
                         f"{show(edge['target'])}; it must run from the earlier group")
    if edge["key"] != expected_key:
        raise place.fail(f"its key must be {expected_key!r}: a constraint's id names its "
                         "kind and groups")


def attribute_field(edge: Mapping[str, Any], place: Place, model: ModelIndex, kind: str) -> str:
    name = edge["attribute"]
    if not isinstance(name, str) or model.attributes.get(name) != kind:
        declared = [a for a, k in model.attributes.items() if k == kind]
        raise wrong(place, "attribute", name, f"a {kind} attribute declared in the graph's "
                                               f"'attributes' ({declared or 'none'})")
    return name


def evidence_field(item: Mapping[str, Any], place: Place) -> None:
    """Evidence is what learning saw; only its JSON form matters (checked already)."""
    object_field(item, "evidence", place)
