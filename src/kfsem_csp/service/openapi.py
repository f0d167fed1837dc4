"""The OpenAPI 3.1 document of ``kfsem serve`` (``GET /api/openapi.json``), generated from
the route table (:data:`kfsem_csp.service.api.ROUTES`) and the JSON Schemas the package
ships (:mod:`kfsem_csp.schemas`).

OpenAPI 3.1 takes JSON Schema 2020-12 as it is, so each shipped schema goes into
``components/schemas`` whole; only its internal references (``#/$defs/...``) are rewritten
to point at its new place in this document. The envelopes the service wraps around the
library's answers (the model's name and version, the words an operator reads) are
described here.
"""

from __future__ import annotations

import functools
from typing import Any

from .. import __version__, schemas
from .api import PARAMETERS, ROUTES, Route

__all__ = ["ANSWER", "openapi_document"]


def _moved(value: Any, prefix: str) -> Any:
    """``value`` with every ``$ref`` into its own ``$defs`` pointing under ``prefix``."""
    if isinstance(value, dict):
        return {key: (prefix + item[1:] if key == "$ref" and isinstance(item, str)
                      and item.startswith("#/") else _moved(item, prefix))
                for key, item in value.items()}
    if isinstance(value, list):
        return [_moved(item, prefix) for item in value]
    return value


def _ref(name: str) -> dict[str, str]:
    return {"$ref": f"#/components/schemas/{name}"}


_NAMED = {"name": {"type": "string"}, "version": {"type": "integer", "minimum": 1}}
_TEXT = {"type": "array", "items": {"type": "string"},
         "description": "The answer in words, line by line, as the kfsem command prints it."}
_QUESTION = {
    "type": "object", "required": ["about", "question", "chance", "impact"],
    "properties": {"about": {"type": "string"}, "question": {"type": "string"},
                   "chance": {"type": "number"}, "impact": {"type": "integer"},
                   "grouping": {"type": "object", "additionalProperties": {"type": "string"}},
                   "also": {"type": "array", "items": {"type": "string"}}},
    "description": "A yes/no question for the teacher (kfsem_csp.Question.to_dict())."}


#: An answer to a question (``POST .../answers``); the service checks bodies against it.
ANSWER = {"type": "object", "required": ["question", "answer"], "additionalProperties": False,
          "properties": {"question": _QUESTION, "answer": {"enum": ["yes", "no"]}}}


def _envelope(required: list[str], **properties: Any) -> dict[str, Any]:
    return {"type": "object", "required": ["name", "version", *required],
            "properties": {**_NAMED, **properties}}


def _service_schemas() -> dict[str, Any]:
    worded = {"type": "object", "description": "The library's answer (to_dict())."}
    return {
        "Error": {"type": "object", "required": ["error"], "properties": {"error": {
            "type": "object", "required": ["type", "message", "place"],
            "properties": {"type": {"type": "string", "description": "The error's class."},
                           "message": {"type": "string"},
                           "place": {"type": "object", "description": "Where in the input: "
                                     "file, demonstration, keyframe, object_id, field, parts."}}}}},
        "Stored": _envelope(["doubtful"], doubtful={"type": "array", "items": {"type": "string"}},
                            report=worded, report_text=_TEXT, kept={"type": "boolean"},
                            answered_version={"type": "integer"}),
        "Solved": _envelope(["solution", "ros", "text"], solution=_ref("solution"),
                            ros={"type": ["object", "null"], "description": "The targets in "
                                 "ROS field layout: pose_array (geometry_msgs/PoseArray), "
                                 "targets (geometry_msgs/PoseStamped each, with the gripper "
                                 "state), tf_static (tf2_msgs/TFMessage); null without targets."},
                            text=_TEXT),
        "GroupingsPage": _envelope(
            ["status", "offset", "limit", "groupings", "complete", "next"],
            status={"enum": ["feasible", "infeasible", "unknown"]},
            offset={"type": "integer"}, limit={"type": "integer"},
            groupings={"type": "array", "items": _ref("solution")},
            complete={"type": "boolean"}, next={"type": ["integer", "null"]}),
        "Worded": {**_envelope([], explanation=worded, corrections=worded, repairs=worded,
                               plan=worded, report=worded, text=_TEXT),
                   "description": "One of explanation, corrections, repairs, plan or report, "
                                  "and its text."},
        "Questions": _envelope(["questions"], questions={"type": "array", "items": _QUESTION}),
        "Answer": ANSWER,
        "Cut": {**_envelope(["status", "message"], status={"const": "unknown"},
                            message={"type": "string"}),
                "description": "A request cut at its time limit: nothing was decided."},
        "Validated": {"type": "object", "required": ["valid", "format", "summary"],
                      "properties": {"valid": {"const": True}, "format": {"type": "string"},
                                     "summary": {"type": "string"},
                                     "formats": {"type": "array", "items": {"type": "string"}}}},
        "Listing": {"type": "object", "description": "The store's models, or a model's versions."},
    }


_BODIES = {"scene": ["scene"], "demonstrations": ["demonstrations"], "model": ["model"],
           "any": ["demonstrations", "scene", "model"],
           "scene_or_demonstrations": ["scene", "demonstrations"]}
_ANSWERS = {"solve": "Solved", "groupings": "GroupingsPage", "questions": "Questions",
            "put_model": "Stored", "learn": "Stored", "answers": "Stored",
            "validate": "Validated"}


def _body(route: Route) -> dict[str, Any]:
    if route.body == "answer":
        schema: dict[str, Any] = _ref("Answer")
    else:
        kinds = _BODIES[route.body or ""]
        schema = _ref(kinds[0]) if len(kinds) == 1 else {"oneOf": [_ref(k) for k in kinds]}
    return {"required": route.body != "scene_or_demonstrations",
            "content": {"application/json": {"schema": schema}}}


def _operation(route: Route) -> dict[str, Any]:
    answer = _ANSWERS.get(route.operation or "", "Worded" if route.operation else "Listing")
    if route.path.endswith("/versions/{version}"):
        answer = "model"
    success = {"description": "OK", "content": {"application/json": {"schema": (
        {"oneOf": [_ref(answer), _ref("Cut")]} if route.operation else _ref(answer))}}}
    error = {"description": "The KfsemError that refused the request, and its place.",
             "content": {"application/json": {"schema": _ref("Error")}}}
    entry: dict[str, Any] = {
        "operationId": route.operation_id, "summary": route.summary,
        "responses": {("201" if route.operation in ("put_model", "learn", "answers") else "200"):
                      success, "400": error, "401": error, "404": error, "413": error}}
    names = [part[1:-1] for part in route.path.split("/") if part.startswith("{")]
    entry["parameters"] = [
        {"name": n, "in": "path", "required": True,
         "schema": {"type": "integer", "minimum": 1} if n == "version" else
         {"type": "string", "pattern": "^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"}} for n in names] + [
        {"name": p, "in": "query", "required": False, "schema": PARAMETERS[p].schema,
         "description": PARAMETERS[p].description} for p in route.query]
    if route.body is not None:
        entry["requestBody"] = _body(route)
    return entry


@functools.lru_cache(maxsize=1)
def _document() -> dict[str, Any]:
    components = {name: _moved(schemas.schema(name), f"#/components/schemas/{name}")
                  for name in schemas.NAMES}
    components.update(_service_schemas())
    paths: dict[str, dict[str, Any]] = {}
    for route in ROUTES:
        paths.setdefault(route.path, {})[route.method.lower()] = _operation(route)
    return {"openapi": "3.1.0",
            "info": {"title": "kfsem serve", "version": __version__,
                     "description": "Learn a task from keyframe demonstrations, reproduce it "
                                    "in scenes, explain and repair failures (docs/service.md)."},
            "components": {"schemas": components,
                           "securitySchemes": {"token": {"type": "http", "scheme": "bearer"}}},
            "security": [{}, {"token": []}],
            "paths": paths}


def openapi_document() -> dict[str, Any]:
    """The OpenAPI 3.1 document, a new copy each call."""
    import copy

    return copy.deepcopy(_document())
