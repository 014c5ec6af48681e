"""Beyond the paper: the escape from a local minimum, Tangent Bug style.

The paper's law is local: in a U of overlapping spheres, or behind a wall
wider than the sensor's view, it turns back and forth without getting closer
to T, and a run ends ``stuck``. With ``controller.escape = "follow"`` the mode
machine engages :func:`follow` where that would happen (no progress and
revisiting for 3/4 of the stuck window). The escape is a range-sensor Bug
(Tangent Bug, Kamon, Rivlin and Rimon 1998, after Lumelsky and Stepanov 1987)
on a grid: at a few hertz it works out, over the square of the sensor's reach
around the vehicle, the length of the shortest way to T round the detected
spheres' boundary circles (:func:`plan`: Dijkstra over the grid's cells, what
lies beyond the sensor's reach taken as free, so a way out of the square
costs its straight line to T), and steers along it. Where the way runs along
a boundary it is the Bug's boundary following; where it is open it is the
Bug's motion to T. The escape hands back to the paper's law once T is closer
than it has ever been and its bearing is outside every armed cone (the Bug's
leave rule with the hit point's memory): each hand-back is strictly closer to
T than the last, so the escape cannot return to a minimum it has left.
"""

from __future__ import annotations

import math

from .._compile import jit
from ..geometry import in_arc, wrap
from ..layout import (
    CF_BEST_D,
    CF_BEST_T,
    CF_ESC_AIMX,
    CF_ESC_AIMY,
    CF_ESC_NEXT_T,
    CF_ESC_WAY,
    CF_FOLLOW_D,
    CI_COMPLETED,
    EVT_FOLLOW,
    EVT_LEAVE_FOLLOW,
    MODE_APPROACH,
    MODE_FOLLOW,
    MOTION_STATIC,
    OB_MOTION,
    OB_X,
    OB_Y,
    OF_DT,
    OF_PSI_MO,
    OF_R,
    OI_DETECTED,
    OI_ESC_SEEN,
    P_DACT,
    P_DDET,
    P_FOLLOWC,
    P_KPHEAD,
    P_STUCKW,
    P_V0,
    SIDE_LEFT,
    SIDE_RIGHT,
)
from .events import event
from .monitor import no_progress, revisiting
from .perceive import N_SF, N_SI, SF_GMIN_DT, SF_LOWER, SF_UPPER, SI_ACTIVE

__all__ = ["ENGAGE_FRACTION", "RELEASE_PROGRESS", "PLAN_CELL", "PLAN_PERIOD", "PLAN_MIN_CLEAR",
           "PLAN_CELLS", "N_SF_PLAN", "N_SI_PLAN", "engage", "line_free", "release", "remember",
           "circle", "in_sight", "plan", "follow", "follow_mode"]

# The escape hands back only this much closer to T than it began [m]: any step > 0
# keeps each hand-back strictly closer than the last.
RELEASE_PROGRESS = 0.1
# The escape engages after this fraction of stuck_window without progress, revisiting,
# before the paper's law alone would be declared stuck (half of it engaged on a
# rotated paper run, whose avoidance crawls for 11 s).
ENGAGE_FRACTION = 0.75
# The plan's grid step [m]: a gap the oracle's 0.3 m corridor passes keeps a chain of
# cells PLAN_MIN_CLEAR clear of both sides.
PLAN_CELL = 0.2
# Time between plans [s]; the vehicle flies about 0.4 m of the last one meanwhile.
PLAN_PERIOD = 0.2
# Cells nearer than this to a boundary circle are walls [m] (less where the vehicle
# itself is nearer, so that it can always leave where it is).
PLAN_MIN_CLEAR = 0.1
# The point steered for: the farthest of the way in sight, at most this far along it [m].
PLAN_LOOKAHEAD = 3.0
# Where the clearance is below follow_clearance, a step costs up to 1 + this much
# more, so that the way keeps to the middle of a gap and off the spheres.
PLAN_CLEAR_COST = 3.0
# An edge cell whose line to T crosses a boundary circle seen in this escape starts
# this much dearer [m]: more than any way across the square.
PLAN_BLOCKED_COST = 1000.0
# The plan's square reaches at most this far from the vehicle [m] (D_detect beyond).
PLAN_MAX_REACH = 12.0
# The memory's grid (:func:`memory_costs`): cells of this size [m], as many as the plan's
# square has, centred on T and fixed in the world; its cells within MEMORY_WALL of a
# boundary circle are walls, so that no step between two free cells can cross one
# (half a diagonal step).
MEMORY_CELL = 0.5
MEMORY_WALL = 0.5 * 1.4142135623730951 * MEMORY_CELL
# Cells of the largest square, the width of the guidance's scratch rows in a fleet with
# obstacles (.kernel.guidance_scratch)
PLAN_CELLS = (2 * round(PLAN_MAX_REACH / PLAN_CELL) + 1) ** 2

# The plan's scratch rows, after perception's, one entry per cell: float ...
SF_CLEAR = N_SF  # clearance from the nearest boundary circle [m]
SF_COST = N_SF + 1  # cost to go [m]
SF_MEMORY = N_SF + 2  # the memory grid's cost to go [m]
N_SF_PLAN = N_SF + 3
# ... and int
SI_NEXT = N_SI  # the next cell of the way, -1 for none
SI_HEAP = N_SI + 1  # the heap of cells to settle
SI_POS = N_SI + 2  # a cell's place in the heap, -1 for none
N_SI_PLAN = N_SI + 3


@jit
def engage(CF, CI, P, EV, i, t, px, py, d_t, side):
    """True (and the follow event) when the paper's law would be stuck here: for
    ENGAGE_FRACTION of stuck_window no progress towards T, and revisiting; or for a
    whole stuck_window no progress, revisiting or not."""
    window = ENGAGE_FRACTION * P[i, P_STUCKW]
    if not no_progress(CF, P, i, t, d_t, window):
        return False
    # a loop too wide to revisit within the trail's reach gets nowhere either
    if not (t - CF[i, CF_BEST_T] > P[i, P_STUCKW] or revisiting(CF, CI, P, i, px, py, window)):
        return False
    CF[i, CF_FOLLOW_D] = min(CF[i, CF_BEST_D], d_t)
    CF[i, CF_BEST_T] = t  # the escape gets a whole stuck window of its own
    CF[i, CF_ESC_NEXT_T] = t  # and plans at once
    event(EV, CI, i, t, EVT_FOLLOW, -1, d_t, side)
    return True


@jit
def line_free(P, TGT, OF, i, m, px, py, d_t, scratch_i):
    """True if the straight line from (px, py) [m] towards T, as far as T or the
    sensor's reach, keeps follow_clearance from every detected boundary circle."""
    reach = min(d_t, P[i, P_DDET])
    if d_t < 1e-9:
        return True
    ux = (TGT[i, 0] - px) / d_t
    uy = (TGT[i, 1] - py) / d_t
    c = P[i, P_FOLLOWC]
    for j in range(m):
        if scratch_i[SI_ACTIVE, j] == 0 or not OF[i, j, OF_R] > 0.0:
            continue
        dx = OF[i, j, OF_DT] * math.cos(OF[i, j, OF_PSI_MO])
        dy = OF[i, j, OF_DT] * math.sin(OF[i, j, OF_PSI_MO])
        s = min(reach, max(0.0, dx * ux + dy * uy))  # nearest point of the line
        if math.hypot(dx - s * ux, dy - s * uy) < OF[i, j, OF_R] + c:
            return False
    return True


@jit
def release(CF, CI, P, TGT, OF, EV, i, t, m, px, py, d_t, rel_t, n_groups, scratch_f,
            scratch_i):
    """True (and the leave_follow event) when the escape hands back to the law (the
    Bug's leave rule): T closer than when it began by RELEASE_PROGRESS, the bearing
    to T, rel_t [rad] from the heading, outside every armed group within D_active,
    and the line to T open (:func:`line_free`)."""
    if d_t >= CF[i, CF_FOLLOW_D] - RELEASE_PROGRESS:
        return False
    for g in range(n_groups):
        if (scratch_f[SF_GMIN_DT, g] <= P[i, P_DACT]
                and in_arc(rel_t, scratch_f[SF_LOWER, g], scratch_f[SF_UPPER, g])):
            return False
    if not line_free(P, TGT, OF, i, m, px, py, d_t, scratch_i):
        return False
    event(EV, CI, i, t, EVT_LEAVE_FOLLOW, -1, d_t, 0)
    CI[i, CI_COMPLETED] = 1
    return True


@jit
def remember(OI, i, m):
    """The escape's memory: every obstacle detected now stays in its plan until it
    hands back (OI_ESC_SEEN)."""
    for j in range(m):
        if OI[i, j, OI_DETECTED] != 0:
            OI[i, j, OI_ESC_SEEN] = 1


@jit
def circle(OBS, OI, OF, i, j):
    """Obstacle j's boundary circle in the escape's plan: (x, y, R) [m], R <= 0 where
    it has none. The plan holds what this escape has seen (:func:`remember`): a static
    obstacle where it was seen, gone out of the sensor's reach or not; a moving one
    only while detected."""
    R = OF[i, j, OF_R]
    if (OI[i, j, OI_ESC_SEEN] == 0 or not R > 0.0
            or (OI[i, j, OI_DETECTED] == 0 and OBS[i, j, OB_MOTION] != MOTION_STATIC)):
        return 0.0, 0.0, 0.0
    return OBS[i, j, OB_X], OBS[i, j, OB_Y], R


@jit
def in_sight(OBS, OI, OF, i, m, px, py, qx, qy, wall):
    """True if the segment from (px, py) to (qx, qy) [m] keeps wall [m] off every
    boundary circle of the plan (:func:`circle`)."""
    dx = qx - px
    dy = qy - py
    dd = dx * dx + dy * dy
    for j in range(m):
        ox, oy, R = circle(OBS, OI, OF, i, j)
        if not R > 0.0:
            continue
        cx = ox - px
        cy = oy - py
        s = 0.0 if dd < 1e-18 else min(1.0, max(0.0, (cx * dx + cy * dy) / dd))
        if math.hypot(cx - s * dx, cy - s * dy) < R + wall:
            return False
    return True


@jit
def _put(scratch_i, s, k):
    """Cell k at place s of the indexed heap in the scratch rows (cells in SI_HEAP,
    their places in SI_POS, keyed by SF_COST)."""
    scratch_i[SI_HEAP, s] = k
    scratch_i[SI_POS, k] = s


@jit
def _lower(scratch_f, scratch_i, size, k, c):
    """Cell k's cost lowered to c (pushed if it is not in the heap) and moved up to
    where it belongs; returns the heap's size."""
    scratch_f[SF_COST, k] = c
    s = scratch_i[SI_POS, k]
    if s < 0:
        s = size
        size += 1
    while s > 0:
        up = (s - 1) >> 1
        ku = scratch_i[SI_HEAP, up]
        if scratch_f[SF_COST, ku] <= c:
            break
        _put(scratch_i, s, ku)
        s = up
    _put(scratch_i, s, k)
    return size


@jit
def _pop(scratch_f, scratch_i, size):
    """The cheapest cell, out of the heap: returns (cell, the heap's size)."""
    top = scratch_i[SI_HEAP, 0]
    scratch_i[SI_POS, top] = -1
    size -= 1
    if size > 0:
        k = scratch_i[SI_HEAP, size]
        c = scratch_f[SF_COST, k]
        s = 0
        while True:
            a = 2 * s + 1
            if a >= size:
                break
            if a + 1 < size and (scratch_f[SF_COST, scratch_i[SI_HEAP, a + 1]]
                                 < scratch_f[SF_COST, scratch_i[SI_HEAP, a]]):
                a += 1
            ka = scratch_i[SI_HEAP, a]
            if scratch_f[SF_COST, ka] >= c:
                break
            _put(scratch_i, s, ka)
            s = a
        _put(scratch_i, s, k)
    return top, size


@jit
def _neighbour(a, b, n, q, h):
    """Neighbour q (0-8, 4 the cell itself) of cell (a, b) of an n x n grid of cells of
    h [m]: (its index, or -1 for none, and the step's length [m])."""
    da = q // 3 - 1
    db = q % 3 - 1
    a2 = a + da
    b2 = b + db
    if q == 4 or a2 < 0 or a2 >= n or b2 < 0 or b2 >= n:
        return -1, 0.0
    return a2 * n + b2, h * (1.4142135623730951 if da != 0 and db != 0 else 1.0)


@jit
def _clearances(OBS, OI, OF, i, m, px, py, x0, y0, h, n, far, scratch_f):
    """Each cell's clearance from the boundary circles of the plan (:func:`circle`) into
    SF_CLEAR (set to inf beforehand), as far as ``far`` [m] beyond each circle, on the grid
    of n x n cells of h [m] from (x0, y0) [m]; returns (px, py)'s least clearance [m]."""
    here = math.inf
    for j in range(m):
        ox, oy, R = circle(OBS, OI, OF, i, j)
        if not R > 0.0:
            continue
        here = min(here, math.hypot(ox - px, oy - py) - R)
        reach = R + far
        ia = max(0, int(math.floor((ox - reach - x0) / h)))
        ib = min(n - 1, int(math.ceil((ox + reach - x0) / h)))
        ja = max(0, int(math.floor((oy - reach - y0) / h)))
        jb = min(n - 1, int(math.ceil((oy + reach - y0) / h)))
        for a in range(ia, ib + 1):
            dx = x0 + a * h - ox
            for b in range(ja, jb + 1):
                dy = y0 + b * h - oy
                c = math.sqrt(dx * dx + dy * dy) - R
                k = a * n + b
                if c < scratch_f[SF_CLEAR, k]:
                    scratch_f[SF_CLEAR, k] = c
    return here


@jit
def memory_costs(TGT, OBS, OI, OF, i, m, scratch_f, scratch_i):
    """The length of the shortest way to T round every boundary circle this escape has
    seen (:func:`circle`), from each cell of the memory's grid (SF_MEMORY; inf for a
    wall): Dijkstra from T's cell over a grid of MEMORY_CELL centred on T and fixed in
    the world, its edge cells starting at their straight distance to T (beyond it,
    what has not been seen is free). Returns the grid's side in cells.

    The plan's square moves with the vehicle and forgets what falls out of it: without
    this, an edge cell whose line to T a wall left behind crosses was only "dearer by
    PLAN_BLOCKED_COST", all of them alike, and from the mouth of a U the way out could
    lead back in, and from inside back out. The memory's costs only change when the
    escape sees a new obstacle (finitely often), so between sightings they are one fixed
    map with no minimum but T: a way that follows them cannot come round in a loop."""
    h = MEMORY_CELL
    half = (int(math.sqrt(scratch_f.shape[1] + 0.5)) - 1) // 2
    n = 2 * half + 1
    tx = TGT[i, 0]
    ty = TGT[i, 1]
    x0 = tx - half * h
    y0 = ty - half * h
    for k in range(n * n):
        scratch_f[SF_CLEAR, k] = math.inf
        scratch_f[SF_MEMORY, k] = math.inf
        scratch_i[SI_POS, k] = -1
    _clearances(OBS, OI, OF, i, m, tx, ty, x0, y0, h, n, MEMORY_WALL + h, scratch_f)
    # the costs go in SF_COST while the heap (keyed by SF_COST) runs, then to SF_MEMORY
    for k in range(n * n):
        scratch_f[SF_COST, k] = math.inf
    size = _lower(scratch_f, scratch_i, 0, half * n + half, 0.0)
    for e in range(n):
        for a, b in ((e, 0), (e, n - 1), (0, e), (n - 1, e)):
            k = a * n + b
            if scratch_f[SF_CLEAR, k] >= MEMORY_WALL:
                c = math.hypot(x0 + a * h - tx, y0 + b * h - ty)
                if c < scratch_f[SF_COST, k]:
                    size = _lower(scratch_f, scratch_i, size, k, c)
    while size > 0:
        k, size = _pop(scratch_f, scratch_i, size)
        c = scratch_f[SF_COST, k]
        scratch_f[SF_MEMORY, k] = c
        a = k // n
        b = k - a * n
        for q in range(9):
            k2, step = _neighbour(a, b, n, q, h)
            if k2 < 0 or scratch_f[SF_CLEAR, k2] < MEMORY_WALL:
                continue
            if c + step < scratch_f[SF_COST, k2]:
                size = _lower(scratch_f, scratch_i, size, k2, c + step)
    return n


@jit
def _memory_cost(TGT, i, n, qx, qy, scratch_f):
    """The memory's cost to go from (qx, qy) [m] (:func:`memory_costs`): the least, over
    the memory cells round it, of the cell's cost and the distance to it; inf where all
    of them are walls or it lies off the memory's grid."""
    h = MEMORY_CELL
    half = (n - 1) // 2
    x0 = TGT[i, 0] - half * h
    y0 = TGT[i, 1] - half * h
    a0 = int(math.floor((qx - x0) / h))
    b0 = int(math.floor((qy - y0) / h))
    best = math.inf
    for a in range(a0, a0 + 2):
        for b in range(b0, b0 + 2):
            if 0 <= a < n and 0 <= b < n:
                c = scratch_f[SF_MEMORY, a * n + b]
                if c < math.inf:
                    best = min(best, c + math.hypot(x0 + a * h - qx, y0 + b * h - qy))
    return best


@jit
def plan(CF, P, TGT, OBS, OI, OF, i, m, px, py, scratch_f, scratch_i):
    """The way to T from (px, py) [m] round the boundary circles this escape has seen
    (:func:`circle`): stores the farthest point of it in sight, at most
    PLAN_LOOKAHEAD along it (CF_ESC_AIMX, CF_ESC_AIMY), and whether there is a way
    (CF_ESC_WAY); returns the way's length [m] (inf: walled in).

    The grid is the square of the sensor's reach centred on the vehicle (at most
    PLAN_MAX_REACH, and no more than the scratch rows hold: :func:`plan_cells`),
    cells of PLAN_CELL; a cell is a wall within PLAN_MIN_CLEAR of a boundary
    circle. The cost to go is Dijkstra's from T's cell (when the square holds T)
    and from every edge cell, which starts at its straight distance to T: beyond
    the sensor what this escape has not seen is taken as free, as Tangent Bug
    does; an edge cell whose line to T crosses a boundary circle it has seen
    starts PLAN_BLOCKED_COST dearer (the way out there is known to be longer, by
    how much the square cannot tell: any way out with an open line is taken
    first). Without that, a way that runs out of the square would lead back
    towards a wall the square has left behind, and the escape would swing
    between the two. The
    grid, the costs and the heap live in the scratch rows (SF_CLEAR, SF_COST,
    SI_NEXT, SI_HEAP, SI_POS): nothing is allocated.
    """
    h = PLAN_CELL
    half_max = (int(math.sqrt(scratch_f.shape[1] + 0.5)) - 1) // 2
    half = min(half_max, int(math.ceil(min(P[i, P_DDET], PLAN_MAX_REACH) / h - 1e-9)))
    n = 2 * half + 1
    x0 = px - half * h
    y0 = py - half * h
    tx = TGT[i, 0]
    ty = TGT[i, 1]
    c_pref = max(P[i, P_FOLLOWC], h)
    # T beyond the square: the memory's costs first (they use the rows the square uses next)
    n_mem = 0
    if abs(tx - px) > half * h or abs(ty - py) > half * h:
        n_mem = memory_costs(TGT, OBS, OI, OF, i, m, scratch_f, scratch_i)
    for k in range(n * n):
        scratch_f[SF_CLEAR, k] = math.inf
        scratch_f[SF_COST, k] = math.inf
        scratch_i[SI_NEXT, k] = -1
        scratch_i[SI_POS, k] = -1
    # each cell's clearance from the boundary circles, as far out as it costs anything
    here = _clearances(OBS, OI, OF, i, m, px, py, x0, y0, h, n, c_pref + h, scratch_f)
    wall = min(PLAN_MIN_CLEAR, 0.5 * max(here, 0.0))

    size = 0
    ti = int(round((tx - x0) / h))
    tj = int(round((ty - y0) / h))
    t_cell = ti * n + tj if 0 <= ti < n and 0 <= tj < n else -1
    if t_cell >= 0 and scratch_f[SF_CLEAR, t_cell] >= wall:
        size = _lower(scratch_f, scratch_i, size, t_cell, 0.0)
    for e in range(n):
        for a, b in ((e, 0), (e, n - 1), (0, e), (n - 1, e)):
            k = a * n + b
            if scratch_f[SF_CLEAR, k] >= wall:
                qx = x0 + a * h
                qy = y0 + b * h
                c = math.hypot(qx - tx, qy - ty)
                if not in_sight(OBS, OI, OF, i, m, qx, qy, tx, ty, 0.0):
                    # a boundary seen on the way out: the memory's way round, if it has one
                    c_mem = math.inf
                    if n_mem > 0:
                        c_mem = _memory_cost(TGT, i, n_mem, qx, qy, scratch_f)
                    c = c_mem if c_mem < math.inf else c + PLAN_BLOCKED_COST
                if c < scratch_f[SF_COST, k]:
                    size = _lower(scratch_f, scratch_i, size, k, c)
    start = half * n + half
    while size > 0:
        k, size = _pop(scratch_f, scratch_i, size)
        if k == start:
            break
        c = scratch_f[SF_COST, k]
        a = k // n
        b = k - a * n
        pen_k = max(0.0, 1.0 - scratch_f[SF_CLEAR, k] / c_pref)
        for q in range(9):
            k2, step = _neighbour(a, b, n, q, h)
            if k2 < 0:
                continue
            clear2 = scratch_f[SF_CLEAR, k2]
            if clear2 < wall:
                continue
            pen = 0.5 * (pen_k + max(0.0, 1.0 - clear2 / c_pref))
            c2 = c + step * (1.0 + PLAN_CLEAR_COST * pen)
            if c2 < scratch_f[SF_COST, k2]:
                scratch_i[SI_NEXT, k2] = k
                size = _lower(scratch_f, scratch_i, size, k2, c2)
    if scratch_f[SF_COST, start] == math.inf:
        CF[i, CF_ESC_AIMX] = px
        CF[i, CF_ESC_AIMY] = py
        CF[i, CF_ESC_WAY] = 0.0
        return math.inf
    # the farthest point of the way, up to PLAN_LOOKAHEAD along it, in sight from here:
    # the grid's steps turn by 45 deg, the line of sight cuts their corners
    k = start
    run = 0.0
    aim_x = px
    aim_y = py
    while run < PLAN_LOOKAHEAD and scratch_i[SI_NEXT, k] >= 0:
        k2 = scratch_i[SI_NEXT, k]
        straight = abs(k2 - k) == 1 or abs(k2 - k) == n
        run += h * (1.0 if straight else 1.4142135623730951)
        k = k2
        a = k // n
        qx = x0 + a * h
        qy = y0 + (k - a * n) * h
        if k == t_cell and scratch_f[SF_COST, k] == 0.0:
            qx = tx
            qy = ty
        if not in_sight(OBS, OI, OF, i, m, px, py, qx, qy, wall):
            break
        aim_x = qx
        aim_y = qy
    if k == start:  # on a seed already: straight for T
        aim_x = tx
        aim_y = ty
    elif aim_x == px and aim_y == py:  # the next cell is hidden by a corner: steer for it
        k2 = scratch_i[SI_NEXT, start]
        a = k2 // n
        aim_x = x0 + a * h
        aim_y = y0 + (k2 - a * n) * h
    CF[i, CF_ESC_AIMX] = aim_x
    CF[i, CF_ESC_AIMY] = aim_y
    CF[i, CF_ESC_WAY] = 1.0
    return scratch_f[SF_COST, start]


@jit
def follow(CF, P, OF, i, m, px, py, psi_m, scratch_i):
    """Set point of the escape: towards the plan's point at cruise speed, the body
    turning to face it (the law's interface of :mod:`.laws`); hover where the plan
    found no way.

    Within PLAN_MIN_CLEAR of a boundary circle the direction is bent away from it,
    the more the nearer (all the way out at contact): a vehicle the law has left
    wedged against a sphere, at rest, leaves it before it turns along the way."""
    v0 = P[i, P_V0]
    dx = CF[i, CF_ESC_AIMX] - px
    dy = CF[i, CF_ESC_AIMY] - py
    d = math.hypot(dx, dy)
    if CF[i, CF_ESC_WAY] == 0.0 or d < 1e-6:
        return 0.0, 0.0, False, 0.0, 0.0
    ux = dx / d
    uy = dy / d
    for j in range(m):
        if scratch_i[SI_ACTIVE, j] == 0 or not OF[i, j, OF_R] > 0.0:
            continue
        c = OF[i, j, OF_DT] - OF[i, j, OF_R]
        if c < PLAN_MIN_CLEAR:
            nx = -math.cos(OF[i, j, OF_PSI_MO])  # away from the sphere
            ny = -math.sin(OF[i, j, OF_PSI_MO])
            push = 1.0 - max(c, 0.0) / PLAN_MIN_CLEAR
            out = ux * nx + uy * ny
            if out < push:
                ux += (push - out) * nx
                uy += (push - out) * ny
    u = math.hypot(ux, uy)
    if u < 1e-9:  # pushed off two sides at once: along the way as planned
        ux = dx / d
        uy = dy / d
    else:
        ux /= u
        uy /= u
    omega = P[i, P_KPHEAD] * wrap(math.atan2(uy, ux) - psi_m)
    return v0, omega, False, v0 * ux, v0 * uy


@jit
def follow_mode(CF, CI, P, TGT, OBS, OI, OF, EV, i, t, m, mode, px, py, psi_m, d_t, n_groups,
                side, escape_on, scratch_f, scratch_i):
    """The escape's part of the mode machine: returns (mode, side, engaged); remembers
    what it detects and plans the way every PLAN_PERIOD while engaged.

    The bearing to T is worked out only when the escape is engaged, not at every
    update."""
    if mode == MODE_FOLLOW:
        rel_t = wrap(math.atan2(TGT[i, 1] - py, TGT[i, 0] - px) - psi_m)
        if release(CF, CI, P, TGT, OF, EV, i, t, m, px, py, d_t, rel_t, n_groups, scratch_f,
                   scratch_i):
            return MODE_APPROACH, side, False
        remember(OI, i, m)
        if t >= CF[i, CF_ESC_NEXT_T]:
            plan(CF, P, TGT, OBS, OI, OF, i, m, px, py, scratch_f, scratch_i)
            CF[i, CF_ESC_NEXT_T] = t + PLAN_PERIOD
        return MODE_FOLLOW, side, True
    if escape_on and engage(CF, CI, P, EV, i, t, px, py, d_t, 0):
        for j in range(m):  # a new escape: its memory starts with what is detected now
            OI[i, j, OI_ESC_SEEN] = 0
        remember(OI, i, m)
        plan(CF, P, TGT, OBS, OI, OF, i, m, px, py, scratch_f, scratch_i)
        CF[i, CF_ESC_NEXT_T] = t + PLAN_PERIOD
        # the side the way leaves by, seen from here: the event's side
        psi_t = math.atan2(TGT[i, 1] - py, TGT[i, 0] - px)
        psi_a = math.atan2(CF[i, CF_ESC_AIMY] - py, CF[i, CF_ESC_AIMX] - px)
        fside = SIDE_LEFT if wrap(psi_a - psi_t) >= 0.0 else SIDE_RIGHT
        return MODE_FOLLOW, fside, True
    return mode, side, False
