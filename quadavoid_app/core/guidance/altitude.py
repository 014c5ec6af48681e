"""Guidance that sees in 3D while the vehicle changes altitude (beyond the paper).

The paper's law is planar, and the planar law sees each obstacle's section at
the vehicle's altitude. A vehicle climbing or sinking towards its target's
altitude would then see a sphere above or below only once level with it, too
late to turn. While it changes altitude, therefore:

- the law sees each obstacle's widest section over the band of altitudes it is
  about to sweep (:func:`altitude_band`): from its altitude towards the target's,
  as far as it can climb or sink within ALTITUDE_LOOKAHEAD, and as far as its
  vertical speed carries it within SWEEP_UPDATES guidance updates
  (:func:`..sections.band_section`);
- a vertical barrier (:func:`vertical_barrier`) bounds the altitude the altitude
  loop aims at: below anything the vertical line through the vehicle meets
  above it, above anything it meets below, VERTICAL_MARGIN outside its boundary.
  The altitude loop then settles onto that bound as it settles onto the target's
  altitude, so the climb or sink rate towards an obstacle falls with the
  distance to it and reaches zero before it.

A vehicle whose target was at its own altitude (within ALTITUDE_DEADBAND) when
it was set takes none of this: its band has no height and its aim no
bound, so the paper's runs and every run at one altitude fly as before, bit for bit.
"""

from __future__ import annotations

import math

from .._compile import jit
from ..layout import (
    CF_ZCEIL,
    CF_ZFLOOR,
    CF_ZT_SEEN,
    CI_VERTICAL,
    OB_X,
    OB_Y,
    P_CTRL_EVERY,
    P_DT,
    P_MAXCLIMB,
    P_RMC,
)
from ..sections import ALTITUDE_DEADBAND, vertical_limits

__all__ = ["ALTITUDE_LOOKAHEAD", "SWEEP_UPDATES", "VERTICAL_BRAKING", "altitude_band", "sweep_drift",
           "vertical_barrier"]

ALTITUDE_LOOKAHEAD = 1.5
"""The band reaches as far towards the target's altitude as the vehicle climbs or sinks
in this time at its largest rate [s]: a sphere straight above the climb then shows
its section while the vehicle is still a climb of 1.5 s below it, time for the
horizontal law to brake or turn; beyond it the band does not reach, so an obstacle the
vehicle will have climbed past by the time it gets there does not block its way."""
SWEEP_UPDATES = 5
"""The band also holds where the vertical speed carries the vehicle within this many
guidance updates."""
VERTICAL_BRAKING = 2.0
"""The vertical barrier takes each obstacle as near as the horizontal speed brings it
within SWEEP_UPDATES guidance updates plus the time the climb or sink takes to stop at
this deceleration [m/s^2] (1 s from the largest climb rate): the altitude it must stop
short of falls as the vehicle closes in under a sphere, so it is taken where the
vehicle may be by the time it has stopped."""


@jit
def altitude_band(CF, CI, P, i, pz, vz, z_t):
    """(z_lo, z_hi) [m]: the altitudes vehicle i, at pz [m] and climbing at vz [m/s]
    towards the target's altitude z_t [m], is about to sweep; (pz, pz) for a vehicle
    whose target was at its altitude (within ALTITUDE_DEADBAND) when it was set.

    Whether the vehicle changes altitude is decided when the target is set (seen for
    the first time, or moved), not at every update: the altitude loop's jitter under
    a hard turn (over a centimetre, in clutter) leaves a run at one altitude a planar
    run, and a vehicle settling onto a new altitude keeps its band to the end.
    """
    dz = z_t - pz
    if z_t != CF[i, CF_ZT_SEEN]:  # (NaN before the first update)
        CF[i, CF_ZT_SEEN] = z_t
        CI[i, CI_VERTICAL] = 1 if abs(dz) > ALTITUDE_DEADBAND else 0
    if CI[i, CI_VERTICAL] == 0:
        return pz, pz
    reach = P[i, P_MAXCLIMB] * ALTITUDE_LOOKAHEAD
    z_aim = pz + min(reach, max(-reach, dz))
    z_sweep = pz + vz * SWEEP_UPDATES * P[i, P_DT] * P[i, P_CTRL_EVERY]
    return min(pz, min(z_aim, z_sweep)), max(pz, max(z_aim, z_sweep))


@jit
def sweep_drift(P, i, speed, vz):
    """How far [m] the vehicle, at horizontal speed ``speed`` and vertical speed vz
    [m/s], may fly before its climb or sink has stopped (see VERTICAL_BRAKING)."""
    return speed * (SWEEP_UPDATES * P[i, P_DT] * P[i, P_CTRL_EVERY] + abs(vz) / VERTICAL_BRAKING)


@jit
def vertical_barrier(CF, P, OBS, NOBS, i, px, py, pz, drift, active):
    """The altitude loop's bounds (CF_ZFLOOR, CF_ZCEIL) [m] for vehicle i at (px, py, pz)
    [m]: the highest floor and the lowest ceiling of every obstacle
    (:func:`..sections.vertical_limits`), each taken drift [m] nearer; none unless
    ``active`` (the vehicle changes altitude). Between a floor above a ceiling (an
    obstacle above and one below, both too near) the vehicle holds its altitude."""
    floor = -math.inf
    ceiling = math.inf
    if active:
        r_mc = P[i, P_RMC]
        for j in range(NOBS[i]):
            d = math.hypot(OBS[i, j, OB_X] - px, OBS[i, j, OB_Y] - py)
            lo, hi = vertical_limits(OBS, i, j, max(0.0, d - drift), pz, r_mc)
            floor = max(floor, lo)
            ceiling = min(ceiling, hi)
        if floor > ceiling:
            floor = pz
            ceiling = pz
    CF[i, CF_ZFLOOR] = floor
    CF[i, CF_ZCEIL] = ceiling
