"""Events and outcomes, written into the vehicle's buffers."""

from __future__ import annotations

from .._compile import jit
from ..layout import (
    CF_END_T,
    CI_EV_LOST,
    CI_NEV,
    CI_OUTCOME,
    EV_OBSTACLE,
    EV_SIDE,
    EV_T,
    EV_TYPE,
    EV_VALUE,
    OUT_NONE,
)

__all__ = ["event", "set_outcome"]


@jit
def event(EV, CI, i, t, kind, obstacle, value, side):
    """Append an event to vehicle i's buffer (counted as lost when it is full)."""
    n = CI[i, CI_NEV]
    if n < EV.shape[1]:
        EV[i, n, EV_T] = t
        EV[i, n, EV_TYPE] = kind
        EV[i, n, EV_OBSTACLE] = obstacle
        EV[i, n, EV_VALUE] = value
        EV[i, n, EV_SIDE] = side
        CI[i, CI_NEV] = n + 1
    else:
        CI[i, CI_EV_LOST] += 1


@jit
def set_outcome(CF, CI, i, t, outcome):
    """Record the run's outcome at time t [s]; the first one stands."""
    if CI[i, CI_OUTCOME] == OUT_NONE:
        CI[i, CI_OUTCOME] = outcome
        CF[i, CF_END_T] = t
