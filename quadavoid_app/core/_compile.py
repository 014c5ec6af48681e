"""The compiler for the kernel: numba when present, plain Python otherwise.

The kernel is ordinary Python over numpy arrays and ``math``; numba turns it
into machine code (cached on disk after the first run). Setting
``NUMBA_DISABLE_JIT=1`` runs the very same source interpreted, which is slow
but handy under a debugger.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["jit", "COMPILED"]

_numba: Any
try:  # numba is a declared dependency; the fallback keeps the source importable without it
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None

COMPILED = _numba is not None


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
        return _numba.njit(cache=True, nogil=True, error_model="numpy", forceinline=True,
                           fastmath={"contract"} if contract else False)(f)

    return compile_ if fn is None else compile_(fn)
