"""Where the cameras look: presets fitted to the scene, a vehicle followed, a size kept on screen.

Also the rays of a click (from the camera through the clicked pixel) met with
a sphere or the flight plane.
"""

from __future__ import annotations

import math

import numpy as np
import viser

from ..session import LiveSession, SessionPublic

Vec3 = tuple[float, float, float]

MIN_VEHICLE_PX = 28.0
"""The vehicle (and the ghost) is drawn at least this many pixels across: true to size when the
camera is close, larger when it is far (in the top-down and frame-all views the true 0.7 m was
a few pixels). It follows the camera that moved last when several browsers watch."""
_SCALE_STEP = 1.05
"""The drawn scale moves in steps of 5 %: not one scale message per frame as the vehicle flies."""

CAMERA_PRESETS = ("Frame all", "Top-down", "Follow")
"""Camera presets of the View folder: the whole scene from the south, the
whole scene from above (as the paper's figures), the vehicle followed."""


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
    for v in state.vehicles:
        pts += [np.array(v.start), np.array(v.target)]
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


class Cameras:
    """The cameras of the browsers watching one viser server: presets, following, re-framing.

    Args:
        server: The viser server whose browsers' cameras are moved.
        session: The session whose state a preset is fitted to when none is given.
    """

    def __init__(self, server: viser.ViserServer, session: LiveSession) -> None:
        self._server = server
        self._session = session
        self.following: set[int] = set()
        """Clients whose camera follows the vehicle."""
        self.framed: tuple[np.ndarray, np.ndarray] | None = None
        """The box the cameras were last framed on."""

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
                self.following.add(c.client_id)
            else:
                self.following.discard(c.client_id)
            cam = c.camera
            aspect = cam.image_width / cam.image_height if cam.image_height else 1.5
            eye, look = camera_pose(state, preset, fov=cam.fov or math.radians(50.0), aspect=aspect)
            with c.atomic():  # position first: setting it drags the look-at point along
                cam.up_direction = (0.0, 0.0, 1.0)
                cam.position = eye
                cam.look_at = look
        if preset != "Follow":
            self.framed = scene_bounds(state)

    def frame_clients(self, state: SessionPublic) -> None:
        """Frame the whole scene in every browser (a scenario was loaded)."""
        self.framed = scene_bounds(state)
        for c in self._clients(None):
            if c.client_id not in self.following:
                self.set_camera("Frame all", c, state)

    def forget_client(self, client_id: int) -> None:
        self.following.discard(client_id)

    def follow_vehicle(self, state: SessionPublic) -> None:
        if not self.following:
            return
        clients = self._server.get_clients()
        for cid in list(self.following):
            c = clients.get(cid)
            if c is None:
                self.following.discard(cid)
                continue
            eye, look = camera_pose(state, "Follow")
            if not np.allclose(c.camera.look_at, look, atol=0.01):
                with c.atomic():
                    c.camera.position = eye
                    c.camera.look_at = look

    def keep_in_view(self, state: SessionPublic) -> None:
        """Re-frame every browser when an obstacle or the target is placed outside the framed box."""
        if self.framed is None:
            return
        lo, hi = self.framed
        pts = [np.array(state.target)] + [np.array(o.position) for o in state.obstacles]
        outside = any(np.any(p[:2] < lo[:2] - 1e-6) or np.any(p[:2] > hi[:2] + 1e-6) for p in pts)
        if outside:
            self.frame_clients(state)

    def drawn_scale(self, position: np.ndarray, scale: float, span: float) -> float:
        """A vehicle's drawn scale: ``scale`` (the slider's), or what keeps its ``span`` [m]
        :data:`MIN_VEHICLE_PX` across on the screen of the camera that moved last, whichever is
        larger."""
        scale = float(scale)
        clients = list(self._server.get_clients().values())
        if not clients:
            return scale
        cam = max(clients, key=lambda c: c.camera.update_timestamp).camera
        try:
            distance = float(np.linalg.norm(np.asarray(cam.position, dtype=float) - position))
            needed = min_size_scale(span, distance, float(cam.fov), float(cam.image_height))
        except Exception:  # a camera not reported yet
            return scale
        if needed <= scale:
            return scale
        return float(_SCALE_STEP ** math.ceil(math.log(needed) / math.log(_SCALE_STEP)))
