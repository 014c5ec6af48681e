"""Batch jobs flown in a process of their own, away from the server's request handling.

Flying a batch is mostly compiled code that releases the GIL, but not all of
it: expanding 3000 runs builds and validates 3000 scenarios, and each block
packs its fleet, runs the oracles and makes its rows, all pure Python. In the
API's process that held the GIL about 70 % of the time (py-spy, 32 clients
beside a 3000-run batch), and the thread doing it ran at the batch's lowered
priority: on a busy machine the OS set it aside while it held the GIL, and
every request thread waited behind it (session reads p99 4.5 s, against a
150 ms target). :class:`BatchProcess` runs the whole job (expansion, flights,
oracles, rows) in one spawned process at the batch's priority
(:func:`~quadavoid_app.priority.lower_this_thread`), with the same
:func:`~quadavoid_app.batch.runner.run_batch` and threads; the API's process
only waits on a pipe for the finished blocks' rows and writes them down.

The process is started (and its compiled kernel loaded) by :meth:`BatchProcess.warm`
when the server starts, or by the first job. It ends with the process that
started it, however that one ends. If it dies meanwhile, the job it was flying
stops as interrupted (resumable) and the next job starts a new one.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from ..errors import QuadavoidError

__all__ = ["BatchProcess", "BatchProcessEnded", "CancelledBeforeFlight", "Flown", "load_kernel"]

RowsFn = Callable[[list[dict[str, Any]]], None]
Flown = tuple[int, int]
"""(runs flown now, runs of the whole batch)."""

_LOOK_S = 0.05
"""How often a wait on the batch process looks at the job's cancel event [s]."""
CLOSE_GRACE_S = 5.0
"""How long closing waits for the process to end after it is told to [s]."""


class BatchProcessEnded(QuadavoidError):
    """The batch process ended while it flew a job (killed, out of memory)."""


class CancelledBeforeFlight(Exception):  # noqa: N818 - what happened, as its callers say it
    """A job was cancelled while it waited for the batch process to load its kernel: nothing flew."""


class BatchProcess:
    """One spawned process that flies batch jobs, one at a time, for a :class:`~.jobs.JobManager`.

    Args:
        threads: Threads flying blocks in the process (default: one per core).
        scheduler: Dask scheduler address: the process sends the blocks there instead.
    """

    def __init__(self, *, threads: int | None = None, scheduler: str | None = None) -> None:
        self._threads = threads
        self._scheduler = scheduler
        self._context = multiprocessing.get_context("spawn")  # never a fork of a threaded process
        self._lock = threading.Lock()  # one job at a time, and the start
        self._proc: Any = None
        self._conn: Connection | None = None
        self._ready = threading.Event()
        self._closed = False

    def _running(self) -> Connection:
        """The process's connection, started now if it is not running."""
        if self._closed:
            raise QuadavoidError("the batch process is closed")
        if self._proc is None or not self._proc.is_alive():
            if self._conn is not None:
                self._conn.close()
            self._ready.clear()
            here, there = self._context.Pipe(duplex=True)
            self._proc = self._context.Process(target=_main, args=(there,), name="quadavoid-batch",
                                               daemon=True)
            self._proc.start()
            there.close()
            self._conn = here
        assert self._conn is not None
        return self._conn

    def warm(self) -> threading.Event:
        """Start the process now and load the kernel in it; the returned event is set once loaded.

        Raises:
            BatchProcessEnded: it ended at its start.
        """
        with self._lock:
            self._wait_ready()
        return self._ready

    def _wait_ready(self, cancel: threading.Event | None = None) -> Connection:
        """The running process's connection, once it has loaded the kernel (the lock held).

        Raises:
            CancelledBeforeFlight: ``cancel`` was set first.
        """
        conn = self._running()
        if not self._ready.is_set():
            while cancel is not None and not conn.poll(_LOOK_S):
                if cancel.is_set():
                    raise CancelledBeforeFlight
            try:
                kind, *_ = conn.recv()  # its first word
            except (EOFError, OSError):
                kind = "ended"
            if kind != "ready":
                raise BatchProcessEnded("the batch process ended at its start")
            self._ready.set()
        return conn

    @property
    def pid(self) -> int | None:
        """The process's id while it runs."""
        proc = self._proc
        return proc.pid if proc is not None and proc.is_alive() else None

    def fly(self, description: dict[str, Any], *, scenario_dir: Path | None, skip: frozenset[int],
            cancel: threading.Event, on_rows: RowsFn) -> Flown:
        """Expand ``description`` and fly its runs but ``skip`` in the process, giving each finished
        block's rows to ``on_rows`` (in this thread); stops early once ``cancel`` is set.

        Raises:
            QuadavoidError: the batch makes an invalid run (as :func:`~.spec.plan_batch` does).
            BatchProcessEnded: the process ended meanwhile.
            CancelledBeforeFlight: ``cancel`` was set while the process was still loading its
                kernel (a minute or more with a cold cache, or on a loaded machine at its low
                priority): the job stops at once instead of when the kernel is there.
            RuntimeError: any other error of the flight, with its type and message.
        """
        while not self._lock.acquire(timeout=_LOOK_S):  # held by warm() while the kernel loads
            if cancel.is_set():
                raise CancelledBeforeFlight
        with contextlib.ExitStack() as held:
            held.callback(self._lock.release)
            conn = self._wait_ready(cancel)
            try:
                conn.send(("fly", description, str(scenario_dir) if scenario_dir else None,
                           sorted(skip), self._threads, self._scheduler))
                told = False
                while True:
                    # waiting on the pipe holds no GIL; a look at the cancel event 20 times a second
                    if not conn.poll(_LOOK_S):
                        if cancel.is_set() and not told:
                            conn.send(("cancel",))
                            told = True
                        continue
                    kind, *value = conn.recv()
                    if kind == "rows":
                        on_rows(value[0])
                    elif kind == "done":
                        return int(value[0]), int(value[1])
                    elif kind == "invalid":
                        raise QuadavoidError(value[0])
                    else:  # "error"
                        raise RuntimeError(value[0])
            except (EOFError, OSError):
                self._proc.join(1.0)
                raise BatchProcessEnded(f"the batch process ended while flying (exit code "
                                        f"{self._proc.exitcode})") from None

    def close(self) -> None:
        """End the process (a job it flies is cut off: its caller gets :class:`BatchProcessEnded`)."""
        self._closed = True
        proc, conn = self._proc, self._conn
        if proc is None:
            return
        if conn is not None:
            conn.close()  # it ends once it sees the pipe closed
        if not self._ready.is_set():
            # still loading the kernel, which it cannot leave to read the pipe and which holds
            # nothing to keep: a server stopped in its first seconds waited out the grace for it
            proc.kill()
        proc.join(CLOSE_GRACE_S)
        if proc.is_alive():
            proc.kill()
            proc.join()


# --- in the batch process ---------------------------------------------------------------


def _main(conn: Connection) -> None:
    from ..priority import end_with_parent, lower_this_thread

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server stops it, in order
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    lower_this_thread()  # and so every thread it starts: the live session and the API come first
    end_with_parent()
    load_kernel()
    conn.send(("ready",))
    cancel = threading.Event()
    flying: threading.Thread | None = None
    sending = threading.Lock()
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # the API's process closed its end: stop
            cancel.set()
            if flying is not None:
                flying.join(CLOSE_GRACE_S)
            os._exit(0)
        if message[0] == "cancel":
            cancel.set()
        elif message[0] == "fly":
            if flying is not None:
                flying.join()
            cancel = threading.Event()
            flying = threading.Thread(target=_fly, args=(conn, sending, cancel, *message[1:]),
                                      name="quadavoid-batch-job", daemon=True)
            flying.start()


def load_kernel() -> None:
    """Load the kernel as batch jobs fly it (blocks of vehicles in lockstep)."""
    from ..core import Fleet
    from ..core.lockstep import LANES
    from ..scenario_io import load_named_scenario

    sc = load_named_scenario("paper-single-left")
    Fleet([sc] * LANES, halt=True, log=False, lockstep=True).advance(1)


def _fly(conn: Connection, sending: threading.Lock, cancel: threading.Event, description: dict[str, Any],
         scenario_dir: str | None, skip: list[int], threads: int | None, scheduler: str | None) -> None:
    from .runner import run_batch
    from .spec import NO_LIMITS, plan_batch

    def send(*message: Any) -> None:
        with sending:
            conn.send(message)

    try:
        # submit() checked sizes, bases and each swept value; this validates every run
        plan = plan_batch(description, scenario_dir=Path(scenario_dir) if scenario_dir else None,
                          allow_paths=False, limits=NO_LIMITS)
        result = run_batch(plan, scheduler=scheduler, threads=threads, cancel=cancel, skip=frozenset(skip),
                           on_rows=lambda rows: send("rows", rows))
        send("done", len(result.rows), result.total)
    except QuadavoidError as exc:
        send("invalid", str(exc))
    except Exception as exc:  # noqa: BLE001 - the job records it
        send("error", f"{type(exc).__name__}: {exc}")
