"""What the guidance reports: events, outcomes, collision, arrival, stuck, readouts."""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import in_arc, norm_below
from ..layout import (
    CF_ALPHA,
    CF_ARRIVE_T,
    CF_BEST_D,
    CF_BEST_T,
    CF_BETA,
    CF_CLEAR,
    CF_E,
    CF_FOCUS_DT,
    CF_MIN_CLEAR,
    CF_TRAIL,
    CF_TRAIL_NEXT_T,
    CI_COMPLETED,
    CI_FOCUS,
    CI_OUTCOME,
    CI_TRAIL_N,
    EVT_ARRIVE,
    EVT_COLLISION,
    EVT_STUCK,
    MODE_APPROACH,
    MODE_ARRIVED,
    MODE_AVOID,
    MODE_COAST,
    MODE_CRUISE,
    N_TRAIL,
    OBS_CLEARED,
    OBS_DETECTED,
    OBS_THREAT,
    OBS_TRACKED,
    OBS_UNSEEN,
    OF_D3,
    OF_DT,
    OF_R,
    OF_RB,
    OI_CLEARED,
    OI_COLLIDING,
    OI_GROUP,
    OI_STATE,
    OUT_ARRIVED,
    OUT_COLLIDED,
    OUT_NONE,
    OUT_STUCK,
    P_ARRR,
    P_ARRV,
    P_STUCKP,
    P_STUCKR,
    P_STUCKW,
    SIDE_LEFT,
    SIDE_RIGHT,
)
from .events import event, set_outcome
from .perceive import SF_ALPHA, SF_HALF, SF_LOWER, SF_UPPER, SI_ACTIVE, SI_GROUP

__all__ = ["STUCK_WINDOWS", "check_contact", "check_arrival", "check_stuck", "no_progress", "revisiting",
           "record_trail", "publish"]


@jit
def check_contact(CF, CI, OI, OF, EV, i, t, m):
    """Collision with any obstacle's boundary and the clearance min(Dt - R) [m], in 3D
    (OF_D3 and OF_RB; in the paper's plane they are Dt and R)."""
    min_clear = math.inf
    for j in range(m):
        dt = OF[i, j, OF_D3]
        R = OF[i, j, OF_RB]
        clear = dt - R
        if clear < min_clear:
            min_clear = clear
        if dt < R:
            if OI[i, j, OI_COLLIDING] == 0:
                OI[i, j, OI_COLLIDING] = 1
                event(EV, CI, i, t, EVT_COLLISION, j, dt, 0)
                set_outcome(CF, CI, i, t, OUT_COLLIDED)
        else:
            OI[i, j, OI_COLLIDING] = 0
    CF[i, CF_CLEAR] = min_clear
    if min_clear < CF[i, CF_MIN_CLEAR]:
        CF[i, CF_MIN_CLEAR] = min_clear


@jit
def check_arrival(CF, CI, P, EV, i, t, mode, d_t, vx, vy):
    """Arrival on T (d_t [m] and the speed of the horizontal velocity (vx, vy) [m/s]
    both small); returns the new mode.

    A target moved after arrival (live session) starts a new flight whose
    outcome is still to come.
    """
    if d_t < P[i, P_ARRR] and norm_below(vx, vy, P[i, P_ARRV]):
        if mode != MODE_ARRIVED:
            event(EV, CI, i, t, EVT_ARRIVE, -1, d_t, 0)
            set_outcome(CF, CI, i, t, OUT_ARRIVED)
            if CF[i, CF_ARRIVE_T] < 0.0:
                CF[i, CF_ARRIVE_T] = t
        return MODE_ARRIVED
    if mode == MODE_ARRIVED and d_t > 3.0 * P[i, P_ARRR]:
        if CI[i, CI_OUTCOME] == OUT_ARRIVED:
            CI[i, CI_OUTCOME] = OUT_NONE
            CF[i, CF_ARRIVE_T] = -1.0
        return MODE_APPROACH if CI[i, CI_COMPLETED] != 0 else MODE_CRUISE
    return mode


@jit
def record_trail(CF, CI, P, i, t, px, py):
    """Every 2 stuck_window / N_TRAIL [s], push the position (px, py) [m] into the
    trail, which so reaches two windows back."""
    if t < CF[i, CF_TRAIL_NEXT_T]:
        return
    k = CI[i, CI_TRAIL_N] % N_TRAIL
    CF[i, CF_TRAIL + 2 * k] = px
    CF[i, CF_TRAIL + 2 * k + 1] = py
    CI[i, CI_TRAIL_N] += 1
    CF[i, CF_TRAIL_NEXT_T] = t + 2.0 * P[i, P_STUCKW] / N_TRAIL


@jit
def revisiting(CF, CI, P, i, px, py, window):
    """True if (px, py) [m] is within stuck_radius of a trail position at least
    window / 2 [s] old (the trail reaches 2 stuck_window back): the vehicle
    hovers, circles or oscillates rather than travels."""
    n = CI[i, CI_TRAIL_N]
    dt_sample = 2.0 * P[i, P_STUCKW] / N_TRAIL
    newest = int(0.5 * window / dt_sample)  # samples younger than window / 2 are skipped
    r2 = P[i, P_STUCKR] * P[i, P_STUCKR]
    for age in range(newest, min(n, N_TRAIL)):
        k = (n - 1 - age) % N_TRAIL
        dx = CF[i, CF_TRAIL + 2 * k] - px
        dy = CF[i, CF_TRAIL + 2 * k + 1] - py
        if dx * dx + dy * dy <= r2:
            return True
    return False


@jit
def no_progress(CF, P, i, t, d_t, window):
    """True if the distance to T, d_t [m], has not improved on its best by
    stuck_progress [m] for ``window`` [s]; keeps the best up to date."""
    if d_t < CF[i, CF_BEST_D] - P[i, P_STUCKP]:
        CF[i, CF_BEST_D] = d_t
        CF[i, CF_BEST_T] = t
        return False
    return t - CF[i, CF_BEST_T] > window


# The stuck rule waits this many stuck_windows without progress before it declares a
# run stuck (revisiting), and twice as many without revisiting (a loop too wide for
# the trail's reach): the paper's law in clutter hovers, creeps or oscillates for
# minutes and then finds its way (docs/method.md, "An honest stuck"). The escape's
# engage keeps its own fraction of one stuck_window (escape.py).
STUCK_WINDOWS = 5.0


@jit
def check_stuck(CF, CI, P, EV, i, t, mode, px, py, d_t):
    """Stuck (SPEC 3.3, made honest): for STUCK_WINDOWS stuck_windows [s] no progress
    of stuck_progress [m] towards T, and revisiting (see :func:`revisiting`); or
    for twice as long no progress, revisiting or not. A detour that travels is
    never stuck, however long it takes."""
    record_trail(CF, CI, P, i, t, px, py)
    if mode == MODE_ARRIVED:
        CF[i, CF_BEST_D] = d_t
        CF[i, CF_BEST_T] = t
        return
    window = P[i, P_STUCKW]
    if not no_progress(CF, P, i, t, d_t, STUCK_WINDOWS * window):
        return
    if (t - CF[i, CF_BEST_T] > 2.0 * STUCK_WINDOWS * window
            or revisiting(CF, CI, P, i, px, py, window)):
        event(EV, CI, i, t, EVT_STUCK, -1, d_t, 0)
        set_outcome(CF, CI, i, t, OUT_STUCK)
        CF[i, CF_BEST_D] = d_t
        CF[i, CF_BEST_T] = t


@jit
def publish(CF, CI, OI, OF, i, m, mode, track, side, scratch_f, scratch_i):
    """What is drawn and logged: each obstacle's state, and the readouts (alpha,
    beta, e, Dt) of the tracked obstacle, else of the nearest detected one."""
    for j in range(m):
        g = scratch_i[SI_GROUP, j]
        if scratch_i[SI_ACTIVE, j] == 0:
            st = OBS_UNSEEN
        elif mode == MODE_AVOID and j == track:
            st = OBS_TRACKED
        elif g >= 0 and in_arc(0.0, scratch_f[SF_LOWER, g], scratch_f[SF_UPPER, g]):
            st = OBS_THREAT
        elif OI[i, j, OI_CLEARED] != 0:
            st = OBS_CLEARED
        else:
            st = OBS_DETECTED
        OI[i, j, OI_STATE] = st
        OI[i, j, OI_GROUP] = g
    tracking = (mode == MODE_AVOID or mode == MODE_COAST) and track >= 0
    focus = track if tracking else -1
    if focus < 0:
        best = math.inf
        for j in range(m):
            if scratch_i[SI_ACTIVE, j] != 0 and OF[i, j, OF_DT] - OF[i, j, OF_R] < best:
                best = OF[i, j, OF_DT] - OF[i, j, OF_R]
                focus = j
    CI[i, CI_FOCUS] = focus
    if focus >= 0:
        a = scratch_f[SF_ALPHA, focus]
        b = scratch_f[SF_HALF, focus]
        fside = side if tracking else (SIDE_LEFT if a >= 0.0 else SIDE_RIGHT)
        CF[i, CF_ALPHA] = a
        CF[i, CF_BETA] = fside * b
        CF[i, CF_E] = fside * b - a if tracking else math.nan  # e exists while tracking
        CF[i, CF_FOCUS_DT] = OF[i, focus, OF_DT]
    else:
        CF[i, CF_ALPHA] = math.nan
        CF[i, CF_BETA] = math.nan
        CF[i, CF_E] = math.nan
        CF[i, CF_FOCUS_DT] = math.nan
