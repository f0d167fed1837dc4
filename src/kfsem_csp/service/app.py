"""The ``kfsem serve`` application: a Starlette app over a model store and a worker pool.

What the service answers itself (the store's listings, its health, the OpenAPI document,
the console's files) it answers here; every operation that reads a body runs in a worker
(:mod:`kfsem_csp.service.pool`). Safe by default: a token, when one is set, is required on
every ``/api`` request (``Authorization: Bearer TOKEN``); a body longer than the size limit
is refused (413) before it is read whole; each request runs within its time limit, and one
cut there answers ``unknown`` (200), never an error. A bad request gets a 4xx whose body is
``{"error": {"type", "message", "place"}}``, the :class:`~kfsem_csp.KfsemError` that
refused it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hmac
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Mapping
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import Request as HttpRequest
from starlette.responses import JSONResponse, Response
from starlette.routing import Route as StarletteRoute
from starlette.types import ASGIApp, Receive, Scope, Send

from .. import __version__
from ..errors import KfsemError
from ..io.model_store import ModelStore
from ..results import Solution, SolveStatus
from .api import PARAMETERS, ROUTES, Route, parse_parameters
from .openapi import openapi_document
from .pool import Cut, WorkerPool
from .work import BadRequest, Request, error_body, refusal

__all__ = ["Settings", "create_app"]

#: The console's files, served at / and /console/NAME.
_CONSOLE = ("index.html", "console.js", "console.css")
_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".css": "text/css; charset=utf-8"}


@dataclass(frozen=True)
class Settings:
    """How a service runs.

    Parameters
    ----------
    store
        The model store's folder (created if missing).
    token
        Required on every ``/api`` request when set (``Authorization: Bearer TOKEN``).
    workers
        Worker processes: requests beyond this many wait for one.
    time_limit
        Seconds a request may take at most (its ``time_limit`` may ask for less), from its
        arrival: waiting for a worker counts. A request still running ``grace`` seconds
        after it is cut off and answered ``unknown``.
    max_body
        The largest request body, in bytes.
    queue
        How many requests may wait for a worker; more are refused at once (503, with
        ``Retry-After``) rather than held, their bodies in memory, past any use.
    grace
        Seconds a request may run past its time limit before its worker is killed and the
        request answered ``unknown``: the library stops at the limit itself, then builds
        its answer (an explanation, the targets).
    """

    store: str | Path
    token: str | None = None
    workers: int = 2
    time_limit: float = 30.0
    max_body: int = 64 * 2**20
    grace: float = 2.0
    queue: int = 64


def _error(status: int, message: str, kind: str = "BadRequest",
           headers: Mapping[str, str] | None = None) -> JSONResponse:
    return JSONResponse(error_body(kind, message), status_code=status, headers=headers)


class _Guard:
    """The token check and the body size limit, before any route sees the request."""

    def __init__(self, app: ASGIApp, settings: Settings) -> None:
        self.app, self.settings = app, settings

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        token = self.settings.token
        if token is not None and scope["path"].startswith("/api"):
            given = headers.get("authorization", "")
            expected = f"Bearer {token}"
            if not hmac.compare_digest(given.encode(), expected.encode()):
                await _error(401, "this service requires a token: send the header "
                             "'Authorization: Bearer TOKEN' with the token it was started with",
                             "Unauthorized")(scope, receive, send)
                return
        length = headers.get("content-length")
        limit = self.settings.max_body
        if length is not None and not length.isdigit():
            await _error(400, f"the Content-Length header is {length!r}, not a number of "
                         "bytes")(scope, receive, send)
            return
        if length is not None and int(length) > limit:
            await _error(413, f"the request body is {length} bytes; this service takes at most "
                         f"{limit} bytes (kfsem serve --max-body)", "PayloadTooLarge")(
                             scope, receive, send)
            return
        await self.app(scope, _bounded(receive, limit), send)


class _TooLarge(Exception):
    pass


def _bounded(receive: Receive, limit: int) -> Receive:
    """``receive``, refusing a body (sent in chunks, with no length) longer than ``limit``."""
    seen = 0

    async def bounded() -> Any:
        nonlocal seen
        message = await receive()
        if message["type"] == "http.request":
            seen += len(message.get("body", b""))
            if seen > limit:
                raise _TooLarge
        return message
    return bounded


async def _body(request: HttpRequest, limit: int) -> bytes:
    try:
        return await request.body()
    except _TooLarge:
        raise HTTPException(413, f"the request body is longer than {limit} bytes, the most "
                            "this service takes (kfsem serve --max-body)") from None


def _query(http: HttpRequest) -> dict[str, str]:
    """The query's parameters; one given twice is refused rather than one of them dropped."""
    given = http.query_params.multi_items()
    twice = sorted({name for name, _ in given if sum(n == name for n, _ in given) > 1})
    if twice:
        raise BadRequest(f"query parameter {', '.join(twice)} given more than once; give "
                         "each once")
    return dict(given)


def _cut_answer(route: Route, request: Request, limit: float) -> dict[str, Any]:
    """What a request cut at its time limit answers: status unknown, as the library's own
    calls answer when their time limit runs out."""
    message = (f"the request did not finish within its time limit ({limit:g} s); nothing "
               "was decided. Ask again with a longer time_limit, or a smaller input")
    answer: dict[str, Any] = {"name": request.name, "version": request.version,
                              "status": SolveStatus.UNKNOWN.value, "message": message}
    if route.operation == "solve":
        answer.update(solution=Solution(SolveStatus.UNKNOWN).to_dict(), ros=None, text=[message])
    elif route.operation == "groupings":
        answer.update(groupings=[], complete=False, next=None)
    return answer


def _resolved(request: Request, store: ModelStore) -> Request:
    """``request`` naming the version it was for (the newest when it named none), when the
    store holds it: what a cut request answers."""
    if request.name is None or request.version is not None:
        return request
    try:
        newest = store.version(request.name).version
    except KfsemError:
        return request
    return dataclasses.replace(request, version=newest)


def _handler(route: Route, settings: Settings, pool: WorkerPool, store: ModelStore,
             seen: dict[str, bytes]) -> Callable[[HttpRequest], Awaitable[Response]]:

    async def handle(http: HttpRequest) -> Response:
        arrived = time.monotonic()
        params = parse_parameters(route, _query(http))
        limit = min(params.pop("time_limit", settings.time_limit), settings.time_limit)
        body = b"" if route.body is None else await _body(http, settings.max_body)
        if route.body not in (None, "scene_or_demonstrations") and not body:
            raise BadRequest(f"{route.method} {route.path} needs a request body "
                             f"({route.body}); it was empty")
        assert route.operation is not None
        request = Request(route.operation, str(settings.store), http.path_params.get("name"),
                          params.pop("version", None), body, params,
                          limit if route.timed else None)
        if pool.full:
            return _error(503, f"the service is busy: {pool.waiting} requests are waiting for "
                          "a worker already; ask again shortly (kfsem serve --workers, --queue)",
                          "Busy", {"Retry-After": "1"})
        # From arrival: reading the body counts, as waiting for a worker does.
        result = await pool.run(request, limit - (time.monotonic() - arrived), settings.grace)
        if isinstance(result, Cut):
            if result.why == "time limit":
                return JSONResponse(_cut_answer(route, _resolved(request, store), limit))
            return _error(500, "the worker performing this request stopped (killed, or out of "
                          "memory); the service goes on with a new one", "WorkerDied")
        if route.operation == "solve" and result.status == 200 and request.name is not None:
            seen[request.name] = body  # a scene that was read whole: the console may show it
        return JSONResponse(result.document, status_code=result.status)
    return handle


def _store_routes(store: ModelStore, pool: WorkerPool, seen: dict[str, bytes]
                  ) -> dict[str, Callable[..., Any]]:
    """The routes the service answers itself, from the store's folder (and the last scene
    solved against each model, kept in memory only)."""

    async def health(_: HttpRequest) -> Response:
        return JSONResponse({"status": "ok", "version": __version__, "workers": pool.size})

    async def models(_: HttpRequest) -> Response:
        return JSONResponse({"models": [{"name": n, "versions": store.versions(n)}
                                        for n in store.names()]})

    async def model(http: HttpRequest) -> Response:
        name = http.path_params["name"]
        newest = store.version(name)  # a StoreError (404) when there is none
        return JSONResponse({"name": name, "versions": store.versions(name),
                             "newest": newest.version})

    async def version(http: HttpRequest) -> Response:
        number = PARAMETERS["version"].parse(http.path_params["version"])
        stored = store.version(http.path_params["name"], number)
        return Response(stored.path.read_bytes(), media_type="application/json")

    async def scene(http: HttpRequest) -> Response:
        name = http.path_params["name"]
        store.version(name)  # a StoreError (400 or 404) for a bad or unknown name
        if name not in seen:
            return _error(404, f"no scene has been solved against model {name!r} since the "
                          "service started", "NotFound")
        return Response(seen[name], media_type="application/json")

    return {"/api/health": health, "/api/models": models, "/api/models/{name}": model,
            "/api/models/{name}/versions/{version}": version, "/api/models/{name}/scene": scene}


#: The console's page may load only its own script and style and talk only to this service:
#: a name or attribute in a scene file can never become a script (the page sets text, never
#: HTML, and this forbids inline scripts besides), nor can another site frame the page.
_CONSOLE_HEADERS = {
    "Cache-Control": "no-store", "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "default-src 'none'; script-src 'self'; style-src 'self'; "
                               "connect-src 'self'; img-src 'self'; frame-ancestors 'none'; "
                               "base-uri 'none'; form-action 'none'"}


def _console_files() -> dict[str, bytes]:
    """The console's files, read once when the app is made (not on every request)."""
    folder = files("kfsem_csp.service").joinpath("console")
    return {name: folder.joinpath(name).read_bytes() for name in _CONSOLE}


def _safely(call: Callable[[HttpRequest], Awaitable[Response]]
            ) -> Callable[[HttpRequest], Awaitable[Response]]:
    """``call``, with a KfsemError (a bad name, parameter or body) as its 4xx."""
    async def guarded(http: HttpRequest) -> Response:
        try:
            return await call(http)
        except KfsemError as error:
            refused = refusal(error)
            return JSONResponse(refused.document, status_code=refused.status)
    return guarded


def _by_method(endpoints: Mapping[str, Callable[[HttpRequest], Awaitable[Response]]]
               ) -> Callable[[HttpRequest], Awaitable[Response]]:
    async def dispatch(http: HttpRequest) -> Response:
        method = "GET" if http.method == "HEAD" else http.method
        return await endpoints[method](http)
    return dispatch


def create_app(settings: Settings) -> Starlette:
    """The service's ASGI application; its workers start with the app (lifespan) and stop
    with it."""
    pool = WorkerPool(settings.workers, settings.queue)
    seen: dict[str, bytes] = {}  # model name -> the last scene solved against it
    store = ModelStore(settings.store)  # the app's own reads; workers make their own
    own = _store_routes(store, pool, seen)
    by_path: dict[str, dict[str, Callable[[HttpRequest], Awaitable[Response]]]] = {}
    for route in ROUTES:
        endpoint = own[route.path] if route.operation is None \
            else _handler(route, settings, pool, store, seen)
        by_path.setdefault(route.path, {})[route.method] = _safely(endpoint)
    # One Starlette route per path, so that a 405 lists every method the path takes.
    routes = [StarletteRoute(path, _by_method(methods), methods=list(methods))
              for path, methods in by_path.items()]
    document = openapi_document()
    page = _console_files()

    async def openapi(_: HttpRequest) -> Response:
        return JSONResponse(document)

    async def console(http: HttpRequest) -> Response:
        name = http.path_params.get("file", "index.html")
        if name not in page:
            return _error(404, f"the console has no file {name!r}", "NotFound")
        return Response(page[name], media_type=_TYPES[Path(name).suffix],
                        headers=_CONSOLE_HEADERS)

    routes += [StarletteRoute("/api/openapi.json", openapi, methods=["GET"]),
               StarletteRoute("/", console, methods=["GET"]),
               StarletteRoute("/console/{file}", console, methods=["GET"])]

    @contextlib.asynccontextmanager
    async def lifespan(_: Starlette) -> AsyncIterator[None]:
        await pool.start()
        try:
            yield
        finally:
            pool.close()

    async def http_error(_: HttpRequest, error: Exception) -> Response:
        assert isinstance(error, HTTPException)
        kinds = {404: "NotFound", 405: "MethodNotAllowed", 413: "PayloadTooLarge"}
        detail = error.detail if error.status_code != 404 else \
            "no such route; GET /api/openapi.json lists them"
        # error.headers: a 405's Allow, which HTTP requires
        return _error(error.status_code, str(detail), kinds.get(error.status_code, "HTTPError"),
                      error.headers)

    app = Starlette(routes=routes, lifespan=lifespan,
                    exception_handlers={HTTPException: http_error})
    app.add_middleware(_Guard, settings=settings)
    return app
