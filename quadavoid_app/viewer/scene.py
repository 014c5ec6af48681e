"""The 3D scene: nodes for everything the guidance sees, updated from a SessionState.

Every number drawn comes from the :class:`~quadavoid_app.session.SessionState`
the guidance produced: a collision cone is the triangle from the vehicle to
the two tangent points at bearings psi_mo +/- beta and distance
sqrt(Dt^2 - R^2) (eqs. 4-10), with psi_mo, beta and Dt read from the
obstacle's :class:`~quadavoid_app.session.ObstacleView`, never recomputed
from positions.

Node names (viser's ``/parent/child`` tree, world frame x east, y north, z up):

- ``/vehicle``: the quadcopter mesh, at the vehicle's position and attitude;
- ``/vehicle_plane/{detect,active,velocity,collision}``: ranges, velocity
  vector and the collision label, following the vehicle without its tilt;
- ``/guidance/cones/<id>``, ``/guidance/tangents``, ``/guidance/tracked``:
  cones, all tangent lines in one node, the tracked tangent highlighted;
- ``/obstacles/<id>``: the drag gizmo of an obstacle, with ``body`` (R_ob),
  ``boundary`` (R = R_mc + R_ob) and ``label`` as its children;
- ``/target`` (gizmo with ``marker`` and ``label``), ``/start``, ``/trail/*``,
  ``/grid`` (metres, in the flight plane), ``/grid_labels/*``, ``/ground``.

Only one thread calls :meth:`SceneView.update`; the gizmo callbacks run in
viser's thread pool and only call session commands.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from ..errors import NotFound, QuadavoidError
from ..session import LiveSession, ObstacleView, SessionState
from .meshes import unit_circle_segments, unit_wedge, vehicle_mesh

__all__ = [
    "STATE_COLORS",
    "COLLISION_COLOR",
    "TRACKED_TANGENT_COLOR",
    "MODE_COLORS",
    "SceneView",
    "TrailUpdate",
]

RGB = tuple[int, int, int]

STATE_COLORS: dict[str, RGB] = {
    "unseen": (150, 150, 150),
    "detected": (60, 130, 240),
    "threat": (245, 160, 20),
    "tracked": (225, 45, 60),
    "cleared": (40, 180, 90),
}
"""Colour of an obstacle's boundary sphere, cone and tangent lines by its state."""
COLLISION_COLOR: RGB = (255, 0, 255)
"""Boundary sphere of an obstacle the vehicle is inside."""
TRACKED_TANGENT_COLOR: RGB = (0, 190, 255)
"""The tangent line the guidance steers along (eqs. 11-25)."""
MODE_COLORS: dict[str, RGB] = {
    "cruise": (90, 90, 100),
    "avoid": (225, 45, 60),
    "coast": (245, 160, 20),
    "approach": (40, 180, 90),
    "arrived": (0, 120, 120),
}
"""Trail colour by the guidance mode at each sample."""

_BODY_COLOR: RGB = (185, 185, 192)
_GHOST_COLOR: RGB = (150, 90, 220)
"""The ghost vehicle (another law) and its trail."""
_GHOST_TRAIL_POINTS = 4000
_DETECT_COLOR: RGB = (60, 130, 240)
_ACTIVE_COLOR: RGB = (245, 160, 20)
_VELOCITY_COLOR: RGB = (30, 30, 30)
_START_COLOR: RGB = (40, 180, 90)
_TARGET_COLOR: RGB = (255, 190, 0)
_BOUNDARY_OPACITY = 0.3
_COLLISION_OPACITY = 0.55
_CONE_OPACITY = 0.3
_DRAG_STALE_S = 2.0
_TRAIL_CHUNK = 200
_LINE_PX = 2.5
"""Width of tangent lines, ranges and trail on screen in [px]."""


def _yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


def tangent_length(ob: ObstacleView) -> float:
    """Distance from the vehicle to the tangent points, sqrt(Dt^2 - R^2) in [m] (0 inside)."""
    d, r = ob.distance, ob.boundary_radius
    if not (math.isfinite(d) and d > r):
        return 0.0
    return math.sqrt(d * d - r * r)


def cone_visible(ob: ObstacleView) -> bool:
    """A cone and its tangent lines are drawn for a detected obstacle the vehicle is outside of."""
    return ob.state != "unseen" and not ob.colliding and tangent_length(ob) > 0.0 and math.isfinite(ob.beta)


def gizmo_scale(boundary_radius: float) -> float:
    """Size of an obstacle's drag handles: the arrows reach just past the boundary sphere."""
    return boundary_radius + 0.8


@dataclass(frozen=True)
class TrailUpdate:
    """Logged samples to draw as the flown trail."""

    xyz: np.ndarray
    """(k, 3) positions in [m] of samples not drawn yet (all of them when ``restart``)."""
    modes: tuple[str, ...]
    """Guidance mode at each sample."""
    restart: bool
    """Forget the trail drawn so far (after a load or reset)."""


class _ObstacleNodes:
    """The handles of one obstacle."""

    def __init__(self, scene: viser.SceneApi, ob: ObstacleView) -> None:
        name = f"/obstacles/{ob.id}"
        self.id = ob.id
        self.gizmo = scene.add_transform_controls(
            name, scale=gizmo_scale(ob.boundary_radius), active_axes=(True, True, False),
            disable_rotations=True, depth_test=False, line_width=3.0, position=ob.position,
        )
        self.body = scene.add_icosphere(f"{name}/body", radius=ob.radius, color=_BODY_COLOR,
                                        subdivisions=3, cast_shadow=False)
        self.boundary = scene.add_icosphere(
            f"{name}/boundary", radius=ob.boundary_radius, color=STATE_COLORS[ob.state],
            subdivisions=3, opacity=_BOUNDARY_OPACITY, side="double", cast_shadow=False,
        )
        self.label = scene.add_label(f"{name}/label", ob.id, position=(0.0, 0.0, ob.boundary_radius + 0.4),
                                     font_screen_scale=0.9)
        wv, wf = unit_wedge()
        self.cone = scene.add_mesh_simple(
            f"/guidance/cones/{ob.id}", wv, wf, color=STATE_COLORS["detected"], opacity=_CONE_OPACITY,
            side="double", cast_shadow=False, receive_shadow=False, visible=False,
        )

    def remove(self) -> None:
        self.cone.remove()
        self.gizmo.remove()


class _Trail:
    """The flown trail as immutable chunks of segments plus one open chunk and a head.

    A closed chunk is never resent; the open one holds fewer than
    ``_TRAIL_CHUNK`` segments; the head joins the last logged sample to the
    vehicle's current position every frame.
    """

    def __init__(self, scene: viser.SceneApi) -> None:
        self._scene = scene
        self._closed: list[viser.LineSegmentsHandle] = []
        self._xyz = np.zeros((0, 3))
        self._colors = np.zeros((0, 3), dtype=np.uint8)
        self._open: viser.LineSegmentsHandle | None = None
        self._head = scene.add_line_segments("/trail/head", np.zeros((1, 2, 3)), MODE_COLORS["cruise"],
                                             thickness=3.0, thickness_units="screen", visible=False)
        self._n_chunks = 0
        self.n_samples = 0

    def clear(self) -> None:
        for h in self._closed:
            h.remove()
        self._closed.clear()
        if self._open is not None:
            self._open.remove()
            self._open = None
        self._xyz = np.zeros((0, 3))
        self._colors = np.zeros((0, 3), dtype=np.uint8)
        self._head.visible = False
        self.n_samples = 0

    def _segments(self, xyz: np.ndarray, colors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = np.stack([xyz[:-1], xyz[1:]], axis=1)
        cols = np.repeat(colors[:-1, None, :], 2, axis=1)
        return pts, cols

    def extend(self, update: TrailUpdate) -> None:
        if update.restart:
            self.clear()
        if len(update.xyz) == 0:
            return
        colors = np.array([MODE_COLORS.get(m, MODE_COLORS["cruise"]) for m in update.modes], dtype=np.uint8)
        self._xyz = np.concatenate([self._xyz, update.xyz])
        self._colors = np.concatenate([self._colors, colors])
        self.n_samples += len(update.xyz)
        while len(self._xyz) > _TRAIL_CHUNK:
            pts, cols = self._segments(self._xyz[:_TRAIL_CHUNK + 1], self._colors[:_TRAIL_CHUNK + 1])
            self._n_chunks += 1
            self._closed.append(self._scene.add_line_segments(
                f"/trail/chunk{self._n_chunks}", pts, cols, thickness=3.0, thickness_units="screen"))
            self._xyz = self._xyz[_TRAIL_CHUNK:]
            self._colors = self._colors[_TRAIL_CHUNK:]
        if len(self._xyz) >= 2:
            pts, cols = self._segments(self._xyz, self._colors)
            if self._open is None:
                self._open = self._scene.add_line_segments("/trail/open", pts, cols, thickness=3.0,
                                                           thickness_units="screen")
            else:
                self._open.points = pts
                self._open.colors = cols
                self._open.visible = True
        elif self._open is not None:
            self._open.visible = False

    def set_head(self, position: np.ndarray, mode: str) -> None:
        if self.n_samples == 0:
            self._head.visible = False
            return
        self._head.points = np.stack([self._xyz[-1], position])[None]
        self._head.colors = np.array(MODE_COLORS.get(mode, MODE_COLORS["cruise"]), dtype=np.uint8)
        self._head.visible = True


class SceneView:
    """The scene of one viser server, kept in step with the live session.

    Args:
        server: The viser server whose scene is drawn.
        session: The session that drags and edits are sent to.
        on_error: Called with a one-line message, and the browser to tell if
            any, when an edit from the scene is refused (for example a target
            dragged into a boundary sphere).
    """

    def __init__(self, server: viser.ViserServer, session: LiveSession,
                 on_error: Callable[[str, viser.ClientHandle | None], None] | None = None) -> None:
        self._server = server
        self._session = session
        self._on_error = on_error or (lambda msg, client: None)
        self._scene = server.scene
        self._drag_lock = threading.Lock()
        self._dragging: dict[str, float] = {}
        """Gizmo name -> monotonic time of its last drag event, while a user drags it."""
        self._hold: dict[str, int] = {}
        """Gizmo name -> session version that must be drawn before the server moves it again."""
        self.obstacles: dict[str, _ObstacleNodes] = {}
        self._obstacle_ids: tuple[str, ...] | None = None
        self._layout_key: tuple | None = None
        self._ranges: tuple[float, float] | None = None
        self._build_static()

    # --- building -----------------------------------------------------------------

    def _build_static(self) -> None:
        s = self._scene
        s.set_up_direction("+z")
        scenario = self._session.scenario
        # No shadows: cast on the ground 10 m below they read as more obstacles.
        self.vehicle = s.add_mesh_trimesh(
            "/vehicle", vehicle_mesh(scenario.vehicle.arm_length, scenario.vehicle.radius), cast_shadow=False)
        self.vehicle_plane = s.add_frame("/vehicle_plane", show_axes=False)
        self.detect_ring = s.add_line_segments("/vehicle_plane/detect", unit_circle_segments(), _DETECT_COLOR,
                                               thickness=1.5, thickness_units="screen")
        self.active_ring = s.add_line_segments("/vehicle_plane/active", unit_circle_segments(), _ACTIVE_COLOR,
                                               thickness=1.5, thickness_units="screen")
        self.velocity = s.add_arrows("/vehicle_plane/velocity", np.array([[[0, 0, 0], [1, 0, 0]]], float),
                                     _VELOCITY_COLOR, shaft_radius=0.06, head_radius=0.18, head_length=0.35)
        self.collision_label = s.add_label("/vehicle_plane/collision", "COLLISION",
                                           position=(0.0, 0.0, 1.2), font_screen_scale=1.4, visible=False)
        self.tangents = s.add_line_segments("/guidance/tangents", np.zeros((1, 2, 3)), (0, 0, 0),
                                            thickness=_LINE_PX, thickness_units="screen", visible=False)
        self.tracked_tangent = s.add_line_segments("/guidance/tracked", np.zeros((1, 2, 3)),
                                                   TRACKED_TANGENT_COLOR, thickness=3 * _LINE_PX,
                                                   thickness_units="screen", visible=False)
        self.start = s.add_icosphere("/start", radius=0.3, color=_START_COLOR, cast_shadow=False)
        self.start_label = s.add_label("/start/label", "S start", position=(0.0, 0.0, 0.7))
        self.target = s.add_transform_controls(
            "/target", scale=1.2, active_axes=(True, True, False), disable_rotations=True,
            depth_test=False, line_width=3.0)
        self.target_marker = s.add_icosphere("/target/marker", radius=0.3, color=_TARGET_COLOR,
                                             cast_shadow=False)
        self.target_label = s.add_label("/target/label", "T target", position=(0.0, 0.0, 0.7))
        self.target.on_update(self._on_target_drag)
        self.trail = _Trail(s)
        self._ghost_nodes: tuple[Any, Any, Any] | None = None
        self._ghost_epoch = -1
        self._ghost_drawn = 0
        self._grids: list[viser.GridHandle] = []
        self._grid_labels: list[viser.LabelHandle] = []
        self.vehicle_scale = 1.0
        """The vehicle is drawn this many times its size (only the mesh: ranges and spheres stay true)."""

    def _build_layout(self, state: SessionState) -> None:
        """Grids with metre labels and the initial camera, sized to the scenario.

        The metre grid lies in the flight plane (the target's altitude), where
        the vehicle, cones and tangent lines are, so positions read true in
        any perspective; a faint ground grid of 5 m cells lies at z = 0.
        """
        pts = [state.start, state.target, *(o.position for o in state.obstacles)]
        xy = np.array([[p[0], p[1]] for p in pts])
        margin = 5.0
        lo = np.floor((xy.min(axis=0) - margin) / 5.0) * 5.0
        hi = np.ceil((xy.max(axis=0) + margin) / 5.0) * 5.0
        size = hi - lo
        centre = 0.5 * (lo + hi)
        z = float(state.target[2])
        for h in [*self._grids, *self._grid_labels]:
            h.remove()
        self._grids, self._grid_labels = [], []
        self._grids.append(self._scene.add_grid(
            "/grid", width=float(size[0]), height=float(size[1]), plane="xy", cell_size=1.0,
            section_size=5.0, position=(float(centre[0]), float(centre[1]), z),
            cell_color=(225, 225, 225), section_color=(160, 160, 160), shadow_opacity=0.0,
            fade_distance=1000.0,
        ))
        self._grids.append(self._scene.add_grid(
            "/ground", width=float(size[0]), height=float(size[1]), plane="xy", cell_size=5.0,
            section_size=5.0, position=(float(centre[0]), float(centre[1]), 0.0),
            cell_color=(235, 235, 235), section_color=(235, 235, 235), shadow_opacity=0.0,
            fade_distance=1000.0,
        ))

        def label(name: str, text: str, x: float, y: float, scale: float = 0.75) -> None:
            self._grid_labels.append(self._scene.add_label(
                f"/grid_labels/{name}", text, position=(x, y, z), font_screen_scale=scale))

        for x in np.arange(lo[0], hi[0] + 0.5, 5.0):
            label(f"x{int(x)}", f"{x:g}", float(x), float(lo[1]) - 0.8)
        for y in np.arange(lo[1], hi[1] + 0.5, 5.0):
            label(f"y{int(y)}", f"{y:g}", float(lo[0]) - 0.8, float(y))
        label("xaxis", "x [m]", float(hi[0]) + 2.0, float(lo[1]) - 0.8, 0.9)
        label("yaxis", "y [m]", float(lo[0]) - 0.8, float(hi[1]) + 2.0, 0.9)
        label("plane", f"grid in the flight plane z = {z:g} m", float(lo[0]) + 4.0, float(hi[1]) + 2.0, 0.7)

        span = float(max(size))
        # From the south, 55 deg above the flight plane; the look point sits right of the
        # scene's centre so that the scene is centred in the part the control panel leaves free.
        look = (float(centre[0]) + 0.12 * span, float(centre[1]), z)
        d, elev = 0.65 * span, math.radians(55.0)
        self._server.initial_camera.look_at = look
        self._server.initial_camera.position = (look[0], look[1] - d * math.cos(elev),
                                                look[2] + d * math.sin(elev))
        self.start.position = state.start

    def _rebuild_obstacles(self, state: SessionState) -> None:
        for nodes in self.obstacles.values():
            nodes.remove()
        self.obstacles = {}
        for ob in state.obstacles:
            nodes = _ObstacleNodes(self._scene, ob)
            nodes.gizmo.on_update(self._make_obstacle_drag(ob.id))
            self.obstacles[ob.id] = nodes
        self._obstacle_ids = tuple(o.id for o in state.obstacles)

    # --- drags (viser's thread pool) ------------------------------------------------

    def _mark_drag(self, name: str, phase: str) -> None:
        if phase != "end":  # the end is marked by _end_drag, once its edit is applied
            with self._drag_lock:
                self._dragging[name] = time.monotonic()

    def _end_drag(self, name: str, version: int) -> None:
        with self._drag_lock:
            self._hold[name] = version
            self._dragging.pop(name, None)

    def is_dragging(self, name: str) -> bool:
        """True while a user drags gizmo ``name`` (and for a moment after, until its edit is drawn)."""
        with self._drag_lock:
            t = self._dragging.get(name)
            if t is not None and time.monotonic() - t > _DRAG_STALE_S:
                # A lost "end" (closed tab, out-of-order pool callbacks) must not pin the gizmo forever.
                del self._dragging[name]
                t = None
            return t is not None

    def _held(self, name: str, version: int) -> bool:
        with self._drag_lock:
            v = self._hold.get(name)
            if v is None:
                return False
            if version >= v:
                del self._hold[name]
                return False
            return True

    def _drag(self, event: viser.TransformControlsEvent,
              apply: Callable[[float, float], SessionState]) -> None:
        """One drag event of a gizmo: send its (x, y) to the session, keep the height."""
        name = event.target.name
        self._mark_drag(name, event.phase)
        if event.phase == "start":
            return
        x, y = (float(c) for c in event.target.position[:2])
        version = self._session.state().version
        try:
            version = apply(x, y).version
        except QuadavoidError as exc:
            # Said on the status line at every refused move, to the dragging browser once at the end.
            self._on_error(f"⚠ {exc}", event.client if event.phase == "end" else None)
        if event.phase == "end":
            self._end_drag(name, version)

    def _make_obstacle_drag(self, obstacle_id: str) -> Callable[[viser.TransformControlsEvent], None]:
        def apply(x: float, y: float) -> SessionState:
            try:
                z = self._session.scenario.obstacle(obstacle_id).position[2]
            except KeyError:
                raise NotFound("obstacle", obstacle_id) from None  # removed while being dragged
            return self._session.set_obstacle(obstacle_id, position=(x, y, z))

        def on_drag(event: viser.TransformControlsEvent) -> None:
            self._drag(event, apply)

        return on_drag

    def _on_target_drag(self, event: viser.TransformControlsEvent) -> None:
        def apply(x: float, y: float) -> SessionState:
            return self._session.set_target((x, y, self._session.scenario.target[2]))

        self._drag(event, apply)

    def _place_gizmo(self, gizmo: viser.TransformControlsHandle, position: tuple[float, float, float],
                     version: int) -> None:
        name = gizmo.name
        if self.is_dragging(name) or self._held(name, version):
            return
        if not np.allclose(gizmo.position, position, atol=1e-9):
            gizmo.position = position

    # --- per frame ----------------------------------------------------------------

    def update(self, state: SessionState, trail: TrailUpdate | None = None) -> None:
        """Bring every node in line with ``state`` (call from one thread, inside ``server.atomic()``)."""
        layout_key = (state.scenario, state.start)
        if layout_key != self._layout_key:
            self._build_layout(state)
            self._layout_key = layout_key
        if tuple(o.id for o in state.obstacles) != self._obstacle_ids:
            self._rebuild_obstacles(state)

        p = np.array(state.position, dtype=float)
        self.vehicle.position = p
        self.vehicle.wxyz = state.quat_wxyz
        self.vehicle.scale = float(self.vehicle_scale)
        self.vehicle_plane.position = p
        if self._ranges != (state.d_detect, state.d_active):
            self._ranges = (state.d_detect, state.d_active)
            self.detect_ring.points = (unit_circle_segments() * state.d_detect).astype(np.float32)
            self.active_ring.points = (unit_circle_segments() * state.d_active).astype(np.float32)
        v = np.array(state.velocity, dtype=float)
        if float(np.linalg.norm(v)) > 1e-3:
            self.velocity.points = np.stack([np.zeros(3), v])[None]
            self.velocity.visible = True
        else:
            self.velocity.visible = False

        self._place_gizmo(self.target, state.target, state.version)
        self._update_obstacles(state, p)
        self._update_ghost(state)

        if trail is not None:
            self.trail.extend(trail)
        self.trail.set_head(p, state.mode)

    def _update_ghost(self, state: SessionState) -> None:
        """The ghost vehicle (another law, same scene): translucent, with its own trail."""
        g = state.ghost
        if g is None:
            if self._ghost_nodes is not None:
                for node in self._ghost_nodes:
                    node.remove()
                self._ghost_nodes = None
            return
        if self._ghost_nodes is None or self._ghost_epoch != state.epoch:
            if self._ghost_nodes is not None:
                for node in self._ghost_nodes:
                    node.remove()
            sc = self._session.scenario
            mesh = vehicle_mesh(sc.vehicle.arm_length, sc.vehicle.radius)
            body = self._scene.add_mesh_simple("/ghost", np.asarray(mesh.vertices, dtype=np.float32),
                                               np.asarray(mesh.faces, dtype=np.uint32), color=_GHOST_COLOR,
                                               opacity=0.4, cast_shadow=False, receive_shadow=False)
            label = self._scene.add_label("/ghost/label", "", position=(0.0, 0.0, 0.8),
                                          font_screen_scale=0.8)
            trail = self._scene.add_line_segments("/ghost_trail", np.zeros((1, 2, 3), dtype=np.float32),
                                                  _GHOST_COLOR, thickness=2.0, visible=False)
            self._ghost_nodes = (body, label, trail)
            self._ghost_epoch = state.epoch
            self._ghost_drawn = 0
        body, label, trail = self._ghost_nodes
        body.position = g.position
        body.wxyz = g.quat_wxyz
        body.scale = float(self.vehicle_scale)
        label.text = f"ghost: {g.law}" + (f" ({g.outcome})" if g.outcome else "")
        path = self._session.ghost_path()
        if len(path) >= 2 and len(path) != self._ghost_drawn:
            self._ghost_drawn = len(path)
            pts = path[:: max(1, len(path) // _GHOST_TRAIL_POINTS)].astype(np.float32)
            pts = np.vstack([pts, path[-1:].astype(np.float32)])
            trail.points = np.stack([pts[:-1], pts[1:]], axis=1)
            trail.visible = True

    def _update_obstacles(self, state: SessionState, p: np.ndarray) -> None:
        segments: list[np.ndarray] = []
        colors: list[RGB] = []
        tracked_segment: np.ndarray | None = None
        colliding: list[str] = []
        for ob in state.obstacles:
            nodes = self.obstacles[ob.id]
            self._place_gizmo(nodes.gizmo, ob.position, state.version)
            nodes.gizmo.scale = gizmo_scale(ob.boundary_radius)
            nodes.body.radius = ob.radius
            nodes.boundary.radius = ob.boundary_radius
            nodes.label.position = (0.0, 0.0, ob.boundary_radius + 0.4)
            if ob.colliding:
                colliding.append(ob.id)
                nodes.boundary.color = COLLISION_COLOR
                nodes.boundary.opacity = _COLLISION_OPACITY
                nodes.label.text = f"{ob.id} COLLISION"
            else:
                nodes.boundary.color = STATE_COLORS[ob.state]
                nodes.boundary.opacity = _BOUNDARY_OPACITY
                nodes.label.text = ob.id if ob.state == "unseen" else f"{ob.id} {ob.state}"
            if not cone_visible(ob):
                nodes.cone.visible = False
                continue
            length = tangent_length(ob)
            color = STATE_COLORS[ob.state]
            nodes.cone.position = p
            nodes.cone.wxyz = _yaw_wxyz(ob.bearing)
            nodes.cone.scale = (length * math.cos(ob.beta), length * math.sin(ob.beta), 1.0)
            nodes.cone.color = color
            nodes.cone.visible = True
            for sign, side in ((1.0, "left"), (-1.0, "right")):
                angle = ob.bearing + sign * ob.beta  # left edge psi_mo + beta, right edge psi_mo - beta
                end = p + length * np.array([math.cos(angle), math.sin(angle), 0.0])
                seg = np.stack([p, end])
                if state.tracked == ob.id and state.side == side:
                    tracked_segment = seg
                segments.append(seg)
                colors.append(color)
        if segments:
            self.tangents.points = np.array(segments)
            self.tangents.colors = np.repeat(np.array(colors, dtype=np.uint8)[:, None, :], 2, axis=1)
            self.tangents.visible = True
        else:
            self.tangents.visible = False
        if tracked_segment is not None:
            self.tracked_tangent.points = tracked_segment[None]
            self.tracked_tangent.visible = True
        else:
            self.tracked_tangent.visible = False
        if colliding:
            self.collision_label.text = "COLLISION " + ", ".join(colliding)
        self.collision_label.visible = bool(colliding)
