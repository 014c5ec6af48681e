"""One guidance update of one vehicle: the stages in order."""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import norm_above, wrap
from ..layout import (
    CF_PSI_M,
    CI_MODE,
    CI_SIDE,
    CI_TRACK,
    MODE_APPROACH,
    MODE_AVOID,
    MODE_COAST,
    MODE_CRUISE,
    MODE_FOLLOW,
    P_LAW,
    P_PERC,
    P_SAFETY,
    SAFETY_BRAKE,
    X_PSI,
    X_VX,
    X_VY,
    X_VZ,
    X_X,
    X_Y,
    X_Z,
)
from .altitude import altitude_band, sweep_drift, vertical_barrier
from .escape import follow
from .estimate import estimate, own_estimate
from .laws import LAW_APF, LAW_ORCA, LAW_RELATIVE, LAW_VO, law
from .modes import decide
from .monitor import check_arrival, check_contact, check_stuck, publish
from .motion import move_obstacles
from .perceive import COURSE_MIN_SPEED, observe_all, perceive
from .safety import safety
from .shaping import shape

__all__ = ["guidance"]


@jit
def guidance(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, i, t, quiet, scratch_f, scratch_i):
    """One outer-loop update of vehicle i at time t [s]: move the obstacles to t,
    perceive, monitor contact, decide the mode, the law's set point, shape it,
    monitor progress, publish; the safety layer (:mod:`.safety`) has the last word on the
    set point. The laws without cones (APF, VO, ORCA) skip the mode
    machine's avoid and coast: they cruise until they arrive.

    ``quiet``: a fleet that neither logs nor draws (batches). Obstacles sure to be
    beyond the sensor are not measured (``skip_far`` of :func:`.perceive.perceive`),
    and the readouts only a log or a viewer reads (:func:`.monitor.publish`: each
    obstacle's state and group, the focus and its alpha, beta, e, Dt) are not
    written; nothing the guidance decides reads them.
    ``scratch_f`` (N_SF_PLAN, M) and ``scratch_i`` (N_SI_PLAN, M) are per-update work
    rows (see :mod:`.perceive` and :mod:`.escape`'s plan), M at least the number of
    obstacles (:func:`.kernel.guidance_scratch`).
    """
    px = X[i, X_X]
    py = X[i, X_Y]
    pz = X[i, X_Z]
    vx = X[i, X_VX]
    vy = X[i, X_VY]
    # The heading psi_m of eq. 3 is the body's yaw, as in the paper's figure 15: it is
    # measured, smooth at any speed, and defined at rest (docs/method.md, departure 4); the velocity set
    # point is laid along it, so the course follows the yaw through the velocity loop.
    psi_m = wrap(X[i, X_PSI])
    CF[i, CF_PSI_M] = psi_m
    m = NOBS[i]
    move_obstacles(OBS, NOBS, i, t)
    estimated = P[i, P_PERC] != 0.0
    if estimated:
        # the monitors measure the truth first (the vehicle where it is, each obstacle where
        # it is); from here on the guidance works on the estimate (guidance/estimate.py)
        observe_all(OBS, OI, OF, P, i, m, px, py, pz, psi_m)
        check_contact(CF, CI, P, OBS, TRI, OI, OF, EV, i, t, m, px, py, pz)
        estimate(OBS, OBE, NOBS, P, i, t)
        px, py, pz, vx, vy = own_estimate(P, i, t, px, py, pz, vx, vy)
        seen = OBE
    else:
        seen = OBS
    d_t = math.hypot(TGT[i, 0] - px, TGT[i, 1] - py)
    # arrival and progress also wait for the altitude loop: T may be above or below
    d_reach = max(d_t, abs(TGT[i, 2] - pz))

    kind = int(P[i, P_LAW])
    # the speed is only compared with thresholds: no hypot where the squares tell
    moving = norm_above(vx, vy, COURSE_MIN_SPEED)
    psi_c = math.atan2(vy, vx) if moving else psi_m

    # while the vehicle changes altitude: the band it sweeps, and the vertical barrier
    z_lo, z_hi = altitude_band(CF, CI, P, i, pz, X[i, X_VZ], TGT[i, 2])
    drift = sweep_drift(P, i, math.sqrt(vx * vx + vy * vy), X[i, X_VZ]) if z_lo != z_hi else 0.0
    vertical_barrier(CF, P, seen, NOBS, i, px, py, pz, drift, z_lo != z_hi)
    # the relative law's cones hold the velocity relative to each obstacle, the vehicle's
    # as measured: the relative course it actually flies, so that a course the inner loop's
    # lag has carried back into a cone is seen, and steered out of (an estimate changes
    # from frame to frame: nothing is skipped as sure to stay beyond the sensor)
    n_groups, threat = perceive(CI, P, seen, NOBS, OI, OF, EV, i, t, px, py, pz, psi_m, psi_c,
                                moving, d_t, kind == LAW_RELATIVE, vx, vy,
                                quiet and not estimated, scratch_f, scratch_i, z_lo, z_hi, drift)
    if not estimated:
        check_contact(CF, CI, P, OBS, TRI, OI, OF, EV, i, t, m, px, py, pz)
    if kind == LAW_APF or kind == LAW_VO or kind == LAW_ORCA:
        mode = CI[i, CI_MODE]
        if (mode == MODE_AVOID or mode == MODE_COAST or mode == MODE_APPROACH
                or mode == MODE_FOLLOW):
            mode = MODE_CRUISE
        mode = check_arrival(CF, CI, P, EV, i, t, mode, d_reach, vx, vy)
        track = -1
        side = 0
    else:
        mode, track, side = decide(CF, CI, P, TGT, seen, OI, OF, EV, i, t, m, px, py, psi_m,
                                   threat, n_groups, d_reach, vx, vy, scratch_f, scratch_i)
    if mode == MODE_FOLLOW:  # the escape's set point, the same for every law
        v_cmd, omega, along_heading, vx_sp, vy_sp = follow(CF, P, OF, i, m, px, py, psi_m,
                                                           scratch_i)
    else:
        v_cmd, omega, along_heading, vx_sp, vy_sp = law(
            kind, X, P, TGT, seen, OI, OF, i, m, px, py, psi_m, mode, track, side,
            n_groups, d_t, scratch_f, scratch_i)
    # the paper's avoid and coast fly the tracked cone's edge at the speed of eq. 24,
    # which slows with the clearance: their barrier on it holds inside its cone
    edge_tracking = mode == MODE_AVOID or mode == MODE_COAST
    shape(CF, P, seen, OF, i, m, psi_m, moving, track, edge_tracking, kind == LAW_RELATIVE,
          vx, vy, v_cmd, omega, along_heading, vx_sp, vy_sp, scratch_f, scratch_i)
    # beyond the paper: the set point's last check, against every obstacle's shape (as
    # the guidance knows it: the estimate, where it flies on one)
    if P[i, P_SAFETY] == SAFETY_BRAKE:
        safety(X, CF, P, TGT, seen, OF, i, t, m)
    check_stuck(CF, CI, P, seen, EV, i, t, m, mode, px, py, vx, vy, psi_m, d_reach)
    if not quiet:
        publish(CF, CI, OI, OF, i, m, mode, track, side, scratch_f, scratch_i)
    CI[i, CI_MODE] = mode
    CI[i, CI_TRACK] = track
    CI[i, CI_SIDE] = side
