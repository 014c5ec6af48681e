"""Runs: pack scenarios into the kernel's arrays, advance them, read results.

:class:`Fleet` holds N vehicles (one scenario each) in the arrays of
:mod:`.layout` and advances them through :func:`.kernel.advance`; a single
run is a fleet of one. :func:`simulate` runs one scenario to its end and
returns a :class:`RunResult`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from . import kernel, lockstep, swarm
from . import layout as L
from .facets import N_TRI
from .gains import gain_bounds
from .guidance.estimate import pack_perception
from .guidance.motion import obstacle_track
from .params import LAWS
from .readout import SAVED, FleetState
from .scenario import Facets, Obstacle, Row, Scenario
from .wind import pack_wind, start_gusts

__all__ = [
    "Outcome",
    "Event",
    "Trajectory",
    "RunResult",
    "SceneResult",
    "Fleet",
    "simulate_scene",
    "simulate",
    "obstacle_displacement",
    "TRAJECTORY_COLUMNS",
]


class Outcome(enum.StrEnum):
    """How a run ended."""

    ARRIVED = "arrived"
    """The vehicle stopped on the target."""
    COLLIDED = "collided"
    """The vehicle entered a boundary sphere."""
    STUCK = "stuck"
    """The vehicle made no progress towards the target for stuck_window."""
    TIMEOUT = "timeout"
    """The duration ran out first."""


def _sig(x: float) -> float:
    """x to 6 significant digits: a collision micrometres deep stays negative."""
    return float(f"{x:.6g}")


_OUTCOMES = {L.OUT_ARRIVED: Outcome.ARRIVED, L.OUT_COLLIDED: Outcome.COLLIDED,
             L.OUT_STUCK: Outcome.STUCK, L.OUT_TIMEOUT: Outcome.TIMEOUT}


@dataclass(frozen=True)
class Event:
    """Something the guidance decided or saw, at a time."""

    t: float
    """Simulated time in [s]."""
    type: str
    """One of detect, activate, leave_cone, complete, arrive, collision, stuck, follow,
    leave_follow."""
    obstacle: str | None = None
    """Id of the obstacle concerned, if any."""
    distance: float | None = None
    """Dt to the obstacle's centre at the event in [m] (detect, activate, collision)."""
    side: str | None = None
    """left or right (activate)."""
    alpha_deg: float | None = None
    """Collision-detection angle at the event in [deg] (leave_cone, complete)."""
    reason: str | None = None
    """Why the run is stuck (stuck): one of STUCK_REASONS."""

    def to_dict(self) -> dict[str, Any]:
        """The event as the run result lists it (absent fields left out)."""
        out: dict[str, Any] = {"t": round(self.t, 4), "type": self.type}
        if self.obstacle is not None:
            out["obstacle"] = self.obstacle
        if self.side is not None:
            out["side"] = self.side
        if self.distance is not None:
            out["distance"] = round(self.distance, 4)
        if self.alpha_deg is not None:
            out["alpha_deg"] = round(self.alpha_deg, 3)
        if self.reason is not None:
            out["reason"] = self.reason
        return out


STUCK_REASONS = {1: "at rest", 2: "recurring", 3: "no progress"}
"""A stuck event's reason by its kernel code (core/guidance/monitor.py): hovering at
rest; flying a cycle whose state keeps recurring; no progress for five stuck windows
(among moving obstacles, or with the escape engaged)."""


# Exported columns, with the unit of each (angles in degrees in exports).
TRAJECTORY_COLUMNS: tuple[tuple[str, str], ...] = (
    ("t", "s"), ("x", "m"), ("y", "m"), ("z", "m"),
    ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"),
    ("roll", "deg"), ("pitch", "deg"), ("yaw", "deg"),
    ("speed", "m/s"), ("yaw_rate", "deg/s"), ("mode", ""), ("obstacle", ""),
    ("alpha", "deg"), ("beta", "deg"), ("e", "deg"), ("clearance", "m"),
    ("heading", "deg"), ("omega_cmd", "deg/s"), ("speed_cmd", "m/s"), ("distance", "m"),
    ("rotor1", "rad/s"), ("rotor2", "rad/s"), ("rotor3", "rad/s"), ("rotor4", "rad/s"),
)
_COLUMN_SOURCE = {
    "t": L.LG_T, "x": L.LG_X, "y": L.LG_Y, "z": L.LG_Z, "vx": L.LG_VX, "vy": L.LG_VY,
    "vz": L.LG_VZ, "roll": L.LG_ROLL, "pitch": L.LG_PITCH, "yaw": L.LG_YAW,
    "speed": L.LG_SPEED, "yaw_rate": L.LG_YAW_RATE, "alpha": L.LG_ALPHA,
    "beta": L.LG_BETA, "e": L.LG_E, "clearance": L.LG_CLEARANCE, "heading": L.LG_HEADING,
    "omega_cmd": L.LG_OMEGA_CMD, "speed_cmd": L.LG_SPEED_CMD, "distance": L.LG_DT,
    "rotor1": L.LG_W1, "rotor2": L.LG_W2, "rotor3": L.LG_W3, "rotor4": L.LG_W4,
}
_DEGREES = {name for name, unit in TRAJECTORY_COLUMNS if unit.startswith("deg")}


@dataclass(frozen=True)
class Trajectory:
    """Logged samples of one vehicle, radians inside; :meth:`column` converts."""

    samples: np.ndarray
    """(n, N_LG) raw samples in the layout of :mod:`.layout` (radians)."""
    distances: np.ndarray
    """(n, M) Dt to each obstacle in [m]."""
    obstacle_ids: tuple[str, ...]
    """Ids of the M obstacles, in the order of ``distances``' columns."""
    obstacle_positions: np.ndarray | None = None
    """(n, M, 3) centre of each obstacle at each sample in [m]; None when none moves."""
    vehicle: str = ""
    """The vehicle's id in a scene of several; "" for a scene of one."""
    vehicle_ids: tuple[str, ...] = ()
    """The ids of the scene's vehicles (a focus on another vehicle names it)."""

    WIDTH: ClassVar[int] = L.N_LG
    """Values per raw sample (the columns of ``samples``)."""

    def __len__(self) -> int:
        return int(self.samples.shape[0])

    @property
    def t(self) -> np.ndarray:
        """Sample times in [s]."""
        return self.samples[:, L.LG_T]

    @staticmethod
    def times(samples: np.ndarray) -> np.ndarray:
        """The times [s] of raw ``samples`` (rows as in :attr:`samples`)."""
        return samples[:, L.LG_T]

    def modes(self, start: int = 0) -> tuple[str, ...]:
        """The guidance's mode at each sample from index ``start`` on."""
        return tuple(L.MODE_NAMES[int(m)] for m in self.samples[start:, L.LG_MODE])

    def raw(self, name: str) -> np.ndarray:
        """A numeric column in internal units (radians), by export name."""
        return self.samples[:, _COLUMN_SOURCE[name]]

    def column(self, name: str) -> np.ndarray | list[str]:
        """An export column in export units (degrees for angles)."""
        if name == "mode":
            return [L.MODE_NAMES[int(m)] for m in self.samples[:, L.LG_MODE]]
        if name == "obstacle":
            return [self.focus_name(int(j)) for j in self.samples[:, L.LG_OBSTACLE]]
        values = self.raw(name)
        return np.degrees(values) if name in _DEGREES else values

    def focus_name(self, j: int) -> str:
        """The id of what a sample's focus ``j`` names: an obstacle (j >= 0), another
        vehicle of the scene, or nothing ("")."""
        if j >= 0:
            return self.obstacle_ids[j]
        k = swarm.vehicle_of_code(j)
        return self.vehicle_ids[k] if 0 <= k < len(self.vehicle_ids) else ""

    def rows(self, columns: Sequence[str] | None = None) -> list[list[Any]]:
        """Rows of export values (None where not finite) in the order of ``columns``."""
        names = list(columns or [c for c, _ in TRAJECTORY_COLUMNS])
        cols = [self.column(c) for c in names]
        out: list[list[Any]] = []
        for k in range(len(self)):
            row: list[Any] = []
            for col in cols:
                v = col[k]
                if isinstance(v, str):
                    row.append(v)
                else:
                    fv = float(v)
                    row.append(round(fv, 6) if math.isfinite(fv) else None)
            out.append(row)
        return out


@dataclass(frozen=True)
class RunResult:
    """The outcome, metrics, events and trajectory of one run."""

    scenario: str
    """Scenario name."""
    outcome: Outcome
    """How the run ended."""
    end_time: float
    """Simulated time at the end in [s]."""
    arrival_time: float | None
    """Time of arrival on the target in [s], None if it did not arrive."""
    min_clearance: float
    """Least Dt - R over the run and all obstacles in [m] (inf with none)."""
    path_length: float
    """Length of the flown path in [m]."""
    events: tuple[Event, ...]
    """Events in time order."""
    trajectory: Trajectory
    """Logged samples."""
    warnings: tuple[str, ...] = ()
    """Broken gain bounds (eqs. 30-32) and other notes on the scenario."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Further metrics (max speed, max yaw rate)."""
    vehicle: str = ""
    """The vehicle's id in a scene of several; "" for a scene of one."""

    def to_dict(self) -> dict[str, Any]:
        """The run result as the API and ``--json`` give it."""
        out: dict[str, Any] = {"vehicle": self.vehicle} if self.vehicle else {}
        out |= {
            "scenario": self.scenario,
            "outcome": self.outcome.value,
            "arrival_time": None if self.arrival_time is None else round(self.arrival_time, 4),
            "min_clearance": None if math.isinf(self.min_clearance) else _sig(self.min_clearance),
            "path_length": round(self.path_length, 4),
            "end_time": round(self.end_time, 4),
            "events": [e.to_dict() for e in self.events],
            "warnings": list(self.warnings),
            "gains_ok": not any("eq." in w for w in self.warnings),
        }
        out.update({k: round(v, 5) if isinstance(v, float) else v for k, v in self.extra.items()})
        return out


def summary_outcome(outcomes: Sequence[Outcome | None]) -> Outcome:
    """A scene's outcome from its vehicles': arrived when all arrived; else collided if
    any collided, stuck if any is stuck, timeout otherwise."""
    for kind in (Outcome.COLLIDED, Outcome.STUCK):
        if kind in outcomes:
            return kind
    if all(o == Outcome.ARRIVED for o in outcomes):
        return Outcome.ARRIVED
    return Outcome.TIMEOUT


@dataclass(frozen=True)
class SceneResult:
    """The run of a scene of several vehicles: each vehicle's result and a summary."""

    scenario: str
    """Scenario name."""
    vehicles: tuple[RunResult, ...]
    """Each vehicle's result, in the scenario's order (``vehicle`` names it)."""
    min_separation: float
    """Least clearance between two vehicles' surfaces over the run, 3D, in [m]."""

    @property
    def outcome(self) -> Outcome:
        """All arrived; else collided if any collided, stuck if any is stuck, or timeout."""
        return summary_outcome([r.outcome for r in self.vehicles])

    @property
    def makespan(self) -> float | None:
        """When the last vehicle arrived in [s]; None unless all arrived."""
        times = [r.arrival_time for r in self.vehicles]
        return None if any(t is None for t in times) else max(t for t in times if t is not None)

    def first_collision(self) -> dict[str, Any] | None:
        """The earliest collision: time, vehicle, and what it hit (an obstacle's or a
        vehicle's id), or None."""
        best: dict[str, Any] | None = None
        for r in self.vehicles:
            for e in r.events:
                if e.type == "collision" and (best is None or e.t < best["t"]):
                    best = {"t": round(e.t, 4), "vehicle": r.vehicle, "with": e.obstacle}
        return best

    def to_dict(self) -> dict[str, Any]:
        """The summary and every vehicle's result, as the API and ``--json`` give them."""
        by = {o.value: [r.vehicle for r in self.vehicles if r.outcome == o] for o in Outcome}
        span = self.makespan
        each = [r.to_dict() for r in self.vehicles]
        clear = [d["min_clearance"] for d in each if d["min_clearance"] is not None]
        events = sorted(({"vehicle": r.vehicle, **e.to_dict()} for r in self.vehicles
                         for e in r.events), key=lambda e: e["t"])
        return {
            "scenario": self.scenario,
            "outcome": self.outcome.value,
            # a run's fields, of the scene: the last arrival, the least clearance, the paths
            # summed, the last end, every vehicle's events (named by it) in time order
            "arrival_time": None if span is None else round(span, 4),
            "min_clearance": min(clear) if clear else None,
            "path_length": round(sum(d["path_length"] for d in each), 4),
            "end_time": max(d["end_time"] for d in each),
            "events": events,
            "warnings": sorted({w for d in each for w in d["warnings"]}),
            "gains_ok": all(d["gains_ok"] for d in each),
            "n_vehicles": len(self.vehicles),
            "arrived": len(by["arrived"]),
            "collided": by["collided"],
            "stuck": by["stuck"],
            "timeout": by["timeout"],
            "first_collision": self.first_collision(),
            "makespan": None if span is None else round(span, 4),
            "min_separation": None if math.isinf(self.min_separation) else _sig(self.min_separation),
            "vehicles": each,
        }


def n_rows(sc: Scenario) -> int:
    """Kernel obstacle rows of a scenario (a mesh takes one per covering column)."""
    return sum(len(ob.rows()) for ob in sc.obstacles)


def _pack_motion(row: np.ndarray, ob: Obstacle) -> None:
    """Obstacle ``ob``'s motion into an OBS row (layout.OB_MOTION on); the row's
    position at t = 0 (OB_X0..OB_Z0) is the caller's."""
    if ob.path is not None and ob.moving:
        row[L.OB_MOTION] = L.MOTION_PATH
        row[L.OB_SPEED] = ob.path.speed
        row[L.OB_LOOP] = 1.0 if ob.path.loop else 0.0
        row[L.OB_NWP] = len(ob.path.waypoints)
        first = np.asarray(ob.path.waypoints[0], dtype=float)
        for k, wp in enumerate(ob.path.waypoints):
            row[L.OB_WP + 3 * k:L.OB_WP + 3 * k + 3] = np.asarray(wp, dtype=float) - first
    elif ob.velocity is not None and ob.moving:
        row[L.OB_MOTION] = L.MOTION_VELOCITY
        row[L.OB_VX:L.OB_VZ + 1] = ob.velocity


def pack_obstacle(out: np.ndarray, ob: Obstacle, t: float) -> int:
    """Write obstacle ``ob``'s kernel rows into ``out`` (at least its rows, N_OB), placed
    where they are at time t [s]: one row for a sphere or cylinder, one per covering
    column for a mesh, every row with the obstacle's motion, so that all of it moves
    alike (a cylinder's bottom and top faces with it). Returns the number of rows."""
    rows = ob.rows()
    for j, (shape, x, y, z, r, base, top) in enumerate(rows):
        row = out[j]
        row[:] = 0.0
        _pack_motion(row, ob)
        row[L.OB_X0:L.OB_Z0 + 1] = (x, y, z)
        row[L.OB_R] = r
        row[L.OB_SHAPE] = shape
        if row[L.OB_MOTION] == L.MOTION_STATIC:
            # at rest: its t = 0 position plus the displacement zero, as the kernel adds it
            # (a compiled call per obstacle costs a batch's fleet more than the sum)
            now = row[L.OB_X0:L.OB_Z0 + 1] + 0.0
        else:
            now = obstacle_positions(row, np.array([t]))[0]
        row[L.OB_X:L.OB_Z + 1] = now
        lift = now[2] - z
        row[L.OB_BASE] = base + lift
        row[L.OB_TOP] = top + lift
    return len(rows)


def obstacle_displacement(ob: Obstacle, t: float) -> tuple[float, float, float]:
    """How far obstacle ``ob`` has moved from its position at t = 0 by time t [s], in [m]:
    a drop at time t at point q puts its t = 0 position at q minus this."""
    row = np.zeros(L.N_OB)
    _pack_motion(row, ob)
    x, y, z = obstacle_positions(row, np.array([t]))[0]
    return float(x), float(y), float(z)


def obstacle_positions(row: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Positions [m] (len(times), 3) of the obstacle packed in OBS row ``row`` at ``times`` [s]."""
    out = np.empty((len(times), 1, 3))
    obstacle_track(row.reshape(1, 1, -1), 0, 1, np.asarray(times, dtype=float), out)
    return out[:, 0, :]


class Fleet:
    """N vehicles, each flying its own scenario, advanced together.

    A scenario of several vehicles (``Scenario.vehicles``) is a scene: its vehicles
    take consecutive rows (:attr:`scenes`), advance in lockstep and see each other
    (:mod:`.swarm`). Rows are vehicles: ``scenarios[i]`` is row i's flight.

    Args:
        scenarios: One scenario per scene (validated beforehand).
        halt: Stop each vehicle at its first outcome (headless runs, batches).
        log: Keep trajectory samples (off for batches that want only metrics).
        log_capacity: Samples kept per vehicle before :meth:`drain_log`;
            by default enough for the whole duration.
        event_capacity: Events kept per vehicle before :meth:`drain_events`.
        max_obstacles: Obstacle slots per vehicle (room for live additions).
        lockstep: Advance the vehicles side by side through the packed
            physics of :mod:`.lockstep` (batches) instead of one after another;
            the results are the same.
    """

    def __init__(
        self,
        scenarios: Sequence[Scenario],
        *,
        halt: bool = True,
        log: bool = True,
        log_capacity: int | None = None,
        event_capacity: int | None = None,
        max_obstacles: int | None = None,
        lockstep: bool = False,
    ) -> None:
        self.sources = list(scenarios)
        """The scenarios as given, one per scene."""
        self.scenes: list[tuple[int, int]] = []
        """Each scene's first row and number of vehicles."""
        flights: list[Scenario] = []
        for sc in self.sources:
            own = sc.flights()
            self.scenes.append((len(flights), len(own)))
            flights += own
        self.scenarios = flights
        self.swarm = any(count > 1 for _, count in self.scenes)
        """Some scene has several vehicles: the fleet flies through :mod:`.swarm`."""
        self.lockstep = lockstep
        n = len(self.scenarios)
        self._slots = np.zeros(n, dtype=np.int64)
        for first, count in self.scenes:
            self._slots[first:first + count] = swarm.slots_for(count)
        m = max([n_rows(s) + int(k) for s, k in zip(self.scenarios, self._slots, strict=True)]
                + [(max_obstacles or 0) + int(self._slots.max(initial=0)), 1])
        self.halt = halt
        self.X = np.zeros((n, L.N_X))
        self.CF = np.zeros((n, L.N_CF))
        self.CI = np.zeros((n, L.N_CI), dtype=np.int64)
        self.P = np.zeros((n, L.N_P))
        self.TGT = np.zeros((n, 3))
        self.OBS = np.zeros((n, m, L.N_OB))
        # the guidance's estimate of the obstacles, where it flies on one (core/guidance/estimate.py);
        # a live edit may turn it on, so every fleet has it (untouched pages cost nothing)
        self.OBE = np.zeros((n, m, L.N_OB))
        self.NOBS = np.zeros(n, dtype=np.int64)
        self.OI = np.zeros((n, m, L.N_OI), dtype=np.int64)
        self.OF = np.zeros((n, m, L.N_OF))
        self.TRI = np.zeros((0, N_TRI))
        """The mesh obstacles' triangles (core/facets.py), shared by the fleet's rows."""
        self._bands: dict[tuple, tuple[Facets, list[tuple[int, int]]]] = {}
        """A placed mesh -> its triangles and each column's (first row of TRI, count)."""
        self.owner: list[list[int]] = [[] for _ in range(n)]
        """owner[i][j]: the scenario obstacle that kernel row j of vehicle i belongs to."""
        self._mesh_seen: list[set[str]] = [set() for _ in range(n)]
        """Meshes whose detection was reported (one event a mesh, not one a column)."""
        if log:
            cap = log_capacity or max(int(s.sim.n_steps // s.sim.log_every) + 3 for s in self.scenarios)
        else:
            cap = 0
        self.LG = np.zeros((n, cap, L.N_LG))
        self.LD = np.full((n, cap, m), np.nan) if log else np.zeros((n, 0, m))
        ecap = event_capacity or (16 + 8 * m)
        self.EV = np.zeros((n, ecap, L.N_EV))
        # the guidance's work rows, with the escape's plan: allocated once, not a call
        self.scratch_f, self.scratch_i = kernel.guidance_scratch(self.OBS)
        self.SCN = np.array(self.scenes, dtype=np.int64).reshape(-1, 2)
        self.VEH = np.zeros((n, swarm.N_V), dtype=np.int64)
        self.SEP = np.full(n, math.inf)
        self.VOCC = np.full((n, max(1, int(self._slots.max(initial=0)))), -1, dtype=np.int64)
        for first, count in self.scenes:
            for k in range(count):
                i = first + k
                self.VEH[i, swarm.V_FIRST] = first
                self.VEH[i, swarm.V_COUNT] = count
                self.VEH[i, swarm.V_NSLOT] = self._slots[i]
                self.VEH[i, swarm.V_RECIP] = self.scenarios[i].controller.reciprocity == "reciprocal"
                if count > 1 and self._slots[i] == count - 1:  # all pairs: slot q, the q-th other
                    self.VOCC[i, :count - 1] = [first + q for q in range(count) if q != k]
        for i, sc in enumerate(self.scenarios):
            self._pack(i, sc)

    # --- packing ------------------------------------------------------------------

    def _pack(self, i: int, sc: Scenario) -> None:
        self.set_params(i, sc)
        self.set_target(i, sc.target)
        self.set_obstacles(i, sc)
        self._pack_state(i, sc)

    def set_params(self, i: int, sc: Scenario) -> None:
        """Load vehicle i's parameters from ``sc`` without touching its state."""
        v, g, c, s = sc.vehicle, sc.inner, sc.controller, sc.sim
        p = self.P[i]
        p[L.P_RMC] = v.radius
        p[L.P_MASS] = v.mass
        p[L.P_IX], p[L.P_IY], p[L.P_IZ] = v.inertia
        p[L.P_G] = v.gravity
        p[L.P_L] = v.arm_length
        p[L.P_B] = v.thrust_coefficient
        p[L.P_D] = v.drag_coefficient
        p[L.P_JR] = v.rotor_inertia
        p[L.P_WMIN] = v.rotor_speed_min
        p[L.P_WMAX] = v.rotor_speed_max
        p[L.P_TILT] = v.max_tilt
        p[L.P_KPV] = g.kp_velocity
        p[L.P_KIV] = g.ki_velocity
        p[L.P_KPATT] = g.kp_attitude
        p[L.P_KPRATE] = g.kp_rate
        p[L.P_KPYAW] = g.kp_yaw
        p[L.P_KPYAWRATE] = g.kp_yaw_rate
        p[L.P_KPALT] = g.kp_altitude
        p[L.P_KPCLIMB] = g.kp_climb
        p[L.P_KICLIMB] = g.ki_climb
        p[L.P_MAXCLIMB] = g.max_climb_rate
        p[L.P_MAXU4] = g.max_yaw_torque
        p[L.P_K1] = c.k1
        p[L.P_K2] = c.k2
        p[L.P_DDET] = c.d_detect
        p[L.P_DACT] = c.d_active
        p[L.P_V0] = c.cruise_speed
        p[L.P_VMAX] = c.max_speed
        p[L.P_WMAXYAW] = c.max_yaw_rate
        p[L.P_MARGIN] = c.completion_margin
        p[L.P_GUARD] = c.guard_margin
        p[L.P_KPHEAD] = c.kp_heading
        p[L.P_KPPOS] = c.kp_position
        p[L.P_ARRR] = c.arrive_radius
        p[L.P_ARRV] = c.arrive_speed
        p[L.P_STUCKW] = c.stuck_window
        p[L.P_STUCKP] = c.stuck_progress
        p[L.P_MAXACC] = c.max_accel
        p[L.P_BARRIER] = c.barrier_rate
        p[L.P_LAW] = LAWS.index(c.law)
        p[L.P_APF_REP] = c.apf_repulsion
        p[L.P_VO_TAU] = c.vo_horizon
        p[L.P_VO_MARGIN] = c.vo_margin
        p[L.P_REL_VMIN] = c.relative_min_speed
        p[L.P_REL_CLEAR] = c.relative_clearance
        p[L.P_ESCAPE] = float(L.ESCAPE_NAMES.index(c.escape))
        p[L.P_STUCKR] = c.stuck_radius
        p[L.P_FOLLOWC] = c.follow_clearance
        p[L.P_SAFETY] = float(L.SAFETY_NAMES.index(c.safety))
        p[L.P_DT] = s.dt
        p[L.P_CTRL_EVERY] = s.control_every
        p[L.P_LOG_EVERY] = s.log_every
        p[L.P_NSTEPS] = s.n_steps
        p[L.P_HALT] = 1.0 if self.halt else 0.0
        ix, iy, iz = v.inertia
        p[L.P_INV_M] = 1.0 / v.mass
        p[L.P_A_PHI] = (iy - iz) / ix
        p[L.P_G_PHI] = v.rotor_inertia / ix
        p[L.P_U_PHI] = v.arm_length / ix
        p[L.P_A_TH] = (iz - ix) / iy
        p[L.P_G_TH] = v.rotor_inertia / iy
        p[L.P_U_TH] = v.arm_length / iy
        p[L.P_A_PSI] = (ix - iy) / iz
        p[L.P_U_PSI] = 1.0 / iz
        p[L.P_TAN_TILT] = math.tan(v.max_tilt)
        # as the inner loop computed them from these columns: the same numbers
        p[L.P_RATE_PHI] = p[L.P_IX] / p[L.P_L] * p[L.P_KPRATE]
        p[L.P_RATE_TH] = p[L.P_IY] / p[L.P_L] * p[L.P_KPRATE]
        pack_wind(p, sc)
        pack_perception(p, sc.perception)

    def _pack_state(self, i: int, sc: Scenario) -> None:
        v = sc.vehicle
        h = sc.heading0
        x = self.X[i]
        x[:] = 0.0
        x[L.X_X], x[L.X_Y], x[L.X_Z] = sc.start
        x[L.X_VX] = sc.start_speed * math.cos(h)
        x[L.X_VY] = sc.start_speed * math.sin(h)
        x[L.X_PSI] = h
        cf = self.CF[i]
        cf[:] = 0.0
        cf[L.CF_PSI_CMD] = h
        cf[L.CF_VSPX] = x[L.X_VX]
        cf[L.CF_VSPY] = x[L.X_VY]
        cf[L.CF_SPEED_CMD] = sc.start_speed
        cf[L.CF_BEST_D] = max(math.hypot(sc.target[0] - sc.start[0], sc.target[1] - sc.start[1]),
                              abs(sc.target[2] - sc.start[2]))
        cf[L.CF_MIN_CLEAR] = math.inf
        cf[L.CF_VZ_MIN] = -math.inf  # the climb rate unbounded but by the inner loop's limit
        cf[L.CF_VZ_MAX] = math.inf
        cf[L.CF_SAFE_T] = -1.0
        cf[L.CF_CLEAR] = math.inf
        cf[L.CF_ARRIVE_T] = -1.0
        cf[L.CF_END_T] = -1.0
        cf[L.CF_SEC_EXT] = math.inf  # the stuck rule's section seeks a first minimum
        cf[L.CF_ZFLOOR] = -math.inf  # the altitude loop aims at the target's altitude
        cf[L.CF_ZCEIL] = math.inf
        cf[L.CF_ZT_SEEN] = math.nan  # the guidance has not looked at the target yet
        cf[L.CF_PSI_M] = h
        cf[L.CF_ALPHA] = cf[L.CF_BETA] = cf[L.CF_E] = cf[L.CF_FOCUS_DT] = math.nan  # no focus yet
        start_gusts(cf, sc)
        w = v.hover_rotor_speed
        cf[L.CF_W1] = cf[L.CF_W2] = cf[L.CF_W3] = cf[L.CF_W4] = w
        ci = self.CI[i]
        ci[:] = 0
        ci[L.CI_MODE] = L.MODE_CRUISE
        ci[L.CI_TRACK] = -1
        ci[L.CI_FOCUS] = -1
        self.OI[i] = 0

    def set_target(self, i: int, position: Sequence[float]) -> None:
        """Move vehicle i's target (seen at the next guidance update)."""
        self.TGT[i] = position

    def set_obstacles(self, i: int, sc: Scenario) -> None:
        """Load vehicle i's obstacles from ``sc``, keeping the guidance memory of kept ids.

        Each obstacle is one kernel row or, for a mesh, one per covering column.
        """
        old_keys = self._row_keys(i)
        rows: list[Row] = []
        owner: list[int] = []
        for k, ob in enumerate(sc.obstacles):
            ob_rows = ob.rows()
            rows += ob_rows
            owner += [k] * len(ob_rows)
        m = len(rows)
        n_slot = int(self._slots[i])
        if m + n_slot > self.OBS.shape[1]:
            raise ValueError(f"at most {self.OBS.shape[1] - n_slot} obstacle rows in this fleet")
        # the neighbour slots (core/swarm.py) follow the obstacle rows, their memory kept
        s0 = int(self.VEH[i, swarm.V_SLOT0])
        slots = (self.OBS[i, s0:s0 + n_slot].copy(), self.OI[i, s0:s0 + n_slot].copy(),
                 self.OF[i, s0:s0 + n_slot].copy())
        old_oi = self.OI[i].copy()
        self.OBS[i] = 0.0
        self.OI[i] = 0
        self.OF[i, :, L.OF_LOOK_DT] = 0.0  # measured afresh: the distance bound is of the old rows
        j = 0
        for ob in sc.obstacles:
            rows_of = pack_obstacle(self.OBS[i, j:], ob, self.time(i))
            if ob.shape == "mesh" and ob.facets is not None:
                for c, (start, count) in enumerate(self._facet_bands(ob)):
                    self.OBS[i, j + c, L.OB_TRI0] = start
                    self.OBS[i, j + c, L.OB_NTRI] = count
            j += rows_of
        self.OBS[i, m:m + n_slot], self.OI[i, m:m + n_slot], self.OF[i, m:m + n_slot] = slots
        self.VEH[i, swarm.V_SLOT0] = m
        if n_slot and s0 == 0 and not self.OBS[i, m:m + n_slot, L.OB_MOTION].any():
            self.OBS[i, m:m + n_slot, L.OB_MOTION] = L.MOTION_VEHICLE  # new slots: see_others fills
            self.OBS[i, m:m + n_slot, L.OB_X:L.OB_Y + 1] = swarm.PARK
        self.owner[i] = owner
        self.scenarios[i] = sc
        keys = self._row_keys(i)
        for j, key in enumerate(keys):
            if key in old_keys:
                self.OI[i, j] = old_oi[old_keys.index(key)]
        old_track = int(self.CI[i, L.CI_TRACK])
        if old_track >= 0:
            kept = old_track < len(old_keys) and old_keys[old_track] in keys
            self.CI[i, L.CI_TRACK] = keys.index(old_keys[old_track]) if kept else -1
        self.NOBS[i] = m + n_slot

    def _facet_bands(self, ob: Obstacle) -> list[tuple[int, int]]:
        """Mesh ``ob``'s triangles in the fleet's table, placed where the mesh is at
        t = 0: for each covering column, the first row and the count of the triangles
        that reach its height band (one copy a band; a placed mesh once a fleet)."""
        assert ob.facets is not None
        key = (id(ob.facets), ob.position, ob.yaw, ob.scale)
        known = self._bands.get(key)
        if known is not None and known[0] is ob.facets:
            return known[1]
        corners = ob.facets.placed(ob.position, ob.yaw, ob.scale)
        z_lo, z_hi = corners[:, :, 2].min(axis=1), corners[:, :, 2].max(axis=1)
        bands: dict[tuple[float, float], tuple[int, int]] = {}
        out = []
        parts = [self.TRI]
        size = len(self.TRI)
        for row in ob.rows():
            band = (row[5], row[6])  # the column's bottom and top faces [m]
            if band not in bands:
                near = corners[(z_hi >= band[0]) & (z_lo <= band[1])].reshape(-1, N_TRI)
                bands[band] = (size, len(near))
                parts.append(near)
                size += len(near)
            out.append(bands[band])
        self.TRI = np.concatenate(parts)
        self._bands[key] = (ob.facets, out)  # the facets held: their id stays theirs
        return out

    def _row_keys(self, i: int) -> list[tuple[str, int]]:
        """(obstacle id, column) of each kernel row of vehicle i."""
        ids = [o.id for o in self.scenarios[i].obstacles]
        keys = []
        for j, k in enumerate(self.owner[i]):
            keys.append((ids[k], j - self.owner[i].index(k)))
        return keys

    def row_owner(self, i: int, j: int) -> int:
        """The scenario obstacle (index) of kernel row j of vehicle i, -1 for none."""
        return self.owner[i][j] if 0 <= j < len(self.owner[i]) else -1

    def is_mesh(self, i: int, k: int) -> bool:
        """Vehicle i's obstacle k is a mesh (several kernel rows)."""
        return self.scenarios[i].obstacles[k].shape == "mesh"

    def obstacle_rows(self, i: int, k: int) -> list[int]:
        """The kernel rows of vehicle i's obstacle k."""
        return [j for j, o in enumerate(self.owner[i]) if o == k]

    # --- running ------------------------------------------------------------------

    def advance(self, n_steps: int) -> None:
        """Advance every vehicle by up to ``n_steps`` physics steps."""
        if self.swarm:
            swarm.advance_scenes(self.X, self.CF, self.CI, self.P, self.TGT, self.OBS, self.OBE,
                                 self.NOBS, self.TRI, self.OI, self.OF, self.EV, self.LG, self.LD,
                                 self.scratch_f, self.scratch_i, int(n_steps), self.SCN, self.VEH,
                                 self.VOCC, self.SEP)
            return
        advance = lockstep.advance_lockstep if self.lockstep else kernel.advance
        advance(self.X, self.CF, self.CI, self.P, self.TGT, self.OBS, self.OBE, self.NOBS, self.TRI,
                self.OI, self.OF, self.EV, self.LG, self.LD, self.scratch_f, self.scratch_i,
                int(n_steps))

    def observe(self) -> None:
        """Refresh the obstacle geometry where the vehicles stand, without advancing."""
        kernel.observe(self.X, self.P, self.OBS, self.NOBS, self.OI, self.OF)

    def run(self) -> None:
        """Advance every vehicle until it ends (its outcome, or its duration)."""
        self.advance(int(self.P[:, L.P_NSTEPS].max()) + 1)

    # --- reading ------------------------------------------------------------------

    def save(self) -> FleetState:
        """The state of the flight now (copies, the obstacle rows in use), to be read out or
        flown on from later (:meth:`restore`)."""
        return FleetState.of(self._arrays(), int(self.NOBS.max(initial=0)))

    def view(self) -> FleetState:
        """The state now, to be read out at once: the fleet's own arrays (no copy), valid until
        it advances or is edited."""
        return FleetState.of(self._arrays(), int(self.NOBS.max(initial=0)), copy=False)

    def restore(self, state: FleetState) -> None:
        """Put the vehicles back in a saved ``state`` (:meth:`save`), their logs and events
        empty. The obstacles should be those of then (:meth:`set_obstacles`) for the
        guidance's memory of them to fit; set those of now afterwards."""
        state.restore_into(self._arrays())

    def _arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in SAVED}

    def position(self, i: int) -> tuple[float, float, float]:
        """Where vehicle i is now [m]."""
        x = self.X[i]
        return (float(x[L.X_X]), float(x[L.X_Y]), float(x[L.X_Z]))

    def time(self, i: int) -> float:
        """Simulated time of vehicle i in [s]."""
        return float(self.CI[i, L.CI_STEP] * self.P[i, L.P_DT])

    def outcome(self, i: int) -> Outcome | None:
        """Outcome of vehicle i so far, None while it flies on undecided."""
        return _OUTCOMES.get(int(self.CI[i, L.CI_OUTCOME]))

    def events(self, i: int, start: int = 0) -> list[Event]:
        """Events of vehicle i from index ``start`` of its buffer."""
        return self._events(i, start, set())

    def _events(self, i: int, start: int, seen: set[str]) -> list[Event]:
        """The events, a mesh's detection reported once while any of its columns stays
        detected (``seen``: the meshes reported already)."""
        ids = [o.id for o in self.scenarios[i].obstacles]
        mates = self.vehicle_ids(i)
        out = []
        for row in self.EV[i, start:int(self.CI[i, L.CI_NEV])]:
            kind = L.EVENT_NAMES[int(row[L.EV_TYPE])]
            code = int(row[L.EV_OBSTACLE])
            k = self.row_owner(i, code)
            ob = ids[k] if k >= 0 else None
            mate = swarm.vehicle_of_code(code)
            if 0 <= mate < len(mates):
                ob = mates[mate]  # another vehicle of the scene, by its id
            if kind == "detect" and ob is not None and k >= 0 and self.is_mesh(i, k):
                if ob in seen:
                    continue  # another column of the same mesh: the mesh was detected once
                seen.add(ob)
            side = {1: "left", -1: "right"}.get(int(row[L.EV_SIDE]))
            value = float(row[L.EV_VALUE])
            if kind in ("detect", "activate", "collision"):
                ev = Event(float(row[L.EV_T]), kind, ob, distance=value,
                           side=side if kind == "activate" else None)
            elif kind in ("leave_cone", "complete"):
                ev = Event(float(row[L.EV_T]), kind, ob, alpha_deg=math.degrees(value))
            elif kind == "stuck":
                ev = Event(float(row[L.EV_T]), kind, reason=STUCK_REASONS.get(int(row[L.EV_SIDE])))
            else:
                ev = Event(float(row[L.EV_T]), kind)
            out.append(ev)
        return out

    def vehicle_ids(self, i: int) -> tuple[str, ...]:
        """The ids of the vehicles in row i's scene (() for a scene of one)."""
        first, count = int(self.VEH[i, swarm.V_FIRST]), int(self.VEH[i, swarm.V_COUNT])
        if count <= 1:
            return ()
        return tuple(self.scenarios[first + k].vehicle_id for k in range(count))

    def min_separation(self, i: int) -> float:
        """Least clearance [m] between vehicle i's surface and another vehicle's, 3D, over
        the guidance updates so far (inf in a scene of one)."""
        return float(self.SEP[i])

    def scene_rows(self, s: int) -> range:
        """The rows of scene s."""
        first, count = self.scenes[s]
        return range(first, first + count)

    def scene_done(self, s: int) -> bool:
        """Every vehicle of scene s has an outcome."""
        return all(self.outcome(i) is not None for i in self.scene_rows(s))

    def scene_metrics(self, s: int) -> dict[str, Any]:
        """Outcome and metrics of scene s: a scene of one, its vehicle's
        (:meth:`metrics`); of several, the summary (the outcome of
        :func:`summary_outcome`, the makespan as arrival_time, the least clearance
        and the path lengths summed) with the vehicles' counts by outcome and the
        least separation between two vehicles."""
        rows = self.scene_rows(s)
        if len(rows) == 1:
            return self.metrics(rows[0])
        each = [self.metrics(i) for i in rows]
        outcomes = [self.outcome(i) for i in rows]
        done = all(o is not None for o in outcomes)
        arrivals = [m["arrival_time"] for m in each]
        out: dict[str, Any] = {
            "outcome": summary_outcome(outcomes).value if done else None,
            "end_time": max(m["end_time"] for m in each),
            "arrival_time": None if None in arrivals else max(arrivals),
            "min_clearance": min(m["min_clearance"] for m in each),
            "path_length": sum(m["path_length"] for m in each),
            "n_vehicles": len(rows),
            "min_separation": min(self.min_separation(i) for i in rows),
        }
        for o in Outcome:
            out[f"n_{o.value}"] = sum(1 for x in outcomes if x == o)
        return out

    def scene_result(self, s: int) -> SceneResult:
        """The :class:`SceneResult` of scene s."""
        rows = self.scene_rows(s)
        return SceneResult(self.sources[s].name, tuple(self.result(i) for i in rows),
                           min(self.min_separation(i) for i in rows))

    def drain_events(self, i: int) -> list[Event]:
        """Events of vehicle i since the last drain; empties its buffer."""
        ids = [o.id for o in self.scenarios[i].obstacles]
        seen = self._mesh_seen[i]
        for k, ob_id in enumerate(ids):  # a mesh none of whose columns is detected now is forgotten
            if ob_id in seen and not any(self.OI[i, j, L.OI_DETECTED] for j in self.obstacle_rows(i, k)):
                seen.discard(ob_id)
        seen &= set(ids)
        out = self._events(i, 0, seen)
        self.CI[i, L.CI_NEV] = 0
        return out

    def trajectory(self, i: int) -> Trajectory:
        """Samples logged for vehicle i (since the last drain)."""
        n = int(self.CI[i, L.CI_NLOG])
        obstacles = self.scenarios[i].obstacles
        samples = self.LG[i, :n].copy()
        rows = self.LD[i, :n, :len(self.owner[i])]
        if len(self.owner[i]) == len(obstacles):
            distances = rows.copy()
        else:  # a mesh's distance is its nearest column's
            distances = np.full((n, len(obstacles)), np.nan)
            for k in range(len(obstacles)):
                distances[:, k] = np.min(rows[:, self.obstacle_rows(i, k)], axis=1)
            focus = samples[:, L.LG_OBSTACLE].astype(np.int64)
            samples[:, L.LG_OBSTACLE] = [self.row_owner(i, j) for j in focus]
        positions = None
        if any(o.moving for o in obstacles):
            # where each obstacle's ``position`` is (a mesh's origin, a cylinder's
            # bottom centre), one per scenario obstacle, not per kernel row
            m = len(obstacles)
            track = np.zeros((1, m, L.N_OB))
            for k, ob in enumerate(obstacles):
                _pack_motion(track[0, k], ob)
                track[0, k, L.OB_X0:L.OB_Z0 + 1] = ob.position
            positions = np.empty((n, m, 3))
            obstacle_track(track, 0, m, samples[:, L.LG_T].copy(), positions)
        return Trajectory(samples, distances, tuple(o.id for o in obstacles), positions,
                          self.scenarios[i].vehicle_id, self.vehicle_ids(i))

    def drain_log(self, i: int) -> Trajectory:
        """Samples of vehicle i since the last drain; empties its buffer."""
        out = self.trajectory(i)
        self.CI[i, L.CI_NLOG] = 0
        self.LD[i, :, :] = np.nan
        return out

    def metrics(self, i: int) -> dict[str, Any]:
        """Outcome and metrics of vehicle i as plain values."""
        arrive = float(self.CF[i, L.CF_ARRIVE_T])
        outcome = self.outcome(i)
        return {
            "outcome": outcome.value if outcome else None,
            "end_time": self.time(i),
            "arrival_time": arrive if arrive >= 0.0 else None,
            "min_clearance": float(self.CF[i, L.CF_MIN_CLEAR]),
            "path_length": float(self.CF[i, L.CF_PATH]),
        }

    def result(self, i: int) -> RunResult:
        """The :class:`RunResult` of vehicle i."""
        sc = self.scenarios[i]
        met = self.metrics(i)
        traj = self.trajectory(i)
        extra: dict[str, Any] = {}
        if len(traj):
            extra["max_speed"] = float(np.nanmax(traj.raw("speed")))
            extra["max_yaw_rate_deg"] = float(np.degrees(np.nanmax(np.abs(traj.raw("yaw_rate")))))
        lost = int(self.CI[i, L.CI_EV_LOST])
        warnings = list(gain_bounds(sc.controller, sc.vehicle).warnings)
        if lost:
            warnings.append(f"{lost} events were not recorded (event buffer full)")
        return RunResult(
            scenario=sc.name,
            outcome=self.outcome(i) or Outcome.TIMEOUT,
            end_time=met["end_time"],
            arrival_time=met["arrival_time"],
            min_clearance=met["min_clearance"],
            path_length=met["path_length"],
            events=tuple(self.events(i)),
            trajectory=traj,
            warnings=tuple(warnings),
            extra=extra,
            vehicle=sc.vehicle_id,
        )


def simulate(scenario: Scenario, *, log: bool = True) -> RunResult:
    """Run one scenario of one vehicle headless to its end and return its
    :class:`RunResult` (a scene of several: :func:`simulate_scene`)."""
    if scenario.vehicles:
        raise ValueError(f"{scenario.name} has {len(scenario.vehicles)} vehicles: simulate_scene flies it")
    fleet = Fleet([scenario], halt=True, log=log)
    fleet.run()
    return fleet.result(0)


def simulate_scene(scenario: Scenario, *, log: bool = True) -> SceneResult:
    """Run a scenario of any number of vehicles headless until every vehicle has ended,
    and return its :class:`SceneResult` (one vehicle: one result in it)."""
    fleet = Fleet([scenario], halt=True, log=log)
    fleet.run()
    return fleet.scene_result(0)
