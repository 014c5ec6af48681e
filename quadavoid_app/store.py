"""The run store: recent headless runs in one SQLite file, kept across restarts.

Each stored run holds the scenario it ran (file form, so it can be run
again: runs are deterministic) and its run result (SPEC 5). The store is
bounded: after every insert only the ``capacity`` most recent runs remain.
SQLite is embedded, so there is nothing to start; the file lives in the
data folder (:func:`~quadavoid_app.paths.data_dir`: ``$QUADAVOID_DATA``, else
the per-user data folder). WAL journaling
lets a reader (say the CLI) look while the server writes; one lock makes a
store object safe to share between threads.
"""

from __future__ import annotations

import json
import os
import secrets
import sqlite3
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .errors import NotFound, QuadavoidError
from .paths import data_dir as default_data_dir

__all__ = ["StoredRun", "RunStore", "default_data_dir", "DEFAULT_CAPACITY", "DB_FILE"]

DEFAULT_CAPACITY = 500
"""Runs kept by default."""
DB_FILE = "runs.sqlite3"
"""Name of the database file in the data folder."""
_SCHEMA_VERSION = 1


@dataclass(frozen=True)
class StoredRun:
    """One stored headless run."""

    id: str
    """Short random hex id."""
    created: float
    """When it was stored, Unix time in [s]."""
    scenario_name: str
    """Name of the scenario that ran."""
    outcome: str
    """arrived, collided, stuck or timeout."""
    scenario: dict[str, Any]
    """The scenario in file form (degrees), edits and overrides applied."""
    result: dict[str, Any]
    """The run result of SPEC 5 (without the id)."""

    @property
    def created_iso(self) -> str:
        """``created`` as ISO 8601 in UTC."""
        return datetime.fromtimestamp(self.created, tz=UTC).isoformat(timespec="seconds")


class RunStore:
    """Recent runs in a SQLite file.

    Args:
        path: The database file (created with its folder if missing).
        capacity: Most runs kept; older ones are dropped on insert.
    """

    def __init__(self, path: str | os.PathLike[str], *, capacity: int = DEFAULT_CAPACITY) -> None:
        if capacity < 1:
            raise ValueError("capacity must be at least 1")
        self.path = Path(path)
        self.capacity = capacity
        self._lock = threading.Lock()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            # isolation_level=None: autocommit; transactions are explicit below.
            self._db = sqlite3.connect(self.path, timeout=10.0, isolation_level=None,
                                       check_same_thread=False)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.execute("PRAGMA busy_timeout=10000")
            self._migrate()
        except sqlite3.DatabaseError as exc:
            raise QuadavoidError(f"{self.path}: not a usable run store ({exc})") from None

    @classmethod
    def open(cls, data_dir: str | os.PathLike[str] | None = None, *,
             capacity: int = DEFAULT_CAPACITY) -> RunStore:
        """The store in ``data_dir`` (default :func:`default_data_dir`)."""
        folder = Path(data_dir) if data_dir is not None else default_data_dir()
        return cls(folder / DB_FILE, capacity=capacity)

    def _migrate(self) -> None:
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        if version > _SCHEMA_VERSION:
            raise sqlite3.DatabaseError(f"schema version {version} is newer than this program's")
        self._db.execute(
            """CREATE TABLE IF NOT EXISTS runs (
                   seq INTEGER PRIMARY KEY AUTOINCREMENT,
                   id TEXT NOT NULL UNIQUE,
                   created REAL NOT NULL,
                   scenario_name TEXT NOT NULL,
                   outcome TEXT NOT NULL,
                   scenario_json TEXT NOT NULL,
                   result_json TEXT NOT NULL)"""
        )
        self._db.execute(f"PRAGMA user_version={_SCHEMA_VERSION}")

    # --- writing --------------------------------------------------------------------

    def add(self, scenario: dict[str, Any], result: dict[str, Any]) -> StoredRun:
        """Store a run; returns it with its new id. Drops the oldest runs beyond capacity."""
        run = StoredRun(
            id=secrets.token_hex(6), created=time.time(),
            scenario_name=str(result.get("scenario") or scenario.get("name", "")),
            outcome=str(result.get("outcome", "")), scenario=scenario, result=result,
        )
        scenario_json = json.dumps(scenario, allow_nan=False)
        result_json = json.dumps(result, allow_nan=False)
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.execute(
                    "INSERT INTO runs (id, created, scenario_name, outcome, scenario_json, result_json)"
                    " VALUES (?, ?, ?, ?, ?, ?)",
                    (run.id, run.created, run.scenario_name, run.outcome, scenario_json, result_json),
                )
                self._db.execute(
                    "DELETE FROM runs WHERE seq NOT IN"
                    " (SELECT seq FROM runs ORDER BY seq DESC LIMIT ?)",
                    (self.capacity,),
                )
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
        return run

    def delete(self, run_id: str) -> None:
        """Remove one run (NotFound if absent)."""
        with self._lock:
            cur = self._db.execute("DELETE FROM runs WHERE id = ?", (run_id,))
        if cur.rowcount == 0:
            raise NotFound("run", run_id)

    # --- reading --------------------------------------------------------------------

    def get(self, run_id: str) -> StoredRun:
        """The run with this id (NotFound if it is unknown or was dropped)."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, created, scenario_name, outcome, scenario_json, result_json"
                " FROM runs WHERE id = ?", (run_id,),
            ).fetchone()
        if row is None:
            raise NotFound("run", run_id)
        return StoredRun(row[0], row[1], row[2], row[3], json.loads(row[4]), json.loads(row[5]))

    def recent(self, limit: int = 50) -> list[StoredRun]:
        """The most recent runs, newest first."""
        with self._lock:
            rows = self._db.execute(
                "SELECT id, created, scenario_name, outcome, scenario_json, result_json"
                " FROM runs ORDER BY seq DESC LIMIT ?", (max(0, int(limit)),),
            ).fetchall()
        return [StoredRun(r[0], r[1], r[2], r[3], json.loads(r[4]), json.loads(r[5])) for r in rows]

    def __len__(self) -> int:
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def __contains__(self, run_id: object) -> bool:
        with self._lock:
            return self._db.execute("SELECT 1 FROM runs WHERE id = ?", (str(run_id),)).fetchone() is not None

    # --- life -----------------------------------------------------------------------

    def close(self) -> None:
        """Close the database (further calls fail)."""
        with self._lock:
            self._db.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
