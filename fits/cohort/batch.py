"""Run many fits: one task per (subject, model variant), on a local process pool or dask.

:func:`run_one` fits one :class:`FitTask` and returns its store document (never raises for a fit that
fails, times out or throws); :func:`run_tasks` submits :func:`run_one` to an executor and yields each
document as it finishes:

- ``workers=1`` (no scheduler): in this process, one task after the other;
- ``workers=N``: a :class:`concurrent.futures.ProcessPoolExecutor` with the ``spawn`` start method;
- ``scheduler=ADDR`` (or a ``distributed.Client`` / cluster object): dask.distributed, through the
  same :func:`run_one` (optional extra: ``pip install -e .[dask]``).

Per-fit timeout (s): in a process's main thread (in-process and the process pool) a repeating
``signal.setitimer`` alarm raises :class:`FitTimeout` (CasADi's IPOPT interface checks signals
during a solve, stops it and swallows the exception; the next alarm lands in Python); in another
thread (dask runs tasks in worker threads) a timer thread raises it asynchronously when the thread
is next in Python.  IPOPT's ``max_wall_time`` bounds each solve.  A C++ call that never returns to
Python (e.g. building a very large NLP) can still overrun: the budget is not a hard kill.
Scripts that use ``workers > 1`` need the ``if __name__ == "__main__":`` guard (spawn).
"""
from __future__ import annotations

import copy
import ctypes
import os
import signal
import socket
import threading
import time
import traceback
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Mapping, Sequence

from slipfit.models.status import Status
from slipfit.ocp.pool import process_map

from ..fitting.options import timeout_ipopt
from ..subjects.subject import Subject

#: Interval (s) at which an expired alarm fires again until the fit has stopped.
ALARM_REPEAT_S = 0.05
#: IPOPT's return status when its ``max_wall_time`` ran out.
WALL_TIME_STATUS = "Maximum_WallTime_Exceeded"


class FitTimeout(BaseException):
    """A fit ran past its timeout.  A BaseException, so that ``except Exception`` in the fit core
    (e.g. diagnostics that must not sink a fit) cannot swallow it."""


@dataclass
class FitTask:
    """One fit of a batch.

    Parameters
    ----------
    subject : dict
        ``Subject.to_dict()`` (plain data, so that the task pickles to any worker).
    model_variant : str
        Name of the model variant (the store's ``<model>``).
    options : dict
        Keyword options of :func:`slipfit.fits.fitting.fit.fit`.
    timeout_s : float or None
        Wall-time budget of the whole fit, s; None for none.
    """

    subject: dict[str, Any]
    model_variant: str
    options: dict[str, Any] = field(default_factory=dict)
    timeout_s: float | None = None

    @property
    def subject_id(self) -> str:
        return str(self.subject["id"])

    @property
    def key(self) -> tuple[str, str]:
        return (self.subject_id, self.model_variant)

    #: What the task's document describes (its unit in the progress bar).
    unit = "fit"

    def run(self, subject: Subject, options: Mapping[str, Any]) -> dict[str, Any]:
        """The fit's document (``FitResult.to_dict()``) of ``subject`` (the task's, parsed) with
        ``options`` (the task's, with the timeout's IPOPT option)."""
        from ..fitting.fit import fit

        return fit(subject, **options).to_dict()


@dataclass
class PredictTask(FitTask):
    """One prediction of a batch: a stored solved fit walking at another trial's speed
    (:func:`slipfit.fits.fitting.predict.predict`), stored as ``(subject, model_variant)`` of the
    predicted trial (``subject`` is that trial's dict; ``options`` name the fit and the walking
    speed ``walking_speed_mps`` (m/s, the predicted trial's measured speed), so that a rerun
    redoes a prediction whose fit changed).

    Parameters
    ----------
    fit : dict
        The stored fit document the prediction starts from.
    """

    fit: dict[str, Any] = field(default_factory=dict)
    unit = "prediction"

    def run(self, subject: Subject, options: Mapping[str, Any]) -> dict[str, Any]:
        """The RESULT of the prediction (SPEC sec. 9), without intervals."""
        from ..fitting.predict import predict

        return predict(self.fit, walking_speed=float(self.options["walking_speed_mps"]),
                       intervals=False)


# ---------------------------------------------------------------------- one fit
def fit_options_with_timeout(options: Mapping[str, Any], timeout_s: float | None) -> dict[str, Any]:
    """``options`` with IPOPT's ``max_wall_time`` (s) set to the timeout
    (:func:`slipfit.fits.fitting.options.timeout_ipopt`), unless the options set one."""
    out = copy.deepcopy(dict(options))
    if timeout_s is None:
        return out
    so = dict(out.get("solve_options") or {})
    ipopt = dict(so.get("ipopt") or {})
    for name, value in timeout_ipopt(timeout_s).items():
        ipopt.setdefault(name, value)
    so["ipopt"] = ipopt
    out["solve_options"] = so
    return out


def _set_async_exc(thread_id: int, exc: type | None) -> None:
    """Raise ``exc`` in thread ``thread_id`` at its next Python bytecode (None: clear it)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id),
                                               ctypes.py_object(exc) if exc is not None else None)


def _with_alarm(fn: Callable[[], Any], timeout_s: float) -> Any:
    """``fn()`` in the main thread under a repeating SIGALRM (see :func:`call_with_timeout`)."""
    state = {"armed": True, "expired": False}

    def handler(signum, frame):  # pragma: no cover - runs at an arbitrary point
        if not state["armed"]:
            return
        state["expired"] = True
        raise FitTimeout("alarm")

    previous = signal.signal(signal.SIGALRM, handler)
    # repeating: CasADi's IPOPT interface checks Python signals during a solve, stops it and
    # swallows the handler's exception; a later alarm then lands in Python code
    signal.setitimer(signal.ITIMER_REAL, float(timeout_s), ALARM_REPEAT_S)
    t0 = time.perf_counter()
    try:
        value = fn()
    except BaseException as exc:
        if state["expired"]:   # also a FitTimeout wrapped by a C extension (SystemError)
            raise FitTimeout("alarm") from exc
        raise
    finally:
        state["armed"] = False
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    if state["expired"] or time.perf_counter() - t0 > timeout_s:
        raise FitTimeout("alarm")   # ran over budget; parts of it were cut short
    return value


def _with_watchdog(fn: Callable[[], Any], timeout_s: float) -> Any:
    """``fn()`` in this (non-main) thread; a timer thread raises FitTimeout in it when the budget
    is spent (again every ALARM_REPEAT_S until it lands), and never after ``fn`` ended."""
    tid = threading.get_ident()
    lock = threading.Lock()
    state = {"done": False, "expired": False}
    timers: list[threading.Timer] = []

    def fire(delay: float) -> None:
        def shoot() -> None:
            with lock:
                if state["done"]:
                    return
                state["expired"] = True
                _set_async_exc(tid, FitTimeout)
            fire(ALARM_REPEAT_S)
        t = threading.Timer(delay, shoot)
        t.daemon = True
        timers.append(t)
        t.start()

    fire(float(timeout_s))
    timed_out = False
    value = error = None
    t0 = time.perf_counter()
    try:
        value = fn()
    except BaseException as exc:   # FitTimeout, one a C extension wrapped (SystemError), or other
        error = exc
    while True:  # disarm; a timeout landing meanwhile is caught and the disarm retried
        try:
            with lock:
                state["done"] = True
                _set_async_exc(tid, None)
            break
        except FitTimeout:
            timed_out = True
    for t in timers:
        t.cancel()
    if timed_out or state["expired"] or time.perf_counter() - t0 > timeout_s:
        raise FitTimeout("thread") from error
    if error is not None:
        raise error
    return value


def call_with_timeout(fn: Callable[[], Any], timeout_s: float | None) -> tuple[Any, str]:
    """``fn()`` under a wall-time budget (s); returns ``(value, kind)``.

    kind is "alarm" (main thread: a repeating SIGALRM), "thread" (another thread, e.g. a dask
    worker's: an asynchronous exception from a timer thread) or "none" (no budget).  Either way
    the exception lands when control is back in Python; IPOPT's ``max_wall_time`` (set by
    :func:`fit_options_with_timeout`) bounds a single solve.  Raises :class:`FitTimeout`."""
    if timeout_s is None:
        return fn(), "none"
    if threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer"):
        return _with_alarm(fn, timeout_s), "alarm"
    return _with_watchdog(fn, timeout_s), "thread"


def _empty_doc(wall_s: float) -> dict[str, Any]:
    return {"params": None, "apex": None, "events": [], "outputs": None, "periodicity_residual": None,
            "solver": {"iterations": 0, "wall_s": wall_s}, "errors_pct": {}, "starts": [],
            "params_si": {}, "err_sim": None, "symmetry": None, "fit_objective": None}


def run_one(task: FitTask) -> dict[str, Any]:
    """Run one task (a fit, or a :class:`PredictTask`); returns its store document (see
    :mod:`slipfit.fits.cohort.store`).

    The document is ``FitResult.to_dict()`` (or a stub without a gait) with ``status`` a fit's
    (solved, or the SPEC status of the start closest to a solution), timeout, or error (the fit
    raised; with ``traceback``), ``message`` (the reason), ``subject_id``, ``subject`` (the subject's dict),
    ``model_variant``, ``fit_options`` (as given, before the timeout's IPOPT option) and ``batch``
    {``wall_s`` (s), ``timeout_s``, ``timeout_kind``, ``host``, ``pid``}.
    """
    t0 = time.perf_counter()
    subject = Subject.from_dict(task.subject)
    options = fit_options_with_timeout(task.options, task.timeout_s)
    kind = "none"
    try:
        res, kind = call_with_timeout(lambda: task.run(subject, options), task.timeout_s)
        doc = dict(res)
        for name, value in _empty_doc(time.perf_counter() - t0).items():  # a RESULT has fewer fields
            doc.setdefault(name, value)
        if task.timeout_s is not None and doc["status"] != Status.SOLVED and WALL_TIME_STATUS in str(doc["message"]):
            doc["message"] = (f"timeout: IPOPT stopped at its {task.timeout_s:g} s wall-time limit "
                              f"(max_wall_time); the fit's own result: {doc['status']}: {doc['message']}")
            doc["status"] = str(Status.TIMEOUT)
    except FitTimeout as exc:  # raised by the mechanism call_with_timeout chose, naming it
        wall = time.perf_counter() - t0
        kind = str(exc.args[0]) if exc.args else "none"
        doc = _empty_doc(wall)
        doc["status"] = str(Status.TIMEOUT)
        # the wall time goes to batch.wall_s: the message stays the same from run to run
        doc["message"] = f"timeout: the {task.unit} ran over its {task.timeout_s:g} s budget and was stopped"
    except Exception as exc:  # a fit that throws is an "error" fit (refit by a rerun), not a failed batch
        doc = _empty_doc(time.perf_counter() - t0)
        doc["status"] = str(Status.ERROR)
        doc["message"] = f"exception {type(exc).__name__}: {exc}"
        doc["traceback"] = traceback.format_exc()
    doc["subject_id"] = subject.id
    doc["subject"] = subject.to_dict()
    doc["model_variant"] = task.model_variant
    doc["fit_options"] = copy.deepcopy(task.options)
    doc["batch"] = {"wall_s": time.perf_counter() - t0, "timeout_s": task.timeout_s,
                    "timeout_kind": kind, "host": socket.gethostname(), "pid": os.getpid()}
    return doc


def error_doc(task: FitTask, reason: str) -> dict[str, Any]:
    """The document of a task whose worker was lost (status ``error``: refit by a rerun)."""
    doc = _empty_doc(0.0)
    doc.update(status=str(Status.ERROR), message=reason, subject_id=task.subject_id,
               subject=copy.deepcopy(task.subject), model_variant=task.model_variant,
               fit_options=copy.deepcopy(task.options),
               batch={"wall_s": None, "timeout_s": task.timeout_s, "timeout_kind": "none"})
    return doc


# ---------------------------------------------------------------------- executors
def _serial(tasks: Sequence[FitTask]) -> Iterator[dict[str, Any]]:
    for task in tasks:
        yield run_one(task)


def _pool(tasks: Sequence[FitTask], workers: int) -> Iterator[dict[str, Any]]:
    """The tasks on the package's process pool (:func:`slipfit.ocp.pool.process_map`)."""
    for k, doc, exc in process_map(run_one, tasks, workers):
        if exc is not None:  # worker lost (BrokenProcessPool) or unpicklable result
            yield error_doc(tasks[k], f"worker error {type(exc).__name__}: {exc}")
        else:
            yield doc


def dask_client(scheduler: Any):
    """A ``distributed.Client`` for ``scheduler`` (address text, cluster or client) and whether we
    own it (and must close it).  ImportError with the install hint when dask is missing."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("a dask scheduler needs dask.distributed: pip install -e '.[dask]' "
                          "(or pip install 'dask[distributed]')") from exc
    if isinstance(scheduler, Client):
        return scheduler, False
    return Client(scheduler), True


def _dask(tasks: Sequence[FitTask], scheduler: Any) -> Iterator[dict[str, Any]]:
    from distributed import as_completed as dask_as_completed

    client, own = dask_client(scheduler)
    futures = []
    try:
        futures = [client.submit(run_one, t, pure=False) for t in tasks]
        owner = {f.key: t for f, t in zip(futures, tasks)}
        for fut in dask_as_completed(futures):
            task = owner[fut.key]
            try:
                yield fut.result()
            except Exception as exc:  # KilledWorker, lost connection, ...
                yield error_doc(task, f"dask error {type(exc).__name__}: {exc}")
    finally:
        for f in futures:
            if not f.done():
                f.cancel()
        if own:
            client.close()


def run_tasks(tasks: Sequence[FitTask], *, workers: int = 1, scheduler: Any = None,
              progress: bool = True, on_done: Callable[[dict[str, Any]], None] | None = None,
              desc: str = "fits") -> list[dict[str, Any]]:
    """Run every task; call ``on_done(doc)`` as each finishes (in completion order).

    Parameters
    ----------
    tasks : FitTask list
    workers : int
        Local processes (1: in this process).  Ignored with a scheduler.
    scheduler : str or distributed.Client or cluster, optional
        Run on dask.distributed instead (``Client(scheduler)``).
    progress : bool
        Show a tqdm progress bar (stderr).
    on_done : callable, optional
        Called with each document, in the calling process, as soon as it is finished.

    Returns the documents in task order.
    """
    from tqdm.auto import tqdm

    if workers < 1:
        raise ValueError(f"workers = {workers} must be >= 1")
    if scheduler is not None:
        stream = _dask(tasks, scheduler)
    elif workers == 1 or len(tasks) <= 1:
        stream = _serial(tasks)
    else:
        stream = _pool(tasks, min(workers, len(tasks)))
    done: dict[tuple[str, str], dict[str, Any]] = {}
    unit = tasks[0].unit if tasks else "fit"
    with tqdm(total=len(tasks), desc=desc, unit=unit, disable=not progress) as bar:
        for doc in stream:
            done[(doc["subject_id"], doc["model_variant"])] = doc
            if on_done is not None:
                on_done(doc)
            bar.set_postfix_str(f"{doc['subject_id']} {doc['model_variant']}: {doc['status']}")
            bar.update(1)
    return [done[t.key] for t in tasks if t.key in done]
