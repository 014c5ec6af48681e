"""The control panel: scenario picker, run controls, parameters, editor, readouts, plots.

Callbacks (viser's thread pool, or the caller's thread when a test assigns
``handle.value``) only call session commands and record messages; the
viewer's drawing thread writes the panel's handles in :meth:`ControlPanel.update`.
Every refused input is caught and shown on the status line, naming the field.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

from ..core import LAWS, Trajectory, gain_bounds
from ..errors import InvalidInput, NotFound, QuadavoidError
from ..export import trajectory_csv
from ..scenario_io import list_scenarios, load_named_scenario, save_scenario
from ..session import LiveSession, SessionState

__all__ = ["ControlPanel", "TARGET"]

TARGET = "target"
"""The editor's name for the target, beside the obstacle ids."""

_STATUS_SECONDS = 8.0
_PLOT_POINTS = 400
_STEP_SECONDS = 0.1

# (label, ControllerParams field, min, max, step, shown in degrees)
_CONTROLLER_FIELDS: tuple[tuple[str, str, float, float, float, bool], ...] = (
    ("k1 [1/s]", "k1", 0.01, 2.0, 0.01, False),
    ("k2 [1/s]", "k2", 0.01, 3.0, 0.01, False),
    ("D_detect [m]", "d_detect", 1.0, 30.0, 0.5, False),
    ("D_active [m]", "d_active", 1.0, 30.0, 0.5, False),
    ("cruise v0 [m/s]", "cruise_speed", 0.1, 5.0, 0.1, False),
    ("margin δ [deg]", "completion_margin", 0.0, 5.0, 0.05, True),
)

_OBSTACLE_COLORS = ("#e12d3c", "#3c82f0", "#28b45a", "#f5a014", "#8c46c8", "#14a0b4", "#c86414", "#646464")


NO_GHOST = "none"
"""The ghost picker's entry for no ghost."""


def _fmt(x: float, unit: str = "", digits: int = 2, degrees: bool = False) -> str:
    if x is None or not math.isfinite(x):
        return "–"
    if degrees:
        x = math.degrees(x)
    return f"{x:.{digits}f}{unit}"


def _decimate(traj: Trajectory, n_max: int = _PLOT_POINTS) -> np.ndarray:
    n = len(traj)
    stride = max(1, math.ceil(n / n_max))
    idx = np.arange(0, n, stride)
    if n and idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _clean(a: np.ndarray) -> np.ndarray:
    # uPlot leaves NaN out of its ranges and lines; a series with no number at all gets zeros
    # so that its axis still has a range.
    a = np.asarray(a, dtype=np.float64)
    if not np.isfinite(a).any():
        return np.zeros_like(a)
    return a


class ControlPanel:
    """The GUI of one viser server, driving one live session.

    Args:
        server: The viser server.
        session: The live session every control acts on.
        scenario_dir: The scenarios folder of the picker and of "Save".
    """

    def __init__(self, server: viser.ViserServer, session: LiveSession, scenario_dir: Path) -> None:
        self._server = server
        self._session = session
        self._dir = scenario_dir
        self._local = threading.local()
        self._lock = threading.Lock()
        self._status: tuple[str, float] | None = None
        self._status_shown: str | None = None
        self._notified: tuple[str, float] | None = None
        self._scan_requested = True
        self._select_request: str | None = None
        self._version: int | None = None
        self._scenario_name = session.scenario.name
        self._obstacle_ids: tuple[str, ...] | None = None
        self.last_download: tuple[str, bytes] | None = None
        """Filename and content of the last CSV handed out (also kept when no browser asked)."""
        self.last_saved: Path | None = None
        self._build()

    # --- building -----------------------------------------------------------------

    def _build(self) -> None:
        gui = self._server.gui
        sc = self._session.scenario
        gui.configure_theme(control_width="large")
        self.status = gui.add_markdown("")

        with gui.add_folder("Scenario"):
            self.picker = gui.add_dropdown("Scenario", (sc.name,), initial_value=sc.name,
                                           hint="Loads the scenario file (the folder is re-read every few s)")
            self.reload_button = gui.add_button(
                "Reload file", hint="Loads the picked scenario's file again, dropping the edits")
            self.save_name = gui.add_text("Save as", f"{sc.name}-edited")
            self.save_button = gui.add_button("Save scenario",
                                              hint="Writes the edited scene as a scenario file")

        with gui.add_folder("Run"):
            self.run_buttons = gui.add_button_group("Run", ("Play", "Pause", "Step", "Reset"))
            self.time_scale = gui.add_slider("Time scale", 0.1, 10.0, 0.1, 1.0,
                                             marks=((0.1, "0.1x"), (1.0, "1x"), (5.0, "5x"), (10.0, "10x")))
            self.download = gui.add_button("Download trajectory (CSV)")

        with gui.add_folder("Readouts"):
            self.readouts = gui.add_markdown("")
            self.events = gui.add_markdown("")

        with gui.add_folder("Plots"):
            empty = (np.zeros(1), np.zeros(1))
            x_scale = {"x": uplot.Scale(time=False, auto=True)}
            self.plot_speed = gui.add_uplot(
                (np.zeros(1),) * 3,
                (uplot.Series(label="t [s]"), uplot.Series(label="v [m/s]", stroke="#3c82f0", width=2),
                 uplot.Series(label="v cmd", stroke="#999999", width=1, dash=(4.0, 4.0))),
                title="Speed v [m/s]", scales=x_scale, aspect=2.0)
            self.plot_rate = gui.add_uplot(
                (np.zeros(1),) * 3,
                (uplot.Series(label="t [s]"), uplot.Series(label="ω [deg/s]", stroke="#e12d3c", width=2),
                 uplot.Series(label="ω cmd", stroke="#999999", width=1, dash=(4.0, 4.0))),
                title="Heading rate ω [deg/s]", scales=x_scale, aspect=2.0)
            self.plot_angles = gui.add_uplot(
                (np.zeros(1),) * 4,
                (uplot.Series(label="t [s]"), uplot.Series(label="α", stroke="#e12d3c", width=2),
                 uplot.Series(label="β+", stroke="#3c82f0", width=1.5),
                 uplot.Series(label="β-", stroke="#28b45a", width=1.5)),
                title="α against β [deg]", scales=x_scale, aspect=2.0)
            self.plot_distance = gui.add_uplot(empty, (uplot.Series(label="t [s]"), uplot.Series(label="Dt")),
                                               title="Dt [m]", scales=x_scale, aspect=2.0)
        self._distance_series: tuple[str, ...] | None = None

        with gui.add_folder("Controller"):
            self.law = gui.add_dropdown("Law", LAWS, initial_value=sc.controller.law,
                                        hint="thanh2018: the paper's law; thanh2018-relative: its "
                                             "cones on relative velocities; apf: potential field; "
                                             "vo: velocity obstacles")
            self.law.on_update(self._on_law)
            self.ghost = gui.add_dropdown("Ghost law", (NO_GHOST, *LAWS), initial_value=NO_GHOST,
                                          hint="a second vehicle, drawn translucent, flying this "
                                               "law through the same scene from the start")
            self.ghost.on_update(self._on_ghost)
            self.controller: dict[str, viser.GuiSliderHandle[float]] = {}
            for label, field, lo, hi, step, deg in _CONTROLLER_FIELDS:
                value = getattr(sc.controller, field)
                shown = math.degrees(value) if deg else value
                slider = gui.add_slider(label, lo, hi, step, float(min(max(shown, lo), hi)))
                slider.on_update(self._make_controller_cb(field, deg))
                self.controller[field] = slider
            self.gains = gui.add_markdown("")

        with gui.add_folder("View", expand_by_default=False):
            self.vehicle_scale = gui.add_slider(
                "vehicle drawn ×", 1.0, 5.0, 0.5, 1.0,
                hint="Enlarges the vehicle mesh only; spheres and ranges stay true")

        with gui.add_folder("Edit"):
            ids = tuple(o.id for o in sc.obstacles) + (TARGET,)
            self.selected = gui.add_dropdown("Object", ids, initial_value=ids[0])
            self.edit_xy = gui.add_vector2("x, y [m]", (0.0, 0.0), step=0.1)
            self.edit_z = gui.add_number("height z [m]", 0.0, step=0.1)
            self.edit_radius = gui.add_slider("radius R_ob [m]", sc.controller.radius_min,
                                              sc.controller.radius_max, 0.05,
                                              float(sc.obstacles[0].radius) if sc.obstacles else 1.0)
            self.add_button = gui.add_button("Add obstacle", hint="Adds one ahead of the vehicle")
            self.remove_button = gui.add_button("Remove obstacle", color="red")

        self.picker.on_update(self._on_pick)
        self.save_button.on_click(self._on_save)
        self.reload_button.on_click(self._on_reload)
        self.run_buttons.on_click(self._on_run)
        self.time_scale.on_update(self._on_time_scale)
        self.download.on_click(self._on_download)
        self.selected.on_update(self._on_select)
        self.edit_xy.on_update(self._on_edit_position)
        self.edit_z.on_update(self._on_edit_position)
        self.edit_radius.on_update(self._on_edit_radius)
        self.add_button.on_click(self._on_add)
        self.remove_button.on_click(self._on_remove)

    # --- messages -----------------------------------------------------------------

    def report(self, message: str, client: viser.ClientHandle | None = None) -> None:
        """Show ``message`` on the status line for a few seconds (any thread), and
        as a notification to ``client`` unless it was just told the same."""
        now = time.monotonic()
        with self._lock:
            self._status = (message, now)
            repeat = self._notified is not None and self._notified[0] == message \
                and now - self._notified[1] < _STATUS_SECONDS
            if client is not None and not repeat:
                self._notified = (message, now)
        if client is not None and not repeat:
            try:
                client.add_notification("quadavoid", message, auto_close_seconds=6.0, color="red")
            except Exception:  # a client that just left
                pass

    def _fail(self, exc: Exception, event: Any = None) -> None:
        self.report(f"⚠ {exc}", getattr(event, "client", None))

    def request_scan(self) -> None:
        """Re-read the scenarios folder at the next update (any thread)."""
        self._scan_requested = True

    @contextmanager
    def _syncing(self) -> Iterator[None]:
        # Assigning a handle's value runs its callbacks in this thread: mark them as ours.
        self._local.syncing = True
        try:
            yield
        finally:
            self._local.syncing = False

    def _ours(self) -> bool:
        return bool(getattr(self._local, "syncing", False))

    # --- callbacks (any thread) ---------------------------------------------------

    def _on_pick(self, event: viser.GuiEvent) -> None:
        if self._ours():
            return
        if self.picker.value != self._session.scenario.name:
            self._load_picked(event)

    def _on_reload(self, event: viser.GuiEvent) -> None:
        self._load_picked(event)

    def _load_picked(self, event: viser.GuiEvent) -> None:
        name = self.picker.value
        try:
            self._session.load(load_named_scenario(name, self._dir))
            self.report(f"Loaded {name}")
        except QuadavoidError as exc:
            self._fail(exc, event)
            self.request_scan()  # puts the picker back on the scenario that is loaded

    def _on_save(self, event: viser.GuiEvent) -> None:
        name = self.save_name.value.strip()
        try:
            sc = replace(self._session.scenario, name=name)
            self.last_saved = save_scenario(sc, self._dir)
            self.report(f"Saved {self.last_saved.name}")
            self.request_scan()
        except (QuadavoidError, OSError) as exc:
            self._fail(exc, event)

    def _on_run(self, event: viser.GuiEvent) -> None:
        choice = self.run_buttons.value
        s = self._session
        try:
            if choice == "Play":
                s.play()
            elif choice == "Pause":
                s.pause()
            elif choice == "Step":
                s.step(max(1, round(_STEP_SECONDS * s.scenario.sim.control_rate)))
            elif choice == "Reset":
                s.reset()
        except QuadavoidError as exc:
            self._fail(exc, event)

    def _on_time_scale(self, event: viser.GuiEvent) -> None:
        if self._ours():
            return
        try:
            self._session.set_time_scale(float(self.time_scale.value))
        except QuadavoidError as exc:
            self._fail(exc, event)

    def _on_download(self, event: viser.GuiEvent) -> None:
        traj = self._session.trajectory()
        name = f"{self._session.scenario.name}-trajectory.csv"
        content = trajectory_csv(traj).encode()  # the same export as the API and the CLI
        self.last_download = (name, content)
        client = getattr(event, "client", None)
        if client is not None:
            client.send_file_download(name, content, save_immediately=True)

    def _make_controller_cb(self, field: str, degrees: bool):
        def cb(event: viser.GuiEvent) -> None:
            if self._ours():
                return
            value = float(self.controller[field].value)
            value = math.radians(value) if degrees else value
            if math.isclose(getattr(self._session.scenario.controller, field), value, rel_tol=1e-9):
                return
            try:
                self._session.set_controller(**{field: value})
            except QuadavoidError as exc:
                self._fail(exc, event)

        return cb

    def _on_law(self, event: viser.GuiEvent) -> None:
        if self._ours() or self.law.value == self._session.scenario.controller.law:
            return
        try:
            self._session.set_controller(law=self.law.value)
        except QuadavoidError as exc:
            self._fail(exc, event)

    def _on_ghost(self, event: viser.GuiEvent) -> None:
        law = None if self.ghost.value == NO_GHOST else self.ghost.value
        if self._ours() or law == self._session.ghost_law:
            return
        try:
            self._session.set_ghost(law)
        except QuadavoidError as exc:
            self._fail(exc, event)

    def _on_select(self, event: viser.GuiEvent) -> None:
        if self._ours():
            return
        self._version = None  # refill the editor fields at the next update

    def _on_edit_position(self, event: viser.GuiEvent) -> None:
        if self._ours():
            return
        x, y = (float(c) for c in self.edit_xy.value)
        z = float(self.edit_z.value)
        which = self.selected.value
        try:
            if which == TARGET:
                self._session.set_target((x, y, z))
            else:
                self._session.set_obstacle(which, position=(x, y, z))
        except QuadavoidError as exc:
            self._fail(exc, event)
            self._version = None

    def _on_edit_radius(self, event: viser.GuiEvent) -> None:
        if self._ours():
            return
        which = self.selected.value
        if which == TARGET:
            return
        try:
            self._session.set_obstacle(which, radius=float(self.edit_radius.value))
        except QuadavoidError as exc:
            self._fail(exc, event)
            self._version = None

    def _on_add(self, event: viser.GuiEvent) -> None:
        st = self._session.state()
        sc = self._session.scenario
        ahead = min(sc.controller.d_detect, 6.0)
        heading = st.heading if math.isfinite(st.heading) else 0.0
        pos = (st.position[0] + ahead * math.cos(heading), st.position[1] + ahead * math.sin(heading),
               sc.target[2])
        radius = min(max(1.0, sc.controller.radius_min), sc.controller.radius_max)
        try:
            ob = self._session.add_obstacle(pos, radius)
            with self._lock:
                self._select_request = ob.id
            self.report(f"Added {ob.id}")
        except QuadavoidError as exc:
            self._fail(exc, event)

    def _on_remove(self, event: viser.GuiEvent) -> None:
        which = self.selected.value
        if which == TARGET:
            self.report("⚠ the target cannot be removed", getattr(event, "client", None))
            return
        try:
            self._session.remove_obstacle(which)
            self.report(f"Removed {which}")
        except (InvalidInput, NotFound) as exc:
            self._fail(exc, event)

    # --- drawing (the viewer's thread) --------------------------------------------

    def refresh_scenarios(self) -> None:
        """Re-read the scenarios folder into the picker."""
        self._scan_requested = False
        try:
            names = [e["name"] for e in list_scenarios(self._dir) if "error" not in e]
        except OSError:
            names = []
        current = self._session.scenario.name
        if current not in names:
            names.append(current)
        names = sorted(names)
        with self._syncing():
            if tuple(names) != tuple(self.picker.options):
                self.picker.options = names
            if self.picker.value != current:
                self.picker.value = current  # type: ignore[misc]  # viser types the generic handle's value read-only

    def update(self, state: SessionState, traj: Trajectory, *, scan: bool = False) -> None:
        """Bring readouts, plots and controls in line with the session (one thread only)."""
        if scan or self._scan_requested:
            self.refresh_scenarios()
        with self._syncing():
            self._update_status()
            if state.version != self._version:
                self._sync_controls(state)
            else:
                self._sync_selected(state)
            if not math.isclose(self.time_scale.value, state.time_scale):
                self.time_scale.value = round(state.time_scale, 1)  # type: ignore[misc]  # viser types the generic handle's value read-only
        self.readouts.content = self._readouts(state)
        self.events.content = self._events(state)
        self._update_plots(state, traj)

    def _update_status(self) -> None:
        with self._lock:
            status = self._status
        text = ""
        if status is not None and time.monotonic() - status[1] < _STATUS_SECONDS:
            text = status[0]
        if text != self._status_shown:
            self.status.content = text
            self._status_shown = text

    def _sync_controls(self, state: SessionState) -> None:
        self._version = state.version
        sc = self._session.scenario
        if sc.name != self._scenario_name:
            self._scenario_name = sc.name
            self.save_name.value = f"{sc.name}-edited"  # type: ignore[misc]  # viser types the generic handle's value read-only
        if self.law.value != sc.controller.law:
            self.law.value = sc.controller.law  # type: ignore[misc]  # viser types the generic handle's value read-only
        ghost = state.ghost.law if state.ghost is not None else NO_GHOST
        if self.ghost.value != ghost:
            self.ghost.value = ghost  # type: ignore[misc]  # viser types the generic handle's value read-only
        for _label, field, lo, hi, _step, deg in _CONTROLLER_FIELDS:
            value = getattr(sc.controller, field)
            shown = float(min(max(math.degrees(value) if deg else value, lo), hi))
            slider = self.controller[field]
            if not math.isclose(slider.value, shown, rel_tol=1e-9, abs_tol=1e-12):
                slider.value = shown  # type: ignore[misc]  # viser types the generic handle's value read-only
        bounds = gain_bounds(sc.controller, sc.vehicle)
        self.gains.content = ("Gains within eqs. 30-32." if bounds.ok else
                              "\n".join(f"⚠ {w}" for w in bounds.warnings))
        ids = tuple(o.id for o in state.obstacles)
        if ids != self._obstacle_ids:
            self._obstacle_ids = ids
            self.selected.options = ids + (TARGET,)
        with self._lock:
            request, self._select_request = self._select_request, None
        if request is not None and request in self.selected.options:
            self.selected.value = request  # type: ignore[misc]  # viser types the generic handle's value read-only
        self.edit_radius.min = sc.controller.radius_min
        self.edit_radius.max = sc.controller.radius_max
        self._sync_selected(state)

    def _sync_selected(self, state: SessionState) -> None:
        which = self.selected.value
        if which == TARGET:
            pos = state.target
            self.edit_radius.disabled = True
            self.remove_button.disabled = True
        else:
            try:
                ob = state.obstacle(which)
            except KeyError:
                return
            pos = ob.position
            self.edit_radius.disabled = False
            self.remove_button.disabled = False
            if not math.isclose(self.edit_radius.value, ob.radius):
                self.edit_radius.value = ob.radius  # type: ignore[misc]  # viser types the generic handle's value read-only
        xy = (round(pos[0], 3), round(pos[1], 3))
        if tuple(self.edit_xy.value) != xy:
            self.edit_xy.value = xy  # type: ignore[misc]  # viser types the generic handle's value read-only
        if self.edit_z.value != round(pos[2], 3):
            self.edit_z.value = round(pos[2], 3)  # type: ignore[misc]  # viser types the generic handle's value read-only

    def _readouts(self, state: SessionState) -> str:
        lines = []
        colliding = [o.id for o in state.obstacles if o.colliding]
        if colliding:
            lines.append(f"**⚠ COLLISION** inside the boundary sphere of {', '.join(colliding)}\n")
        run = "playing" if state.playing else "paused"
        outcome = f" · outcome **{state.outcome}**" if state.outcome else ""
        law = self._session.scenario.controller.law
        lines.append(f"**{state.scenario}** · law {law} · {run} at {state.time_scale:g}x{outcome}\n")
        g = state.ghost
        if g is not None:
            lines.append(f"ghost (translucent, purple trail): law {g.law} · {g.mode}"
                         + (f" · outcome **{g.outcome}**" if g.outcome else "")
                         + f" · least clearance {_fmt(g.min_clearance, ' m')}\n")
        tracked = f"{state.tracked} ({state.side})" if state.tracked else "–"
        rows = [
            ("t", _fmt(state.t, " s")),
            ("mode", state.mode),
            ("tracked", tracked),
            (f"Dt ({state.focus or '–'})", _fmt(state.distance, " m")),
            ("α", _fmt(state.alpha, "°", 1, degrees=True)),
            ("β", _fmt(state.beta, "°", 1, degrees=True)),
            ("e", _fmt(state.e, "°", 2, degrees=True)),
            ("v", f"{_fmt(state.speed, ' m/s')} (cmd {_fmt(state.speed_cmd, ' m/s')})"),
            ("ω", f"{_fmt(state.yaw_rate, '°/s', 1, degrees=True)} "
                  f"(cmd {_fmt(state.omega_cmd, '°/s', 1, degrees=True)})"),
            ("clearance", f"{'COLLISION' if colliding else _fmt(state.clearance, ' m')} "
                          f"(min {_fmt(state.min_clearance, ' m')})"),
        ]
        lines.append("| | |\n|---|---|")
        lines.extend(f"| {k} | {v} |" for k, v in rows)
        return "\n".join(lines)

    def _events(self, state: SessionState) -> str:
        if not state.events:
            return ""
        out = ["Events:"]
        for ev in state.events[-6:]:
            bits = [f"{ev.t:.2f} s {ev.type}"]
            if ev.obstacle:
                bits.append(ev.obstacle)
            if ev.side:
                bits.append(ev.side)
            if ev.distance is not None:
                bits.append(f"Dt {ev.distance:.2f} m")
            if ev.alpha_deg is not None:
                bits.append(f"α {ev.alpha_deg:.1f}°")
            out.append("- " + " ".join(bits))
        return "\n".join(out)

    def _update_plots(self, state: SessionState, traj: Trajectory) -> None:
        if len(traj) == 0:
            return
        idx = _decimate(traj)
        t = traj.t[idx]
        deg = np.degrees
        self.plot_speed.data = (t, _clean(traj.raw("speed")[idx]), _clean(traj.raw("speed_cmd")[idx]))
        self.plot_rate.data = (t, _clean(deg(traj.raw("yaw_rate")[idx])),
                               _clean(deg(traj.raw("omega_cmd")[idx])))
        alpha = deg(traj.raw("alpha")[idx])
        beta = np.abs(deg(traj.raw("beta")[idx]))
        # alpha and beta exist while an obstacle is in focus: plot those samples only.
        focus = np.isfinite(alpha) & np.isfinite(beta)
        if focus.any():
            self.plot_angles.data = (t[focus], alpha[focus], beta[focus], -beta[focus])
        ids = traj.obstacle_ids
        if ids != self._distance_series:
            series = [uplot.Series(label="t [s]")]
            series += [uplot.Series(label=f"Dt {oid}", stroke=_OBSTACLE_COLORS[k % len(_OBSTACLE_COLORS)],
                                    width=2) for k, oid in enumerate(ids)]
            series += [uplot.Series(label="D_active", stroke="#f5a014", width=1, dash=(4.0, 4.0)),
                       uplot.Series(label="D_detect", stroke="#3c82f0", width=1, dash=(4.0, 4.0))]
            self.plot_distance.series = tuple(series)
            self._distance_series = ids
        dist = [_clean(traj.distances[idx, k]) for k in range(len(ids))]
        self.plot_distance.data = (t, *dist, np.full_like(t, state.d_active), np.full_like(t, state.d_detect))
