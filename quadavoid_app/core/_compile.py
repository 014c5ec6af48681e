"""The compiler for the kernel: numba when present, plain Python otherwise.

The kernel is ordinary Python over numpy arrays and ``math``; numba turns it
into machine code (cached on disk after the first run). Setting
``NUMBA_DISABLE_JIT=1`` runs the very same source interpreted, which is slow
but handy under a debugger.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["jit", "borrow", "COMPILED"]

_numba: Any
try:  # numba is a declared dependency; the fallback keeps the source importable without it
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

COMPILED = _numba is not None

_CORE = Path(__file__).resolve().parent


def _cache_dir() -> Path:
    """Where the compiled kernel is cached: a folder named after the whole core's source.

    numba keys a cached function on its own file only, not on the files of the
    functions it inlines; the kernel spans several files, so an edit in one of them
    could otherwise load a stale compiled kernel. The folder sits in the package's
    ``__pycache__`` when that is writable, else in the user's cache folder
    (``$NUMBA_CACHE_DIR`` or ``$XDG_CACHE_HOME/quadavoid``, ``~/.cache/quadavoid``).
    """
    digest = hashlib.sha1(b"".join(p.read_bytes() for p in sorted(_CORE.rglob("*.py"))))
    name = f"kernel-{digest.hexdigest()[:16]}"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / name
    local = _CORE / "__pycache__"
    if os.access(local if local.exists() else _CORE, os.W_OK):
        return local / name
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return user / "quadavoid" / name


_CACHE_DIR = _cache_dir() if COMPILED else None


def jit(fn: Callable[..., Any] | None = None, *, contract: bool = False) -> Any:
    """Compile ``fn`` in nopython mode with an on-disk cache, if numba is there.

    ``error_model="numpy"``: a division by zero gives inf or nan as in numpy
    instead of raising, which drops a branch from every division (about 15 %
    of the kernel's time); the kernel guards its divisions itself. ``nogil``
    lets the live session, API requests and batches run side by side.

    ``forceinline``: a compiled function called from another is inlined into
    it by LLVM. A call that passes arrays otherwise costs numba an atomic
    reference count per array on the way in and out (the staged guidance
    passes a dozen arrays from stage to stage), and a loop over vehicles that
    calls the physics step would not vectorise. Functions called from Python
    are unaffected.

    ``contract=True`` (``@jit(contract=True)``) lets LLVM fuse a multiply and
    an add into one FMA instruction (one rounding instead of two), and nothing
    else: no reassociation, no assumption about NaN or infinity. The scalar
    and the packed code fuse the same pairs, so a vehicle gets the same
    numbers alone or in a block.
    """
    def compile_(f: Callable[..., Any]) -> Callable[..., Any]:
        if _numba is None:  # pragma: no cover
            return f
        config = _numba.config
        saved = config.CACHE_DIR
        config.CACHE_DIR = str(_CACHE_DIR)  # read once, when the function's cache is made
        try:
            return _numba.njit(cache=True, nogil=True, error_model="numpy", forceinline=True,
                               fastmath={"contract"} if contract else False)(f)
        finally:
            config.CACHE_DIR = saved

    return compile_ if fn is None else compile_(fn)


def _identity(a: Any) -> Any:
    return a


def _make_borrow() -> Callable[[Any], Any]:
    """:func:`borrow` for numba, or the identity where nothing is compiled."""
    if _numba is None or _numba.config.DISABLE_JIT:
        return _identity
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    @intrinsic
    def borrow_(typingctx: Any, a: Any) -> Any:
        if not isinstance(a, types.Array):
            return None

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            value = args[0]
            for field in (0, 1):  # the meminfo (the reference count) and the parent object
                null = cgutils.get_null_value(value.type.elements[field])
                value = builder.insert_value(value, null, field)
            return value

        return a(a), codegen

    return borrow_  # type: ignore[no-any-return, return-value]


borrow = _make_borrow()
"""``borrow(a)`` (compiled code only): the array ``a`` without its reference count.

numba counts a reference, with an atomic instruction, to every array argument
of every compiled function it enters and leaves, even once LLVM has inlined
the call (its pruning pass gives up where the callee counts the same array
again, as the staged guidance does from stage to stage): about a third of a
batch's time went to these counts. An array without a meminfo is counted by
no one (numba checks for the null pointer and skips the atomic), with the
same data, shape and strides, so the same numbers. Borrow only an argument
of the function, never one of its own arrays: numba frees a local array
right after its last use, and that last use is the ``borrow`` call itself,
so the borrowed array would point into freed memory (an argument is held by
the caller until the function returns). Pass the borrowed array down; never
return it or keep it beyond the call. ``tests/core/test_compile_cache.py`` holds
the core to this rule.
"""
