"""The live viewer: a viser server drawing one :class:`~quadavoid_app.session.LiveSession`.

The session calls :meth:`Viewer._on_state` from whichever thread published
(the sim loop about 40 times a second while playing, or the thread of a
command). That only stores the newest state and wakes the viewer's drawing
thread, the one thread that writes scene and GUI handles: it redraws the
scene at most 60 times a second, one ``server.atomic()`` per frame, and the
readouts, plots and trail a few times a second. Browsers that connect later
or reconnect get the whole scene replayed by viser.

Viser itself listens on an ephemeral loopback port; the public port belongs
to a :class:`~.gate.ViewerGate`, which refuses foreign host names, pages of
other origins and (with a token) strangers before relaying to viser. The
gate also reports the keys viser does not send (Escape deselects).
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import numpy as np
import viser

from ..core import Trajectory
from ..scenario_io import default_scenario_dir
from ..security import AccessPolicy
from ..session import LiveSession, SessionPublic
from .gate import ViewerGate
from .gui import CLICK_MODES, ENDINGS, ControlPanel
from .scene import SceneView, TrailUpdate
from .swarm import SwarmTrails

__all__ = ["Viewer"]

log = logging.getLogger(__name__)

_FRAME_S = 1.0 / 60.0
"""Shortest time between two scene frames in [s]."""
_PANEL_S = 0.25
"""Time between readout, plot and trail updates in [s]."""
_EDIT_PANEL_S = 0.1
"""Shortest time between two panel updates for edits in [s]: under a stream of edits (a drag,
a script moving obstacles) the panel would otherwise be redrawn at every frame."""
_SCAN_S = 3.0
"""Time between two reads of the scenarios folder in [s]."""
_IDLE_S = 0.1
"""Longest wait for a new state before the loop looks again in [s]."""
FIRST_FRAME_TIMEOUT_S = 120.0
"""Longest wait for a browser's first drawn frame [s] (software WebGL on a loaded machine is slow)."""


class _TrailFeed:
    """What of a vehicle's logged trajectory its trail in the scene has not drawn yet."""

    def __init__(self) -> None:
        self._t = -math.inf
        self._epoch = -1
        self._vehicle: str | None = None

    def update(self, state: SessionPublic, traj: Trajectory) -> TrailUpdate:
        # A load or reset starts a new epoch, a branch cuts the history, another vehicle of a
        # scene is selected: start the trail afresh.
        restart = (state.epoch != self._epoch or state.vehicle != self._vehicle
                   or (len(traj) > 0 and float(traj.t[-1]) < self._t))
        if restart:
            self._t = -math.inf
        self._epoch = state.epoch
        self._vehicle = state.vehicle
        t = traj.t
        start = int(np.searchsorted(t, self._t, side="right"))
        if len(t):
            self._t = max(self._t, float(t[-1]))
        xyz = np.stack([traj.raw("x")[start:], traj.raw("y")[start:], traj.raw("z")[start:]], axis=1)
        modes = traj.modes(start)
        return TrailUpdate(xyz, modes, restart)


class Viewer:
    """A viser server showing a live session, and editing it.

    Args:
        session: The live session to draw and edit.
        host: Interface to listen on.
        port: Port to listen on; 0 lets the OS choose (read :attr:`port` after
            :meth:`start`). A busy port is an error at :meth:`start`.
        scenario_dir: The scenarios folder of the picker and of "Save";
            default :func:`~quadavoid_app.scenario_io.default_scenario_dir`.
        autoplay: Play the session when the first browser has drawn the scene, if
            it is still paused at t = 0 (what ``quadavoid serve`` wants).
        policy: Who may connect (default: loopback names, no token).
    """

    def __init__(self, session: LiveSession, *, host: str = "127.0.0.1", port: int = 8080,
                 scenario_dir: Path | None = None, autoplay: bool = False,
                 policy: AccessPolicy | None = None) -> None:
        self.session = session
        self.policy = policy or AccessPolicy()
        self.gate: ViewerGate | None = None
        self._autoplay = autoplay
        self._autoplay_lock = threading.Lock()
        self._host = host
        self._port = port
        self._dir = Path(scenario_dir) if scenario_dir is not None else default_scenario_dir()
        self.server: viser.ViserServer | None = None
        self.scene: SceneView | None = None
        self.panel: ControlPanel | None = None
        self._unsubscribe: Callable[[], None] | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._state_lock = threading.Lock()
        self._latest: SessionPublic | None = None
        self._trail = _TrailFeed()
        self._ghost_trail = _TrailFeed()
        self._vehicle_trails = SwarmTrails()
        self.frames = 0
        """Scene frames drawn so far."""
        self._announced: tuple[int, str | None] | None = None
        self.ended_messages: list[str] = []
        """What the browsers were told when flights ended (newest last)."""
        self._drawn = threading.Condition()
        self._drawn_key: tuple[int, float, bool] = (-1, -math.inf, False)
        """(version, t, scrubbed) of the state the panel last showed."""
        self._panel_frames = 0
        self._panel_requested = 0

    @property
    def port(self) -> int:
        """The viewer's public port (after :meth:`start`)."""
        return self.gate.port if self.gate is not None else self._port

    @property
    def url(self) -> str:
        """Address of the viewer page."""
        host = self._host if self._host not in ("0.0.0.0", "::", "") else "127.0.0.1"
        return f"http://{host}:{self.port}"

    # --- life cycle ---------------------------------------------------------------

    def start(self) -> None:
        """Start the viser server, build scene and GUI, and follow the session."""
        if self.server is not None:
            return
        # binds now: a busy port fails here
        gate = ViewerGate(self._host, self._port, 0, self.policy, keys={"Escape": self._on_escape})
        try:
            # viser prints its own (internal) address whatever verbose says: only ours is shown
            with contextlib.redirect_stdout(io.StringIO()):
                self.server = viser.ViserServer(host="127.0.0.1", port=0, label="quadavoid", verbose=False)
        except BaseException:
            gate.stop()
            raise
        gate.backend_port = self.server.get_port()
        self.gate = gate.start()
        self.panel = ControlPanel(self.server, self.session, self._dir)
        self.scene = SceneView(self.server, self.session, on_error=self.panel.report,
                               on_select=self.panel.request_select)
        self.panel.camera.on_click(self._on_camera)
        self.panel.click_mode.on_update(self._on_click_mode)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._unsubscribe = self.session.subscribe(self._on_state)
        self._on_state(self.session.state())
        assert self._latest is not None
        self.draw(self._latest, panel=True)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="quadavoid-viewer", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop following the session and free the port."""
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self.gate is not None:
            self.gate.stop()
            self.gate = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    def __enter__(self) -> Viewer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- following the session ----------------------------------------------------

    def _on_state(self, state: SessionPublic) -> None:
        with self._state_lock:
            latest = self._latest
            # Publishes from several threads can arrive out of order: keep the newest.
            if latest is None or state.seq >= latest.seq:
                self._latest = state
        self._wake.set()

    def _on_connect(self, client: viser.ClientHandle) -> None:
        # The scene and the shared GUI are replayed by viser; what is per client is
        # only that the picker should show files written since, and a fresh frame.
        if self.panel is not None:
            self.panel.request_scan()
        if self._autoplay:
            # the first browser that has drawn the scene starts a flight nobody has started yet,
            # so a newcomer sees it fly from the start instead of finding it long arrived
            threading.Thread(target=self._play_once_drawn, args=(client,), name="quadavoid-first-frame",
                             daemon=True).start()
        self._wake.set()

    def _play_once_drawn(self, client: viser.ClientHandle) -> None:
        """Play once ``client`` has drawn a frame of the scene (unless someone played meanwhile).

        A browser connects (and sends its camera) long before it has drawn the scene on a busy
        machine: started at the connection, a fresh browser first showed the scene at 20.4 s,
        the flight already arrived. A render asked of the browser comes back only once it has
        drawn what was sent before the request, the whole scene included."""
        try:
            client.camera.get_render(8, 8, timeout=FIRST_FRAME_TIMEOUT_S)
        except Exception:  # left, or never drew: the next browser (or Play) starts the flight
            log.debug("no first frame from client %s", client.client_id, exc_info=True)
            return
        with self._autoplay_lock:
            if not self._autoplay:
                return
            self._autoplay = False
        state = self.session.state()
        if not state.playing and state.t == 0.0:
            self.session.play()

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        if self.scene is not None:
            self.scene.forget_client(client.client_id)

    def _on_escape(self) -> None:
        """Escape pressed in a browser (reported through the gate): deselect."""
        if self.panel is not None:
            self.panel.request_select(None)
            self._panel_requested = max(self._panel_requested, 1)
            self._wake.set()

    def _on_click_mode(self, event: viser.GuiEvent) -> None:
        assert self.scene is not None and self.panel is not None
        self.scene.click_places = CLICK_MODES.get(self.panel.click_mode.value)

    def _on_camera(self, event: viser.GuiEvent) -> None:
        assert self.scene is not None and self.panel is not None
        self.scene.set_camera(self.panel.camera.value, event.client)

    def _announce_end(self, state: SessionPublic) -> None:
        """Tell every browser once when a flight reaches its outcome (it has paused)."""
        key = (state.epoch, state.outcome)
        if not state.ended or state.outcome is None or state.cursor is not None or state.read_only:
            return
        if key == self._announced:
            return
        self._announced = key
        assert self.server is not None
        g = state.ghost
        if g is None:
            message = f"The flight {ENDINGS.get(state.outcome, state.outcome)} at t = {state.t:.2f} s. "
        else:
            ends = [(f"the vehicle ({state.law})", state.outcome, state.end_t),
                    (f"the ghost ({g.law})", g.outcome, g.end_t)]
            message = "The flight has ended: " + "; ".join(
                f"{who} {ENDINGS.get(o or '', o)} at t = {t or 0.0:.2f} s" for who, o, t in ends) + ". "
        message += "Play flies it again from the start."
        color: Literal["green", "red"] = "green" if state.outcome == "arrived" else "red"
        for client in self.server.get_clients().values():
            try:
                client.add_notification("Flight ended", message, auto_close_seconds=10.0, color=color)
            except Exception:  # a client that just left
                pass
        self.ended_messages.append(message)

    def draw(self, state: SessionPublic, *, panel: bool) -> None:
        """Draw one frame from ``state`` now (the drawing thread, or a test before start)."""
        assert self.server is not None and self.scene is not None and self.panel is not None
        trail = traj = ghost_trail = ghost_traj = vehicle_trails = None
        if panel:
            vehicle_trails = self._vehicle_trails.update(state, self.session)
            full = self.session.trajectory()
            trail = self._trail.update(state, full)
            traj = full if state.cursor is None else self.session.trajectory(until=state.t)
            if state.ghost is not None:
                full = self.session.ghost_trajectory()
                ghost_trail = self._ghost_trail.update(state, full)
                ghost_traj = full if state.cursor is None else self.session.ghost_trajectory(until=state.t)
        p = self.panel
        self.scene.vehicle_scale = float(p.vehicle_scale.value)
        self.scene.layers = {name: bool(box.value) for name, box in p.layers.items()}
        if traj is not None:  # the panel first: a selection made there shows in this frame
            with self.server.atomic():
                p.update(state, traj, ghost_traj)
        self.scene.selected = p.selected_object()
        with self.server.atomic():
            self.scene.update(state, trail, ghost_trail, vehicle_trails)
        # send the frame now: viser otherwise waits out its window (1/60 s) after the previous
        # one, and when its loop is late two frames' poses merge into one message
        self.server.flush()
        self.frames += 1
        if traj is not None:
            self._announce_end(state)
            with self._drawn:
                self._drawn_key = (state.version, state.t, state.cursor is not None)
                self._panel_frames += 1
                self._drawn.notify_all()

    def wait_drawn(self, timeout: float = 5.0) -> bool:
        """Wait until scene and panel show the session as it is now (drawn after this call,
        so that what the panel's own callbacks asked for is shown too); False on timeout."""
        st = self.session.state()
        version, t, scrubbed = st.version, st.t, st.cursor is not None
        with self._drawn:
            n0 = self._panel_frames
        self._panel_requested = 2  # two panel frames now, see shown()
        self._wake.set()

        def shown() -> bool:
            v, dt, ds = self._drawn_key
            # two frames: the first may have begun before this call
            if self._panel_frames < n0 + 2 or v < version:
                return False
            if v > version:
                return True
            return ds == scrubbed and (dt == t if scrubbed else dt >= t)

        with self._drawn:
            return self._drawn.wait_for(shown, timeout)

    def _run(self) -> None:
        last_frame = last_panel = last_scan = 0.0
        drawn: SessionPublic | None = None
        drawn_version = -1
        last_error = ""
        while not self._stop.is_set():
            self._wake.wait(_IDLE_S)
            self._wake.clear()
            if self._stop.is_set():
                break
            now = time.monotonic()
            wait = _FRAME_S - (now - last_frame)
            if wait > 0:
                time.sleep(wait)
                now = time.monotonic()
            with self._state_lock:
                state = self._latest
            if state is None:
                continue
            requested = self._panel_requested > 0
            since_panel = now - last_panel
            edited = state.version != drawn_version and since_panel >= _EDIT_PANEL_S
            panel = since_panel >= _PANEL_S or edited or requested
            if panel and self._panel_requested > 0:
                self._panel_requested -= 1
                self._wake.set()
            if state is drawn and not panel:
                continue
            try:
                if now - last_scan >= _SCAN_S:
                    last_scan = now
                    assert self.panel is not None
                    self.panel.request_scan()
                self.draw(state, panel=panel)
            except Exception as exc:  # a drawing bug must not take the viewer down
                if repr(exc) != last_error:
                    log.exception("viewer frame failed")
                    last_error = repr(exc)
            # the next frame a frame period after this one was due, not after it began: woken late
            # on a busy machine, frames counted from each late start came a quarter fewer
            last_frame = last_frame + _FRAME_S if now - last_frame < 2 * _FRAME_S else now
            drawn = state
            if panel:
                last_panel = now
                drawn_version = state.version
