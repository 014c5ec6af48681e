"""Several vehicles in one scene: they advance in lockstep and see each other.

A scene of N vehicles is N consecutive rows of the fleet's arrays. Each vehicle
keeps, after its own obstacle rows, some rows for the other vehicles (its
*neighbour slots*): spheres of the other's radius R_mc,j, so that with its own
radius the boundary is R_mc,i + R_mc,j, moving at the other's current velocity
(shared state, as by broadcast). Their motion kind is ``MOTION_VEHICLE``: the
obstacle motion of the guidance leaves them where this module puts them, before
each guidance update. Everything else (perception, the laws, the shaping, the
safety layer, the contact monitor in 3D) treats them as the moving spheres they are.
Each row also carries the share of the avoidance the vehicle takes
(``OB_SHARE``): with ``controller.reciprocity = "reciprocal"`` a half, as in the
reciprocal velocity obstacles of van den Berg, Lin and Manocha (2008) and ORCA
(2011), for the laws that use velocities (core/guidance/laws.py); with "full" all
of it, as of any moving obstacle.

Lockstep: at every physics step, first every vehicle of the scene whose guidance
update or sample is due runs it (all of them reading the others' states at the
same instant, since an update writes only its own vehicle's rows), then every
vehicle that flies on takes its physics step. A vehicle that halts at its outcome
stays where it stopped, seen at rest.

Neighbours: a scene of up to ``GRID_FROM`` vehicles gives every vehicle a slot for
each other (all pairs, fixed). A larger scene gives each ``NEIGHBOURS`` slots,
filled at each guidance update from a uniform grid in the plane (cells as wide as
the farthest reach, hashed; a counting sort, O(N)): the vehicles within reach
(D_detect and both radii, 3D), nearest first, a slot freed once its vehicle is
beyond reach by ``REACH_HYSTERESIS``. The row the mode machine tracks keeps its
vehicle. A vehicle that enters a slot is new to it: the slot's guidance memory is
cleared.

Events and samples that name a neighbour slot are written with the vehicle's
number in its scene instead, as ``-2 - k`` (``vehicle_code``): a slot may hold
another vehicle later, the number stays.
"""

from __future__ import annotations

import math

import numpy as np

from ._compile import borrow, jit
from .guidance.events import event
from .inner_loop import physics_step
from .kernel import _advance_one, time_out, updates_due
from .layout import (
    CF_END_T,
    CI_NEV,
    CI_NLOG,
    CI_OUTCOME,
    CI_STEP,
    CI_TRACK,
    EV_OBSTACLE,
    EV_T,
    EV_TYPE,
    EV_VALUE,
    EVT_COLLISION,
    LG_OBSTACLE,
    MOTION_VEHICLE,
    N_CF,
    N_P,
    N_X,
    OB_BASE,
    OB_MOTION,
    OB_R,
    OB_SHAPE,
    OB_SHARE,
    OB_TOP,
    OB_VX,
    OB_VY,
    OB_VZ,
    OB_X,
    OB_X0,
    OB_Y,
    OB_Y0,
    OB_Z,
    OB_Z0,
    OF_D3,
    OF_LOOK_DT,
    OF_RB,
    OUT_COLLIDED,
    OUT_NONE,
    P_CTRL_EVERY,
    P_DDET,
    P_HALT,
    P_LOG_EVERY,
    P_NSTEPS,
    P_RMC,
    SHAPE_SPHERE,
    X_VX,
    X_VY,
    X_VZ,
    X_X,
    X_Y,
    X_Z,
)

__all__ = ["GRID_FROM", "NEIGHBOURS", "REACH_HYSTERESIS", "PARK", "V_FIRST", "V_COUNT",
           "V_SLOT0", "V_NSLOT", "V_RECIP", "N_V", "slots_for", "vehicle_code",
           "vehicle_of_code", "advance_scenes", "reach"]

GRID_FROM = 32
"""Scenes of more vehicles than this find each vehicle's neighbours in a grid."""
NEIGHBOURS = 24
"""Neighbour slots of each vehicle in a scene larger than GRID_FROM."""
REACH_HYSTERESIS = 1.0
"""A neighbour leaves its slot this far beyond the reach [m] (no flicker at the edge)."""
PARK = 1.0e6
"""Where an empty slot is kept [m]: farther than any sensor, so nothing sees it."""

# The scene's table VEH[i, :], one row per fleet row (int64)
V_FIRST, V_COUNT, V_SLOT0, V_NSLOT, V_RECIP = range(5)
N_V = 5


def slots_for(count: int) -> int:
    """Neighbour slots of each vehicle of a scene of ``count`` vehicles."""
    return count - 1 if count <= GRID_FROM + 1 else NEIGHBOURS


def vehicle_code(k: int) -> int:
    """How events and samples name vehicle k of the scene (an obstacle row is >= 0,
    none is -1)."""
    return -2 - k


def vehicle_of_code(code: int) -> int:
    """The vehicle of the scene that ``code`` names, -1 if it names none."""
    return -2 - code if code <= -2 else -1


@jit
def reach(P, i, r_other):
    """How near [m] (3D, centre to centre) another vehicle of radius r_other [m] must be
    for vehicle i to hold it in a slot: its sensor's range beyond both radii."""
    return P[i, P_DDET] + P[i, P_RMC] + r_other


@jit
def _halted(CI, P, i):
    return P[i, P_HALT] != 0.0 and CI[i, CI_OUTCOME] != OUT_NONE


@jit
def _park(OBS, i, j):
    OBS[i, j, OB_X] = PARK
    OBS[i, j, OB_Y] = PARK
    OBS[i, j, OB_Z] = 0.0
    OBS[i, j, OB_X0] = PARK
    OBS[i, j, OB_Y0] = PARK
    OBS[i, j, OB_Z0] = 0.0
    OBS[i, j, OB_BASE] = 0.0
    OBS[i, j, OB_TOP] = 0.0
    OBS[i, j, OB_VX] = 0.0
    OBS[i, j, OB_VY] = 0.0
    OBS[i, j, OB_VZ] = 0.0


@jit
def _forget(OI, OF, i, j):
    """Slot row j of vehicle i holds a vehicle new to it: no memory of the one before."""
    for c in range(OI.shape[2]):
        OI[i, j, c] = 0
    OF[i, j, OF_LOOK_DT] = 0.0


@jit
def see_others(X, CI, P, OBS, VEH, VOCC, i):
    """Put vehicle i's neighbour slots where their vehicles are now: position, radius,
    velocity (zero for one halted at its outcome) and the share of the avoidance
    vehicle i takes (OB_SHARE: 0.5 with reciprocity, unless the other has halted; the
    laws that use velocities read it, core/guidance/laws.py)."""
    s0 = VEH[i, V_SLOT0]
    recip = VEH[i, V_RECIP] != 0
    for k in range(VEH[i, V_NSLOT]):
        j = s0 + k
        o = VOCC[i, k]
        OBS[i, j, OB_MOTION] = MOTION_VEHICLE
        OBS[i, j, OB_SHAPE] = SHAPE_SPHERE
        if o < 0:
            _park(OBS, i, j)
            continue
        x = X[o, X_X]
        y = X[o, X_Y]
        z = X[o, X_Z]
        OBS[i, j, OB_X] = x
        OBS[i, j, OB_Y] = y
        OBS[i, j, OB_Z] = z
        OBS[i, j, OB_X0] = x
        OBS[i, j, OB_Y0] = y
        OBS[i, j, OB_Z0] = z
        OBS[i, j, OB_BASE] = z
        OBS[i, j, OB_TOP] = z
        OBS[i, j, OB_R] = P[o, P_RMC]
        if _halted(CI, P, o):  # it stays where it stopped: this vehicle does all
            OBS[i, j, OB_VX] = 0.0
            OBS[i, j, OB_VY] = 0.0
            OBS[i, j, OB_VZ] = 0.0
            OBS[i, j, OB_SHARE] = 1.0
        else:
            OBS[i, j, OB_VX] = X[o, X_VX]
            OBS[i, j, OB_VY] = X[o, X_VY]
            OBS[i, j, OB_VZ] = X[o, X_VZ]
            OBS[i, j, OB_SHARE] = 0.5 if recip else 1.0


@jit
def _distance(X, a, b):
    dx = X[a, X_X] - X[b, X_X]
    dy = X[a, X_Y] - X[b, X_Y]
    dz = X[a, X_Z] - X[b, X_Z]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@jit
def _cell(v, size):
    return int(math.floor(v / size))


@jit
def _bucket(cx, cy, mask):
    # a hash of the cell (two large odd multipliers): distinct cells may share a bucket,
    # and the distance test below sorts them out
    return ((cx * 73856093) ^ (cy * 19349663)) & mask


@jit
def build_grid(X, first, count, size, head, items, mask):
    """The scene's vehicles by bucket of their planar cell (a counting sort):
    bucket b's vehicles are items[head[b]:head[b + 1]] (scene numbers)."""
    n_b = mask + 1
    for b in range(n_b + 1):
        head[b] = 0
    for k in range(count):
        i = first + k
        b = _bucket(_cell(X[i, X_X], size), _cell(X[i, X_Y], size), mask)
        head[b + 1] += 1
    for b in range(n_b):
        head[b + 1] += head[b]
    fill = head[:n_b].copy()
    for k in range(count):
        i = first + k
        b = _bucket(_cell(X[i, X_X], size), _cell(X[i, X_Y], size), mask)
        items[fill[b]] = k
        fill[b] += 1


@jit
def assign_slots(X, CI, P, OI, OF, VEH, VOCC, i, size, head, items, mask, mark, stamp):
    """Vehicle i's neighbour slots from the grid (scenes larger than GRID_FROM): a
    neighbour beyond reach leaves its slot; each vehicle within reach not yet held
    takes a free slot, or the slot of the farthest held one if it is nearer (never the
    tracked row's)."""
    first = VEH[i, V_FIRST]
    s0 = VEH[i, V_SLOT0]
    n_slot = VEH[i, V_NSLOT]
    track = CI[i, CI_TRACK]
    for k in range(n_slot):
        o = VOCC[i, k]
        if o < 0:
            continue
        if _distance(X, i, o) > reach(P, i, P[o, P_RMC]) + REACH_HYSTERESIS and s0 + k != track:
            VOCC[i, k] = -1
            _forget(OI, OF, i, s0 + k)
        else:
            mark[o - first] = stamp
    mark[i - first] = stamp
    cx = _cell(X[i, X_X], size)
    cy = _cell(X[i, X_Y], size)
    for ax in range(cx - 1, cx + 2):
        for ay in range(cy - 1, cy + 2):
            b = _bucket(ax, ay, mask)
            for q in range(head[b], head[b + 1]):
                k = items[q]
                if mark[k] == stamp:
                    continue
                o = first + k
                if _cell(X[o, X_X], size) != ax or _cell(X[o, X_Y], size) != ay:
                    continue
                d = _distance(X, i, o)
                if d > reach(P, i, P[o, P_RMC]):
                    continue
                mark[k] = stamp
                slot = -1
                far = d
                for s in range(n_slot):
                    held = VOCC[i, s]
                    if held < 0:
                        slot = s
                        break
                    if s0 + s != track:
                        dh = _distance(X, i, held)
                        if dh > far:
                            far = dh
                            slot = s
                if slot >= 0:
                    VOCC[i, slot] = o
                    _forget(OI, OF, i, s0 + slot)


@jit
def _relabel(CF, CI, P, EV, LG, VEH, VOCC, i, nev0, nlog0):
    """Events and samples written since (nev0, nlog0) that name a neighbour slot name
    its vehicle instead (:func:`vehicle_code`). A collision with a vehicle halted at
    its outcome is that vehicle's collision too."""
    s0 = VEH[i, V_SLOT0]
    end = s0 + VEH[i, V_NSLOT]
    first = VEH[i, V_FIRST]
    for k in range(min(nev0, CI[i, CI_NEV]), CI[i, CI_NEV]):
        j = int(EV[i, k, EV_OBSTACLE])
        if s0 <= j < end:
            o = VOCC[i, j - s0]
            EV[i, k, EV_OBSTACLE] = -2 - (o - first) if o >= 0 else -1
            if o >= 0 and EV[i, k, EV_TYPE] == EVT_COLLISION and _halted(CI, P, o):
                # struck where it stopped (its guidance runs no more): a collision of both
                event(EV, CI, o, EV[i, k, EV_T], EVT_COLLISION, -2 - (i - first),
                      EV[i, k, EV_VALUE], 0)
                CI[o, CI_OUTCOME] = OUT_COLLIDED
                CF[o, CF_END_T] = EV[i, k, EV_T]
    for k in range(min(nlog0, CI[i, CI_NLOG]), CI[i, CI_NLOG]):
        j = int(LG[i, k, LG_OBSTACLE])
        if s0 <= j < end:
            o = VOCC[i, j - s0]
            LG[i, k, LG_OBSTACLE] = -2 - (o - first) if o >= 0 else -1


@jit
def _separation(OF, VEH, VOCC, SEP, i):
    """The least clearance to another vehicle, from the update just made (3D)."""
    s0 = VEH[i, V_SLOT0]
    for k in range(VEH[i, V_NSLOT]):
        if VOCC[i, k] >= 0:
            SEP[i] = min(SEP[i], OF[i, s0 + k, OF_D3] - OF[i, s0 + k, OF_RB])


@jit
def _grid_size(P, first, count):
    """The grid's cell width [m]: the farthest any vehicle of the scene reaches."""
    r_max = 0.0
    for k in range(count):
        r_max = max(r_max, P[first + k, P_RMC])
    size = 1.0
    for k in range(count):
        size = max(size, reach(P, first + k, r_max))
    return size


@jit
def _advance_scene(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, VEH, VOCC, SEP, first,
                   count, n_steps, scratch_f, scratch_i, Xf, CFf, Pf):
    grid = VEH[first, V_NSLOT] < count - 1
    n_b = 1
    while n_b < 2 * count:
        n_b *= 2
    mask = n_b - 1
    head = np.zeros(n_b + 1, dtype=np.int64)
    items = np.zeros(count, dtype=np.int64)
    mark = np.zeros(count, dtype=np.int64)
    go = np.zeros(count, dtype=np.int64)
    stamp = 0
    size = _grid_size(P, first, count)
    for _ in range(n_steps):
        built = False
        flying = 0
        for k in range(count):
            i = first + k
            go[k] = 0
            if _halted(CI, P, i):
                continue
            step = CI[i, CI_STEP]
            ctrl_phase = step % int(P[i, P_CTRL_EVERY])
            log_phase = step % int(P[i, P_LOG_EVERY])
            if ctrl_phase == 0:
                if grid:
                    if not built:
                        build_grid(X, first, count, size, head, items, mask)
                        built = True
                    stamp += 1
                    assign_slots(X, CI, P, OI, OF, VEH, VOCC, i, size, head, items, mask, mark,
                                 stamp)
                see_others(X, CI, P, OBS, VEH, VOCC, i)
            if ctrl_phase == 0 or log_phase == 0:
                nev0 = CI[i, CI_NEV]
                nlog0 = CI[i, CI_NLOG]
                flies = updates_due(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, i,
                                    step, ctrl_phase, log_phase, scratch_f, scratch_i)
                _relabel(CF, CI, P, EV, LG, VEH, VOCC, i, nev0, nlog0)
                if ctrl_phase == 0:
                    _separation(OF, VEH, VOCC, SEP, i)
                if not flies:
                    continue
            go[k] = 1
            flying += 1
        if flying == 0:
            break
        for k in range(count):
            if go[k] == 0:
                continue
            i = first + k
            physics_step(Xf, i * N_X, CFf, i * N_CF, Pf, i * N_P, 1, TGT[i, 2])
            CI[i, CI_STEP] += 1
            if CI[i, CI_STEP] >= P[i, P_NSTEPS] and CI[i, CI_OUTCOME] == OUT_NONE:
                time_out(X, CF, CI, P, LG, LD, OF, NOBS, i, CI[i, CI_STEP])


@jit
def advance_scenes(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, scratch_f, scratch_i,
                   n_steps, SCN, VEH, VOCC, SEP):
    """Advance every scene by up to ``n_steps`` physics steps, one scene after another:
    a scene of one vehicle exactly as :func:`.kernel.advance` flies it, a scene of
    several in lockstep, each seeing the others (see the module's docstring).

    ``SCN`` (n_scenes, 2): each scene's first fleet row and its number of vehicles;
    ``VEH`` (n, N_V) each row's scene and slots; ``VOCC`` (n, slots) the fleet row
    each slot holds (-1: none); ``SEP`` (n,) the least clearance [m] from each vehicle to
    another so far, kept up to date. The other arrays as :func:`.kernel.advance`'s.
    """
    _scenes(borrow(X), borrow(CF), borrow(CI), borrow(P), borrow(TGT), borrow(OBS), borrow(OBE),
            borrow(NOBS), borrow(TRI), borrow(OI), borrow(OF), borrow(EV), borrow(LG), borrow(LD),
            borrow(scratch_f), borrow(scratch_i), n_steps, borrow(SCN), borrow(VEH), borrow(VOCC),
            borrow(SEP))


@jit
def _scenes(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, scratch_f, scratch_i, n_steps,
            SCN, VEH, VOCC, SEP):
    Xf = X.reshape(X.size)
    CFf = CF.reshape(CF.size)
    Pf = P.reshape(P.size)
    for s in range(SCN.shape[0]):
        first = SCN[s, 0]
        count = SCN[s, 1]
        if count == 1:
            _advance_one(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, first, n_steps,
                         scratch_f, scratch_i, Xf, CFf, Pf)
        else:
            _advance_scene(X, CF, CI, P, TGT, OBS, OBE, NOBS, TRI, OI, OF, EV, LG, LD, VEH, VOCC, SEP,
                           first, count, n_steps, scratch_f, scratch_i, Xf, CFf, Pf)

