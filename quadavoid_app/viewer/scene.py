"""The 3D scene: nodes for everything the guidance sees, updated from a SessionPublic.

Every number drawn comes from the :class:`~quadavoid_app.session.SessionPublic`
the guidance produced. :class:`SceneView` composes one class per drawn layer
(:mod:`.vehicles`: the vehicle and the ghost; :mod:`.obstacles`: the obstacles,
cones, tangent lines and sections; :mod:`.grid`: the grids; :mod:`.trail`: a
trail), the drags of the gizmos (:mod:`.gizmos`) and the cameras
(:mod:`.camera`); what it keeps itself is the start and target markers, the
selection, the layers shown and the clicks.

Node names (viser's ``/parent/child`` tree, world frame x east, y north, z up):

- ``/vehicle``: the quadcopter mesh, at the vehicle's position and attitude;
- ``/vehicle_plane/{detect,active,velocity,collision}``: ranges, velocity
  vector and the collision label, following the vehicle without its tilt;
  ``/vehicle_plane/arrival`` (a ring and its ``label``, of a constant size on
  screen) once the vehicle has arrived;
- ``/guidance/cones/<id>``, ``/guidance/tangents``, ``/guidance/tracked``:
  cones, all tangent lines in one node, the tracked tangent highlighted;
- ``/obstacles/<id>``: the drag gizmo of an obstacle (its handle, a square
  that moves it in the flight plane, shown only while it is selected), with
  ``body`` (its real shape: sphere R_ob, or a translucent cylinder or mesh),
  ``boundary`` (R = R_mc + R_ob, spheres only) and ``label`` as its children;
- ``/guidance/sections``: the circles the guidance sees this instant, each
  obstacle cut by the plane at the vehicle's altitude;
- ``/ghost`` (the second vehicle flying another law, translucent, with its
  ``label``) and its trail ``/ghost_trail/*``, while a ghost flies;
  ``/vehicle_plane/law`` then names the vehicle's law;
- ``/target`` (gizmo with ``marker`` and ``label``), ``/start``, ``/trail/*``,
  ``/grid`` (metres, in the flight plane), ``/grid_labels/*``, ``/ground``;
- ``/swarm/*``: the vehicles of a scene of several (:mod:`.swarm`); the nodes above
  then follow the selected vehicle, whose start and target :mod:`.swarm` draws.

Only one thread calls :meth:`SceneView.update`; the gizmo and click callbacks
run in viser's thread pool and only call session commands or record a request.

A click in the scene is resolved here, by geometry: the ray from the camera
through the clicked pixel either meets a boundary sphere or the target (that
object is selected), or it meets the flight plane (the point where a click
places an obstacle or the target, or, when it places nothing, deselects).
"""


from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

from ..core import Obstacle
from ..errors import QuadavoidError
from ..session import LiveSession, SessionPublic
from .camera import (
    CAMERA_PRESETS,
    MIN_VEHICLE_PX,
    Cameras,
    Vec3,
    camera_pose,
    min_size_scale,
    ray_plane,
    ray_sphere,
    scene_bounds,
)
from .gizmos import (
    HANDLE_SQUARE_AT,
    TARGET_GIZMO_SCALE,
    Drags,
    add_gizmo,
    gizmo_scale,
    handles_shown,
    show_handles,
)
from .grid import GridLayer
from .obstacles import ObstacleLayer, ObstacleNodes, cone_visible, tangent_length
from .palette import (
    COLLISION_COLOR,
    GHOST_COLOR,
    MODE_COLORS,
    START_COLOR,
    STATE_COLORS,
    TARGET_COLOR,
    TRACKED_TANGENT_COLOR,
)
from .swarm import SwarmView, parse_object
from .trail import TrailUpdate
from .vehicles import GhostLayer, VehicleLayer

__all__ = [
    "CAMERA_PRESETS",
    "LAYERS",
    "camera_pose",
    "cone_visible",
    "gizmo_scale",
    "handles_shown",
    "HANDLE_SQUARE_AT",
    "ray_plane",
    "min_size_scale",
    "MIN_VEHICLE_PX",
    "ObstacleNodes",
    "ray_sphere",
    "scene_bounds",
    "STATE_COLORS",
    "COLLISION_COLOR",
    "TRACKED_TANGENT_COLOR",
    "MODE_COLORS",
    "GHOST_COLOR",
    "SceneView",
    "tangent_length",
    "TARGET_GIZMO_SCALE",
    "TrailUpdate",
]

_TARGET_PICK_RADIUS = 0.6
"""A click this close to the target's marker [m] picks the target."""
LAYERS = ("cones", "tangent lines", "rings", "trail", "labels")
"""What the layer panel shows or hides."""


class SceneView:
    """The scene of one viser server, kept in step with the live session.

    Args:
        server: The viser server whose scene is drawn.
        session: The session that drags and edits are sent to.
        on_error: Called with a one-line message, and the browser to tell if
            any, when an edit from the scene is refused (for example a target
            dragged into a boundary sphere).
        on_select: Called with what a click selected: an obstacle id, "target", or None.
    """

    def __init__(self, server: viser.ViserServer, session: LiveSession,
                 on_error: Callable[[str, viser.ClientHandle | None], None] | None = None,
                 on_select: Callable[[str | None], None] | None = None) -> None:
        self._server = server
        self._session = session
        self._on_error = on_error or (lambda msg, client: None)
        self._on_select = on_select or (lambda name: None)
        self.selected: str | None = None
        """The object whose handles are shown: an obstacle id, "target", or None."""
        self.layers: dict[str, bool] = {name: True for name in LAYERS}
        """Which layers are drawn."""
        self.click_places: str | None = None
        """What a click in the flight plane places: "obstacle", "target" or None (it selects)."""
        self.vehicle_scale = 1.0
        """The vehicle is drawn this many times its size (only the mesh: ranges and spheres stay true),
        or larger when that would be under :data:`MIN_VEHICLE_PX` on screen."""
        self._layout_key: tuple | None = None
        self._layers_shown: tuple | None = None
        """The layers last applied to the nodes; None after nodes were built."""
        s = self._scene = server.scene
        s.set_up_direction("+z")
        vehicle = session.scenario.vehicle
        self.cameras = Cameras(server, session)
        self.drags = Drags(session, self._on_error)
        self.vehicles = VehicleLayer(s, vehicle)
        self.guidance = ObstacleLayer(s, self.drags, self._shape)
        self.start = s.add_icosphere("/start", radius=0.3, color=START_COLOR, cast_shadow=False)
        self.start_label = s.add_label("/start/label", "S start", position=(0.0, 0.0, 0.7))
        self.target = add_gizmo(s, "/target", TARGET_GIZMO_SCALE)
        self.target_marker = s.add_icosphere("/target/marker", radius=0.3, color=TARGET_COLOR,
                                             cast_shadow=False)
        self.target_label = s.add_label("/target/label", "T target", position=(0.0, 0.0, 0.7))
        self.target.on_update(self.drags.on_target_drag)
        s.on_click()(self.on_scene_click)
        self.ghosts = GhostLayer(s, vehicle)
        self.grid = GridLayer(s)
        self.swarm = SwarmView(s, self.drags, vehicle.arm_length, vehicle.radius)
        self._single = True
        """The nodes of a scene of one vehicle (its mesh, start and target) are shown."""
        # the layers' nodes, by the names the scene has always offered
        v, g, o = self.vehicles, self.ghosts, self.guidance
        self.vehicle, self.vehicle_plane, self.velocity = v.vehicle, v.vehicle_plane, v.velocity
        self.detect_ring, self.active_ring = v.detect_ring, v.active_ring
        self.arrival_ring, self.arrival_label = v.arrival_ring, v.arrival_label
        self.trail, self.trail_frame = v.trail, v.trail_frame
        self.ghost, self.ghost_label, self.vehicle_law = g.ghost, g.ghost_label, g.vehicle_law
        self.ghost_trail, self.ghost_trail_frame = g.ghost_trail, g.ghost_trail_frame
        self.tangents, self.tracked_tangent, self.sections = o.tangents, o.tracked_tangent, o.sections
        self.cones_frame, self.collision_label = o.cones_frame, o.collision_label

    @property
    def obstacles(self) -> dict[str, ObstacleNodes]:
        """Obstacle id -> its nodes."""
        return self.guidance.nodes

    def _shape(self, obstacle_id: str) -> Obstacle | None:
        """The scenario's obstacle (its shape), None if it is gone meanwhile."""
        try:
            return self._session.scenario.obstacle(obstacle_id)
        except KeyError:
            return None

    def drawn_scale(self, position: np.ndarray) -> float:
        """The vehicle's drawn scale: the slider's, or what keeps it :data:`MIN_VEHICLE_PX` across
        on the screen of the camera that moved last, whichever is larger."""
        return self.cameras.drawn_scale(position, self.vehicle_scale, self.vehicles.span)

    def is_dragging(self, name: str) -> bool:
        """True while a user drags gizmo ``name`` (and for a moment after, until its edit is drawn)."""
        return self.drags.is_dragging(name)

    def _build_layout(self, state: SessionPublic) -> None:
        """Grids with metre labels and the initial camera, sized to the scenario."""
        self.grid.build(state)
        eye, look = camera_pose(state, "Frame all")
        self._server.initial_camera.look_at = look
        self._server.initial_camera.position = eye
        self._server.initial_camera.up = (0.0, 0.0, 1.0)
        self.frame_clients(state)  # a loaded scenario is framed in every open browser
        self.start.position = state.start
        self._layers_shown = None  # new grid labels

    # --- clicks and cameras (viser's thread pool) -------------------------------------

    def pick(self, origin: Vec3, direction: Vec3) -> str | None:
        """The object a ray from the camera meets first: an obstacle id, "target", a scene's
        vehicle, start or target (:func:`.swarm.parse_object`), or None."""
        st = self._session.state()
        best: tuple[float, str] | None = self.swarm.pick(origin, direction, st)
        for ob in st.obstacles:
            s = ray_sphere(origin, direction, ob.position, ob.boundary_radius)
            if s is not None and (best is None or s < best[0]):
                best = (s, ob.id)
        s = None if st.vehicles else ray_sphere(origin, direction, st.target, _TARGET_PICK_RADIUS)
        if s is not None and (best is None or s < best[0]):
            best = (s, "target")
        return best[1] if best else None

    def on_scene_click(self, event: viser.SceneClickEvent) -> None:
        """A click in the scene: place what the panel says, else select what was hit."""
        origin, direction = event.ray_origin, event.ray_direction
        try:
            if self.click_places is not None:
                st = self._session.state()
                point = ray_plane(origin, direction, st.target[2])
                if point is None:
                    self._on_error("⚠ click in the flight plane (the grid) to place", event.client)
                    return
                point = (round(point[0], 3), round(point[1], 3), point[2])
                if self.click_places == "target":
                    self._session.set_target(point)
                    self._on_select("target")
                elif self.click_places == "vehicle":
                    # bound for the point opposite the click about the scene's centre
                    lo, hi = scene_bounds(st)
                    cx, cy = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
                    goal = (round(2 * cx - point[0], 3), round(2 * cy - point[1], 3), point[2])
                    self._session.add_vehicle(point, goal)
                    self._on_select(None)
                else:
                    sc = self._session.scenario
                    radius = min(max(1.0, sc.controller.radius_min), sc.controller.radius_max)
                    ob = self._session.add_obstacle(point, radius)
                    self._on_select(ob.id)
                return
            picked = self.pick(origin, direction)
            what = parse_object(picked)
            if what is not None and what[0] == "vehicle":
                self._session.select_vehicle(what[1])
                picked = None
            self._on_select(picked)
        except QuadavoidError as exc:
            self._on_error(f"⚠ {exc}", event.client)

    def set_camera(self, preset: str, client: viser.ClientHandle | None = None,
                   state: SessionPublic | None = None) -> None:
        """Put the camera of ``client`` (of every browser when None) at a preset."""
        self.cameras.set_camera(preset, client, state)

    def frame_clients(self, state: SessionPublic) -> None:
        """Frame the whole scene in every browser (a scenario was loaded)."""
        self.cameras.frame_clients(state)

    def forget_client(self, client_id: int) -> None:
        """A browser left: its camera is followed no more."""
        self.cameras.forget_client(client_id)

    # --- per frame ----------------------------------------------------------------

    def update(self, state: SessionPublic, trail: TrailUpdate | None = None,
               ghost_trail: TrailUpdate | None = None,
               vehicle_trails: dict[str, TrailUpdate] | None = None) -> None:
        """Bring every node in line with ``state`` (call from one thread, inside ``server.atomic()``).

        Args:
            state: What to show.
            trail: The vehicle's samples not drawn yet, if any.
            ghost_trail: The ghost's, if any.
            vehicle_trails: Each vehicle's of a scene of several, by its id, if any.
        """
        layout_key = (state.scenario, state.start)
        if layout_key != self._layout_key:
            self._build_layout(state)
            self._layout_key = layout_key
        if self.guidance.changed(state):
            ids = self.guidance.ids
            added = ids is not None and bool(set(o.id for o in state.obstacles) - set(ids))
            self.guidance.rebuild(state)
            self._layers_shown = None  # new labels: apply the layers to them
            if added:
                self.cameras.keep_in_view(state)
        self._show_selection()
        self._show_layers()
        self.cameras.follow_vehicle(state)

        p = np.array(state.position, dtype=float)
        self.vehicles.update(state, p, self.drawn_scale(p))
        self.drags.place(self.target, state.target, state.version)
        self.guidance.update(state, p, self.layers["tangent lines"])
        self.vehicles.update_trail(state, p, trail)
        self.ghosts.update(state, ghost_trail, self.drawn_scale, self.layers["labels"])
        single = not state.vehicles
        if single != self._single:
            self._single = single
            for h in (self.vehicle, self.start, self.target):
                h.visible = single
        self.swarm.update(state, vehicle_trails, self.selected, self.drawn_scale, self.layers)

    def _show_selection(self) -> None:
        show_handles(self.target, self.selected == "target")
        self.guidance.show_selection(self.selected)

    def _show_layers(self) -> None:
        # set again only after a change: a few dozen labels each frame took a millisecond
        key = tuple(self.layers.items())
        if key == self._layers_shown:
            return
        self._layers_shown = key
        on = self.layers
        self.guidance.cones_frame.visible = on["cones"]
        self.vehicles.show_layers(on)
        self.ghosts.ghost_trail_frame.visible = on["trail"]
        labels = [self.start_label, self.target_label, self.ghosts.ghost_label, *self.grid.labels,
                  *self.guidance.labels()]
        for h in labels:
            h.visible = on["labels"]
