"""Background work and request handling yield the CPU to the live session.

Batch jobs fly in threads of their own (the kernel releases the GIL),
headless runs in worker processes. On a machine with few cores they would
take the CPU from the thread that plays the live session and from the
viewer's drawing thread, and the 3D view would stutter.
:func:`lower_this_thread` gives the calling thread a lower scheduling
priority (Linux: a nice value per thread, inherited by the threads and
processes it starts), so that background work runs on what the live loop
leaves; :func:`lower_request_handling` does the same, by less, for the
threads that serve HTTP requests. Elsewhere both do nothing.
:func:`end_with_parent` ends a background process as soon as the process
that started it has ended, however it ended.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from typing import Any

__all__ = ["BACKGROUND_NICE", "REQUEST_NICE", "lower_this_thread", "lower_request_handling",
           "end_with_parent"]

BACKGROUND_NICE = 10
"""Nice value added to background threads (0 is normal, 19 the lowest priority);
``$QUADAVOID_BACKGROUND_NICE`` overrides it (the load benchmark compares with 0)."""

REQUEST_NICE = 5
"""Nice value added to the server's request handling (``$QUADAVOID_REQUEST_NICE`` overrides it)."""


def lower_this_thread(increment: int | None = None) -> bool:
    """Lower the calling thread's priority by ``increment`` nice steps; False if not possible."""
    if increment is None:
        increment = int(os.environ.get("QUADAVOID_BACKGROUND_NICE", BACKGROUND_NICE))
    if increment <= 0 or not hasattr(os, "setpriority") or os.uname().sysname != "Linux":
        return False
    tid = threading.get_native_id()
    try:
        now = os.getpriority(os.PRIO_PROCESS, tid)
        os.setpriority(os.PRIO_PROCESS, tid, min(19, now + increment))
    except OSError:
        return False
    return True


def lower_request_handling() -> bool:
    """Lower the calling thread, the one about to serve HTTP requests, by :data:`REQUEST_NICE`.

    The threads it starts from then on (the handlers' pool) inherit it; the
    live session's loop and the viewer's threads, started before, keep their
    priority. Under a flood of requests on a machine with few cores, the CPU
    then goes to the 3D view first: the live process shares one GIL between
    them all, and a thread holding it that the OS sets aside for a request
    thread stalls every other.

    It lowers by less when the server itself was started at a low priority (``nice -n 15
    quadavoid serve``), leaving room below for the background work: lowered by the whole
    step, the request handling reached 19, the floor, where the batch jobs and the workers
    were too, and a batch on both cores took from the requests as much CPU as they had.
    """
    increment = int(os.environ.get("QUADAVOID_REQUEST_NICE", REQUEST_NICE))
    if hasattr(os, "getpriority"):
        with contextlib.suppress(OSError):
            now = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
            increment = min(increment, max(0, (19 - now) // 2))
    return lower_this_thread(increment)


def end_with_parent() -> None:
    """End this process (a multiprocessing child) as soon as its parent has ended, however it ended.

    A ``kill -9`` of the API's process left its workers (230 MB each) running under PID 1, and
    with them the resource tracker (which ends once nobody holds its pipe). The parent's
    sentinel, a pipe the parent holds open, says so the instant the parent is gone; a parent-death
    signal (``PR_SET_PDEATHSIG``) would fire at the end of the parent's *thread* that started the
    child instead, and a process pool starts its workers from passing threads."""
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_end_with, args=(parent,), name="quadavoid-parent-watchdog",
                         daemon=True).start()


def _end_with(parent: Any) -> None:
    parent.join()
    os._exit(1)
