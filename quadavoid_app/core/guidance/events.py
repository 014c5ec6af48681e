"""Events and outcomes, written into the vehicle's buffers.

The buffer guarantees the run's ending: the last TERMINAL_RESERVE slots take only
terminal events (collision, arrive, stuck), and a terminal event that finds even
those full takes the place of the newest other event (counted as lost). An
avoidance that completes and begins again on the same member and side within one
guidance update (leave_cone, complete and activate at the same instant) is
coalesced: none of the three is kept, the avoidance simply goes on.
"""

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
    EVT_ACTIVATE,
    EVT_ARRIVE,
    EVT_COLLISION,
    EVT_COMPLETE,
    EVT_LEAVE_CONE,
    EVT_STUCK,
    OUT_NONE,
)

__all__ = ["TERMINAL_RESERVE", "event", "set_outcome", "terminal"]

TERMINAL_RESERVE = 4
"""Slots at the end of each vehicle's event buffer kept for terminal events."""


@jit
def terminal(kind):
    """True for the events that end a run: collision, arrive, stuck."""
    return kind == EVT_COLLISION or kind == EVT_ARRIVE or kind == EVT_STUCK


@jit
def _same(EV, i, k, t, kind, obstacle, side):
    """True if vehicle i's event k is of this kind, instant t, obstacle and side."""
    return (EV[i, k, EV_T] == t and EV[i, k, EV_TYPE] == kind
            and EV[i, k, EV_OBSTACLE] == obstacle and EV[i, k, EV_SIDE] == side)


@jit
def _write(EV, i, k, t, kind, obstacle, value, side):
    EV[i, k, EV_T] = t
    EV[i, k, EV_TYPE] = kind
    EV[i, k, EV_OBSTACLE] = obstacle
    EV[i, k, EV_VALUE] = value
    EV[i, k, EV_SIDE] = side


@jit
def event(EV, CI, i, t, kind, obstacle, value, side):
    """Append an event to vehicle i's buffer (see the module's docstring for what is
    coalesced and what is kept when it is full; a dropped event counts as lost)."""
    n = CI[i, CI_NEV]
    if kind == EVT_ACTIVATE and n > 0 and _same(EV, i, n - 1, t, EVT_COMPLETE, obstacle, side):
        n -= 1  # completed and begun again at once: the avoidance goes on
        if n > 0 and _same(EV, i, n - 1, t, EVT_LEAVE_CONE, obstacle, side):
            n -= 1
        CI[i, CI_NEV] = n
        return
    cap = EV.shape[1]
    end = terminal(kind)
    if n < (cap if end else cap - min(TERMINAL_RESERVE, cap // 2)):
        _write(EV, i, n, t, kind, obstacle, value, side)
        CI[i, CI_NEV] = n + 1
        return
    CI[i, CI_EV_LOST] += 1
    if not end:
        return
    k = n - 1  # full: the newest event that is not terminal gives way
    while k >= 0 and terminal(EV[i, k, EV_TYPE]):
        k -= 1
    if k < 0:
        return
    for q in range(k, n - 1):
        for c in range(EV.shape[2]):
            EV[i, q, c] = EV[i, q + 1, c]
    _write(EV, i, n - 1, t, kind, obstacle, value, side)


@jit
def set_outcome(CF, CI, i, t, outcome):
    """Record the run's outcome at time t [s]; the first one stands."""
    if CI[i, CI_OUTCOME] == OUT_NONE:
        CI[i, CI_OUTCOME] = outcome
        CF[i, CF_END_T] = t
