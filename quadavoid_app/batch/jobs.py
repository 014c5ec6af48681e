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
from ..errors import InvalidInput, NotFound, QuadavoidError
from .aggregate import aggregate
from .runner import row_columns, run_batch
from .spec import API_LIMITS, BatchFile, BatchLimits, check, parse_batch, plan_batch

__all__ = ["JobStatus", "JobManager", "TERMINAL"]

log = logging.getLogger("quadavoid.batch")


class JobStatus:
    """The states of a job."""

    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    CANCELLED = "cancelled"
    FAILED = "failed"
    INTERRUPTED = "interrupted"


_NO_LIMITS = BatchLimits(max_runs=10**12, max_vehicle_steps=10**18, max_bases=10**6, max_grid_axes=10**3,
                         max_grid_values=10**9, max_fields=10**9, max_description_bytes=10**12)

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


class JobManager:
    """Batch jobs flown in a background thread, kept in a SQLite file.

    Args:
        db_path: The SQLite file (the server's, shared with the run store).
        scenario_dir: Where base scenario names are looked up.
        scheduler: Dask scheduler address for the jobs (server configuration,
            never from a request); None flies them in this process.
        limits: Size limits per submitted batch.
        threads: Threads per job in-process (default: one per core).
        capacity: Finished jobs kept; older ones are dropped on submit.
    """

    def __init__(self, db_path: str | os.PathLike[str], *, scenario_dir: str | os.PathLike[str] | None = None,
                 scheduler: str | None = None, limits: BatchLimits = API_LIMITS,
                 threads: int | None = None, capacity: int = 50) -> None:
        self.db_path = Path(db_path)
        self.scenario_dir = Path(scenario_dir) if scenario_dir is not None else None
        self.scheduler = scheduler
        self.limits = limits
        self.threads = threads
        self.capacity = capacity
        self._lock = threading.Lock()
        self.db_path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._db = sqlite3.connect(self.db_path, timeout=10.0, isolation_level=None,
                                       check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA busy_timeout=10000")
            for stmt in _SCHEMA:
                self._db.execute(stmt)
        except sqlite3.DatabaseError as exc:
            raise QuadavoidError(f"{self.db_path}: not a usable job store ({exc})") from None
        self._jobs: dict[str, _Job] = {}
        self._queue: queue.Queue[_Job | None] = queue.Queue()
        self._closing = False
        self._mark_interrupted()
        self._thread = threading.Thread(target=self._work, name="quadavoid-batch-jobs", daemon=True)
        self._thread.start()

    # --- database ------------------------------------------------------------------

    def _exec(self, sql: str, args: tuple[Any, ...] = ()) -> sqlite3.Cursor:
        with self._lock:
            return self._db.execute(sql, args)

    def _mark_interrupted(self) -> None:
        ids = [r[0] for r in self._exec("SELECT id FROM batches WHERE status IN (?, ?)",
                                        (JobStatus.QUEUED, JobStatus.RUNNING)).fetchall()]
        for job_id in ids:
            self._finish(job_id, JobStatus.INTERRUPTED, None)
        if ids:
            log.info("marked %d unfinished batch job(s) interrupted", len(ids))

    def _rows(self, job_id: str, offset: int = 0, limit: int | None = None) -> list[dict[str, Any]]:
        sql = "SELECT row FROM batch_rows WHERE batch_id = ? ORDER BY run LIMIT ? OFFSET ?"
        rows = self._exec(sql, (job_id, -1 if limit is None else int(limit), int(offset))).fetchall()
        return [json.loads(r[0]) for r in rows]

    def _done_runs(self, job_id: str) -> frozenset[int]:
        return frozenset(r[0] for r in self._exec(
            "SELECT run FROM batch_rows WHERE batch_id = ?", (job_id,)).fetchall())

    def _persist(self, job_id: str, rows: list[dict[str, Any]]) -> None:
        data = [(job_id, int(r["run"]), json.dumps({k: _clean(v) for k, v in r.items()}, allow_nan=False))
                for r in rows]
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany(
                    "INSERT OR REPLACE INTO batch_rows (batch_id, run, row) VALUES (?, ?, ?)", data)
                self._db.execute(
                    "UPDATE batches SET done = (SELECT COUNT(*) FROM batch_rows WHERE batch_id = ?)"
                    " WHERE id = ?", (job_id, job_id))
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise

    def _finish(self, job_id: str, status: str, error: str | None) -> None:
        agg = aggregate(self._rows(job_id)).to_dict()
        self._exec(
            "UPDATE batches SET status = ?, finished = ?, error = ?, aggregate = ?,"
            " done = (SELECT COUNT(*) FROM batch_rows WHERE batch_id = ?) WHERE id = ?",
            (status, time.time(), error, json.dumps(agg, allow_nan=False), job_id, job_id),
        )

    def _prune(self) -> None:
        old = [r[0] for r in self._exec(
            "SELECT id FROM batches WHERE status IN (?, ?, ?, ?) ORDER BY seq DESC LIMIT -1 OFFSET ?",
            (*sorted(TERMINAL), self.capacity)).fetchall()]
        for job_id in old:
            self._exec("DELETE FROM batch_rows WHERE batch_id = ?", (job_id,))
            self._exec("DELETE FROM batches WHERE id = ?", (job_id,))

    # --- the worker thread ---------------------------------------------------------

    def _work(self) -> None:
        while True:
            job = self._queue.get()
            if job is None:
                return
            try:
                self._fly(job)
            except Exception:  # noqa: BLE001 - never let the worker die
                log.exception("batch job %s crashed", job.id)
            finally:
                job.stopped.set()
                self._jobs.pop(job.id, None)

    def _fly(self, job: _Job) -> None:
        if job.cancel.is_set():
            return  # cancelled while queued: cancel() has recorded it
        self._exec("UPDATE batches SET status = ?, started = COALESCE(started, ?) WHERE id = ?",
                   (JobStatus.RUNNING, time.time(), job.id))
        error: str | None = None
        status = JobStatus.DONE
        try:
            # submit() checked sizes, bases and each swept value; this validates every run
            plan = plan_batch(job.description, scenario_dir=self.scenario_dir, allow_paths=False,
                              limits=_NO_LIMITS)
            result = run_batch(plan, scheduler=self.scheduler, threads=self.threads,
                               cancel=job.cancel, skip=job.skip,
                               on_rows=lambda rows: self._persist(job.id, rows))
            if len(result.rows) + len(job.skip) < result.total:
                status = JobStatus.INTERRUPTED if self._closing else JobStatus.CANCELLED
        except QuadavoidError as exc:
            status, error = JobStatus.FAILED, str(exc)
        except Exception as exc:  # noqa: BLE001 - recorded on the job
            log.exception("batch job %s failed", job.id)
            status, error = JobStatus.FAILED, f"{type(exc).__name__}: {exc}"
        self._finish(job.id, status, error)

    # --- commands ------------------------------------------------------------------

    def submit(self, description: Any) -> dict[str, Any]:
        """Validate and queue a batch; returns the job as :meth:`get` does (without rows).

        Raises:
            InvalidInput: the description is malformed, over a limit, or makes
                an invalid scenario (the message names the field).
            NotFound: a base scenario does not exist.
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
        self._exec(
            "INSERT INTO batches (id, name, status, created, total, done, grid_keys, description)"
            " VALUES (?, ?, ?, ?, ?, 0, ?, ?)",
            (job_id, found.name, JobStatus.QUEUED, time.time(), found.total,
             json.dumps(list(found.grid_keys)), json.dumps(found.description)),
        )
        self._enqueue(job_id, found.description, frozenset())
        self._prune()
        return self.get(job_id, rows=False)

    def _enqueue(self, job_id: str, description: dict[str, Any], skip: frozenset[int]) -> None:
        job = _Job(job_id, description, skip, threading.Event(), threading.Event())
        self._jobs[job_id] = job
        self._queue.put(job)

    def cancel(self, job_id: str, *, wait: float = 5.0) -> dict[str, Any]:
        """Stop a job (queued: at once; running: within a slice of flight, waited for up to ``wait`` s).

        The rows finished so far are kept. Cancelling a stopped job changes nothing.
        """
        self._status(job_id)
        job = self._jobs.get(job_id)
        if job is not None:
            job.cancel.set()
            status = self._status(job_id)
            if status == JobStatus.QUEUED:
                self._finish(job_id, JobStatus.CANCELLED, None)
            else:
                job.stopped.wait(wait)
        return self.get(job_id, rows=False)

    def resume(self, job_id: str) -> dict[str, Any]:
        """Queue an interrupted or cancelled job again; it flies only the runs it is missing."""
        status = self._status(job_id)
        if status not in (JobStatus.INTERRUPTED, JobStatus.CANCELLED):
            raise InvalidInput("status", f"is {status}; only an interrupted or cancelled job can be resumed")
        desc = json.loads(self._exec("SELECT description FROM batches WHERE id = ?", (job_id,)).fetchone()[0])
        self._exec("UPDATE batches SET status = ?, finished = NULL, aggregate = NULL, error = NULL"
                   " WHERE id = ?", (JobStatus.QUEUED, job_id))
        self._enqueue(job_id, desc, self._done_runs(job_id))
        return self.get(job_id, rows=False)

    def delete(self, job_id: str) -> None:
        """Cancel a job if it flies, then forget it and its rows."""
        self.cancel(job_id)
        self._exec("DELETE FROM batch_rows WHERE batch_id = ?", (job_id,))
        self._exec("DELETE FROM batches WHERE id = ?", (job_id,))

    # --- reading -------------------------------------------------------------------

    def _status(self, job_id: str) -> str:
        row = self._exec("SELECT status FROM batches WHERE id = ?", (job_id,)).fetchone()
        if row is None:
            raise NotFound("batch", job_id)
        return str(row[0])

    def get(self, job_id: str, *, rows: bool = True, offset: int = 0,
            limit: int | None = None) -> dict[str, Any]:
        """A job's state; once stopped, its aggregate and (``rows``) its rows from ``offset``."""
        r = self._exec(
            "SELECT id, name, status, created, started, finished, total, done, grid_keys, aggregate, error"
            " FROM batches WHERE id = ?", (job_id,)).fetchone()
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
        ids = [r[0] for r in self._exec("SELECT id FROM batches ORDER BY seq DESC LIMIT ?",
                                        (max(0, int(limit)),)).fetchall()]
        return [self.get(i, rows=False) for i in ids]

    # --- life ----------------------------------------------------------------------

    def close(self, timeout: float = 10.0) -> None:
        """Stop the worker: the running job is interrupted (its rows kept), queued ones too."""
        if self._closing:
            return
        self._closing = True
        for job in list(self._jobs.values()):
            job.cancel.set()
        self._queue.put(None)
        self._thread.join(timeout)
        # jobs still queued never started: interrupted, so that resume() can fly them later
        for job_id in [r[0] for r in self._exec("SELECT id FROM batches WHERE status IN (?, ?)",
                                                (JobStatus.QUEUED, JobStatus.RUNNING)).fetchall()]:
            self._finish(job_id, JobStatus.INTERRUPTED, None)
        with self._lock:
            self._db.close()

    def __enter__(self) -> JobManager:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
