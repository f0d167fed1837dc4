"""The routes of ``kfsem serve``, as data: one table that both the application
(:mod:`kfsem_csp.service.app`) and its OpenAPI document (:mod:`kfsem_csp.service.openapi`)
are built from, so that the two cannot disagree.

Each query parameter is parsed and range-checked here, before any work is sent to a worker:
a bad one is a 400 naming it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .work import BadRequest

__all__ = ["PARAMETERS", "ROUTES", "Parameter", "Route", "parse_parameters"]


@dataclass(frozen=True)
class Parameter:
    """A query parameter: its JSON Schema (for the OpenAPI document) and its parser."""

    name: str
    schema: dict[str, Any]
    description: str
    parse: Callable[[str], Any]


def _whole(name: str, low: int, high: int | None = None) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            value = None
        if value is None or value < low or (high is not None and value > high):
            span = f">= {low}" if high is None else f"from {low} to {high}"
            raise BadRequest(f"query parameter {name}={text!r}: give a whole number {span}")
        return value
    return parse


def _seconds(name: str, low_exclusive: bool) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or value < 0 or (low_exclusive and value == 0):
            bound = "> 0" if low_exclusive else ">= 0"
            raise BadRequest(f"query parameter {name}={text!r}: give a finite number {bound}")
        return value
    return parse


def _flag(name: str) -> Callable[[str], bool]:
    def parse(text: str) -> bool:
        if text.lower() in ("true", "1", "yes"):
            return True
        if text.lower() in ("false", "0", "no"):
            return False
        raise BadRequest(f"query parameter {name}={text!r}: give true or false")
    return parse


def _parameter(name: str, kind: str, description: str, **bounds: Any) -> Parameter:
    if kind == "whole":
        schema = {"type": "integer", "minimum": bounds["low"],
                  **({"maximum": bounds["high"]} if "high" in bounds else {})}
        return Parameter(name, schema, description, _whole(name, bounds["low"], bounds.get("high")))
    if kind == "seconds":
        schema = {"type": "number", ("exclusiveMinimum" if bounds["positive"] else "minimum"): 0}
        return Parameter(name, schema, description, _seconds(name, bounds["positive"]))
    return Parameter(name, {"type": "boolean"}, description, _flag(name))


#: Every query parameter the routes take, by name.
PARAMETERS = {p.name: p for p in (
    _parameter("version", "whole", "The model's version (default: the newest).", low=1),
    _parameter("time_limit", "seconds", "Seconds for the call (at most the server's "
               "--time-limit, its default). When it runs out the status is unknown.",
               positive=True),
    _parameter("approach", "seconds", "Also give each target's approach pose this many "
               "metres back along the tool's -z axis.", positive=False),
    _parameter("plausibility", "flag", "Also judge the grouping: how many readings of the "
               "demonstrations accept it."),
    _parameter("plausible", "flag", "List every grouping some reading of the demonstrations "
               "accepts, most plausible first, each with its plausibility."),
    _parameter("offset", "whole", "The first grouping of the page (from 0).", low=0),
    _parameter("limit", "whole", "How many (groupings on a page, corrections, repairs).",
               low=1, high=1000),
    _parameter("additions", "flag", "Whether a repair may add objects (default true)."),
    _parameter("max_repetitions", "whole", "At most this many repetitions.", low=1),
    _parameter("paper", "flag", "Learn under the paper's rules (LearningConfig.paper())."),
)}


@dataclass(frozen=True)
class Route:
    """One operation of the API.

    ``body`` names the shipped JSON Schema the request body must meet (``"scene"``,
    ``"demonstrations"``, ``"model"``), ``"any"`` for any kfsem document, ``"answer"`` for
    an answer to a question, or None for no body; ``operation`` is the worker's
    (:data:`kfsem_csp.service.work.OPERATIONS`), or None for what the service answers
    itself from the store.
    """

    method: str
    path: str
    operation: str | None
    summary: str
    body: str | None = None
    parameters: tuple[str, ...] = ()
    timed: bool = False  # the library call itself takes the time limit

    @property
    def query(self) -> tuple[str, ...]:
        """Every query parameter it takes: a worker's route takes ``time_limit`` too (the
        request is cut there and answers ``unknown``)."""
        return self.parameters if self.operation is None or "time_limit" in self.parameters \
            else ("time_limit", *self.parameters)

    @property
    def operation_id(self) -> str:
        return f"{self.method.lower()}_{self.operation or self.path.strip('/').replace('/', '_')}"


_SCENE_WORK = ("version", "time_limit")

#: Every route, in the order the OpenAPI document lists them.
ROUTES = (
    Route("GET", "/api/health", None, "Whether the service is up, its version and workers."),
    Route("GET", "/api/models", None, "Every model in the store and its versions."),
    Route("GET", "/api/models/{name}", None, "A model's versions."),
    Route("GET", "/api/models/{name}/versions/{version}", None,
          "One version of a model: the kfsem.model/1 document."),
    Route("POST", "/api/models/{name}", "put_model",
          "Store a model file as the next version of name.", body="model"),
    Route("POST", "/api/models/{name}/learn", "learn",
          "Learn from demonstrations and store the model as the next version of name, with "
          "its learning report.", body="demonstrations", parameters=("paper",)),
    Route("GET", "/api/models/{name}/report", "report", "The learning report of a version.",
          parameters=("version",)),
    Route("POST", "/api/models/{name}/solve", "solve",
          "The first grouping of a scene and its targets (in the library's layout and in ROS "
          "field layout), or why there is none.", body="scene",
          parameters=(*_SCENE_WORK, "approach", "plausibility"), timed=True),
    Route("GET", "/api/models/{name}/scene", None,
          "The last scene solved against the model since the service started (what the "
          "robot saw): the kfsem.scene/1 document as it was posted."),
    Route("POST", "/api/models/{name}/groupings", "groupings",
          "A page of a scene's groupings, in the documented order.", body="scene",
          parameters=(*_SCENE_WORK, "offset", "limit", "plausible"), timed=True),
    Route("POST", "/api/models/{name}/explain", "explain",
          "Why a scene has no grouping: a minimal set of constraints, in words.", body="scene",
          parameters=_SCENE_WORK, timed=True),
    Route("POST", "/api/models/{name}/corrections", "corrections",
          "The fewest learned constraints to relax so that the scene has a grouping.",
          body="scene", parameters=(*_SCENE_WORK, "limit"), timed=True),
    Route("POST", "/api/models/{name}/repairs", "repairs",
          "The cheapest changes to the scene that give it a grouping.", body="scene",
          parameters=(*_SCENE_WORK, "limit", "additions"), timed=True),
    Route("POST", "/api/models/{name}/repetitions", "repetitions",
          "The most repetitions of the task in the scene, in execution order.", body="scene",
          parameters=(*_SCENE_WORK, "max_repetitions"), timed=True),
    Route("GET", "/api/models/{name}/questions", "questions",
          "The questions for the teacher about what the demonstrations leave to chance.",
          parameters=("version",)),
    Route("POST", "/api/models/{name}/questions", "questions",
          "Questions about a scene (would this grouping also do?) or about the "
          "demonstrations the model was learned from.", body="scene_or_demonstrations",
          parameters=("version",)),
    Route("POST", "/api/models/{name}/answers", "answers",
          "Answer a question: the answered model is stored as the next version.",
          body="answer", parameters=("version",)),
    Route("POST", "/api/validate", "validate",
          "Check a document (demonstrations, scene or model) as kfsem validate does.",
          body="any"),
)


def parse_parameters(route: Route, query: dict[str, str]) -> dict[str, Any]:
    """The route's query parameters, parsed; a BadRequest names any unknown or bad one."""
    unknown = sorted(set(query) - set(route.query))
    if unknown:
        takes = ", ".join(route.query) or "none"
        raise BadRequest(f"{route.method} {route.path} takes no query parameter "
                         f"{', '.join(unknown)}; it takes: {takes}")
    return {name: PARAMETERS[name].parse(text) for name, text in query.items()}
