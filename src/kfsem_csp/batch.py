"""Batch reproduction: many scenes solved against many task models.

:func:`solve_many` runs every model against every scene file of a folder (a *job* each)
and yields one JSON-ready record per job, in job order whatever order they finish in;
:func:`run_batch` appends those records to a JSON Lines file and, run again on the same
file, skips the jobs already there, so that a killed batch resumes where it stopped.

The jobs run in this process (``jobs=1``), in ``jobs`` worker processes of this machine
(``concurrent.futures.ProcessPoolExecutor``, "spawn" start method; CP-SAT releases the GIL
but the Python around it does not, so threads would not help), or on a Dask cluster
(``dask=ADDRESS``, the ``distributed`` extra). Each worker loads a model file once. A
record is the same whichever way it ran, except its ``seconds``. Worker processes end
when this process dies, even by ``kill -9``.

Neither ortools nor dask is imported with this module: ortools when a job is solved,
distributed when ``dask=`` is given.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import importlib
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Collection, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from .errors import KfsemError
from .io.inputs import load_scene
from .io.model_file import load_model
from .io.yaml_text import YAML_SUFFIXES
from .model.task_model import TaskModel

__all__ = ["Job", "SCENE_SUFFIXES", "job_list", "solve_many", "run_batch", "recorded_jobs",
           "STATUSES"]

#: The scene files of a scenes folder: these suffixes (any case), not hidden, not in subfolders.
SCENE_SUFFIXES = (".json",) + YAML_SUFFIXES
#: A record's ``status``: the solution's status, or ``"error"`` for a job's bad input.
STATUSES = ("feasible", "infeasible", "unknown", "error")
#: Between the model's file name and the scene's in a job key.
KEY_SEPARATOR = "::"

#: Anything with the API of ``distributed.Client`` (not imported here).
DaskClient = Any


@dataclass(frozen=True)
class Job:
    """One model file solved against one scene file (paths as given, joined to the folder)."""

    model: str
    scene: str

    @property
    def key(self) -> str:
        """``"<model file name>::<scene file name>"``: the same from any working folder.

        Stable across runs, so it is what a resumed batch recognises a finished job by.
        Model file names are unique within a batch and hold no ``::`` (:func:`job_list`
        refuses them otherwise), so a key names one job only.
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


# --------------------------------------------------------------------- one job


class _Unloadable:
    """A model file that failed to load, remembered with its message."""

    def __init__(self, message: str) -> None:
        self.message = message


#: This process's models, by (resolved path, modification time, size): one load per worker,
#: and a file changed on disk between two batches of a long-lived (Dask) worker is reread.
_MODELS: dict[tuple[str, int, int], TaskModel | _Unloadable] = {}
_MODELS_KEPT = 64


def _model(path: str) -> TaskModel:
    try:
        status = os.stat(path)
    except OSError:
        return load_model(path)  # raises the loader's own message
    stamp = (os.path.realpath(path), status.st_mtime_ns, status.st_size)
    if stamp not in _MODELS:
        if len(_MODELS) >= _MODELS_KEPT:
            _MODELS.pop(next(iter(_MODELS)))
        try:
            _MODELS[stamp] = load_model(path)
        except KfsemError as error:
            _MODELS[stamp] = _Unloadable(str(error))
    loaded = _MODELS[stamp]
    if isinstance(loaded, _Unloadable):
        raise KfsemError(loaded.message)
    return loaded


def run_job(job: Job, time_limit: float | None = None) -> dict[str, Any]:
    """The record of one job (what :func:`solve_many` yields); a job's bad input, a model or
    scene that does not load or does not fit, is an ``"error"`` record, never raised.

    ``seconds`` is the wall time of loading the scene (and the model, the first time this
    process needs it) and solving it: the only field that varies from run to run.
    """
    from .reproduce.solving import solve  # ortools, loaded by the first job

    started = time.perf_counter()
    solution: dict[str, Any] | None = None
    error: str | None = None
    try:
        found = solve(_model(job.model), load_scene(job.scene), time_limit=time_limit)
    except KfsemError as problem:
        status, error = "error", str(problem)
    else:
        status, solution = found.status.value, found.to_dict()
    return {"job": job.key, "model": job.model, "scene": job.scene, "status": status,
            "solution": solution, "error": error,
            "seconds": round(time.perf_counter() - started, 6)}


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


def _serial(todo: Sequence[Job], time_limit: float | None,
            progress: Callable[[int, int], None] | None) -> Iterator[dict[str, Any]]:
    for completed, job in enumerate(todo, start=1):
        record = run_job(job, time_limit)
        if progress is not None:
            progress(completed, len(todo))
        yield record


def _processes(todo: Sequence[Job], time_limit: float | None, workers: int,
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
            return [pool.submit(run_job, job, time_limit) for job in chunk]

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


def _on_dask(todo: Sequence[Job], time_limit: float | None, dask: str | DaskClient,
             progress: Callable[[int, int], None] | None) -> Iterator[dict[str, Any]]:
    distributed = _distributed()
    with contextlib.ExitStack() as stack:
        if isinstance(dask, str):
            try:
                client = stack.enter_context(distributed.Client(dask, timeout="20s"))
            except OSError as error:
                raise KfsemError(f"cannot reach the Dask scheduler at '{dask}': {error}") from None
        else:
            client = dask
        threads = sum(client.nthreads().values()) or 1

        def submit(chunk: Sequence[Job]) -> list[Any]:
            return list(client.map(run_job, list(chunk), [time_limit] * len(chunk), pure=False))

        def first_done(futures: list[Any]) -> Iterable[Any]:
            return distributed.wait(futures, return_when="FIRST_COMPLETED").done

        def cancel(futures: list[Any]) -> None:
            with contextlib.suppress(Exception):  # the client may be closing already
                client.cancel(futures)

        yield from _in_order(todo, submit, first_done, max(4 * threads, 64), cancel, progress)


def solve_many(models: Iterable[str | os.PathLike[str]], scenes: str | os.PathLike[str], *,
               time_limit_per_job: float | None = None, jobs: int = 1,
               dask: str | DaskClient | None = None, done: Collection[str] = (),
               progress: Callable[[int, int], None] | None = None) -> Iterator[dict[str, Any]]:
    """Solve every scene file of ``scenes`` against every model: one record per job.

    The records come in job order (:func:`job_list`), however the jobs are run, each::

        {"job": "stacking.json::case1.json", "model": "models/stacking.json",
         "scene": "instances/stacking/scenes/case1.json", "status": "infeasible",
         "solution": Solution.to_dict(), "error": None, "seconds": 0.0132}

    ``status`` is the solution's (``feasible``, ``infeasible``, ``unknown``) or ``error``:
    the job's model or scene did not load, or the scene does not fit the model; ``error``
    is then the :class:`KfsemError` message and ``solution`` None. Such a job never stops
    the others. ``seconds`` is the only field that differs between runs (and ``jobs`` or
    ``dask`` settings); with a time limit, whether a search ended before it may differ too.

    Parameters
    ----------
    time_limit_per_job
        Seconds for each :func:`~kfsem_csp.solve` call (None: no limit).
    jobs
        Worker processes on this machine; 1 runs the jobs in this process. The workers are
        started with "spawn", so a script calling this needs ``if __name__ == "__main__":``;
        they end when this process does, even when it is killed.
    dask
        A Dask scheduler address (``"tcp://host:8786"``) or a ``distributed.Client``: run
        the jobs on that cluster instead (needs the ``distributed`` extra; the model and
        scene paths must be readable by the workers as given). A client passed in is left
        open; one made from an address is closed at the end.
    done
        Job keys (:attr:`Job.key`) to skip, e.g. those already in an output file.
    progress
        Called with (jobs finished, jobs to run) after each job finishes, in this process.

    Raises
    ------
    KfsemError
        At once, for a batch that cannot start (see :func:`job_list`; bad ``jobs`` or time
        limit; ``dask`` without the extra). A bug in a job is raised when its record is due.
    """
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise KfsemError(f"jobs must be a whole number of processes, at least 1 (got {jobs!r})")
    if time_limit_per_job is not None and not 0 < time_limit_per_job < float("inf"):
        raise KfsemError(f"the time limit per job must be a positive number of seconds "
                         f"(got {time_limit_per_job!r})")
    if dask is not None and jobs != 1:
        raise KfsemError("give jobs (processes on this machine) or dask (a cluster), not both")
    if dask is not None:
        _distributed()
    skip = set(done)
    todo = [job for job in job_list(models, scenes) if job.key not in skip]
    if progress is not None:
        progress(0, len(todo))
    if not todo:
        return iter(())
    if dask is not None:
        return _on_dask(todo, time_limit_per_job, dask, progress)
    if jobs == 1 or len(todo) == 1:
        return _serial(todo, time_limit_per_job, progress)
    return _processes(todo, time_limit_per_job, min(jobs, len(todo)), progress)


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


def _read_records(handle: IO[bytes], output: str) -> tuple[dict[str, str], int]:
    """Job key -> status of each complete line, and where the complete lines end."""
    handle.seek(0)
    statuses: dict[str, str] = {}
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
        statuses[record["job"]] = record["status"]
    return statuses, end


def recorded_jobs(output: str | os.PathLike[str]) -> dict[str, str]:
    """Job key -> status of the records in a batch output file ({} when there is none yet).

    A last line without its newline (a batch killed while writing it) is not counted.
    """
    try:
        handle = open(output, "rb")  # noqa: SIM115 (closed below)
    except FileNotFoundError:
        return {}
    except OSError as error:
        raise KfsemError(f"cannot read '{os.fspath(output)}': {error.strerror or error}") from None
    with handle:
        return _read_records(handle, os.fspath(output))[0]


def _refuse_inputs(output: str, models: list[str], scenes: str | os.PathLike[str]) -> None:
    target = Path(os.path.realpath(output))
    if any(target == Path(os.path.realpath(m)) for m in models):
        raise KfsemError(f"the output '{output}' is one of the models; write it elsewhere")
    if (target.parent == Path(os.path.realpath(scenes))
            and target.suffix.lower() in SCENE_SUFFIXES):
        raise KfsemError(f"the output '{output}' would be read as a scene of '{os.fspath(scenes)}'"
                         "; write it elsewhere (e.g. results.jsonl beside the folder)")


def run_batch(models: Sequence[str | os.PathLike[str]], scenes: str | os.PathLike[str],
              output: str | os.PathLike[str], *,
              on_record: Callable[[dict[str, Any]], None] | None = None,
              **options: Any) -> tuple[int, int]:
    """Append the records of :func:`solve_many` to a JSON Lines file, one line per job.

    The jobs whose key is already in ``output`` are skipped; each new record is written
    and flushed as soon as it is due (in job order), so a killed batch loses only the jobs
    it was running, and run again it does the rest. Lines already there are never
    rewritten; a last line cut short by a kill (no newline) is removed and its job run
    again. ``on_record`` is called with each record after it is written; ``options`` are
    those of :func:`solve_many` (``done`` excepted).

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
    if "done" in options:
        raise TypeError("run_batch() reads the jobs done from the output; do not pass done=")
    shown = os.fspath(output)
    all_jobs = job_list(models, scenes)
    _refuse_inputs(shown, sorted({j.model for j in all_jobs}), scenes)
    try:
        handle = open(output, "ab+")  # noqa: SIM115 (closed below)
    except OSError as error:
        raise KfsemError(f"cannot write '{shown}': {error.strerror or error}") from None
    with handle:
        _lock(handle, shown)
        statuses, end = _read_records(handle, shown)
        handle.truncate(end)  # only a cut last line lies beyond
        skipped = sum(job.key in statuses for job in all_jobs)
        written = 0
        for record in solve_many(models, scenes, done=statuses.keys(), **options):
            handle.write(json.dumps(record).encode("utf-8") + b"\n")
            handle.flush()
            written += 1
            if on_record is not None:
                on_record(record)
        with contextlib.suppress(OSError):
            os.fsync(handle.fileno())
    return written, skipped
