"""Gain bounds of the guidance law (eqs. 26-32)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .params import ControllerParams, VehicleParams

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
    warnings: tuple[str, ...]
    """One sentence per broken bound; empty when the gains respect them all."""

    @property
    def ok(self) -> bool:
        """True when no bound is broken."""
        return not self.warnings


def gain_bounds(c: ControllerParams, v: VehicleParams) -> GainBounds:
    """Compute eqs. 26-32 for these parameters and say which bounds k1, k2 break."""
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
    return GainBounds(beta_min, e_max, k1_speed, k1_turn, k2_max, tuple(warnings))
