"""Background work yields the CPU to the live session.

Headless runs and batch jobs fly in threads of their own (the kernel
releases the GIL). On a machine with few cores they would take the CPU from
the thread that plays the live session and from the viewer's drawing
thread, and the 3D view would stutter. :func:`lower_this_thread` gives the
calling thread a lower scheduling priority (Linux: a nice value per thread,
inherited by the threads it starts), so that background work runs on what
the live loop leaves. Elsewhere it does nothing.
"""

from __future__ import annotations

import os
import threading

__all__ = ["BACKGROUND_NICE", "lower_this_thread"]

BACKGROUND_NICE = 10
"""Nice value added to background threads (0 is normal, 19 the lowest priority);
``$QUADAVOID_BACKGROUND_NICE`` overrides it (the load benchmark compares with 0)."""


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
