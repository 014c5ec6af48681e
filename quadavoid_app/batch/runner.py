"""Run a batch: in this process on every core, or on a Dask cluster.

Every run goes through :class:`~quadavoid_app.core.Fleet`, the same kernel
as a single run, so a batch of N runs gives exactly the metrics of N single
runs. In-process, the runs are cut into blocks; a pool of threads (one per
core) takes blocks from a queue and flies each as one fleet, in lockstep
(:mod:`~quadavoid_app.core.lockstep`: the vehicles of a block side by side
in packed instructions, with the same guidance and the same numbers). The kernel
releases the GIL, so the threads run on all cores at once, and since they
call the serial kernel there is no numba threading layer to share with the
live session or the API. Each block advances in slices of simulated time
and looks at the cancel event between slices, so cancelling stops within a
few tens of milliseconds.

With a scheduler address, blocks become Dask tasks on an existing
``distributed`` cluster (the workers need quadavoid installed); each worker
thread flies one block at a time with the same code.

A block that raises is flown again run by run: the run that fails is
recorded with its error, the others with their results.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor
from concurrent.futures import wait as wait_futures
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..avoidability import HORIZON as AVOID_HORIZON
from ..avoidability import avoidable, avoidable_at_rest
from ..core import Fleet, gain_bounds
from ..core.lockstep import LANES
from ..errors import InvalidInput
from ..oracle import Problem, plane_circle_arrays, solvabilities
from .spec import BatchPlan, RunSpec

if TYPE_CHECKING:
    from .aggregate import Aggregate

__all__ = [
    "ROW_METRICS",
    "BatchResult",
    "BlockTimes",
    "run_batch",
    "run_rows",
    "row_columns",
    "default_threads",
]

ROW_METRICS = ("outcome", "arrival_time", "min_clearance", "path_length", "end_time", "steps",
               "gains_ok", "solvable", "avoidable", "shortest_path", "path_ratio", "error")
"""Columns every row ends with, after its run, scenario, parameters and field."""

SLICE_STEPS = 2000
"""Physics steps a block advances between looks at the cancel event."""

ProgressFn = Callable[[int, int], None]
"""``progress(done, total)``: runs finished so far, of all runs."""
RowsFn = Callable[[list[dict[str, Any]]], None]
"""``on_rows(rows)``: the rows of one finished block, as soon as it finishes."""


def default_threads() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def row_columns(grid_keys: Sequence[str]) -> list[str]:
    """Column order of a batch's rows."""
    return ["run", "scenario", *grid_keys, "field_seed", "field_index", "obstacles", *ROW_METRICS]


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _row(run: RunSpec, metrics: dict[str, Any] | None, error: str | None) -> dict[str, Any]:
    sc = run.scenario
    row: dict[str, Any] = {"run": run.index, "scenario": run.base}
    row.update(run.params)
    row["field_seed"] = run.field_seed
    row["field_index"] = run.field_index
    row["obstacles"] = len(sc.obstacles)
    if metrics is None:
        row.update(outcome=None, arrival_time=None, min_clearance=None, path_length=None,
                   end_time=None, steps=0)
    else:
        row.update(
            outcome=metrics["outcome"],
            arrival_time=metrics["arrival_time"],
            min_clearance=_finite_or_none(metrics["min_clearance"]),
            path_length=metrics["path_length"],
            end_time=metrics["end_time"],
            steps=int(round(metrics["end_time"] / sc.sim.dt)),
        )
    row["gains_ok"] = gain_bounds(sc.controller, sc.vehicle).ok
    row.update(solvable=None, avoidable=None, shortest_path=None, path_ratio=None)
    row["error"] = error
    return row


class BlockTimes:
    """CPU time the blocks of a batch spent flying and in the oracle, summed over
    the threads (or Dask workers) that ran them, in [s]."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.flight = 0.0
        self.oracle = 0.0

    def add(self, flight: float, oracle: float) -> None:
        with self._lock:
            self.flight += flight
            self.oracle += oracle


def _add_oracle(runs: Sequence[RunSpec], rows: list[dict[str, Any]]) -> None:
    """Rows gain solvable, shortest_path [m] and path_ratio (flown / shortest); the
    oracle judges the block's distinct fields together, and only those of one vehicle
    where every obstacle is at rest (else the three stay None)."""
    keys: dict[tuple[Any, ...], int] = {}
    problems: list[Problem] = []
    judged: list[tuple[dict[str, Any], int]] = []
    still = [(run.scenario, row) for run, row in zip(runs, rows, strict=True)
             if not (run.scenario.vehicles or any(o.moving for o in run.scenario.obstacles))]
    for (sc, row), circles in zip(still, plane_circle_arrays([sc for sc, _ in still]),
                                  strict=True):
        k = keys.setdefault((sc.start[:2], sc.target[:2], circles.tobytes()), len(keys))
        if k == len(problems):
            problems.append((sc.start[:2], sc.target[:2], circles))
        judged.append((row, k))
    found = solvabilities(problems)
    for row, k in judged:
        shortest = found[k].shortest
        row["solvable"] = found[k].solvable
        row["shortest_path"] = shortest
        flown = row.get("path_length")
        row["path_ratio"] = (flown / shortest if shortest and flown is not None
                             and row.get("outcome") == "arrived" else None)


def _field_key(sc: Any) -> tuple[Any, ...]:
    """What the avoidability oracle's verdict depends on: a sweep over gains that leaves
    the field, the start and the limits alone asks it once."""
    c = sc.controller
    return (sc.start, sc.start_speed, sc.heading0, sc.obstacles, sc.vehicle.radius,
            c.max_speed, c.max_accel, min(AVOID_HORIZON, sc.sim.duration))


_avoidable_cache: dict[tuple[Any, ...], bool] = {}
_avoidable_lock = threading.Lock()


def add_avoidability(runs: Sequence[RunSpec], rows: list[dict[str, Any]]) -> None:
    """Rows gain ``avoidable`` (:mod:`quadavoid_app.avoidability`: some escape within the
    vehicle's speed and acceleration limits keeps clear of every obstacle, moving or at
    rest, up to its horizon or the run's duration if shorter), once per distinct field;
    rows of a failed run keep None."""
    todo = [(run.scenario, row) for run, row in zip(runs, rows, strict=True)
            if row.get("outcome") is not None and not run.scenario.vehicles]
    # fields at rest whose brake to rest keeps clear: the block's in one pass
    quick = avoidable_at_rest([sc for sc, _ in todo],
                              [min(AVOID_HORIZON, sc.sim.duration) for sc, _ in todo])
    for (sc, row), verdict in zip(todo, quick, strict=True):
        if verdict is not None:
            row["avoidable"] = verdict
            continue
        key = _field_key(sc)
        with _avoidable_lock:
            found = _avoidable_cache.get(key)
        if found is None:
            found = avoidable(sc, horizon=key[-1])
            with _avoidable_lock:
                if len(_avoidable_cache) >= 4096:
                    _avoidable_cache.clear()
                _avoidable_cache[key] = found
        row["avoidable"] = found


def _fly(runs: Sequence[RunSpec], cancel: threading.Event | None,
         lockstep: bool = True) -> list[dict[str, Any]] | None:
    """Fly ``runs`` as one fleet to their outcomes; None if cancelled first."""
    fleet = Fleet([r.scenario for r in runs], halt=True, log=False, lockstep=lockstep)
    n_total = max(r.scenario.sim.n_steps for r in runs) + 1
    flown = 0
    while flown < n_total:
        if cancel is not None and cancel.is_set():
            return None
        n = min(SLICE_STEPS, n_total - flown)
        fleet.advance(n)
        flown += n
        if all(fleet.scene_done(s) for s in range(len(runs))):
            break
    # a run of several vehicles is one scene, its row the scene's summary
    return [_row(r, fleet.scene_metrics(s), None) for s, r in enumerate(runs)]


def run_rows(runs: Sequence[RunSpec], cancel: threading.Event | None = None,
             lockstep: bool = True, oracle: bool = True,
             times: BlockTimes | None = None) -> list[dict[str, Any]] | None:
    """Rows of ``runs`` flown together; a failure is isolated to its run.

    With ``oracle``, each row gets the solvability oracle's columns (see
    :mod:`quadavoid_app.oracle`) and the avoidability oracle's (see
    :func:`add_avoidability`). Returns None when cancelled before the rows
    were complete. ``lockstep=False`` flies the vehicles one after another
    instead (the same rows, for comparison). ``times`` adds up the time spent
    flying and in the oracle.
    """
    # CPU time of this thread: what the work cost, whatever else the machine runs
    t0 = time.thread_time()
    rows = _run_rows(runs, cancel, lockstep)
    t1 = time.thread_time()
    if rows is not None and oracle:
        _add_oracle(runs, rows)
        add_avoidability(runs, rows)
    if times is not None:
        times.add(t1 - t0, time.thread_time() - t1)
    return rows


def _run_rows(runs: Sequence[RunSpec], cancel: threading.Event | None,
              lockstep: bool) -> list[dict[str, Any]] | None:
    if not runs:
        return []
    if cancel is not None and cancel.is_set():
        return None
    try:
        return _fly(runs, cancel, lockstep)
    except Exception:  # noqa: BLE001 - isolate the failing run below
        if len(runs) == 1:
            return [_row(runs[0], None, _error_text())]
    rows: list[dict[str, Any]] = []
    for run in runs:
        try:
            out = _fly([run], cancel, lockstep)
        except Exception:  # noqa: BLE001 - recorded in the row
            out = [_row(run, None, _error_text())]
        if out is None:
            return None
        rows.extend(out)
    return rows


def _error_text() -> str:
    exc = sys.exc_info()[1]
    return f"{type(exc).__name__}: {exc}" if exc is not None else "unknown error"


def _dask_task(runs: list[RunSpec], oracle: bool = True
               ) -> tuple[list[dict[str, Any]], float, float]:
    """What a Dask worker runs: one block, errors captured per run; with the
    block's flight and oracle times [s]."""
    times = BlockTimes()
    rows = run_rows(runs, None, oracle=oracle, times=times)
    assert rows is not None  # no cancel event on a worker
    return rows, times.flight, times.oracle


@dataclass(frozen=True)
class BatchResult:
    """The rows of a batch run, with how it went."""

    name: str
    """The batch's name."""
    rows: tuple[dict[str, Any], ...]
    """One row per finished run, in run order (see :func:`row_columns`)."""
    total: int
    """Runs in the batch."""
    grid_keys: tuple[str, ...]
    """The swept parameters."""
    cancelled: bool
    """True if it was cancelled before every run finished."""
    wall_time: float
    """Wall-clock time of the run in [s]."""
    flight_time: float = 0.0
    """CPU time the blocks spent flying, summed over threads or workers, in [s]."""
    oracle_time: float = 0.0
    """CPU time the blocks spent on the oracle's columns, summed likewise, in [s]."""

    @property
    def complete(self) -> bool:
        """Every run has its row."""
        return len(self.rows) == self.total

    @property
    def vehicle_steps(self) -> int:
        """Physics steps flown, summed over the runs."""
        return sum(int(r.get("steps") or 0) for r in self.rows)

    @property
    def columns(self) -> list[str]:
        """Column order of the rows."""
        return row_columns(self.grid_keys)

    def aggregate(self) -> Aggregate:
        """Counts, success rate and percentiles of the rows."""
        from .aggregate import aggregate

        return aggregate(self.rows)


def _blocks(runs: Sequence[RunSpec], size: int) -> list[list[RunSpec]]:
    return [list(runs[a:a + size]) for a in range(0, len(runs), size)]


def _auto_block(n_runs: int, workers: int) -> int:
    # at the end one worker may wait for another's last block: about four blocks per worker
    # keep that wait short; a block fills the lockstep lanes when there are runs enough,
    # and holds at most eight sets of lanes (a few tenths of a second)
    workers = max(1, workers)
    fill = min(LANES, math.ceil(n_runs / workers))
    return max(1, min(8 * LANES, max(fill, math.ceil(n_runs / (4 * workers)))))


def _run_local(runs: Sequence[RunSpec], threads: int, block: int | None, cancel: threading.Event,
               deliver: Callable[[list[dict[str, Any]]], None], lockstep: bool,
               oracle: bool = True, times: BlockTimes | None = None) -> None:
    size = block or _auto_block(len(runs), threads)
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="quadavoid-batch") as pool:
        pending = {pool.submit(run_rows, b, cancel, lockstep, oracle, times)
                   for b in _blocks(runs, size)}
        try:
            while pending:
                done, pending = wait_futures(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    rows = fut.result()
                    if rows is not None:
                        deliver(rows)
        except BaseException:
            cancel.set()  # Ctrl-C or a failing callback: the blocks in flight stop at their next slice
            raise
        finally:
            for fut in pending:
                fut.cancel()


def _connect(address: Any):
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - a declared dependency
        raise InvalidInput("scheduler", "needs dask[distributed] installed") from None
    if isinstance(address, Client):
        return address, False
    try:
        return Client(address, timeout=10, set_as_default=False), True
    except (OSError, TimeoutError) as exc:
        raise InvalidInput("scheduler", f"cannot reach the Dask scheduler at {address}: {exc}") from None


def _run_dask(runs: Sequence[RunSpec], address: Any, block: int | None, cancel: threading.Event,
              deliver: Callable[[list[dict[str, Any]]], None], oracle: bool = True,
              times: BlockTimes | None = None) -> None:
    client, owned = _connect(address)
    pending: set[Any] = set()
    try:
        workers = sum(client.nthreads().values()) or 1
        blocks = _blocks(runs, block or _auto_block(len(runs), workers))
        futures = client.map(_dask_task, blocks, oracle=oracle, pure=False)
        by_future = dict(zip(futures, blocks, strict=True))
        pending = set(futures)
        while pending:
            if cancel.is_set():
                client.cancel(list(pending))
                return
            done = [f for f in pending if f.done()]
            if not done:
                time.sleep(0.02)
                continue
            pending.difference_update(done)
            for fut in sorted(done, key=lambda f: by_future[f][0].index):
                try:
                    rows, flight, judged = fut.result()
                    if times is not None:
                        times.add(flight, judged)
                except Exception:  # noqa: BLE001 - a lost task or a worker that cannot import us
                    err = _error_text()
                    rows = [_row(r, None, err) for r in by_future[fut]]
                deliver(rows)
    except BaseException:
        cancel.set()
        if pending:
            client.cancel(list(pending))
        raise
    finally:
        if owned:
            client.close()


def run_batch(plan: BatchPlan | Sequence[RunSpec], *, scheduler: Any = None, threads: int | None = None,
              block: int | None = None, progress: ProgressFn | None = None,
              cancel: threading.Event | None = None, on_rows: RowsFn | None = None,
              skip: frozenset[int] | set[int] = frozenset(), name: str | None = None,
              grid_keys: Sequence[str] | None = None, lockstep: bool = True,
              oracle: bool | None = None) -> BatchResult:
    """Fly every run of ``plan`` and collect one row per run.

    Args:
        plan: The expanded batch (or a list of runs).
        scheduler: Address of a Dask scheduler (``tcp://host:8786``) or a
            ``distributed.Client``; None flies in this process.
        threads: Threads in this process (default: one per core).
        block: Runs per block (per Dask task); default about four blocks
            per worker thread, of at most 256 runs.
        progress: Called with (runs done, runs total) after each block, in
            the calling thread.
        cancel: Set it to stop: blocks in flight stop at their next slice,
            the rest never start; the rows finished so far are kept.
        on_rows: Called with each finished block's rows (to persist them).
        skip: Run indices not to fly (finished before a restart).
        name, grid_keys: For a plain list of runs.
        lockstep: Fly each block in lockstep (default); False flies its
            vehicles one after another, with the same rows (for benchmarks).
        oracle: Give each row the oracles' columns (solvable, avoidable,
            shortest_path, path_ratio); off, they are None (for sweeps that
            need only the flights). Default: the description's ``oracle``
            (true), or true for a list of runs.

    Raises:
        InvalidInput: the scheduler cannot be reached.
    """
    runs = list(plan.runs) if isinstance(plan, BatchPlan) else list(plan)
    name = plan.name if isinstance(plan, BatchPlan) else (name or "batch")
    keys = tuple(plan.grid_keys if isinstance(plan, BatchPlan) else (grid_keys or ()))
    if oracle is None:
        oracle = bool(plan.description.get("oracle", True)) if isinstance(plan, BatchPlan) else True
    times = BlockTimes()
    total = len(runs)
    todo = [r for r in runs if r.index not in skip]
    cancel = cancel or threading.Event()
    collected: list[dict[str, Any]] = []
    done = total - len(todo)
    t0 = time.perf_counter()

    def deliver(rows: list[dict[str, Any]]) -> None:
        nonlocal done
        collected.extend(rows)
        done += len(rows)
        if on_rows is not None:
            on_rows(rows)
        if progress is not None:
            progress(done, total)

    if progress is not None:
        progress(done, total)
    if todo:
        if scheduler is None:
            _run_local(todo, threads or default_threads(), block, cancel, deliver, lockstep, oracle,
                       times)
        else:
            _run_dask(todo, scheduler, block, cancel, deliver, oracle, times)
    collected.sort(key=lambda r: r["run"])
    return BatchResult(
        name=name, rows=tuple(collected), total=total, grid_keys=keys,
        cancelled=cancel.is_set() and len(collected) < len(todo), wall_time=time.perf_counter() - t0,
        flight_time=times.flight, oracle_time=times.oracle,
    )
