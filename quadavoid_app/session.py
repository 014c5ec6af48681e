"""The live session: one object owns the running simulation; adapters drive it.

:class:`LiveSession` holds the current (edited) scenario, a one-vehicle
:class:`~quadavoid_app.core.Fleet` that flies on past its outcome, play /
pause / time scale, the flown trajectory and the events, behind one lock.
The viewer and the API are two adapters on it: they call its commands and
read :meth:`LiveSession.state`, or subscribe to the states it publishes.
Neither imports the other.

Edits are applied between control periods, so the guidance sees an edit at
its next update, at most one control period later.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .core import LAWS, Fleet, Obstacle, Scenario, Trajectory, gain_bounds, validate
from .core import layout as L
from .core.simulate import Event, obstacle_displacement
from .core.transforms import euler_to_quat_wxyz
from .errors import InvalidInput, NotFound

__all__ = ["ObstacleView", "SessionState", "LiveSession"]

Vec3 = tuple[float, float, float]
MAX_HISTORY_SAMPLES = 100_000
"""Most trajectory samples the live session keeps, whatever the log rate."""


@dataclass(frozen=True)
class ObstacleView:
    """One obstacle and what the guidance made of it at its last update."""

    id: str
    position: Vec3
    """Centre in [m]."""
    radius: float
    """R_ob in [m]."""
    boundary_radius: float
    """R = R_mc + R_ob in [m]."""
    distance: float
    """Dt in [m]."""
    bearing: float
    """psi_mo, bearing from the vehicle in [rad]."""
    alpha: float
    """psi_m - psi_mo in [rad]."""
    beta: float
    """Cone half-angle asin(R/Dt) in [rad] (pi/2 inside the sphere)."""
    state: str
    """unseen, detected, threat, tracked or cleared."""
    group: int
    """Index of its merged-cone group, -1 when not detected."""
    colliding: bool
    """The vehicle is inside its boundary sphere."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id, "position": list(self.position), "radius": self.radius,
            "boundary_radius": self.boundary_radius, "distance": _num(self.distance),
            "bearing_deg": _deg(self.bearing), "alpha_deg": _deg(self.alpha),
            "beta_deg": _deg(self.beta), "state": self.state, "group": self.group,
            "colliding": self.colliding,
        }


GHOST_PATH_SAMPLES = 20_000
"""Most logged ghost positions kept for its trail (the oldest quarter goes first)."""


@dataclass(frozen=True)
class GhostView:
    """The ghost: a second vehicle flying another law through the same scene."""

    law: str
    position: Vec3
    quat_wxyz: tuple[float, float, float, float]
    mode: str
    outcome: str | None
    speed: float
    """Horizontal speed in [m/s]."""
    min_clearance: float

    def to_dict(self) -> dict[str, Any]:
        return {"law": self.law, "position": list(self.position), "quat_wxyz": list(self.quat_wxyz),
                "mode": self.mode, "outcome": self.outcome, "speed": _num(self.speed),
                "min_clearance": _num(self.min_clearance)}


@dataclass(frozen=True)
class SessionState:
    """A snapshot of the live session, as drawn and as served."""

    scenario: str
    version: int
    """Bumped by every edit, load and reset: redraw what depends on the scene."""
    epoch: int
    """Bumped by load and reset only: the flight started afresh."""
    seq: int
    """Increases with every snapshot: of two states, the larger seq is the newer."""
    t: float
    """Simulated time in [s]."""
    playing: bool
    time_scale: float
    mode: str
    outcome: str | None
    position: Vec3
    velocity: Vec3
    euler: Vec3
    """(roll, pitch, yaw) in [rad]."""
    quat_wxyz: tuple[float, float, float, float]
    speed: float
    """Horizontal speed in [m/s]."""
    yaw_rate: float
    """Measured yaw rate in [rad/s]."""
    heading: float
    """psi_m used by the guidance in [rad]."""
    omega_cmd: float
    """Heading-rate set point in [rad/s]."""
    speed_cmd: float
    """Speed set point in [m/s]."""
    tracked: str | None
    """Obstacle tracked by the guidance (avoid, coast)."""
    side: str | None
    focus: str | None
    """Obstacle the readouts alpha, beta, e, distance refer to."""
    alpha: float
    beta: float
    """Signed: beta+ (left) or beta- (right) in [rad]."""
    e: float
    distance: float
    clearance: float
    """Least Dt - R now in [m]."""
    min_clearance: float
    start: Vec3
    target: Vec3
    d_detect: float
    d_active: float
    obstacles: tuple[ObstacleView, ...]
    events: tuple[Event, ...]
    rotor_speeds: tuple[float, float, float, float]
    warnings: tuple[str, ...] = ()
    """Gain bounds (eqs. 30-32) that the current gains break."""
    ghost: GhostView | None = None
    """The second vehicle, if one flies another law alongside."""

    def obstacle(self, obstacle_id: str) -> ObstacleView:
        for ob in self.obstacles:
            if ob.id == obstacle_id:
                return ob
        raise KeyError(obstacle_id)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready view, angles in degrees (``_deg`` fields)."""
        return {
            "scenario": self.scenario, "version": self.version, "epoch": self.epoch,
            "seq": self.seq, "t": round(self.t, 4),
            "playing": self.playing, "time_scale": self.time_scale, "mode": self.mode,
            "outcome": self.outcome, "position": list(self.position),
            "velocity": list(self.velocity),
            "attitude_deg": [math.degrees(a) for a in self.euler],
            "quat_wxyz": list(self.quat_wxyz), "speed": self.speed,
            "yaw_rate_deg": math.degrees(self.yaw_rate), "heading_deg": _deg(self.heading),
            "omega_cmd_deg": math.degrees(self.omega_cmd), "speed_cmd": self.speed_cmd,
            "tracked": self.tracked, "side": self.side, "focus": self.focus,
            "alpha_deg": _deg(self.alpha), "beta_deg": _deg(self.beta), "e_deg": _deg(self.e),
            "distance": _num(self.distance), "clearance": _num(self.clearance),
            "min_clearance": _num(self.min_clearance), "start": list(self.start),
            "target": list(self.target), "d_detect": self.d_detect, "d_active": self.d_active,
            "obstacles": [o.to_dict() for o in self.obstacles],
            "events": [e.to_dict() for e in self.events],
            "rotor_speeds": list(self.rotor_speeds), "warnings": list(self.warnings),
            "ghost": self.ghost.to_dict() if self.ghost is not None else None,
        }


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else x


def _deg(x: float) -> float | None:
    return None if not math.isfinite(x) else math.degrees(x)


class LiveSession:
    """The running simulation, shared by the viewer and the API.

    Args:
        scenario: The scenario to start with (validated here).
        max_obstacles: Obstacle slots, room for live additions.
        history: Seconds of flown trajectory kept.
        max_events: Events kept.
        publish_rate: States published to subscribers per wall-clock second [Hz].
    """

    MIN_TIME_SCALE = 0.1
    MAX_TIME_SCALE = 10.0

    def __init__(
        self,
        scenario: Scenario,
        *,
        max_obstacles: int = 32,
        history: float = 900.0,
        max_events: int = 2000,
        publish_rate: float = 60.0,
    ) -> None:
        self._lock = threading.RLock()
        self._subscribers: list[Callable[[SessionState], None]] = []
        self._max_obstacles = max_obstacles
        self._history = history
        self._max_events = max_events
        self._publish_period = 1.0 / publish_rate
        self._playing = False
        self._time_scale = 1.0
        self._version = 0
        self._epoch = 0
        self._seq = 0
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._ghost_law: str | None = None
        self._ghost: Fleet | None = None
        self._load(validate(scenario))

    # --- state --------------------------------------------------------------------

    def _load(self, scenario: Scenario) -> None:
        if len(scenario.obstacles) > self._max_obstacles:
            raise InvalidInput("obstacles", f"the live session holds at most {self._max_obstacles}")
        self._scenario = scenario
        self._fleet = Fleet(
            [scenario], halt=False, log=True,
            log_capacity=max(4, 2 * scenario.sim.control_every // scenario.sim.log_every + 2),
            event_capacity=64, max_obstacles=self._max_obstacles,
        )
        self._fleet.observe()
        self._ghost = None
        if self._ghost_law is not None:
            self._ghost = Fleet(
                [self._ghost_scenario(scenario)], halt=False, log=True,
                log_capacity=max(4, 2 * scenario.sim.control_every // scenario.sim.log_every + 2),
                event_capacity=64, max_obstacles=self._max_obstacles)
            self._ghost.observe()
        self._ghost_path: list[tuple[float, float, float]] = []
        self._warnings = gain_bounds(scenario.controller, scenario.vehicle).warnings
        self._samples = np.empty((256, L.N_LG))
        self._dists = np.full((256, self._max_obstacles), np.nan)
        self._n_samples = 0
        self._events: list[Event] = []
        self._sim_debt = 0.0
        self._version += 1
        self._epoch += 1

    def _ghost_scenario(self, scenario: Scenario) -> Scenario:
        assert self._ghost_law is not None
        return replace(scenario, controller=replace(scenario.controller, law=self._ghost_law))

    @property
    def ghost_law(self) -> str | None:
        """The law the ghost flies, None without a ghost."""
        with self._lock:
            return self._ghost_law

    def ghost_path(self) -> np.ndarray:
        """(n, 3) the ghost's logged positions [m] since the flight began (the latest
        GHOST_PATH_SAMPLES at most); empty without a ghost."""
        with self._lock:
            return np.array(self._ghost_path, dtype=float).reshape(-1, 3)

    def set_ghost(self, law: str | None) -> SessionState:
        """Fly a ghost: a second vehicle with law ``law`` through the same scene at the same
        time (None removes it). Both start afresh from the start (paused), so that their
        paths can be compared from the same instant."""
        if law is not None and law not in LAWS:
            raise InvalidInput("law", f"must be one of {', '.join(LAWS)} or null (got {law!r})")
        with self._lock:
            self._ghost_law = law
            self._playing = False
            self._load(self._scenario)
            state = self._snapshot()
        self._publish(state)
        return state

    @property
    def scenario(self) -> Scenario:
        """The current scenario, edits included."""
        with self._lock:
            return self._scenario

    @property
    def max_obstacles(self) -> int:
        """Obstacle slots of the live session."""
        return self._max_obstacles

    @property
    def lock(self) -> threading.RLock:
        """The session's lock, for adapters that read several things at once."""
        return self._lock

    def state(self) -> SessionState:
        """A consistent snapshot of everything."""
        with self._lock:
            return self._snapshot()

    def _snapshot(self) -> SessionState:
        f = self._fleet
        sc = self._scenario
        x = f.X[0]
        cf = f.CF[0]
        ci = f.CI[0]
        ids = [o.id for o in sc.obstacles]
        obstacles = []
        for j, ob in enumerate(sc.obstacles):
            of = f.OF[0, j]
            oi = f.OI[0, j]
            obstacles.append(ObstacleView(
                id=ob.id, position=tuple(float(c) for c in f.OBS[0, j, L.OB_X:L.OB_Z + 1]),  # type: ignore[arg-type]
                radius=ob.radius,
                boundary_radius=sc.vehicle.radius + ob.radius,
                distance=float(of[L.OF_DT]), bearing=float(of[L.OF_PSI_MO]),
                alpha=float(of[L.OF_ALPHA]), beta=float(of[L.OF_BETA]),
                state=L.OBSTACLE_STATE_NAMES[int(oi[L.OI_STATE])],
                group=int(oi[L.OI_GROUP]),
                colliding=bool(of[L.OF_DT] < sc.vehicle.radius + ob.radius),
            ))
        track = int(ci[L.CI_TRACK])
        mode = int(ci[L.CI_MODE])
        tracked = ids[track] if 0 <= track < len(ids) and mode in (L.MODE_AVOID, L.MODE_COAST) else None
        focus = int(ci[L.CI_FOCUS])
        outcome = f.outcome(0)
        roll, pitch, yaw = float(x[L.X_PHI]), float(x[L.X_THETA]), float(x[L.X_PSI])
        self._seq += 1
        return SessionState(
            scenario=sc.name, version=self._version, epoch=self._epoch, seq=self._seq,
            t=f.time(0), playing=self._playing,
            time_scale=self._time_scale, mode=L.MODE_NAMES[mode],
            outcome=outcome.value if outcome else None,
            position=(float(x[L.X_X]), float(x[L.X_Y]), float(x[L.X_Z])),
            velocity=(float(x[L.X_VX]), float(x[L.X_VY]), float(x[L.X_VZ])),
            euler=(roll, pitch, yaw),
            quat_wxyz=tuple(float(q) for q in euler_to_quat_wxyz(roll, pitch, yaw)),  # type: ignore[arg-type]
            speed=float(math.hypot(x[L.X_VX], x[L.X_VY])), yaw_rate=float(x[L.X_DPSI]),
            heading=float(cf[L.CF_PSI_M]), omega_cmd=float(cf[L.CF_OMEGA]),
            speed_cmd=float(cf[L.CF_SPEED_CMD]), tracked=tracked,
            side={1: "left", -1: "right"}.get(int(ci[L.CI_SIDE])) if tracked else None,
            focus=ids[focus] if 0 <= focus < len(ids) else None,
            alpha=float(cf[L.CF_ALPHA]), beta=float(cf[L.CF_BETA]), e=float(cf[L.CF_E]),
            distance=float(cf[L.CF_FOCUS_DT]), clearance=float(cf[L.CF_CLEAR]),
            min_clearance=float(cf[L.CF_MIN_CLEAR]), start=sc.start,
            target=tuple(float(c) for c in f.TGT[0]),  # type: ignore[arg-type]
            d_detect=sc.controller.d_detect, d_active=sc.controller.d_active,
            obstacles=tuple(obstacles), events=tuple(self._events),
            rotor_speeds=(float(cf[L.CF_W1]), float(cf[L.CF_W2]), float(cf[L.CF_W3]),
                          float(cf[L.CF_W4])),
            warnings=self._warnings,
            ghost=self._ghost_view(),
        )

    def _ghost_view(self) -> GhostView | None:
        g = self._ghost
        if g is None or self._ghost_law is None:
            return None
        x = g.X[0]
        roll, pitch, yaw = float(x[L.X_PHI]), float(x[L.X_THETA]), float(x[L.X_PSI])
        outcome = g.outcome(0)
        return GhostView(
            law=self._ghost_law,
            position=(float(x[L.X_X]), float(x[L.X_Y]), float(x[L.X_Z])),
            quat_wxyz=tuple(float(q) for q in euler_to_quat_wxyz(roll, pitch, yaw)),  # type: ignore[arg-type]
            mode=L.MODE_NAMES[int(g.CI[0, L.CI_MODE])],
            outcome=outcome.value if outcome else None,
            speed=float(math.hypot(x[L.X_VX], x[L.X_VY])),
            min_clearance=float(g.CF[0, L.CF_MIN_CLEAR]),
        )

    def trajectory(self, since: float | None = None) -> Trajectory:
        """The flown trajectory since the last load or reset (bounded by ``history``).

        Args:
            since: Only the samples at or after this simulated time [s].
        """
        with self._lock:
            ids = tuple(o.id for o in self._scenario.obstacles)
            n = self._n_samples
            start = 0
            if since is not None and n:
                start = int(np.searchsorted(self._samples[:n, L.LG_T], since, side="left"))
            return Trajectory(self._samples[start:n].copy(),
                              self._dists[start:n, :len(ids)].copy(), ids)

    def _append_samples(self, samples: np.ndarray, dists: np.ndarray) -> None:
        k = len(samples)
        n = self._n_samples
        limit = max(1, min(MAX_HISTORY_SAMPLES, int(self._history * self._scenario.sim.log_rate)))
        if n + k > limit:
            # drop the oldest quarter at once, so that shifting is rare
            drop = max(n + k - limit, limit // 4)
            drop = min(drop, n)
            self._samples[: n - drop] = self._samples[drop:n]
            self._dists[: n - drop] = self._dists[drop:n]
            n -= drop
        if n + k > len(self._samples):
            cap = max(2 * len(self._samples), n + k)
            grown = np.empty((cap, L.N_LG))
            grown[:n] = self._samples[:n]
            self._samples = grown
            grown_d = np.full((cap, self._max_obstacles), np.nan)
            grown_d[:n] = self._dists[:n]
            self._dists = grown_d
        self._samples[n:n + k] = samples
        self._dists[n:n + k] = np.nan
        self._dists[n:n + k, :dists.shape[1]] = dists
        self._n_samples = n + k

    def _remap_distances(self, old_ids: list[str], new_ids: list[str]) -> None:
        """Keep each obstacle's logged distances in its column when obstacles come and go."""
        if old_ids == new_ids or not self._n_samples:
            return
        n = self._n_samples
        remapped = np.full((n, self._max_obstacles), np.nan)
        for j, oid in enumerate(new_ids):
            if oid in old_ids:
                remapped[:, j] = self._dists[:n, old_ids.index(oid)]
        self._dists[:n] = remapped

    # --- commands -----------------------------------------------------------------

    def load(self, scenario: Scenario) -> SessionState:
        """Replace the scenario and start it afresh (paused)."""
        validate(scenario)
        with self._lock:
            self._playing = False
            self._load(scenario)
            state = self._snapshot()
        self._publish(state)
        return state

    def reset(self) -> SessionState:
        """Restart the current scenario, edits included, from its start (paused)."""
        with self._lock:
            self._playing = False
            self._load(self._scenario)
            state = self._snapshot()
        self._publish(state)
        return state

    def play(self) -> SessionState:
        return self._set_playing(True)

    def pause(self) -> SessionState:
        return self._set_playing(False)

    def _set_playing(self, playing: bool) -> SessionState:
        with self._lock:
            self._playing = playing
            self._sim_debt = 0.0
            state = self._snapshot()
        self._publish(state)
        return state

    def step(self, periods: int = 1) -> SessionState:
        """Advance by ``periods`` control periods (pauses first)."""
        if not 1 <= periods <= 10_000:
            raise InvalidInput("periods", "must be between 1 and 10000")
        with self._lock:
            self._playing = False
            for _ in range(periods):
                self._advance_period()
            state = self._snapshot()
        self._publish(state)
        return state

    def set_time_scale(self, scale: float) -> SessionState:
        """Simulated seconds per wall-clock second, within [0.1, 10]."""
        if not (math.isfinite(scale) and self.MIN_TIME_SCALE <= scale <= self.MAX_TIME_SCALE):
            raise InvalidInput("time_scale", f"must be within [{self.MIN_TIME_SCALE}, {self.MAX_TIME_SCALE}]")
        with self._lock:
            self._time_scale = float(scale)
            state = self._snapshot()
        self._publish(state)
        return state

    def _edit(self, new: Scenario) -> SessionState:
        """Apply an edited scenario to the flying vehicle, keeping its state."""
        validate(new, check_start=False)
        with self._lock:
            if len(new.obstacles) > self._max_obstacles:
                raise InvalidInput("obstacles", f"the live session holds at most {self._max_obstacles}")
            old_ids = [o.id for o in self._scenario.obstacles]
            self._fleet.set_obstacles(0, new)
            self._fleet.set_target(0, new.target)
            self._fleet.set_params(0, new)
            self._fleet.observe()
            if self._ghost is not None:
                ghost = self._ghost_scenario(new)
                self._ghost.set_obstacles(0, ghost)
                self._ghost.set_target(0, ghost.target)
                self._ghost.set_params(0, ghost)
                self._ghost.observe()
            self._remap_distances(old_ids, [o.id for o in new.obstacles])
            self._scenario = new
            self._warnings = gain_bounds(new.controller, new.vehicle).warnings
            self._version += 1
            state = self._snapshot()
        self._publish(state)
        return state

    def set_obstacle(self, obstacle_id: str, position: Vec3 | None = None,
                     radius: float | None = None) -> SessionState:
        """Move and/or resize an obstacle."""
        with self._lock:
            sc = self._scenario
            try:
                old = sc.obstacle(obstacle_id)
            except KeyError:
                raise NotFound("obstacle", obstacle_id) from None
            pos = old.position
            if position is not None:
                # a moving obstacle is dropped where it is now and moves on from there:
                # its position at t = 0 is the drop less the way it has come since
                d = obstacle_displacement(old, self._fleet.time(0)) if old.moving else (0.0, 0.0, 0.0)
                pos = tuple(float(c) - dc for c, dc in zip(position, d, strict=True))  # type: ignore[assignment]
            new = replace(old, position=pos,
                          radius=float(radius) if radius is not None else old.radius)
            return self._edit(sc.with_obstacle(new))

    def add_obstacle(self, position: Vec3, radius: float, obstacle_id: str | None = None) -> Obstacle:
        """Add an obstacle; returns it (with its id)."""
        with self._lock:
            sc = self._scenario
            oid = obstacle_id or sc.next_obstacle_id()
            if any(o.id == oid for o in sc.obstacles):
                raise InvalidInput("id", f"obstacle {oid!r} exists already")
            ob = Obstacle(oid, tuple(float(c) for c in position), float(radius))  # type: ignore[arg-type]
            self._edit(sc.with_obstacle(ob))
            return ob

    def remove_obstacle(self, obstacle_id: str) -> SessionState:
        with self._lock:
            try:
                new = self._scenario.without_obstacle(obstacle_id)
            except KeyError:
                raise NotFound("obstacle", obstacle_id) from None
            return self._edit(new)

    def set_target(self, position: Vec3) -> SessionState:
        with self._lock:
            return self._edit(self._scenario.with_target(position))

    def set_controller(self, **changes: Any) -> SessionState:
        """Change controller parameters (ControllerParams field names, internal units)."""
        with self._lock:
            sc = self._scenario
            try:
                controller = replace(sc.controller, **changes)
            except TypeError as exc:
                raise InvalidInput("controller", str(exc)) from None
            return self._edit(replace(sc, controller=controller))

    # --- running ------------------------------------------------------------------

    def _advance_period(self) -> None:
        f = self._fleet
        f.advance(self._scenario.sim.control_every)
        if self._ghost is not None:
            self._ghost.advance(self._scenario.sim.control_every)
            self._ghost.drain_events(0)
            g = self._ghost.drain_log(0)
            xyz = g.samples[:, [L.LG_X, L.LG_Y, L.LG_Z]]
            self._ghost_path.extend(tuple(map(float, row)) for row in xyz)  # type: ignore[misc]
            if len(self._ghost_path) > GHOST_PATH_SAMPLES:
                del self._ghost_path[:len(self._ghost_path) // 4]
        traj = f.drain_log(0)
        if len(traj):
            self._append_samples(traj.samples, traj.distances)
        events = f.drain_events(0)
        if events:
            self._events.extend(events)
            del self._events[:-self._max_events]

    def tick(self, wall_dt: float) -> bool:
        """Advance by ``wall_dt`` wall-clock seconds times the time scale, if playing.

        Returns True if the simulation moved.
        """
        with self._lock:
            if not self._playing:
                return False
            period = self._scenario.sim.dt * self._scenario.sim.control_every
            self._sim_debt += min(wall_dt, 0.25) * self._time_scale
            moved = False
            while self._sim_debt >= period:
                self._advance_period()
                self._sim_debt -= period
                moved = True
            return moved

    def subscribe(self, fn: Callable[[SessionState], None]) -> Callable[[], None]:
        """Call ``fn(state)`` at every publish; returns a function that unsubscribes."""
        with self._lock:
            self._subscribers.append(fn)

        def unsubscribe() -> None:
            with self._lock:
                if fn in self._subscribers:
                    self._subscribers.remove(fn)

        return unsubscribe

    def _publish(self, state: SessionState) -> None:
        with self._lock:
            subscribers = list(self._subscribers)
        for fn in subscribers:
            try:
                fn(state)
            except Exception:  # a faulty subscriber must not stop the simulation
                import logging

                logging.getLogger(__name__).exception("session subscriber failed")

    def start(self) -> None:
        """Run the real-time loop in a background thread."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="quadavoid-sim", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the real-time loop and wait for its thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def _run(self) -> None:
        last = time.perf_counter()
        last_pub = 0.0
        while not self._stop.is_set():
            now = time.perf_counter()
            moved = self.tick(now - last)
            last = now
            if moved and now - last_pub >= self._publish_period:
                last_pub = now
                self._publish(self.state())
            self._stop.wait(0.004)
