"""The drag gizmos: an obstacle's or the target's handle, and what a drag sends to the session.

The drag callbacks run in viser's thread pool; the frame thread places the
gizmos, except one a user drags (or whose edit is not drawn yet).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import viser

from ..errors import NotFound, QuadavoidError
from ..session import LiveSession, SessionPublic

_DRAG_STALE_S = 2.0


def gizmo_scale(boundary_radius: float) -> float:
    """Size of an obstacle's drag gizmo [m]: its handle, a square 0.225 of this wide centred
    0.243 of it from the centre along x and y, then lies on the boundary sphere's upper right."""
    return 2.5 * boundary_radius


TARGET_GIZMO_SCALE = 3.0
"""Size of the target's drag gizmo [m]: its square lies just beside the marker."""
HANDLE_SQUARE_AT = 0.243
"""Centre of a gizmo's handle square along x and along y, in gizmo scales (drei's PivotControls)."""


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


class Drags:
    """The drags of the scene's gizmos, sent to the session as edits.

    Args:
        session: The session that drags are sent to.
        on_error: Called with a one-line message, and the browser to tell if
            any, when a dragged edit is refused.
    """

    def __init__(self, session: LiveSession,
                 on_error: Callable[[str, viser.ClientHandle | None], None]) -> None:
        self._session = session
        self._on_error = on_error
        self._drag_lock = threading.Lock()
        self._dragging: dict[str, float] = {}
        """Gizmo name -> monotonic time of its last drag event, while a user drags it."""
        self._drag_group: dict[str, str] = {}
        self._drag_count = 0
        self._hold: dict[str, int] = {}
        """Gizmo name -> session version that must be drawn before the server moves it again."""

    def mark_drag(self, name: str, phase: str) -> None:
        """A drag event of gizmo ``name``: it is being dragged now (until its end is applied)."""
        if phase != "end":  # the end is marked by end_drag, once its edit is applied
            with self._drag_lock:
                self._dragging[name] = time.monotonic()

    def end_drag(self, name: str, version: int) -> None:
        """The drag of ``name`` ended with the session at ``version``: the server places the gizmo
        again once that version is drawn."""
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
        self.mark_drag(name, event.phase)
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
            self.end_drag(name, version)

    def obstacle_drag(self, obstacle_id: str) -> Callable[[viser.TransformControlsEvent], None]:
        """The callback of obstacle ``obstacle_id``'s gizmo: moves it in its plane."""
        def apply(x: float, y: float, group: str) -> SessionPublic:
            try:
                z = self._session.scenario.obstacle(obstacle_id).position[2]
            except KeyError:
                raise NotFound("obstacle", obstacle_id) from None  # removed while being dragged
            return self._session.set_obstacle(obstacle_id, position=(x, y, z), group=group)

        def on_drag(event: viser.TransformControlsEvent) -> None:
            self._drag(event, apply)

        return on_drag

    def vehicle_drag(self, vehicle_id: str, what: str) -> Callable[[viser.TransformControlsEvent], None]:
        """The callback of the gizmo of a scene's vehicle's ``what`` ("start" or "target"): moves
        it in its plane."""
        def apply(x: float, y: float, group: str) -> SessionPublic:
            sc = self._session.scenario
            v = next((v for v in sc.vehicles if v.id == vehicle_id), None)
            if v is None:
                raise NotFound("vehicle", vehicle_id)  # removed while being dragged
            at = (x, y, (v.start if what == "start" else v.target)[2])
            return self._session.set_vehicle(vehicle_id, start=at if what == "start" else None,
                                             target=at if what == "target" else None, group=group)

        def on_drag(event: viser.TransformControlsEvent) -> None:
            self._drag(event, apply)

        return on_drag

    def on_target_drag(self, event: viser.TransformControlsEvent) -> None:
        """The callback of the target's gizmo: moves the target in the flight plane."""
        def apply(x: float, y: float, group: str) -> SessionPublic:
            return self._session.set_target((x, y, self._session.scenario.target[2]), group=group)

        self._drag(event, apply)

    def place(self, gizmo: viser.TransformControlsHandle, position: tuple[float, float, float],
              version: int) -> None:
        """Move ``gizmo`` to ``position`` (the state at ``version``), unless a user drags it or
        its dragged edit is not drawn yet."""
        name = gizmo.name
        if self.is_dragging(name) or self._held(name, version):
            return
        # three floats compared here: np.allclose took 50-70 us, for every obstacle at every frame
        if any(abs(float(now) - want) > 1e-9 for now, want in zip(gizmo.position, position, strict=True)):
            gizmo.position = position
