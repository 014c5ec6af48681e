"""Every physical and controller parameter, with its unit and its source.

This is the one place where numbers live. Values from the paper's Table 1
say so; the values the paper leaves out are chosen here and cite where they
come from. All angles are radians here; scenario files use degrees and the
file layer converts.

Sources:
    [T1]  Thanh, Phi, Hong (IJARS 2018), Table 1.
    [B07] S. Bouabdallah, "Design and control of quadrotors with application
          to autonomous flying", EPFL thesis 3727, 2007 (OS4 platform):
          arm length, thrust and drag coefficients, rotor inertia.
    [INNER] Chosen here by pole placement on the paper's inertias (attitude
          poles at about 20 rad/s with damping 0.9, velocity loop about 2.5
          rad/s, altitude about 2 rad/s), so the inner loops are ten times
          faster than the guidance they serve; see docs/method.md.
    [CG98] A. Chakravarthy, D. Ghose, "Obstacle avoidance in a dynamic
          environment: a collision cone approach", IEEE Trans. SMC-A 28(5),
          1998: the cone of a moving obstacle holds the relative velocity.
    [K86] O. Khatib, "Real-time obstacle avoidance for manipulators and
          mobile robots", IJRR 5(1), 1986: attractive and repulsive (FIRAS)
          potentials.
    [FS98] P. Fiorini, Z. Shiller, "Motion planning in dynamic environments
          using velocity obstacles", IJRR 17(7), 1998.
    [MIL] MIL-F-8785C, "Flying qualities of piloted airplanes", 1980, section 3.7
          (the Dryden turbulence model), as carried by MIL-HDBK-1797, 1997.
    [H65] S. F. Hoerner, "Fluid-dynamic drag", 1965, ch. 3: a bluff body's drag
          coefficient C_D is about 1 on its frontal area.
    [BG11] J. van den Berg, S. J. Guy, M. Lin, D. Manocha, "Reciprocal n-body
          collision avoidance", Robotics Research (ISRR 2009), Springer, 2011: ORCA.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

__all__ = [
    "LAWS",
    "VehicleParams",
    "InnerLoopGains",
    "ControllerParams",
    "SimParams",
    "WindParams",
    "Environment",
    "PerceptionParams",
]


LAWS = ("thanh2018", "thanh2018-relative", "apf", "vo", "orca")
"""Guidance laws by name (``controller.law``), in the order of their kernel numbers."""


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body and rotor parameters of the quadcopter (eqs. 1-2)."""

    radius: float = 0.35
    """R_mc: vehicle radius including propellers in [m]. [T1]"""
    mass: float = 1.12
    """m: mass in [kg]. [T1]"""
    inertia: tuple[float, float, float] = (0.0119, 0.0119, 0.0223)
    """(Ix, Iy, Iz): principal moments of inertia in [kg m^2]. [T1]"""
    gravity: float = 9.81
    """g: gravitational acceleration in [m/s^2]. [T1]"""
    arm_length: float = 0.23
    """l: centre-to-rotor distance in [m]. [B07]"""
    thrust_coefficient: float = 3.13e-5
    """b: rotor thrust per squared rotor speed in [N s^2]. [B07]"""
    drag_coefficient: float = 7.5e-7
    """d: rotor drag torque per squared rotor speed in [N m s^2]. [B07]"""
    rotor_inertia: float = 6.0e-5
    """J_r: rotor inertia about its axis in [kg m^2]. [B07]"""
    rotor_speed_min: float = 0.0
    """Lowest rotor speed in [rad/s]: rotors do not reverse."""
    rotor_speed_max: float = 500.0
    """Highest rotor speed in [rad/s]: thrust-to-weight 2.85 at this mass."""
    max_tilt: float = math.radians(30.0)
    """Largest roll or pitch set point in [rad]."""
    air_drag: tuple[float, float, float] = (0.025, 0.025, 0.06)
    """(c_x, c_y, c_z): the airframe's drag F_k = -c_k |v_a| v_a,k on each world axis,
    v_a the velocity relative to the air, in [kg/m] (= 0.5 rho C_D A); acts only where
    wind is set (core/wind.py). 0.5 x 1.225 kg/m^3 x C_D 1 [H65] x A, A about 0.04 m^2
    seen from the side and 0.1 m^2 from above (arms, hub and rotor disks of a 0.7 m
    frame)."""

    @property
    def hover_rotor_speed(self) -> float:
        """Rotor speed that holds the vehicle's weight in [rad/s]."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.thrust_coefficient))


@dataclass(frozen=True)
class InnerLoopGains:
    """Cascaded PID of the inner loop: velocity -> attitude -> rate. [INNER]"""

    kp_velocity: float = 2.5
    """Horizontal velocity error to acceleration in [1/s]."""
    ki_velocity: float = 0.0
    """Integral of velocity error to acceleration in [1/s^2]."""
    kp_attitude: float = 11.0
    """Roll/pitch angle error to rate set point in [1/s]."""
    kp_rate: float = 36.0
    """Roll/pitch rate error to angular acceleration in [1/s]."""
    kp_yaw: float = 6.0
    """Yaw angle error to yaw-rate set point in [1/s]."""
    kp_yaw_rate: float = 20.0
    """Yaw-rate error to yaw acceleration in [1/s]."""
    kp_altitude: float = 1.5
    """Altitude error to climb-rate set point in [1/s]."""
    kp_climb: float = 4.0
    """Climb-rate error to vertical acceleration in [1/s]."""
    ki_climb: float = 1.0
    """Integral of climb-rate error to vertical acceleration in [1/s^2]."""
    max_climb_rate: float = 2.0
    """Largest climb or sink rate set point in [m/s]."""
    max_yaw_torque: float = 0.15
    """Largest |U4| asked of the rotors in [N m], so yaw never steals lift."""


@dataclass(frozen=True)
class ControllerParams:
    """Outer loop: the paper's guidance law and the target approach."""

    k1: float = 0.3
    """Speed and heading gain of eqs. 24-25 in [1/s]. [T1]"""
    k2: float = 0.4
    """Heading error gain of eq. 25 in [1/s]. [T1]"""
    d_detect: float = 8.0
    """D_detect: sensing range in [m]. [T1]"""
    d_active: float = 6.0
    """D_active: activation range in [m], 0 < D_active <= D_detect. [T1]"""
    cruise_speed: float = 2.0
    """v0 (v_mc0): cruise and approach speed in [m/s]. [T1]"""
    max_speed: float = 5.0
    """v_max: largest speed set point in [m/s]. [T1]"""
    max_yaw_rate: float = math.radians(100.0)
    """omega_max: largest heading-rate set point in [rad/s]. [T1]"""
    radius_min: float = 0.1
    """R_ob_min: smallest obstacle radius accepted, used in eq. 28, in [m]. [T1]"""
    radius_max: float = 3.0
    """R_ob_max: largest obstacle radius accepted, used in eq. 29, in [m]. [T1]"""
    completion_margin: float = math.radians(0.5)
    """delta: the guidance tracks beta +/- delta, just outside the cone edge,
    so that alpha leaves the cone in finite time (docs/method.md, departure 1) in [rad]."""
    guard_margin: float = math.radians(3.0)
    """Approach heading kept this far outside an armed cone (docs/method.md, departure 2) in [rad]."""
    max_accel: float = 1.0
    """Largest rate at which the speed set point rises in [m/s^2]; it falls at once,
    since the slow-down near an obstacle is what keeps the vehicle out of it."""
    barrier_rate: float = 2.0
    """The speed towards a detected sphere is held below barrier_rate x clearance,
    so lags in the inner loops cannot carry the vehicle into it (docs/method.md, departure 1) in [1/s]."""
    kp_heading: float = 1.0
    """Kp_yaw of eq. 43: heading error to heading rate in [1/s]."""
    stop_radius: float = 1.0
    """Within this distance of T the speed set point shrinks to 0 (eqs. 46-49) in [m]."""
    arrive_radius: float = 0.1
    """Arrived when this close to T in the plane ... in [m]."""
    arrive_speed: float = 0.1
    """... and slower than this in [m/s]."""
    stuck_window: float = 20.0
    """The stuck rule's time scale in [s]: among obstacles at rest, stuck when, after one
    of these windows without stuck_progress towards T, the vehicle has been at rest for
    a window or its state has come back over two laps of a cycle and has kept coming back
    for 15 windows (core/guidance/monitor.py, STUCK_HOLD);
    among moving ones, when for five windows it has come no closer to T by stuck_progress
    and is back within stuck_radius of a place it held between half a window and two
    windows ago, or for ten windows without progress."""
    stuck_progress: float = 0.5
    """Least progress towards T that counts as progress for the stuck rule in [m]."""
    law: str = "thanh2018"
    """The guidance law, one of :data:`LAWS`: ``thanh2018`` the paper's law [T1];
    ``thanh2018-relative`` the same law on the velocity relative to each
    obstacle [CG98]; ``apf`` a potential field [K86]; ``vo`` velocity obstacles [FS98];
    ``orca`` optimal reciprocal collision avoidance [BG11]."""
    apf_repulsion: float = 4.0
    """eta of the FIRAS repulsion [K86], v_rep = eta (1/rho - 1/rho_0) / rho^2 along the
    outward normal, rho the clearance Dt - R and rho_0 = D_detect - R (the clearance at
    which the obstacle is detected), in [m^3/s];
    the attraction is v0 towards T (a conic well), so both are velocities."""
    vo_horizon: float = 5.0
    """tau: a velocity is in an obstacle's velocity obstacle [FS98] when it meets the
    boundary circle within tau, in [s]."""
    vo_margin: float = 0.3
    """The VO law's boundary circles are widened by this much, so that the inner loop's
    lag behind a velocity that grazes one does not carry the vehicle into it, in [m];
    0 to D_detect (widened past what the vehicle senses, it would meet every obstacle
    already inside)."""
    relative_min_speed: float = 0.5
    """Beyond [CG98]: the least speed the relative law flies relative to a moving obstacle
    it avoids, in [m/s]; eq. 24's k1 Dt cos(beta) goes to 0 at the boundary, and at rest
    relative to a moving obstacle the vehicle rides along it instead of getting past
    (docs/method.md). 0 turns it off; nothing changes among static obstacles."""
    relative_clearance: float = 0.05
    """Beyond [CG98]: the clearance the relative law's barrier on the closing speed keeps
    from a moving obstacle, in [m]; at 0 the barrier lets the clearance shrink towards 0,
    and the inner loop's lag then touches (docs/method.md)."""
    stuck_radius: float = 1.0
    """A place counts as revisited within this distance in [m]."""
    escape: str = "follow"
    """Beyond the paper: "follow" steers along the shortest way to T round the detected
    obstacles' boundary (Tangent Bug on a grid, core/guidance/escape.py) where the
    paper's law alone would be stuck (no progress and revisiting for 3/4 of
    stuck_window, or no progress for a whole one), until T is closer than ever and the
    line to it open; "none" is the paper's law alone, and a local minimum ends stuck."""
    safety: str = "brake"
    """Beyond the paper: "brake", after every law and the shaping, overrides the velocity
    set point where holding it would carry the vehicle into an obstacle before it could
    stop, and brakes at the tilt limit (and the climb limits), or turns away where turning
    keeps more clearance (core/guidance/safety.py); "off" flies the laws' set points as
    they are."""
    follow_clearance: float = 0.5
    """Clearance from the boundary spheres the escape's way keeps where there is room
    (nearer, each step costs more), and that the line to T must keep for it to hand
    back, in [m]."""
    reciprocity: str = "reciprocal"
    """With several vehicles in a scene (core/swarm.py): "reciprocal" sees each other
    vehicle as moving at the mean of its velocity and this vehicle's, so that each takes
    half of the change in their relative velocity (the reciprocal velocity obstacle of van
    den Berg, Lin and Manocha 2008, as ORCA shares the avoidance); "full" sees it at its own
    velocity, as any moving obstacle, and takes all of it. Nothing changes with one vehicle."""

    @property
    def kp_position(self) -> float:
        """Position gain of eqs. 46-47, so the set point shrinks within stop_radius, in [1/s]."""
        return self.cruise_speed / self.stop_radius


@dataclass(frozen=True)
class SimParams:
    """Integration, control and logging rates."""

    dt: float = 0.001
    """Physics step (RK4) in [s]; 1 kHz by default."""
    duration: float = 40.0
    """Simulated time limit in [s]; a run that has not ended by then times out."""
    control_rate: float = 100.0
    """Rate of the guidance law (outer loop) in [Hz]; the inner loop runs every step."""
    log_rate: float = 50.0
    """Trajectory sampling rate in [Hz]."""

    @property
    def control_every(self) -> int:
        """Physics steps per guidance update."""
        return max(1, round(1.0 / (self.control_rate * self.dt)))

    @property
    def log_every(self) -> int:
        """Physics steps per logged sample."""
        return max(1, round(1.0 / (self.log_rate * self.dt)))

    @property
    def n_steps(self) -> int:
        """Physics steps in the whole duration."""
        return int(round(self.duration / self.dt))


@dataclass(frozen=True)
class WindParams:
    """The wind the vehicle flies in (core/wind.py); none by default."""

    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Steady wind, the air's velocity in the world frame, in [m/s]."""
    turbulence: str = "none"
    """Dryden turbulence [MIL] at the target's altitude: "none", "light", "moderate" or
    "severe" (W20 = 15, 30, 45 kt)."""
    seed: float = 0
    """Seed of the turbulence, a whole number in [0, 2^32): the same seed, the same gusts."""

    @property
    def on(self) -> bool:
        """Any wind at all (else the airframe meets no air: the paper's model)."""
        return self.turbulence != "none" or any(v != 0.0 for v in self.velocity)


@dataclass(frozen=True)
class Environment:
    """The world around the vehicle beyond the obstacles."""

    wind: WindParams = WindParams()


@dataclass(frozen=True)
class PerceptionParams:
    """What the guidance knows (core/guidance/estimate.py): by default the truth, at once.

    Noise is white, drawn afresh each frame (each guidance update for the vehicle's own
    state), normal with the standard deviation given; biases are added as they are.
    The monitors (collision, clearance) always measure the truth.
    """

    seed: float = 0
    """Seed of every draw, a whole number in [0, 2^32): the same seed, the same noise and
    misses."""
    position_noise: float = 0.0
    """The vehicle's own position estimate, per axis, in [m]."""
    velocity_noise: float = 0.0
    """The vehicle's own velocity estimate, per axis, in [m/s]."""
    obstacle_noise: float = 0.0
    """Each obstacle's estimated centre, per axis, in [m]."""
    obstacle_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Added to each obstacle's estimated centre, in [m]."""
    radius_noise: float = 0.0
    """Each obstacle's estimated radius in [m] (held above 1 mm)."""
    radius_bias: float = 0.0
    """Added to each obstacle's estimated radius in [m]."""
    obstacle_velocity_noise: float = 0.0
    """Each obstacle's estimated velocity, per axis, in [m/s]."""
    obstacle_velocity_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Added to each obstacle's estimated velocity in [m/s]."""
    latency: float = 0.0
    """The obstacles the guidance sees are where they were this long ago, in [s]."""
    rate: float = 0.0
    """Obstacle frames per second [Hz], each held until the next; 0: a frame at every
    guidance update."""
    miss_probability: float = 0.0
    """Chance that an obstacle is missing from a frame, independently each frame."""

    @property
    def on(self) -> bool:
        """The guidance flies on an estimate (else on the truth, as the paper)."""
        return self != PerceptionParams()


def dataclass_fields(cls: type) -> list[str]:
    """Names of a params dataclass's fields, in order."""
    return [f.name for f in fields(cls)]

