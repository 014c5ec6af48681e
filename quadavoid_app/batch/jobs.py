"""Batches as background jobs, kept in SQLite beside the stored runs.

:class:`JobManager` checks a batch description when it is submitted (sizes,
limits, bases, each swept value: a bad one is refused at once, naming the
field; see :func:`.spec.check`) and answers without building every run. A
background thread then expands the jobs one after another (validating every
run; a combination that is invalid fails the job with that error) and flies
them; every finished block of
rows is written to the database as it comes, so the progress is there to
read and a restart keeps what was finished. Two tables live in the server's
SQLite file, next to the run store's:

- ``batches``: one row per job: id, name, status, times, progress, the
  description with its bases inline (so it can be expanded again), the
  aggregate once finished, the error if it failed;
- ``batch_rows``: one row per finished run, its row as JSON.

Statuses: ``queued``, ``running``, ``done``, ``cancelled``, ``failed``, and
``interrupted`` for a job that was queued or running when the server
stopped; :meth:`JobManager.resume` flies the runs it is missing.
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import secrets
import sqlite3
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ..core import check_name
from ..errors import Busy, InvalidInput, NotFound, QuadavoidError
from ..priority import lower_this_thread
from ..store import Database
from .aggregate import aggregate
from .process import BatchProcess, BatchProcessEnded, CancelledBeforeFlight, load_kernel
from .runner import row_columns, run_batch
from .spec import API_LIMITS, NO_LIMITS, BatchFile, BatchLimits, check, parse_batch, plan_batch

__all__ = ["JobStatus", "JobManager", "TERMINAL", "DEFAULT_MAX_QUEUED"]

DEFAULT_MAX_QUEUED = 8
"""Batch jobs queued or flying at once, by default."""

log = logging.getLogger("quadavoid.batch")


class JobStatus:
    """The states of a job."""

    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    CANCELLED = "cancelled"
    FAILED = "failed"
    INTERRUPTED = "interrupted"


TERMINAL = frozenset({JobStatus.DONE, JobStatus.CANCELLED, JobStatus.FAILED, JobStatus.INTERRUPTED})
"""States in which a job has stopped and carries its aggregate and rows."""

_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS batches (
           seq INTEGER PRIMARY KEY AUTOINCREMENT,
           id TEXT NOT NULL UNIQUE,
           name TEXT NOT NULL,
           status TEXT NOT NULL,
           created REAL NOT NULL,
           started REAL,
           finished REAL,
           total INTEGER NOT NULL,
           done INTEGER NOT NULL DEFAULT 0,
           grid_keys TEXT NOT NULL,
           description TEXT NOT NULL,
           aggregate TEXT,
           error TEXT)""",
    """CREATE TABLE IF NOT EXISTS batch_rows (
           batch_id TEXT NOT NULL,
           run INTEGER NOT NULL,
           row TEXT NOT NULL,
           PRIMARY KEY (batch_id, run))""",
)


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _iso(t: float | None) -> str | None:
    if t is None:
        return None
    return datetime.fromtimestamp(t, tz=UTC).isoformat(timespec="seconds")


@dataclass
class _Job:
    id: str
    description: dict[str, Any]
    skip: frozenset[int]
    cancel: threading.Event
    stopped: threading.Event


def _setup(tx: sqlite3.Connection) -> None:
    for stmt in _SCHEMA:
        tx.execute(stmt)


class JobManager:
    """Batch jobs flown in a background thread, kept in a SQLite file.

    Every change of a job's status is one conditional update in one
    transaction (``... WHERE status = <the status it leaves>``), so two
    requests racing on a job cannot both win and a job is always finished,
    cancellable or resumable: ``queued`` and ``running`` jobs can be
    cancelled (a queued one at once), ``interrupted`` and ``cancelled`` ones
    resumed.

    Args:
        db_path: The SQLite file (the server's, shared with the run store).
        scenario_dir: Where base scenario names are looked up.
        scheduler: Dask scheduler address for the jobs (server configuration,
            never from a request); None flies them in this process.
        limits: Size limits per submitted batch.
        threads: Threads per job in-process (default: one per core).
        capacity: Finished jobs kept; older ones are dropped on submit.
        max_queued: Most jobs waiting or flying at once; one more is refused
            with :class:`~quadavoid_app.errors.Busy`.
        process: Fly the jobs in a process of their own (:class:`~.process.BatchProcess`,
            started by :meth:`warm` or the first job, ended by :meth:`close`) rather than in
            threads of this one: what a server does, so that the jobs' Python work does not
            hold its request threads' GIL.
    """

    def __init__(self, db_path: str | os.PathLike[str], *, scenario_dir: str | os.PathLike[str] | None = None,
                 scheduler: str | None = None, limits: BatchLimits = API_LIMITS,
                 threads: int | None = None, capacity: int = 50,
                 max_queued: int = DEFAULT_MAX_QUEUED, process: bool = False) -> None:
        if max_queued < 1:
            raise ValueError("max_queued must be at least 1")
        self.db_path = Path(db_path)
        self.scenario_dir = Path(scenario_dir) if scenario_dir is not None else None
        self.scheduler = scheduler
        self.limits = limits
        self.threads = threads
        self.capacity = capacity
        self.max_queued = max_queued
        self._db = Database(self.db_path, what="job store", setup=_setup)
        self._jobs: dict[str, _Job] = {}
        self._jobs_lock = threading.Lock()
        self._queue: queue.Queue[_Job | None] = queue.Queue()
        self._closing = False
        self._process = BatchProcess(threads=threads, scheduler=scheduler) if process else None
        self.interrupted_at_start: tuple[str, ...] = tuple(self._mark_interrupted())
        """Jobs found queued or running at the start (the previous server ended meanwhile)."""
        self._thread = threading.Thread(target=self._work, name="quadavoid-batch-jobs", daemon=True)
        self._thread.start()

    # --- database ------------------------------------------------------------------

    def _mark_interrupted(self) -> list[str]:
        ids = [r[0] for r in self._db.read("SELECT id FROM batches WHERE status IN (?, ?)",
                                           (JobStatus.QUEUED, JobStatus.RUNNING))]
        for job_id in ids:
            self._finish(job_id, JobStatus.INTERRUPTED, None, (JobStatus.QUEUED, JobStatus.RUNNING))
        if ids:
            log.warning("marked %d unfinished batch job(s) interrupted (resumable): %s", len(ids),
                        ", ".join(ids))
        return ids

    def _rows(self, job_id: str, offset: int = 0, limit: int | None = None) -> list[dict[str, Any]]:
        sql = "SELECT row FROM batch_rows WHERE batch_id = ? ORDER BY run LIMIT ? OFFSET ?"
        rows = self._db.read(sql, (job_id, -1 if limit is None else int(limit), int(offset)))
        return [json.loads(r[0]) for r in rows]

    def _done_runs(self, job_id: str) -> frozenset[int]:
        return frozenset(r[0] for r in self._db.read("SELECT run FROM batch_rows WHERE batch_id = ?",
                                                     (job_id,)))

    def _persist(self, job_id: str, rows: list[dict[str, Any]]) -> None:
        data = [(job_id, int(r["run"]), json.dumps({k: _clean(v) for k, v in r.items()}, allow_nan=False))
                for r in rows]
        with self._db.write() as tx:
            tx.executemany("INSERT OR REPLACE INTO batch_rows (batch_id, run, row) VALUES (?, ?, ?)", data)
            tx.execute("UPDATE batches SET done = (SELECT COUNT(*) FROM batch_rows WHERE batch_id = ?)"
                       " WHERE id = ?", (job_id, job_id))

    def _move(self, job_id: str, to: str, leaving: tuple[str, ...], sets: str = "",
              args: tuple[Any, ...] = ()) -> bool:
        """Set the status of a job that is in one of ``leaving``; False if it was not."""
        marks = ", ".join("?" * len(leaving))
        with self._db.write() as tx:
            cur = tx.execute(f"UPDATE batches SET status = ?{sets} WHERE id = ? AND status IN ({marks})",
                             (to, *args, job_id, *leaving))
        return cur.rowcount == 1

    def _finish(self, job_id: str, status: str, error: str | None, leaving: tuple[str, ...]) -> bool:
        """Stop a job that is in one of ``leaving``, with its aggregate; False if it was not."""
        agg = json.dumps(aggregate(self._rows(job_id)).to_dict(), allow_nan=False)
        return self._move(job_id, status, leaving,
                          ", finished = ?, error = ?, aggregate = ?,"
                          " done = (SELECT COUNT(*) FROM batch_rows WHERE batch_id = batches.id)",
                          (time.time(), error, agg))

    def _prune(self, tx: sqlite3.Connection) -> None:
        old = [r[0] for r in tx.execute(
            "SELECT id FROM batches WHERE status IN (?, ?, ?, ?) ORDER BY seq DESC LIMIT -1 OFFSET ?",
            (*sorted(TERMINAL), self.capacity)).fetchall()]
        for job_id in old:
            tx.execute("DELETE FROM batch_rows WHERE batch_id = ?", (job_id,))
            tx.execute("DELETE FROM batches WHERE id = ?", (job_id,))

    def _check_room(self, tx: sqlite3.Connection) -> None:
        waiting = tx.execute("SELECT COUNT(*) FROM batches WHERE status IN (?, ?)",
                             (JobStatus.QUEUED, JobStatus.RUNNING)).fetchone()[0]
        if waiting >= self.max_queued:
            raise Busy(f"{waiting} batch jobs are queued or running, the most this server takes; "
                       "cancel one or try again when one has finished", retry_after=10)

    # --- the worker thread ---------------------------------------------------------

    def _work(self) -> None:
        if self._process is None:  # flown here: this thread and the ones it starts yield the CPU
            lower_this_thread()
        while True:
            job = self._queue.get()
            if job is None:
                return
            try:
                self._fly(job)
            except Exception as exc:  # noqa: BLE001 - never let the worker die, nor the job hang
                log.exception("batch job %s crashed", job.id)
                self._stop_crashed(job.id, f"{type(exc).__name__}: {exc}")
            finally:
                job.stopped.set()
                with self._jobs_lock:
                    if self._jobs.get(job.id) is job:
                        del self._jobs[job.id]

    def _stop_crashed(self, job_id: str, error: str) -> None:
        for _ in range(3):  # the database may be what failed: try a little longer
            try:
                # no aggregate: computing it may be what failed
                self._move(job_id, JobStatus.FAILED, (JobStatus.QUEUED, JobStatus.RUNNING),
                           ", finished = ?, error = ?", (time.time(), error))
                return
            except Exception:  # noqa: BLE001
                time.sleep(0.5)
        log.error("batch job %s could not be marked failed; it shows as interrupted after a restart",
                  job_id)

    def _fly(self, job: _Job) -> None:
        if job.cancel.is_set():
            return  # cancelled while queued: cancel() has recorded it
        if not self._move(job.id, JobStatus.RUNNING, (JobStatus.QUEUED,),
                          ", started = COALESCE(started, ?)", (time.time(),)):
            return  # cancelled (or deleted) meanwhile
        error: str | None = None
        status = JobStatus.DONE
        try:
            flown, total = self._fly_runs(job)
            if flown + len(job.skip) < total:
                status = JobStatus.INTERRUPTED if self._closing else JobStatus.CANCELLED
        except CancelledBeforeFlight:  # while the batch process loaded its kernel: nothing flew
            status = JobStatus.INTERRUPTED if self._closing else JobStatus.CANCELLED
        except BatchProcessEnded as exc:  # killed, say: what it finished is kept, the rest resumable
            log.warning("batch job %s: %s; marked interrupted (resumable)", job.id, exc)
            status = JobStatus.INTERRUPTED
        except QuadavoidError as exc:
            status, error = JobStatus.FAILED, str(exc)
        except Exception as exc:  # noqa: BLE001 - recorded on the job
            log.exception("batch job %s failed", job.id)
            status, error = JobStatus.FAILED, f"{type(exc).__name__}: {exc}"
        self._finish(job.id, status, error, (JobStatus.RUNNING,))

    def _fly_runs(self, job: _Job) -> tuple[int, int]:
        """Fly the job's runs but those it has; (runs flown now, runs of the whole job)."""
        def persist(rows: list[dict[str, Any]]) -> None:
            self._persist(job.id, rows)

        if self._process is not None:
            return self._process.fly(job.description, scenario_dir=self.scenario_dir, skip=job.skip,
                                     cancel=job.cancel, on_rows=persist)
        # submit() checked sizes, bases and each swept value; this validates every run
        plan = plan_batch(job.description, scenario_dir=self.scenario_dir, allow_paths=False,
                          limits=NO_LIMITS)
        result = run_batch(plan, scheduler=self.scheduler, threads=self.threads,
                           cancel=job.cancel, skip=job.skip, on_rows=persist)
        return len(result.rows), result.total

    def warm(self) -> None:
        """Start the jobs' process now and load the compiled kernel in it (with ``process``);
        else load it in this process. Returns once loaded."""
        if self._process is not None:
            self._process.warm()
            return
        load_kernel()

    @property
    def process_pid(self) -> int | None:
        """The jobs' process id, while it runs (with ``process``)."""
        return self._process.pid if self._process is not None else None

    # --- commands ------------------------------------------------------------------

    def submit(self, description: Any) -> dict[str, Any]:
        """Validate and queue a batch; returns the job as :meth:`get` does (without rows).

        Raises:
            InvalidInput: the description is malformed, over a limit, or makes
                an invalid scenario (the message names the field).
            NotFound: a base scenario does not exist.
            Busy: ``max_queued`` jobs are already queued or running.
        """
        if self._closing:
            raise QuadavoidError("the job manager is shutting down")
        if isinstance(description, BatchFile):
            batch = description
            check_name(batch.name, "name")
        else:
            if len(json.dumps(description)) > self.limits.max_description_bytes:
                raise InvalidInput("", f"the batch description is larger than "
                                   f"{self.limits.max_description_bytes} bytes")
            batch = parse_batch(description)
        found = check(batch, scenario_dir=self.scenario_dir, allow_paths=False, limits=self.limits)
        job_id = secrets.token_hex(6)
        with self._db.write() as tx:
            self._check_room(tx)
            tx.execute(
                "INSERT INTO batches (id, name, status, created, total, done, grid_keys, description)"
                " VALUES (?, ?, ?, ?, ?, 0, ?, ?)",
                (job_id, found.name, JobStatus.QUEUED, time.time(), found.total,
                 json.dumps(list(found.grid_keys)), json.dumps(found.description)),
            )
            self._prune(tx)
        self._enqueue(job_id, found.description, frozenset())
        return self.get(job_id, rows=False)

    def _enqueue(self, job_id: str, description: dict[str, Any], skip: frozenset[int]) -> None:
        job = _Job(job_id, description, skip, threading.Event(), threading.Event())
        with self._jobs_lock:
            self._jobs[job_id] = job
        self._queue.put(job)

    def cancel(self, job_id: str, *, wait: float = 5.0) -> dict[str, Any]:
        """Stop a job (queued: at once; running: within a slice of flight, waited for up to ``wait`` s).

        The rows finished so far are kept. Cancelling a stopped job changes nothing.
        """
        status = self._status(job_id)
        with self._jobs_lock:
            job = self._jobs.get(job_id)
        if job is not None:
            job.cancel.set()
        if status == JobStatus.QUEUED and self._finish(job_id, JobStatus.CANCELLED, None,
                                                       (JobStatus.QUEUED,)):
            return self.get(job_id, rows=False)
        if job is not None:
            job.stopped.wait(wait)
        elif self._status(job_id) in (JobStatus.QUEUED, JobStatus.RUNNING):
            # no worker holds it (it cannot happen, but must not leave a job stuck)
            self._finish(job_id, JobStatus.CANCELLED, None, (JobStatus.QUEUED, JobStatus.RUNNING))
        return self.get(job_id, rows=False)

    def resume(self, job_id: str) -> dict[str, Any]:
        """Queue an interrupted or cancelled job again; it flies only the runs it is missing.

        Raises:
            InvalidInput: the job is not interrupted or cancelled.
            Busy: ``max_queued`` jobs are already queued or running.
        """
        resumable = (JobStatus.INTERRUPTED, JobStatus.CANCELLED)
        with self._db.write() as tx:
            row = tx.execute("SELECT status, description FROM batches WHERE id = ?", (job_id,)).fetchone()
            if row is None:
                raise NotFound("batch", job_id)
            status = str(row[0])
            if status not in resumable:
                raise InvalidInput("status", f"is {status}; only an interrupted or cancelled job can be "
                                   "resumed")
            self._check_room(tx)
            tx.execute("UPDATE batches SET status = ?, finished = NULL, aggregate = NULL, error = NULL"
                       " WHERE id = ?", (JobStatus.QUEUED, job_id))
        self._enqueue(job_id, json.loads(row[1]), self._done_runs(job_id))
        return self.get(job_id, rows=False)

    def delete(self, job_id: str) -> None:
        """Cancel a job if it flies, then forget it and its rows."""
        self.cancel(job_id)
        with self._db.write() as tx:
            tx.execute("DELETE FROM batch_rows WHERE batch_id = ?", (job_id,))
            tx.execute("DELETE FROM batches WHERE id = ?", (job_id,))

    # --- reading -------------------------------------------------------------------

    def _status(self, job_id: str) -> str:
        row = self._db.read_one("SELECT status FROM batches WHERE id = ?", (job_id,))
        if row is None:
            raise NotFound("batch", job_id)
        return str(row[0])

    def get(self, job_id: str, *, rows: bool = True, offset: int = 0,
            limit: int | None = None) -> dict[str, Any]:
        """A job's state; once stopped, its aggregate and (``rows``) its rows from ``offset``."""
        r = self._db.read_one(
            "SELECT id, name, status, created, started, finished, total, done, grid_keys, aggregate, error"
            " FROM batches WHERE id = ?", (job_id,))
        if r is None:
            raise NotFound("batch", job_id)
        grid_keys = json.loads(r[8])
        total, done = int(r[6]), int(r[7])
        out: dict[str, Any] = {
            "id": r[0], "name": r[1], "status": r[2],
            "created": _iso(r[3]), "started": _iso(r[4]), "finished": _iso(r[5]),
            "progress": {"done": done, "total": total, "fraction": done / total if total else 1.0},
            "grid_keys": grid_keys, "columns": row_columns(grid_keys),
            "aggregate": json.loads(r[9]) if r[9] else None,
            "error": r[10],
        }
        if rows and r[2] in TERMINAL:
            out["rows"] = self._rows(job_id, offset, limit)
            out["rows_offset"] = int(offset)
        return out

    def rows(self, job_id: str) -> list[dict[str, Any]]:
        """Every finished row of a job, in run order."""
        self._status(job_id)
        return self._rows(job_id)

    def recent(self, limit: int = 50) -> list[dict[str, Any]]:
        """The most recent jobs, newest first, without rows."""
        ids = [r[0] for r in self._db.read("SELECT id FROM batches ORDER BY seq DESC LIMIT ?",
                                           (max(0, int(limit)),))]
        out = []
        for i in ids:
            try:
                out.append(self.get(i, rows=False))
            except NotFound:  # deleted meanwhile
                pass
        return out

    # --- life ----------------------------------------------------------------------

    def close(self, timeout: float = 10.0) -> None:
        """Stop the worker: the running job is interrupted (its rows kept), queued ones too."""
        if self._closing:
            return
        self._closing = True
        with self._jobs_lock:
            flying = list(self._jobs.values())
        for job in flying:
            job.cancel.set()
        self._queue.put(None)
        self._thread.join(timeout)
        if self._process is not None:
            self._process.close()
        # jobs still queued never started: interrupted, so that resume() can fly them later
        self._mark_interrupted()
        self._db.close()

    def __enter__(self) -> JobManager:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
