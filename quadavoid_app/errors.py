"""The one exception family of quadavoid.

Every error a user can cause derives from :class:`QuadavoidError` (defined with
:class:`InvalidInput` in :mod:`.core.errors`, below everything that raises them); the CLI
prints it as one line, the API turns it into a JSON ``detail``.
"""

from __future__ import annotations

from .core.errors import InvalidInput, QuadavoidError

__all__ = ["QuadavoidError", "InvalidInput", "NotFound", "Busy"]


class NotFound(QuadavoidError):
    """A named thing (scenario, run, batch, obstacle) does not exist."""

    def __init__(self, kind: str, name: str) -> None:
        self.kind = kind
        self.name = name
        super().__init__(f"{kind} {name!r} not found")

    def __reduce__(self) -> tuple:
        return type(self), (self.kind, self.name)


class Busy(QuadavoidError):
    """The server has as much work of this kind as it takes; try again after ``retry_after`` [s]."""

    def __init__(self, message: str, *, retry_after: int = 10) -> None:
        self.retry_after = int(retry_after)
        super().__init__(message)

    def __reduce__(self) -> tuple:
        return _busy, (str(self), self.retry_after)


def _busy(message: str, retry_after: int) -> Busy:
    return Busy(message, retry_after=retry_after)
