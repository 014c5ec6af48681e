"""The vehicles drawn: the flown vehicle with its ranges, velocity, arrival ring and trail, and
the ghost (a second vehicle flying another law through the same scene)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

from ..core import VehicleParams
from ..session import SessionPublic
from .meshes import unit_circle_segments, vehicle_mesh
from .palette import ACTIVE_COLOR, DETECT_COLOR, GHOST_COLOR, GHOST_OPACITY, MODE_COLORS, VELOCITY_COLOR
from .trail import Trail, TrailUpdate


class VehicleLayer:
    """``/vehicle`` (the quadcopter mesh, at the vehicle's position and attitude), ``/vehicle_plane``
    (ranges, velocity vector, arrival ring, following the vehicle without its tilt) and ``/trail``.

    Args:
        scene: The scene the nodes go in.
        vehicle: The vehicle's parameters (its arms and radius shape the mesh).
    """

    def __init__(self, scene: viser.SceneApi, vehicle: VehicleParams) -> None:
        s = scene
        # No shadows: cast on the ground 10 m below they read as more obstacles.
        self.vehicle = s.add_mesh_trimesh(
            "/vehicle", vehicle_mesh(vehicle.arm_length, vehicle.radius), cast_shadow=False)
        self.vehicle_plane = s.add_frame("/vehicle_plane", show_axes=False)
        self.detect_ring = s.add_line_segments("/vehicle_plane/detect", unit_circle_segments(), DETECT_COLOR,
                                               thickness=1.5, thickness_units="screen")
        self.active_ring = s.add_line_segments("/vehicle_plane/active", unit_circle_segments(), ACTIVE_COLOR,
                                               thickness=1.5, thickness_units="screen")
        self.velocity = s.add_arrows("/vehicle_plane/velocity", np.array([[[0, 0, 0], [1, 0, 0]]], float),
                                     VELOCITY_COLOR, shaft_radius=0.06, head_radius=0.18, head_length=0.35)
        self.arrival_ring = s.add_line_segments("/vehicle_plane/arrival", unit_circle_segments(),
                                                MODE_COLORS["arrived"], thickness=3.0,
                                                thickness_units="screen", visible=False)
        self.arrival_label = s.add_label("/vehicle_plane/arrival/label", "arrived", position=(0.0, 0.0, 1.2),
                                         font_screen_scale=1.2, visible=False)
        self.trail_frame = s.add_frame("/trail", show_axes=False)
        self.trail = Trail(s)
        self.span = 2.0 * max(vehicle.radius, vehicle.arm_length)
        """The vehicle's size across [m]."""
        self._ranges: tuple[float, float] | None = None

    def update(self, state: SessionPublic, p: np.ndarray, drawn: float) -> None:
        """Bring the vehicle's nodes in line with ``state``, the vehicle at ``p`` [m] drawn ``drawn``
        times its size."""
        self.vehicle.position = p
        self.vehicle.wxyz = state.quat_wxyz
        self.vehicle.scale = drawn
        self.vehicle_plane.position = p
        # at arrival a ring and a label that stay the same size on screen: the vehicle, at rest on
        # the target, was hard to find in a view of the whole scene
        arrived = state.outcome == "arrived" and state.cursor is None
        if arrived:
            self.arrival_ring.points = (unit_circle_segments() * max(1.0, 1.5 * drawn * self.span)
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

    def update_trail(self, state: SessionPublic, p: np.ndarray, trail: TrailUpdate | None) -> None:
        """Draw the trail's new samples ``trail``, if any, and its head to the vehicle at ``p``."""
        if trail is not None:
            self.trail.extend(trail)
        self.trail.set_head(p, state.mode, shown=state.cursor is None)

    def show_layers(self, on: dict[str, bool]) -> None:
        """Show or hide the trail and the ranges."""
        self.trail_frame.visible = on["trail"]
        self.detect_ring.visible = on["rings"]
        self.active_ring.visible = on["rings"]


class GhostLayer:
    """``/ghost`` (the second vehicle flying another law, translucent, with its ``label``) and its
    trail ``/ghost_trail/*``, while a ghost flies; ``/vehicle_plane/law`` then names the vehicle's law.

    Args:
        scene: The scene the nodes go in.
        vehicle: The vehicle's parameters (the ghost has the same mesh).
    """

    def __init__(self, scene: viser.SceneApi, vehicle: VehicleParams) -> None:
        s = scene
        # the same mesh in one translucent colour, hidden until a ghost flies
        ghost_mesh = vehicle_mesh(vehicle.arm_length, vehicle.radius)
        self.ghost = s.add_mesh_simple(
            "/ghost", np.asarray(ghost_mesh.vertices, dtype=np.float32),
            np.asarray(ghost_mesh.faces, dtype=np.uint32), color=GHOST_COLOR, opacity=GHOST_OPACITY,
            cast_shadow=False, receive_shadow=False, visible=False)
        self.ghost_label = s.add_label("/ghost/label", "ghost", position=(0.0, 0.0, 0.8),
                                       font_screen_scale=0.8)
        self.vehicle_law = s.add_label("/vehicle_plane/law", "", position=(0.0, 0.0, 0.8),
                                       font_screen_scale=0.8, visible=False)
        self.ghost_trail_frame = s.add_frame("/ghost_trail", show_axes=False)
        self.ghost_trail = Trail(s, "/ghost_trail", GHOST_COLOR)

    def update(self, state: SessionPublic, trail: TrailUpdate | None,
               drawn_scale: Callable[[np.ndarray], float], labels: bool) -> None:
        """The ghost (another law in the same scene): translucent, with its own trail; and
        the vehicle's law over the vehicle, so that a user tells the two apart.

        Args:
            state: What to show.
            trail: The ghost's samples not drawn yet, if any.
            drawn_scale: The drawn scale of a vehicle at a position [m].
            labels: Is the "labels" layer shown?
        """
        g = state.ghost
        if g is None:
            if self.ghost.visible or self.ghost_trail.n_samples:
                self.ghost.visible = False
                self.ghost_trail.clear()
            self.vehicle_law.visible = False
            return
        self.ghost.position = g.position
        self.ghost.wxyz = g.quat_wxyz
        self.ghost.scale = drawn_scale(np.array(g.position, dtype=float))
        self.ghost.visible = True
        self.ghost_label.text = f"ghost · {g.law}" + (f" ({g.outcome})" if g.outcome else "")
        self.vehicle_law.text = state.law + (f" ({state.outcome})" if state.outcome else "")
        self.vehicle_law.visible = labels
        if trail is not None:
            self.ghost_trail.extend(trail)
        self.ghost_trail.set_head(np.array(g.position, dtype=float), g.mode)
