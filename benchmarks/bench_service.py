"""Benchmark: ``kfsem serve`` under load, beside the same calls in one process.

Starts ``kfsem serve`` on loopback (``--port 0``, ``--workers 2``, ``--time-limit 30`` by
default) in a subprocess with a store of its own (a temporary folder), posts the bundled
models it needs, and measures ``POST /api/models/{name}/solve``:

* **throughput and latency**: requests/s, and the p50 and p99 of each request's latency
  (from sending the request to having read the whole response), with 1, 8 and 32
  concurrent clients, each client holding one keep-alive ``http.client`` connection, on

  - a paper-size scene: ``instances/stacking/scenes/case2.json`` (4 objects, feasible;
    ``case1.json`` is infeasible, so its answer would be an explanation), and
  - two 10,000-object stacking scenes, one from each scene source of the project's rule:
    ``benchmarks/heldout_scenes.py`` (written blind, independently of the project:
    variant ``highest``, whose only grouping is made of the highest ids) and the project's
    own ``benchmarks/bench_reproduction.py`` (``stacking_scene``, as ``bench_scale.py``
    uses it; captured as the document it builds, before it is loaded).

  On the paper-size scene every run is made three times (``--modes``): with the clients as
  **threads** of this process, as one **process** per client (forked), so that the
  client's own GIL shows if it distorts the figures, and as threads opening a new
  connection for every request (**threads-fresh**, as urllib and curl do), so that what a
  keep-alive connection costs or saves shows; on the large scenes the server's work dwarfs
  the client's, and the clients are threads (``--large-modes``);
* **in-process**: the same scenes, the same request count (the scene's largest run's), as
  one loop in one process: ``load_model`` once, then per request ``json.loads`` of the
  same body, ``scene_from_dict``, ``solve`` and ``Solution.to_dict``; what the service adds;
* **isolation**: the p50/p99 of paper-size solves by one client while 0, 1 or
  ``--workers`` other clients keep posting a slow scene (a 10,000-object infeasible
  serving scene of ``heldout_scenes.py``, variant ``none``, whose answer needs an
  explanation) with ``time_limit`` the server's own ``--time-limit``, and once more with 1
  slow client whose ``time_limit`` (``--cut-limit``, 0.1 s) is shorter than the slow
  scene's solve needs, so that its answers are ``unknown``: whether one slow scene stalls
  the rest;
* **where the time goes**: one request's steps in this process, once each, per scene, as
  a worker of the service makes them: the library's strict JSON reader
  (``parse_document``), the service's JSON Schema check (``kfsem_csp.service.work.checked``),
  ``scene_from_dict``, ``solve``, ``to_dict`` and ``ros_messages``.

Every run has a fixed request count, split evenly between its clients:
``--paper-requests`` 320; ``--large-requests`` 8, but at least one per client; in the
isolation runs ``--isolation-requests`` 200, or ``--saturated-requests`` 50 where the slow
clients can hold every worker (each of those requests may wait for a slow one); the slow
clients start no new request once the measured client is done. Before the
runs, a few unmeasured requests per worker read each model in (a worker reads a model on
its first request for it). Prints the machine (nproc, CPU model, Python), the server's
command, then the figures as tables; asserts nothing (speed figures belong here, not in the
tests). The server runs in a process group of its own and is stopped in a ``finally``
(SIGTERM, then SIGKILL to its group should anything of it be left), as are the client
processes, so no process is left behind (SIGTERM and SIGINT go through that ``finally``
too). Takes about 8 minutes on the 2-core machine, most of it the 10,000-object runs.

    python benchmarks/bench_service.py [--workers 2] [--clients 1,8,32] [--objects 10000]
        [--paper-requests 320] [--large-requests 8] [--isolation-requests 200]
        [--saturated-requests 50]
        [--modes threads,processes,threads-fresh] [--large-modes threads] [--time-limit 30]
        [--cut-limit 0.1] [--kfsem PATH] [--quick]

``--quick`` is a smoke run for the tests (seconds): 1 and 4 clients, 300-object scenes, 4
to 8 requests a run, no cut run. Its figures mean nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import http.client
import json
import math
import multiprocessing
import os
import platform
import re
import shlex
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from queue import Empty
from typing import Any
from unittest import mock

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

PAPER_SCENE = "case2"  # instances/stacking/scenes/case2.json
LISTENING = re.compile(r"listening on (http://[^\s:/]+:(\d+))")
#: Unmeasured requests per worker before a scene's runs.
WARM_UP_PER_WORKER = 2
STARTUP_SECONDS = 120.0
#: Client modes: threads of this process, each with one keep-alive connection; a process
#: per client, likewise; threads opening a new connection for each request.
MODES = ("threads", "processes", "threads-fresh")


# ------------------------------------------------------------------------------ machine


def machine() -> str:
    """nproc (the CPUs this process may run on), the CPU model and the Python version."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    model = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return (f"machine: nproc {cpus}, CPU {model}, Python {platform.python_version()} "
            f"({platform.python_implementation()}), {platform.system()} {platform.release()}")


# ------------------------------------------------------------------------------ server


def kfsem_command(given: str | None) -> list[str]:
    """The ``kfsem`` executable: ``--kfsem``, else the one beside this interpreter, else
    the CLI module run by this interpreter."""
    if given:
        return [given]
    beside = Path(sys.executable).with_name("kfsem")
    return [str(beside)] if beside.exists() else [sys.executable, "-m", "kfsem_csp.cli"]


class Server:
    """``kfsem serve`` in a subprocess of its own process group; its output goes to files
    (a pipe nobody reads could fill and stall it)."""

    def __init__(self, command: list[str], folder: Path, environment: dict[str, str]) -> None:
        self.command = command
        self.out_path, self.err_path = folder / "serve.out", folder / "serve.err"
        self._out = open(self.out_path, "wb")  # noqa: SIM115 (closed in stop())
        self._err = open(self.err_path, "wb")  # noqa: SIM115
        self.process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=self._out,
                                        stderr=self._err, env=environment,
                                        start_new_session=True)
        try:
            self.url, self.port = self._wait_until_listening()
        except BaseException:
            self.stop()
            raise

    def _wait_until_listening(self) -> tuple[str, int]:
        deadline = time.monotonic() + STARTUP_SECONDS
        while time.monotonic() < deadline:
            found = LISTENING.search(self.out_path.read_text(errors="replace"))
            if found:
                return found.group(1), int(found.group(2))
            if self.process.poll() is not None:
                raise RuntimeError(f"kfsem serve exited with {self.process.returncode} before "
                                   f"listening:\n{self.output()}")
            time.sleep(0.05)
        raise RuntimeError(f"kfsem serve printed no 'listening on' line in {STARTUP_SECONDS:.0f} "
                           f"s:\n{self.output()}")

    def output(self) -> str:
        return (f"stdout:\n{self.out_path.read_text(errors='replace')}\n"
                f"stderr:\n{self.err_path.read_text(errors='replace')[-4000:]}")

    def stop(self) -> None:
        """SIGTERM to the server, then, should anything of its group be left after 20 s
        (a worker it did not stop), SIGKILL to that group: only processes it started."""
        group = self.process.pid  # start_new_session: the server leads its own group
        try:
            if self.process.poll() is None:
                self.process.terminate()
                try:
                    self.process.wait(20)
                except subprocess.TimeoutExpired:
                    pass
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(group, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(5)
        finally:
            self._out.close()
            self._err.close()


# ------------------------------------------------------------------------------ requests


@dataclass
class Answer:
    """One response: its HTTP status, its document and the seconds it took."""

    status: int
    document: Any
    seconds: float


def connect(port: int) -> http.client.HTTPConnection:
    return http.client.HTTPConnection("127.0.0.1", port, timeout=600)


def request(connection: http.client.HTTPConnection, method: str, path: str,
            body: bytes | None = None) -> Answer:
    """One request on a keep-alive connection; reconnects once when the server had closed
    an idle connection before this request (nothing of it was answered)."""
    headers = {"Content-Type": "application/json"} if body is not None else {}
    for attempt in (1, 2):
        started = time.perf_counter()
        try:
            connection.request(method, path, body=body, headers=headers)
            response = connection.getresponse()
            data = response.read()
        except (http.client.RemoteDisconnected, BrokenPipeError, ConnectionResetError):
            connection.close()
            if attempt == 2:
                raise
            continue
        seconds = time.perf_counter() - started
        try:
            document = json.loads(data)
        except ValueError:
            document = {"error": {"type": "not JSON", "message": data[:200].decode(errors="replace")}}
        return Answer(response.status, document, seconds)
    raise AssertionError("unreachable")


def outcome(answer: Answer) -> str:
    """``feasible`` / ``infeasible`` / ``unknown``, or ``HTTP <code>``."""
    if answer.status == 200 and isinstance(answer.document, dict):
        solution = answer.document.get("solution")
        if isinstance(solution, dict):
            return str(solution.get("status"))
    return f"HTTP {answer.status}"


def solve_path(model: str, time_limit: float | None = None) -> str:
    path = f"/api/models/{model}/solve"
    return path if time_limit is None else f"{path}?time_limit={time_limit:g}"


# ------------------------------------------------------------------------------ runs


@dataclass
class Run:
    """What one run measured: every request's seconds and outcome, and the run's span."""

    latencies: list[float] = field(default_factory=list)
    outcomes: Counter = field(default_factory=Counter)
    span: float = 0.0

    @property
    def requests(self) -> int:
        return len(self.latencies)

    def rate(self) -> float:
        return self.requests / self.span if self.span > 0 else math.nan

    def percentile(self, p: float) -> float:
        """Nearest rank: the smallest latency that at least p % of the requests did not exceed."""
        ordered = sorted(self.latencies)
        if not ordered:
            return math.nan
        return ordered[max(0, math.ceil(p / 100 * len(ordered)) - 1)]

    def answers(self) -> str:
        return ", ".join(f"{count} {name}" for name, count in sorted(self.outcomes.items()))


def shares(requests: int, clients: int) -> list[int]:
    """``requests`` split between ``clients`` as evenly as whole numbers go."""
    return [requests // clients + (1 if k < requests % clients else 0) for k in range(clients)]


def _client_loop(port: int, path: str, body: bytes, count: int, barrier: Any,
                 fresh: bool = False) -> tuple[float, float, list[float], list[str]]:
    """One client: connect, wait for the others, post ``count`` times on its keep-alive
    connection (``fresh``: on a new connection each time, closed after its answer, as
    urllib and curl do); (start, end, latencies, outcomes), the times on the system's
    monotonic clock. A fresh connection's latency includes its TCP handshake."""
    connection = connect(port)
    try:
        if not fresh:
            connection.connect()
        barrier.wait()
        start = time.monotonic()
        latencies, outcomes = [], []
        for _ in range(count):
            answer = request(connection, "POST", path, body)
            if fresh:
                connection.close()
            latencies.append(answer.seconds)
            outcomes.append(outcome(answer))
        return start, time.monotonic(), latencies, outcomes
    finally:
        connection.close()


def _client_process(port: int, path: str, body: bytes, count: int, barrier: Any,
                    results: Any) -> None:
    try:
        results.put(_client_loop(port, path, body, count, barrier))
    except BaseException as error:  # reported to the parent, which raises it
        results.put(error)
        raise


def run_clients(port: int, path: str, body: bytes, requests: int, clients: int, mode: str) -> Run:
    """``requests`` posts of ``body`` to ``path`` by ``clients`` concurrent clients, as
    threads of this process (``threads``; ``threads-fresh``: a new connection per request)
    or as processes (``processes``, forked: no import of their own)."""
    counts = shares(requests, clients)
    results: list[Any] = []
    if mode in ("threads", "threads-fresh"):
        barrier: Any = threading.Barrier(clients, timeout=300)
        lock = threading.Lock()

        def client(count: int) -> None:
            try:
                found: Any = _client_loop(port, path, body, count, barrier,
                                          fresh=mode == "threads-fresh")
            except BaseException as error:
                barrier.abort()
                found = error
            with lock:
                results.append(found)

        threads = [threading.Thread(target=client, args=(count,), daemon=True) for count in counts]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    else:
        context = multiprocessing.get_context("fork")
        barrier = context.Barrier(clients, timeout=300)
        queue = context.Queue()
        processes = [context.Process(target=_client_process,
                                     args=(port, path, body, count, barrier, queue), daemon=True)
                     for count in counts]
        try:
            for process in processes:
                process.start()
            while len(results) < len(processes):
                try:
                    results.append(queue.get(timeout=1))
                except Empty:  # a client killed before it could report would stall the run
                    if not any(p.is_alive() for p in processes) and queue.empty():
                        raise RuntimeError("a client process died without a report") from None
            for process in processes:
                process.join(30)
        finally:
            for process in processes:  # only the clients this function started
                if process.is_alive():
                    process.terminate()
                    process.join(5)
    errors = [found for found in results if isinstance(found, BaseException)]
    if errors:
        raise RuntimeError(f"a client failed: {errors[0]!r}") from errors[0]
    run = Run()
    for _, _, latencies, outcomes in results:
        run.latencies.extend(latencies)
        run.outcomes.update(outcomes)
    run.span = max(end for _, end, _, _ in results) - min(start for start, _, _, _ in results)
    return run


def in_process(model_path: Path, body: bytes, requests: int, time_limit: float) -> Run:
    """The service's work as one loop in this process: the same body, the same count."""
    import kfsem_csp as kf

    model = kf.load_model(model_path)
    run = Run()
    started = time.monotonic()
    for _ in range(requests):
        begin = time.perf_counter()
        solution = kf.solve(model, kf.scene_from_dict(json.loads(body)), time_limit=time_limit)
        solution.to_dict()
        run.latencies.append(time.perf_counter() - begin)
        run.outcomes[solution.status.value] += 1
    run.span = time.monotonic() - started
    return run


def beside_slow(port: int, path: str, body: bytes, requests: int, slow_path: str,
                slow_body: bytes, slow_clients: int) -> tuple[Run, Run]:
    """The paper-size run (1 client, this thread) while ``slow_clients`` threads keep
    posting the slow scene, each starting a new request until the measured run is done."""
    done = threading.Event()
    slow = Run()
    lock = threading.Lock()
    failures: list[BaseException] = []
    started = threading.Barrier(slow_clients + 1)

    def keep_posting() -> None:
        connection = connect(port)
        try:
            started.wait()
            while not done.is_set():
                answer = request(connection, "POST", slow_path, slow_body)
                with lock:
                    slow.latencies.append(answer.seconds)
                    slow.outcomes[outcome(answer)] += 1
        except BaseException as error:
            failures.append(error)
        finally:
            connection.close()

    threads = [threading.Thread(target=keep_posting, daemon=True) for _ in range(slow_clients)]
    for thread in threads:
        thread.start()
    started.wait()
    try:
        if slow_clients:
            time.sleep(0.2)  # let the slow requests reach the workers first
        run = Run()
        connection = connect(port)
        try:
            begin = time.monotonic()
            for _ in range(requests):
                answer = request(connection, "POST", path, body)
                run.latencies.append(answer.seconds)
                run.outcomes[outcome(answer)] += 1
            run.span = time.monotonic() - begin
        finally:
            connection.close()
    finally:
        done.set()
        for thread in threads:
            thread.join()
    if failures:
        raise RuntimeError(f"a slow client failed: {failures[0]!r}") from failures[0]
    return run, slow


# ------------------------------------------------------------------------------ scenes


@dataclass(frozen=True)
class Scene:
    label: str
    model: str
    body: bytes
    objects: int


def file_scene(task: str, name: str) -> Scene:
    path = ROOT / "instances" / task / "scenes" / f"{name}.json"
    body = path.read_bytes()
    return Scene(f"paper: {task}/{name}", task, body, len(json.loads(body)["objects"]))


def heldout_scene(task: str, objects: int, variant: str) -> Scene:
    import heldout_scenes

    document = heldout_scenes.scene(task, objects, variant)
    return Scene(f"heldout_scenes {task}/{variant}", task, json.dumps(document).encode(), objects)


def project_scene(objects: int) -> Scene:
    """``bench_reproduction.stacking_scene``'s document: its ``scene_from_dict`` is made to
    hand the document back instead of loading it (the generator is otherwise as is)."""
    import bench_reproduction

    with mock.patch.object(bench_reproduction, "scene_from_dict", lambda document: document):
        document = bench_reproduction.stacking_scene(objects, bench_reproduction.COLORS,
                                                     bench_reproduction.COLORS)
    return Scene("project bench_reproduction stacking", "stacking", json.dumps(document).encode(),
                 objects)


def breakdown(scene: Scene, time_limit: float) -> list[str]:
    """One request's work in this process, step by step, once each, as the service's worker
    does it: reading the body with the library's strict JSON reader (``parse_document``),
    the service's JSON Schema check (``kfsem_csp.service.work.checked``), ``scene_from_dict``,
    ``solve``, ``to_dict`` and the ROS layout (``ros_messages``)."""
    import kfsem_csp as kf
    from kfsem_csp.io.bag_writing import ros_messages
    from kfsem_csp.io.inputs import parse_document
    from kfsem_csp.io.json_text import decode_utf8
    from kfsem_csp.service.work import checked

    model = kf.load_model(ROOT / "models" / f"{scene.model}.json")
    checked({"format": "kfsem.scene/1", "objects": []}, "scene")  # compiles the schema: not timed
    times: list[float] = []

    def timed(function: Any) -> Any:
        begin = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - begin)
        return result

    document = timed(lambda: parse_document(decode_utf8(scene.body), "request body"))
    timed(lambda: checked(document, "scene"))
    loaded = timed(lambda: kf.scene_from_dict(document))
    solution = timed(lambda: kf.solve(model, loaded, time_limit=time_limit))
    timed(solution.to_dict)
    timed(lambda: ros_messages(solution, start_time_ns=0) if solution.feasible else None)
    return [scene.label, f"{scene.objects:,}", *(milliseconds(t) for t in times),
            solution.status.value]


# ------------------------------------------------------------------------------ tables


def per_second(rate: float) -> str:
    """Three significant figures at least (0.142, 13.9, 187.5)."""
    return "-" if math.isnan(rate) else f"{rate:.1f}" if rate >= 10 else f"{rate:.3g}"


def milliseconds(seconds: float) -> str:
    return "-" if math.isnan(seconds) else f"{seconds * 1000:.1f}"


def table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows)]
    lines = ["  ".join(str(cell).ljust(width) for cell, width in zip(row, widths)).rstrip()
             for row in [header, ["-" * width for width in widths], *rows]]
    return "\n".join(lines)


# ------------------------------------------------------------------------------ main


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="kfsem serve --workers (default 2)")
    parser.add_argument("--clients", default="1,8,32",
                        help="concurrent client counts, comma-separated (default 1,8,32)")
    parser.add_argument("--objects", type=int, default=10_000,
                        help="objects of the large scenes and the slow one (default 10000)")
    parser.add_argument("--paper-requests", type=int, default=320,
                        help="requests per run on the paper-size scene (default 320)")
    parser.add_argument("--large-requests", type=int, default=8,
                        help="requests per run on a large scene, at least one per client "
                             "(default 8: 8, 8 and 32 with 1, 8 and 32 clients)")
    parser.add_argument("--isolation-requests", type=int, default=200,
                        help="paper-size requests per isolation run with fewer slow clients "
                             "than workers (default 200)")
    parser.add_argument("--saturated-requests", type=int, default=50,
                        help="paper-size requests per isolation run whose slow clients can hold "
                             "every worker (default 50: each may wait for a slow one)")
    parser.add_argument("--modes", default="threads,processes,threads-fresh",
                        help="client modes on the paper-size scene: threads, processes, "
                             "threads-fresh (default all three)")
    parser.add_argument("--large-modes", default="threads",
                        help="client modes on the large scenes (default threads)")
    parser.add_argument("--time-limit", type=float, default=30.0,
                        help="kfsem serve --time-limit, and the slow scene's time_limit "
                             "(default 30, the server's own default)")
    parser.add_argument("--cut-limit", type=float, default=0.1,
                        help="the slow scene's time_limit in the run where it runs out "
                             "(default 0.1 s; 0: no such run)")
    parser.add_argument("--kfsem", help="the kfsem executable (default: the one beside this Python)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run of a few seconds (for the tests): figures mean nothing")
    args = parser.parse_args(argv)
    if args.quick:
        args.clients, args.objects, args.cut_limit = "1,4", 300, 0.0
        args.paper_requests = args.isolation_requests = 8
        args.large_requests = args.saturated_requests = 4
    args.client_counts = [int(c) for c in args.clients.split(",") if c.strip()]
    if not args.client_counts or min(args.client_counts) < 1:
        parser.error("--clients: give whole numbers >= 1")
    for name in ("modes", "large_modes"):
        modes = [m.strip() for m in getattr(args, name).split(",") if m.strip()]
        if not modes or any(m not in MODES for m in modes):
            parser.error(f"--{name.replace('_', '-')}: give one or more of {', '.join(MODES)}")
        setattr(args, f"{name}_list", modes)
    if args.paper_requests < max(args.client_counts):
        parser.error("--paper-requests: each run needs at least one request per client")
    if min(args.large_requests, args.isolation_requests, args.saturated_requests, args.workers) < 1:
        parser.error("--large-requests, --isolation-requests, --saturated-requests and --workers: "
                     "give at least 1")
    return args


def post_model(port: int, task: str) -> None:
    connection = connect(port)
    try:
        posted = request(connection, "POST", f"/api/models/{task}",
                         (ROOT / "models" / f"{task}.json").read_bytes())
    finally:
        connection.close()
    if posted.status != 201:
        raise RuntimeError(f"POST /api/models/{task} answered {posted.status}: {posted.document}")


def warm_up(port: int, scene: Scene, workers: int) -> None:
    """Unmeasured requests, ``workers`` at a time, so that every worker has read the model;
    raises when the server answers them with an error."""
    run = run_clients(port, solve_path(scene.model), scene.body, WARM_UP_PER_WORKER * workers,
                      workers, "threads")
    if any(name.startswith("HTTP") for name in run.outcomes):
        connection = connect(port)
        answer = request(connection, "POST", solve_path(scene.model), scene.body)
        connection.close()
        raise RuntimeError(f"{scene.label}: the server answered {answer.status}: {answer.document}")


def server_environment() -> dict[str, str]:
    """This environment without KFSEM_TOKEN (kfsem serve would require it of every request)."""
    return {key: value for key, value in os.environ.items() if key != "KFSEM_TOKEN"}


def _stop(signal_number: int, _: Any) -> None:
    raise SystemExit(128 + signal_number)


def main(argv: list[str] | None = None) -> None:
    args = parse_arguments(argv)
    # SIGTERM, and SIGINT even where a shell started this in the background with SIGINT
    # ignored, end the run through the finally that stops the server.
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    given = sys.argv[1:] if argv is None else argv
    print(machine())
    print(f"command: python benchmarks/bench_service.py {shlex.join(given)}".rstrip())
    print("building scenes ...", flush=True)
    paper = file_scene("stacking", PAPER_SCENE)
    large = [heldout_scene("stacking", args.objects, "highest"), project_scene(args.objects)]
    slow = heldout_scene("serving", args.objects, "none")
    warm = {"stacking": paper, "serving": file_scene("serving", "scene1")}
    rows: list[list[str]] = []
    isolation: list[list[str]] = []
    steps = [breakdown(scene, args.time_limit) for scene in (paper, *large, slow)]
    with tempfile.TemporaryDirectory(prefix="bench-service-") as folder:
        store = Path(folder) / "store"
        store.mkdir()
        command = [*kfsem_command(args.kfsem), "serve", "--store", str(store), "--port", "0",
                   "--workers", str(args.workers), "--time-limit", f"{args.time_limit:g}"]
        shown = f"kfsem serve --port 0 --workers {args.workers} --time-limit {args.time_limit:g}"
        started = time.monotonic()
        server = Server(command, Path(folder), server_environment())
        try:
            print(f"server: {shown} (pid {server.process.pid}, listening after "
                  f"{time.monotonic() - started:.1f} s)", flush=True)
            connection = connect(server.port)
            health = request(connection, "GET", "/api/health")
            connection.close()
            if health.status != 200 or health.document.get("status") != "ok":
                raise RuntimeError(f"GET /api/health answered {health.status}: {health.document}")
            for task, scene in warm.items():
                post_model(server.port, task)
                warm_up(server.port, scene, args.workers)

            for scene in (paper, *large):
                modes = args.modes_list if scene is paper else args.large_modes_list
                counts = {clients: args.paper_requests if scene is paper
                          else max(clients, args.large_requests) for clients in args.client_counts}
                print(f"{scene.label} ({scene.objects:,} objects, {len(scene.body) / 1e6:.2f} MB)",
                      flush=True)
                for mode in modes:
                    for clients, count in counts.items():
                        run = run_clients(server.port, solve_path(scene.model), scene.body, count,
                                          clients, mode)
                        rows.append(row(scene, "http", clients, mode, run))
                        print("  " + "  ".join(rows[-1][2:]), flush=True)
                run = in_process(ROOT / "models" / f"{scene.model}.json", scene.body,
                                 max(counts.values()), args.time_limit)
                rows.append(row(scene, "in-process", 1, "loop", run))
                print("  " + "  ".join(rows[-1][2:]), flush=True)

            print(f"isolation beside {slow.label} ({slow.objects:,} objects)", flush=True)
            plans = [(n, args.time_limit) for n in sorted({0, 1, args.workers})]
            if args.cut_limit > 0:
                plans.append((1, args.cut_limit))
            for slow_clients, limit in plans:
                saturated = slow_clients >= args.workers
                run, slow_run = beside_slow(server.port, solve_path(paper.model), paper.body,
                                            args.saturated_requests if saturated
                                            else args.isolation_requests,
                                            solve_path(slow.model, limit), slow.body, slow_clients)
                isolation.append([str(slow_clients), f"{limit:g}" if slow_clients else "-",
                                  str(run.requests), per_second(run.rate()),
                                  milliseconds(run.percentile(50)), milliseconds(run.percentile(99)),
                                  milliseconds(max(run.latencies)), run.answers(),
                                  str(slow_run.requests) if slow_clients else "-",
                                  milliseconds(statistics.median(slow_run.latencies))
                                  if slow_run.latencies else "-", slow_run.answers() or "-"])
                print("  " + "  ".join(isolation[-1]), flush=True)
        finally:
            server.stop()

    print()
    print(machine())
    print(f"server: {shown}, on 127.0.0.1; latency = from sending a request to having read "
          "its whole response; p99 = nearest rank; a run's requests split evenly between its "
          "clients, each with one keep-alive connection (threads-fresh: a new one per request)")
    print()
    print(table(["scene", "objects", "via", "clients", "client", "requests", "req/s", "p50 ms",
                 "p99 ms", "answers"], rows))
    print()
    print(client_verdict(rows, args))
    print()
    print(f"Isolation: {paper.label} solves by 1 client while N clients keep posting {slow.label} "
          f"({slow.objects:,} objects) with the time_limit shown")
    print()
    print(table(["N slow", "time_limit", "requests", "req/s", "p50 ms", "p99 ms", "max ms",
                 "answers", "slow requests", "slow p50 ms", "slow answers"], isolation))
    print()
    print("Where one request's time goes: its steps in this process, as a worker makes them, "
          "once each (ms):")
    print()
    print(table(["scene", "objects", "parse_document", "schema check", "scene_from_dict", "solve",
                 "to_dict", "ros_messages", "status"], steps))


def row(scene: Scene, via: str, clients: int, mode: str, run: Run) -> list[str]:
    return [scene.label, f"{scene.objects:,}", via, str(clients), mode, str(run.requests),
            per_second(run.rate()), milliseconds(run.percentile(50)), milliseconds(run.percentile(99)),
            run.answers()]


def client_verdict(rows: list[list[str]], args: argparse.Namespace) -> str:
    """Whether the client threads' GIL shows: the threads' req/s beside the processes' at
    each client count, where both were measured."""
    rate = {(r[0], r[3], r[4]): float(r[6]) for r in rows if r[2] == "http"}
    parts = [f"{label}, {clients} client{'s' if clients != '1' else ''}: "
             f"threads {rate[(label, clients, 'threads')]:.0f} req/s, "
             f"processes {rate[(label, clients, 'processes')]:.0f} req/s"
             for label, clients, mode in rate if mode == "threads"
             and (label, clients, "processes") in rate]
    if not parts:
        return "Client modes: only one measured."
    return "Client threads beside client processes: " + "; ".join(parts)


if __name__ == "__main__":
    main()
