"""Batch reproduction: many scenes solved against many task models.

:func:`solve_many` runs every model against every scene file of a folder (a *job* each)
and yields one JSON-ready record per job, in job order whatever order they finish in;
:func:`run_batch` appends those records to a JSON Lines file and, run again on the same
file, skips the jobs already there with the same inputs, so that a killed batch resumes
where it stopped and a changed model or scene is solved again.

The jobs run in this process (``jobs=1``), in ``jobs`` worker processes of this machine
(``concurrent.futures.ProcessPoolExecutor``, "spawn" start method; CP-SAT releases the GIL
but the Python around it does not, so threads would not help), or on a Dask cluster
(``dask=ADDRESS``, the ``distributed`` extra). This process reads every file; a worker is
sent the bytes of its model (once) and of each scene, never a path, so a Dask cluster
needs no file system shared with this machine. A record is the same whichever way it
ran, except its ``seconds``. Worker processes end when this process dies, even by
``kill -9``.

Neither ortools nor dask is imported with this module: ortools when a job is solved,
distributed when ``dask=`` is given.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import importlib
import json
import multiprocessing
import os
import signal
import stat
import sys
import threading
import time
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, TypeVar

from .errors import KfsemError
from .io.inputs import scene_from_bytes
from .io.json_text import JsonTextProblem, read_input
from .io.model_file import model_from_bytes
from .io.yaml_text import YAML_SUFFIXES
from .model.task_model import TaskModel

__all__ = ["Job", "SCENE_SUFFIXES", "job_list", "solve_many", "run_batch", "STATUSES",
           "DASK_CONNECT_TIMEOUT"]

#: The scene files of a scenes folder: these suffixes (any case), not hidden, not in subfolders.
SCENE_SUFFIXES = (".json",) + YAML_SUFFIXES
#: A record's ``status``: the solution's status, or ``"error"`` for a job's bad input.
STATUSES = ("feasible", "infeasible", "unknown", "error")
#: Between the model's file name and the scene's in a job key.
KEY_SEPARATOR = "::"
#: Seconds to reach a Dask scheduler given by address before the batch is refused.
DASK_CONNECT_TIMEOUT = 5.0
#: The Dask address schemes an address alone can reach (TLS needs certificates); inproc://
#: is a cluster in this very process (``LocalCluster(processes=False)``).
_DASK_SCHEMES = ("tcp", "inproc")

#: Anything with the API of ``distributed.Client`` (not imported here).
DaskClient = Any
#: A document as sent to a worker: its bytes, or why this process could not read it.
Content = bytes | str
_Loaded = TypeVar("_Loaded")


@dataclass(frozen=True)
class Job:
    """One model file solved against one scene file (paths as given, joined to the folder)."""

    model: str
    scene: str

    @property
    def key(self) -> str:
        """``"<model file name>::<scene file name>"``: the same from any working folder.

        Model file names are unique within a batch and hold no ``::`` (:func:`job_list`
        refuses them otherwise), so a key names one job only. A resumed batch recognises
        a finished job by its record's ``input_sha256``, which holds the key and the
        job's inputs together.
        """
        return f"{Path(self.model).name}{KEY_SEPARATOR}{Path(self.scene).name}"


def _scene_files(scenes: str | os.PathLike[str]) -> list[str]:
    folder = Path(scenes)
    if not folder.is_dir():
        raise KfsemError(f"the scenes folder '{os.fspath(scenes)}' "
                         f"{'is not a folder' if folder.exists() else 'does not exist'}; "
                         "give the folder holding the scene files")
    files = sorted((p for p in folder.iterdir() if p.suffix.lower() in SCENE_SUFFIXES
                    and not p.name.startswith(".") and p.is_file()), key=lambda p: p.name)
    if not files:
        raise KfsemError(f"the scenes folder '{os.fspath(scenes)}' holds no scene files "
                         f"({', '.join('*' + s for s in SCENE_SUFFIXES)})")
    return [os.fspath(p) for p in files]


def _model_files(models: Iterable[str | os.PathLike[str]]) -> list[str]:
    given = sorted({os.fspath(m) for m in models})
    if not given:
        raise KfsemError("no task model given: name at least one model file")
    kept: dict[str, str] = {}  # resolved path -> path as given (the same file given twice: once)
    for path in given:
        kept.setdefault(os.path.realpath(path), path)
    by_name: dict[str, str] = {}
    for path in sorted(kept.values()):
        name = Path(path).name
        if KEY_SEPARATOR in name:
            raise KfsemError(f"the model file name '{name}' holds '{KEY_SEPARATOR}', which "
                             "separates the model from the scene in a job key; rename it")
        if name in by_name:
            raise KfsemError(f"two models have the file name '{name}' ('{by_name[name]}' and "
                             f"'{path}'): a job is known by its model's file name in the "
                             "output, so give each model a file name of its own")
        by_name[name] = path
    # By file name (unique, as just checked), not by path: the order, like the job keys,
    # must not depend on where the files lie.
    return sorted(kept.values(), key=lambda path: Path(path).name)


def job_list(models: Iterable[str | os.PathLike[str]],
             scenes: str | os.PathLike[str]) -> list[Job]:
    """Every model x every scene file of the folder, in job order.

    Models are sorted by file name (the same file given twice counts once), scenes by file
    name;
    the scenes are the ``*.json``, ``*.yaml`` and ``*.yml`` files of the folder itself (not
    of its subfolders, not hidden ones).

    Raises
    ------
    KfsemError
        When there is no model, the folder is missing or holds no scene, or two models
        share a file name (the job keys would clash).
    """
    model_files = _model_files(models)
    scene_files = _scene_files(scenes)
    return [Job(m, s) for m in model_files for s in scene_files]


# ------------------------------------------------------------------ documents


def _content(path: str, what: str) -> Content:
    """The bytes of a file, or why they cannot be read (a job's error, not the batch's).

    Only a regular file is opened (a FIFO or a device named as a model would hang the
    batch or fill its memory), and one past the input limit is refused, as the loaders do.
    """
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return f"the {what} '{path}' is not a regular file; give the file itself"
        return read_input(path)
    except JsonTextProblem as problem:  # "size": past the input limit
        return f"the {what} '{path}' is {problem.detail}"
    except KfsemError:  # a bad limit in the environment: the whole batch's error
        raise
    except (OSError, ValueError) as error:  # ValueError: e.g. a NUL in the path
        return f"cannot read the {what} '{path}': {getattr(error, 'strerror', None) or error}"


def _fingerprint(content: Content) -> str:
    """The SHA-256 of a document's bytes (or of why it could not be read)."""
    tagged = b"bytes:" + content if isinstance(content, bytes) else \
        b"unreadable:" + content.encode("utf-8", "surrogateescape")
    return hashlib.sha256(tagged).hexdigest()


def _input_sha256(key: str, model: str, scene: str, time_limit: float | None) -> str:
    """A record's ``input_sha256``: what its answer depends on, as one SHA-256.

    Made of the job's key, the fingerprints (SHA-256) of its model's and scene's bytes
    and the time limit per job, so that a resumed batch keeps a record only when its
    model file, its scene file and the time limit are the same bytes and value as then.
    """
    limit = None if time_limit is None else float(time_limit)  # 30 and 30.0 alike
    parts = json.dumps([key, model, scene, limit], allow_nan=False)
    return hashlib.sha256(parts.encode("utf-8", "surrogateescape")).hexdigest()


@dataclass(frozen=True)
class _Plan:
    """A batch's jobs with what they read: every model's bytes, each job's input."""

    models: Mapping[str, Content]
    model_sha256: Mapping[str, str]
    inputs: tuple[tuple[Job, str], ...]  # every job with its input_sha256, in job order
    time_limit: float | None


def _plan(models: Iterable[str | os.PathLike[str]], scenes: str | os.PathLike[str],
          time_limit: float | None) -> _Plan:
    jobs = job_list(models, scenes)
    contents = {job.model: _content(job.model, "model file") for job in jobs}
    shas = {path: _fingerprint(content) for path, content in contents.items()}
    scene_shas: dict[str, str] = {}
    for job in jobs:
        if job.scene not in scene_shas:
            scene_shas[job.scene] = _fingerprint(_content(job.scene, "scene file"))
    return _Plan(contents, shas, tuple(
        (job, _input_sha256(job.key, shas[job.model], scene_shas[job.scene], time_limit))
        for job in jobs), time_limit)


@dataclass(frozen=True)
class _Task:
    """What a worker is sent for one job, with its model's bytes beside it: no path."""

    job: Job
    input_sha256: str
    model_sha256: str
    scene: Content
    time_limit: float | None


def _task(plan: _Plan, job: Job) -> _Task:
    """The job's task, its scene read now: the record's input is what was solved."""
    scene = _content(job.scene, "scene file")
    model_sha = plan.model_sha256[job.model]
    return _Task(job, _input_sha256(job.key, model_sha, _fingerprint(scene), plan.time_limit),
                 model_sha, scene, plan.time_limit)


# --------------------------------------------------------------------- one job


def _document(content: Content, given: str, read: Callable[..., _Loaded]) -> _Loaded:
    """What ``read`` (``scene_from_bytes``, ``model_from_bytes``) makes of a document sent
    for the file ``given``: every check the loader makes of a user's file applies, and its
    messages name the file as the user gave it."""
    if isinstance(content, str):
        raise KfsemError(content)
    return read(content, source=given)


#: This process's models, by (SHA-256 of their bytes, path as given): each loaded once per
#: worker, the model or its loading error's message.
_MODELS: dict[tuple[str, str], TaskModel | str] = {}
_MODELS_KEPT = 64
_MODELS_LOCK = threading.Lock()  # a Dask worker runs jobs in several threads


def _model(sha: str, content: Content, given: str) -> TaskModel:
    loaded = _MODELS.get((sha, given))
    if loaded is None:
        try:
            loaded = _document(content, given, model_from_bytes)
        except KfsemError as error:
            loaded = str(error)
        with _MODELS_LOCK:
            if len(_MODELS) >= _MODELS_KEPT:
                _MODELS.pop(next(iter(_MODELS)))
            _MODELS[sha, given] = loaded
    if isinstance(loaded, str):
        raise KfsemError(loaded)
    return loaded


def _run(task: _Task, model: Content) -> dict[str, Any]:
    """The record of one job (what :func:`solve_many` yields); a job's bad input, a model or
    scene that does not load or does not fit, is an ``"error"`` record, never raised.

    ``seconds`` is the wall time of loading the scene (and the model, the first time this
    process needs it) and solving it: the only field that varies from run to run.
    """
    from .reproduce.solving import solve  # ortools, loaded by the first job

    job = task.job
    started = time.perf_counter()
    solution: dict[str, Any] | None = None
    error: str | None = None
    try:
        found = solve(_model(task.model_sha256, model, job.model),
                      _document(task.scene, job.scene, scene_from_bytes),
                      time_limit=task.time_limit)
    except KfsemError as problem:
        status, error = "error", str(problem)
    else:
        status, solution = found.status.value, found.to_dict()
    return {"job": job.key, "model": job.model, "scene": job.scene,
            "input_sha256": task.input_sha256, "status": status, "solution": solution,
            "error": error, "seconds": round(time.perf_counter() - started, 6)}


# -------------------------------------------------------------------- scheduling


def _in_order(todo: Sequence[Job], submit: Callable[[Sequence[Job]], list[Any]],
              first_done: Callable[[list[Any]], Iterable[Any]], window: int,
              cancel: Callable[[list[Any]], None],
              progress: Callable[[int, int], None] | None) -> Iterator[dict[str, Any]]:
    """Run the jobs ``window`` at a time (running or finished but not yet yielded), report
    each completion to ``progress``, and yield the records in job order."""
    total = len(todo)
    pending: dict[Any, int] = {}
    finished: dict[int, dict[str, Any]] = {}
    submitted = yielded = completed = 0
    try:
        while yielded < total:
            room = min(window - len(pending) - len(finished), total - submitted)
            if room > 0:
                chunk = todo[submitted:submitted + room]
                for future, index in zip(submit(chunk), range(submitted, submitted + room)):
                    pending[future] = index
                submitted += room
            for future in first_done(list(pending)):
                finished[pending.pop(future)] = future.result()  # a bug in a job: raised here
                completed += 1
                if progress is not None:
                    progress(completed, total)
            while yielded in finished:
                yield finished.pop(yielded)
                yielded += 1
    finally:
        if pending:
            cancel(list(pending))


def _serial(plan: _Plan, todo: Sequence[Job],
            progress: Callable[[int, int], None] | None) -> Iterator[dict[str, Any]]:
    for completed, job in enumerate(todo, start=1):
        record = _run(_task(plan, job), plan.models[job.model])
        if progress is not None:
            progress(completed, len(todo))
        yield record


def _processes(plan: _Plan, todo: Sequence[Job], workers: int,
               progress: Callable[[int, int], None] | None) -> Iterator[dict[str, Any]]:
    context = multiprocessing.get_context("spawn")
    # The workers are started by the thread that submits, this one: told so, a worker
    # started from the main thread asks the kernel to end it with this process.
    from_main = threading.current_thread() is threading.main_thread()
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_start_worker,
        initargs=(os.getpid(), from_main))
    finished = False
    try:
        def submit(chunk: Sequence[Job]) -> list[Any]:
            return [pool.submit(_run, _task(plan, job), plan.models[job.model])
                    for job in chunk]

        def first_done(futures: list[Any]) -> Iterable[Any]:
            return concurrent.futures.wait(
                futures, return_when=concurrent.futures.FIRST_COMPLETED).done

        def cancel(futures: list[Any]) -> None:
            for future in futures:
                future.cancel()

        yield from _in_order(todo, submit, first_done, max(4 * workers, 16), cancel, progress)
        finished = True
    finally:
        # Stopped early (Ctrl-C, an error, the caller closing the iterator): do not wait
        # here; the workers end after the job each is running.
        pool.shutdown(wait=finished, cancel_futures=True)


#: prctl(2) option: the signal a process gets when the thread that started it ends.
_PR_SET_PDEATHSIG = 1
#: Seconds between a worker's checks that the batch's process is still its parent.
_PARENT_CHECK_SECONDS = 0.5


def _start_worker(parent: int, kernel_watch: bool) -> None:
    """A worker's set-up: Ctrl-C is left to the batch's own process, which stops the
    workers, and the worker ends when that process dies, even by ``kill -9``.

    Nothing else would end it: a worker waits on a queue whose write end it holds
    itself, and a batch killed on this machine left 69 such processes behind. On Linux
    the kernel sends SIGKILL when the parent dies (``kernel_watch``: only for workers
    started by the main thread, since the signal follows the starting thread); a thread
    that sees the parent change ends the worker everywhere else, and covers a parent
    that died before the kernel was asked.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if kernel_watch and sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL))
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=_end_with, args=(parent,), name="kfsem-parent-watch",
                     daemon=True).start()


def _end_with(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(_PARENT_CHECK_SECONDS)
    os._exit(1)


def _distributed() -> Any:
    try:
        return importlib.import_module("distributed")
    except ImportError:
        raise KfsemError("running on a Dask cluster needs the distributed extra: "
                         "pip install 'kfsem-csp[distributed]'") from None


def _check_dask_address(address: str) -> None:
    """Refuse an address no Dask client can reach as given (tls:// needs certificates)."""
    scheme, _, place = address.rpartition("://")
    if scheme and scheme not in _DASK_SCHEMES:
        raise KfsemError(f"the Dask address '{address}': kfsem reaches a scheduler at "
                         f"tcp://HOST:PORT only, not {scheme}:// (tls:// needs certificates: "
                         "in Python, make a distributed.Client with its security settings "
                         "and pass it as solve_many(dask=client))")
    host, _, port = place.rpartition(":")
    if scheme == "inproc":
        return
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise KfsemError(f"the Dask address '{address}' is not a scheduler address: give "
                         "tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786")


def _dask_client(distributed: Any, address: str) -> Any:
    try:
        return distributed.Client(address, timeout=f"{DASK_CONNECT_TIMEOUT}s",
                                  set_as_default=False)
    except (OSError, ValueError) as error:  # OSError: nobody answers in time
        raise KfsemError(f"cannot reach the Dask scheduler at '{address}' within "
                         f"{DASK_CONNECT_TIMEOUT:g} s ({error}); check that it runs and "
                         "listens there") from None


def _on_dask(plan: _Plan, todo: Sequence[Job], dask: str | DaskClient,
             progress: Callable[[int, int], None] | None) -> Iterator[dict[str, Any]]:
    distributed = _distributed()
    with contextlib.ExitStack() as stack:
        if isinstance(dask, str):
            client = stack.enter_context(_dask_client(distributed, dask))
        else:
            client = dask
        threads = sum(client.nthreads().values()) or 1
        # Each model's bytes go to the cluster once; a worker fetches them once.
        models = {path: client.scatter(content) for path, content in plan.models.items()
                  if any(job.model == path for job in todo)}

        def submit(chunk: Sequence[Job]) -> list[Any]:
            return list(client.map(_run, [_task(plan, job) for job in chunk],
                                   [models[job.model] for job in chunk], pure=False))

        def first_done(futures: list[Any]) -> Iterable[Any]:
            with client.as_current():  # a client from an address is no one's default
                return distributed.wait(futures, return_when="FIRST_COMPLETED").done

        def cancel(futures: list[Any]) -> None:
            with contextlib.suppress(Exception):  # the client may be closing already
                client.cancel(futures)

        yield from _in_order(todo, submit, first_done, max(4 * threads, 64), cancel, progress)


def _check_options(time_limit: float | None, jobs: int, dask: str | DaskClient | None) -> None:
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise KfsemError(f"jobs must be a whole number of processes, at least 1 (got {jobs!r})")
    if time_limit is not None and not 0 < time_limit < float("inf"):
        raise KfsemError(f"the time limit per job must be a positive number of seconds "
                         f"(got {time_limit!r})")
    if dask is not None and jobs != 1:
        raise KfsemError("give jobs (processes on this machine) or dask (a cluster), not both")
    if isinstance(dask, str):
        _check_dask_address(dask)
    if dask is not None:
        _distributed()


def _records(plan: _Plan, skip: Collection[str], jobs: int, dask: str | DaskClient | None,
             progress: Callable[[int, int], None] | None) -> Iterator[dict[str, Any]]:
    todo = [job for job, sha in plan.inputs if sha not in skip]
    if progress is not None:
        progress(0, len(todo))
    if not todo:
        return iter(())
    if dask is not None:
        return _on_dask(plan, todo, dask, progress)
    if jobs == 1 or len(todo) == 1:
        return _serial(plan, todo, progress)
    return _processes(plan, todo, min(jobs, len(todo)), progress)


def solve_many(models: Iterable[str | os.PathLike[str]], scenes: str | os.PathLike[str], *,
               time_limit_per_job: float | None = None, jobs: int = 1,
               dask: str | DaskClient | None = None, done: Collection[str] = (),
               progress: Callable[[int, int], None] | None = None) -> Iterator[dict[str, Any]]:
    """Solve every scene file of ``scenes`` against every model: one record per job.

    The records come in job order (:func:`job_list`), however the jobs are run, each::

        {"job": "stacking.json::case1.json", "model": "models/stacking.json",
         "scene": "instances/stacking/scenes/case1.json", "input_sha256": "9f2c...",
         "status": "infeasible", "solution": Solution.to_dict(), "error": None,
         "seconds": 0.0132}

    ``status`` is the solution's (``feasible``, ``infeasible``, ``unknown``) or ``error``:
    the job's model or scene did not load, or the scene does not fit the model; ``error``
    is then the :class:`KfsemError` message and ``solution`` None. Such a job never stops
    the others. ``input_sha256`` is one SHA-256 of the job's key, the bytes of its model
    and scene files and the time limit: what the answer depends on. ``seconds`` is the
    only field that differs between runs (and ``jobs`` or ``dask`` settings); with a time
    limit, whether a search ended before it may differ too.

    This process reads the files (the models at the start, each scene when its job is
    sent) and sends their bytes to the workers, which open no path of their own.

    Parameters
    ----------
    time_limit_per_job
        Seconds for each :func:`~kfsem_csp.solve` call (None: no limit).
    jobs
        Worker processes on this machine; 1 runs the jobs in this process. The workers are
        started with "spawn", so a script calling this needs ``if __name__ == "__main__":``;
        they end when this process does, even when it is killed.
    dask
        A Dask scheduler address (``"tcp://host:8786"``, reached within
        :data:`DASK_CONNECT_TIMEOUT` seconds) or a ``distributed.Client``: run the jobs on
        that cluster instead (needs the ``distributed`` extra, and kfsem-csp on its
        workers). A client passed in is left open; one made from an address is closed at
        the end. Dask unpickles what its scheduler and workers send back: use only a
        cluster you trust as you trust this process.
    done
        ``input_sha256`` values to skip, e.g. those of the records already in an output.
    progress
        Called with (jobs finished, jobs to run) after each job finishes, in this process.

    Raises
    ------
    KfsemError
        At once, for a batch that cannot start (see :func:`job_list`; bad ``jobs``, time
        limit or Dask address; ``dask`` without the extra); when the iteration starts, for
        a Dask scheduler that does not answer. A bug in a job is raised when its record is
        due.
    """
    _check_options(time_limit_per_job, jobs, dask)
    return _records(_plan(models, scenes, time_limit_per_job), set(done), jobs, dask, progress)


# ------------------------------------------------------------------ JSONL output

_RECORD_START = b'{"job": '


def _lock(handle: IO[bytes], output: str) -> None:
    """One batch at a time appends to a file (where the platform has flock)."""
    try:
        import fcntl
    except ImportError:  # Windows: no lock
        return
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        raise KfsemError(f"'{output}' is being written by another batch; wait for it to end "
                         "or choose another output file") from None


def _read_records(handle: IO[bytes], output: str) -> tuple[dict[str, tuple[str, str]], int]:
    """``input_sha256`` -> (job key, status) of each complete line that has one, and where
    the complete lines end. Records without it (written before there was one) are
    checked but not returned: their jobs run again."""
    handle.seek(0)
    records: dict[str, tuple[str, str]] = {}
    end = 0
    for number, line in enumerate(handle, start=1):
        if not line.endswith(b"\n"):  # the last line, cut by a kill: its job runs again
            if line[:len(_RECORD_START)] != _RECORD_START[:len(line)]:
                raise KfsemError(f"'{output}' ends in a line {number} that is no kfsem batch "
                                 "record; choose another output file")
            break
        end += len(line)
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except (UnicodeDecodeError, ValueError, RecursionError):
            record = None
        if not (isinstance(record, dict) and isinstance(record.get("job"), str)
                and record.get("status") in STATUSES):
            raise KfsemError(f"'{output}' line {number} is no kfsem batch record (a JSON "
                             "object with 'job' and 'status'); give a file written by a "
                             "batch, or another output file")
        if isinstance(record.get("input_sha256"), str):
            records[record["input_sha256"]] = (record["job"], record["status"])
    return records, end


def _refuse_inputs(output: str, models: list[str], scenes: str | os.PathLike[str]) -> None:
    target = Path(os.path.realpath(output))
    if any(target == Path(os.path.realpath(m)) for m in models):
        raise KfsemError(f"the output '{output}' is one of the models; write it elsewhere")
    if (target.parent == Path(os.path.realpath(scenes))
            and target.suffix.lower() in SCENE_SUFFIXES):
        raise KfsemError(f"the output '{output}' would be read as a scene of '{os.fspath(scenes)}'"
                         "; write it elsewhere (e.g. results.jsonl beside the folder)")


def run_batch(models: Sequence[str | os.PathLike[str]], scenes: str | os.PathLike[str],
              output: str | os.PathLike[str], *, time_limit_per_job: float | None = None,
              jobs: int = 1, dask: str | DaskClient | None = None,
              progress: Callable[[int, int], None] | None = None,
              on_record: Callable[[dict[str, Any]], None] | None = None,
              on_kept: Callable[[str, str], None] | None = None) -> tuple[int, int]:
    """Append the records of :func:`solve_many` to a JSON Lines file, one line per job.

    A job is skipped when ``output`` holds a record of it with the same ``input_sha256``:
    the same job key, model and scene bytes and time limit. A job whose model or scene
    changed since, and one whose record has no ``input_sha256`` (an output written
    before records had one), runs again and its new record is appended: the last record of a
    job key is the current one. Each new record is written and flushed as soon as it is
    due (in job order), so a killed batch loses only the jobs it was running, and run
    again it does the rest. Lines already there are never rewritten; a last line cut short
    by a kill (no newline) is removed and its job run again. ``on_kept`` is called with
    the job key and status of each job skipped, before any job runs; ``on_record`` with
    each new record after it is written. The other options are those of
    :func:`solve_many`.

    Returns
    -------
    (written, skipped)
        The records written now, and the jobs skipped as already in the file.

    Raises
    ------
    KfsemError
        For a batch that cannot start (:func:`solve_many`), an output that is an input or
        is not a batch output, or is being written by another batch.
    """
    _check_options(time_limit_per_job, jobs, dask)
    shown = os.fspath(output)
    plan = _plan(models, scenes, time_limit_per_job)
    _refuse_inputs(shown, sorted(plan.models), scenes)
    try:
        handle = open(output, "ab+")  # noqa: SIM115 (closed below)
    except OSError as error:
        raise KfsemError(f"cannot write '{shown}': {error.strerror or error}") from None
    with handle:
        _lock(handle, shown)
        recorded, end = _read_records(handle, shown)
        handle.truncate(end)  # only a cut last line lies beyond
        kept = [recorded[sha] for _, sha in plan.inputs if sha in recorded]
        if on_kept is not None:
            for key, status in kept:
                on_kept(key, status)
        written = 0
        for record in _records(plan, recorded.keys(), jobs, dask, progress):
            handle.write(json.dumps(record).encode("utf-8") + b"\n")
            handle.flush()
            written += 1
            if on_record is not None:
                on_record(record)
        with contextlib.suppress(OSError):
            os.fsync(handle.fileno())
    return written, len(kept)
