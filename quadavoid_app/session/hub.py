"""The states the live session publishes, and who follows them."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from .schema import SessionPublic

__all__ = ["Subscribers"]

log = logging.getLogger("quadavoid_app.session")


class Subscribers:
    """Callables given each published state (the viewer's way of following the session)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._fns: list[Callable[[SessionPublic], None]] = []

    def subscribe(self, fn: Callable[[SessionPublic], None]) -> Callable[[], None]:
        """Call ``fn(state)`` at every publish; returns a function that unsubscribes."""
        with self._lock:
            self._fns.append(fn)

        def unsubscribe() -> None:
            with self._lock:
                if fn in self._fns:
                    self._fns.remove(fn)

        return unsubscribe

    def publish(self, state: SessionPublic) -> SessionPublic:
        """Give ``state`` to each subscriber; returns it."""
        with self._lock:
            fns = list(self._fns)
        for fn in fns:
            try:
                fn(state)
            except Exception:  # a faulty subscriber must not stop the simulation
                log.exception("session subscriber failed")
        return state
