"""The 3D scene: nodes for everything the guidance sees, updated from a SessionPublic.

Every number drawn comes from the :class:`~quadavoid_app.session.SessionPublic`
the guidance produced: a collision cone is the triangle from the vehicle to
the two tangent points at bearings psi_mo +/- beta and distance
sqrt(Dt^2 - R^2) (eqs. 4-10), with psi_mo, beta and Dt read from the
obstacle's :class:`~quadavoid_app.session.ObstacleStatePublic`, never recomputed
from positions.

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
  ``/grid`` (metres, in the flight plane), ``/grid_labels/*``, ``/ground``.

Only one thread calls :meth:`SceneView.update`; the gizmo and click callbacks
run in viser's thread pool and only call session commands or record a request.

A click in the scene is resolved here, by geometry: the ray from the camera
through the clicked pixel either meets a boundary sphere or the target (that
object is selected), or it meets the flight plane (the point where a click
places an obstacle or the target, or, when it places nothing, deselects).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from ..core import Obstacle
from ..errors import NotFound, QuadavoidError
from ..session import LiveSession, ObstacleStatePublic, SessionPublic
from .meshes import obstacle_body, section_segments, unit_circle_segments, unit_wedge, vehicle_mesh

__all__ = [
    "CAMERA_PRESETS",
    "LAYERS",
    "camera_pose",
    "handles_shown",
    "ray_plane",
    "min_size_scale",
    "MIN_VEHICLE_PX",
    "ray_sphere",
    "STATE_COLORS",
    "COLLISION_COLOR",
    "TRACKED_TANGENT_COLOR",
    "MODE_COLORS",
    "GHOST_COLOR",
    "SceneView",
    "TrailUpdate",
]

RGB = tuple[int, int, int]

STATE_COLORS: dict[str, RGB] = {
    "unseen": (150, 150, 150),
    "detected": (80, 80, 220),
    "threat": (245, 160, 20),
    "tracked": (225, 45, 60),
    "cleared": (40, 180, 90),
}
"""Colour of an obstacle's boundary sphere, cone and tangent lines by its state. None shares
the hue of a gizmo's handle, a light blue square (hue 209 deg): "detected" is indigo (240 deg),
between the square and the ghost's violet (264 deg)."""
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
    "follow": (170, 60, 200),
}
"""Trail colour by the guidance mode at each sample."""

_BODY_COLOR: RGB = (185, 185, 192)
GHOST_COLOR: RGB = (100, 40, 190)
"""The ghost vehicle (another law) and its trail."""
_GHOST_OPACITY = 0.4
_DETECT_COLOR: RGB = STATE_COLORS["detected"]
_ACTIVE_COLOR: RGB = (245, 160, 20)
_VELOCITY_COLOR: RGB = (30, 30, 30)
_START_COLOR: RGB = (40, 180, 90)
_TARGET_COLOR: RGB = (255, 190, 0)
_BOUNDARY_OPACITY = 0.3
_COLLISION_OPACITY = 0.55
_CONE_OPACITY = 0.3
_SHAPE_OPACITY = 0.45
"""Cylinders and meshes are drawn see-through, so the section circles inside show."""
_DRAG_STALE_S = 2.0
_TRAIL_CHUNK = 200
_TRAIL_MAX_CHUNKS = 40
"""Closed trail chunks kept: beyond, the two oldest merge into one at half the sample density,
so a long session's trail (nodes, points and a new browser's first payload) stays bounded."""
_LINE_PX = 2.5
MIN_VEHICLE_PX = 28.0
"""The vehicle (and the ghost) is drawn at least this many pixels across: true to size when the
camera is close, larger when it is far (in the top-down and frame-all views the true 0.7 m was
a few pixels). It follows the camera that moved last when several browsers watch."""
_SCALE_STEP = 1.05
"""The drawn scale moves in steps of 5 %: not one scale message per frame as the vehicle flies."""
"""Width of tangent lines, ranges and trail on screen in [px]."""
_LINE_LIFT = 0.04
"""Tangent lines are drawn this far above the cones [m]."""
_TARGET_PICK_RADIUS = 0.6
"""A click this close to the target's marker [m] picks the target."""

CAMERA_PRESETS = ("Frame all", "Top-down", "Follow")
"""Camera presets of the View folder: the whole scene from the south, the
whole scene from above (as the paper's figures), the vehicle followed."""
LAYERS = ("cones", "tangent lines", "rings", "trail", "labels")
"""What the layer panel shows or hides."""

Vec3 = tuple[float, float, float]


def ray_sphere(origin: Vec3, direction: Vec3, centre: Vec3, radius: float) -> float | None:
    """Distance along the ray to its first meeting with the sphere, None if it misses."""
    o = np.asarray(origin, float) - np.asarray(centre, float)
    d = np.asarray(direction, float)
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    b = float(o @ d)
    c = float(o @ o) - radius * radius
    disc = b * b - c
    if disc < 0.0:
        return None
    s = -b - math.sqrt(disc)
    if s < 0.0:
        s = -b + math.sqrt(disc)
    return s if s >= 0.0 else None


def min_size_scale(span: float, distance: float, fov: float, image_height: float,
                   px: float = MIN_VEHICLE_PX) -> float:
    """The scale at which an object ``span`` [m] across, ``distance`` [m] from a camera of vertical
    field of view ``fov`` [rad] and ``image_height`` [px], is drawn ``px`` pixels across."""
    if span <= 0.0 or distance <= 0.0 or image_height <= 0.0 or not 0.0 < fov < math.pi:
        return 1.0
    metres_per_px = 2.0 * distance * math.tan(fov / 2.0) / image_height
    return px * metres_per_px / span


def ray_plane(origin: Vec3, direction: Vec3, z: float) -> Vec3 | None:
    """Where the ray meets the horizontal plane at height ``z``, None if it does not."""
    dz = float(direction[2])
    if abs(dz) < 1e-9:
        return None
    s = (z - float(origin[2])) / dz
    if s <= 0.0:
        return None
    return (float(origin[0] + s * direction[0]), float(origin[1] + s * direction[1]), float(z))


def scene_bounds(state: SessionPublic) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners of what a "Frame all" view shows [m]."""
    pts = [np.array(state.start), np.array(state.target), np.array(state.position)]
    for ob in state.obstacles:
        c = np.array(ob.position)
        pts += [c - ob.boundary_radius, c + ob.boundary_radius]
    xyz = np.array(pts)
    return xyz.min(axis=0), xyz.max(axis=0)


def camera_pose(state: SessionPublic, preset: str, fov: float = math.radians(50.0),
                aspect: float = 1.5) -> tuple[Vec3, Vec3]:
    """(camera position, look-at point) of a preset, with room around the scene.

    "Frame all" looks from the south, 55 deg above the flight plane; "Top-down"
    straight down (x to the right, y up the screen); "Follow" from behind and
    above the vehicle, 12 m away.
    """
    if preset == "Follow":
        p = np.array(state.position)
        yaw = state.euler[2]
        back = -12.0 * np.array([math.cos(yaw), math.sin(yaw), 0.0]) * math.cos(math.radians(35.0))
        eye = p + back + (0.0, 0.0, 12.0 * math.sin(math.radians(35.0)))
        return tuple(float(c) for c in eye), tuple(float(c) for c in p)  # type: ignore[return-value]
    if preset == "Top-down":
        forward = np.array([0.0, 1e-3, -1.0])  # a hair south of straight down: +y is up the screen
    else:
        elev = math.radians(55.0)
        forward = np.array([0.0, math.cos(elev), -math.sin(elev)])
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    lo, hi = scene_bounds(state)
    corners = np.array([(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    centre = 0.5 * (lo + hi)
    rel = corners - centre
    x, y, z = rel @ right, rel @ up, rel @ forward
    tan_y = math.tan(0.5 * fov)
    tan_x = tan_y * max(aspect, 0.3)
    # The control panel covers the right 35 % of the page: every corner must show in the left
    # 65 %, with a margin, and the whole height. The camera keeps its direction and moves back
    # (dist) and sideways (a along right, b along up) until that holds: a corner at depth
    # dist + z shows at ndc x (x - a) / ((dist + z) tan_x), which is linear in a.
    (x_lo, x_hi), (y_lo, y_hi) = (-0.9, 0.2), (-0.9, 0.9)

    def offsets(dist: float) -> tuple[float, float] | None:
        depth = dist + z
        if np.any(depth <= 0.5):
            return None
        a_lo, a_hi = np.max(x - x_hi * depth * tan_x), np.min(x - x_lo * depth * tan_x)
        b_lo, b_hi = np.max(y - y_hi * depth * tan_y), np.min(y - y_lo * depth * tan_y)
        if a_lo > a_hi or b_lo > b_hi:
            return None
        return 0.5 * (a_lo + a_hi), 0.5 * (b_lo + b_hi)

    near, far = 0.0, 10.0
    while offsets(far) is None:
        near, far = far, 2.0 * far
    for _ in range(40):  # bisect on the distance: the nearest that fits
        mid = 0.5 * (near + far)
        near, far = (near, mid) if offsets(mid) is not None else (mid, far)
    dist = max(far, 4.0 / tan_y)
    fit = offsets(dist)
    assert fit is not None
    look = centre + fit[0] * right + fit[1] * up
    eye = look - dist * forward
    return tuple(float(c) for c in eye), tuple(float(c) for c in look)  # type: ignore[return-value]


def _yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


def tangent_length(ob: ObstacleStatePublic) -> float:
    """Distance from the vehicle to the tangent points, sqrt(Dt^2 - R^2) in [m] (0 inside)."""
    d, r = ob.distance, ob.boundary_radius
    if not (math.isfinite(d) and d > r):
        return 0.0
    return math.sqrt(d * d - r * r)


def cone_visible(ob: ObstacleStatePublic) -> bool:
    """A cone and its tangent lines are drawn for a detected obstacle the vehicle is outside of."""
    return ob.state != "unseen" and not ob.colliding and tangent_length(ob) > 0.0 and math.isfinite(ob.beta)


def gizmo_scale(boundary_radius: float) -> float:
    """Size of an obstacle's drag gizmo [m]: its handle, a square 0.225 of this wide centred
    0.243 of it from the centre along x and y, then lies on the boundary sphere's upper right."""
    return 2.5 * boundary_radius


TARGET_GIZMO_SCALE = 3.0
"""Size of the target's drag gizmo [m]: its square lies just beside the marker."""
HANDLE_SQUARE_AT = 0.243
"""Centre of a gizmo's handle square along x and along y, in gizmo scales (drei's PivotControls)."""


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

    def __init__(self, scene: viser.SceneApi, ob: ObstacleStatePublic, shape: Obstacle | None = None) -> None:
        name = f"/obstacles/{ob.id}"
        self.id = ob.id
        self.kind = ob.shape
        self._scene = scene
        self._name = name
        self.gizmo = add_gizmo(scene, name, gizmo_scale(ob.boundary_radius), ob.position)
        self.body: viser.IcosphereHandle | viser.MeshHandle = scene.add_icosphere(
            f"{name}/body", radius=ob.radius, color=_BODY_COLOR, subdivisions=3, cast_shadow=False)
        self.boundary = scene.add_icosphere(
            f"{name}/boundary", radius=ob.boundary_radius, color=STATE_COLORS[ob.state],
            subdivisions=3, opacity=_BOUNDARY_OPACITY, side="double", cast_shadow=False,
        )
        self.label = scene.add_label(f"{name}/label", ob.id, position=(0.0, 0.0, ob.boundary_radius + 0.4),
                                     font_screen_scale=0.9)
        self.shape_key: tuple | None = None
        self.drawn_key: tuple | None = None
        """What the obstacle's nodes were last drawn from, while its cone is hidden (see
        :meth:`SceneView._update_obstacles`)."""
        self.top = ob.boundary_radius
        if shape is not None:
            self.set_shape(shape)
        wv, wf = unit_wedge()
        self.cone = scene.add_mesh_simple(
            f"/guidance/cones/{ob.id}", wv, wf, color=STATE_COLORS["detected"], opacity=_CONE_OPACITY,
            side="double", cast_shadow=False, receive_shadow=False, visible=False,
        )

    def set_shape(self, shape: Obstacle) -> None:
        """Draw a cylinder's or mesh's real shape, translucent, in place of the spheres."""
        key = (shape.shape, shape.radius, shape.height, shape.mesh, shape.yaw, shape.scale)
        if key == self.shape_key:
            return
        self.shape_key = key
        body = obstacle_body(shape)
        if body is None:
            return
        vertices, faces = body
        self.body = self._scene.add_mesh_simple(  # same name: replaces the sphere
            f"{self._name}/body", vertices, faces, color=_BODY_COLOR, opacity=_SHAPE_OPACITY,
            side="double", cast_shadow=False, receive_shadow=False)
        self.boundary.visible = False
        self.top = float(vertices[:, 2].max()) if len(vertices) else 0.0

    def remove(self) -> None:
        self.cone.remove()
        self.gizmo.remove()


def add_gizmo(scene: viser.SceneApi, name: str, scale: float,
              position: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> viser.TransformControlsHandle:
    """A drag gizmo whose one handle, shown while selected, is the square that moves it in the
    flight plane.

    All a move in the plane needs. The axis arrows stay off: their red and green are the hues
    of the "tracked" and "cleared" states (viser has no option for a gizmo's colours).
    """
    return scene.add_transform_controls(
        name, scale=scale, active_axes=(True, True, False), disable_rotations=True,
        disable_axes=True, disable_sliders=True, depth_test=False, line_width=3.0, position=position)


def show_handles(gizmo: viser.TransformControlsHandle, shown: bool) -> None:
    """Show or hide a gizmo's handle (its children stay drawn)."""
    if gizmo.disable_sliders == shown:
        gizmo.disable_sliders = not shown


def handles_shown(gizmo: viser.TransformControlsHandle) -> bool:
    """Is the gizmo's handle drawn (its object selected)?"""
    return not gizmo.disable_sliders


class _Trail:
    """The flown trail as immutable chunks of segments plus one open chunk and a head.

    A closed chunk is never resent; the open one holds fewer than
    ``_TRAIL_CHUNK`` segments; the head joins the last logged sample to the
    vehicle's current position every frame. At most ``_TRAIL_MAX_CHUNKS``
    closed chunks are kept: the two oldest are then merged into one of every
    other sample, so the oldest part of a long flight is drawn coarser. A
    removed chunk's node name is used again by a later chunk: viser keeps the
    removal of each name for the browsers that connect later until that name
    is added again, so with a new name for every chunk those removals piled up
    (1800 a simulated hour at 50 samples a second, in the live process's
    memory and in every new browser's first payload).

    Args:
        scene: The scene the nodes go in.
        root: The parent node of the trail's nodes.
        color: One colour for the whole trail; None: by the guidance mode at each sample.
    """

    def __init__(self, scene: viser.SceneApi, root: str = "/trail", color: RGB | None = None) -> None:
        self._scene = scene
        self._root = root
        self._color = color
        self._closed: list[viser.LineSegmentsHandle] = []
        self._closed_data: list[tuple[np.ndarray, np.ndarray]] = []
        self._xyz = np.zeros((0, 3))
        self._colors = np.zeros((0, 3), dtype=np.uint8)
        self._open: viser.LineSegmentsHandle | None = None
        self._head = scene.add_line_segments(f"{root}/head", np.zeros((1, 2, 3)),
                                             color or MODE_COLORS["cruise"], thickness=3.0,
                                             thickness_units="screen", visible=False)
        self._n_chunks = 0
        self._free_names: list[str] = []
        """Names of removed chunks, for the next ones."""
        self.n_samples = 0

    def _remove(self, handle: viser.LineSegmentsHandle) -> None:
        handle.remove()
        self._free_names.append(handle.name)

    def clear(self) -> None:
        for h in self._closed:
            self._remove(h)
        self._closed.clear()
        self._closed_data.clear()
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
        colors = np.array([self._mode_color(m) for m in update.modes], dtype=np.uint8).reshape(-1, 3)
        self._xyz = np.concatenate([self._xyz, update.xyz])
        self._colors = np.concatenate([self._colors, colors])
        self.n_samples += len(update.xyz)
        while len(self._xyz) > _TRAIL_CHUNK:
            self._close_chunk(self._xyz[:_TRAIL_CHUNK + 1], self._colors[:_TRAIL_CHUNK + 1])
            self._xyz = self._xyz[_TRAIL_CHUNK:]
            self._colors = self._colors[_TRAIL_CHUNK:]
        while len(self._closed) > _TRAIL_MAX_CHUNKS:
            (xa, ca), (xb, cb) = self._closed_data[0], self._closed_data[1]
            for h in self._closed[:2]:
                self._remove(h)
            del self._closed[:2], self._closed_data[:2]
            xyz, colors = np.concatenate([xa, xb[1:]]), np.concatenate([ca, cb[1:]])
            keep = np.unique(np.r_[np.arange(0, len(xyz), 2), len(xyz) - 1])  # both ends stay joined
            self._close_chunk(xyz[keep], colors[keep], oldest=True)
        if len(self._xyz) >= 2:
            pts, cols = self._segments(self._xyz, self._colors)
            if self._open is None:
                self._open = self._scene.add_line_segments(f"{self._root}/open", pts, cols, thickness=3.0,
                                                           thickness_units="screen")
            else:
                self._open.points = pts
                self._open.colors = cols
                self._open.visible = True
        elif self._open is not None:
            self._open.visible = False

    def _close_chunk(self, xyz: np.ndarray, colors: np.ndarray, *, oldest: bool = False) -> None:
        pts, cols = self._segments(xyz, colors)
        if self._free_names:
            name = self._free_names.pop()
        else:
            self._n_chunks += 1
            name = f"{self._root}/chunk{self._n_chunks}"
        handle = self._scene.add_line_segments(name, pts, cols, thickness=3.0, thickness_units="screen")
        at = 0 if oldest else len(self._closed)
        self._closed.insert(at, handle)
        self._closed_data.insert(at, (xyz.copy(), colors.copy()))

    @property
    def n_points(self) -> int:
        """Points held by the closed and open chunks."""
        return sum(len(x) for x, _ in self._closed_data) + len(self._xyz)

    @property
    def head_shown(self) -> bool:
        """Is the line from the last logged sample to the vehicle drawn?"""
        return bool(self._head.visible)

    def set_head(self, position: np.ndarray, mode: str, *, shown: bool = True) -> None:
        """Join the last logged sample to the vehicle at ``position`` (not ``shown`` while the
        timeline shows a past time: the vehicle is then behind the trail's end)."""
        if self.n_samples == 0 or not shown:
            self._head.visible = False
            return
        self._head.points = np.stack([self._xyz[-1], position])[None]
        self._head.colors = np.array(self._mode_color(mode), dtype=np.uint8)
        self._head.visible = True

    def _mode_color(self, mode: str) -> RGB:
        return self._color or MODE_COLORS.get(mode, MODE_COLORS["cruise"])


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
        self._follow: set[int] = set()
        """Clients whose camera follows the vehicle."""
        self._framed: tuple[np.ndarray, np.ndarray] | None = None
        """The box the cameras were last framed on."""
        self._scene = server.scene
        self._drag_lock = threading.Lock()
        self._dragging: dict[str, float] = {}
        """Gizmo name -> monotonic time of its last drag event, while a user drags it."""
        self._drag_group: dict[str, str] = {}
        self._drag_count = 0
        self._hold: dict[str, int] = {}
        """Gizmo name -> session version that must be drawn before the server moves it again."""
        self.obstacles: dict[str, _ObstacleNodes] = {}
        self._obstacle_ids: tuple[str, ...] | None = None
        self._layout_key: tuple | None = None
        self._ranges: tuple[float, float] | None = None
        self._sections_key: tuple | None = None
        """What the section circles were last drawn from (see :meth:`_update_sections`)."""
        self._layers_shown: tuple | None = None
        """The layers last applied to the nodes; None after nodes were built."""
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
        self.sections = s.add_line_segments("/guidance/sections", np.zeros((1, 2, 3)), (0, 0, 0),
                                            thickness=2 * _LINE_PX, thickness_units="screen", visible=False)
        self.tracked_tangent = s.add_line_segments("/guidance/tracked", np.zeros((1, 2, 3)),
                                                   TRACKED_TANGENT_COLOR, thickness=3 * _LINE_PX,
                                                   thickness_units="screen", visible=False)
        self.start = s.add_icosphere("/start", radius=0.3, color=_START_COLOR, cast_shadow=False)
        self.start_label = s.add_label("/start/label", "S start", position=(0.0, 0.0, 0.7))
        self.target = add_gizmo(s, "/target", TARGET_GIZMO_SCALE)
        self.target_marker = s.add_icosphere("/target/marker", radius=0.3, color=_TARGET_COLOR,
                                             cast_shadow=False)
        self.target_label = s.add_label("/target/label", "T target", position=(0.0, 0.0, 0.7))
        self.target.on_update(self._on_target_drag)
        s.on_click()(self.on_scene_click)
        self.trail_frame = s.add_frame("/trail", show_axes=False)
        self.cones_frame = s.add_frame("/guidance/cones", show_axes=False)
        self.trail = _Trail(s)
        # the ghost: the same mesh in one translucent colour, hidden until a ghost flies
        ghost_mesh = vehicle_mesh(scenario.vehicle.arm_length, scenario.vehicle.radius)
        self.ghost = s.add_mesh_simple(
            "/ghost", np.asarray(ghost_mesh.vertices, dtype=np.float32),
            np.asarray(ghost_mesh.faces, dtype=np.uint32), color=GHOST_COLOR, opacity=_GHOST_OPACITY,
            cast_shadow=False, receive_shadow=False, visible=False)
        self.ghost_label = s.add_label("/ghost/label", "ghost", position=(0.0, 0.0, 0.8),
                                       font_screen_scale=0.8)
        self.vehicle_law = s.add_label("/vehicle_plane/law", "", position=(0.0, 0.0, 0.8),
                                       font_screen_scale=0.8, visible=False)
        self.ghost_trail_frame = s.add_frame("/ghost_trail", show_axes=False)
        self.ghost_trail = _Trail(s, "/ghost_trail", GHOST_COLOR)
        self._grids: list[viser.GridHandle] = []
        self._grid_labels: list[viser.LabelHandle] = []
        self.vehicle_scale = 1.0
        """The vehicle is drawn this many times its size (only the mesh: ranges and spheres stay true),
        or larger when that would be under :data:`MIN_VEHICLE_PX` on screen."""
        self._vehicle_span = 2.0 * max(scenario.vehicle.radius, scenario.vehicle.arm_length)
        self.arrival_ring = s.add_line_segments("/vehicle_plane/arrival", unit_circle_segments(),
                                                MODE_COLORS["arrived"], thickness=3.0,
                                                thickness_units="screen", visible=False)
        self.arrival_label = s.add_label("/vehicle_plane/arrival/label", "arrived", position=(0.0, 0.0, 1.2),
                                         font_screen_scale=1.2, visible=False)

    def drawn_scale(self, position: np.ndarray) -> float:
        """The vehicle's drawn scale: the slider's, or what keeps it :data:`MIN_VEHICLE_PX` across
        on the screen of the camera that moved last, whichever is larger."""
        scale = float(self.vehicle_scale)
        clients = list(self._server.get_clients().values())
        if not clients:
            return scale
        cam = max(clients, key=lambda c: c.camera.update_timestamp).camera
        try:
            distance = float(np.linalg.norm(np.asarray(cam.position, dtype=float) - position))
            needed = min_size_scale(self._vehicle_span, distance, float(cam.fov), float(cam.image_height))
        except Exception:  # a camera not reported yet
            return scale
        if needed <= scale:
            return scale
        return float(_SCALE_STEP ** math.ceil(math.log(needed) / math.log(_SCALE_STEP)))

    def _build_layout(self, state: SessionPublic) -> None:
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

        eye, look = camera_pose(state, "Frame all")
        self._server.initial_camera.look_at = look
        self._server.initial_camera.position = eye
        self._server.initial_camera.up = (0.0, 0.0, 1.0)
        self.frame_clients(state)  # a loaded scenario is framed in every open browser
        self.start.position = state.start
        self._layers_shown = None  # new grid labels

    def _rebuild_obstacles(self, state: SessionPublic) -> None:
        # Only the obstacles that came or went (or changed kind): rebuilding every node at each
        # added obstacle sent all their meshes again and held the viewer for seconds when a
        # script added a dozen.
        kept = {ob.id: self.obstacles[ob.id] for ob in state.obstacles
                if ob.id in self.obstacles and self.obstacles[ob.id].kind == ob.shape}
        for oid, nodes in self.obstacles.items():
            if kept.get(oid) is not nodes:
                nodes.remove()
        self.obstacles = {}
        for ob in state.obstacles:
            keep = kept.get(ob.id)
            if keep is None:
                keep = _ObstacleNodes(self._scene, ob, self._shape(ob.id))
                keep.gizmo.on_update(self._make_obstacle_drag(ob.id))
            self.obstacles[ob.id] = keep
        self._obstacle_ids = tuple(o.id for o in state.obstacles)
        self._layers_shown = None  # new labels: apply the layers to them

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
              apply: Callable[[float, float, str], SessionPublic]) -> None:
        """One drag event of a gizmo: send its (x, y) to the session, keep the height.

        The moves of one drag are one undo step (one edit group)."""
        name = event.target.name
        self._mark_drag(name, event.phase)
        if event.phase == "start":
            with self._drag_lock:
                self._drag_count += 1
                self._drag_group[name] = f"drag:{name}:{self._drag_count}"
            return
        with self._drag_lock:
            group = self._drag_group.get(name, f"drag:{name}")
        x, y = (float(c) for c in event.target.position[:2])
        version = self._session.state().version
        try:
            version = apply(x, y, group).version
        except QuadavoidError as exc:
            # Said on the status line at every refused move, to the dragging browser once at the end.
            self._on_error(f"⚠ {exc}", event.client if event.phase == "end" else None)
        if event.phase == "end":
            self._end_drag(name, version)

    def _make_obstacle_drag(self, obstacle_id: str) -> Callable[[viser.TransformControlsEvent], None]:
        def apply(x: float, y: float, group: str) -> SessionPublic:
            try:
                z = self._session.scenario.obstacle(obstacle_id).position[2]
            except KeyError:
                raise NotFound("obstacle", obstacle_id) from None  # removed while being dragged
            return self._session.set_obstacle(obstacle_id, position=(x, y, z), group=group)

        def on_drag(event: viser.TransformControlsEvent) -> None:
            self._drag(event, apply)

        return on_drag

    def _on_target_drag(self, event: viser.TransformControlsEvent) -> None:
        def apply(x: float, y: float, group: str) -> SessionPublic:
            return self._session.set_target((x, y, self._session.scenario.target[2]), group=group)

        self._drag(event, apply)

    def _place_gizmo(self, gizmo: viser.TransformControlsHandle, position: tuple[float, float, float],
                     version: int) -> None:
        name = gizmo.name
        if self.is_dragging(name) or self._held(name, version):
            return
        # three floats compared here: np.allclose took 50-70 us, for every obstacle at every frame
        if any(abs(float(now) - want) > 1e-9 for now, want in zip(gizmo.position, position, strict=True)):
            gizmo.position = position

    # --- clicks and cameras (viser's thread pool) -------------------------------------

    def pick(self, origin: Vec3, direction: Vec3) -> str | None:
        """The object a ray from the camera meets first: an obstacle id, "target", or None."""
        st = self._session.state()
        best: tuple[float, str] | None = None
        for ob in st.obstacles:
            s = ray_sphere(origin, direction, ob.position, ob.boundary_radius)
            if s is not None and (best is None or s < best[0]):
                best = (s, ob.id)
        s = ray_sphere(origin, direction, st.target, _TARGET_PICK_RADIUS)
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
                else:
                    sc = self._session.scenario
                    radius = min(max(1.0, sc.controller.radius_min), sc.controller.radius_max)
                    ob = self._session.add_obstacle(point, radius)
                    self._on_select(ob.id)
                return
            self._on_select(self.pick(origin, direction))
        except QuadavoidError as exc:
            self._on_error(f"⚠ {exc}", event.client)

    def _clients(self, client: viser.ClientHandle | None) -> list[viser.ClientHandle]:
        if client is not None:
            return [client]
        return list(self._server.get_clients().values())

    def set_camera(self, preset: str, client: viser.ClientHandle | None = None,
                   state: SessionPublic | None = None) -> None:
        """Put the camera of ``client`` (of every browser when None) at a preset."""
        if preset not in CAMERA_PRESETS:
            raise ValueError(preset)
        state = state or self._session.state()
        for c in self._clients(client):
            if preset == "Follow":
                self._follow.add(c.client_id)
            else:
                self._follow.discard(c.client_id)
            cam = c.camera
            aspect = cam.image_width / cam.image_height if cam.image_height else 1.5
            eye, look = camera_pose(state, preset, fov=cam.fov or math.radians(50.0), aspect=aspect)
            with c.atomic():  # position first: setting it drags the look-at point along
                cam.up_direction = (0.0, 0.0, 1.0)
                cam.position = eye
                cam.look_at = look
        if preset != "Follow":
            self._framed = scene_bounds(state)

    def frame_clients(self, state: SessionPublic) -> None:
        """Frame the whole scene in every browser (a scenario was loaded)."""
        self._framed = scene_bounds(state)
        for c in self._clients(None):
            if c.client_id not in self._follow:
                self.set_camera("Frame all", c, state)

    def forget_client(self, client_id: int) -> None:
        self._follow.discard(client_id)

    def _follow_vehicle(self, state: SessionPublic) -> None:
        if not self._follow:
            return
        clients = self._server.get_clients()
        for cid in list(self._follow):
            c = clients.get(cid)
            if c is None:
                self._follow.discard(cid)
                continue
            eye, look = camera_pose(state, "Follow")
            if not np.allclose(c.camera.look_at, look, atol=0.01):
                with c.atomic():
                    c.camera.position = eye
                    c.camera.look_at = look

    def _keep_in_view(self, state: SessionPublic) -> None:
        """Re-frame every browser when an obstacle or the target is placed outside the framed box."""
        if self._framed is None:
            return
        lo, hi = self._framed
        pts = [np.array(state.target)] + [np.array(o.position) for o in state.obstacles]
        outside = any(np.any(p[:2] < lo[:2] - 1e-6) or np.any(p[:2] > hi[:2] + 1e-6) for p in pts)
        if outside:
            self.frame_clients(state)

    # --- per frame ----------------------------------------------------------------

    def update(self, state: SessionPublic, trail: TrailUpdate | None = None,
               ghost_trail: TrailUpdate | None = None) -> None:
        """Bring every node in line with ``state`` (call from one thread, inside ``server.atomic()``).

        Args:
            state: What to show.
            trail: The vehicle's samples not drawn yet, if any.
            ghost_trail: The ghost's, if any.
        """
        layout_key = (state.scenario, state.start)
        if layout_key != self._layout_key:
            self._build_layout(state)
            self._layout_key = layout_key
        if tuple(o.id for o in state.obstacles) != self._obstacle_ids:
            added = self._obstacle_ids is not None and bool(set(o.id for o in state.obstacles)
                                                            - set(self._obstacle_ids))
            self._rebuild_obstacles(state)
            if added:
                self._keep_in_view(state)
        self._show_selection()
        self._show_layers()
        self._follow_vehicle(state)

        p = np.array(state.position, dtype=float)
        self.vehicle.position = p
        self.vehicle.wxyz = state.quat_wxyz
        drawn = self.drawn_scale(p)
        self.vehicle.scale = drawn
        self.vehicle_plane.position = p
        # at arrival a ring and a label that stay the same size on screen: the vehicle, at rest on
        # the target, was hard to find in a view of the whole scene
        arrived = state.outcome == "arrived" and state.cursor is None
        if arrived:
            self.arrival_ring.points = (unit_circle_segments() * max(1.0, 1.5 * drawn * self._vehicle_span)
                                        ).astype(np.float32)
            self.arrival_label.text = f"arrived, t = {state.end_t or state.t:.1f} s"
        self.arrival_ring.visible = arrived
        self.arrival_label.visible = arrived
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

        if trail is not None:
            self.trail.extend(trail)
        self.trail.set_head(p, state.mode, shown=state.cursor is None)
        self._update_ghost(state, ghost_trail)

    def _update_ghost(self, state: SessionPublic, trail: TrailUpdate | None) -> None:
        """The ghost (another law in the same scene): translucent, with its own trail; and
        the vehicle's law over the vehicle, so that a user tells the two apart."""
        g = state.ghost
        if g is None:
            if self.ghost.visible or self.ghost_trail.n_samples:
                self.ghost.visible = False
                self.ghost_trail.clear()
            self.vehicle_law.visible = False
            return
        self.ghost.position = g.position
        self.ghost.wxyz = g.quat_wxyz
        self.ghost.scale = self.drawn_scale(np.array(g.position, dtype=float))
        self.ghost.visible = True
        self.ghost_label.text = f"ghost · {g.law}" + (f" ({g.outcome})" if g.outcome else "")
        self.vehicle_law.text = state.law + (f" ({state.outcome})" if state.outcome else "")
        self.vehicle_law.visible = self.layers["labels"]
        if trail is not None:
            self.ghost_trail.extend(trail)
        self.ghost_trail.set_head(np.array(g.position, dtype=float), g.mode)

    def _shape(self, obstacle_id: str) -> Obstacle | None:
        """The scenario's obstacle (its shape), None if it is gone meanwhile."""
        try:
            return self._session.scenario.obstacle(obstacle_id)
        except KeyError:
            return None

    def _update_sections(self, state: SessionPublic, p: np.ndarray) -> None:
        """The section circles in use this instant, in the plane of the vehicle.

        Drawn again only when a circle or the plane moved by half a millimetre or more: the
        vehicle's height and the circles change a little at every frame, and sending every
        circle again each time (a thousand segments with the load's obstacles) took the
        viewer's thread about a third of a frame and a stream of bytes to every browser."""
        z = float(p[2])
        key = (round(z, 3), tuple((ob.colliding, ob.state, tuple(round(v, 3) for c in ob.sections for v in c))
                                  for ob in state.obstacles))
        if key == self._sections_key:
            return
        self._sections_key = key
        segments: list[np.ndarray] = []
        colors: list[RGB] = []
        for ob in state.obstacles:
            seg = section_segments(list(ob.sections), z)
            segments.append(seg)
            colors += [COLLISION_COLOR if ob.colliding else STATE_COLORS[ob.state]] * len(seg)
        points = np.concatenate(segments) if segments else np.zeros((0, 2, 3))
        if len(points):
            self.sections.points = points.astype(np.float32)
            self.sections.colors = np.repeat(np.array(colors, dtype=np.uint8)[:, None, :], 2, axis=1)
        self.sections.visible = bool(len(points))

    def _show_selection(self) -> None:
        show_handles(self.target, self.selected == "target")
        for oid, nodes in self.obstacles.items():
            show_handles(nodes.gizmo, self.selected == oid)

    def _show_layers(self) -> None:
        # set again only after a change: a few dozen labels each frame took a millisecond
        key = tuple(self.layers.items())
        if key == self._layers_shown:
            return
        self._layers_shown = key
        on = self.layers
        self.cones_frame.visible = on["cones"]
        self.trail_frame.visible = on["trail"]
        self.ghost_trail_frame.visible = on["trail"]
        self.detect_ring.visible = on["rings"]
        self.active_ring.visible = on["rings"]
        labels = [self.start_label, self.target_label, self.ghost_label, *self._grid_labels,
                  *(n.label for n in self.obstacles.values())]
        for h in labels:
            h.visible = on["labels"]

    def _update_obstacles(self, state: SessionPublic, p: np.ndarray) -> None:
        segments: list[np.ndarray] = []
        colors: list[RGB] = []
        tracked_segment: np.ndarray | None = None
        colliding: list[str] = []
        self._update_sections(state, p)
        for ob in state.obstacles:
            nodes = self.obstacles[ob.id]
            self._place_gizmo(nodes.gizmo, ob.position, state.version)
            # Most obstacles are far and unseen: a sphere whose cone is hidden looks the same until
            # it moves, is resized or changes state, so its nodes are left as they are (a frame
            # with a few dozen of them took 3 ms of the GIL, mostly here)
            drawn_key = (ob.position, ob.radius, ob.boundary_radius, ob.state)
            plain = ob.shape == "sphere" and not ob.colliding and not cone_visible(ob)
            if plain and nodes.drawn_key == drawn_key:
                continue
            nodes.drawn_key = drawn_key if plain else None
            nodes.gizmo.scale = gizmo_scale(ob.boundary_radius)
            if ob.shape == "sphere" and isinstance(nodes.body, viser.IcosphereHandle):
                nodes.body.radius = ob.radius
                nodes.boundary.radius = ob.boundary_radius
                nodes.label.position = (0.0, 0.0, ob.boundary_radius + 0.4)
            else:
                shape = self._shape(ob.id)
                if shape is not None:
                    nodes.set_shape(shape)
                nodes.label.position = (0.0, 0.0, nodes.top + 0.4)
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
                # a hair above the cone's plane, so that the translucent cone does not wash
                # the line's colour out
                seg = np.stack([p, end]) + (0.0, 0.0, _LINE_LIFT)
                if state.tracked == ob.id and state.side == side:
                    tracked_segment = seg
                segments.append(seg)
                colors.append(color)
        if segments and self.layers["tangent lines"]:
            self.tangents.points = np.array(segments)
            self.tangents.colors = np.repeat(np.array(colors, dtype=np.uint8)[:, None, :], 2, axis=1)
            self.tangents.visible = True
        else:
            self.tangents.visible = False
        if tracked_segment is not None and self.layers["tangent lines"]:
            self.tracked_tangent.points = tracked_segment[None]
            self.tracked_tangent.visible = True
        else:
            self.tracked_tangent.visible = False
        if colliding:
            self.collision_label.text = "COLLISION " + ", ".join(colliding)
        self.collision_label.visible = bool(colliding)
