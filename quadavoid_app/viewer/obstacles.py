"""The obstacles and what the guidance sees of them: bodies, boundary spheres, labels, the
collision cones and tangent lines (eqs. 4-10), the sections at the vehicle's altitude.

A collision cone is the triangle from the vehicle to the two tangent points
at bearings psi_mo +/- beta and distance sqrt(Dt^2 - R^2), with psi_mo, beta
and Dt read from the obstacle's
:class:`~quadavoid_app.session.ObstacleStatePublic`, never recomputed from
positions.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import viser

from ..core import Obstacle
from ..session import ObstacleStatePublic, SessionPublic
from .gizmos import Drags, add_gizmo, gizmo_scale, show_handles
from .meshes import obstacle_body, section_segments, unit_wedge
from .palette import (
    BODY_COLOR,
    BOUNDARY_OPACITY,
    COLLISION_COLOR,
    COLLISION_OPACITY,
    CONE_OPACITY,
    LINE_LIFT,
    LINE_PX,
    RGB,
    SHAPE_OPACITY,
    STATE_COLORS,
    TRACKED_TANGENT_COLOR,
)


def yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (w, x, y, z) of a turn by ``yaw`` [rad] about z."""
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


class ObstacleNodes:
    """The handles of one obstacle."""

    def __init__(self, scene: viser.SceneApi, ob: ObstacleStatePublic, shape: Obstacle | None = None) -> None:
        name = f"/obstacles/{ob.id}"
        self.id = ob.id
        self.kind = ob.shape
        self._scene = scene
        self._name = name
        self.gizmo = add_gizmo(scene, name, gizmo_scale(ob.boundary_radius), ob.position)
        self.body: viser.IcosphereHandle | viser.MeshHandle = scene.add_icosphere(
            f"{name}/body", radius=ob.radius, color=BODY_COLOR, subdivisions=3, cast_shadow=False)
        self.boundary = scene.add_icosphere(
            f"{name}/boundary", radius=ob.boundary_radius, color=STATE_COLORS[ob.state],
            subdivisions=3, opacity=BOUNDARY_OPACITY, side="double", cast_shadow=False,
        )
        self.label = scene.add_label(f"{name}/label", ob.id, position=(0.0, 0.0, ob.boundary_radius + 0.4),
                                     font_screen_scale=0.9)
        self.shape_key: tuple | None = None
        self.drawn_key: tuple | None = None
        """What the obstacle's nodes were last drawn from, while its cone is hidden (see
        :meth:`ObstacleLayer.update`)."""
        self.top = ob.boundary_radius
        if shape is not None:
            self.set_shape(shape)
        wv, wf = unit_wedge()
        self.cone = scene.add_mesh_simple(
            f"/guidance/cones/{ob.id}", wv, wf, color=STATE_COLORS["detected"], opacity=CONE_OPACITY,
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
            f"{self._name}/body", vertices, faces, color=BODY_COLOR, opacity=SHAPE_OPACITY,
            side="double", cast_shadow=False, receive_shadow=False)
        self.boundary.visible = False
        self.top = float(vertices[:, 2].max()) if len(vertices) else 0.0

    def remove(self) -> None:
        """Take the obstacle's nodes out of the scene."""
        self.cone.remove()
        self.gizmo.remove()


class ObstacleLayer:
    """The obstacles' nodes (``/obstacles/<id>``) and the guidance's (``/guidance/...``), and the
    collision label over the vehicle.

    Args:
        scene: The scene the nodes go in.
        drags: Where the obstacles' gizmos send their drags and are placed from.
        shape_of: The scenario's obstacle of an id (its real shape), None if it is gone.
    """

    def __init__(self, scene: viser.SceneApi, drags: Drags,
                 shape_of: Callable[[str], Obstacle | None]) -> None:
        self._scene = scene
        self._drags = drags
        self._shape = shape_of
        self.nodes: dict[str, ObstacleNodes] = {}
        """Obstacle id -> its nodes."""
        self.ids: tuple[str, ...] | None = None
        """The obstacles the nodes were built for; None before the first state."""
        self._sections_key: tuple | None = None
        """What the section circles were last drawn from (see :meth:`_update_sections`)."""
        self.collision_label = scene.add_label("/vehicle_plane/collision", "COLLISION",
                                               position=(0.0, 0.0, 1.2), font_screen_scale=1.4, visible=False)
        self.tangents = scene.add_line_segments("/guidance/tangents", np.zeros((1, 2, 3)), (0, 0, 0),
                                                thickness=LINE_PX, thickness_units="screen", visible=False)
        self.sections = scene.add_line_segments("/guidance/sections", np.zeros((1, 2, 3)), (0, 0, 0),
                                                thickness=2 * LINE_PX, thickness_units="screen",
                                                visible=False)
        self.tracked_tangent = scene.add_line_segments("/guidance/tracked", np.zeros((1, 2, 3)),
                                                       TRACKED_TANGENT_COLOR, thickness=3 * LINE_PX,
                                                       thickness_units="screen", visible=False)
        self.cones_frame = scene.add_frame("/guidance/cones", show_axes=False)

    def changed(self, state: SessionPublic) -> bool:
        """Did obstacles come or go since the nodes were built?"""
        return tuple(o.id for o in state.obstacles) != self.ids

    def labels(self) -> list[viser.LabelHandle]:
        """The obstacles' labels (the "labels" layer)."""
        return [n.label for n in self.nodes.values()]

    def show_selection(self, selected: str | None) -> None:
        """Show the handle of the selected obstacle's gizmo only."""
        for oid, nodes in self.nodes.items():
            show_handles(nodes.gizmo, selected == oid)

    def rebuild(self, state: SessionPublic) -> None:
        """Nodes for the obstacles of ``state``."""
        # Only the obstacles that came or went (or changed kind): rebuilding every node at each
        # added obstacle sent all their meshes again and held the viewer for seconds when a
        # script added a dozen.
        kept = {ob.id: self.nodes[ob.id] for ob in state.obstacles
                if ob.id in self.nodes and self.nodes[ob.id].kind == ob.shape}
        for oid, nodes in self.nodes.items():
            if kept.get(oid) is not nodes:
                nodes.remove()
        self.nodes = {}
        for ob in state.obstacles:
            keep = kept.get(ob.id)
            if keep is None:
                keep = ObstacleNodes(self._scene, ob, self._shape(ob.id))
                keep.gizmo.on_update(self._drags.obstacle_drag(ob.id))
            self.nodes[ob.id] = keep
        self.ids = tuple(o.id for o in state.obstacles)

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

    def update(self, state: SessionPublic, p: np.ndarray, tangent_lines: bool = True) -> None:
        """Bring the obstacles' and the guidance's nodes in line with ``state``, the vehicle at
        ``p`` [m]; the tangent lines drawn only when ``tangent_lines``."""
        segments: list[np.ndarray] = []
        colors: list[RGB] = []
        tracked_segment: np.ndarray | None = None
        colliding: list[str] = []
        self._update_sections(state, p)
        for ob in state.obstacles:
            nodes = self.nodes[ob.id]
            self._drags.place(nodes.gizmo, ob.position, state.version)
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
                nodes.boundary.opacity = COLLISION_OPACITY
                nodes.label.text = f"{ob.id} COLLISION"
            else:
                nodes.boundary.color = STATE_COLORS[ob.state]
                nodes.boundary.opacity = BOUNDARY_OPACITY
                nodes.label.text = ob.id if ob.state == "unseen" else f"{ob.id} {ob.state}"
            if not cone_visible(ob):
                nodes.cone.visible = False
                continue
            length = tangent_length(ob)
            color = STATE_COLORS[ob.state]
            nodes.cone.position = p
            nodes.cone.wxyz = yaw_wxyz(ob.bearing)
            nodes.cone.scale = (length * math.cos(ob.beta), length * math.sin(ob.beta), 1.0)
            nodes.cone.color = color
            nodes.cone.visible = True
            for sign, side in ((1.0, "left"), (-1.0, "right")):
                angle = ob.bearing + sign * ob.beta  # left edge psi_mo + beta, right edge psi_mo - beta
                end = p + length * np.array([math.cos(angle), math.sin(angle), 0.0])
                # a hair above the cone's plane, so that the translucent cone does not wash
                # the line's colour out
                seg = np.stack([p, end]) + (0.0, 0.0, LINE_LIFT)
                if state.tracked == ob.id and state.side == side:
                    tracked_segment = seg
                segments.append(seg)
                colors.append(color)
        if segments and tangent_lines:
            self.tangents.points = np.array(segments)
            self.tangents.colors = np.repeat(np.array(colors, dtype=np.uint8)[:, None, :], 2, axis=1)
            self.tangents.visible = True
        else:
            self.tangents.visible = False
        if tracked_segment is not None and tangent_lines:
            self.tracked_tangent.points = tracked_segment[None]
            self.tracked_tangent.visible = True
        else:
            self.tracked_tangent.visible = False
        if colliding:
            self.collision_label.text = "COLLISION " + ", ".join(colliding)
        self.collision_label.visible = bool(colliding)
