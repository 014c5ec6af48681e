"""Column layout of the kernel's arrays, written down once.

The kernel works on plain float64/int64 arrays, one row per vehicle, so one
call advances one vehicle or ten thousand through the same code. These
integer constants name the columns; the kernel and :mod:`.simulate` are the
only readers.
"""

from __future__ import annotations

# --- physical state X[i, :] (eq. 1), world frame, Euler angles in [rad] -----
X_X, X_Y, X_Z, X_VX, X_VY, X_VZ = 0, 1, 2, 3, 4, 5
X_PHI, X_THETA, X_PSI, X_DPHI, X_DTHETA, X_DPSI = 6, 7, 8, 9, 10, 11
N_X = 12

# --- per-vehicle parameters P[i, :] -----------------------------------------
(
    P_RMC, P_MASS, P_IX, P_IY, P_IZ, P_G, P_L, P_B, P_D, P_JR, P_WMIN, P_WMAX, P_TILT,
    P_KPV, P_KIV, P_KPATT, P_KPRATE, P_KPYAW, P_KPYAWRATE, P_KPALT, P_KPCLIMB, P_KICLIMB,
    P_MAXCLIMB, P_MAXU4,
    P_K1, P_K2, P_DDET, P_DACT, P_V0, P_VMAX, P_WMAXYAW, P_MARGIN, P_GUARD, P_KPHEAD,
    P_KPPOS, P_ARRR, P_ARRV, P_STUCKW, P_STUCKP, P_MAXACC,
    P_DT, P_CTRL_EVERY, P_LOG_EVERY, P_NSTEPS, P_HALT,
    # derived once per vehicle so the integrator never divides (see Fleet.set_params)
    P_INV_M, P_A_PHI, P_G_PHI, P_U_PHI, P_A_TH, P_G_TH, P_U_TH, P_A_PSI, P_U_PSI, P_TAN_TILT,
    P_BARRIER,
    # the guidance law (LAW_* of guidance.laws) and the other laws' parameters
    P_LAW, P_APF_REP, P_VO_TAU, P_VO_MARGIN,
    # the escape beyond the paper and the stuck rule (see core/guidance/escape.py, monitor.py)
    P_ESCAPE, P_STUCKR, P_FOLLOWC,
    # the relative law's least relative speed and barrier clearance (core/guidance/laws.py, shaping.py)
    P_REL_VMIN, P_REL_CLEAR,
    # derived once per vehicle: the rate loop's gains to torque over l, Ix / l kp_rate and
    # Iy / l kp_rate (core/inner_loop.py; two divisions fewer per physics step)
    P_RATE_PHI, P_RATE_TH,
    # the safety layer after the shaping (core/guidance/safety.py): SAFETY_* below
    P_SAFETY,
    # wind (core/wind.py): 1.0 when set; the airframe's drag over the mass, c / m [1/m]
    # per world axis; the steady wind [m/s]; the gusts' axes (cos, sin of the flight
    # direction); the seed; from P_GUST, GUST_COEFFS coefficients per gust axis u, v, w
    P_WIND, P_AIRX, P_AIRY, P_AIRZ, P_WSX, P_WSY, P_WSZ, P_GUST_C, P_GUST_S, P_WSEED,
) = range(78)
P_GUST = 78
# the perception (core/guidance/estimate.py): 1.0 when the guidance flies on an estimate;
# its seed; the noise (standard deviations) of the own position [m] and velocity [m/s];
# of each obstacle's centre [m], its bias (x, y, z) [m], of its radius [m] and the
# radius's bias [m], of its velocity [m/s] and that bias (x, y, z) [m/s]; the latency [s],
# the frame period [s] (0: a frame every guidance update) and the probability that an
# obstacle is missed in a frame
(
    P_PERC, P_PSEED, P_NPOS, P_NVEL, P_NOBP, P_BOBX, P_BOBY, P_BOBZ, P_NOBR, P_BOBR, P_NOBV,
    P_BOBVX, P_BOBVY, P_BOBVZ, P_LAT, P_FRAME, P_MISS,
) = range(P_GUST + 21, P_GUST + 21 + 17)
N_P = P_GUST + 21 + 17

# --- controller float state CF[i, :] ----------------------------------------
(
    CF_PSI_CMD, CF_VSPX, CF_VSPY, CF_OMEGA, CF_SPEED_CMD, CF_IVX, CF_IVY, CF_IVZ,
    CF_BEST_D, CF_BEST_T, CF_MIN_CLEAR, CF_PATH, CF_ARRIVE_T, CF_ALPHA, CF_BETA, CF_E,
    CF_FOCUS_DT, CF_CLEAR, CF_W1, CF_W2, CF_W3, CF_W4, CF_PSI_M, CF_END_T, CF_AFFX, CF_AFFY,
    CF_TRAIL_NEXT_T, CF_FOLLOW_D,
    # the vertical barrier (core/guidance/altitude.py): the lowest and highest altitude
    # [m] the altitude loop may aim at (-inf and inf while the vehicle holds its altitude),
    # and the target's altitude [m] when the guidance last looked (NaN: not yet)
    CF_ZFLOOR, CF_ZCEIL, CF_ZT_SEEN,
    # bounds on the climb-rate set point [m/s] the inner loop obeys (-inf, inf: none; the
    # safety layer holds both at 0 to stop a climb or a descent), and the safety layer's
    # record: guidance updates at which it overrode the set point, the first time it did
    # [s] (-1: never)
    CF_VZ_MIN, CF_VZ_MAX, CF_SAFE_N, CF_SAFE_T,
    # the wind at the vehicle [m/s] over this guidance period (core/wind.py; 0 without)
    CF_WX, CF_WY, CF_WZ,
) = range(38)
# the trail: N_TRAIL past positions (x, y), one every 2 stuck_window / N_TRAIL, a ring
N_TRAIL = 80
CF_TRAIL = 38
# the escape's plan (core/guidance/escape.py), after the trail: the point it steers
# for (x, y) [m], when it plans again [s], and 1.0 when its last plan found a way (0.0:
# none, the vehicle is walled in)
CF_ESC_AIMX = CF_TRAIL + 2 * N_TRAIL
CF_ESC_AIMY = CF_ESC_AIMX + 1
CF_ESC_NEXT_T = CF_ESC_AIMX + 2
CF_ESC_WAY = CF_ESC_AIMX + 3
# the stuck rule's section (core/guidance/monitor.py): each local minimum of the distance
# to T (found with a hysteresis of SECTION_HYSTERESIS) is a crossing; its state is kept
# in a ring of N_CROSS crossings, CROSS_W floats each: time [s], position (x, y) [m],
# velocity (vx, vy) [m/s], heading [rad], mode. While a minimum is sought, the lowest
# distance so far [m] and the state there (the candidate, CROSS_W floats) are kept; while
# a maximum is sought, the highest distance. After the ring, the time [s] the newest
# crossing's state was first found recurring since the last progress (0: not since,
# any time not after the last progress is stale).
N_CROSS = 32
CROSS_W = 7
CF_SEC_EXT = CF_ESC_AIMX + 4
CF_SEC_CAND = CF_SEC_EXT + 1
CF_CROSS = CF_SEC_CAND + CROSS_W
CF_SEC_REC = CF_CROSS + N_CROSS * CROSS_W
# the gust filters' states (core/wind.py), (x1, x2) per gust axis u, v, w
CF_GUST = CF_SEC_REC + 1
N_CF = CF_GUST + 6

# --- controller int state CI[i, :] ------------------------------------------
(
    CI_MODE, CI_TRACK, CI_SIDE, CI_OUTCOME, CI_COMPLETED, CI_STEP, CI_FOCUS, CI_NEV,
    CI_NLOG, CI_EV_LOST, CI_LOG_LOST, CI_TRAIL_N,
    # the stuck rule's section: crossings recorded so far, and 0 while a minimum of the
    # distance to T is sought (1: a maximum)
    CI_CROSS_N, CI_SEC_SEEK,
    # 1 while the vehicle changes altitude (core/guidance/altitude.py): its target, when
    # set, was at another altitude; the guidance looks over the band the vehicle sweeps
    CI_VERTICAL,
) = range(15)
N_CI = 15

# --- obstacles OBS[i, j, :] and their guidance state ------------------------
# One row per sphere or vertical cylinder; a mesh obstacle is packed as the
# stack of cylinders that covers it (one row each, see quadavoid_app.shapes).
# Where obstacle j is now (at the last guidance update) and how fast it moves:
# centre (sphere) or axis (cylinder) [m], R_ob [m], velocity [m/s] ...
OB_X, OB_Y, OB_Z, OB_R = 0, 1, 2, 3
OB_VX, OB_VY, OB_VZ = 4, 5, 6
# ... and its motion (guidance.motion): MOTION_*; its position at t = 0; for a path,
# the speed [m/s], 1 to loop, the number of waypoints ...
OB_MOTION, OB_X0, OB_Y0, OB_Z0, OB_SPEED, OB_LOOP, OB_NWP = 7, 8, 9, 10, 11, 12, 13
# ... its shape: SHAPE_SPHERE or SHAPE_CYLINDER, and a cylinder's bottom and top faces,
# altitudes [m] now (guidance.motion moves them with OB_Z) ...
OB_SHAPE, OB_BASE, OB_TOP = 14, 15, 16
# ... and for a path the waypoints as offsets from the first, (dx, dy, dz) from OB_WP on
OB_WP = 17
MAX_WAYPOINTS = 8
# ... and for a mesh's covering column, its own triangles (core/facets.py): the first
# row of the fleet's triangle table that reaches the column's height band and how many
# (0: not a mesh; collision and clearance are then the row's shape's)
OB_TRI0 = OB_WP + 3 * MAX_WAYPOINTS
OB_NTRI = OB_TRI0 + 1
N_OB = OB_NTRI + 1

MOTION_STATIC, MOTION_VELOCITY, MOTION_PATH = range(3)
# another vehicle of the scene (core/swarm.py): put where it is, with its velocity, before
# each guidance update; the obstacle motion above leaves it where it was put
MOTION_VEHICLE = 3
# a vehicle's row: the share of the avoidance of it that this vehicle takes (0.5 with
# reciprocity, 1 for all of it); in the column a path's speed takes, unused by a vehicle
OB_SHARE = OB_SPEED
SHAPE_SPHERE, SHAPE_CYLINDER = 0, 1

OI_DETECTED, OI_SIDE_MEM, OI_STATE, OI_COLLIDING, OI_GROUP, OI_CLEARED = range(6)
# the escape's memory (core/guidance/escape.py): 1 once detected during this escape
OI_ESC_SEEN = 6
N_OI = 7

# OF_DT, OF_R: distance to the section's centre in the plane and the section's
# radius (what the planar law sees); OF_D3, OF_RB: range and boundary radius in
# 3D, so that OF_D3 - OF_RB is the clearance (vehicle surface to obstacle surface).
# OF_LOOK_X, OF_LOOK_Y, OF_LOOK_DT: where the vehicle last measured the obstacle and
# its planar distance there, for skipping it while it stays beyond the sensor
# (guidance.perceive; 0 for OF_LOOK_DT: measure it at the next update).
OF_DT, OF_ALPHA, OF_BETA, OF_PSI_MO, OF_R, OF_D3, OF_RB, OF_LOOK_X, OF_LOOK_Y, OF_LOOK_DT = range(10)
N_OF = 10

# --- events EV[i, k, :] -----------------------------------------------------
EV_T, EV_TYPE, EV_OBSTACLE, EV_VALUE, EV_SIDE = range(5)
N_EV = 5

# --- logged samples LG[i, k, :] ---------------------------------------------
(
    LG_T, LG_X, LG_Y, LG_Z, LG_VX, LG_VY, LG_VZ, LG_ROLL, LG_PITCH, LG_YAW, LG_SPEED,
    LG_YAW_RATE, LG_MODE, LG_OBSTACLE, LG_ALPHA, LG_BETA, LG_E, LG_CLEARANCE,
    LG_OMEGA_CMD, LG_SPEED_CMD, LG_DT, LG_HEADING, LG_W1, LG_W2, LG_W3, LG_W4,
) = range(26)
N_LG = 26

# --- enumerations -----------------------------------------------------------
MODE_CRUISE, MODE_AVOID, MODE_COAST, MODE_APPROACH, MODE_ARRIVED, MODE_FOLLOW = range(6)
MODE_NAMES = ("cruise", "avoid", "coast", "approach", "arrived", "follow")

OUT_NONE, OUT_ARRIVED, OUT_COLLIDED, OUT_STUCK, OUT_TIMEOUT = range(5)

(
    EVT_DETECT, EVT_ACTIVATE, EVT_LEAVE_CONE, EVT_COMPLETE, EVT_ARRIVE, EVT_COLLISION, EVT_STUCK,
    EVT_FOLLOW, EVT_LEAVE_FOLLOW,
) = range(9)
EVENT_NAMES = ("detect", "activate", "leave_cone", "complete", "arrive", "collision", "stuck",
               "follow", "leave_follow")

ESCAPE_NAMES = ("none", "follow")

SAFETY_OFF, SAFETY_BRAKE = range(2)
SAFETY_NAMES = ("off", "brake")

# Drawn state of an obstacle, as the guidance sees it.
OBS_UNSEEN, OBS_DETECTED, OBS_THREAT, OBS_TRACKED, OBS_CLEARED = range(5)
OBSTACLE_STATE_NAMES = ("unseen", "detected", "threat", "tracked", "cleared")

SIDE_LEFT, SIDE_RIGHT = 1, -1
