"""Solvability oracle: is T reachable in the plane, and how long is the shortest path?

Outside the kernel, exactly (no grid), in the flight plane:

- the plane is the start's altitude, and each obstacle is the circle it cuts
  there (:func:`plane_circles`: a sphere's section, a cylinder's or a mesh
  column's boundary circle R = R_mc + R_ob where the plane meets it), as the
  planar law sees it; the oracle is for obstacles at rest, and says nothing
  about a field where any obstacle moves;
- the corridor: a path may pass between two boundary circles only where the gap
  between them is at least ``corridor`` wide (two circles closer than that are
  joined by a wall along the line between their centres); it may touch the
  circles themselves;
- solvable: such a path from the start to T exists (neither lies inside a
  boundary circle, and T is not closed off by circles and walls);
- shortest: the length of the shortest such path, which is made of straight
  segments tangent to the circles (from the start, to T, and the four common
  tangents of each pair of circles) joined by arcs of the circles: Dijkstra
  (``scipy.sparse.csgraph``) over the tangent points of the tangent
  visibility graph, a segment counting when it enters no circle and crosses
  no wall, an arc when no other circle overlaps it and no wall leaves the
  circle on it. The length is exact to rounding.

:func:`solvabilities` judges many fields at once with array operations (a
batch's block of rows costs a few microseconds a field).

:func:`local_minima` checks the other way round that a run which ended
``stuck`` was in a true local minimum of its law: flown on past its stuck
event (the run is deterministic, so it is the same flight continued) for
three more stuck windows, it stays below the stuck rule's rate of progress
(no more than 3 stuck_progress closer to T than it had ever been before)
and does not arrive; and the straight line from where it stopped to T is blocked by a
boundary circle (where that line is open, nothing but the law's own
hesitation stops it).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .core import Fleet, Scenario
from .core import layout as L
from .core._compile import jit
from .core.layout import N_OB
from .core.sections import pack_rows, section

__all__ = ["CORRIDOR", "LocalMinimum", "Solvability", "local_minima", "plane_circle_arrays",
           "plane_circles", "plane_circles_of",
           "solvabilities", "solvability", "solvability_of_circles"]

CORRIDOR = 0.3
"""Least gap between two boundary circles a path may pass through by default [m]."""

Circle = tuple[float, float, float]
Problem = tuple[Sequence[float], Sequence[float], Sequence[Circle] | np.ndarray]
"""One field for :func:`solvabilities`: start (x, y), T (x, y) and circles (x, y, R) [m]."""

_TWO_PI = 2.0 * math.pi
_TOUCH = 1e-9
"""Relative slack of "outside a circle": a tangent segment touches its circles."""
_BUDGET = 2_000_000
"""Edges a chunk of fields may hold (about 50 MB)."""


@dataclass(frozen=True)
class Solvability:
    """What the oracle found for one scenario."""

    solvable: bool
    """T is reachable from the start through the free plane."""
    shortest: float | None
    """Length of the shortest such path in [m]; None when T is not reachable."""
    straight: float
    """Straight-line distance from start to T in [m]."""
    turned: float | None = None
    """Angle the shortest path turns through along the circles' arcs in [rad]
    (the sum of its arcs' angles); None when T is not reachable."""


def plane_circles(sc: Scenario) -> tuple[Circle, ...]:
    """The boundary circles (x, y, R) [m] the obstacles cut in the plane of the
    start's altitude, with the vehicle's radius included; obstacles the plane
    misses are left out.

    Raises:
        ValueError: an obstacle moves (the oracle is for obstacles at rest).
    """
    return plane_circles_of([sc])[0]


def plane_circles_of(scenarios: Sequence[Scenario]) -> list[tuple[Circle, ...]]:
    """:func:`plane_circles` of many scenarios at once (the same circles).

    Raises:
        ValueError: an obstacle moves.
    """
    return [tuple((x, y, r) for x, y, r in c.tolist()) for c in plane_circle_arrays(scenarios)]


def plane_circle_arrays(scenarios: Sequence[Scenario]) -> list[np.ndarray]:
    """:func:`plane_circles_of` as one array (n, 3) of x, y, R [m] per scenario: a batch
    judges a block of fields without a tuple per circle (the many small objects it would
    make cost more than the oracle itself when they set off Python's garbage collector).

    Raises:
        ValueError: an obstacle moves.
    """
    rows: list[tuple[float, ...]] = []
    ends = []
    for sc in scenarios:
        z, r_mc = float(sc.start[2]), float(sc.vehicle.radius)
        for o in sc.obstacles:
            if o.moving:
                raise ValueError(f"the solvability oracle needs obstacles at rest; {o.id} moves")
            rows.extend((*row, z, r_mc) for row in o.rows())
        ends.append(len(rows))
    if not rows:
        return [np.zeros((0, 3)) for _ in scenarios]
    a = np.array(rows, dtype=float)
    packed = np.zeros((1, len(rows), N_OB))
    pack_rows(a[:, :7], packed[0])
    circles = np.stack([a[:, 1], a[:, 2], _cut_rows(packed, a[:, 7], a[:, 8])], axis=1)
    out, first = [], 0
    for end in ends:
        c = circles[first:end]
        out.append(c[c[:, 2] > 0.0])
        first = end
    return out


def _section_radii(packed: np.ndarray, z: float, r_mc: float) -> np.ndarray:
    """The radius [m] of each packed obstacle row's section at altitude z [m] (0: missed)."""
    n = packed.shape[1]
    return _cut_rows(packed, np.full(n, float(z)), np.full(n, float(r_mc)))


@jit
def _cut_rows(packed, z, r_mc):
    """The radius [m] of each packed obstacle row j's section at altitude z[j] [m] for a
    vehicle of radius r_mc[j] [m] (0: missed)."""
    out = np.zeros(packed.shape[1])
    for j in range(packed.shape[1]):
        out[j] = section(packed, 0, j, 0.0, z[j], r_mc[j])[0]
    return out


def solvability(sc: Scenario, *, corridor: float = CORRIDOR) -> Solvability:
    """Shortest planar path from ``sc.start`` to ``sc.target`` around the obstacles'
    circles in the flight plane (:func:`plane_circles`); see the module's docstring.

    Args:
        sc: The scenario, its obstacles at rest.
        corridor: Least gap between two boundary circles the path may pass through [m].

    Raises:
        ValueError: an obstacle moves.
    """
    return solvability_of_circles(sc.start[:2], sc.target[:2], plane_circles(sc),
                                  corridor=corridor)


def solvability_of_circles(start: Sequence[float], target: Sequence[float],
                           circles: Sequence[Circle], *,
                           corridor: float = CORRIDOR) -> Solvability:
    """As :func:`solvability`, from the start (x, y) and T (x, y) [m] and the
    boundary circles (x, y, R) [m] themselves."""
    return solvabilities([(start, target, circles)], corridor=corridor, turned=True)[0]


def solvabilities(problems: Sequence[Problem], *, corridor: float = CORRIDOR,
                  turned: bool = False) -> list[Solvability]:
    """:func:`solvability_of_circles` for many fields at once (the same answers).

    Args:
        problems: (start (x, y), T (x, y), circles (x, y, R)) per field [m].
        corridor: Least gap between two circles a path may pass through [m].
        turned: Also give each path's turning angle (:attr:`Solvability.turned`),
            which walks every path back (slower).
    """
    if corridor < 0.0 or not math.isfinite(corridor):
        raise ValueError(f"corridor must be a finite width of 0 m or more, not {corridor}")
    # fields share one array, padded with circles of radius 0 (none), in order of
    # size, each chunk within _BUDGET edges (a large field goes alone)
    order = sorted(range(len(problems)), key=lambda k: len(problems[k][2]))
    found: dict[int, Solvability] = {}
    chunk: list[int] = []
    for n, k in enumerate(order):
        chunk.append(k)
        m = len(problems[k][2])
        following = len(problems[order[n + 1]][2]) if n + 1 < len(order) else None
        if following is None or (len(chunk) + 1) * _edge_room(following) > _BUDGET:
            found.update(zip(chunk, _solve_chunk([problems[c] for c in chunk], m, corridor,
                                                 turned), strict=True))
            chunk = []
    return [found[k] for k in range(len(problems))]


def _edge_room(m: int) -> int:
    """Edges a field of m circles may have: the candidate segments (start-T, two
    tangents from each of the start and T to each circle, four common tangents per
    pair) and an arc per tangent point."""
    return 1 + 4 * m + 2 * m * (m - 1) + m * (4 + 4 * m)


def _solve_chunk(problems: Sequence[Problem], m: int, corridor: float,
                 turned: bool) -> list[Solvability]:
    """The tangent visibility graphs of a chunk of fields (at most m circles each), as
    one sparse graph of one component per field, and one Dijkstra over it."""
    F = len(problems)
    C = np.zeros((F, m, 3))  # padded with circles of radius 0, which count as none
    for row, (_, _, circles) in enumerate(problems):
        if len(circles):
            C[row, :len(circles)] = circles
    S = np.array([p[0][:2] for p in problems], dtype=float).reshape(F, 2)
    T = np.array([p[1][:2] for p in problems], dtype=float).reshape(F, 2)
    seg_a, seg_b = _segment_nodes(m)
    rows, cols, weights, counts, free, nodes, circle = _edges(S, T, C, float(corridor),
                                                              seg_a, seg_b)
    used = np.arange(rows.shape[1])[None, :] < counts[:, None]
    starts = np.concatenate([[0], np.cumsum(nodes)[:-1]])
    offset = starts[:, None]
    total = int(nodes.sum())
    # csgraph reads a stored zero as no edge: a zero-length step (a tangent point
    # shared by two tangents, a start on a circle) keeps the least positive length
    w = np.maximum(weights[used], np.finfo(float).tiny)
    graph = csr_matrix((w, ((rows + offset)[used], (cols + offset)[used])), shape=(total, total))
    pred = None
    if turned:
        dist, pred, _ = dijkstra(graph, directed=False, indices=starts, min_only=True,
                                 return_predecessors=True)
    else:
        dist = dijkstra(graph, directed=False, indices=starts, min_only=True)
    straight = np.hypot(T[:, 0] - S[:, 0], T[:, 1] - S[:, 1])
    out = []
    for f in range(F):
        shortest = float(dist[starts[f] + 1])
        if not (free[f] and math.isfinite(shortest)):
            out.append(Solvability(False, None, float(straight[f])))
            continue
        turn = (_turned(pred, dist, int(starts[f]), circle[f], C[f, :, 2]) if pred is not None
                else None)
        out.append(Solvability(True, max(shortest, float(straight[f])), float(straight[f]), turn))
    return out


@functools.lru_cache(maxsize=64)
def _segment_nodes(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Node pairs of the candidate segments of a field of m circles.

    Nodes: 0 the start, 1 T, then ns = 4 + 4m tangent points per circle i
    (node 2 + ns i + slot: slots 0-1 the tangents from the start, 2-3 from T,
    4 + 4j + t the four common tangents with circle j, t = 0, 1 outer, 2, 3 inner).
    """
    ns = 4 + 4 * m
    a, b = [0], [1]
    for i in range(m):
        for s in range(4):  # from the start (slots 0, 1) or T (slots 2, 3)
            a.append(s // 2)
            b.append(2 + ns * i + s)
    for i in range(m):
        for j in range(i + 1, m):
            for t in range(4):
                a.append(2 + ns * i + 4 + 4 * j + t)
                b.append(2 + ns * j + 4 + 4 * i + t)
    return np.array(a, dtype=np.int64), np.array(b, dtype=np.int64)


def _turned(pred: np.ndarray, dist: np.ndarray, first: int, circle: np.ndarray,
            radii: np.ndarray) -> float:
    """Sum of the arc angles [rad] along the path to T of the field whose nodes start
    at ``first`` (``circle``: each of its nodes' circle, -1 for the start and T)."""
    turn = 0.0
    node = first + 1
    while node != first and pred[node] >= 0:
        prev = int(pred[node])
        a, b = circle[node - first], circle[prev - first]
        if a >= 0 and a == b:
            turn += (dist[node] - dist[prev]) / radii[a]
        node = prev
    return float(turn)


@jit
def _wrap(a):
    """An angle [rad] into [0, 2 pi)."""
    return a - _TWO_PI * math.floor(a / _TWO_PI)


@jit
def _crosses(px, py, qx, qy, ax, ay, bx, by):
    """Segments p-q and a-b cross at a point inside both."""
    o1 = (qx - px) * (ay - py) - (qy - py) * (ax - px)
    o2 = (qx - px) * (by - py) - (qy - py) * (bx - px)
    o3 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    o4 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
    return o1 * o2 < 0.0 and o3 * o4 < 0.0


@jit
def _length(px, py, qx, qy):
    """Length of segment p-q [m] (at least 1e-150 m)."""
    dx, dy = qx - px, qy - py
    return math.sqrt(max(dx * dx + dy * dy, 1e-300))


@jit
def _clear(px, py, qx, qy, x, y, r, ok, wall_i, wall_j, n_walls):
    """Segment p-q [m] enters none of the circles (x, y, r) [m] marked ok (touching
    allowed) and crosses none of the first n_walls walls (the centre line of two
    disjoint circles too close, wall_i[w] to wall_j[w])."""
    dx, dy = qx - px, qy - py
    dd = max(dx * dx + dy * dy, 1e-300)
    for i in range(x.shape[0]):
        if not ok[i]:
            continue
        cx, cy = x[i] - px, y[i] - py
        u = min(1.0, max(0.0, (cx * dx + cy * dy) / dd))
        ex, ey = u * dx - cx, u * dy - cy
        if ex * ex + ey * ey < r[i] * r[i] * (1.0 - _TOUCH):
            return False
    for w in range(n_walls):
        i, j = wall_i[w], wall_j[w]
        if _crosses(px, py, qx, qy, x[i], y[i], x[j], y[j]):
            return False
    return True


@jit
def _edges(S, T, C, corridor, seg_a, seg_b):
    """The edges (node, node, length [m]) of each field's tangent visibility graph.

    S, T: (F, 2) start and T [m]; C: (F, M, 3) circles (x, y, R) [m], R = 0 for none;
    seg_a, seg_b: the candidate segments' nodes (:func:`_segment_nodes`).
    Returns rows, cols, weights (F, E), the count of edges per field (F,),
    whether the start and T lie outside every circle (F,), the count of nodes
    per field (F,) and each node's circle (F, NN; -1 for the start, 0, and T, 1).
    """
    F, M = C.shape[0], C.shape[1]
    NS = 4 + 4 * M
    NN = 2 + M * NS
    K = seg_a.shape[0]
    E = K + M * NS
    rows = np.zeros((F, E), dtype=np.int64)
    cols = np.zeros((F, E), dtype=np.int64)
    weights = np.zeros((F, E))
    counts = np.zeros(F, dtype=np.int64)
    free = np.ones(F, dtype=np.bool_)
    nodes = np.zeros(F, dtype=np.int64)
    circle = np.full((F, NN), -1, dtype=np.int64)
    ok = np.zeros(M, dtype=np.bool_)
    ang = np.empty(NN)
    X = np.empty(NN)
    Y = np.empty(NN)
    end = np.zeros(NN, dtype=np.bool_)
    here = np.zeros(NS, dtype=np.int64)
    wall_i = np.zeros(M * M, dtype=np.int64)
    wall_j = np.zeros(M * M, dtype=np.int64)
    compact = np.zeros(NN, dtype=np.int64)
    phi = np.zeros((M, M))
    half = np.zeros((M, M))
    closed = np.zeros((M, M), dtype=np.bool_)
    for f in range(F):
        x, y, r = C[f, :, 0], C[f, :, 1], C[f, :, 2]
        for i in range(M):
            ok[i] = r[i] > 0.0
        for i in range(M):  # a circle inside another changes nothing (of two equal ones: the later)
            for j in range(M):
                if i != j and ok[i] and ok[j]:
                    d = math.hypot(x[j] - x[i], y[j] - y[i])
                    if d + r[i] <= r[j] and (r[j] > r[i] or j < i):
                        ok[i] = False
        for i in range(M):
            if ok[i]:
                for P in (S[f], T[f]):
                    if math.hypot(P[0] - x[i], P[1] - y[i]) < r[i] * (1.0 - _TOUCH):
                        free[f] = False
        for i in range(M):
            for j in range(M):
                closed[i, j] = False
                if j == i or not (ok[i] and ok[j]):
                    continue
                d = math.hypot(x[j] - x[i], y[j] - y[i])
                gap = d - r[i] - r[j]
                phi[i, j] = math.atan2(y[j] - y[i], x[j] - x[i])
                closed[i, j] = gap < corridor
                half[i, j] = 0.0
                if gap < 0.0:  # circle j covers this much of circle i's boundary about phi
                    c = (d * d + r[i] * r[i] - r[j] * r[j]) / (2.0 * d * r[i])
                    half[i, j] = math.acos(max(-1.0, min(1.0, c)))
        n_walls = 0
        for i in range(M):
            for j in range(i + 1, M):
                if closed[i, j] and half[i, j] == 0.0:
                    wall_i[n_walls], wall_j[n_walls] = i, j
                    n_walls += 1
        X[0], Y[0], X[1], Y[1] = S[f, 0], S[f, 1], T[f, 0], T[f, 1]
        circle[f, 0] = -1
        circle[f, 1] = -1
        if _clear(X[0], Y[0], X[1], Y[1], x, y, r, ok, wall_i, wall_j, n_walls):
            # the straight line is open: nothing around the circles is shorter
            rows[f, 0], cols[f, 0], weights[f, 0] = 0, 1, _length(X[0], Y[0], X[1], Y[1])
            counts[f] = 1
            nodes[f] = 2
            continue
        ang[:] = np.nan
        for i in range(M):
            if not ok[i]:
                continue
            for s in range(2):
                P = S[f] if s == 0 else T[f]
                dp = math.hypot(P[0] - x[i], P[1] - y[i])
                if dp >= r[i]:
                    beta = math.acos(min(1.0, r[i] / dp))
                    base = math.atan2(P[1] - y[i], P[0] - x[i])
                    ang[2 + NS * i + 2 * s] = base + beta
                    ang[2 + NS * i + 2 * s + 1] = base - beta
            for j in range(i + 1, M):
                if not ok[j]:
                    continue
                d = math.hypot(x[j] - x[i], y[j] - y[i])
                gap = d - r[i] - r[j]
                a_out = math.acos(max(-1.0, min(1.0, (r[i] - r[j]) / d)))
                for t, sign in ((0, 1.0), (1, -1.0)):  # outer tangents: same side of both
                    ang[2 + NS * i + 4 + 4 * j + t] = phi[i, j] + sign * a_out
                    ang[2 + NS * j + 4 + 4 * i + t] = phi[i, j] + sign * a_out
                if gap >= 0.0:  # inner tangents: opposite sides
                    a_in = math.acos(min(1.0, (r[i] + r[j]) / d))
                    for t, sign in ((2, 1.0), (3, -1.0)):
                        ang[2 + NS * i + 4 + 4 * j + t] = phi[i, j] + sign * a_in
                        ang[2 + NS * j + 4 + 4 * i + t] = phi[i, j] + sign * a_in + math.pi
        for n in range(2, NN):
            if not math.isnan(ang[n]):
                i = (n - 2) // NS
                ang[n] = _wrap(ang[n])
                X[n] = x[i] + r[i] * math.cos(ang[n])
                Y[n] = y[i] + r[i] * math.sin(ang[n])
        end[:] = False
        e = 0
        for k in range(K):
            a, b = seg_a[k], seg_b[k]
            if (a >= 2 and math.isnan(ang[a])) or (b >= 2 and math.isnan(ang[b])):
                continue
            if _clear(X[a], Y[a], X[b], Y[b], x, y, r, ok, wall_i, wall_j, n_walls):
                rows[f, e], cols[f, e], weights[f, e] = a, b, _length(X[a], Y[a], X[b], Y[b])
                end[a] = True
                end[b] = True
                e += 1
        for i in range(M):  # arcs between the segments' ends next to each other on circle i
            first = 2 + NS * i
            count = 0
            for n in range(first, first + NS):
                if end[n]:
                    here[count] = n
                    count += 1
            if count < 2:
                continue
            order = here[:count][np.argsort(ang[here[:count]])]
            for k in range(count):
                a = order[k]
                b = order[(k + 1) % count]
                delta = ang[b] - ang[a] if k + 1 < count else ang[b] + _TWO_PI - ang[a]
                usable = True
                for j in range(M):  # no other circle covers it, no wall leaves i on it
                    if closed[i, j]:
                        rel = _wrap(phi[i, j] - half[i, j] - ang[a])
                        if rel < delta or rel + 2.0 * half[i, j] > _TWO_PI:
                            usable = False
                            break
                if usable:
                    rows[f, e], cols[f, e], weights[f, e] = a, b, r[i] * delta
                    e += 1
        counts[f] = e
        # number the nodes in use 0, 1, ... (the start and T first): a smaller graph
        used = 0
        for n in range(NN):
            if n < 2 or end[n]:
                compact[n] = used
                circle[f, used] = (n - 2) // NS if n >= 2 else -1
                used += 1
        nodes[f] = used
        for k in range(e):
            rows[f, k] = compact[rows[f, k]]
            cols[f, k] = compact[cols[f, k]]
    return rows, cols, weights, counts, free, nodes, circle


def _in_sight(p: np.ndarray, qs: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """For each q in qs, True if the segment p-q stays outside every circle (x, y, R)."""
    if obs.size == 0:
        return np.ones(len(qs), dtype=bool)
    d = qs - p  # (Q, 2)
    c = obs[:, :2] - p  # (M, 2)
    dd = np.maximum((d * d).sum(axis=1), 1e-18)
    s = np.clip((c @ d.T) / dd, 0.0, 1.0)  # (M, Q) nearest point's parameter
    nearest = s[:, :, None] * d[None, :, :] - c[:, None, :]
    dist2 = (nearest ** 2).sum(axis=2)
    return np.all(dist2 >= (obs[:, 2:3] ** 2) * (1.0 - _TOUCH), axis=0)


@dataclass(frozen=True)
class LocalMinimum:
    """What :func:`local_minima` found for one run that ended ``stuck``."""

    confirmed: bool
    """A true local minimum: flown on, no progress and no arrival (``no_way_on``), and
    the line to T blocked (``line_blocked``)."""
    no_way_on: bool
    """Flown on for three stuck windows past the stuck event, the vehicle stayed below
    the stuck rule's rate of progress (it came no more than three stuck_progress
    closer to T than it had ever been before the event), and did not arrive."""
    line_blocked: bool
    """The straight line from where it stopped to T meets a boundary circle."""
    stuck_time: float
    """Time of the stuck event in [s]."""
    distance: float
    """Least distance to T before the stuck event in [m]."""
    closest_after: float
    """Least distance to T while it flew on in [m]."""


def local_minima(scenarios: Sequence[Scenario], *, windows: float = 3.0,
                 chunk: float = 0.1) -> list[LocalMinimum | None]:
    """For each scenario whose run ends ``stuck``, whether it was a true local minimum
    (:class:`LocalMinimum`); None for the runs that end otherwise.

    The scenarios are flown together without stopping at their outcome, each for
    ``windows`` stuck windows past its stuck event; distances are looked at every
    ``chunk`` [s] of simulated time.
    """
    if not scenarios:
        return []
    long = [replace(sc, sim=replace(sc.sim, duration=sc.sim.duration
                                    + windows * sc.controller.stuck_window + 1.0))
            for sc in scenarios]
    fleet = Fleet(long, halt=False, log=False, lockstep=True)
    window = np.array([sc.controller.stuck_window for sc in scenarios])
    n = len(long)
    steps = max(1, int(round(chunk / long[0].sim.dt)))
    t_stuck = np.full(n, np.nan)
    d_stuck = np.full(n, np.nan)
    closest = np.full(n, np.inf)
    where = np.zeros((n, 2))
    arrived_after = np.zeros(n, dtype=bool)
    horizon = np.array([sc.sim.duration for sc in scenarios])
    ends = np.array([sc.sim.duration for sc in long])
    while True:
        fleet.advance(steps)
        t = fleet.CI[:, L.CI_STEP] * fleet.P[:, L.P_DT]
        d_plane = np.hypot(fleet.TGT[:, 0] - fleet.X[:, L.X_X], fleet.TGT[:, 1] - fleet.X[:, L.X_Y])
        d = np.maximum(d_plane, np.abs(fleet.TGT[:, 2] - fleet.X[:, L.X_Z]))
        stuck = fleet.CI[:, L.CI_OUTCOME] == L.OUT_STUCK
        before = np.isnan(t_stuck)
        d_stuck[before] = np.fmin(d_stuck[before], d[before])
        new = stuck & before & (fleet.CF[:, L.CF_END_T] <= horizon)
        t_stuck[new] = fleet.CF[new, L.CF_END_T]
        where[new] = fleet.X[new][:, [L.X_X, L.X_Y]]
        watching = ~np.isnan(t_stuck) & ~new
        closest[watching] = np.minimum(closest[watching], d[watching])
        arrived_after |= watching & (fleet.CF[:, L.CF_ARRIVE_T] >= 0.0)
        undecided = np.isnan(t_stuck) & (fleet.CI[:, L.CI_OUTCOME] == L.OUT_NONE) & (t < horizon)
        watched = ~np.isnan(t_stuck) & (t < np.minimum(t_stuck + windows * window, ends))
        if not (undecided.any() or watched.any()):
            break
    out: list[LocalMinimum | None] = []
    for k, sc in enumerate(scenarios):
        if np.isnan(t_stuck[k]):
            out.append(None)
            continue
        no_way_on = bool(not arrived_after[k] and closest[k]
                         > d_stuck[k] - windows * sc.controller.stuck_progress)
        blocked = not _in_sight(where[k], np.array([sc.target[:2]], dtype=float),
                                np.array(plane_circles(sc), dtype=float).reshape(-1, 3))[0]
        out.append(LocalMinimum(no_way_on and blocked, no_way_on, bool(blocked),
                                float(t_stuck[k]), float(d_stuck[k]), float(closest[k])))
    return out
