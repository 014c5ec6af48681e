"""Gain bounds of the guidance law (eqs. 26-32)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .params import ControllerParams, InnerLoopGains, VehicleParams

__all__ = ["GainBounds", "gain_bounds"]


@dataclass(frozen=True)
class GainBounds:
    """Upper bounds on k1 and k2 that keep v <= v_max and |omega| <= omega_max."""

    beta_min: float
    """asin((R_mc + R_ob_min) / D_active) in [rad] (eq. 28)."""
    e_max: float
    """asin((R_mc + R_ob_max) / D_active) in [rad] (eq. 29)."""
    k1_max_speed: float
    """k1 <= v_max / (D_active cos beta_min) in [1/s] (eq. 30)."""
    k1_max_turn: float
    """k1 < omega_max / sin(e_max) in [1/s] (eq. 31)."""
    k2_max: float
    """k2 <= (omega_max - k1 sin e_max) / e_max in [1/s] (eq. 32)."""
    stopping_distance: float
    """Distance to stop from the cruise speed v0 in [m]: v0 x (velocity-loop lag
    1/kp_velocity) + v0^2 / (2 g tan(max_tilt))."""
    turning_distance: float
    """Distance flown while the heading turns away by 90 deg at omega_max from v0
    in [m]: the turn radius v0 / omega_max."""
    free_distance: float
    """D_active - (R_mc + R_ob_max): what is left between activation and the
    largest boundary sphere in [m]."""
    warnings: tuple[str, ...]
    """One sentence per broken bound; empty when the gains respect them all."""

    @property
    def ok(self) -> bool:
        """True when no bound is broken."""
        return not self.warnings


def gain_bounds(c: ControllerParams, v: VehicleParams,
                g: InnerLoopGains | None = None) -> GainBounds:
    """Compute eqs. 26-32 for these parameters and say which bounds k1, k2 break.

    Beyond the paper's bounds, warn when the vehicle can neither stop nor turn
    away within D_active - R at the cruise speed: eqs. 26-32 bound the set points,
    not the time the vehicle takes to follow them.
    """
    warnings: list[str] = []
    r_min = v.radius + c.radius_min
    r_max = v.radius + c.radius_max
    if r_max >= c.d_active:
        warnings.append(
            f"controller.d_active ({c.d_active:g} m) must exceed R_mc + R_ob_max "
            f"({r_max:g} m) for eqs. 29-32 to hold"
        )
        e_max = math.pi / 2
    else:
        e_max = math.asin(r_max / c.d_active)
    beta_min = math.asin(min(1.0, r_min / c.d_active))
    k1_speed = c.max_speed / (c.d_active * math.cos(beta_min))
    k1_turn = c.max_yaw_rate / math.sin(e_max)
    k2_max = (c.max_yaw_rate - c.k1 * math.sin(e_max)) / e_max
    if c.k1 > k1_speed:
        warnings.append(f"controller.k1 = {c.k1:g} exceeds v_max/(D_active cos beta_min) = "
                        f"{k1_speed:.3g} (eq. 30)")
    if c.k1 >= k1_turn:
        warnings.append(f"controller.k1 = {c.k1:g} is not below omega_max/sin(e_max) = "
                        f"{k1_turn:.3g} (eq. 31)")
    if c.k2 > k2_max:
        warnings.append(f"controller.k2 = {c.k2:g} exceeds (omega_max - k1 sin e_max)/e_max = "
                        f"{k2_max:.3g} (eq. 32)")
    g = g or InnerLoopGains()
    v0 = c.cruise_speed
    stop = v0 / g.kp_velocity + v0 * v0 / (2.0 * v.gravity * math.tan(v.max_tilt))
    turn = v0 / c.max_yaw_rate
    free = c.d_active - r_max
    if free < min(stop, turn):
        warnings.append(
            f"at cruise speed {v0:g} m/s the vehicle needs {stop:.2f} m to stop and "
            f"{turn:.2f} m to turn away, more than the {max(free, 0.0):.2f} m between "
            f"controller.d_active and the largest boundary sphere (R_mc + R_ob_max)")
    return GainBounds(beta_min, e_max, k1_speed, k1_turn, k2_max, stop, turn, max(free, 0.0),
                      tuple(warnings))
