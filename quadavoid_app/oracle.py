"""Solvability oracle: is T reachable in the plane, and how long is the shortest path?

Outside the kernel, on a grid of ``resolution`` over the flight plane:

- the plane is the start's altitude, and each obstacle is the circle it cuts
  there (:func:`plane_circles`: a sphere's section, a cylinder's or a mesh
  column's boundary circle R = R_mc + R_ob where the plane meets it), as the
  planar law sees it; the oracle is for obstacles at rest, and says nothing
  about a field where any obstacle moves;
- solvable: the start and T are connected through the plane outside the
  boundary circles widened by half a ``corridor`` (a path
  that keeps a corridor of that width free), 8-connected cells
  (``scipy.ndimage.label``);
- shortest: the length of that path, found by Dijkstra over 16 neighbours
  (steps of (1, 0), (1, 1) and (2, 1) cells; a step counts when both its
  cells are free) with scipy's csgraph, then pulled tight against the
  boundary circles themselves by cutting every corner that can be seen past
  (segments tested exactly against the circles). It keeps the corridor's way
  round the obstacles and is at most about corridor/2 x (angle turned) longer
  than the tight path; around one sphere it is within 0.5 % of the exact
  tangent-and-arc length (tests/test_oracle.py).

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

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import label
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .core import Fleet, Scenario
from .core import layout as L
from .core.layout import N_OB
from .core.sections import pack_rows, section

__all__ = ["LocalMinimum", "Solvability", "local_minima", "plane_circles", "solvability",
           "solvability_of_circles"]

_STEPS = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]


@dataclass(frozen=True)
class Solvability:
    """What the oracle found for one scenario."""

    solvable: bool
    """T is reachable from the start through the free plane."""
    shortest: float | None
    """Length of the shortest such path in [m]; None when T is not reachable."""
    straight: float
    """Straight-line distance from start to T in [m]."""


def plane_circles(sc: Scenario) -> tuple[tuple[float, float, float], ...]:
    """The boundary circles (x, y, R) [m] the obstacles cut in the plane of the
    start's altitude, with the vehicle's radius included; obstacles the plane
    misses are left out.

    Raises:
        ValueError: an obstacle moves (the oracle is for obstacles at rest).
    """
    moving = [o.id for o in sc.obstacles if o.moving]
    if moving:
        raise ValueError(f"the solvability oracle needs obstacles at rest; {moving[0]} moves")
    rows = [row for o in sc.obstacles for row in o.rows()]
    if not rows:
        return ()
    packed = np.zeros((1, len(rows), N_OB))
    pack_rows(rows, packed[0])
    z = float(sc.start[2])
    r_mc = float(sc.vehicle.radius)
    circles = []
    for j, (_, x, y, *_rest) in enumerate(rows):
        radius, _, _ = section(packed, 0, j, 0.0, z, r_mc)
        if radius > 0.0:
            circles.append((float(x), float(y), float(radius)))
    return tuple(circles)


def solvability(sc: Scenario, *, corridor: float = 0.3, resolution: float = 0.1,
                margin: float = 4.0) -> Solvability:
    """Shortest planar path from ``sc.start`` to ``sc.target`` around the obstacles'
    circles in the flight plane (:func:`plane_circles`); see the module's docstring.

    Args:
        sc: The scenario, its obstacles at rest.
        corridor: Width the path must keep free beyond the boundary circles in [m].
        resolution: Grid step in [m].
        margin: How far beyond the start, the target and the obstacles the grid
            reaches in [m].

    Raises:
        ValueError: an obstacle moves.
    """
    return solvability_of_circles(sc.start[:2], sc.target[:2], plane_circles(sc),
                                  corridor=corridor, resolution=resolution, margin=margin)


def solvability_of_circles(start: Sequence[float], target: Sequence[float],
                           circles: Sequence[tuple[float, float, float]], *,
                           corridor: float = 0.3, resolution: float = 0.1,
                           margin: float = 4.0) -> Solvability:
    """As :func:`solvability`, from the start (x, y) and T (x, y) [m] and the
    boundary circles (x, y, R) [m] themselves."""
    sx, sy = float(start[0]), float(start[1])
    tx, ty = float(target[0]), float(target[1])
    straight = math.hypot(tx - sx, ty - sy)
    obs = np.array(circles, dtype=float).reshape(-1, 3)
    widen = 0.5 * corridor
    xs = [sx, tx, *(obs[:, 0] - obs[:, 2]), *(obs[:, 0] + obs[:, 2])]
    ys = [sy, ty, *(obs[:, 1] - obs[:, 2]), *(obs[:, 1] + obs[:, 2])]
    x0, y0 = min(xs) - margin, min(ys) - margin
    nx = int(math.ceil((max(xs) + margin - x0) / resolution)) + 1
    ny = int(math.ceil((max(ys) + margin - y0) / resolution)) + 1
    X, Y = np.meshgrid(x0 + resolution * np.arange(nx), y0 + resolution * np.arange(ny),
                       indexing="ij")
    free = np.ones((nx, ny), dtype=bool)
    roomy = np.ones((nx, ny), dtype=bool)
    for ox, oy, r in obs:
        d2 = (X - ox) ** 2 + (Y - oy) ** 2
        free &= d2 > r * r
        roomy &= d2 > (r + widen) ** 2

    start = (int(round((sx - x0) / resolution)), int(round((sy - y0) / resolution)))
    goal = (int(round((tx - x0) / resolution)), int(round((ty - y0) / resolution)))
    labels, _ = label(roomy, structure=np.ones((3, 3), dtype=int))
    if labels[start] == 0 or labels[start] != labels[goal] or not (free[start] and free[goal]):
        return Solvability(False, None, straight)
    cells = _grid_path(roomy, start, goal)
    points = np.column_stack([x0 + resolution * cells[:, 0], y0 + resolution * cells[:, 1]])
    points[0] = (sx, sy)
    points[-1] = (tx, ty)
    return Solvability(True, max(_pull_string(points, obs), straight), straight)


def _pull_string(points: np.ndarray, obs: np.ndarray) -> float:
    """Length of the grid path with every corner it can see past cut off: from
    each corner, straight on to the farthest later point in sight."""
    length = 0.0
    k = 0
    last = len(points) - 1
    while k < last:
        seen = _in_sight(points[k], points[k + 1:], obs)
        blocked = np.flatnonzero(~seen)
        j = k + 1 + (blocked[0] - 1 if blocked.size else len(seen) - 1)
        j = max(j, k + 1)
        length += float(np.hypot(*(points[j] - points[k])))
        k = j
    return length


def _in_sight(p: np.ndarray, qs: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """For each q in qs, True if the segment p-q stays outside every circle."""
    if obs.size == 0:
        return np.ones(len(qs), dtype=bool)
    d = qs - p  # (Q, 2)
    c = obs[:, :2] - p  # (M, 2)
    dd = np.maximum((d * d).sum(axis=1), 1e-18)
    s = np.clip((c @ d.T) / dd, 0.0, 1.0)  # (M, Q) nearest point's parameter
    nearest = s[:, :, None] * d[None, :, :] - c[:, None, :]
    dist2 = (nearest ** 2).sum(axis=2)
    return np.all(dist2 >= (obs[:, 2:3] ** 2) * (1.0 - 1e-9), axis=0)


def _grid_path(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> np.ndarray:
    """Cells (i, j) of the shortest 16-neighbour grid path from start to goal."""
    nx, ny = free.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, lengths = [], [], []
    for dx, dy in _STEPS:
        a = (slice(max(0, -dx), nx - max(0, dx)), slice(max(0, -dy), ny - max(0, dy)))
        b = (slice(max(0, dx), nx - max(0, -dx)), slice(max(0, dy), ny - max(0, -dy)))
        ok = free[a] & free[b]
        rows.append(index[a][ok])
        cols.append(index[b][ok])
        lengths.append(np.full(int(ok.sum()), math.hypot(dx, dy)))  # in cells
    graph = coo_matrix((np.concatenate(lengths), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(nx * ny, nx * ny)).tocsr()
    _, pred = dijkstra(graph, directed=False, indices=index[start], return_predecessors=True)
    path = [index[goal]]
    while path[-1] != index[start]:
        path.append(pred[path[-1]])
    cells = np.array(path[::-1])
    return np.column_stack([cells // ny, cells % ny])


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
