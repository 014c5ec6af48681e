"""The stopping distance measured on the model: full brakes from 1-5 m/s, and the fit.

The vehicle (the default one, or ``--tilt`` degrees of tilt limit) flies level at a
steady speed v, attitude level and integrators at rest, as at the start of a
scenario; from t = 0 every guidance period the safety layer's full brake
(quadavoid_app.core.guidance.safety.brake) is its set point, and the 6-DOF physics
with the cascaded inner loop flies it at 1 kHz. Measured per speed: the distance
flown along the initial velocity until the vehicle stops (the farthest point
forward: where a brake could meet an obstacle), the time to stop (speed under 1 %
of v), the speed left backwards after it (an overshoot), and the ballistic stop
v^2 / (2 g tan(tilt)) for comparison. Then the same vertically: climbing at
0.5-2 m/s, the climb rate held at 0.

The fit, d_stop(v) = STOP_DELAY v + v^2 / (2 STOP_EFFICIENCY g tan(tilt)) by least
squares over the horizontal brakes (and CLIMB_STOP_DELAY, CLIMB_STOP_DECEL over the
vertical ones), is printed next to the constants the core holds
(core/guidance/safety.py), with the model's worst error over the speeds; the
figures go to benchmarks/results/stopping.json (docs/safety.md).

    .venv/bin/python benchmarks/bench_stopping.py [--speeds 1,1.5,...,5] [--no-record]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitting import header, record  # noqa: E402

from quadavoid_app.core import Fleet, Scenario  # noqa: E402
from quadavoid_app.core import layout as L  # noqa: E402
from quadavoid_app.core.guidance import safety as S  # noqa: E402
from quadavoid_app.core.inner_loop import physics_step  # noqa: E402


def _fleet(vx: float, vz: float) -> Fleet:
    sc = Scenario(name="stop", start=(0.0, 0.0, 10.0), target=(1000.0, 0.0, 10.0 + (1000.0 if vz else 0.0)),
                  obstacles=(), start_speed=vx, start_heading=0.0)
    fleet = Fleet([sc], halt=False, log=False)
    fleet.X[0, L.X_VZ] = vz
    return fleet


def fly_brake(v: float, vertical: bool = False, seconds: float = 3.0) -> dict[str, float]:
    """One full brake from steady flight at v [m/s] (``vertical``: a climb at v):
    distance to the farthest point [m], time to stop [s], speed left backwards [m/s]."""
    fleet = _fleet(0.0 if vertical else v, v if vertical else 0.0)
    X, CF, P = fleet.X, fleet.CF, fleet.P
    Xf, CFf, Pf = X.reshape(-1), CF.reshape(-1), P.reshape(-1)
    every = int(P[0, L.P_CTRL_EVERY])
    axis = L.X_Z if vertical else L.X_X
    vel = L.X_VZ if vertical else L.X_VX
    p0 = X[0, axis]
    far = 0.0
    t_stop = math.nan
    back = 0.0
    dt = P[0, L.P_DT]
    for step in range(int(seconds / dt)):
        if step % every == 0:
            if vertical:
                CF[0, L.CF_VZ_MIN] = 0.0
                CF[0, L.CF_VZ_MAX] = 0.0
            else:
                S.brake(CF, P, 0, X[0, L.X_VX], X[0, L.X_VY], True)
        physics_step(Xf, 0, CFf, 0, Pf, 0, 1, fleet.TGT[0, 2])
        far = max(far, X[0, axis] - p0)
        if math.isnan(t_stop) and abs(X[0, vel]) < 0.01 * v:
            t_stop = (step + 1) * dt
        if not math.isnan(t_stop):
            back = max(back, -X[0, vel])
    return {"distance": far, "time": t_stop, "reverse": back}


def fit(vs: np.ndarray, ds: np.ndarray) -> tuple[float, float]:
    """Least squares of d = c1 v + c2 v^2: (c1 [s], c2 [s^2/m])."""
    A = np.stack([vs, vs * vs], axis=1)
    (c1, c2), *_ = np.linalg.lstsq(A, ds, rcond=None)
    return float(c1), float(c2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--speeds", default="1,1.5,2,2.5,3,3.5,4,4.5,5")
    ap.add_argument("--climbs", default="0.5,1,1.5,2")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    print(header())
    fleet = _fleet(1.0, 0.0)
    g = float(fleet.P[0, L.P_G])
    tan_tilt = float(fleet.P[0, L.P_TAN_TILT])
    speeds = np.array([float(s) for s in args.speeds.split(",")])
    climbs = np.array([float(s) for s in args.climbs.split(",")])
    h = [fly_brake(float(v)) for v in speeds]
    vz = [fly_brake(float(v), vertical=True) for v in climbs]
    c1, c2 = fit(speeds, np.array([r["distance"] for r in h]))
    z1, z2 = fit(climbs, np.array([r["distance"] for r in vz]))
    eff = 1.0 / (2.0 * c2 * g * tan_tilt)
    rows = []
    for v, r in zip(speeds, h, strict=True):
        model = float(S.stopping_distance(float(v), g, tan_tilt))
        rows.append({"brake": "horizontal", "speed [m/s]": float(v), "d_stop [m]": round(r["distance"], 4),
                     "fit [m]": round(c1 * v + c2 * v * v, 4), "core model [m]": round(model, 4),
                     "ballistic [m]": round(v * v / (2 * g * tan_tilt), 4),
                     "time to stop [s]": round(r["time"], 3), "reverse [m/s]": round(r["reverse"], 3)})
    for v, r in zip(climbs, vz, strict=True):
        model = float(S.climb_stopping_distance(float(v)))
        rows.append({"brake": "vertical", "speed [m/s]": float(v), "d_stop [m]": round(r["distance"], 4),
                     "fit [m]": round(z1 * v + z2 * v * v, 4), "core model [m]": round(model, 4),
                     "ballistic [m]": round(v * v / g, 4),
                     "time to stop [s]": round(r["time"], 3), "reverse [m/s]": round(r["reverse"], 3)})
    cols = list(rows[0])
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(str(r[c]) for c in cols) + " |")
    print(f"fit, horizontal: STOP_DELAY = {c1:.4f} s, STOP_EFFICIENCY = {eff:.4f} "
          f"(core: {S.STOP_DELAY}, {S.STOP_EFFICIENCY})")
    print(f"fit, vertical: CLIMB_STOP_DELAY = {z1:.4f} s, CLIMB_STOP_DECEL = {1 / (2 * z2):.4f} m/s^2 "
          f"(core: {S.CLIMB_STOP_DELAY}, {S.CLIMB_STOP_DECEL})")
    worst = max(r["core model [m]"] - r["d_stop [m]"] for r in rows)
    least = min(r["core model [m]"] - r["d_stop [m]"] for r in rows)
    print(f"core model minus measured: {least:+.4f} to {worst:+.4f} m")
    if not args.no_record:
        print("wrote", record("stopping", rows))


if __name__ == "__main__":
    main()
