"""A fleet's state read out in named values, and saved to be flown on from later.

The kernel's packed arrays (:mod:`.layout`) are read and written by the kernel,
:class:`~quadavoid_app.core.Fleet` and this module only. Whoever shows a
flight (the live session, the viewer, the exports) reads a
:class:`VehicleReadout` per vehicle and an :class:`ObstacleReadout` per kernel
row of its obstacles; whoever branches a flight saves a :class:`FleetState` and
gives it back to :meth:`Fleet.restore <quadavoid_app.core.Fleet.restore>`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from . import layout as L

__all__ = ["VehicleReadout", "ObstacleReadout", "FleetState", "OUTCOME_NAMES"]

Vec = tuple[float, float, float]
"""A point or velocity (x, y, z) [m, m/s]."""

OUTCOME_NAMES: dict[int, str] = {L.OUT_ARRIVED: "arrived", L.OUT_COLLIDED: "collided",
                                 L.OUT_STUCK: "stuck", L.OUT_TIMEOUT: "timeout"}
"""The outcome's name by its kernel code (no entry: none yet)."""

SAVED = ("X", "CF", "CI", "TGT", "OBS", "OI", "OF")
"""The arrays that make the state of a flight: the vehicles, their guidance and its memory of
the obstacles (the parameters are the scenario's, set again on restore)."""
_PER_ROW = ("OBS", "OI", "OF")


@dataclass(frozen=True)
class VehicleReadout:
    """One vehicle and its guidance at one time (units as named, angles in radians)."""

    position: Vec
    """[m]."""
    velocity: Vec
    """[m/s]."""
    euler: Vec
    """(roll, pitch, yaw) [rad]."""
    yaw_rate: float
    """Measured yaw rate [rad/s]."""
    speed: float
    """Horizontal speed [m/s]."""
    mode: str
    """cruise, avoid, coast, approach, arrived or follow."""
    outcome: str | None
    """arrived, collided, stuck or timeout; None while it flies undecided."""
    end_t: float | None
    """Time of the outcome [s]; None without one."""
    heading: float
    """psi_m used by the guidance [rad]."""
    omega_cmd: float
    """Heading-rate set point [rad/s]."""
    speed_cmd: float
    """Speed set point [m/s]."""
    alpha: float
    """psi_m - psi_mo of the focus [rad] (NaN without one)."""
    beta: float
    """Signed cone half-angle of the focus [rad]: beta+ (left) or beta- (right)."""
    e: float
    """beta - alpha [rad]."""
    focus_distance: float
    """Dt to the focus [m]."""
    clearance: float
    """Least Dt - R now [m]."""
    min_clearance: float
    """Least Dt - R so far [m]."""
    rotor_speeds: tuple[float, float, float, float]
    """[rad/s]."""
    target: Vec
    """The target flown to [m]."""
    tracked_row: int
    """Kernel row of the obstacle tracked (-1: none)."""
    focus_row: int
    """Kernel row of the focus of the readouts (-1: none)."""
    side: int
    """+1 avoiding on the left, -1 on the right, 0 neither."""

    @property
    def tracking(self) -> bool:
        """The guidance is avoiding or coasting past an obstacle (it tracks one)."""
        return self.mode in ("avoid", "coast")


@dataclass(frozen=True)
class ObstacleReadout:
    """What the guidance made of one kernel row of an obstacle at its last update."""

    distance: float
    """Dt in the flight plane [m]."""
    bearing: float
    """psi_mo, bearing from the vehicle [rad]."""
    alpha: float
    """psi_m - psi_mo [rad]."""
    beta: float
    """Cone half-angle [rad]."""
    distance_3d: float
    """Distance in 3D [m]."""
    boundary: float
    """R = R_mc + R_ob [m] (as the 3D distance measures it)."""
    section_radius: float
    """Radius of its section at the vehicle's altitude [m]; 0 when the plane misses it."""
    state: str
    """unseen, detected, threat, tracked or cleared."""
    group: int
    """Its merged-cone group, -1 when not detected."""

    @property
    def gap(self) -> float:
        """distance_3d - boundary [m]: negative inside the boundary."""
        return self.distance_3d - self.boundary

    @property
    def colliding(self) -> bool:
        return self.distance_3d < self.boundary


@dataclass(frozen=True)
class FleetState:
    """The state of every vehicle of a fleet at one time, saved (copies) or viewed (the
    fleet's own arrays, valid until it advances)."""

    arrays: dict[str, np.ndarray] = field(repr=False)
    """The saved arrays by name, one row a vehicle, trimmed to the obstacle rows in use."""
    vehicles: int
    """Vehicles of the fleet."""

    @classmethod
    def of(cls, fleet: Mapping[str, np.ndarray], rows: int | None = None, copy: bool = True) -> FleetState:
        """The state in a fleet's arrays (by their names, :data:`SAVED`), the obstacle arrays
        trimmed to ``rows`` rows (default all)."""
        arrays = {}
        for name in SAVED:
            a = fleet[name]
            if name in _PER_ROW and rows is not None:
                a = a[:, :rows]
            arrays[name] = a.copy() if copy else a
        return cls(arrays, len(arrays["X"]))

    def restore_into(self, fleet: Mapping[str, np.ndarray]) -> None:
        """Write this state into a fleet's arrays (of the same vehicles, by their names), its
        logs and events empty."""
        for name in SAVED:
            rows = fleet[name]
            saved = self.arrays[name]
            if name in _PER_ROW:
                rows[:] = 0
                rows[:, :saved.shape[1]] = saved
            else:
                rows[:] = saved
        fleet["CI"][:, L.CI_NEV] = 0
        fleet["CI"][:, L.CI_NLOG] = 0

    def vehicle(self, i: int) -> VehicleReadout:
        """Vehicle i."""
        a = self.arrays
        x, cf, ci, tgt = a["X"][i], a["CF"][i], a["CI"][i], a["TGT"][i]
        outcome = OUTCOME_NAMES.get(int(ci[L.CI_OUTCOME]))
        return VehicleReadout(
            position=(float(x[L.X_X]), float(x[L.X_Y]), float(x[L.X_Z])),
            velocity=(float(x[L.X_VX]), float(x[L.X_VY]), float(x[L.X_VZ])),
            euler=(float(x[L.X_PHI]), float(x[L.X_THETA]), float(x[L.X_PSI])),
            yaw_rate=float(x[L.X_DPSI]), speed=float(math.hypot(x[L.X_VX], x[L.X_VY])),
            mode=L.MODE_NAMES[int(ci[L.CI_MODE])], outcome=outcome,
            end_t=float(cf[L.CF_END_T]) if outcome is not None else None,
            heading=float(cf[L.CF_PSI_M]), omega_cmd=float(cf[L.CF_OMEGA]),
            speed_cmd=float(cf[L.CF_SPEED_CMD]),
            alpha=float(cf[L.CF_ALPHA]), beta=float(cf[L.CF_BETA]), e=float(cf[L.CF_E]),
            focus_distance=float(cf[L.CF_FOCUS_DT]),
            clearance=float(cf[L.CF_CLEAR]), min_clearance=float(cf[L.CF_MIN_CLEAR]),
            rotor_speeds=(float(cf[L.CF_W1]), float(cf[L.CF_W2]), float(cf[L.CF_W3]),
                          float(cf[L.CF_W4])),
            target=(float(tgt[0]), float(tgt[1]), float(tgt[2])),
            tracked_row=int(ci[L.CI_TRACK]), focus_row=int(ci[L.CI_FOCUS]),
            side=int(ci[L.CI_SIDE]),
        )

    def obstacle_rows(self, i: int) -> list[ObstacleReadout]:
        """Each kernel row of vehicle i's obstacles (those in use)."""
        of_, oi_ = self.arrays["OF"][i], self.arrays["OI"][i]
        return [ObstacleReadout(
            distance=float(of[L.OF_DT]), bearing=float(of[L.OF_PSI_MO]),
            alpha=float(of[L.OF_ALPHA]), beta=float(of[L.OF_BETA]),
            distance_3d=float(of[L.OF_D3]), boundary=float(of[L.OF_RB]),
            section_radius=float(of[L.OF_R]),
            state=L.OBSTACLE_STATE_NAMES[int(oi[L.OI_STATE])], group=int(oi[L.OI_GROUP]),
        ) for of, oi in zip(of_, oi_, strict=True)]

    def ended(self) -> bool:
        """Every vehicle has its outcome."""
        return all(int(c[L.CI_OUTCOME]) != L.OUT_NONE for c in self.arrays["CI"][:self.vehicles])
