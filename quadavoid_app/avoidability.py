"""Avoidability oracle: could any escape within the vehicle's limits keep clear of every
obstacle, moving or at rest, over a horizon?

Outside the kernel, in the flight plane (the start's altitude), as the
solvability oracle (:mod:`.oracle`) is for fields at rest:

- each obstacle is the circle it cuts in the plane at each instant (a sphere's
  section, a cylinder's or a mesh column's boundary circle R_ob + R_mc where
  the plane meets it), centred where its motion puts it (the kernel's own
  motion, :func:`.core.guidance.motion.obstacle_track`);
- the vehicle is a point mass in the plane that starts at the start with the
  scenario's start velocity and may change its velocity by at most
  ``max_accel`` [m/s^2] in any direction (the guidance's own rate limit on the
  set point; the airframe can brake harder, so this errs on the side of
  "unavoidable") up to ``max_speed`` [m/s];
- a space-time search: from the start state, every ``step`` [s] each state
  branches into holding its velocity or accelerating at the limit in one of
  eight directions; the branches that touch a circle (tested every ``step/5``
  with each circle widened by how far vehicle and obstacle can move between two
  tests, so a pass between tests cannot be missed) are cut, and the survivors,
  merged by cell of position and velocity, are thinned to a beam of the
  ``beam`` that keep most clearance. ``avoidable`` is true when a branch
  survives to the horizon.

What it proves: where it says avoidable, the escape it returns (positions and
velocities every step) is a trajectory within those limits that keeps a
positive clearance from every boundary circle, continuously, from t = 0 to the
horizon. What it does not prove: where it says unavoidable, no such escape was
found among the ones the beam kept; a finer step or a wider beam might find
one, so "unavoidable" is the search's verdict, not a proof. Nothing is said
beyond the horizon, about altitude changes (the escape stays in the plane), or
about reaching T (the solvability oracle's question).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .core import Scenario
from .core import layout as L
from .core._compile import jit
from .core.guidance.motion import obstacle_track
from .core.simulate import pack_obstacle

__all__ = ["Avoidability", "avoidability", "avoidable", "avoidable_at_rest", "plane_tracks"]

SUBSTEPS = 5
"""Clearance tests per search step."""
HORIZON = 25.0
"""Default horizon [s]: the straight flight of the benchmark's fields and then some."""
_STEP = 0.5
"""Default step of the search [s]."""


@dataclass(frozen=True)
class Avoidability:
    """What the avoidability oracle found for one scenario."""

    avoidable: bool
    """Some escape within the limits keeps clear of every obstacle up to ``horizon``."""
    horizon: float
    """The horizon searched [s]."""
    clearance: float | None
    """The escape's least clearance from the boundary circles [m] (None: none found)."""
    escape: np.ndarray | None
    """The escape found, (steps + 1, 4): x, y [m], vx, vy [m/s] every ``step``."""


def plane_tracks(sc: Scenario, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The boundary circles the obstacles cut in the start's plane at ``times`` [s]:
    centres (len(times), n, 2) [m] and radii (len(times), n) [m] (0 where the plane
    misses an obstacle at that time), one per kernel row (a mesh's covering columns
    each), the vehicle's radius included."""
    rows: list[np.ndarray] = []
    for ob in sc.obstacles:
        out = np.zeros((len(ob.rows()), L.N_OB))
        pack_obstacle(out, ob, 0.0)
        rows.extend(out)
    m = len(rows)
    times = np.asarray(times, dtype=float)
    if m == 0:
        return np.zeros((len(times), 0, 2)), np.zeros((len(times), 0))
    obs = np.array(rows).reshape(1, m, L.N_OB)
    pos = np.empty((len(times), m, 3))
    obstacle_track(obs, 0, m, times, pos)
    lift = pos[:, :, 2] - obs[0, :, L.OB_Z0]
    radii = _cut_radii(obs[0, :, L.OB_SHAPE] == L.SHAPE_CYLINDER, obs[0, :, L.OB_R], pos[:, :, 2],
                       obs[0, :, L.OB_BASE] + lift, obs[0, :, L.OB_TOP] + lift,
                       float(sc.start[2]), float(sc.vehicle.radius))
    return pos[:, :, :2], radii


def _cut_radii(cyl: np.ndarray, r_ob: np.ndarray, zc: np.ndarray, base: np.ndarray,
               top: np.ndarray, z: float | np.ndarray, r_mc: float | np.ndarray) -> np.ndarray:
    """The radius [m] of the boundary circle each obstacle row cuts at altitude z [m] (0:
    missed): a sphere (centre at altitude zc [m]) its section, a cylinder (from base to
    top [m]) all of R_ob + R_mc or nothing. Arrays broadcast."""
    rb = r_ob + r_mc
    dz = z - zc
    sphere_r = np.sqrt(np.maximum(rb * rb - dz * dz, 0.0))
    cyl_r = np.where((z >= base - r_mc) & (z <= top + r_mc), rb, 0.0)
    return np.where(cyl, cyl_r, sphere_r)


@jit
def _gaps_ok(centres, radii, speeds, k, x, y, v, dt_sub):
    """True if (x, y) [m], flying at speed v [m/s], is clear of every circle at sample k
    by more than a touch between samples could hide; and the least such excess [m].
    Circles of a single sample are at rest: they stand for every sample."""
    if centres.shape[0] == 1:
        k = 0
    least = math.inf
    for j in range(centres.shape[1]):
        r = radii[k, j]
        if r <= 0.0:
            continue
        # between two samples the distance changes by at most (v + obstacle speed) dt_sub,
        # so clear by half that at both ends is clear in between
        hide = 0.5 * (v + speeds[j]) * dt_sub
        gap = math.sqrt((x - centres[k, j, 0]) ** 2 + (y - centres[k, j, 1]) ** 2) - r - hide
        if gap <= 0.0:
            return False, gap
        least = min(least, gap)
    return True, least


@jit
def _advance(x, y, vx, vy, ax, ay, dt, v_max):
    """One sample of the point mass: velocity changed by (ax, ay) dt and held within v_max,
    position moved by the mean of the velocities at both ends."""
    nx = vx + ax * dt
    ny = vy + ay * dt
    s = math.sqrt(nx * nx + ny * ny)
    if s > v_max:
        nx *= v_max / s
        ny *= v_max / s
    return x + 0.5 * (vx + nx) * dt, y + 0.5 * (vy + ny) * dt, nx, ny


@jit
def _manoeuvre(centres, radii, speeds, x, y, vx, vy, theta, t_acc, stop, a_max, v_max,
               dt_sub, out):
    """Fly one simple escape from (x, y, vx, vy): accelerate at a_max along theta [rad] for
    t_acc [s], then hold the velocity or (``stop``) brake at a_max to rest and hover.
    Writes the samples into out (n, 4), n the samples to fly; returns the least excess
    clearance [m], or -1 at the first touch."""
    n = out.shape[0]
    least = math.inf
    out[0, 0] = x
    out[0, 1] = y
    out[0, 2] = vx
    out[0, 3] = vy
    for k in range(1, n):
        t = k * dt_sub
        ax = 0.0
        ay = 0.0
        if t <= t_acc + 1e-9:
            ax = a_max * math.cos(theta)
            ay = a_max * math.sin(theta)
        elif stop:
            s = math.sqrt(vx * vx + vy * vy)
            if s > a_max * dt_sub:
                ax = -a_max * vx / s
                ay = -a_max * vy / s
            else:
                ax = -vx / dt_sub
                ay = -vy / dt_sub
        x, y, vx, vy = _advance(x, y, vx, vy, ax, ay, dt_sub, v_max)
        speed = math.sqrt(vx * vx + vy * vy) + a_max * dt_sub
        ok, gap = _gaps_ok(centres, radii, speeds, k, x, y, speed, dt_sub)
        if not ok:
            return -1.0
        least = min(least, gap)
        out[k, 0] = x
        out[k, 1] = y
        out[k, 2] = vx
        out[k, 3] = vy
    return least


@jit
def _simple_escapes(centres, radii, speeds, x, y, vx, vy, a_max, v_max, dt_sub, out):
    """The first simple escape (:func:`_manoeuvre`) that keeps clear, tried from the
    shortest push to the longest, each in 16 directions, braking first; its least excess
    clearance [m] with its samples in out, or -1 if none does."""
    durations = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 1e9)
    for t_acc in durations:
        for stop in (True, False):
            if t_acc == 0.0 and not stop:
                theta_n = 1  # holding the start velocity: one direction is enough
            else:
                theta_n = 16
            for a in range(theta_n):
                theta = 2.0 * math.pi * a / 16.0
                least = _manoeuvre(centres, radii, speeds, x, y, vx, vy, theta, t_acc, stop,
                                   a_max, v_max, dt_sub, out)
                if least >= 0.0:
                    return least
    return -1.0


@jit
def _beam(centres, radii, speeds, x, y, vx, vy, a_max, v_max, dt_sub, substeps, beam,
          states, parents):
    """Beam search over piecewise-constant accelerations (hold, or a_max in one of eight
    directions, for ``substeps`` samples each): states (levels, beam, 5) hold x, y, vx,
    vy and the least excess clearance, parents (levels, beam) the state each came from.
    Returns (index of the clearest state at the last level, or -1; states per level)."""
    n_levels = states.shape[0]
    n_act = 9
    cand = np.empty((beam * n_act, 5))
    cpar = np.empty(beam * n_act, np.int64)
    states[0, 0, 0] = x
    states[0, 0, 1] = y
    states[0, 0, 2] = vx
    states[0, 0, 3] = vy
    states[0, 0, 4] = math.inf
    count = 1
    for lev in range(1, n_levels):
        nc = 0
        for b in range(count):
            for act in range(n_act):
                ax = 0.0
                ay = 0.0
                if act > 0:
                    ax = a_max * math.cos(0.25 * math.pi * (act - 1))
                    ay = a_max * math.sin(0.25 * math.pi * (act - 1))
                px = states[lev - 1, b, 0]
                py = states[lev - 1, b, 1]
                pvx = states[lev - 1, b, 2]
                pvy = states[lev - 1, b, 3]
                least = states[lev - 1, b, 4]
                ok = True
                for s in range(1, substeps + 1):
                    px, py, pvx, pvy = _advance(px, py, pvx, pvy, ax, ay, dt_sub, v_max)
                    k = (lev - 1) * substeps + s
                    speed = math.sqrt(pvx * pvx + pvy * pvy) + a_max * dt_sub
                    ok, gap = _gaps_ok(centres, radii, speeds, k, px, py, speed, dt_sub)
                    if not ok:
                        break
                    least = min(least, gap)
                if ok:
                    cand[nc, 0] = px
                    cand[nc, 1] = py
                    cand[nc, 2] = pvx
                    cand[nc, 3] = pvy
                    cand[nc, 4] = least
                    cpar[nc] = b
                    nc += 1
        if nc == 0:
            return -1
        # one state per cell of position and velocity (0.25 m, 0.25 m/s), the clearest
        # ones first, up to the beam
        order = np.argsort(-cand[:nc, 4])
        count = 0
        for q in range(nc):
            c = order[q]
            dup = False
            for r in range(count):
                if (abs(states[lev, r, 0] - cand[c, 0]) < 0.25
                        and abs(states[lev, r, 1] - cand[c, 1]) < 0.25
                        and abs(states[lev, r, 2] - cand[c, 2]) < 0.25
                        and abs(states[lev, r, 3] - cand[c, 3]) < 0.25):
                    dup = True
                    break
            if dup:
                continue
            states[lev, count, :] = cand[c, :]
            parents[lev, count] = cpar[c]
            count += 1
            if count == beam:
                break
    best = 0
    for r in range(count):
        if states[n_levels - 1, r, 4] > states[n_levels - 1, best, 4]:
            best = r
    return best


def avoidability(sc: Scenario, *, horizon: float = HORIZON, step: float = _STEP,
                 beam: int = 48, max_speed: float | None = None,
                 max_accel: float | None = None) -> Avoidability:
    """Search for an escape that keeps clear of every obstacle up to ``horizon`` [s];
    see the module's docstring.

    Args:
        sc: The scenario (its start, start speed and heading, obstacles and motions).
        horizon: How long the escape must keep clear [s].
        step: The beam search's time step [s] (tests every step / SUBSTEPS).
        beam: States the beam search keeps per step.
        max_speed: Speed limit [m/s] (default the controller's max_speed).
        max_accel: Acceleration limit [m/s^2] (default the controller's max_accel).
    """
    v_max = float(sc.controller.max_speed if max_speed is None else max_speed)
    a_max = float(sc.controller.max_accel if max_accel is None else max_accel)
    levels = max(1, int(math.ceil(horizon / step)))
    dt_sub = step / SUBSTEPS
    times = dt_sub * np.arange(levels * SUBSTEPS + 1)
    if not any(ob.moving for ob in sc.obstacles):
        found = _at_rest(sc, times, horizon, a_max, v_max, dt_sub)
        if found is not None:
            return found
    centres, radii = plane_tracks(sc, times)
    if centres.shape[1]:
        speeds = np.linalg.norm(np.diff(centres, axis=0), axis=2).max(axis=0) / dt_sub
    else:
        speeds = np.zeros(0)
    heading = sc.heading0
    x, y = float(sc.start[0]), float(sc.start[1])
    vx, vy = sc.start_speed * math.cos(heading), sc.start_speed * math.sin(heading)
    samples = np.empty((len(times), 4))
    least = _simple_escapes(centres, radii, speeds, x, y, vx, vy, a_max, v_max, dt_sub, samples)
    if least >= 0.0:
        return Avoidability(True, horizon, float(least), samples[::SUBSTEPS].copy())
    states = np.zeros((levels + 1, beam, 5))
    parents = np.zeros((levels + 1, beam), np.int64)
    best = _beam(centres, radii, speeds, x, y, vx, vy, a_max, v_max, dt_sub, SUBSTEPS, beam,
                 states, parents)
    if best < 0:
        return Avoidability(False, horizon, None, None)
    path = [states[levels, best]]
    j = best
    for lev in range(levels, 0, -1):
        j = int(parents[lev, j])
        path.append(states[lev - 1, j])
    escape = np.array(path[::-1])
    return Avoidability(True, horizon, float(escape[-1, 4]), escape[:, :4].copy())


def _at_rest(sc: Scenario, times: np.ndarray, horizon: float, a_max: float, v_max: float,
             dt_sub: float) -> Avoidability | None:
    """Where nothing moves, the first simple escape (brake at once to rest, then hover)
    flown only until it has come to rest: from then on nothing changes, so its clearance
    over the rest of the horizon is the last sample's. The same verdict, clearance and
    escape as the whole search's first try, at a fraction of its cost (a default batch
    of fields at rest asks this of every field); None where that escape touches (the
    whole search decides)."""
    centres, radii = _rest_circles([sc])
    samples = np.empty((len(times), 4))
    k_rest = _rest_sample(sc, len(times), a_max, dt_sub)
    least = _brake(centres, radii, sc, a_max, v_max, dt_sub, samples[:k_rest + 1])
    if least < 0.0:
        return None
    samples[k_rest + 1:] = samples[k_rest]
    return Avoidability(True, horizon, float(least), samples[::SUBSTEPS].copy())


def _rest_sample(sc: Scenario, n_times: int, a_max: float, dt_sub: float) -> int:
    """The sample by which a brake at a_max [m/s^2] from the start speed has come to rest
    (two to spare), within the n_times samples of the horizon."""
    return min(n_times - 1, int(math.ceil(float(sc.start_speed) / (a_max * dt_sub))) + 2)


def _brake(centres: np.ndarray, radii: np.ndarray, sc: Scenario, a_max: float, v_max: float,
           dt_sub: float, out: np.ndarray) -> float:
    """The brake to rest from the start state against circles at rest (centres (1, m, 2),
    radii (1, m) [m]) over out's samples; :func:`_manoeuvre`'s least excess clearance."""
    speed = float(sc.start_speed)
    heading = sc.heading0
    return float(_manoeuvre(centres, radii, np.zeros(centres.shape[1]), float(sc.start[0]),
                            float(sc.start[1]), speed * math.cos(heading),
                            speed * math.sin(heading), 0.0, 0.0, True, a_max, v_max, dt_sub,
                            out))


def _rest_circles(scenarios: Sequence[Scenario]) -> tuple[np.ndarray, np.ndarray]:
    """The boundary circles of the obstacles of fields at rest in their start's plane, as
    :func:`plane_tracks` gives them at every time: centres (1, m, 2) and radii (1, m)
    [m], the rows of all the scenarios one after another."""
    rows = [(*row, float(sc.start[2]), float(sc.vehicle.radius))
            for sc in scenarios for ob in sc.obstacles for row in ob.rows()]
    if not rows:
        return np.zeros((1, 0, 2)), np.zeros((1, 0))
    a = np.array(rows, dtype=float)
    shape, x, y, zc, r_ob, base, top, z, r_mc = a.T
    # a row at rest is where it is at t = 0 plus a displacement of zero, as the kernel adds it
    radii = _cut_radii(shape == L.SHAPE_CYLINDER, r_ob, zc + 0.0, base, top, z, r_mc)
    return np.stack([x + 0.0, y + 0.0], axis=1)[None], radii[None]


def avoidable_at_rest(scenarios: Sequence[Scenario], horizons: Sequence[float]) -> list[bool | None]:
    """:func:`avoidable` for many fields at once where that is quick: True for each
    field at rest whose brake to rest keeps clear up to its horizon [s] (the verdict
    :func:`avoidability` gives it with its default step and limits), None where
    anything moves or that brake touches (the whole search decides)."""
    out: list[bool | None] = [None] * len(scenarios)
    still = [k for k, sc in enumerate(scenarios) if not any(ob.moving for ob in sc.obstacles)]
    if not still:
        return out
    fields = [scenarios[k] for k in still]
    centres, radii = _rest_circles(fields)
    dt_sub = _STEP / SUBSTEPS
    starts = np.array([[*sc.start[:2], sc.start_speed, sc.heading0, sc.controller.max_accel,
                        sc.controller.max_speed] for sc in fields], dtype=float).reshape(-1, 6)
    ends = np.cumsum([sum(len(ob.rows()) for ob in sc.obstacles) for sc in fields])
    samples = np.array([_rest_sample(sc, max(1, int(math.ceil(horizons[k] / _STEP))) * SUBSTEPS + 1,
                                     float(sc.controller.max_accel), dt_sub) + 1
                        for k, sc in zip(still, fields, strict=True)], dtype=np.int64)
    least = _brakes(centres, radii, ends, starts, samples, dt_sub)
    for k, gap in zip(still, least, strict=True):
        if gap >= 0.0:
            out[k] = True
    return out


@jit
def _brakes(centres, radii, ends, starts, samples, dt_sub):
    """:func:`_brake` of many fields at rest: field f's circles are centres[:, ends[f - 1]:
    ends[f]] (radii likewise), its start x, y [m], speed [m/s], heading [rad], a_max
    [m/s^2] and v_max [m/s] starts[f], and it flies samples[f] samples."""
    out = np.empty(ends.shape[0])
    first = 0
    for f in range(ends.shape[0]):
        x, y, speed, heading, a_max, v_max = starts[f]
        m = ends[f] - first
        scratch = np.empty((samples[f], 4))
        out[f] = _manoeuvre(centres[:, first:ends[f]], radii[:, first:ends[f]], np.zeros(m), x, y,
                            speed * math.cos(heading), speed * math.sin(heading), 0.0, 0.0,
                            True, a_max, v_max, dt_sub, scratch)
        first = ends[f]
    return out


def avoidable(sc: Scenario, **kwargs: float) -> bool:
    """:func:`avoidability`'s verdict alone."""
    return avoidability(sc, **kwargs).avoidable  # type: ignore[arg-type]
