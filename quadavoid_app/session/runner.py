"""The real-time loop: a thread that plays the live session, and the kernel's warm-up.

The loop ticks the session by the wall-clock time gone by (times the time
scale) and publishes at most ``publish_rate`` states a second, always the one a
flight ended in.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from ..core import Fleet, Scenario

__all__ = ["Runner", "Warmup"]


class Warmup:
    """Compiles the kernel, or loads it from numba's cache, outside the session's lock.

    The first advance of a fleet compiles its kernel: with a cold cache minutes on a loaded
    machine (198 s measured), and done by the first flight under the session's lock, every
    session call (the API's, the viewer's) waited for it. A throwaway fleet of the same
    array types is advanced instead, by the loop's thread at once, or by the first caller
    that needs it (a step, a tick, a replay); the others wait for it here, outside the lock,
    and meanwhile the state says ``warming``.

    Args:
        scenario: The scenario to fly the throwaway fleet in (read under the session's lock).
        ready: Called once the kernel is ready (the session publishes that it no longer warms).
    """

    def __init__(self, scenario: Callable[[], Scenario], ready: Callable[[], None]) -> None:
        self._scenario = scenario
        self._on_ready = ready
        self._ready = threading.Event()
        """Set once the kernel is compiled or loaded in this process."""
        self._lock = threading.Lock()
        self._asked = threading.Event()

    @property
    def ready(self) -> bool:
        return self._ready.is_set()

    def warm_up(self) -> None:
        """Make the kernel ready; returns at once once it is."""
        if self._ready.is_set():
            return
        with self._lock:
            if self._ready.is_set():
                return
            Fleet([self._scenario()], halt=False, log=True, event_capacity=64).advance(1)
            self._ready.set()
        self._on_ready()

    def wait(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] for the kernel, starting its loading in a background
        thread if nothing has yet; True once it is ready. For callers that must answer at once
        rather than wait out a compile (a minute or more with a cold cache)."""
        if self._ready.is_set():
            return True
        if not self._asked.is_set():  # a race starts a second thread at worst: it waits, returns
            self._asked.set()
            threading.Thread(target=self.warm_up, name="quadavoid-warm-up", daemon=True).start()
        return self._ready.wait(timeout)


class Runner:
    """The thread playing the session in real time.

    Args:
        tick: Advances the session by a wall-clock time [s] (times its time scale) if it
            plays; True if anything moved.
        playing: Whether the session plays.
        publish: Publishes the session's state now.
        warm_up: Makes the kernel ready (first thing the thread does).
        publish_rate: States published per wall-clock second [Hz].
    """

    def __init__(self, tick: Callable[[float], bool], playing: Callable[[], bool],
                 publish: Callable[[], None], warm_up: Callable[[], None], publish_rate: float) -> None:
        self._tick = tick
        self._playing = playing
        self._publish = publish
        self._warm_up = warm_up
        self._period = 1.0 / publish_rate
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._warming = False
        """True while the thread compiles or loads the kernel (seconds on a loaded machine)."""

    def start(self) -> None:
        """Run the loop in a background thread."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name="quadavoid-sim", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop and wait for its thread, unless it is still loading the kernel.

        A kernel being compiled or loaded cannot be interrupted and has nothing to finish: a
        server stopped during its first seconds waited out the join's 5 s for it. The thread
        is a daemon, so it ends with the process.
        """
        self._stop.set()
        if self._thread is not None:
            if not self._warming:
                self._thread.join(timeout=5.0)
            self._thread = None

    def run(self) -> None:
        """The loop, in the calling thread, until :meth:`stop`."""
        self._warming = True
        try:
            self._warm_up()
        finally:
            self._warming = False
        if self._stop.is_set():
            return
        last = time.perf_counter()
        next_pub = 0.0
        period = self._period
        while not self._stop.is_set():
            now = time.perf_counter()
            was_playing = self._playing()
            moved = self._tick(now - last)
            last = now
            # publish at most publish_rate times a second, and always the state a flight ended in
            if moved and (now >= next_pub or (was_playing and not self._playing())):
                # on a fixed grid of times, so that a loop woken late (a busy machine) still
                # publishes publish_rate times a second: counted from the late wake-up, it lost
                # a quarter of them
                next_pub = next_pub + period if now - next_pub < period else now + period
                self._publish()
            self._stop.wait(0.004)
