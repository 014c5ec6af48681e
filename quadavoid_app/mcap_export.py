"""A run as an MCAP file for Foxglove: the 3D scene, the guidance geometry, plots and events.

Written with the Foxglove SDK (``foxglove-sdk``) in Foxglove's well-known
schemas (protobuf), plus two JSON topics of numbers for plot panels. Every
message's log time is the simulation time (t = 0 at 1970-01-01, as a file of a
simulator has no wall clock), and so is its ``timestamp`` field. Topics
(see :data:`TOPICS`), per vehicle (``vehicle``; the live session's ghost is a
second one, ``ghost``):

- ``/tf`` (``foxglove.FrameTransform``): world -> vehicle (and world -> ghost),
  one per logged sample;
- ``/vehicle/pose`` (``foxglove.PoseInFrame``): the pose in ``world``, one per sample;
- ``/vehicle/state`` (JSON): speed [m/s], heading, alpha, beta, e [deg], yaw
  rate [deg/s], clearance [m], mode (name and number), the obstacle the guidance
  is on, one per sample;
- ``/vehicle/distance`` (JSON): Dt to each obstacle's centre [m] by id, one per sample;
- ``/guidance`` (``foxglove.SceneUpdate``): each obstacle's collision cone at the
  vehicle's altitude as its two tangent lines from the vehicle to the boundary
  circle, coloured by state (red: the obstacle the guidance avoids or follows;
  amber: one within D_detect), one per sample;
- ``/trail`` (``foxglove.SceneUpdate``): the path flown so far, a line strip,
  once per ``trail_period`` and at the end;
- ``/scene`` (``foxglove.SceneUpdate``): the obstacles as their real shapes
  (spheres, cylinders, meshes as triangle lists) with their boundary surfaces
  (inflated by R_mc, translucent), the target, and the vehicle's disc (R_mc, in
  the vehicle's frame); once at t = 0, and at every sample when an obstacle moves;
- ``/events`` (``foxglove.Log``): each event of the run at its time.

A scene of several vehicles (:func:`write_scene_mcap`) has the per-vehicle topics,
frame, body, cones and trail of each vehicle under ``vehicle/<id>`` (``/tf`` world ->
``vehicle/<id>``, ``/vehicle/<id>/pose`` ...), each in its own colour, every
vehicle's target (``target/<id>``), and its events named by the vehicle.

The read-back tests (tests/exports/test_mcap_export.py) open the file with the ``mcap``
reader.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .core import Scenario, Trajectory
from .core import layout as L
from .core.layout import N_OB
from .core.sections import pack_rows
from .core.simulate import Event
from .core.transforms import euler_to_quat_wxyz

__all__ = ["TOPICS", "VEHICLE_TOPICS", "mcap_bytes", "write_mcap", "write_scene_mcap",
           "scene_label"]

TOPICS = {
    "/tf": "foxglove.FrameTransform",
    "/scene": "foxglove.SceneUpdate",
    "/guidance": "foxglove.SceneUpdate",
    "/trail": "foxglove.SceneUpdate",
    "/events": "foxglove.Log",
}
"""Topics every file has, with their schema; each vehicle adds the topics of
:data:`VEHICLE_TOPICS` under its label."""

VEHICLE_TOPICS = {
    "pose": "foxglove.PoseInFrame",
    "state": "quadavoid.VehicleState",
    "distance": "quadavoid.ObstacleDistances",
}
"""``/<label>/<name>`` per vehicle, with their schema (the last two JSON)."""

_RGBA = dict[str, float]
_OBSTACLE = {"r": 0.55, "g": 0.58, "b": 0.62, "a": 1.0}
_BOUNDARY = {"r": 0.95, "g": 0.45, "b": 0.2, "a": 0.18}
_TARGET = {"r": 0.1, "g": 0.75, "b": 0.3, "a": 1.0}
_VEHICLE = {"r": 0.2, "g": 0.4, "b": 0.9, "a": 0.9}
_GHOST = {"r": 0.6, "g": 0.6, "b": 0.6, "a": 0.6}
_TRAIL = {"r": 0.2, "g": 0.4, "b": 0.9, "a": 1.0}
_PALETTE = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
            (0.58, 0.4, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5),
            (0.74, 0.74, 0.13), (0.09, 0.75, 0.81))
"""Colours of the vehicles of a scene, in turn (matplotlib's tab10)."""
_TRACKED = {"r": 0.9, "g": 0.1, "b": 0.1, "a": 1.0}
"""The cone of the obstacle the guidance avoids or follows."""
_DETECTED = {"r": 0.95, "g": 0.75, "b": 0.1, "a": 1.0}
"""A cone of an obstacle within D_detect."""
_LEVELS = {"collision": "Error", "stuck": "Warning"}

_STATE_SCHEMA = {
    "type": "object",
    "properties": {
        "speed": {"type": "number", "description": "m/s"},
        "heading": {"type": ["number", "null"], "description": "deg"},
        "alpha": {"type": ["number", "null"], "description": "deg, psi_m - psi_mo"},
        "beta": {"type": ["number", "null"], "description": "deg, cone half-angle"},
        "e": {"type": ["number", "null"], "description": "deg"},
        "yaw_rate": {"type": "number", "description": "deg/s"},
        "clearance": {"type": ["number", "null"], "description": "m, least Dt - R"},
        "mode": {"type": "string"},
        "mode_index": {"type": "integer"},
        "obstacle": {"type": "string"},
    },
}


_DISTANCE_SCHEMA = {"type": "object", "description": "Dt to each obstacle's centre [m] by id",
                    "additionalProperties": {"type": ["number", "null"]}}


def _json_schema(name: str, schema: dict[str, Any]) -> Any:
    import json

    import foxglove

    return foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())


def _number(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _stamp(t: float) -> Any:
    from foxglove.messages import Timestamp

    ns = _ns(t)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _ns(t: float) -> int:
    return max(0, int(round(t * 1e9)))


def _color(c: _RGBA) -> Any:
    from foxglove.messages import Color

    return Color(**c)


def _pose(x: float, y: float, z: float,
          q: Sequence[float] | np.ndarray = (1.0, 0.0, 0.0, 0.0)) -> Any:
    from foxglove.messages import Pose, Quaternion, Vector3

    return Pose(position=Vector3(x=x, y=y, z=z),
                orientation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]))


def obstacle_shapes(ob: Any, offset: np.ndarray, r_mc: float) -> dict[str, list[Any]]:
    """One obstacle's body and boundary as plain shapes, moved by ``offset`` [m]:
    ``spheres`` (centre, radius, is_boundary), ``cylinders`` (centre, radius, height,
    is_boundary; centre at mid-height) and ``meshes`` (vertices (n, 3) [m] about the
    obstacle's position, faces (m, 3), the position)."""
    x, y, z = (float(a) + float(b) for a, b in zip(ob.position, offset, strict=True))
    out: dict[str, list[Any]] = {"spheres": [], "cylinders": [], "meshes": []}
    if ob.shape == "sphere":
        out["spheres"] += [((x, y, z), float(ob.radius), False), ((x, y, z), float(ob.radius) + r_mc, True)]
        return out
    if ob.shape == "cylinder":
        out["cylinders"].append(((x, y, z + 0.5 * ob.height), float(ob.radius), float(ob.height), False))
    else:
        from .shapes import obstacle_body

        body = obstacle_body(ob)
        if body is not None:
            out["meshes"].append((np.asarray(body[0], dtype=float), np.asarray(body[1]), (x, y, z)))
    # a cylinder's or mesh column's boundary: the row's cylinder widened and lengthened by R_mc
    for _, cx, cy, _cz, radius, base, top in ob.rows():
        out["cylinders"].append(((cx + float(offset[0]), cy + float(offset[1]),
                                  0.5 * (base + top) + float(offset[2])),
                                 radius + r_mc, top - base + 2 * r_mc, True))
    return out


def _shape_primitives(ob: Any, offset: np.ndarray, r_mc: float) -> dict[str, list[Any]]:
    """The primitives of one obstacle (its body and its boundary), moved by ``offset`` [m]."""
    from foxglove.messages import (
        CylinderPrimitive,
        Point3,
        SpherePrimitive,
        TriangleListPrimitive,
        Vector3,
    )

    shapes = obstacle_shapes(ob, offset, r_mc)
    out: dict[str, list[Any]] = {"spheres": [], "cylinders": [], "triangles": []}
    for (x, y, z), radius, boundary in shapes["spheres"]:
        out["spheres"].append(SpherePrimitive(pose=_pose(x, y, z), size=Vector3(
            x=2 * radius, y=2 * radius, z=2 * radius), color=_color(_BOUNDARY if boundary else _OBSTACLE)))
    for (x, y, z), radius, height, boundary in shapes["cylinders"]:
        out["cylinders"].append(CylinderPrimitive(
            pose=_pose(x, y, z), size=Vector3(x=2 * radius, y=2 * radius, z=height),
            bottom_scale=1.0, top_scale=1.0, color=_color(_BOUNDARY if boundary else _OBSTACLE)))
    for vertices, faces, (x, y, z) in shapes["meshes"]:
        tri = vertices[faces.reshape(-1)]
        out["triangles"].append(TriangleListPrimitive(
            pose=_pose(x, y, z), points=[Point3(x=p[0], y=p[1], z=p[2]) for p in tri],
            color=_color(_OBSTACLE)))
    return out


def scene_label(vehicle_id: str) -> str:
    """The frame and topic prefix of a scene's vehicle: ``vehicle/<id>``."""
    return f"vehicle/{vehicle_id}"


def _vehicle_color(label: str, labels: Sequence[str], alpha: float = 0.9) -> _RGBA:
    if label == "vehicle":
        return _VEHICLE
    if label == "ghost":
        return _GHOST
    r, g, b = _PALETTE[labels.index(label) % len(_PALETTE)]
    return {"r": r, "g": g, "b": b, "a": alpha}


def _scene_update(sc: Scenario, t: float, offsets: np.ndarray | None, labels: Sequence[str]) -> Any:
    from foxglove.messages import CylinderPrimitive, SceneEntity, SceneUpdate, SpherePrimitive, Vector3

    r_mc = float(sc.vehicle.radius)
    stamp = _stamp(t)
    entities = []
    for m, ob in enumerate(sc.obstacles):
        offset = offsets[m] - np.asarray(ob.position) if offsets is not None else np.zeros(3)
        parts = _shape_primitives(ob, offset, r_mc)
        entities.append(SceneEntity(timestamp=stamp, frame_id="world", id=f"obstacle/{ob.id}",
                                    spheres=parts["spheres"], cylinders=parts["cylinders"],
                                    triangles=parts["triangles"]))
    targets = [(f"target/{v.id}", v.target, _vehicle_color(scene_label(v.id), labels, 1.0))
               for v in sc.vehicles] or [("target", sc.target, _TARGET)]
    for name, where, color in targets:
        tx, ty, tz = (float(c) for c in where)
        entities.append(SceneEntity(timestamp=stamp, frame_id="world", id=name, spheres=[
            SpherePrimitive(pose=_pose(tx, ty, tz), size=Vector3(x=0.5, y=0.5, z=0.5),
                            color=_color(color))]))
    for label in labels:
        entities.append(SceneEntity(
            timestamp=stamp, frame_id=label, id=f"{label}/body", frame_locked=True, cylinders=[
                CylinderPrimitive(pose=_pose(0.0, 0.0, 0.0),
                                  size=Vector3(x=2 * r_mc, y=2 * r_mc, z=0.06), bottom_scale=1.0,
                                  top_scale=1.0,
                                  color=_color(_vehicle_color(label, labels)))]))
    return SceneUpdate(entities=entities)


def packed_rows(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's obstacle rows as the kernel packs them (1, rows, N_OB), and the
    obstacle each row belongs to (rows,)."""
    rows = [row for ob in sc.obstacles for row in ob.rows()]
    owner = np.array([m for m, ob in enumerate(sc.obstacles) for _ in ob.rows()], dtype=int)
    packed = np.zeros((1, len(rows), N_OB))
    if rows:
        pack_rows(rows, packed[0])
    return packed, owner


def cone_lines(sc: Scenario, traj: Trajectory, k: int, packed: np.ndarray, owner: np.ndarray,
               offsets: np.ndarray | None) -> list[tuple[tuple[float, float, float],
                                                         tuple[float, float, float], bool]]:
    """The collision cones at sample k, as the guidance sees them at the vehicle's altitude:
    two tangent lines per obstacle row in view, each (from [m], to [m], tracked), tracked
    being the obstacle the guidance avoids or follows (else one within D_detect)."""
    from .oracle import _section_radii

    s = traj.samples[k]
    px, py, pz = float(s[L.LG_X]), float(s[L.LG_Y]), float(s[L.LG_Z])
    rows = packed
    if offsets is not None:  # the rows moved with their obstacle since t = 0
        start = np.array([ob.position for ob in sc.obstacles], dtype=float)
        shift = (offsets[k] - start)[owner]  # (rows, 3)
        rows = packed.copy()
        for key, axis in ((L.OB_X, 0), (L.OB_Y, 1), (L.OB_Z, 2), (L.OB_BASE, 2), (L.OB_TOP, 2)):
            rows[0, :, key] = packed[0, :, key] + shift[:, axis]
    radii = _section_radii(rows, pz, float(sc.vehicle.radius))
    # the obstacle the guidance avoids (or follows) now; others in range are detected
    avoiding = L.MODE_NAMES[int(s[L.LG_MODE])] in ("avoid", "follow")
    tracked = int(s[L.LG_OBSTACLE]) if avoiding else -1
    out = []
    for j in range(rows.shape[1]):
        radius = float(radii[j])
        cx, cy = float(rows[0, j, L.OB_X]), float(rows[0, j, L.OB_Y])
        d = math.hypot(cx - px, cy - py)
        if radius <= 0.0 or d <= radius:
            continue
        m = int(owner[j])
        if m != tracked and d > sc.controller.d_detect:
            continue
        bearing, beta = math.atan2(cy - py, cx - px), math.asin(radius / d)
        reach = math.sqrt(d * d - radius * radius)
        for side in (1.0, -1.0):
            a = bearing + side * beta
            out.append(((px, py, pz), (px + reach * math.cos(a), py + reach * math.sin(a), pz),
                        m == tracked))
    return out


def _cones(sc: Scenario, traj: Trajectory, k: int, packed: np.ndarray, owner: np.ndarray,
           offsets: np.ndarray | None, label: str) -> Any:
    """The collision cones at sample k (:func:`cone_lines`) as one line list."""
    from foxglove.messages import LinePrimitive, LinePrimitiveLineType, Point3, SceneEntity, SceneUpdate

    points, colors = [], []
    for a, b, tracked in cone_lines(sc, traj, k, packed, owner, offsets):
        color = _color(_TRACKED if tracked else _DETECTED)
        points += [Point3(x=a[0], y=a[1], z=a[2]), Point3(x=b[0], y=b[1], z=b[2])]
        colors += [color, color]
    lines = [LinePrimitive(type=LinePrimitiveLineType.LineList, pose=_pose(0.0, 0.0, 0.0),
                           thickness=0.05, points=points, colors=colors)] if points else []
    t = float(traj.samples[k, L.LG_T])
    return SceneUpdate(entities=[SceneEntity(timestamp=_stamp(t), frame_id="world",
                                             id=f"{label}/cones", lines=lines)])


def _trail(traj: Trajectory, k: int, label: str, every: int, labels: Sequence[str]) -> Any:
    from foxglove.messages import LinePrimitive, LinePrimitiveLineType, Point3, SceneEntity, SceneUpdate

    s = traj.samples
    picks = list(range(0, k + 1, every))
    if picks[-1] != k:
        picks.append(k)
    points = [Point3(x=float(s[i, L.LG_X]), y=float(s[i, L.LG_Y]), z=float(s[i, L.LG_Z])) for i in picks]
    color = _TRAIL if label == "vehicle" else _vehicle_color(label, labels, 1.0)
    return SceneUpdate(entities=[SceneEntity(
        timestamp=_stamp(float(s[k, L.LG_T])), frame_id="world", id=f"{label}/trail",
        lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_pose(0.0, 0.0, 0.0),
                             thickness=0.04, points=points, color=_color(color))])])


def _state(traj: Trajectory, k: int) -> dict[str, Any]:
    s = traj.samples[k]
    j = int(s[L.LG_OBSTACLE])
    deg = math.degrees
    return {
        "speed": float(s[L.LG_SPEED]),
        "heading": _number(deg(s[L.LG_HEADING])),
        "alpha": _number(deg(s[L.LG_ALPHA])),
        "beta": _number(deg(s[L.LG_BETA])),
        "e": _number(deg(s[L.LG_E])),
        "yaw_rate": float(deg(s[L.LG_YAW_RATE])),
        "clearance": _number(float(s[L.LG_CLEARANCE])),
        "mode": L.MODE_NAMES[int(s[L.LG_MODE])],
        "mode_index": int(s[L.LG_MODE]),
        "obstacle": traj.focus_name(j),
    }


def _event_text(e: Event) -> str:
    parts = [e.type]
    if e.obstacle is not None:
        parts.append(e.obstacle)
    if e.side is not None:
        parts.append(e.side)
    if e.distance is not None:
        parts.append(f"Dt {e.distance:.3f} m")
    if e.alpha_deg is not None:
        parts.append(f"alpha {e.alpha_deg:.2f} deg")
    return " ".join(parts)


def _as_event(e: Event | dict[str, Any]) -> Event:
    if isinstance(e, Event):
        return e
    return Event(t=float(e["t"]), type=str(e["type"]), obstacle=e.get("obstacle"),
                 distance=e.get("distance"), side=e.get("side"), alpha_deg=e.get("alpha_deg"))


def write_mcap(path: str | os.PathLike[str], scenario: Scenario,
               flights: Sequence[tuple[str, Trajectory]] | Trajectory,
               events: Iterable[Event | dict[str, Any] | tuple[str, Event]] = (), *,
               trail_period: float = 1.0) -> dict[str, int]:
    """Write one run (or the live session's vehicle and ghost) as an MCAP file.

    Args:
        path: The file to write (replaced if it exists).
        scenario: The scenario flown (obstacles, target, vehicle radius, D_detect).
        flights: The trajectory, or (label, trajectory) per vehicle, ``vehicle`` first.
        events: The run's events (:class:`~quadavoid_app.core.simulate.Event` or
            their dicts, or (label, event) to name the vehicle), written to ``/events``.
        trail_period: Simulated time between two updates of ``/trail`` [s].

    Returns:
        The number of messages written per topic.
    """
    import foxglove
    from foxglove.channels import (
        FrameTransformChannel,
        LogChannel,
        PoseInFrameChannel,
        SceneUpdateChannel,
    )
    from foxglove.messages import FrameTransform, Log, LogLevel, PoseInFrame, Quaternion, Vector3

    if isinstance(flights, Trajectory):
        flights = [("vehicle", flights)]
    if trail_period <= 0.0:
        raise ValueError("trail_period must be positive")
    labels = [label for label, _ in flights]
    ctx = foxglove.Context()  # its own channels: exports in other threads do not mix
    counts: dict[str, int] = {}

    def log(channel: Any, topic: str, msg: Any, t: float) -> None:
        channel.log(msg, log_time=_ns(t))
        counts[topic] = counts.get(topic, 0) + 1

    packed, owner = packed_rows(scenario)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    writer = foxglove.open_mcap(str(path), allow_overwrite=True, context=ctx)
    try:
        tf = FrameTransformChannel("/tf", context=ctx)
        scene = SceneUpdateChannel("/scene", context=ctx)
        guidance = SceneUpdateChannel("/guidance", context=ctx)
        trail = SceneUpdateChannel("/trail", context=ctx)
        events_ch = LogChannel("/events", context=ctx)
        main = flights[0][1]
        moving = main.obstacle_positions
        t0 = float(main.t[0]) if len(main) else 0.0
        log(scene, "/scene", _scene_update(scenario, t0, None if moving is None else moving[0],
                                           labels), t0)
        for label, traj in flights:
            pose = PoseInFrameChannel(f"/{label}/pose", context=ctx)
            state = foxglove.Channel(f"/{label}/state", schema=_json_schema(
                "quadavoid.VehicleState", _STATE_SCHEMA), message_encoding="json", context=ctx)
            distance = foxglove.Channel(f"/{label}/distance", schema=_json_schema(
                "quadavoid.ObstacleDistances", _DISTANCE_SCHEMA), message_encoding="json",
                context=ctx)
            every_trail = max(1, int(round(trail_period / max(1e-9, _log_dt(traj)))))
            thin = max(1, every_trail // 10)  # the trail's points at a tenth of the period
            offsets = traj.obstacle_positions
            s = traj.samples
            for k in range(len(traj)):
                t = float(s[k, L.LG_T])
                q = euler_to_quat_wxyz(float(s[k, L.LG_ROLL]), float(s[k, L.LG_PITCH]),
                                       float(s[k, L.LG_YAW]))
                x, y, z = float(s[k, L.LG_X]), float(s[k, L.LG_Y]), float(s[k, L.LG_Z])
                log(tf, "/tf", FrameTransform(
                    timestamp=_stamp(t), parent_frame_id="world", child_frame_id=label,
                    translation=Vector3(x=x, y=y, z=z),
                    rotation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3])), t)
                log(pose, f"/{label}/pose", PoseInFrame(timestamp=_stamp(t), frame_id="world",
                                                        pose=_pose(x, y, z, q)), t)
                log(state, f"/{label}/state", _state(traj, k), t)
                log(distance, f"/{label}/distance",
                    {oid: _number(float(traj.distances[k, m]))
                     for m, oid in enumerate(traj.obstacle_ids)}, t)
                log(guidance, "/guidance", _cones(scenario, traj, k, packed, owner, offsets, label),
                    t)
                if k % every_trail == every_trail - 1 or k == len(traj) - 1:
                    log(trail, "/trail", _trail(traj, k, label, thin, labels), t)
                if label == labels[0] and offsets is not None and k > 0:
                    log(scene, "/scene", _scene_update(scenario, t, offsets[k], labels), t)
        named = [(e[0], _as_event(e[1])) if isinstance(e, tuple) else ("guidance", _as_event(e))
                 for e in events]
        for name, e in sorted(named, key=lambda item: item[1].t):
            level = getattr(LogLevel, _LEVELS.get(e.type, "Info"))
            log(events_ch, "/events", Log(timestamp=_stamp(e.t), level=level,
                                          message=_event_text(e), name=name), e.t)
    finally:
        writer.close()
    return counts


def write_scene_mcap(path: str | os.PathLike[str], scenario: Scenario, result: Any, *,
                     trail_period: float = 1.0) -> dict[str, int]:
    """Write the run of a scene of several vehicles (a
    :class:`~quadavoid_app.core.simulate.SceneResult`) as one MCAP file: each vehicle
    under :func:`scene_label`, its events named by it."""
    flights = [(scene_label(r.vehicle), r.trajectory) for r in result.vehicles]
    events = [(scene_label(r.vehicle), e) for r in result.vehicles for e in r.events]
    return write_mcap(path, scenario, flights, events, trail_period=trail_period)


def _log_dt(traj: Trajectory) -> float:
    t = traj.t
    return float(t[1] - t[0]) if len(t) > 1 else 1.0


def mcap_bytes(scenario: Scenario, flights: Sequence[tuple[str, Trajectory]] | Trajectory,
               events: Iterable[Event | dict[str, Any]] = (), *, trail_period: float = 1.0) -> bytes:
    """:func:`write_mcap` into memory (for a download)."""
    with tempfile.TemporaryDirectory(prefix="quadavoid-mcap-") as tmp:
        out = Path(tmp) / "run.mcap"
        write_mcap(out, scenario, flights, events, trail_period=trail_period)
        return out.read_bytes()
