"""Pydantic errors in words: one translation for files, CLI, batch descriptions and the API.

Every input path reports a bad value as ``field.path[0].name: message``;
this module turns pydantic's error records into that form.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pydantic import ValidationError

from .errors import InvalidInput

__all__ = ["field_path", "error_message", "invalid_input"]

# Names pydantic puts in a location for the member of a union it tried.
_UNION_MEMBERS = ("str", "int", "float", "tuple", "list", "dict")


def field_path(loc: Sequence[Any]) -> str:
    """``("obstacles", 0, "radius")`` -> ``obstacles[0].radius``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _clean(err: dict[str, Any]) -> tuple[list[Any], str]:
    """The error's location without union-member names, and its kind."""
    loc = [p for p in err.get("loc", ())
           if not (isinstance(p, str) and ("[" in p or p in _UNION_MEMBERS))]
    kind = str(err.get("type", ""))
    if kind in ("missing", "too_long", "too_short") and loc and isinstance(loc[-1], int):
        return loc[:-1], "triple"  # an item missing from [x, y, z]: name the triple
    if kind == "json_invalid":
        return loc[:1], kind  # the parser puts a character offset here, not a field
    return loc, kind


def error_message(err: dict[str, Any]) -> str:
    """What is wrong, in words, for one pydantic error record."""
    loc, kind = _clean(err)
    if kind == "triple" or (kind in ("too_long", "too_short") and "position" in field_path(loc)):
        return "must be a list of 3 numbers [x, y, z]"
    if kind == "extra_forbidden":
        return "is not a known field"
    if kind == "missing":
        return "is required"
    if kind == "json_invalid":
        ctx = err.get("ctx") or {}
        return f"is not valid JSON ({ctx.get('error', 'decode error')})"
    return str(err.get("msg", "is invalid")).removeprefix("Value error, ")


def error_field(err: dict[str, Any], prefix: str = "") -> str:
    """The dotted field of one pydantic error record, under ``prefix``."""
    where = field_path(_clean(err)[0])
    if prefix:
        return f"{prefix}.{where}" if where else prefix
    return where


def invalid_input(exc: ValidationError, prefix: str = "") -> InvalidInput:
    """The first error of ``exc`` as an :class:`InvalidInput` naming its field."""
    err = dict(exc.errors()[0])
    return InvalidInput(error_field(err, prefix), error_message(err))
