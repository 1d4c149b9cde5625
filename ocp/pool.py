"""A local process pool for independent solves: one implementation for the whole package.

:func:`process_map` runs ``fn(item)`` for every item on a
:class:`concurrent.futures.ProcessPoolExecutor` (``spawn`` start method, one BLAS/OpenMP thread
per worker) and yields ``(index, result, error)`` as each finishes; on an interrupt (or any exit
before the end) the queued tasks are cancelled and the worker processes it started are ended; a
worker whose parent is gone without ending it (killed) ends itself within a second.
Used by the row-parallel solution map (:mod:`slipfit.ocp.solution_map`) and the cohort batches
(:mod:`slipfit.fits.cohort.batch`).  ``fn`` and the items must pickle (module-level functions,
plain data); scripts need the ``if __name__ == "__main__":`` guard (spawn).
"""
from __future__ import annotations

import os
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any, Callable, Iterator, Sequence

#: Environment variables set to 1 in the workers (the workers are the parallelism; IPOPT's
#: linear algebra spawning threads on top oversubscribes the cores).
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def default_workers() -> int:
    """Cores this process may use (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


#: How often a worker checks that the process that started it is still there (s).
PARENT_POLL_S = 1.0


def _watch_parent(parent_pid: int) -> None:
    """Worker initializer: end this worker when its parent is gone (killed without the chance to
    stop its pool, e.g. SIGKILL or a SIGTERM without handler), instead of running its queued
    fits on for nobody; a daemon thread compares ``os.getppid()`` every :data:`PARENT_POLL_S`."""
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="slipfit-parent-watch", daemon=True).start()


def terminate_pool(ex: ProcessPoolExecutor) -> None:
    """Stop a pool now (on interrupt): cancel queued tasks, end the worker processes we started."""
    procs = list(getattr(ex, "_processes", {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


class ProcessPool:
    """A pool of ``workers`` spawned processes kept for several :meth:`map` calls (e.g. rounds
    of a computation, so that each worker imports and builds its caches once).

    Use as a context manager: on a normal exit the workers are shut down; on an exception
    (an interrupt included) queued tasks are cancelled and the workers ended now.
    """

    def __init__(self, workers: int) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers = {workers!r} must be a whole number >= 1")
        self.workers = workers
        self._ex: ProcessPoolExecutor | None = None

    def __enter__(self) -> "ProcessPool":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._ex is None:
            return
        if exc_type is None:
            self._ex.shutdown(wait=True)
        else:
            terminate_pool(self._ex)
        self._ex = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._ex is None:
            self._ex = ProcessPoolExecutor(max_workers=self.workers, mp_context=get_context("spawn"),
                                           initializer=_watch_parent, initargs=(os.getpid(),))
        return self._ex

    def _submit(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Future]:
        ex = self._executor()
        # One BLAS/OpenMP thread per worker; spawned workers inherit the environment when they
        # start (at a submit), before they import CasADi; the parent's is restored.
        saved = {v: os.environ.get(v) for v in THREAD_VARS}
        os.environ.update({v: "1" for v in THREAD_VARS if saved[v] is None})
        try:
            return [ex.submit(fn, item) for item in items]
        finally:
            for v, val in saved.items():
                if val is None:
                    os.environ.pop(v, None)

    def start(self, fn: Callable[[Any], Any]) -> None:
        """Start every worker now with one call ``fn(None)`` each (e.g. importing its modules)
        while this process does something else; does not wait."""
        self._submit(fn, [None] * self.workers)

    def submit(self, fn: Callable[[Any], Any], item: Any) -> Future:
        """``fn(item)`` on a worker; its :class:`~concurrent.futures.Future` (``result()``
        raises what the task raised, or ``BrokenProcessPool`` when its worker was lost)."""
        return self._submit(fn, [item])[0]

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]
            ) -> Iterator[tuple[int, Any, BaseException | None]]:
        """``fn(item)`` for every item, in completion order, as ``(index, result, error)``
        (``error``: the exception when the task raised or its worker was lost)."""
        if not items:
            return
        futures = {f: k for k, f in enumerate(self._submit(fn, items))}
        for fut in as_completed(futures):
            try:
                yield futures[fut], fut.result(), None
            except Exception as exc:  # the task raised, worker lost, or an unpicklable result
                yield futures[fut], None, exc


def process_map(fn: Callable[[Any], Any], items: Sequence[Any], workers: int
                ) -> Iterator[tuple[int, Any, BaseException | None]]:
    """``fn(item)`` for every item on ``workers`` spawned processes, in completion order.

    Parameters
    ----------
    fn : callable
        A picklable (module-level) function of one item.
    items : sequence
        Picklable arguments.
    workers : int
        Processes (>= 1; at most ``len(items)`` are started).

    Yields
    ------
    (index, result, error)
        ``index`` into ``items``; ``result`` is None and ``error`` the exception when the task
        raised or its worker was lost (``BrokenProcessPool``).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r} must be a whole number >= 1")
    if not items:
        return
    with ProcessPool(min(workers, len(items))) as pool:
        yield from pool.map(fn, items)
