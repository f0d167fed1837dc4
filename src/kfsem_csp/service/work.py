"""What one request of ``kfsem serve`` does, in a worker process: from its body and
parameters to its response, with nothing shared between requests but the model store.

Every body is read as the library reads a file: the strict JSON reader, then the shipped
JSON Schema of the format it must be (:mod:`kfsem_csp.schemas`, compiled by
``fastjsonschema``), then
the loader of that format, which stays the reference (it checks what a schema cannot say).
A bad body raises a :class:`~kfsem_csp.KfsemError` naming the place; :func:`perform` turns
it into a 4xx response. Models are read from the store by name and version; a version never
changes once written, so each worker keeps the last ones it read.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .. import schemas
from ..config import LearningConfig
from ..errors import KfsemError, Place
from ..io.inputs import (
    DEMONSTRATIONS_FORMAT,
    SCENE_FORMAT,
    demonstrations_from_dict,
    parse_document,
    scene_from_dict,
)
from ..io.json_text import JsonTextProblem, decode_utf8
from ..io.model_file import model_from_dict
from ..io.model_store import MissingModelError, ModelStore
from ..io.validation import KNOWN_FORMATS, document_summary
from ..model.answers import Question
from ..model.task_model import TaskModel
from ..records import DemonstrationSet, Scene
from ..results import LearningReport, Solution, SolveStatus

__all__ = ["BadRequest", "Request", "Response", "perform"]

#: The operations a request may ask for, each a function of a :class:`Request`.
OPERATIONS: dict[str, Callable[[Request], Response]] = {}


class BadRequest(KfsemError):
    """A request the service refuses: a parameter out of range, a body of the wrong kind."""


@dataclass(frozen=True)
class Request:
    """One request, as the worker is sent it (picklable): which operation, on which model,
    with the body's bytes and the query's parameters (already checked by the app)."""

    operation: str
    store: str
    name: str | None = None
    version: int | None = None
    body: bytes = b""
    params: Mapping[str, Any] = field(default_factory=dict)
    time_limit: float | None = None


@dataclass(frozen=True)
class Response:
    """The HTTP status and the JSON document of a response."""

    status: int
    document: dict[str, Any]


def operation(name: str) -> Callable[[Callable[[Request], Response]], Callable[[Request], Response]]:
    def register(function: Callable[[Request], Response]) -> Callable[[Request], Response]:
        OPERATIONS[name] = function
        return function
    return register


#: The fields of a :class:`~kfsem_csp.errors.Place` an error's answer tells a client.
_PLACE_FIELDS = ("file", "demonstration", "keyframe", "object_id", "field", "parts")


def error_body(kind: str, message: str, place: Mapping[str, Any] | None = None
               ) -> dict[str, Any]:
    """Every refusal's body: ``{"error": {"type", "message", "place"}}``."""
    return {"error": {"type": kind, "message": message, "place": dict(place or {})}}


def error_document(error: KfsemError) -> dict[str, Any]:
    """The body of a KfsemError's answer: its class, its message and where in the input it
    is (the fields of its place that are set)."""
    where: dict[str, Any] = {}
    for key in _PLACE_FIELDS:
        value = getattr(error.place, key)
        if value not in (None, ()):
            where[key] = list(value) if key == "parts" else str(value) if key == "file" else value
    return error_body(type(error).__name__, str(error), where)


def refusal(error: KfsemError) -> Response:
    """The 4xx of a KfsemError: 404 for a model or version the store does not hold (worded
    without the store's folder or its other models: a client needs neither), else 400."""
    if isinstance(error, MissingModelError):
        missing = f"no model named {error.name!r}" if error.version is None else \
            f"model {error.name!r} has no version {error.version}"
        reworded = MissingModelError(f"there is {missing}; GET /api/models lists the models and "
                                     "their versions", error.name, error.version)
        return Response(404, error_document(reworded))
    return Response(400, error_document(error))


def internal(error: Exception) -> Response:
    """A 500 for a bug: its class and message, and what to do (the worker goes on)."""
    return Response(500, error_body("InternalError", (
        f"internal error ({type(error).__name__}: {error}); please report it with the "
        "request that caused it")))


def perform(request: Request) -> Response:
    """The response to ``request``: its operation's, or a 4xx carrying the KfsemError."""
    try:
        return OPERATIONS[request.operation](request)
    except KfsemError as error:
        return refusal(error)


# ------------------------------------------------------------------------------ bodies

@functools.cache
def _validator(name: str) -> Callable[[Any], Any]:
    """The shipped schema ``name`` (or ``"answer"``, the OpenAPI document's schema of an
    answer) compiled to Python (fastjsonschema): 30 times faster than
    jsonschema on a 10,000-object scene (0.3 s against 8.5 s), and on every mutated and valid
    file of the schema tests its verdict is jsonschema's (tests/test_service.py)."""
    import fastjsonschema

    from .openapi import ANSWER

    validate: Callable[[Any], Any] = fastjsonschema.compile(
        ANSWER if name == "answer" else schemas.schema(name))
    return validate


def _document(body: bytes, what: str) -> Any:
    """The JSON document of a request body, read as strictly as a file."""
    try:
        text = decode_utf8(body)
    except JsonTextProblem:
        raise BadRequest(f"the request body is not UTF-8 text; send {what} as UTF-8 JSON") \
            from None
    return parse_document(text, "request body")


def _format(document: Any) -> str | None:
    """The ``format`` a document names (None unless it names one as a string)."""
    kind = document.get("format") if isinstance(document, dict) else None
    return kind if isinstance(kind, str) else None


def _parts(path: Any) -> tuple[str, ...]:
    """fastjsonschema's path (``["data", "objects", "3"]``) as the document's parts."""
    return tuple(str(p) for p in list(path)[1:])


def checked(document: Any, schema_name: str) -> None:
    """Raise a :class:`BadRequest` naming the place where ``document`` breaks the shipped
    JSON Schema ``schema_name``."""
    import fastjsonschema

    try:
        _validator(schema_name)(document)
    except fastjsonschema.JsonSchemaValueException as error:
        parts = _parts(error.path)
        words = error.message.removeprefix(error.name or "").strip() or error.message
        where = "docs/service.md" if schema_name == "answer" else "docs/formats.md"
        raise BadRequest(f"request body: at {'/'.join(parts) or '(the document)'}: {words} "
                         f"(the {schema_name} JSON Schema, {where})",
                         place=Place(header="request body", parts=parts)) from None


def _body(request: Request, schema_name: str, what: str) -> Any:
    document = _document(request.body, what)
    checked(document, schema_name)
    return document


def scene_of(request: Request) -> Scene:
    return scene_from_dict(_body(request, "scene", "a kfsem.scene/1 document"),
                           source="request body")


def demonstrations_of(request: Request) -> DemonstrationSet:
    return demonstrations_from_dict(_body(request, "demonstrations",
                                          "a kfsem.demonstrations/1 document"),
                                    source="request body")


# ------------------------------------------------------------------------------ models

@functools.lru_cache(maxsize=32)
def _stored_model(path: str) -> TaskModel:
    from ..io.model_file import load_model

    return load_model(path)


@functools.cache
def _store(root: str) -> ModelStore:
    """The store of ``root``, made once per worker (it creates its folder when missing)."""
    return ModelStore(root)


def model_of(request: Request) -> tuple[TaskModel, int]:
    """The requested version of the model (the newest when none) and its number."""
    assert request.name is not None
    stored = _store(request.store).version(request.name, request.version)
    return _stored_model(str(stored.path)), stored.version


def _saved(request: Request, model: TaskModel, **more: Any) -> Response:
    assert request.name is not None
    stored = _store(request.store).save(request.name, model)
    return Response(201, {"name": stored.name, "version": stored.version,
                          "doubtful": list(model.doubtful), **more})


@operation("put_model")
def _put_model(request: Request) -> Response:
    model = model_from_dict(_body(request, "model", "a kfsem.model/1 document"),
                            source="request body")
    return _saved(request, model)


@operation("learn")
def _learn(request: Request) -> Response:
    from ..learn.learner import learn
    from ..learn.report import learning_report

    demonstrations = demonstrations_of(request)
    config = LearningConfig.paper() if request.params.get("paper") else None
    model = learn(demonstrations, config=config)
    return _saved(request, model, **_report_parts(learning_report(model, demonstrations)))


@operation("report")
def _report(request: Request) -> Response:
    from ..learn.report import learning_report

    model, version = model_of(request)
    return _reply(request, version, **_report_parts(learning_report(model)))


def _report_parts(report: LearningReport) -> dict[str, Any]:
    return {"report": report.to_dict(), "report_text": list(report.lines())}


# ------------------------------------------------------------------------------ scenes

def _reply(request: Request, version: int, **parts: Any) -> Response:
    return Response(200, {"name": request.name, "version": version, **parts})


def _ros(solution: Solution, scene: Scene, approach: float | None) -> dict[str, Any] | None:
    """The targets in ROS field layout, stamped with the scene's time (0 without one:
    ROS reads a zero stamp as "the latest", which is what a robot acting now wants)."""
    from ..io.bag_writing import ros_messages

    if not solution.feasible or not solution.targets:
        return None
    return ros_messages(solution, start_time_ns=scene.stamp_ns or 0, approach=approach)


@operation("solve")
def _solve(request: Request) -> Response:
    from ..reproduce.solving import solve

    model, version = model_of(request)
    scene = scene_of(request)
    solution = solve(model, scene, time_limit=request.time_limit)
    if request.params.get("plausibility") and solution.feasible:
        from ..asking import with_plausibility

        solution = with_plausibility(model, scene, solution)
    approach = request.params.get("approach")
    return _reply(request, version, solution=solution.to_dict(approach),
                  ros=_ros(solution, scene, approach), text=_solution_text(solution, model, scene,
                                                                           approach))


def _solution_text(solution: Solution, model: TaskModel, scene: Scene,
                   approach: float | None) -> list[str]:
    if solution.feasible:
        return list(solution.lines(model, scene, approach))
    if solution.explanation is not None:
        return list(solution.explanation.lines())
    return ["  no answer: the time limit came before a grouping was found or ruled out"]


@operation("groupings")
def _groupings(request: Request) -> Response:
    offset, limit = int(request.params.get("offset", 0)), int(request.params.get("limit", 20))
    model, version = model_of(request)
    scene = scene_of(request)
    if request.params.get("plausible"):
        from ..asking import plausible_groupings

        found = plausible_groupings(model, scene)
        page, complete, status = found[offset:offset + limit], offset + limit >= len(found), \
            SolveStatus.FEASIBLE if found else SolveStatus.INFEASIBLE
    else:
        from ..reproduce.solving import enumerate_groupings

        groupings = enumerate_groupings(model, scene, limit=offset + limit + 1,
                                        time_limit=request.time_limit)
        every = list(groupings)
        page = every[offset:offset + limit]
        complete = groupings.complete and len(every) <= offset + limit
        status = groupings.status
    return _reply(request, version, status=status.value, offset=offset, limit=limit,
                  groupings=[s.to_dict() for s in page], complete=complete,
                  next=None if complete else offset + limit)


def _answered(request: Request, key: str, call: Callable[[TaskModel, Scene], Any]) -> Response:
    """The answer of a library call on the requested model and the body's scene, under
    ``key``, with its lines."""
    model, version = model_of(request)
    scene = scene_of(request)
    found = call(model, scene)
    lines = found.lines(model, scene) if key == "plan" else found.lines()
    return _reply(request, version, **{key: found.to_dict()}, text=list(lines))


@operation("explain")
def _explain(request: Request) -> Response:
    from ..reproduce.explanation import explain

    return _answered(request, "explanation",
                     lambda model, scene: explain(model, scene, time_limit=request.time_limit))


@operation("corrections")
def _corrections(request: Request) -> Response:
    from ..reproduce.corrections import corrections

    return _answered(request, "corrections", lambda model, scene: corrections(
        model, scene, limit=request.params.get("limit", 1), time_limit=request.time_limit))


@operation("repairs")
def _repairs(request: Request) -> Response:
    from ..reproduce.repairs import repairs

    return _answered(request, "repairs", lambda model, scene: repairs(
        model, scene, limit=request.params.get("limit", 1),
        additions=request.params.get("additions", True), time_limit=request.time_limit))


@operation("repetitions")
def _repetitions(request: Request) -> Response:
    from ..reproduce.repetitions import plan_repetitions

    return _answered(request, "plan", lambda model, scene: plan_repetitions(
        model, scene, max_repetitions=request.params.get("max_repetitions"),
        time_limit=request.time_limit))


# --------------------------------------------------------------------------- questions

@operation("questions")
def _questions(request: Request) -> Response:
    from ..asking import questions

    model, version = model_of(request)
    if not request.body:
        asked = questions(model)
    else:
        document = _document(request.body, "a scene or the demonstrations")
        kind = _format(document)
        if kind not in (SCENE_FORMAT, DEMONSTRATIONS_FORMAT):
            raise BadRequest(f"request body: format is {kind!r}; send a kfsem.scene/1 document "
                             "(questions about its groupings), a kfsem.demonstrations/1 "
                             "document (about what they leave to chance), or no body")
        checked(document, schemas.FORMATS[kind])
        asked = (questions(model, scene=scene_from_dict(document, source="request body"))
                 if kind == SCENE_FORMAT else
                 questions(model, demonstrations_from_dict(document, source="request body")))
    return _reply(request, version, questions=[q.to_dict() for q in asked])


def question_from(entry: Mapping[str, Any], model: TaskModel) -> Question:
    """The question a client sends back (as the service listed it; its shape checked by the
    Answer schema already), checked against the model's open doubts."""
    asked = entry.get("also", [])
    grouping = entry.get("grouping", {})
    unknown = [a for a in (entry["about"], *asked) if a not in model.doubtful]
    if unknown:
        raise BadRequest(f"request body: question: the model has no open doubt "
                         f"{', '.join(map(repr, unknown))}; its doubts are "
                         f"{', '.join(model.doubtful) or 'none'}. List the questions again "
                         "(the model may have been answered since)")
    return Question(about=entry["about"], sentence=entry["question"],
                    chance=float(entry["chance"]), grouping=grouping, also=tuple(asked))


@operation("answers")
def _answers(request: Request) -> Response:
    model, version = model_of(request)
    document = _document(request.body, "an answer")
    if not isinstance(document, dict) or document.get("answer") not in ("yes", "no"):
        raise BadRequest("request body: send {\"question\": <a question as /questions lists "
                         "it>, \"answer\": \"yes\" | \"no\"}")
    checked(document, "answer")
    question = question_from(document["question"], model)
    yes = document["answer"] == "yes"
    return _saved(request, model.answered(question, yes), kept=question.keeps(yes),
                  answered_version=version)


@operation("validate")
def _validate(request: Request) -> Response:
    document = _document(request.body, "a kfsem document")
    kind = _format(document)
    if kind in schemas.FORMATS:
        checked(document, schemas.FORMATS[kind])
    fmt, detail = document_summary(document, "request body")
    return Response(200, {"valid": True, "format": fmt, "summary": detail,
                          "formats": list(KNOWN_FORMATS)})
