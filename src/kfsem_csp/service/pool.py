"""The worker processes of ``kfsem serve``: each request runs whole in one of them.

A process each, not threads: learning and reproduction hold the GIL for most of their time,
so threads would run one request at a time. Each worker imports the library and CP-SAT once
when it starts (seconds: ortools loads pandas) and then serves requests one at a time over
a pipe. A request that outlives its cut-off (its time limit and a grace) is abandoned:
its worker is killed and a fresh one started, so one slow scene costs one worker for a
bounded time and never the others; the caller is told the request was cut. A worker that
dies (out of memory, say) is replaced the same way.
"""

from __future__ import annotations

import asyncio
import collections
import multiprocessing
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from typing import Any

from .work import Request, Response

__all__ = ["Cut", "WorkerPool"]


@dataclass(frozen=True)
class Cut:
    """A request abandoned at its cut-off (``why``: "time limit" or "worker died")."""

    why: str


def _serve(connection: Connection) -> None:
    """A worker's loop: warm up, say so, then perform each request sent until the pipe
    closes (the service stopped, or died: a worker never outlives it)."""
    from ortools.sat.python import cp_model  # noqa: F401  (now, not on the first request)

    from ..reproduce import solving  # noqa: F401
    from .work import _validator, internal, perform

    for name in ("scene", "demonstrations", "model"):
        _validator(name)
    connection.send("ready")
    while True:
        try:
            request = connection.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        try:
            response = perform(request)
        except Exception as error:  # a bug: answered as such, and the worker goes on
            response = internal(error)
        connection.send(response)


class _Worker:
    """One worker process and its end of the pipe."""

    def __init__(self, context: Any) -> None:
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child,), daemon=True)
        self.process.start()
        child.close()
        if self.connection.recv() != "ready":  # raises EOFError when it died starting
            raise RuntimeError("a kfsem serve worker did not start")

    def call(self, request: Request, cut_off: float) -> Response | Cut:
        """``request``'s response, or a :class:`Cut` when it took longer than ``cut_off``
        seconds or the worker died (the worker is then stopped for good)."""
        try:
            self.connection.send(request)
            if self.connection.poll(cut_off):
                reply: Response = self.connection.recv()
                return reply
            why = "time limit"
        except (EOFError, OSError):
            why = "worker died"
        self.stop()
        return Cut(why)

    @property
    def alive(self) -> bool:
        return self.process.is_alive()

    def stop(self) -> None:
        self.process.kill()
        self.process.join(5)
        self.connection.close()


class WorkerPool:
    """``size`` warm worker processes; :meth:`run` performs a request in the first free one.

    Requests beyond ``size`` wait for a worker, in arrival order, at most ``waiting`` of them
    (more are refused at once: :attr:`full`); the wait counts against each one's time limit.
    """

    def __init__(self, size: int, waiting: int = 64) -> None:
        if size < 1:
            raise ValueError("a pool needs at least one worker")
        # spawn: the service runs threads (uvicorn's, CP-SAT's), which a fork would copy
        # in whatever state they were.
        self._context = multiprocessing.get_context("spawn")
        # A thread per worker waits on its pipe; as many again start replacements.
        self._threads = ThreadPoolExecutor(max_workers=2 * size, thread_name_prefix="kfsem-call")
        self._lock = threading.Lock()
        self._all: list[_Worker] = []
        self._free: list[_Worker] = []
        self._waiters: collections.deque[asyncio.Future[_Worker]] = collections.deque()
        self._replacing: set[asyncio.Future[None]] = set()
        self.size, self.waiting = size, waiting

    async def start(self) -> None:
        """Start every worker (in parallel) and wait until each is warm."""
        loop = asyncio.get_running_loop()
        workers = await asyncio.gather(*(loop.run_in_executor(self._threads, self._new)
                                          for _ in range(self.size)))
        for worker in workers:
            self._release(worker)

    def _new(self) -> _Worker:
        worker = _Worker(self._context)
        with self._lock:
            self._all.append(worker)
        return worker

    def _release(self, worker: _Worker) -> None:
        """Hand ``worker`` to the longest waiting request, else keep it free."""
        while self._waiters:
            waiter = self._waiters.popleft()
            if not waiter.done():
                waiter.set_result(worker)
                return
        self._free.append(worker)

    async def _acquire(self, timeout: float) -> _Worker | None:
        """A free worker within ``timeout`` seconds (None: none came free in time)."""
        if self._free and not self._waiters:
            return self._free.pop()
        waiter: asyncio.Future[_Worker] = asyncio.get_running_loop().create_future()
        self._waiters.append(waiter)
        try:
            return await asyncio.wait_for(asyncio.shield(waiter), timeout)
        except (asyncio.TimeoutError, asyncio.CancelledError) as gave_up:
            if waiter.done():  # handed over just as this request gave up: pass it on
                self._release(waiter.result())
            else:
                waiter.cancel()
            if isinstance(gave_up, asyncio.CancelledError):
                raise
            return None

    @property
    def full(self) -> bool:
        """Whether another request would have to wait beyond ``waiting`` others."""
        return not self._free and len(self._waiters) >= self.waiting

    async def run(self, request: Request, limit: float, grace: float) -> Response | Cut:
        """Perform ``request`` within ``limit`` seconds of now, waiting for a worker included:
        the library call gets what is left of it, and the worker is killed ``grace``
        seconds after it runs out."""
        started = time.monotonic()
        worker = await self._acquire(limit)
        if worker is None:
            return Cut("time limit")
        left = max(0.0, limit - (time.monotonic() - started))
        if request.time_limit is not None:
            request = replace(request, time_limit=max(1e-3, min(request.time_limit, left)))
        loop = asyncio.get_running_loop()
        try:
            result = await loop.run_in_executor(self._threads, worker.call, request, left + grace)
        except BaseException:
            self._release(worker)
            raise
        if isinstance(result, Cut) or not worker.alive:
            with self._lock:
                self._all.remove(worker)
            # The caller has its answer now; the new worker joins the queue once warm.
            replacing = asyncio.ensure_future(self._replace())
            self._replacing.add(replacing)
            replacing.add_done_callback(self._replacing.discard)
        else:
            self._release(worker)
        return result

    async def _replace(self) -> None:
        worker = await asyncio.get_running_loop().run_in_executor(self._threads, self._new)
        self._release(worker)

    def close(self) -> None:
        """Stop every worker."""
        with self._lock:
            workers, self._all = self._all, []
        for worker in workers:
            worker.stop()
        self._threads.shutdown(wait=False, cancel_futures=True)
