"""The one exception family of quadavoid.

Every error a user can cause derives from :class:`QuadavoidError` (defined with
:class:`InvalidInput` in :mod:`.core.errors`, below everything that raises them); the CLI
prints it as one line, the API turns it into a JSON ``detail``.
"""

from __future__ import annotations

from .core.errors import InvalidInput, QuadavoidError

__all__ = ["QuadavoidError", "InvalidInput", "Conflict", "NotFound", "Busy", "NotReady"]


class Conflict(InvalidInput):
    """A value that is valid in itself but that the flight as it is now cannot take: an
    obstacle moved, resized or added onto the vehicle (the API answers 409).

    It is an :class:`InvalidInput` (``field`` names the value refused), so every place
    that reports a refused edit reports this one too.
    """


class NotFound(QuadavoidError):
    """A named thing (scenario, run, batch, obstacle) does not exist."""

    def __init__(self, kind: str, name: str) -> None:
        self.kind = kind
        self.name = name
        super().__init__(f"{kind} {name!r} not found")

    def __reduce__(self) -> tuple:
        return type(self), (self.kind, self.name)


class _TryAgain(QuadavoidError):
    """Refused for now; ``retry_after`` [s] says when to try again (the API's Retry-After)."""

    default_retry_after = 10

    def __init__(self, message: str, *, retry_after: int | None = None) -> None:
        self.retry_after = int(retry_after if retry_after is not None else self.default_retry_after)
        super().__init__(message)

    def __reduce__(self) -> tuple:  # pickled as made (the API's process gets the live session's errors)
        return _try_again, (type(self), str(self), self.retry_after)


def _try_again(kind: type[_TryAgain], message: str, retry_after: int) -> _TryAgain:
    return kind(message, retry_after=retry_after)


class Busy(_TryAgain):
    """The server has as much work of this kind as it takes; try again after ``retry_after`` [s]."""


class NotReady(_TryAgain):
    """A part of the server is not ready yet (the kernel still compiling, the live process
    starting again); try again after ``retry_after`` [s]. The API answers 503."""

    default_retry_after = 2
