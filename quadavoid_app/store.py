"""The run store: recent headless runs in one SQLite file, kept across restarts.

Each stored run holds the scenario it ran (file form, so it can be run
again: runs are deterministic) and its run result. The store is
bounded: after every insert only the ``capacity`` most recent runs remain.
SQLite is embedded, so there is nothing to start; the file lives in the
data folder (:func:`~quadavoid_app.paths.data_dir`: ``$QUADAVOID_DATA``, else
the per-user data folder).

:class:`Database` is how every part of the server uses that file (the run
store and the batch jobs): one connection per thread, WAL journaling so
readers never block the writer, a busy timeout so a writer waits its turn
instead of failing, every write in a ``BEGIN IMMEDIATE`` transaction (it
takes the write lock up front, so it never has to upgrade a read snapshot,
the one case where SQLite fails at once instead of waiting), and reads
fetched whole before they return.
"""

from __future__ import annotations

import json
import os
import secrets
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .errors import NotFound, QuadavoidError
from .paths import data_dir as default_data_dir

__all__ = ["Database", "StoredRun", "RunStore", "default_data_dir", "DEFAULT_CAPACITY", "DB_FILE"]

DEFAULT_CAPACITY = 500
"""Runs kept by default."""
DB_FILE = "runs.sqlite3"
"""Name of the database file in the data folder."""
_SCHEMA_VERSION = 1
_BUSY_TIMEOUT_S = 30.0
"""How long a writer waits for another one before giving up in [s]."""


class Database:
    """One SQLite file shared by threads: a connection per thread, WAL, a busy timeout.

    Args:
        path: The database file (created with its folder if missing).
        what: What the file holds, for the error message of an unusable file.
        setup: Run once in a write transaction on open (create tables, migrate).

    Raises:
        QuadavoidError: The file is not a usable SQLite database (one line, naming it).
    """

    def __init__(self, path: str | os.PathLike[str], *, what: str = "database",
                 setup: Callable[[sqlite3.Connection], None] | None = None) -> None:
        self.path = Path(path)
        self.what = what
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._all_lock = threading.Lock()
        self._closed = False
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            db = self._connection()
            db.execute("PRAGMA journal_mode=WAL")
            check = db.execute("PRAGMA quick_check").fetchone()
            if check is None or check[0] != "ok":
                raise sqlite3.DatabaseError(f"damaged: {check[0] if check else 'no answer'}")
            if setup is not None:
                with self.write() as tx:
                    setup(tx)
        except (sqlite3.DatabaseError, OSError) as exc:
            self.close()
            raise QuadavoidError(f"{self.path}: not a usable {what} ({exc}); move it away "
                                 "to start with an empty one") from None

    def _connection(self) -> sqlite3.Connection:
        db: sqlite3.Connection | None = getattr(self._local, "db", None)
        if db is None:
            if self._closed:
                raise QuadavoidError(f"{self.path}: the {self.what} is closed")
            # isolation_level=None: autocommit; write() opens its transactions explicitly
            db = sqlite3.connect(self.path, timeout=_BUSY_TIMEOUT_S, isolation_level=None,
                                 check_same_thread=False)
            db.execute(f"PRAGMA busy_timeout={int(_BUSY_TIMEOUT_S * 1000)}")
            db.execute("PRAGMA synchronous=NORMAL")
            self._local.db = db
            with self._all_lock:
                self._all.append(db)
        return db

    def read(self, sql: str, args: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
        """All rows of one query, fetched before returning (no statement left open)."""
        return self._connection().execute(sql, args).fetchall()

    def read_one(self, sql: str, args: tuple[Any, ...] = ()) -> tuple[Any, ...] | None:
        """The first row of one query, or None."""
        rows = self.read(sql, args)
        return rows[0] if rows else None

    @contextmanager
    def write(self) -> Iterator[sqlite3.Connection]:
        """A write transaction: committed on leaving, rolled back on an exception."""
        db = self._connection()
        db.execute("BEGIN IMMEDIATE")
        try:
            yield db
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")

    def close(self) -> None:
        """Close every thread's connection (further use fails)."""
        self._closed = True
        with self._all_lock:
            conns, self._all = self._all, []
        for db in conns:
            try:
                db.close()
            except sqlite3.Error:
                pass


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
    """The run result as the API and ``--json`` give it (without the id)."""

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
        self._db = Database(self.path, what="run store", setup=_migrate)

    @classmethod
    def open(cls, data_dir: str | os.PathLike[str] | None = None, *,
             capacity: int = DEFAULT_CAPACITY) -> RunStore:
        """The store in ``data_dir`` (default :func:`default_data_dir`)."""
        folder = Path(data_dir) if data_dir is not None else default_data_dir()
        return cls(folder / DB_FILE, capacity=capacity)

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
        with self._db.write() as tx:
            tx.execute(
                "INSERT INTO runs (id, created, scenario_name, outcome, scenario_json, result_json)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                (run.id, run.created, run.scenario_name, run.outcome, scenario_json, result_json),
            )
            tx.execute(
                "DELETE FROM runs WHERE seq NOT IN (SELECT seq FROM runs ORDER BY seq DESC LIMIT ?)",
                (self.capacity,),
            )
        return run

    def delete(self, run_id: str) -> None:
        """Remove one run (NotFound if absent)."""
        with self._db.write() as tx:
            cur = tx.execute("DELETE FROM runs WHERE id = ?", (run_id,))
        if cur.rowcount == 0:
            raise NotFound("run", run_id)

    # --- reading --------------------------------------------------------------------

    def get(self, run_id: str) -> StoredRun:
        """The run with this id (NotFound if it is unknown or was dropped)."""
        row = self._db.read_one(
            "SELECT id, created, scenario_name, outcome, scenario_json, result_json"
            " FROM runs WHERE id = ?", (run_id,))
        if row is None:
            raise NotFound("run", run_id)
        return StoredRun(row[0], row[1], row[2], row[3], json.loads(row[4]), json.loads(row[5]))

    def recent(self, limit: int = 50) -> list[StoredRun]:
        """The most recent runs, newest first."""
        rows = self._db.read(
            "SELECT id, created, scenario_name, outcome, scenario_json, result_json"
            " FROM runs ORDER BY seq DESC LIMIT ?", (max(0, int(limit)),))
        return [StoredRun(r[0], r[1], r[2], r[3], json.loads(r[4]), json.loads(r[5])) for r in rows]

    def __len__(self) -> int:
        row = self._db.read_one("SELECT COUNT(*) FROM runs")
        return int(row[0]) if row else 0

    def __contains__(self, run_id: object) -> bool:
        return self._db.read_one("SELECT 1 FROM runs WHERE id = ?", (str(run_id),)) is not None

    # --- life -----------------------------------------------------------------------

    def close(self) -> None:
        """Close the database (further calls fail)."""
        self._db.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _migrate(tx: sqlite3.Connection) -> None:
    version = tx.execute("PRAGMA user_version").fetchone()[0]
    if version > _SCHEMA_VERSION:
        raise sqlite3.DatabaseError(f"schema version {version} is newer than this program's")
    tx.execute(
        """CREATE TABLE IF NOT EXISTS runs (
               seq INTEGER PRIMARY KEY AUTOINCREMENT,
               id TEXT NOT NULL UNIQUE,
               created REAL NOT NULL,
               scenario_name TEXT NOT NULL,
               outcome TEXT NOT NULL,
               scenario_json TEXT NOT NULL,
               result_json TEXT NOT NULL)"""
    )
    tx.execute(f"PRAGMA user_version={_SCHEMA_VERSION}")
