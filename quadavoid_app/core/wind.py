"""Wind: a steady vector plus Dryden turbulence, and the airframe's drag in it.

The turbulence is the Dryden model of MIL-F-8785C (1980), section 3.7, in its
low-altitude form (below 1000 ft), as MIL-HDBK-1797 (1997) section 4.9.5 carries
it; in the spec's feet, converted here:

- scale lengths L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 [ft], h the
  altitude in [ft], held to 10 ... 1000 ft;
- intensities sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
  W20 the wind speed at 20 ft: 15 kt light, 30 kt moderate, 45 kt severe;
- one-sided spectra over the temporal frequency omega [rad/s], V the airspeed:
  Phi_u = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2),
  Phi_v = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v omega / V)^2) / (1 + (L_v omega / V)^2)^2,
  Phi_w likewise with L_w.

u is the longitudinal gust (along the flight: from the start towards the target
in the plane), v the lateral one (90 deg to its left) and w the vertical one. The
gusts are the outputs of the spec's shaping filters driven by white noise,
H_u = 1 / (1 + tau s) and H_v = (1 + sqrt(3) tau s) / (1 + tau s)^2 with tau = L / V
(Taylor's frozen turbulence at the airspeed V), written as the same two-state
system for each axis and sampled exactly: at each guidance update (period T)
the state moves by the system's transition over T plus a normal draw with the
covariance the white noise builds up over T (computed once per run, the integral
by Gauss-Legendre quadrature, exact to rounding for this smooth integrand), so
the sampled gust has exactly the model's covariance at every lag kT. The state
starts from the stationary distribution, so the gust is statistically the same
at every time. Between updates the wind is held (a zero-order hold at the control
rate: 100 Hz by default, far above the gusts' bandwidth V / L).

The airframe's drag is F = -c_k |v_a| v_a,k on each world axis k, v_a the
velocity relative to the air (the vehicle's less the wind's) and c the
``vehicle.air_drag`` coefficients [kg/m] (0.5 rho C_D A of a bluff body). It acts
only where wind is set: the paper's model (eq. 1) has no drag, and without wind
every result is the paper's model's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._compile import jit
from .layout import (
    CF_GUST,
    CF_WX,
    CF_WY,
    CF_WZ,
    P_AIRX,
    P_AIRZ,
    P_GUST,
    P_GUST_C,
    P_GUST_S,
    P_WIND,
    P_WSEED,
    P_WSX,
    P_WSY,
    P_WSZ,
)
from .noise import normal

__all__ = ["TURBULENCE", "Dryden", "dryden", "psd", "GustFilter", "gust_filter", "gust_update",
           "GUST_COEFFS", "FT", "KNOT", "MIN_AIRSPEED", "gust_airspeed", "gust_filters",
           "pack_wind", "start_gusts"]

FT = 0.3048
"""One foot in [m]."""
KNOT = 1852.0 / 3600.0
"""One knot in [m/s]."""

TURBULENCE = {"none": 0.0, "light": 15.0 * KNOT, "moderate": 30.0 * KNOT, "severe": 45.0 * KNOT}
"""Turbulence intensity by name -> W20, the wind speed at 20 ft [m/s] (MIL-F-8785C, 3.7.3)."""

GUST_COEFFS = 7
"""Coefficients of one axis's filter in the parameter row: the transition (a, b), the
Cholesky factor of the noise covariance (l11, l21, l22) and the output (c1, c2)."""


@dataclass(frozen=True)
class Dryden:
    """The low-altitude Dryden model's intensities and scale lengths at one altitude."""

    sigma: tuple[float, float, float]
    """(sigma_u, sigma_v, sigma_w): RMS gust speeds in [m/s]."""
    length: tuple[float, float, float]
    """(L_u, L_v, L_w): scale lengths in [m]."""


def dryden(intensity: str, altitude: float) -> Dryden:
    """The MIL-F-8785C low-altitude intensities and scale lengths at ``altitude`` [m]
    for the named intensity (:data:`TURBULENCE`); the altitude is held to 10-1000 ft."""
    h = min(1000.0, max(10.0, altitude / FT))
    k = 0.177 + 0.000823 * h
    sigma_w = 0.1 * TURBULENCE[intensity]
    sigma_uv = sigma_w / k ** 0.4
    l_uv = h / k ** 1.2 * FT
    return Dryden((sigma_uv, sigma_uv, sigma_w), (l_uv, l_uv, h * FT))


def psd(axis: int, sigma: float, length: float, airspeed: float, omega: np.ndarray) -> np.ndarray:
    """The model's one-sided spectrum [m^2/s^2 per rad/s] of gust axis 0 (u), 1 (v) or
    2 (w) at ``omega`` [rad/s]: the integral over omega >= 0 is sigma^2."""
    x = length * np.asarray(omega, dtype=float) / airspeed
    scale = sigma * sigma * length / (math.pi * airspeed)
    if axis == 0:
        return 2.0 * scale / (1.0 + x * x)
    return scale * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


@dataclass(frozen=True)
class GustFilter:
    """One axis's shaping filter sampled at period T: state (x1, x2) with x2' = -p x2 + n,
    x1' = -p x1 + x2 (p = V / L), output c1 x2 + c2 x1."""

    coeffs: tuple[float, ...]
    """(a, b, l11, l21, l22, c1, c2): x <- [[a, b], [0, a]] x + [[l11, 0], [l21, l22]] z,
    z two standard normals; the output c1 x2 + c2 x1 [m/s]."""
    stationary: tuple[float, float, float]
    """(s11, s21, s22): Cholesky factor of the state's stationary covariance."""


def _chol2(m11: float, m21: float, m22: float) -> tuple[float, float, float]:
    l11 = math.sqrt(max(m11, 0.0))
    l21 = m21 / l11 if l11 > 0.0 else 0.0
    return l11, l21, math.sqrt(max(m22 - l21 * l21, 0.0))


def gust_filter(axis: int, sigma: float, length: float, airspeed: float, period: float) -> GustFilter:
    """The exact sampled filter of gust axis 0 (u), 1 (v) or 2 (w) at ``period`` [s].

    The white noise's intensity q is what gives the output the variance sigma^2:
    2 sigma^2 tau for H_u = p / (s + p), sigma^2 tau for H_v, whose partial
    fractions give c1 = sqrt(3) p and c2 = (1 - sqrt(3)) p^2.
    """
    if sigma <= 0.0:
        return GustFilter((0.0,) * GUST_COEFFS, (0.0, 0.0, 0.0))
    p = airspeed / length
    tau = 1.0 / p
    if axis == 0:
        q, c1, c2 = 2.0 * sigma * sigma * tau, p, 0.0
    else:
        q, c1, c2 = sigma * sigma * tau, math.sqrt(3.0) * p, (1.0 - math.sqrt(3.0)) * p * p
    a = math.exp(-p * period)
    b = period * a
    # Q = q int_0^T e^{-2 p s} [[s^2, s], [s, 1]] ds, by 16-point Gauss-Legendre
    nodes, weights = np.polynomial.legendre.leggauss(16)
    s = 0.5 * period * (nodes + 1.0)
    w = 0.5 * period * weights * np.exp(-2.0 * p * s)
    l11, l21, l22 = _chol2(q * float(w @ (s * s)), q * float(w @ s), q * float(w.sum()))
    # the stationary covariance: the same integral to infinity, in closed form
    st = _chol2(q / (4.0 * p ** 3), q / (4.0 * p * p), q / (2.0 * p))
    return GustFilter((a, b, l11, l21, l22, c1, c2), st)


@jit
def gust_update(CF, P, i, k):
    """The wind of vehicle i for its k-th guidance period into CF_WX..CF_WZ [m/s]
    (steady plus the gusts' outputs), then the gust filters one period on."""
    seed = int(P[i, P_WSEED])
    cx = P[i, P_GUST_C]
    sx = P[i, P_GUST_S]
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    for axis in range(3):
        c = P_GUST + GUST_COEFFS * axis
        s = CF_GUST + 2 * axis
        x1 = CF[i, s]
        x2 = CF[i, s + 1]
        y = P[i, c + 5] * x2 + P[i, c + 6] * x1
        z1 = normal(seed, 2 * axis, k, 0)
        z2 = normal(seed, 2 * axis + 1, k, 0)
        a = P[i, c]
        CF[i, s] = a * x1 + P[i, c + 1] * x2 + P[i, c + 2] * z1
        CF[i, s + 1] = a * x2 + P[i, c + 3] * z1 + P[i, c + 4] * z2
        if axis == 0:
            g0 = y
        elif axis == 1:
            g1 = y
        else:
            g2 = y
    CF[i, CF_WX] = P[i, P_WSX] + g0 * cx - g1 * sx
    CF[i, CF_WY] = P[i, P_WSY] + g0 * sx + g1 * cx
    CF[i, CF_WZ] = P[i, P_WSZ] + g2


MIN_AIRSPEED = 1.0
"""The least airspeed V [m/s] the gusts are frozen at: Taylor's hypothesis carries the
turbulence past the vehicle at its airspeed, which at a hover in still air is 0 (and
the spectra degenerate); below 1 m/s the gusts' time scale is held at L / 1 m/s."""


def gust_airspeed(sc: Any) -> float:
    """V [m/s] of the gusts of scenario ``sc``: the cruise speed along the flight
    (start towards target) relative to the steady wind, at least MIN_AIRSPEED."""
    ux, uy = _flight_direction(sc)
    v0 = sc.controller.cruise_speed
    wx, wy, _ = sc.environment.wind.velocity
    return max(MIN_AIRSPEED, math.hypot(v0 * ux - wx, v0 * uy - wy))


def _flight_direction(sc: Any) -> tuple[float, float]:
    dx = sc.target[0] - sc.start[0]
    dy = sc.target[1] - sc.start[1]
    d = math.hypot(dx, dy)
    return (dx / d, dy / d) if d > 0.0 else (math.cos(sc.heading0), math.sin(sc.heading0))


def gust_filters(sc: Any) -> list[GustFilter]:
    """The sampled filters of gust axes u, v, w of scenario ``sc`` at its guidance period."""
    w = sc.environment.wind
    model = dryden(w.turbulence, sc.target[2])
    period = sc.sim.control_every * sc.sim.dt
    v = gust_airspeed(sc)
    return [gust_filter(a, model.sigma[a], model.length[a], v, period) for a in range(3)]


def pack_wind(p: np.ndarray, sc: Any) -> None:
    """Scenario ``sc``'s wind into its vehicle's parameter row ``p``."""
    w = sc.environment.wind
    p[P_WIND] = 1.0 if w.on else 0.0
    p[P_AIRX:P_AIRZ + 1] = np.asarray(sc.vehicle.air_drag) / sc.vehicle.mass
    p[P_WSX:P_WSZ + 1] = w.velocity
    p[P_GUST_C], p[P_GUST_S] = _flight_direction(sc)
    p[P_WSEED] = w.seed
    for a, f in enumerate(gust_filters(sc)):
        p[P_GUST + GUST_COEFFS * a:P_GUST + GUST_COEFFS * (a + 1)] = f.coeffs


def start_gusts(cf: np.ndarray, sc: Any) -> None:
    """The gust filters' states of scenario ``sc`` at t = 0, into its controller row
    ``cf``: a draw from their stationary distribution (streams 6-11 of its seed)."""
    seed = int(sc.environment.wind.seed)
    for a, f in enumerate(gust_filters(sc)):
        s11, s21, s22 = f.stationary
        z1 = normal(seed, 6 + 2 * a, 0, 0)
        z2 = normal(seed, 7 + 2 * a, 0, 0)
        cf[CF_GUST + 2 * a] = s11 * z1
        cf[CF_GUST + 2 * a + 1] = s21 * z1 + s22 * z2
