"""Headless work in worker processes, away from the live session's process.

The live session, the viewer's drawing thread, viser's sending loop and the
API's handlers share one process, and so one GIL. A headless run's kernel
releases the GIL, but turning a trajectory into CSV or JSON is pure Python
(about 12 ms of GIL for a 1000-sample run): at a dozen downloads a second
that kept the viewer's drawing thread and viser's loop waiting for the GIL,
and the 3D view fell from 60 to under 15 pose updates a second. So headless
runs and the bodies of trajectory downloads are computed in a few worker
processes started with ``spawn`` (never a fork of this threaded process), at
a lower OS priority (:func:`~quadavoid_app.priority.lower_this_thread` in
each worker), so that on a machine with few cores the live session wins the
CPU too. Only what they produce crosses back, pickled: a run result (numpy
arrays) or a finished download body.

A worker that dies (killed, out of memory) breaks a
:class:`~concurrent.futures.ProcessPoolExecutor` for good; :class:`WorkerPool`
then starts a new one and gives the work one more try, so the server keeps
answering.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Literal, TypeVar

from ..core import RunResult, Scenario, SceneResult, Trajectory, simulate, simulate_scene
from ..export import (
    Flight,
    flights_csv,
    flights_json,
    flights_parquet,
    scene_json,
    trajectory_csv,
    trajectory_json,
    trajectory_parquet,
)
from ..priority import end_with_parent, lower_this_thread

__all__ = ["WorkerPool", "shared_pool", "render_trajectory", "simulate_scenario", "worker_info"]

T = TypeVar("T")

# How long closing the pool waits for the workers to end on SIGTERM before it kills them [s].
CLOSE_GRACE_S = 2.0


def _start_worker() -> None:
    # a worker started while the API's process stops inherits its ignored SIGTERM (dispositions
    # survive exec): terminate() must still end it
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    lower_this_thread()  # the worker's main thread computes every task: the live session comes first
    end_with_parent()


class WorkerPool:
    """Up to ``workers`` worker processes, started when first needed.

    Args:
        workers: Processes computing at once; more work waits its turn.
    """

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError("workers must be at least 1")
        self.workers = workers
        self._lock = threading.Lock()
        self._executor: ProcessPoolExecutor | None = None
        self._closed = False

    def _current(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._closed:
                raise RuntimeError("the worker pool is closed")
            if self._executor is None:
                self._executor = ProcessPoolExecutor(
                    self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_start_worker)
            return self._executor

    def _replace(self, broken: ProcessPoolExecutor) -> None:
        with self._lock:
            if self._executor is broken:
                self._executor = None
        broken.shutdown(wait=False, cancel_futures=True)

    def call(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` in a worker process (a module-level function and picklable arguments)."""
        for attempt in (1, 2):
            executor = self._current()
            try:
                return executor.submit(fn, *args).result()
            except BrokenProcessPool:
                self._replace(executor)
                if attempt == 2:
                    raise
        raise AssertionError("unreachable")  # pragma: no cover

    def warm(self) -> list[Future[None]]:
        """Start every worker now and load the compiled kernel in each (in the background),
        so that the first requests do not wait for it; returns the loads' futures."""
        executor = self._current()
        return [executor.submit(_warm) for _ in range(self.workers)]

    def pids(self) -> list[int]:
        """Process ids of the workers running now."""
        with self._lock:
            executor = self._executor
        return sorted((getattr(executor, "_processes", None) or {}).keys()) if executor is not None else []

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Stop the workers now; work still in flight is dropped (its callers get an error).

        Called once nothing waits for them (the server has stopped answering):
        waiting for a worker still loading the compiled kernel, or still flying
        a run whose request was cut off, held the stop for seconds.
        """
        with self._lock:
            self._closed = True
            executor, self._executor = self._executor, None
        if executor is None:
            return
        processes = list((getattr(executor, "_processes", None) or {}).values())
        _terminate_workers(executor)
        executor.shutdown(wait=False, cancel_futures=True)
        # a worker still starting up (the API's process stopping had SIGTERM ignored when it was
        # spawned, and the worker resets it only once started) is killed after a short grace:
        # stopping waited for such workers to load the kernel, past 20 s in CI
        deadline = time.monotonic() + CLOSE_GRACE_S
        for process in processes:
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join()


def _terminate_workers(executor: ProcessPoolExecutor) -> None:
    terminate = getattr(executor, "terminate_workers", None)  # Python 3.14
    if terminate is not None:
        terminate()
        return
    for process in list((getattr(executor, "_processes", None) or {}).values()):
        process.terminate()


_shared: dict[int, WorkerPool] = {}
_shared_lock = threading.Lock()


def shared_pool(workers: int) -> WorkerPool:
    """This process's pool of ``workers`` workers (one per size, stopped at exit), so that every
    app built in one process (tests build many) shares the same few workers."""
    with _shared_lock:
        pool = _shared.get(workers)
        if pool is None or pool.closed:
            pool = _shared[workers] = WorkerPool(workers)
        return pool


@atexit.register
def _close_shared() -> None:
    with _shared_lock:
        pools = list(_shared.values())
        _shared.clear()
    for pool in pools:
        pool.close()


# --- what the workers compute (module-level, so that they pickle by name) ---------------


def simulate_scenario(sc: Scenario) -> RunResult:
    """One headless run."""
    return simulate(sc)


def simulate_scene_of(sc: Scenario) -> SceneResult:
    """One headless run of a scene of several vehicles."""
    return simulate_scene(sc)


def render_trajectory(traj: Trajectory | list[Flight], fmt: Literal["csv", "json", "parquet"],
                      extra: dict[str, Any] | None = None) -> bytes:
    """The body of a trajectory download: CSV text, a Parquet file of the same columns, or
    the JSON of ``TrajectoryPublic`` with ``extra`` fields added (written as
    :class:`fastapi.responses.JSONResponse` writes it). ``traj`` is one run's trajectory, or
    the live session's vehicles, each labelled by its law (:func:`~quadavoid_app.export.flights_csv`)."""
    if fmt == "csv":
        text = trajectory_csv(traj) if isinstance(traj, Trajectory) else flights_csv(traj)
        return text.encode("utf-8")
    if fmt == "parquet":
        return trajectory_parquet(traj) if isinstance(traj, Trajectory) else flights_parquet(traj)
    from fastapi.responses import JSONResponse

    if isinstance(traj, Trajectory):
        body = trajectory_json(traj)
    elif traj and traj[0][2].vehicle:  # the vehicles of a scene, not a vehicle and its ghost
        body = scene_json(traj)
    else:
        body = flights_json(traj)
    if extra:
        body.update(extra)
    return bytes(JSONResponse(body).body)


def worker_info() -> dict[str, int]:
    """Where a task runs: the process id and its scheduling priority (nice value)."""
    return {"pid": os.getpid(), "nice": os.getpriority(os.PRIO_PROCESS, 0)}


def _warm() -> None:
    from ..scenario_io import load_named_scenario

    simulate(load_named_scenario("paper-single-left"))  # the first call loads the compiled kernel
