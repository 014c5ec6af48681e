"""What the guidance reports: events, outcomes, collision, arrival, stuck, readouts."""

from __future__ import annotations

import math

from .._compile import jit
from ..facets import EXACT_REACH, surface_distance
from ..geometry import in_arc, norm_below, wrap
from ..layout import (
    CF_ALPHA,
    CF_ARRIVE_T,
    CF_BEST_D,
    CF_BEST_T,
    CF_BETA,
    CF_CLEAR,
    CF_CROSS,
    CF_E,
    CF_FOCUS_DT,
    CF_MIN_CLEAR,
    CF_SEC_CAND,
    CF_SEC_EXT,
    CF_SEC_REC,
    CF_TRAIL,
    CF_TRAIL_NEXT_T,
    CI_COMPLETED,
    CI_CROSS_N,
    CI_FOCUS,
    CI_OUTCOME,
    CI_SEC_SEEK,
    CI_TRAIL_N,
    CROSS_W,
    EVT_ARRIVE,
    EVT_COLLISION,
    EVT_STUCK,
    MODE_APPROACH,
    MODE_ARRIVED,
    MODE_AVOID,
    MODE_COAST,
    MODE_CRUISE,
    MODE_FOLLOW,
    MOTION_STATIC,
    N_CROSS,
    N_TRAIL,
    OB_MOTION,
    OB_NTRI,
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
    P_CTRL_EVERY,
    P_DT,
    P_RMC,
    P_STUCKP,
    P_STUCKR,
    P_STUCKW,
    SIDE_LEFT,
    SIDE_RIGHT,
)
from .events import event, set_outcome
from .perceive import SF_ALPHA, SF_HALF, SF_LOWER, SF_UPPER, SI_ACTIVE, SI_GROUP

__all__ = ["STUCK_WINDOWS", "STUCK_HOLD", "check_contact", "check_arrival", "check_stuck", "no_progress",
           "revisiting", "at_rest", "recurs", "recurs_held", "section", "record_trail", "publish"]


@jit
def check_contact(CF, CI, P, OBS, TRI, OI, OF, EV, i, t, m, px, py, pz):
    """Collision with any obstacle's boundary and the clearance min(Dt - R) [m], in 3D
    (OF_D3 and OF_RB; in the paper's plane they are Dt and R). A mesh's covering
    column that is within EXACT_REACH of the vehicle is measured against the mesh's
    own triangles (:func:`..facets.surface_distance`, vehicle at (px, py, pz) [m]):
    the covering contains the mesh, so the clearance it gives is a lower bound, and
    the exact one decides contact."""
    min_clear = math.inf
    for j in range(m):
        dt = OF[i, j, OF_D3]
        R = OF[i, j, OF_RB]
        clear = dt - R
        if OBS[i, j, OB_NTRI] > 0.0 and clear < EXACT_REACH:
            clear = surface_distance(OBS, TRI, i, j, px, py, pz) - P[i, P_RMC]
            dt = clear + R
        if clear < min_clear:
            min_clear = clear
        if clear < 0.0:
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


# Among obstacles that move, the stuck rule waits this many stuck_windows without
# progress before it declares a run stuck (revisiting), and twice as many without
# revisiting (a loop too wide for the trail's reach). Among obstacles at rest the
# system is deterministic and autonomous, and the rule looks for the state itself
# recurring instead (see :func:`check_stuck`). The escape's engage keeps its own
# fraction of one stuck_window (escape.py).
STUCK_WINDOWS = 5.0
# The section whose crossings are compared: local minima of the distance to T, found
# with this hysteresis [m] (smaller wiggles are not minima: hovering makes none).
SECTION_HYSTERESIS = 0.05
# At rest: within this radius [m] of every place the trail holds from the last
# stuck_window, and slower than REST_SPEED [m/s] now.
REST_RADIUS = 0.02
REST_SPEED = 0.01
# A crossing's state recurs when the mode is the same and the position is within
# CYCLE_POSITION [m] (plus the way flown in one guidance period, the crossing's own
# uncertainty), the velocity within CYCLE_SPEED [m/s] and the heading within
# CYCLE_HEADING [rad]; the period, measured twice, within CYCLE_PERIOD of itself
# (plus two guidance periods).
CYCLE_POSITION = 0.01
CYCLE_SPEED = 0.05
CYCLE_HEADING = math.radians(2.0)
CYCLE_PERIOD = 0.02
# A recurring state is stuck once it has kept recurring for this many stuck_windows
# with no progress: found recurring that long ago already, and recurring again now. A
# cycle can shadow one that does not hold it, to a fraction of a millimetre for laps,
# and then leave (30-50 fields 73 and 358 of benchmarks/bench_clutter.py recurred for
# 201 and 217 s and arrive at 380 and 430 s); no tolerance on the laps tells it apart,
# only how long it lasts (docs/method.md, departure 3).
STUCK_HOLD = 15.0
# Why a run was declared stuck, in its stuck event's side: at rest, a state that kept
# recurring, or no progress for STUCK_WINDOWS stuck_windows (among movers, or with the
# escape engaged)
STUCK_AT_REST, STUCK_RECURRING, STUCK_NO_PROGRESS = 1, 2, 3


@jit
def _any_moving(OBS, i, m):
    """True if any of vehicle i's m obstacles moves."""
    for j in range(m):
        if OBS[i, j, OB_MOTION] != MOTION_STATIC:
            return True
    return False


@jit
def at_rest(CF, CI, P, i, px, py, vx, vy):
    """True if the vehicle is slower than REST_SPEED now and has stayed within
    REST_RADIUS of (px, py) [m] for the last stuck_window (every trail position
    of that window)."""
    if not norm_below(vx, vy, REST_SPEED):
        return False
    n = CI[i, CI_TRAIL_N]
    dt_sample = 2.0 * P[i, P_STUCKW] / N_TRAIL
    ages = int(P[i, P_STUCKW] / dt_sample)
    if n < ages:
        return False
    r2 = REST_RADIUS * REST_RADIUS
    for age in range(ages):
        k = (n - 1 - age) % N_TRAIL
        dx = CF[i, CF_TRAIL + 2 * k] - px
        dy = CF[i, CF_TRAIL + 2 * k + 1] - py
        if dx * dx + dy * dy > r2:
            return False
    return True


@jit
def _same_state(CF, i, a, b, dt_ctrl):
    """True if vehicle i's crossings starting at CF columns a and b hold the same
    state (see CYCLE_POSITION)."""
    if CF[i, a + 6] != CF[i, b + 6]:  # the mode
        return False
    va = math.hypot(CF[i, a + 3], CF[i, a + 4])
    vb = math.hypot(CF[i, b + 3], CF[i, b + 4])
    tol = CYCLE_POSITION + max(va, vb) * dt_ctrl
    if math.hypot(CF[i, a + 1] - CF[i, b + 1], CF[i, a + 2] - CF[i, b + 2]) > tol:
        return False
    if math.hypot(CF[i, a + 3] - CF[i, b + 3], CF[i, a + 4] - CF[i, b + 4]) > CYCLE_SPEED:
        return False
    return abs(wrap(CF[i, a + 5] - CF[i, b + 5])) <= CYCLE_HEADING


@jit
def _cross_col(k):
    """First CF column of crossing k (counted from the first; the ring holds the last
    N_CROSS)."""
    return CF_CROSS + CROSS_W * (k % N_CROSS)


@jit
def recurs(CF, CI, P, i):
    """True if the newest crossing's state recurs: for some number n of crossings a
    period, the crossings n and 2n back, both after the last progress, hold the state
    of the newest (and the one n back that of the one 2n back), and the period is the
    same twice (see CYCLE_PERIOD). A deterministic law among obstacles at rest that
    comes back to the same state flies the same cycle again; two periods that match
    the newest bound the drift of a cycle that creeps on."""
    n_all = CI[i, CI_CROSS_N]
    last = n_all - 1
    dt_ctrl = P[i, P_DT] * P[i, P_CTRL_EVERY]
    t_best = CF[i, CF_BEST_T]
    now = _cross_col(last)
    for n in range(1, (N_CROSS - 1) // 2 + 1):
        if last - 2 * n < 0:
            return False
        b1 = _cross_col(last - n)
        b2 = _cross_col(last - 2 * n)
        if CF[i, b2] <= t_best:
            return False  # two periods of n would reach back before the last progress
        p1 = CF[i, now] - CF[i, b1]
        p2 = CF[i, b1] - CF[i, b2]
        if (abs(p1 - p2) <= CYCLE_PERIOD * p1 + 2.0 * dt_ctrl
                and _same_state(CF, i, now, b1, dt_ctrl)
                and _same_state(CF, i, b1, b2, dt_ctrl)
                and _same_state(CF, i, now, b2, dt_ctrl)):
            return True
    return False


@jit
def recurs_held(CF, P, i, t):
    """Called when the newest crossing's state recurs (:func:`recurs`) at t [s]: True
    if it was found recurring STUCK_HOLD stuck_windows ago or earlier, with no progress
    since; else the first such time since the last progress is kept."""
    if CF[i, CF_SEC_REC] <= CF[i, CF_BEST_T]:  # none since the last progress
        CF[i, CF_SEC_REC] = t
    return t - CF[i, CF_SEC_REC] >= STUCK_HOLD * P[i, P_STUCKW]


@jit
def _keep_state(CF, i, col, t, px, py, vx, vy, psi_m, mode):
    """Vehicle i's state into CF columns col... (a crossing's layout)."""
    CF[i, col] = t
    CF[i, col + 1] = px
    CF[i, col + 2] = py
    CF[i, col + 3] = vx
    CF[i, col + 4] = vy
    CF[i, col + 5] = psi_m
    CF[i, col + 6] = mode


@jit
def section(CF, CI, i, t, mode, px, py, vx, vy, psi_m, d_t):
    """Follow the distance to T, d_t [m], for its local minima (SECTION_HYSTERESIS):
    True when one is confirmed, its state (kept when it was reached) then the newest
    crossing of the ring."""
    if CI[i, CI_SEC_SEEK] == 0:
        if d_t < CF[i, CF_SEC_EXT]:
            CF[i, CF_SEC_EXT] = d_t
            _keep_state(CF, i, CF_SEC_CAND, t, px, py, vx, vy, psi_m, mode)
            return False
        if d_t <= CF[i, CF_SEC_EXT] + SECTION_HYSTERESIS:
            return False
        col = _cross_col(CI[i, CI_CROSS_N])
        for c in range(CROSS_W):
            CF[i, col + c] = CF[i, CF_SEC_CAND + c]
        CI[i, CI_CROSS_N] += 1
        CI[i, CI_SEC_SEEK] = 1
        CF[i, CF_SEC_EXT] = d_t
        return True
    if d_t > CF[i, CF_SEC_EXT]:
        CF[i, CF_SEC_EXT] = d_t
    elif d_t < CF[i, CF_SEC_EXT] - SECTION_HYSTERESIS:
        CI[i, CI_SEC_SEEK] = 0
        CF[i, CF_SEC_EXT] = d_t
        _keep_state(CF, i, CF_SEC_CAND, t, px, py, vx, vy, psi_m, mode)
    return False


@jit
def check_stuck(CF, CI, P, OBS, EV, i, t, m, mode, px, py, vx, vy, psi_m, d_t):
    """Stuck (docs/method.md, departure 3): the vehicle can make no progress.

    Among obstacles at rest, after a stuck_window without stuck_progress [m] towards
    T: it hovers at rest (:func:`at_rest`), or the state at a local minimum of the
    distance to T recurs (:func:`recurs`) with no progress over the cycles compared,
    and has kept recurring for STUCK_HOLD stuck_windows (:func:`recurs_held`); a
    detour or a drift that travels is never stuck, however long it takes. Among
    obstacles that move, and also while the escape is engaged (its plan, remade as the
    vehicle moves, need not bring back one state: it can swing in a patch for ever):
    for STUCK_WINDOWS stuck_windows no progress, and revisiting (see
    :func:`revisiting`); or for twice as long no progress, revisiting or not. The
    stuck event's side tells which rule ended the run (STUCK_AT_REST ...)."""
    record_trail(CF, CI, P, i, t, px, py)
    crossed = section(CF, CI, i, t, mode, px, py, vx, vy, psi_m, d_t)
    if mode == MODE_ARRIVED:
        CF[i, CF_BEST_D] = d_t
        CF[i, CF_BEST_T] = t
        return
    window = P[i, P_STUCKW]
    if not no_progress(CF, P, i, t, d_t, window):
        return
    moving = _any_moving(OBS, i, m)
    reason = 0
    if ((moving or mode == MODE_FOLLOW) and t - CF[i, CF_BEST_T] > STUCK_WINDOWS * window
            and (t - CF[i, CF_BEST_T] > 2.0 * STUCK_WINDOWS * window
                 or revisiting(CF, CI, P, i, px, py, window))):
        reason = STUCK_NO_PROGRESS
    elif moving:
        return
    elif at_rest(CF, CI, P, i, px, py, vx, vy):
        reason = STUCK_AT_REST
    elif crossed and recurs(CF, CI, P, i) and recurs_held(CF, P, i, t):
        reason = STUCK_RECURRING
    else:
        return
    event(EV, CI, i, t, EVT_STUCK, -1, d_t, reason)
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
