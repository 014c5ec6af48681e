"""A top-down animation of one run (``quadavoid run SCENARIO --animate out.gif``).

Each frame shows the flight plane as the paper's figures do (x to the right,
y up): the obstacles and their boundary circles R = R_mc + R_ob, the path
flown so far coloured by the guidance mode, the vehicle with its heading,
and for every obstacle within D_detect its collision cone and two tangent
lines (eqs. 4-10) in the colour of its state, the tracked tangent line
thick. A moving obstacle is drawn where it is at each frame (its logged
centre), its track faint, and its cone points at it there. The cones are
drawn from the logged positions with the geometry of eqs. 4-10 (bearing
psi_mo, half-angle asin(R/Dt), tangent length
sqrt(Dt^2 - R^2)); the tracked obstacle and side are the guidance's own,
read from the log.

GIF files are written with Pillow (a matplotlib dependency), MP4 files with
ffmpeg where it is installed. matplotlib is used through Figure and the Agg
canvas, never pyplot.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from .core import layout as L
from .errors import InvalidInput

if TYPE_CHECKING:
    from .core import RunResult, Scenario

__all__ = ["animate_run", "ANIMATION_SUFFIXES"]

ANIMATION_SUFFIXES = (".gif", ".mp4")
"""File types :func:`animate_run` writes."""

# The viewer's colours (obstacle states and guidance modes), as matplotlib colours.
_STATE = {"detected": "#5050dc", "threat": "#f5a014", "tracked": "#e12d3c"}
_MODE = {0: "#5a5a64", 1: "#e12d3c", 2: "#f5a014", 3: "#28b45a", 4: "#007878"}
_TRACKED_LINE = "#00beff"


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def animate_run(result: RunResult, scenario: Scenario, path: str | os.PathLike[str], *,
                fps: float = 10.0, speed: float = 1.0, dpi: int = 80) -> Path:
    """Write the run as an animated GIF or MP4 file; return its path.

    Args:
        result: The run (its trajectory logged).
        scenario: The scenario it flew.
        path: Where to write; ``.gif`` or ``.mp4``.
        fps: Frames per second of the file.
        speed: Simulated seconds per second of the file.
        dpi: Resolution [dots/in] of the 6.4 x 6.4 in frames.

    Raises:
        InvalidInput: Another suffix, an empty trajectory, or .mp4 without ffmpeg.
    """
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise InvalidInput("--animate", "must end in .gif or .mp4")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise InvalidInput("--animate", "writing .mp4 needs ffmpeg on the PATH; write a .gif instead")
    if not (math.isfinite(fps) and fps >= 1 and math.isfinite(speed) and speed > 0):
        raise InvalidInput("--animate", "fps must be 1 or more and speed positive")
    traj = result.trajectory
    if len(traj) < 2:
        raise InvalidInput("--animate", "the run logged too few samples to animate")

    s = traj.samples
    t = s[:, L.LG_T]
    x, y = s[:, L.LG_X], s[:, L.LG_Y]
    yaw, mode = s[:, L.LG_YAW], s[:, L.LG_MODE].astype(int)
    focus, beta_signed = s[:, L.LG_OBSTACLE], s[:, L.LG_BETA]
    obstacles = list(scenario.obstacles)
    R = np.array([o.radius + scenario.vehicle.radius for o in obstacles])
    oxy = np.array([o.position[:2] for o in obstacles]).reshape(-1, 2)
    # each obstacle's centre at each sample: the logged track when any moves
    moving = traj.obstacle_positions
    track = (np.broadcast_to(oxy, (len(t), *oxy.shape)) if moving is None
             else np.asarray(moving)[:, :len(obstacles), :2])
    d_detect = scenario.controller.d_detect

    fig = Figure(figsize=(6.4, 6.4), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    fig.subplots_adjust(left=0.11, right=0.97, top=0.93, bottom=0.09)
    pts = np.vstack([np.column_stack([x, y]), track.reshape(-1, 2), [scenario.start[:2]],
                     [scenario.target[:2]]])
    lo = pts.min(axis=0) - max(3.0, float(R.max()) if len(R) else 3.0)
    hi = pts.max(axis=0) + max(3.0, float(R.max()) if len(R) else 3.0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.3)
    bodies: list[Circle] = []
    bounds: list[Circle] = []
    tags = []
    for j, (o, r) in enumerate(zip(obstacles, R, strict=True)):
        bodies.append(Circle(o.position[:2], o.radius, color="0.6", alpha=0.9, zorder=2))
        bounds.append(Circle(o.position[:2], r, fill=False, ls="--", color="0.35", lw=0.9, zorder=2))
        ax.add_patch(bodies[-1])
        ax.add_patch(bounds[-1])
        tags.append(ax.annotate(o.id, o.position[:2], ha="center", va="center", fontsize=8, zorder=3))
        if np.ptp(track[:, j], axis=0).max() > 1e-9:
            ax.plot(track[:, j, 0], track[:, j, 1], ls=":", color="0.6", lw=0.9, zorder=1)
    ax.plot(*scenario.start[:2], "o", color="#28b45a", ms=6, zorder=4)
    ax.plot(*scenario.target[:2], "*", color="#ffbe00", mec="k", mew=0.5, ms=13, zorder=4)
    ax.plot(x, y, color="0.85", lw=1.0, zorder=1)  # the whole flight, faint
    flown = LineCollection([], linewidths=2.0, zorder=5)
    ax.add_collection(flown)
    cones = PolyCollection([], alpha=0.25, zorder=3)
    ax.add_collection(cones)
    tangents = LineCollection([], linewidths=1.2, zorder=6)
    ax.add_collection(tangents)
    tracked = LineCollection([], linewidths=3.5, colors=_TRACKED_LINE, zorder=7)
    ax.add_collection(tracked)
    (vehicle,) = ax.plot([], [], "o", color="k", ms=5, zorder=8)
    (nose,) = ax.plot([], [], "-", color="k", lw=2.0, zorder=8)
    title = ax.set_title("", fontsize=10, loc="left")
    segs = np.stack([np.column_stack([x[:-1], y[:-1]]), np.column_stack([x[1:], y[1:]])], axis=1)
    seg_colours = [_MODE.get(int(m), "k") for m in mode[:-1]]
    nose_len = 0.9

    times = np.arange(t[0], t[-1] + 1e-9, speed / fps)
    if times[-1] < t[-1]:
        times = np.append(times, t[-1])

    def draw(frame: int) -> None:
        k = min(int(np.searchsorted(t, times[frame], side="right")) - 1, len(t) - 1)
        k = max(k, 0)
        p = np.array([x[k], y[k]])
        flown.set_segments(list(segs[:k]))
        flown.set_color(seg_colours[:k])
        vehicle.set_data([p[0]], [p[1]])
        nose.set_data([p[0], p[0] + nose_len * math.cos(yaw[k])], [p[1], p[1] + nose_len * math.sin(yaw[k])])
        here = track[k]
        for j in range(len(obstacles)):  # each obstacle where it is now
            bodies[j].set_center(here[j])
            bounds[j].set_center(here[j])
            tags[j].xy = tuple(here[j])
        polys, lines, colours, thick = [], [], [], []
        focused = int(focus[k]) if mode[k] in (L.MODE_AVOID, L.MODE_COAST) and np.isfinite(focus[k]) else -1
        for j in range(len(obstacles)):
            rel = here[j] - p
            dt = float(np.hypot(*rel))
            if dt > d_detect or dt <= R[j]:
                continue
            psi = math.atan2(rel[1], rel[0])
            b = math.asin(R[j] / dt)
            length = math.sqrt(dt * dt - R[j] * R[j])
            ends = [p + length * np.array([math.cos(psi + sg * b), math.sin(psi + sg * b)])
                    for sg in (1.0, -1.0)]
            inside = abs(float(_wrap(yaw[k] - psi))) < b
            state = "tracked" if j == focused else ("threat" if inside else "detected")
            polys.append(np.array([p, ends[0], ends[1]]))
            colours.append(_STATE[state])
            lines += [np.array([p, ends[0]]), np.array([p, ends[1]])]
            if j == focused and np.isfinite(beta_signed[k]):
                thick.append(np.array([p, ends[0] if beta_signed[k] >= 0 else ends[1]]))
        cones.set_verts(polys)
        cones.set_facecolor(colours)
        cones.set_edgecolor("none")
        tangents.set_segments(lines)
        tangents.set_color([c for c in colours for _ in range(2)])
        tracked.set_segments(thick)
        names = L.MODE_NAMES[int(mode[k])]
        title.set_text(f"{scenario.name}   t = {t[k]:5.2f} s   {names}"
                       + (f" ({obstacles[focused].id})" if 0 <= focused < len(obstacles) else ""))

    anim = animation.FuncAnimation(fig, draw, frames=len(times), interval=1000.0 / fps, blit=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        writer: animation.AbstractMovieWriter = animation.PillowWriter(fps=round(fps))
    else:
        writer = animation.FFMpegWriter(fps=round(fps), bitrate=1800)
    anim.save(str(out), writer=writer, dpi=dpi)
    return out
