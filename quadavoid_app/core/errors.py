"""The core's errors: the base of quadavoid's one exception family.

They live here, at the bottom, so that the core needs nothing above it;
:mod:`quadavoid_app.errors` re-exports them beside the errors of the upper layers.
"""

from __future__ import annotations

__all__ = ["QuadavoidError", "InvalidInput"]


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
