"""The control panel: scenario picker, run controls, parameters, editor, readouts, plots.

A class per folder of the panel builds its handles and wires their callbacks beside
them; :class:`ControlPanel` composes the folders. Callbacks (viser's thread pool, or
the caller's thread when a test assigns ``handle.value``) only call session commands
and record messages, through one guard (a value the panel sets itself is no command)
and one error handler (every refused input is shown on the status line, naming the
field): :meth:`_Context.callback`. The viewer's drawing thread writes the panel's
handles in :meth:`ControlPanel.update`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

from ..core import LAWS, Scenario, Trajectory, gain_bounds
from ..errors import QuadavoidError
from ..export import flights_csv
from ..scenario_io import list_scenarios, load_named_scenario, save_scenario
from ..session import FRAME_RATE, LiveSession, SessionPublic
from .scene import CAMERA_PRESETS, LAYERS, STATE_COLORS
from .swarm import VehiclesFolder, object_names, parse_object

__all__ = ["ControlPanel", "TARGET", "NOTHING", "CLICK_MODES", "NO_GHOST"]

TARGET = "target"
"""The editor's name for the target, beside the obstacle ids."""
NOTHING = "(none)"
"""The editor's choice when nothing is selected."""
CLICK_MODES = {"selects": None, "adds an obstacle": "obstacle", "moves the target": "target",
               "adds a vehicle": "vehicle"}
"""What a click in the flight plane does, by the label of the choice."""
NO_GHOST = "none"
"""The ghost picker's choice for no ghost."""
GHOST_STROKE = "#6428be"
"""The ghost's colour in the plots (the scene's ghost colour)."""
_EVENTS_SHOWN = 8
_TITLE_CHARS = 48
"""Longest title shown in the picker."""
_CONFIRM_S = 6.0
"""How long the "fly on from here" button waits for its confirmation [s]."""
ENDINGS = {
    "arrived": "arrived at T", "collided": "collided", "stuck": "is stuck (no progress to T)",
    "timeout": "ran out of time",
}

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
    ("margin δ [deg]", "completion_margin", 0.05, 5.0, 0.05, True),
)

_OBSTACLE_COLORS = ("#e12d3c", "#3c82f0", "#28b45a", "#f5a014", "#8c46c8", "#14a0b4", "#c86414", "#646464")


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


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


def _on_grid(t: np.ndarray, traj: Trajectory, values: np.ndarray) -> np.ndarray:
    """``values`` (logged at ``traj.t``) at the times ``t`` [s]; NaN outside the flight."""
    if len(traj) == 0:
        return np.full(len(t), np.nan)
    out = np.interp(t, traj.t, values)
    out[(t < traj.t[0] - 1e-9) | (t > traj.t[-1] + 1e-9)] = np.nan
    return out


def _picker_label(name: str, title: str) -> str:
    if not title:
        return name
    short = title if len(title) <= _TITLE_CHARS else title[:_TITLE_CHARS - 1] + "…"
    return f"{name} · {short}"


def rounded(sc: Scenario) -> Scenario:
    """The scenario with positions and radii rounded to the millimetre (as saved)."""
    def mm(v: tuple[float, ...]) -> tuple[float, ...]:
        return tuple(round(float(c), 3) for c in v)

    obstacles = tuple(replace(o, position=mm(o.position), radius=round(float(o.radius), 3))  # type: ignore[arg-type]
                      for o in sc.obstacles)
    return replace(sc, start=mm(sc.start), target=mm(sc.target), obstacles=obstacles)  # type: ignore[arg-type]


class _Context:
    """What the panel's folders share: the session, the status line, the own-update guard
    and the error handler of every callback.

    Args:
        server: The viser server.
        session: The live session every control acts on.
        scenario_dir: The scenarios folder of the picker and of "Save".
    """

    def __init__(self, server: viser.ViserServer, session: LiveSession, scenario_dir: Path) -> None:
        self.gui = server.gui
        self.session = session
        self.dir = scenario_dir
        self.lock = threading.Lock()
        self._local = threading.local()
        self._status: tuple[str, float] | None = None
        self._notified: tuple[str, float] | None = None
        self.version: int | None = None
        """The session's version the editor fields were filled from; None: refill them."""
        self.revert: Callable[[], None] = lambda: None
        """Puts the edit fields back on the session's values (set by the panel)."""

    def report(self, message: str, client: viser.ClientHandle | None = None) -> None:
        """Show ``message`` on the status line for a few seconds (any thread), and
        as a notification to ``client`` unless it was just told the same."""
        now = time.monotonic()
        with self.lock:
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

    def status(self) -> str:
        """The status line's text now."""
        with self.lock:
            status = self._status
        if status is not None and time.monotonic() - status[1] < _STATUS_SECONDS:
            return status[0]
        return ""

    def fail(self, exc: Exception, event: Any = None) -> None:
        self.report(f"⚠ {exc}", getattr(event, "client", None))

    @contextmanager
    def syncing(self) -> Iterator[None]:
        """Assigning a handle's value runs its callbacks in this thread: mark them as ours."""
        self._local.syncing = True
        try:
            yield
        finally:
            self._local.syncing = False

    def ours(self) -> bool:
        return bool(getattr(self._local, "syncing", False))

    def callback(self, fn: Callable[[viser.GuiEvent], object], *, revert: bool = False,
                 guard: bool = True, errors: tuple[type[Exception], ...] = (QuadavoidError,),
                 ) -> Callable[[viser.GuiEvent], None]:
        """``fn`` as a handle's callback: skipped when the panel itself set the value
        (``guard``), a refusal shown on the status line naming the field, and with ``revert``
        the edit fields put back on the session's values."""

        def cb(event: viser.GuiEvent) -> None:
            if guard and self.ours():
                return
            try:
                fn(event)
            except errors as exc:
                self.fail(exc, event)
                if revert:
                    self.revert()

        return cb


class _ScenarioFolder:
    """Scenario: the picker, reload, the title and saving."""

    def __init__(self, ctx: _Context, sc: Scenario) -> None:
        self._ctx = ctx
        gui = ctx.gui
        self._scenario_name = sc.name
        self._names: dict[str, str] = {}
        """Picker label -> scenario name."""
        self._entries: dict[str, dict[str, Any]] = {}
        """The scenarios folder's listing by name, as last read."""
        self.scan_requested = True
        self.last_saved: Path | None = None
        with gui.add_folder("Scenario"):
            self.picker = gui.add_dropdown("Scenario", (sc.name,), initial_value=sc.name,
                                           hint="Loads the scenario file (the folder is re-read every few s)")
            self.reload_button = gui.add_button(
                "Reload file", hint="Loads the picked scenario's file again, dropping the edits")
            self.title = gui.add_text("Title", sc.title, hint="The scenario's title, saved with it")
            self.save_name = gui.add_text("Save as", f"{sc.name}-edited")
            self.save_button = gui.add_button("Save scenario",
                                              hint="Writes the edited scene as a scenario file")
        self.picker.on_update(ctx.callback(self._on_pick))
        self.reload_button.on_click(self._load_picked)
        self.title.on_update(ctx.callback(lambda _: ctx.session.set_title(self.title.value), revert=True))
        self.save_button.on_click(ctx.callback(self._on_save, errors=(QuadavoidError, OSError)))

    def picked_name(self) -> str:
        """The scenario name of the picker's choice (the picker shows "name · title")."""
        return self._names.get(self.picker.value, self.picker.value)

    def label_of(self, name: str) -> str:
        """The picker's label of scenario ``name``."""
        return next((label for label, n in self._names.items() if n == name), name)

    def _on_pick(self, event: viser.GuiEvent) -> None:
        if self.picked_name() != self._ctx.session.scenario.name:
            self._load_picked(event)

    def _load_picked(self, event: viser.GuiEvent) -> None:
        name = self.picked_name()
        try:
            self._ctx.session.load(load_named_scenario(name, self._ctx.dir))
            self._ctx.report(f"Loaded {name}")
        except QuadavoidError as exc:
            self._ctx.fail(exc, event)
            self.refresh()  # puts the picker back on the scenario that is loaded, now

    def _on_save(self, event: viser.GuiEvent) -> None:
        name = self.save_name.value.strip()
        sc = self._ctx.session.scenario
        title = sc.title
        source = self._entries.get(sc.name)
        if source is not None and title == source["title"] and len(sc.obstacles) != source["obstacles"]:
            # the file's title counted its obstacles: say that this one differs
            title = f"{title} (edited: {len(sc.obstacles)} obstacles)"
        sc = rounded(replace(sc, name=name, title=title))
        self.last_saved = save_scenario(sc, self._ctx.dir)
        self._ctx.report(f"Saved {self.last_saved.name}")
        self.scan_requested = True

    def refresh(self) -> None:
        """Re-read the scenarios folder into the picker."""
        self.scan_requested = False
        try:
            entries = {e["name"]: e for e in list_scenarios(self._ctx.dir) if "error" not in e}
        except OSError:
            entries = {}
        self._entries = entries
        sc = self._ctx.session.scenario
        titles = {name: e["title"] for name, e in entries.items()}
        titles.setdefault(sc.name, sc.title)
        names = {_picker_label(name, titles[name]): name for name in sorted(titles)}
        self._names = names
        current = self.label_of(sc.name)
        with self._ctx.syncing():
            if tuple(names) != tuple(self.picker.options):
                self.picker.options = tuple(names)
            if self.picker.value != current:
                self.picker.value = current  # type: ignore[misc]  # viser types the generic handle's value read-only

    def sync(self, sc: Scenario) -> None:
        if sc.name != self._scenario_name:
            self._scenario_name = sc.name
            self.save_name.value = f"{sc.name}-edited"  # type: ignore[misc]  # viser types the generic handle's value read-only
        if self.title.value != sc.title:
            self.title.value = sc.title  # type: ignore[misc]  # viser types the generic handle's value read-only


class _RunFolder:
    """Run: play / pause / step / reset, the timeline and its branch, the time scale, downloads."""

    def __init__(self, ctx: _Context) -> None:
        self._ctx = ctx
        gui = ctx.gui
        session = ctx.session
        self.last_download: tuple[str, bytes] | None = None
        """Filename and content of the last file handed out (also kept when no browser asked)."""
        self._branch_armed: float | None = None
        with gui.add_folder("Run"):
            self.run_buttons = gui.add_button_group("Run", ("Play", "Pause", "Step", "Reset"))
            self.timeline = gui.add_slider(
                "Time [s]", 0.0, 0.1, 1.0 / FRAME_RATE, 0.0,
                hint="Scrub the flown history (it pauses); Play goes back to the present")
            self.branch_button = gui.add_button(
                "Fly on from here", disabled=True,
                hint="Flies on from the scrubbed time with the scene as it is now (asks first)")
            self.time_scale = gui.add_slider("Time scale", 0.1, 10.0, 0.1, 1.0,
                                             marks=((0.1, "0.1x"), (1.0, "1x"), (5.0, "5x"), (10.0, "10x")))
            self.download = gui.add_button("Download trajectory (CSV)")
            self.download_mcap = gui.add_button(
                "Download for Foxglove (MCAP)",
                hint="The flight with the scene, the collision cones, plots and events")
        self.run_buttons.on_click(ctx.callback(self._on_run, guard=False))
        self.timeline.on_update(ctx.callback(lambda _: session.scrub(float(self.timeline.value))))
        self.branch_button.on_click(ctx.callback(self._on_branch, guard=False))
        self.time_scale.on_update(
            ctx.callback(lambda _: session.set_time_scale(float(self.time_scale.value))))
        self.download.on_click(self._on_download)
        self.download_mcap.on_click(self._on_download_mcap)

    def _on_run(self, event: viser.GuiEvent) -> None:
        choice = self.run_buttons.value
        s = self._ctx.session
        if choice == "Play":
            s.play()
        elif choice == "Pause":
            s.pause()
        elif choice == "Step":
            s.step(max(1, round(_STEP_SECONDS * s.scenario.sim.control_rate)))
        elif choice == "Reset":
            s.reset()

    def _on_branch(self, event: viser.GuiEvent) -> None:
        now = time.monotonic()
        st = self._ctx.session.state()
        if st.cursor is None:
            self._ctx.report("⚠ scrub the timeline to an earlier time first", getattr(event, "client", None))
            return
        if self._branch_armed is None or now - self._branch_armed > _CONFIRM_S:
            self._branch_armed = now
            self.branch_button.label = f"Confirm: fly on from t = {st.t:.2f} s"
            self._ctx.report(f"Press again to fly on from t = {st.t:.2f} s: the flight after it is dropped")
            return
        self._branch_armed = None
        self.branch_button.label = "Fly on from here"
        self._ctx.session.branch()
        self._ctx.session.play()
        self._ctx.report(f"Flying on from t = {st.t:.2f} s (a new branch)")

    def _hand_out(self, event: viser.GuiEvent, name: str, content: bytes) -> None:
        self.last_download = (name, content)
        client = getattr(event, "client", None)
        if client is not None:
            client.send_file_download(name, content, save_immediately=True)

    def _on_download(self, event: viser.GuiEvent) -> None:
        session = self._ctx.session
        flights = session.flights()  # the vehicle's, and the ghost's if one flies
        name = f"{session.scenario.name}-trajectory.csv"
        self._hand_out(event, name, flights_csv(flights).encode())  # the same export as the API's

    def _on_download_mcap(self, event: viser.GuiEvent) -> None:
        from ..mcap_export import mcap_bytes

        flights, sc = self._ctx.session.flights_with_scenario()
        content = mcap_bytes(sc, [(label, traj) for label, _, traj in flights],
                             self._ctx.session.state().events)  # the same export as the API's
        self._hand_out(event, f"{sc.name}-flight.mcap", content)

    def sync(self, state: SessionPublic) -> None:
        if not math.isclose(self.time_scale.value, state.time_scale):
            self.time_scale.value = round(state.time_scale, 1)  # type: ignore[misc]  # viser types the generic handle's value read-only
        lo = round(state.history_start, 2)
        hi = max(round(state.live_t, 2), lo + 0.01)
        if self.timeline.min != lo:
            self.timeline.min = lo
        if self.timeline.max != hi:
            self.timeline.max = hi
        # the time asked for while scrubbed (not the frame's, which would fight the slider)
        shown = min(max(round(state.cursor if state.cursor is not None else state.t, 2), lo), hi)
        if abs(self.timeline.value - shown) > 0.005:
            self.timeline.value = shown  # type: ignore[misc]  # viser types the generic handle's value read-only
        scrubbed = state.cursor is not None and not state.read_only
        if self.branch_button.disabled == scrubbed:
            self.branch_button.disabled = not scrubbed
        if not scrubbed and self._branch_armed is not None:
            self._branch_armed = None
            self.branch_button.label = "Fly on from here"


class _ReadoutsFolder:
    """Readouts: the flight's numbers and its events."""

    def __init__(self, ctx: _Context) -> None:
        with ctx.gui.add_folder("Readouts"):
            self.readouts = ctx.gui.add_markdown("")
            self.events = ctx.gui.add_markdown("")

    def sync(self, state: SessionPublic) -> None:
        self.readouts.content = self.readouts_text(state)
        self.events.content = self.events_text(state)

    @staticmethod
    def readouts_text(state: SessionPublic) -> str:
        lines = []
        colliding = [o.id for o in state.obstacles if o.colliding]
        if colliding:
            lines.append(f"**⚠ COLLISION** inside the boundary sphere of {', '.join(colliding)}\n")
        if state.warming:
            lines.append("**Preparing the simulation** (compiled after an install or an update: a minute "
                         "or two): the flight starts once it is ready\n")
        if state.replay is not None:
            lines.append(f"Replay of run **{state.replay}** (read-only: load a scenario to edit)\n")
        if state.cursor is not None:
            lines.append(f"Showing t = {state.t:.2f} s of {state.live_t:.2f} s: "
                         "Play returns to the present\n")
        elif state.ended and state.outcome and not state.playing:
            what = ("**The flight has ended**, both vehicles" if state.ghost is not None else
                    f"**The flight {ENDINGS.get(state.outcome, state.outcome)}**")
            lines.append(f"{what} at t = {state.t:.2f} s: Play flies it again from the start\n")
        run = "playing" if state.playing else "paused"
        outcome = f" · outcome **{state.outcome}**" if state.outcome else ""
        title = f" ({state.title})" if state.title else ""
        lines.append(f"**{state.scenario}**{title} · law **{state.law}** · {run} at "
                     f"{state.time_scale:g}x{outcome}\n")
        tracked = f"{state.tracked} ({state.side})" if state.tracked else "–"
        g = state.ghost
        rows = [
            ("t", _fmt(state.t, " s"), ""),
            ("mode", state.mode, g.mode if g else ""),
            ("outcome", state.outcome or "–", (g.outcome or "–") if g else ""),
            ("tracked", tracked, "–"),
            (f"Dt ({state.focus or '–'})", _fmt(state.distance, " m"), "–"),
            ("α", _fmt(state.alpha, "°", 1, degrees=True), "–"),
            ("β", _fmt(state.beta, "°", 1, degrees=True), "–"),
            ("e", _fmt(state.e, "°", 2, degrees=True), "–"),
            ("v", f"{_fmt(state.speed, ' m/s')} (cmd {_fmt(state.speed_cmd, ' m/s')})",
             _fmt(g.speed, " m/s") if g else ""),
            ("ω", f"{_fmt(state.yaw_rate, '°/s', 1, degrees=True)} "
                  f"(cmd {_fmt(state.omega_cmd, '°/s', 1, degrees=True)})",
             _fmt(g.yaw_rate, "°/s", 1, degrees=True) if g else ""),
            ("clearance", f"{'COLLISION' if colliding else _fmt(state.clearance, ' m')} "
                          f"(min {_fmt(state.min_clearance, ' m')})",
             f"{_fmt(g.clearance, ' m')} (min {_fmt(g.min_clearance, ' m')})" if g else ""),
        ]
        if g is None:
            lines.append("| | |\n|---|---|")
            lines.extend(f"| {k} | {v} |" for k, v, _ in rows if k != "outcome")
        else:
            lines.append(f"| | vehicle · {state.law} | ghost · {g.law} (translucent) |\n|---|---|---|")
            lines.extend(f"| {k} | {v} | {w} |" for k, v, w in rows)
        return "\n".join(lines)

    @staticmethod
    def events_text(state: SessionPublic) -> str:
        if not state.events:
            return "Events: none yet"
        n = len(state.events)
        shown = state.events[-_EVENTS_SHOWN:]
        head = f"Events ({n}):" if n <= _EVENTS_SHOWN else \
            f"Events: the last {len(shown)} of {n} (all of them in GET /api/session):"
        out = [head]
        for ev in shown:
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


class _PlotsFolder:
    """Plots: speed, heading rate, alpha against beta and the distances, the ghost's too."""

    def __init__(self, ctx: _Context) -> None:
        gui = ctx.gui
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
        self._vehicle_series: tuple[str, str | None] | None = None
        self._x_range: tuple[float, float] | None = None

    def sync(self, state: SessionPublic, traj: Trajectory, ghost: Trajectory | None) -> None:
        # The time axis spans the flight (to the present, or to its end); while scrubbed the
        # lines stop at the time shown, which is the plots' cursor.
        t_end = max(state.live_t, state.t, 0.1)
        x_range = (float(state.history_start), float(t_end))
        if x_range != self._x_range:
            self._x_range = x_range
            scales = {"x": uplot.Scale(time=False, auto=False, range=x_range)}
            for plot in (self.plot_speed, self.plot_rate, self.plot_angles, self.plot_distance):
                plot.scales = scales
        self._set_vehicle_series(state.law, state.ghost.law if state.ghost is not None else None)
        extra = 0 if ghost is None else 1
        if len(traj) == 0:
            # a new flight (reset, load): nothing flown yet, so nothing from the last one
            self.plot_speed.data = (np.zeros(0),) * (3 + extra)
            self.plot_rate.data = (np.zeros(0),) * (3 + extra)
            self.plot_angles.data = (np.zeros(0),) * 4
            self.plot_distance.data = (np.zeros(0),) * (3 + len(traj.obstacle_ids))
            self._set_distance_series(traj.obstacle_ids)
            return
        deg = np.degrees
        # speed and heading rate of both vehicles on one time axis: the longer flight's (each
        # stops at its own outcome; both are logged at the same instants)
        ref = traj if ghost is None or len(ghost) == 0 or ghost.t[-1] <= traj.t[-1] else ghost
        t = ref.t[_decimate(ref)]
        speed = [_on_grid(t, traj, traj.raw("speed")), _on_grid(t, traj, traj.raw("speed_cmd"))]
        rate = [_on_grid(t, traj, deg(traj.raw("yaw_rate"))), _on_grid(t, traj, deg(traj.raw("omega_cmd")))]
        if ghost is not None:
            speed.append(_on_grid(t, ghost, ghost.raw("speed")))
            rate.append(_on_grid(t, ghost, deg(ghost.raw("yaw_rate"))))
        self.plot_speed.data = (t, *(_clean(a) for a in speed))
        self.plot_rate.data = (t, *(_clean(a) for a in rate))
        idx = _decimate(traj)
        t = traj.t[idx]
        alpha = deg(traj.raw("alpha")[idx])
        beta = np.abs(deg(traj.raw("beta")[idx]))
        # alpha and beta exist while an obstacle is in focus: plot those samples only.
        focus = np.isfinite(alpha) & np.isfinite(beta)
        self.plot_angles.data = (t[focus], alpha[focus], beta[focus], -beta[focus])
        ids = traj.obstacle_ids
        self._set_distance_series(ids)
        dist = [_clean(traj.distances[idx, k]) for k in range(len(ids))]
        self.plot_distance.data = (t, *dist, np.full_like(t, state.d_active), np.full_like(t, state.d_detect))

    def _set_vehicle_series(self, law: str, ghost: str | None) -> None:
        """Name each vehicle's lines by its law in the speed and heading-rate plots."""
        if (law, ghost) == self._vehicle_series:
            return
        self._vehicle_series = (law, ghost)
        g = [uplot.Series(label=f"ghost · {ghost}", stroke=GHOST_STROKE, width=2)] if ghost else []
        self.plot_speed.series = (
            uplot.Series(label="t [s]"), uplot.Series(label=f"v · {law}", stroke="#3c82f0", width=2),
            uplot.Series(label="v cmd", stroke="#999999", width=1, dash=(4.0, 4.0)), *g)
        self.plot_rate.series = (
            uplot.Series(label="t [s]"), uplot.Series(label=f"ω · {law}", stroke="#e12d3c", width=2),
            uplot.Series(label="ω cmd", stroke="#999999", width=1, dash=(4.0, 4.0)), *g)
        suffix = f" · {law}" if ghost else ""
        self.plot_angles.title = f"α against β [deg]{suffix}"
        self.plot_distance.title = f"Dt [m]{suffix}"

    def _set_distance_series(self, ids: tuple[str, ...]) -> None:
        if ids == self._distance_series:
            return
        series = [uplot.Series(label="t [s]")]
        series += [uplot.Series(label=f"Dt {oid}", stroke=_OBSTACLE_COLORS[k % len(_OBSTACLE_COLORS)],
                                width=2) for k, oid in enumerate(ids)]
        series += [uplot.Series(label="D_active", stroke="#f5a014", width=1, dash=(4.0, 4.0)),
                   uplot.Series(label="D_detect", stroke=_hex(STATE_COLORS["detected"]), width=1,
                                dash=(4.0, 4.0))]
        self.plot_distance.series = tuple(series)
        self._distance_series = ids


class _ControllerFolder:
    """Controller: the law, the ghost's law, the gains and ranges, and the gain bounds."""

    def __init__(self, ctx: _Context, sc: Scenario) -> None:
        self._ctx = ctx
        gui = ctx.gui
        with gui.add_folder("Controller"):
            self.law = gui.add_dropdown(
                "Law", LAWS, initial_value=sc.controller.law,
                hint="thanh2018: the paper's law; thanh2018-relative: its cones on the velocity "
                     "relative to each obstacle; apf: potential field; vo: velocity obstacles")
            self.ghost = gui.add_dropdown(
                "Ghost law", (NO_GHOST, *LAWS), initial_value=NO_GHOST,
                hint="A second vehicle, drawn translucent with its own trail, flies this law "
                     "through the same scene at the same time (both start again from the start)")
            self.controller: dict[str, viser.GuiSliderHandle[float]] = {}
            for label, field, lo, hi, step, deg in _CONTROLLER_FIELDS:
                value = getattr(sc.controller, field)
                shown = math.degrees(value) if deg else value
                slider = gui.add_slider(label, lo, hi, step, float(min(max(shown, lo), hi)))
                slider.on_update(ctx.callback(self._make_slider_cb(field, deg)))
                self.controller[field] = slider
            self.gains = gui.add_markdown("")
        self.law.on_update(ctx.callback(self._on_law, revert=True))
        self.ghost.on_update(ctx.callback(self._on_ghost, revert=True))

    def _on_law(self, event: viser.GuiEvent) -> None:
        if self.law.value != self._ctx.session.scenario.controller.law:
            self._ctx.session.set_controller(law=self.law.value)

    def _on_ghost(self, event: viser.GuiEvent) -> None:
        law = None if self.ghost.value == NO_GHOST else self.ghost.value
        if law == self._ctx.session.ghost_law:
            return
        self._ctx.session.set_ghost(law)
        self._ctx.report(f"Ghost flying {law} beside the vehicle, both from the start" if law else
                         "Ghost removed")

    def _make_slider_cb(self, field: str, degrees: bool) -> Callable[[viser.GuiEvent], None]:
        def cb(event: viser.GuiEvent) -> None:
            value = float(self.controller[field].value)
            value = math.radians(value) if degrees else value
            if not math.isclose(getattr(self._ctx.session.scenario.controller, field), value, rel_tol=1e-9):
                self._ctx.session.set_controller(**{field: value})

        return cb

    def sync(self, sc: Scenario, state: SessionPublic) -> None:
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


class _ViewFolder:
    """View: the camera presets, the layers drawn and the vehicle's drawn size (the viewer
    wires the camera and the scene reads the others at each frame)."""

    def __init__(self, ctx: _Context) -> None:
        gui = ctx.gui
        with gui.add_folder("View"):
            self.camera = gui.add_button_group("Camera", CAMERA_PRESETS)
            self.layers = {name: gui.add_checkbox(name, True) for name in LAYERS}
            self.vehicle_scale = gui.add_slider(
                "vehicle drawn ×", 1.0, 5.0, 0.5, 1.0,
                hint="Enlarges the vehicle mesh only; spheres and ranges stay true")


class _EditFolder:
    """Edit: undo / redo, what a click does, the selected object's fields, add and remove."""

    def __init__(self, ctx: _Context, sc: Scenario) -> None:
        self._ctx = ctx
        gui = ctx.gui
        session = ctx.session
        self._obstacle_ids: tuple[str, ...] | None = None
        self._select_request: str | None = None
        with gui.add_folder("Edit"):
            self.undo_button = gui.add_button("Undo", disabled=True, hint="Takes back the last edit")
            self.redo_button = gui.add_button("Redo", disabled=True, hint="Makes the last undone edit again")
            self.click_mode = gui.add_dropdown(
                "Click in the plane", tuple(CLICK_MODES), initial_value="selects",
                hint="A click on an object selects it (its handle appears; Escape deselects); "
                     "on empty ground it deselects, or places an obstacle or the target")
            ids = (NOTHING,) + tuple(o.id for o in sc.obstacles) + (TARGET,)
            self.selected = gui.add_dropdown("Object", ids, initial_value=NOTHING,
                                             hint="An obstacle, the target, or in a scene of several "
                                                  "vehicles a vehicle's start or target")
            self.edit_xy = gui.add_vector2("x, y [m]", (0.0, 0.0), step=0.1)
            self.edit_z = gui.add_number("height z [m]", 0.0, step=0.1)
            self.edit_radius = gui.add_slider("radius R_ob [m]", sc.controller.radius_min,
                                              sc.controller.radius_max, 0.05,
                                              float(sc.obstacles[0].radius) if sc.obstacles else 1.0)
            self.add_button = gui.add_button("Add obstacle", hint="Adds one ahead of the vehicle")
            self.remove_button = gui.add_button("Remove obstacle", color="red")
        self.undo_button.on_click(ctx.callback(lambda _: session.undo(), guard=False))
        self.redo_button.on_click(ctx.callback(lambda _: session.redo(), guard=False))
        self.selected.on_update(ctx.callback(self._on_select))
        self.edit_xy.on_update(ctx.callback(self._on_edit_position, revert=True))
        self.edit_z.on_update(ctx.callback(self._on_edit_position, revert=True))
        self.edit_radius.on_update(ctx.callback(self._on_edit_radius, revert=True))
        self.add_button.on_click(ctx.callback(self._on_add, guard=False))
        self.remove_button.on_click(ctx.callback(self._on_remove, guard=False))

    def request_select(self, name: str | None) -> None:
        """Select an obstacle, the target, or nothing (None) at the next update (any thread)."""
        with self._ctx.lock:
            self._select_request = name if name is not None else NOTHING
        self._ctx.version = None

    def _on_select(self, event: viser.GuiEvent) -> None:
        self._ctx.version = None  # refill the editor fields at the next update

    def _on_edit_position(self, event: viser.GuiEvent) -> None:
        x, y = (float(c) for c in self.edit_xy.value)
        z = float(self.edit_z.value)
        which = self.selected.value
        if which == NOTHING:
            return
        vehicle = parse_object(which)
        if which == TARGET:
            self._ctx.session.set_target((x, y, z))
        elif vehicle is not None:
            at = (x, y, z)
            self._ctx.session.set_vehicle(vehicle[1], start=at if vehicle[0] == "start" else None,
                                          target=at if vehicle[0] == "target" else None)
        else:
            self._ctx.session.set_obstacle(which, position=(x, y, z))

    def _on_edit_radius(self, event: viser.GuiEvent) -> None:
        which = self.selected.value
        if which not in (TARGET, NOTHING) and parse_object(which) is None:
            self._ctx.session.set_obstacle(which, radius=float(self.edit_radius.value),
                                           group=f"radius:{which}")

    def _on_add(self, event: viser.GuiEvent) -> None:
        session = self._ctx.session
        st = session.state()
        sc = session.scenario
        ahead = min(sc.controller.d_detect, 6.0)
        heading = st.heading if math.isfinite(st.heading) else 0.0
        pos = (st.position[0] + ahead * math.cos(heading), st.position[1] + ahead * math.sin(heading),
               sc.target[2])
        radius = min(max(1.0, sc.controller.radius_min), sc.controller.radius_max)
        ob = session.add_obstacle(pos, radius)
        with self._ctx.lock:
            self._select_request = ob.id
        self._ctx.report(f"Added {ob.id}")

    def _on_remove(self, event: viser.GuiEvent) -> None:
        which = self.selected.value
        if which in (TARGET, NOTHING):
            self._ctx.report("⚠ select an obstacle to remove" if which == NOTHING else
                             "⚠ the target cannot be removed", getattr(event, "client", None))
            return
        vehicle = parse_object(which)
        if vehicle is not None:
            self._ctx.session.remove_vehicle(vehicle[1])
            self._ctx.report(f"Removed vehicle {vehicle[1]}")
            return
        self._ctx.session.remove_obstacle(which)
        self._ctx.report(f"Removed {which}")

    def sync_history(self, state: SessionPublic) -> None:
        editable = not state.read_only
        if self.undo_button.disabled == (editable and state.can_undo):
            self.undo_button.disabled = not (editable and state.can_undo)
        if self.redo_button.disabled == (editable and state.can_redo):
            self.redo_button.disabled = not (editable and state.can_redo)

    def sync_objects(self, sc: Scenario, state: SessionPublic) -> None:
        """The objects to pick from (the scene changed), the selection asked for, and the
        selected one's fields."""
        ids = tuple(o.id for o in sc.obstacles) + (TARGET,) + object_names(state)
        if ids != self._obstacle_ids:
            self._obstacle_ids = ids
            self.selected.options = (NOTHING,) + ids
        with self._ctx.lock:
            request, self._select_request = self._select_request, None
        if request is not None and request in self.selected.options:
            self.selected.value = request  # type: ignore[misc]  # viser types the generic handle's value read-only
        if self.selected.value not in self.selected.options:
            self.selected.value = NOTHING  # type: ignore[misc]  # viser types the generic handle's value read-only
        self.edit_radius.min = sc.controller.radius_min
        self.edit_radius.max = sc.controller.radius_max
        self.sync_selected(state, force=True)

    def sync_selected(self, state: SessionPublic, force: bool = False) -> None:
        which = self.selected.value
        sc = self._ctx.session.scenario  # the editor edits the present, also while scrubbed
        editable = not state.read_only
        if which == NOTHING:
            for h in (self.edit_xy, self.edit_z, self.edit_radius, self.remove_button):
                h.disabled = True
            return
        vehicle = parse_object(which)
        if which == TARGET:
            pos = sc.target
            self.edit_radius.disabled = True
            self.remove_button.disabled = True
        elif vehicle is not None:
            v = next((v for v in sc.vehicles if v.id == vehicle[1]), None)
            if v is None:
                return
            pos = getattr(v, vehicle[0])
            self.edit_radius.disabled = True
            self.remove_button.disabled = not editable
        else:
            try:
                ob = sc.obstacle(which)
            except KeyError:
                return
            pos = ob.position
            self.edit_radius.disabled = not editable
            self.remove_button.disabled = not editable
            if force or not math.isclose(self.edit_radius.value, ob.radius):
                if self.edit_radius.value != ob.radius:
                    self.edit_radius.value = ob.radius  # type: ignore[misc]  # viser types the generic handle's value read-only
        self.edit_xy.disabled = self.edit_z.disabled = not editable
        xy = (round(pos[0], 3), round(pos[1], 3))
        if tuple(self.edit_xy.value) != xy:
            self.edit_xy.value = xy  # type: ignore[misc]  # viser types the generic handle's value read-only
        if self.edit_z.value != round(pos[2], 3):
            self.edit_z.value = round(pos[2], 3)  # type: ignore[misc]  # viser types the generic handle's value read-only

    def selected_object(self) -> str | None:
        """The selected obstacle id or "target"; None when nothing is selected."""
        which = self.selected.value
        return None if which == NOTHING else which


class ControlPanel:
    """The GUI of one viser server, driving one live session: a folder each (scenario, run,
    readouts, plots, controller, view, edit), each building its handles and wiring their
    callbacks; this class composes them and brings them in line with the session.

    Args:
        server: The viser server.
        session: The live session every control acts on.
        scenario_dir: The scenarios folder of the picker and of "Save".
    """

    def __init__(self, server: viser.ViserServer, session: LiveSession, scenario_dir: Path) -> None:
        self._session = session
        self._ctx = ctx = _Context(server, session, scenario_dir)
        sc = session.scenario
        server.gui.configure_theme(control_width="large")
        self.status = server.gui.add_markdown("")
        self._status_shown: str | None = None
        self.scenario_folder = _ScenarioFolder(ctx, sc)
        self.run = _RunFolder(ctx)
        self.readout = _ReadoutsFolder(ctx)
        self.plots = _PlotsFolder(ctx)
        self.control = _ControllerFolder(ctx, sc)
        self.view = _ViewFolder(ctx)
        self.edit = _EditFolder(ctx, sc)
        self.vehicles = VehiclesFolder(server.gui, session, ctx.callback, ctx.report)
        ctx.revert = self._revert
        f, r, o, p, c, v, e = (self.scenario_folder, self.run, self.readout, self.plots, self.control,
                               self.view, self.edit)
        # the handles by their names, for the viewer and the tests
        self.picker, self.reload_button, self.title = f.picker, f.reload_button, f.title
        self.save_name, self.save_button = f.save_name, f.save_button
        self.run_buttons, self.timeline, self.branch_button = r.run_buttons, r.timeline, r.branch_button
        self.time_scale, self.download, self.download_mcap = r.time_scale, r.download, r.download_mcap
        self.readouts, self.events = o.readouts, o.events
        self.plot_speed, self.plot_rate = p.plot_speed, p.plot_rate
        self.plot_angles, self.plot_distance = p.plot_angles, p.plot_distance
        self.law, self.ghost, self.controller, self.gains = c.law, c.ghost, c.controller, c.gains
        self.camera, self.layers, self.vehicle_scale = v.camera, v.layers, v.vehicle_scale
        self.undo_button, self.redo_button, self.click_mode = e.undo_button, e.redo_button, e.click_mode
        self.selected, self.edit_xy, self.edit_z = e.selected, e.edit_xy, e.edit_z
        self.edit_radius, self.add_button, self.remove_button = e.edit_radius, e.add_button, e.remove_button

    @property
    def last_download(self) -> tuple[str, bytes] | None:
        """Filename and content of the last file handed out (also kept when no browser asked)."""
        return self.run.last_download

    @property
    def last_saved(self) -> Path | None:
        return self.scenario_folder.last_saved

    def status_text(self) -> str:
        """What the status line says now (also before the next frame shows it)."""
        return self._ctx.status()

    @property
    def scenario_names(self) -> list[str]:
        """The scenarios the picker offers."""
        return list(self.scenario_folder._names.values())

    def report(self, message: str, client: viser.ClientHandle | None = None) -> None:
        """Show ``message`` on the status line for a few seconds (any thread), and
        as a notification to ``client`` unless it was just told the same."""
        self._ctx.report(message, client)

    def request_scan(self) -> None:
        """Re-read the scenarios folder at the next update (any thread)."""
        self.scenario_folder.scan_requested = True

    def request_select(self, name: str | None) -> None:
        """Select an obstacle, the target, or nothing (None) at the next update (any thread)."""
        self.edit.request_select(name)

    def picked_name(self) -> str:
        return self.scenario_folder.picked_name()

    def label_of(self, name: str) -> str:
        return self.scenario_folder.label_of(name)

    def refresh_scenarios(self) -> None:
        """Re-read the scenarios folder into the picker."""
        self.scenario_folder.refresh()

    def selected_object(self) -> str | None:
        """The selected obstacle id or "target"; None when nothing is selected."""
        return self.edit.selected_object()

    def _events(self, state: SessionPublic) -> str:
        return self.readout.events_text(state)

    def _revert(self) -> None:
        """Put the edit fields back on the session's values at once (a refused entry)."""
        state = self._session.state()
        with self._ctx.syncing():
            self.edit.sync_selected(state, force=True)
            if self.title.value != self._session.scenario.title:
                self.title.value = self._session.scenario.title  # type: ignore[misc]  # viser types the generic handle's value read-only
        self._ctx.version = None

    def update(self, state: SessionPublic, traj: Trajectory, ghost_traj: Trajectory | None = None, *,
               scan: bool = False) -> None:
        """Bring readouts, plots and controls in line with the session (one thread only).

        Args:
            state: What is shown (the present, or the scrubbed time).
            traj: The flown trajectory up to ``state.t``.
            ghost_traj: The ghost's, if one flies.
        """
        if scan or self.scenario_folder.scan_requested:
            self.refresh_scenarios()
        with self._ctx.syncing():
            text = self._ctx.status()
            if text != self._status_shown:
                self.status.content = text
                self._status_shown = text
            if state.version != self._ctx.version:
                self._ctx.version = state.version
                sc = self._session.scenario
                self.scenario_folder.sync(sc)
                self.control.sync(sc, state)
                self.edit.sync_objects(sc, state)
            else:
                self.edit.sync_selected(state)
            self.run.sync(state)
            self.edit.sync_history(state)
            self.vehicles.sync(state)
        self.readout.sync(state)
        self.plots.sync(state, traj, ghost_traj if state.ghost is not None else None)
