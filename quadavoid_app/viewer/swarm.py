"""The vehicles of a scene of several, in the 3D scene and the panel.

Every vehicle is drawn in its own colour (:data:`VEHICLE_COLORS`, by its place in the
scene) with its id and its trail; its start (a small sphere) and its target (a
marker) are drag gizmos like the obstacles'. The selected vehicle
(:meth:`~quadavoid_app.session.LiveSession.select_vehicle`) carries the ranges, the
velocity arrow and the trail by mode of :mod:`.scene`, the cones and tangent lines
of the obstacles as it sees them, and those of the other vehicles (its
``neighbours``), drawn here.

Node names:

- ``/swarm/vehicles/<id>`` (mesh, with ``label``);
- ``/swarm/starts/<id>`` and ``/swarm/targets/<id>`` (gizmos, each with ``marker``);
- ``/trail/vehicles/<id>/*``: its trail in its colour (the layer of the trails);
- ``/guidance/cones/vehicle-<id>`` and ``/guidance/vehicle_tangents``: the cones and
  tangent lines of the other vehicles, seen by the selected one.

A click picks a vehicle (it is selected), a start or a target (its handle shows);
the panel's Vehicles folder lists them. Object names, as the Edit folder's ``Object``
list holds them: ``vehicle <id>``, ``start <id>``, ``target <id>``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import viser

from ..core import Trajectory
from ..session import LiveSession, SessionPublic
from .gizmos import Drags, show_handles
from .meshes import unit_wedge, vehicle_mesh
from .obstacles import cone_visible, tangent_length
from .palette import STATE_COLORS
from .trail import Trail, TrailUpdate

__all__ = ["VEHICLE_COLORS", "SwarmView", "SwarmTrails", "VehiclesFolder", "object_names",
           "parse_object", "vehicle_color"]

RGB = tuple[int, int, int]
Vec3 = tuple[float, float, float]

VEHICLE_COLORS: tuple[RGB, ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
    (174, 199, 232), (255, 187, 120), (152, 223, 138), (255, 152, 150), (197, 176, 213),
    (196, 156, 148),
)
"""A vehicle's colour by its place in the scene (matplotlib's tab10 and the light half of
tab20), repeating after sixteen."""
_PICK_RADIUS = 0.8
"""A click this close to a vehicle, its start or its target [m] picks it."""
_START_RADIUS = 0.25
_TARGET_RADIUS = 0.3
_GIZMO_SCALE = 2.0
_CONE_OPACITY = 0.18
_LINE_PX = 2.0
_LINE_LIFT = 0.04


def vehicle_color(k: int) -> RGB:
    """The colour of the k-th vehicle of a scene."""
    return VEHICLE_COLORS[k % len(VEHICLE_COLORS)]


def object_names(state: SessionPublic) -> tuple[str, ...]:
    """The vehicles, starts and targets of a scene as the Edit folder's Object list names them."""
    return tuple(f"{what} {v.id}" for what in ("start", "target") for v in state.vehicles)


def parse_object(name: str | None) -> tuple[str, str] | None:
    """(``"vehicle"``, ``"start"`` or ``"target"``, vehicle id) of an object name; None for
    another (an obstacle, the target, nothing)."""
    if not name or " " not in name:
        return None
    what, _, vid = name.partition(" ")
    return (what, vid) if what in ("vehicle", "start", "target") else None


def _ray_point(origin: Vec3, direction: Vec3, centre: Vec3, radius: float) -> float | None:
    """Distance along the ray to where it passes within ``radius`` of ``centre``; None if not."""
    o, d, c = (np.asarray(v, dtype=float) for v in (origin, direction, centre))
    d = d / (np.linalg.norm(d) or 1.0)
    s = float(np.dot(c - o, d))
    if s < 0.0:
        return None
    return s if float(np.linalg.norm(o + s * d - c)) <= radius else None


class _VehicleNodes:
    """One vehicle's mesh, label, start and target gizmos and trail."""

    def __init__(self, scene: viser.SceneApi, vid: str, color: RGB,
                 mesh: tuple[np.ndarray, np.ndarray]) -> None:
        self.id = vid
        self.color = color
        v, f = mesh
        self.body = scene.add_mesh_simple(f"/swarm/vehicles/{vid}", v, f, color=color, cast_shadow=False,
                                          receive_shadow=False)
        self.label = scene.add_label(f"/swarm/vehicles/{vid}/label", vid, position=(0.0, 0.0, 0.8),
                                     font_screen_scale=0.8)
        self.start = _gizmo(scene, f"/swarm/starts/{vid}")
        self.start_marker = scene.add_icosphere(f"/swarm/starts/{vid}/marker", radius=_START_RADIUS,
                                                color=color, opacity=0.6, cast_shadow=False)
        self.target = _gizmo(scene, f"/swarm/targets/{vid}")
        self.target_marker = scene.add_box(f"/swarm/targets/{vid}/marker", color=color,
                                           dimensions=(0.5, 0.5, 0.5), cast_shadow=False)
        # under /trail: the trail layer shows or hides them with the selected vehicle's
        self.trail_frame = scene.add_frame(f"/trail/vehicles/{vid}", show_axes=False)
        self.trail = Trail(scene, f"/trail/vehicles/{vid}", color)
        self.drawn: tuple | None = None

    def remove(self) -> None:
        for h in (self.body, self.start, self.target, self.trail_frame):
            h.remove()


def _gizmo(scene: viser.SceneApi, name: str) -> viser.TransformControlsHandle:
    return scene.add_transform_controls(
        name, scale=_GIZMO_SCALE, active_axes=(True, True, False), disable_rotations=True,
        disable_axes=True, disable_sliders=True, depth_test=False, line_width=3.0)


class SwarmView:
    """The vehicles of a scene of several in one viser scene (one thread calls :meth:`update`).

    Args:
        scene: The scene the nodes go in.
        drags: The scene's drags (a drag of a start or a target is one undo step).
        arm_length: The vehicle's arm [m] and radius [m]: its mesh.
    """

    def __init__(self, scene: viser.SceneApi, drags: Drags, arm_length: float, radius: float) -> None:
        self._scene = scene
        self._drags = drags
        m = vehicle_mesh(arm_length, radius)
        self._mesh = (np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces, dtype=np.uint32))
        self.nodes: dict[str, _VehicleNodes] = {}
        self._ids: tuple[str, ...] = ()
        self._cones: dict[str, viser.MeshHandle] = {}
        self._tangents = scene.add_line_segments("/guidance/vehicle_tangents", np.zeros((1, 2, 3)), (0, 0, 0),
                                                 thickness=_LINE_PX, thickness_units="screen", visible=False)

    @property
    def active(self) -> bool:
        """A scene of several vehicles is drawn."""
        return bool(self.nodes)

    def _rebuild(self, state: SessionPublic) -> None:
        ids = tuple(v.id for v in state.vehicles)
        for vid, nodes in list(self.nodes.items()):
            if vid not in ids or nodes.color != vehicle_color(ids.index(vid)):
                nodes.remove()
                del self.nodes[vid]
        for k, vid in enumerate(ids):
            if vid not in self.nodes:
                nodes = _VehicleNodes(self._scene, vid, vehicle_color(k), self._mesh)
                nodes.start.on_update(self._drags.vehicle_drag(vid, "start"))
                nodes.target.on_update(self._drags.vehicle_drag(vid, "target"))
                self.nodes[vid] = nodes
        for vid in [c for c in self._cones if c not in ids]:
            self._cones.pop(vid).remove()
        self._ids = ids

    def pick(self, origin: Vec3, direction: Vec3, state: SessionPublic) -> tuple[float, str] | None:
        """The nearest vehicle, start or target on the ray: (distance, object name)."""
        best: tuple[float, str] | None = None
        for v in state.vehicles:
            for what, at in (("vehicle", v.position), ("start", v.start), ("target", v.target)):
                s = _ray_point(origin, direction, at, _PICK_RADIUS)
                if s is not None and (best is None or s < best[0]):
                    best = (s, f"{what} {v.id}")
        return best

    def update(self, state: SessionPublic, trails: dict[str, TrailUpdate] | None, selected: str | None,
               scale: Callable[[np.ndarray], float], layers: dict[str, bool]) -> None:
        """Bring the vehicles' nodes in line with ``state``.

        Args:
            state: What to show.
            trails: Each vehicle's samples not drawn yet, if any.
            selected: The Edit folder's selected object (its handle shows).
            scale: The drawn scale of a vehicle at a position.
            layers: Which layers are drawn.
        """
        if tuple(v.id for v in state.vehicles) != self._ids:
            self._rebuild(state)
        if not self.nodes:
            return
        chosen = parse_object(selected)
        for v in state.vehicles:
            nodes = self.nodes[v.id]
            p = np.asarray(v.position, dtype=float)
            nodes.body.position = v.position
            nodes.body.wxyz = v.quat_wxyz
            s = scale(p)
            if nodes.drawn != (s,):
                nodes.body.scale = s
                nodes.drawn = (s,)
            self._drags.place(nodes.start, v.start, state.version)
            self._drags.place(nodes.target, v.target, state.version)
            show_handles(nodes.start, chosen == ("start", v.id))
            show_handles(nodes.target, chosen == ("target", v.id))
            text = v.id if v.outcome is None else f"{v.id} {v.outcome}"
            if v.id == state.vehicle:
                text = f"▶ {text}"
            if nodes.label.text != text:
                nodes.label.text = text
            if nodes.label.visible != layers["labels"]:
                nodes.label.visible = layers["labels"]
            if trails is not None and v.id in trails:
                nodes.trail.extend(trails[v.id])
            nodes.trail.set_head(p, v.mode, shown=state.cursor is None)
        self._update_cones(state, layers)

    def _update_cones(self, state: SessionPublic, layers: dict[str, bool]) -> None:
        """The cones and tangent lines of the other vehicles, as the selected one sees them."""
        p = np.asarray(state.position, dtype=float)
        segments: list[np.ndarray] = []
        colors: list[RGB] = []
        for ob in state.neighbours:
            cone = self._cones.get(ob.id)
            if not cone_visible(ob):
                if cone is not None and cone.visible:
                    cone.visible = False
                continue
            if cone is None:
                wv, wf = unit_wedge()
                cone = self._scene.add_mesh_simple(
                    f"/guidance/cones/vehicle-{ob.id}", wv, wf, color=STATE_COLORS["detected"],
                    opacity=_CONE_OPACITY, side="double", cast_shadow=False, receive_shadow=False)
                self._cones[ob.id] = cone
            length = tangent_length(ob)
            color = STATE_COLORS[ob.state]
            cone.position = p
            cone.wxyz = (math.cos(0.5 * ob.bearing), 0.0, 0.0, math.sin(0.5 * ob.bearing))
            cone.scale = (length * math.cos(ob.beta), length * math.sin(ob.beta), 1.0)
            cone.color = color
            cone.visible = True
            for sign in (1.0, -1.0):
                angle = ob.bearing + sign * ob.beta
                end = p + length * np.array([math.cos(angle), math.sin(angle), 0.0])
                segments.append(np.stack([p, end]) + (0.0, 0.0, _LINE_LIFT))
                colors.append(color)
        if segments and layers["tangent lines"]:
            self._tangents.points = np.array(segments)
            self._tangents.colors = np.repeat(np.array(colors, dtype=np.uint8)[:, None, :], 2, axis=1)
            self._tangents.visible = True
        elif self._tangents.visible:
            self._tangents.visible = False


class SwarmTrails:
    """What of each vehicle's logged trajectory its trail has not drawn yet (one read of the
    session for all)."""

    def __init__(self) -> None:
        self._t: dict[str, float] = {}
        self._epoch = -1

    def update(self, state: SessionPublic, session: LiveSession) -> dict[str, TrailUpdate]:
        if not state.vehicles:
            self._t.clear()
            return {}
        restart = state.epoch != self._epoch
        self._epoch = state.epoch
        if restart:
            self._t.clear()
        since = min((self._t.get(v.id, -math.inf) for v in state.vehicles), default=-math.inf)
        flights = session.flights(since=None if not math.isfinite(since) else since)
        out: dict[str, TrailUpdate] = {}
        for label, _, traj in flights:
            last = self._t.get(label, -math.inf)
            again = len(traj) > 0 and float(traj.t[-1]) < last  # a branch cut the history
            if again:
                last = -math.inf
                traj = _full(session, label)
            start = int(np.searchsorted(traj.t, last, side="right"))
            if len(traj):
                self._t[label] = float(traj.t[-1])
            xyz = np.stack([traj.raw("x")[start:], traj.raw("y")[start:], traj.raw("z")[start:]], axis=1)
            out[label] = TrailUpdate(xyz, traj.modes(start), restart or again or label not in self._t)
        return out


def _full(session: LiveSession, label: str) -> Trajectory:
    return next(t for lab, _, t in session.flights() if lab == label)


class VehiclesFolder:
    """Vehicles: which one's guidance is read out, what each is doing, remove one."""

    def __init__(self, gui: viser.GuiApi, session: LiveSession,
                 callback: Callable[..., Callable[[viser.GuiEvent], None]],
                 report: Callable[[str], None]) -> None:
        self._session = session
        self._report = report
        self._ids: tuple[str, ...] = ()
        with gui.add_folder("Vehicles", expand_by_default=True):
            self.selected = gui.add_dropdown("Vehicle", ("-",), initial_value="-", disabled=True,
                                             hint="The vehicle whose cones, readouts and plots are "
                                                  "shown; a click on a vehicle selects it too")
            self.remove_button = gui.add_button("Remove vehicle", color="red", disabled=True,
                                                hint="The flight starts afresh without it")
            self.table = gui.add_markdown("")
        self.selected.on_update(callback(self._on_select))
        self.remove_button.on_click(callback(self._on_remove, guard=False))
        self._text = ""

    def _on_select(self, event: viser.GuiEvent) -> None:
        if self.selected.value in self._ids:
            self._session.select_vehicle(self.selected.value)

    def _on_remove(self, event: viser.GuiEvent) -> None:
        vid = self.selected.value
        if vid in self._ids:
            self._session.remove_vehicle(vid)
            self._report(f"Removed vehicle {vid}")

    def sync(self, state: SessionPublic) -> None:
        """The list, the selected vehicle and each vehicle's mode and outcome (one thread)."""
        ids = tuple(v.id for v in state.vehicles)
        if ids != self._ids:
            self._ids = ids
            self.selected.options = ids or ("-",)
            self.selected.disabled = not ids
        want = state.vehicle or "-"
        if self.selected.value != want and want in self.selected.options:
            self.selected.value = want  # type: ignore[misc]  # viser types the generic handle's value read-only
        self.remove_button.disabled = not ids or state.read_only
        text = "" if not ids else "\n".join(
            ["| vehicle | mode | outcome |", "|---|---|---|"]
            + [f"| {'▶ ' if v.id == state.vehicle else ''}{v.id} | {v.mode} | "
               f"{v.outcome or ''}{f' {v.end_t:.1f} s' if v.end_t is not None else ''} |"
               for v in state.vehicles])
        if text != self._text:
            self._text = text
            self.table.content = text
