"""One guidance update of one vehicle: the stages in order."""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import wrap
from ..layout import CF_PSI_M, CI_MODE, CI_SIDE, CI_TRACK, X_PSI, X_VX, X_VY, X_X, X_Y
from .laws import LAW_THANH2018, law
from .modes import decide
from .monitor import check_contact, check_stuck, publish
from .perceive import perceive
from .shaping import shape

__all__ = ["guidance"]


@jit
def guidance(X, CF, CI, P, TGT, OBS, NOBS, OI, OF, EV, i, t, scratch_f, scratch_i):
    """One outer-loop update of vehicle i at time t [s]: perceive, monitor contact,
    decide the mode, the law's set point, shape it, monitor progress, publish.

    ``scratch_f`` (N_SF, M) and ``scratch_i`` (N_SI, M) are per-update work rows
    (see :mod:`.perceive`), M at least the number of obstacles.
    """
    px = X[i, X_X]
    py = X[i, X_Y]
    speed = math.hypot(X[i, X_VX], X[i, X_VY])
    # The heading psi_m of eq. 3 is the body's yaw, as in the paper's figure 15: it is
    # measured, smooth at any speed, and defined at rest (SPEC 3.4); the velocity set
    # point is laid along it, so the course follows the yaw through the velocity loop.
    psi_m = wrap(X[i, X_PSI])
    CF[i, CF_PSI_M] = psi_m
    m = NOBS[i]
    d_t = math.hypot(TGT[i, 0] - px, TGT[i, 1] - py)

    n_groups, threat = perceive(CI, P, OBS, NOBS, OI, OF, EV, i, t, px, py, psi_m,
                                scratch_f, scratch_i)
    check_contact(CF, CI, OI, OF, EV, i, t, m)
    mode, track, side = decide(CF, CI, P, OI, OF, EV, i, t, m, threat, d_t, speed,
                               scratch_f, scratch_i)
    v_cmd, omega, along_heading, vx_sp, vy_sp = law(
        LAW_THANH2018, X, P, TGT, OBS, OI, OF, i, m, px, py, psi_m, mode, track, side,
        n_groups, d_t, scratch_f, scratch_i)
    shape(CF, P, OF, i, m, psi_m, v_cmd, omega, along_heading, vx_sp, vy_sp,
          scratch_f, scratch_i)
    check_stuck(CF, CI, P, EV, i, t, mode, d_t)
    publish(CF, CI, OI, OF, i, m, mode, track, side, scratch_f, scratch_i)
    CI[i, CI_MODE] = mode
    CI[i, CI_TRACK] = track
    CI[i, CI_SIDE] = side
