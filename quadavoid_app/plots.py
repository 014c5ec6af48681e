"""The paper's figure set for one run, as PNG files (figs. 8-39 of Thanh et al. 2018).

:func:`plot_run` draws eight figures from a :class:`~quadavoid_app.core.RunResult`:
the path in 2D and 3D, Dt to each obstacle, heading rate, alpha against beta,
tracking error e, speed and attitude. The time plots carry the paper's three
areas: area 1 before the first activation, area 2 while alpha tracks beta
(activation to leaving the cone), area 3 after it.

matplotlib lives here and nowhere else: the core never imports it. Figures are
built on :class:`matplotlib.figure.Figure` with the Agg canvas, never through
pyplot, so no global figure list grows and plotting is safe from any thread.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.transforms import blended_transform_factory

from .core.params import ControllerParams

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .core import RunResult, Scenario, Trajectory

__all__ = ["plot_run", "FIGURE_FILES", "moving_track"]

FIGURE_FILES: tuple[str, ...] = (
    "path_2d.png",
    "path_3d.png",
    "distance.png",
    "heading_rate.png",
    "alpha_beta.png",
    "tracking_error.png",
    "speed.png",
    "attitude.png",
)
"""File names written by :func:`plot_run`, in the order of the returned paths."""

_SIZE_IN = (8.0, 5.0)
"""Figure size of the time plots in [in]."""
_FIGSIZE_IN = {"path_2d.png": (7.5, 7.5), "path_3d.png": (7.5, 7.5), "attitude.png": (8.0, 6.5)}
"""Sizes of the other figures in [in]."""
_DPI = 120
"""Resolution of the PNG files in [dots/in]."""

# Event markers on the path: (marker, colour, label) per event type.
_EVENT_STYLE: dict[str, tuple[str, str, str]] = {
    "activate": ("o", "tab:orange", "activate"),
    "leave_cone": ("s", "tab:purple", "leave cone"),
    "complete": ("D", "tab:green", "complete"),
    "arrive": ("*", "tab:red", "arrive"),
    "collision": ("X", "black", "collision"),
    "stuck": ("P", "tab:brown", "stuck"),
    "follow": ("v", "tab:pink", "follow"),
    "leave_follow": ("^", "tab:pink", "leave follow"),
}
# The events that bound the paper's areas, marked on every time plot.
_AREA_EVENTS = ("activate", "leave_cone", "complete")
_OBSTACLE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                     "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


@dataclass(frozen=True)
class _Refs:
    """Reference values for the plots, from the scenario or the paper's defaults."""

    d_detect: float
    """D_detect in [m]."""
    d_active: float
    """D_active in [m]."""
    omega_max_deg: float
    """omega_max in [deg/s]."""
    v_max: float
    """v_max in [m/s]."""
    start: tuple[float, float, float]
    """Start position in [m] (the first sample without a scenario)."""
    target: tuple[float, float, float] | None
    """Target position in [m]; None without a scenario."""
    obstacles: tuple[tuple[str, tuple[float, float, float], float, float], ...]
    """(id, centre [m], R_ob [m], boundary radius R = R_mc + R_ob [m]) per obstacle;
    empty without a scenario."""
    title: str
    """Run name (and scenario title) for the figure titles."""


def plot_run(result: RunResult, out_dir: str | os.PathLike[str],
             scenario: Scenario | None = None) -> list[str]:
    """Write the paper's figure set for one run as PNG files; return their paths.

    Args:
        result: The run, from :func:`~quadavoid_app.core.simulate`.
        out_dir: Folder for the files; created if missing.
        scenario: The scenario that was run. Without it the obstacle shapes and
            boundary radii are left out and the reference lines (D_detect,
            D_active, omega_max, v_max) take the paper's defaults.

    Returns:
        The paths of the files named in :data:`FIGURE_FILES`, in that order.
    """
    traj = result.trajectory
    if len(traj) == 0:
        raise ValueError("the run has no trajectory samples to plot (was it run with log=False?)")
    os.makedirs(out_dir, exist_ok=True)
    refs = _refs(result, scenario)
    drawers: tuple[Callable[[Figure, RunResult, _Refs], None], ...] = (
        _path_2d, _path_3d, _distance, _heading_rate, _alpha_beta, _tracking_error,
        _speed, _attitude,
    )
    paths = []
    for name, draw in zip(FIGURE_FILES, drawers, strict=True):
        fig = Figure(figsize=_FIGSIZE_IN.get(name, _SIZE_IN), dpi=_DPI)
        FigureCanvasAgg(fig)
        draw(fig, result, refs)
        path = os.path.join(os.fspath(out_dir), name)
        fig.savefig(path, dpi=_DPI)
        paths.append(path)
    return paths


def _refs(result: RunResult, scenario: Scenario | None) -> _Refs:
    traj = result.trajectory
    if scenario is None:
        c = ControllerParams()
        start = (float(traj.raw("x")[0]), float(traj.raw("y")[0]), float(traj.raw("z")[0]))
        return _Refs(c.d_detect, c.d_active, math.degrees(c.max_yaw_rate), c.max_speed,
                     start, None, (), result.scenario)
    c = scenario.controller
    r_mc = scenario.vehicle.radius
    obstacles = tuple((ob.id, ob.position, ob.radius, r_mc + ob.radius) for ob in scenario.obstacles)
    title = f"{result.scenario}: {scenario.title}" if scenario.title else result.scenario
    return _Refs(c.d_detect, c.d_active, math.degrees(c.max_yaw_rate), c.max_speed,
                 scenario.start, scenario.target, obstacles, title)


def _colour(k: int) -> str:
    return _OBSTACLE_COLOURS[k % len(_OBSTACLE_COLOURS)]


def _first_events(result: RunResult) -> dict[str, float]:
    """Time in [s] of the first event of each area-bounding type."""
    out: dict[str, float] = {}
    for ev in result.events:
        if ev.type in _AREA_EVENTS and ev.type not in out:
            out[ev.type] = ev.t
    return out


def _mark_areas(ax: Axes, result: RunResult) -> None:
    """Shade area 2 and draw labelled vertical lines at the first activate, leave_cone, complete."""
    first = _first_events(result)
    t = result.trajectory.t
    t0, t1 = float(t[0]), float(t[-1])
    top = blended_transform_factory(ax.transData, ax.transAxes)
    if "activate" in first:
        t_act = first["activate"]
        t_leave = first.get("leave_cone", t1)
        ax.axvspan(t_act, t_leave, color="tab:orange", alpha=0.08, lw=0)
        for label, a, b in (("area 1", t0, t_act), ("area 2", t_act, t_leave), ("area 3", t_leave, t1)):
            if b > a:
                ax.text(0.5 * (a + b), 1.01, label, transform=top, ha="center", va="bottom",
                        fontsize=8, color="0.35")
    for kind, t_ev in first.items():
        colour = _EVENT_STYLE[kind][1]
        ax.axvline(t_ev, color=colour, lw=1.0, ls="--", alpha=0.9)
        # complete usually follows leave_cone closely: its label goes right of its line
        right = kind == "complete"
        ax.annotate(f"{_EVENT_STYLE[kind][2]} {t_ev:.2f} s", (t_ev, 0.03), xycoords=top,
                    xytext=(3 if right else -3, 0), textcoords="offset points", rotation=90,
                    ha="left" if right else "right", va="bottom", fontsize=7, color=colour)
    ax.set_xlim(t0, t1)


def _time_axes(fig: Figure, result: RunResult, refs: _Refs, title: str, ylabel: str) -> Axes:
    ax = fig.add_subplot(1, 1, 1)
    ax.set_title(f"{title}\n{refs.title}", fontsize=10, pad=16)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return ax


def _finish(fig: Figure, ax: Axes, result: RunResult) -> None:
    _mark_areas(ax, result)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()


def _event_points(result: RunResult) -> list[tuple[str, float, float, float, float]]:
    """(type, t [s], x, y, z [m]) of the events worth marking on the path."""
    traj = result.trajectory
    t = traj.t
    out = []
    for ev in result.events:
        if ev.type in _EVENT_STYLE:
            out.append((ev.type, ev.t, float(np.interp(ev.t, t, traj.raw("x"))),
                        float(np.interp(ev.t, t, traj.raw("y"))), float(np.interp(ev.t, t, traj.raw("z")))))
    return out


# --- the figures ------------------------------------------------------------------


def moving_track(traj: Trajectory, ob_id: str) -> tuple[np.ndarray, int] | None:
    """The track (n, 3) [m] of moving obstacle ``ob_id``'s centre over the run, and the sample
    of the vehicle's closest approach to it (least Dt), where the path plots draw it; None for
    an obstacle at rest (or one the trajectory does not name)."""
    if traj.obstacle_positions is None or ob_id not in traj.obstacle_ids or len(traj) == 0:
        return None
    j = traj.obstacle_ids.index(ob_id)
    track = traj.obstacle_positions[:, j, :]
    if not np.isfinite(track).all() or np.ptp(track, axis=0).max() < 1e-9:
        return None
    d = traj.distances[:, j]
    k = int(np.nanargmin(d)) if np.isfinite(d).any() else 0
    return track, k


def _path_2d(fig: Figure, result: RunResult, refs: _Refs) -> None:
    traj = result.trajectory
    ax = fig.add_subplot(1, 1, 1)
    tracked = False
    for k, (ob_id, centre, r_ob, r_bound) in enumerate(refs.obstacles):
        col = _colour(k)
        moving = moving_track(traj, ob_id)
        label = ob_id
        if moving is not None:  # where it was when the vehicle came closest, and its track
            track, at = moving
            centre = tuple(track[at])  # type: ignore[assignment]
            ax.plot(track[:, 0], track[:, 1], color=col, ls=":", lw=1.2,
                    label="moving obstacle's centre track" if not tracked else None)
            ax.plot(track[0, 0], track[0, 1], marker="o", ms=4, color=col, ls="none")
            ax.plot(traj.raw("x")[at], traj.raw("y")[at], marker="o", ms=5, mfc="none",
                    mec=col, ls="none")
            label = f"{ob_id} ({traj.t[at]:.1f} s)"
            tracked = True
        ax.add_patch(Circle(centre[:2], r_ob, facecolor=col, alpha=0.35, edgecolor=col,
                            label="obstacle R_ob" if k == 0 else None))
        ax.add_patch(Circle(centre[:2], r_bound, fill=False, edgecolor=col, ls="--", lw=1.2,
                            label="boundary R = R_mc + R_ob" if k == 0 else None))
        ax.annotate(label, centre[:2], ha="center", va="center", fontsize=10, fontweight="bold")
    ax.plot(traj.raw("x"), traj.raw("y"), color="k", lw=1.5, label="flown path")
    ax.plot(*refs.start[:2], marker="^", color="tab:green", ms=10, ls="none", label="start S")
    if refs.target is not None:
        ax.plot(*refs.target[:2], marker="*", color="tab:red", ms=14, ls="none",
                markeredgecolor="k", label="target T")
    else:
        ax.plot(traj.raw("x")[-1], traj.raw("y")[-1], marker="v", color="tab:red", ms=10,
                ls="none", label="end")
    seen: set[str] = set()
    for kind, t_ev, x, y, _z in _event_points(result):
        marker, colour, label = _EVENT_STYLE[kind]
        ax.plot(x, y, marker=marker, color=colour, ms=8, ls="none", markeredgecolor="k",
                label=label if kind not in seen else None, zorder=5)
        # leave_cone and complete fall close together: their times go on opposite sides
        before = kind == "leave_cone"
        ax.annotate(f"{t_ev:.2f} s", (x, y), textcoords="offset points",
                    xytext=(-7, 4) if before else (7, -10), ha="right" if before else "left",
                    fontsize=7, color=colour)
        seen.add(kind)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Path in the x-y plane ({result.outcome.value})\n{refs.title}", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()


def _path_3d(fig: Figure, result: RunResult, refs: _Refs) -> None:
    traj = result.trajectory
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    x, y, z = traj.raw("x"), traj.raw("y"), traj.raw("z")
    u, v = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, 24), np.linspace(0.0, np.pi, 12))
    for k, (ob_id, centre, r_ob, r_bound) in enumerate(refs.obstacles):
        col = _colour(k)
        moving = moving_track(traj, ob_id)
        if moving is not None:  # as in the 2D path: at the closest approach, with its track
            track, at = moving
            centre = tuple(track[at])  # type: ignore[assignment]
            ax.plot(track[:, 0], track[:, 1], track[:, 2], color=col, ls=":", lw=1.2)
        cx, cy, cz = centre
        ax.plot_surface(cx + r_ob * np.cos(u) * np.sin(v), cy + r_ob * np.sin(u) * np.sin(v),
                        cz + r_ob * np.cos(v), color=col, alpha=0.35, linewidth=0)
        ax.plot_wireframe(cx + r_bound * np.cos(u) * np.sin(v), cy + r_bound * np.sin(u) * np.sin(v),
                          cz + r_bound * np.cos(v), color=col, alpha=0.25, linewidth=0.5)
        ax.text(cx, cy, cz + r_bound + 0.3, ob_id, ha="center", fontsize=9)
    ax.plot(x, y, z, color="k", lw=1.5, label="flown path")
    ax.scatter(*refs.start, marker="^", color="tab:green", s=60, label="start S")
    if refs.target is not None:
        ax.scatter(*refs.target, marker="*", color="tab:red", s=120, label="target T")
    else:
        ax.scatter(x[-1], y[-1], z[-1], marker="v", color="tab:red", s=60, label="end")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_aspect("equal")
    ax.set_title(f"Path in 3D (boundary spheres as wireframes)\n{refs.title}", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()


def _distance(fig: Figure, result: RunResult, refs: _Refs) -> None:
    traj = result.trajectory
    ax = _time_axes(fig, result, refs, "Distance Dt to each obstacle", "Dt [m]")
    bounds = {ob_id: r_bound for ob_id, _c, _r, r_bound in refs.obstacles}
    for k, ob_id in enumerate(traj.obstacle_ids):
        col = _colour(k)
        ax.plot(traj.t, traj.distances[:, k], color=col, lw=1.5, label=f"Dt to {ob_id}")
        if ob_id in bounds:
            ax.axhline(bounds[ob_id], color=col, ls="--", lw=1.0,
                       label=f"R ({ob_id}) = {bounds[ob_id]:.2f} m")
    ax.axhline(refs.d_detect, color="0.4", ls=":", lw=1.2, label=f"D_detect = {refs.d_detect:g} m")
    ax.axhline(refs.d_active, color="0.2", ls="-.", lw=1.2, label=f"D_active = {refs.d_active:g} m")
    ax.set_ylim(bottom=0.0)
    _finish(fig, ax, result)


def _heading_rate(fig: Figure, result: RunResult, refs: _Refs) -> None:
    traj = result.trajectory
    ax = _time_axes(fig, result, refs, "Heading rate", "heading rate [deg/s]")
    ax.plot(traj.t, traj.column("omega_cmd"), color="tab:blue", lw=1.5, label="set point omega_cmd")
    ax.plot(traj.t, traj.column("yaw_rate"), color="tab:red", lw=1.0, label="measured yaw rate")
    w = refs.omega_max_deg
    ax.axhline(w, color="0.3", ls=":", lw=1.2, label=f"+/- omega_max = {w:g} deg/s")
    ax.axhline(-w, color="0.3", ls=":", lw=1.2)
    ax.set_ylim(-1.15 * w, 1.15 * w)
    _finish(fig, ax, result)


def _alpha_beta(fig: Figure, result: RunResult, refs: _Refs) -> None:
    traj = result.trajectory
    ax = _time_axes(fig, result, refs, "Collision-detection angle alpha and tangent angle beta",
                    "angle [deg]")
    alpha = np.asarray(traj.column("alpha"), dtype=float)
    beta = np.asarray(traj.column("beta"), dtype=float)
    focus = np.asarray(traj.column("obstacle"))
    # One pair of lines per obstacle in focus, so a change of focus shows as a gap
    # rather than a jump joining two obstacles' angles.
    for k, ob_id in enumerate(traj.obstacle_ids):
        here = focus == ob_id
        if not here.any():
            continue
        col = _colour(k)
        suffix = f" ({ob_id})"
        ax.plot(traj.t, np.where(here, alpha, np.nan), color=col, lw=1.5, label=f"alpha{suffix}")
        ax.plot(traj.t, np.where(here, beta, np.nan), color=col, lw=1.2, ls="--",
                label=f"beta +/-{suffix}")
    ax.axhline(0.0, color="0.5", lw=0.6)
    _finish(fig, ax, result)


def _tracking_error(fig: Figure, result: RunResult, refs: _Refs) -> None:
    traj = result.trajectory
    ax = _time_axes(fig, result, refs, "Tracking error e = beta - alpha", "e [deg]")
    e = np.asarray(traj.column("e"), dtype=float)
    avoid = np.asarray(traj.column("mode")) == "avoid"
    # e only drives the heading in avoid mode; elsewhere it is shown faint for context.
    ax.plot(traj.t, np.where(avoid, np.nan, e), color="tab:blue", lw=1.0, alpha=0.35,
            label="e (guidance law not acting)")
    ax.plot(traj.t, np.where(avoid, e, np.nan), color="tab:blue", lw=1.6, label="e (avoid mode)")
    ax.axhline(0.0, color="0.5", lw=0.6)
    _finish(fig, ax, result)


def _speed(fig: Figure, result: RunResult, refs: _Refs) -> None:
    traj = result.trajectory
    ax = _time_axes(fig, result, refs, "Speed", "speed [m/s]")
    ax.plot(traj.t, traj.column("speed_cmd"), color="tab:blue", lw=1.5, ls="--", label="set point")
    ax.plot(traj.t, traj.column("speed"), color="tab:red", lw=1.2, label="measured speed v")
    ax.axhline(refs.v_max, color="0.3", ls=":", lw=1.2, label=f"v_max = {refs.v_max:g} m/s")
    ax.set_ylim(0.0, 1.12 * refs.v_max)
    _finish(fig, ax, result)


def _attitude(fig: Figure, result: RunResult, refs: _Refs) -> None:
    traj = result.trajectory
    top = fig.add_subplot(2, 1, 1)
    bottom = fig.add_subplot(2, 1, 2, sharex=top)
    top.set_title(f"Attitude angles and heading\n{refs.title}", fontsize=10, pad=16)
    top.plot(traj.t, traj.column("roll"), color="tab:blue", lw=1.2, label="roll phi")
    top.plot(traj.t, traj.column("pitch"), color="tab:orange", lw=1.2, label="pitch theta")
    top.set_ylabel("angle [deg]")
    bottom.plot(traj.t, traj.column("yaw"), color="tab:green", lw=1.4, label="yaw psi")
    bottom.set_ylabel("yaw [deg]")
    bottom.set_xlabel("time t [s]")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        _mark_areas(ax, result)
        ax.legend(loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()
