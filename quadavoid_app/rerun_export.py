"""A run as a Rerun recording (``.rrd``): the same scene, guidance geometry, plots and events
as the MCAP export, for the Rerun viewer.

Optional: it needs ``rerun-sdk`` (``pip install 'quadavoid[rerun]'``). One
timeline, ``sim_time``, the simulation time. Entities (per vehicle, ``vehicle``;
the live session's ghost is a second one, ``ghost``):

- ``world/<label>`` (``Transform3D``): the vehicle's pose in the world, one per
  logged sample, with its disc (R_mc) under it, ``world/<label>/body``;
- ``world/<label>/cones`` (``LineStrips3D``): each obstacle's collision cone at the
  vehicle's altitude as its two tangent lines, red for the obstacle the guidance
  avoids or follows, amber for one within D_detect, one per sample;
- ``world/<label>/trail`` (``LineStrips3D``): the path flown so far, once per
  ``trail_period`` and at the end;
- ``world/obstacles/<id>`` and ``.../boundary``: each obstacle's real shape
  (``Ellipsoids3D``, ``Cylinders3D``, ``Mesh3D``) and its boundary surface
  (inflated by R_mc, translucent); static where it is at rest, one per sample
  where it moves; ``world/target`` (``Points3D``);
- ``plots/<label>/<name>`` (``Scalars``): speed [m/s], heading, alpha, beta, e [deg],
  yaw rate [deg/s], clearance [m], mode (its index), and ``plots/<label>/distance/<id>``,
  Dt to each obstacle's centre [m], one per sample;
- ``events`` (``TextLog``): each event of the run at its time.

Rerun stores positions as 32-bit floats: poses read back within float32's
rounding (about 1e-6 of the coordinate), not to the last digit as in MCAP.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .core import Scenario, Trajectory
from .core import layout as L
from .core.simulate import Event
from .core.transforms import euler_to_quat_wxyz
from .mcap_export import _as_event, _event_text, _log_dt, cone_lines, obstacle_shapes, packed_rows

__all__ = ["PLOTS", "write_rrd"]

PLOTS = ("speed", "heading", "alpha", "beta", "e", "yaw_rate", "clearance", "mode")
"""The numbers plotted per vehicle, ``plots/<label>/<name>``."""

_OBSTACLE = (140, 148, 158, 255)
_BOUNDARY = (242, 115, 51, 46)
_TARGET = (26, 191, 77, 255)
_VEHICLE = (51, 102, 230, 230)
_GHOST = (153, 153, 153, 153)
_TRACKED = (230, 26, 26, 255)
_DETECTED = (242, 191, 26, 255)
_LEVELS = {"collision": "ERROR", "stuck": "WARN"}


def _obstacle(rec: Any, ob: Any, offset: np.ndarray, r_mc: float, static: bool) -> None:
    import rerun as rr

    shapes = obstacle_shapes(ob, offset, r_mc)
    for boundary in (False, True):
        path = f"world/obstacles/{ob.id}" + ("/boundary" if boundary else "")
        color = _BOUNDARY if boundary else _OBSTACLE
        spheres = [(c, r) for c, r, b in shapes["spheres"] if b == boundary]
        cylinders = [(c, r, h) for c, r, h, b in shapes["cylinders"] if b == boundary]
        if spheres:
            rec.log(path, rr.Ellipsoids3D(centers=[c for c, _ in spheres],
                                          half_sizes=[(r, r, r) for _, r in spheres],
                                          colors=color, fill_mode="solid"), static=static)
        elif cylinders:
            rec.log(path, rr.Cylinders3D(centers=[c for c, _, _ in cylinders],
                                         radii=[r for _, r, _ in cylinders],
                                         lengths=[h for _, _, h in cylinders], colors=color,
                                         fill_mode="solid"), static=static)
        elif not boundary and shapes["meshes"]:
            vertices, faces, (x, y, z) = shapes["meshes"][0]
            rec.log(path, rr.Mesh3D(vertex_positions=vertices + np.array([x, y, z]),
                                    triangle_indices=faces, albedo_factor=color), static=static)


def _numbers(traj: Trajectory, k: int) -> dict[str, float]:
    s = traj.samples[k]
    deg = math.degrees
    return {"speed": float(s[L.LG_SPEED]), "heading": deg(s[L.LG_HEADING]), "alpha": deg(s[L.LG_ALPHA]),
            "beta": deg(s[L.LG_BETA]), "e": deg(s[L.LG_E]), "yaw_rate": deg(s[L.LG_YAW_RATE]),
            "clearance": float(s[L.LG_CLEARANCE]), "mode": float(s[L.LG_MODE])}


def write_rrd(path: str | os.PathLike[str], scenario: Scenario,
              flights: Sequence[tuple[str, Trajectory]] | Trajectory,
              events: Iterable[Event | dict[str, Any]] = (), *,
              trail_period: float = 1.0) -> dict[str, int]:
    """Write one run (or the live session's vehicle and ghost) as a Rerun recording.

    Args:
        path: The ``.rrd`` file to write (replaced if it exists).
        scenario: The scenario flown (obstacles, target, vehicle radius, D_detect).
        flights: The trajectory, or (label, trajectory) per vehicle, ``vehicle`` first.
        events: The run's events (:class:`~quadavoid_app.core.simulate.Event` or
            their dicts), written to ``events``.
        trail_period: Simulated time between two updates of the trail [s].

    Returns:
        The number of samples logged per entity.

    Raises:
        ImportError: rerun-sdk is not installed (``pip install 'quadavoid[rerun]'``).
    """
    try:
        import rerun as rr
    except ImportError as exc:  # an optional extra: say how to get it
        raise ImportError("the Rerun export needs rerun-sdk: pip install 'quadavoid[rerun]'") from exc

    if isinstance(flights, Trajectory):
        flights = [("vehicle", flights)]
    if trail_period <= 0.0:
        raise ValueError("trail_period must be positive")
    rec = rr.RecordingStream("quadavoid", recording_id=None)
    rec.save(str(path))
    counts: dict[str, int] = {}

    def log(entity: str, value: Any, t: float | None = None) -> None:
        if t is not None:
            rec.set_time("sim_time", duration=t)
        rec.log(entity, value)
        counts[entity] = counts.get(entity, 0) + 1

    packed, owner = packed_rows(scenario)
    r_mc = float(scenario.vehicle.radius)
    main = flights[0][1]
    moving = main.obstacle_positions
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/target", rr.Points3D([scenario.target], radii=0.25, colors=_TARGET), static=True)
    if moving is None:  # at rest: each obstacle once, for the whole timeline
        for ob in scenario.obstacles:
            _obstacle(rec, ob, np.zeros(3), r_mc, static=True)
    for label, traj in flights:
        color = _VEHICLE if label == "vehicle" else _GHOST
        rec.log(f"world/{label}/body", rr.Cylinders3D(lengths=[0.06], radii=[r_mc], colors=color,
                                                      fill_mode="solid"), static=True)
        every_trail = max(1, int(round(trail_period / max(1e-9, _log_dt(traj)))))
        thin = max(1, every_trail // 10)
        offsets = traj.obstacle_positions
        s = traj.samples
        for k in range(len(traj)):
            t = float(s[k, L.LG_T])
            x, y, z = float(s[k, L.LG_X]), float(s[k, L.LG_Y]), float(s[k, L.LG_Z])
            q = euler_to_quat_wxyz(float(s[k, L.LG_ROLL]), float(s[k, L.LG_PITCH]), float(s[k, L.LG_YAW]))
            log(f"world/{label}", rr.Transform3D(translation=[x, y, z],
                                                 quaternion=rr.Quaternion(xyzw=[q[1], q[2], q[3], q[0]])), t)
            lines = cone_lines(scenario, traj, k, packed, owner, offsets)
            log(f"world/{label}/cones", rr.LineStrips3D(
                [[a, b] for a, b, _ in lines], radii=0.025,
                colors=[_TRACKED if tracked else _DETECTED for _, _, tracked in lines]))
            for name, value in _numbers(traj, k).items():
                log(f"plots/{label}/{name}", rr.Scalars([value]))
            for m, oid in enumerate(traj.obstacle_ids):
                log(f"plots/{label}/distance/{oid}", rr.Scalars([float(traj.distances[k, m])]))
            if k % every_trail == every_trail - 1 or k == len(traj) - 1:
                picks = sorted({*range(0, k + 1, thin), k})
                log(f"world/{label}/trail", rr.LineStrips3D([s[picks][:, [L.LG_X, L.LG_Y, L.LG_Z]]],
                                                            radii=0.02, colors=color))
            if label == flights[0][0] and offsets is not None:
                for m, ob in enumerate(scenario.obstacles):
                    _obstacle(rec, ob, offsets[k, m] - np.asarray(ob.position), r_mc, static=False)
    for e in sorted((_as_event(e) for e in events), key=lambda e: e.t):
        log("events", rr.TextLog(_event_text(e), level=_LEVELS.get(e.type, "INFO")), e.t)
    rec.flush()
    rec.disconnect()
    return counts
