"""The one exception family of quadavoid.

Every error a user can cause derives from :class:`QuadavoidError`; the CLI
prints it as one line, the API turns it into a JSON ``detail``.
"""

from __future__ import annotations

__all__ = ["QuadavoidError", "InvalidInput", "Conflict", "NotFound", "Busy"]


class QuadavoidError(Exception):
    """Base class of every error quadavoid raises on purpose."""


class InvalidInput(QuadavoidError):
    """An input value is wrong; ``field`` names it by its dotted path.

    Attributes:
        field: Dotted path of the offending field, e.g. ``obstacles[0].radius``.
        message: What is wrong with it, in words.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)

    def __reduce__(self) -> tuple:  # pickled as made (the API's process gets the live session's errors)
        return type(self), (self.field, self.message)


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


class Busy(QuadavoidError):
    """The server has as much work of this kind as it takes; try again after ``retry_after`` [s]."""

    def __init__(self, message: str, *, retry_after: int = 10) -> None:
        self.retry_after = int(retry_after)
        super().__init__(message)

    def __reduce__(self) -> tuple:
        return _busy, (str(self), self.retry_after)


def _busy(message: str, retry_after: int) -> Busy:
    return Busy(message, retry_after=retry_after)
