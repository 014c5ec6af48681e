"""Edit history: every edit of the live scene can be undone and redone; a drag is one edit."""

from __future__ import annotations

import time

from ..core import Scenario
from ..errors import InvalidInput

__all__ = ["EditHistory", "MAX_UNDO"]

MAX_UNDO = 200
"""Edits that can be undone."""
_GROUP_S = 1.0
"""Edits of one group (a drag, one slider) closer than this in time are one undo step [s]."""


class EditHistory:
    """The scenes before each edit (undo) and after each undone one (redo)."""

    def __init__(self) -> None:
        self._undo: list[tuple[Scenario, str | None, float]] = []
        self._redo: list[Scenario] = []

    def clear(self) -> None:
        self._undo.clear()
        self._redo.clear()

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def record(self, before: Scenario, group: str | None) -> None:
        """An edit is made to the scene ``before``: one undo step, unless it is of the same
        ``group`` (one drag, one slider) as the last, within a second of it."""
        now = time.monotonic()
        last = self._undo[-1] if self._undo else None
        if group is None or last is None or last[1] != group or now - last[2] > _GROUP_S:
            self._undo.append((before, group, now))
            del self._undo[:-MAX_UNDO]
        else:
            self._undo[-1] = (last[0], group, now)
        self._redo.clear()

    def previous(self) -> Scenario:
        """The scene an undo goes back to."""
        if not self._undo:
            raise InvalidInput("undo", "nothing to undo")
        return self._undo[-1][0]

    def undo(self, current: Scenario) -> Scenario:
        """Take the last step back from ``current``; the scene to show."""
        previous = self._undo.pop()[0]
        self._redo.append(current)
        return previous

    def following(self) -> Scenario:
        """The scene a redo goes to."""
        if not self._redo:
            raise InvalidInput("redo", "nothing to redo")
        return self._redo[-1]

    def redo(self, current: Scenario) -> Scenario:
        """Make the last undone step again from ``current``; the scene to show."""
        self._undo.append((current, None, time.monotonic()))
        return self._redo.pop()
