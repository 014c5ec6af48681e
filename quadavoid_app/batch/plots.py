"""Pictures of a batch: the sweep as a heat map, and the worst runs' paths.

- two swept parameters: success rate and least clearance per grid point, as
  two heat maps (first parameter down, second across);
- one: both against the swept value;
- none (random fields only): histograms of clearance and arrival time;
- always: the paths of the worst runs (collided, stuck or timed out first,
  then the least clearance), flown again with logging on; runs are
  deterministic, so these are the very runs of the batch.

matplotlib lives here only, on :class:`~matplotlib.figure.Figure` objects
with the Agg canvas, never pyplot, so it is safe from any thread.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from ..core import RunResult, simulate
from ..plots import moving_track
from .aggregate import aggregate, grid_table, is_replicate, point_key, sweep_cells, swept_keys
from .spec import BatchPlan, RunSpec

__all__ = [
    "heatmap_figure",
    "sweep_figure",
    "distribution_figure",
    "worst_runs",
    "paths_figure",
    "plot_batch",
    "robustness_figure",
]

_DPI = 120
"""Resolution of the PNG files in [dots/in]."""
_OUTCOME_COLOUR = {"arrived": "tab:green", "collided": "tab:red", "stuck": "tab:orange",
                   "timeout": "tab:purple"}


def _figure(size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _label(key: str) -> str:
    return key.rsplit(".", 1)[-1] if key.startswith("controller.") else key


def _text(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def heatmap_figure(rows: Sequence[dict[str, Any]], y_key: str, x_key: str) -> Figure:
    """Success rate and least clearance over two swept parameters.

    Every run at a grid point counts (all bases and fields); ``y_key`` runs
    down the rows, ``x_key`` across the columns.
    """
    cells = grid_table(rows, (y_key, x_key))
    ys = list(dict.fromkeys(point_key(c.point[0]) for c in cells))
    xs = list(dict.fromkeys(point_key(c.point[1]) for c in cells))
    y_vals = {point_key(c.point[0]): c.point[0] for c in cells}
    x_vals = {point_key(c.point[1]): c.point[1] for c in cells}
    rate = np.full((len(ys), len(xs)), np.nan)
    clear = np.full((len(ys), len(xs)), np.nan)
    for c in cells:
        i, j = ys.index(point_key(c.point[0])), xs.index(point_key(c.point[1]))
        if c.summary.success_rate is not None:
            rate[i, j] = 100.0 * c.summary.success_rate
        if c.summary.clearance["p0"] is not None:
            clear[i, j] = 1000.0 * c.summary.clearance["p0"]
    fig = _figure((11.0, 4.8))
    axes = fig.subplots(1, 2)
    finite = clear[np.isfinite(clear)]
    span = max(1e-9, float(np.max(np.abs(finite)))) if finite.size else 1.0
    panels = (
        (axes[0], rate, "success rate [%]", "RdYlGn", 0.0, 100.0, "{:.0f}"),
        (axes[1], clear, "least clearance Dt - R [mm]", "RdBu", -span, span, "{:.2g}"),
    )
    n = len(rows)
    per = n / max(1, len(cells))
    for ax, data, title, cmap, lo, hi, fmt in panels:
        im = ax.imshow(data, cmap=cmap, vmin=lo, vmax=hi, origin="lower", aspect="auto")
        fig.colorbar(im, ax=ax, shrink=0.9)
        ax.set_xticks(range(len(xs)), [_text(x_vals[x]) for x in xs])
        ax.set_yticks(range(len(ys)), [_text(y_vals[y]) for y in ys])
        ax.set_xlabel(_label(x_key))
        ax.set_ylabel(_label(y_key))
        ax.set_title(title)
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(data[i, j]):
                    ax.text(j, i, fmt.format(data[i, j]), ha="center", va="center", fontsize=8)
    fig.suptitle(f"{n} runs, {per:.0f} per grid point")
    return fig


def sweep_figure(rows: Sequence[dict[str, Any]], key: str) -> Figure:
    """Success rate and least clearance against one swept parameter."""
    cells = grid_table(rows, (key,))
    labels = [_text(c.point[0]) for c in cells]
    rate = [np.nan if c.summary.success_rate is None else 100 * c.summary.success_rate for c in cells]
    clear = [np.nan if c.summary.clearance["p0"] is None else 1000 * c.summary.clearance["p0"] for c in cells]
    fig = _figure((8.0, 4.5))
    ax = fig.subplots()
    pos = np.arange(len(cells))
    ax.plot(pos, rate, "o-", color="tab:green", label="success rate")
    ax.set_ylabel("success rate [%]")
    ax.set_ylim(-5, 105)
    ax.set_xticks(pos, labels)
    ax.set_xlabel(_label(key))
    ax2 = ax.twinx()
    ax2.plot(pos, clear, "s--", color="tab:blue", label="least clearance")
    ax2.axhline(0.0, color="0.6", lw=0.8)
    ax2.set_ylabel("least clearance Dt - R [mm]")
    fig.legend(loc="outside upper center", ncols=2)
    return fig


def robustness_figure(rows: Sequence[dict[str, Any]], key: str) -> Figure:
    """Success rate against one swept quantity, a line per guidance law (the replicates,
    bases and fields of each value pooled: :func:`..aggregate.sweep_cells`)."""
    cells = sweep_cells(rows, key)
    labels = list(dict.fromkeys(point_key(c["value"]) for c in cells))
    shown = {point_key(c["value"]): _text(c["value"]) for c in cells}
    fig = _figure((7.0, 4.2))
    ax = fig.subplots()
    pos = {v: k for k, v in enumerate(labels)}
    for law in dict.fromkeys(c["law"] for c in cells):
        mine = [c for c in cells if c["law"] == law]
        x = [pos[point_key(c["value"])] for c in mine]
        y = [np.nan if c["success_rate"] is None else 100 * c["success_rate"] for c in mine]
        ax.plot(x, y, "o-", label=str(law) or "all")
    ax.axhline(95.0, color="0.6", lw=0.8, ls=":")
    ax.set_ylim(-5, 105)
    ax.set_ylabel("success rate [%] (arrived, no collision)")
    ax.set_xticks(range(len(labels)), [shown[v] for v in labels])
    ax.set_xlabel(_label(key))
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    runs = sum(c["runs"] for c in cells)
    fig.suptitle(f"{runs} runs", fontsize=9)
    return fig


def distribution_figure(rows: Sequence[dict[str, Any]]) -> Figure:
    """Outcomes, least clearance and arrival time over all runs."""
    agg = aggregate(rows)
    ok = [r for r in rows if not r.get("error")]
    fig = _figure((12.0, 4.0))
    a0, a1, a2 = fig.subplots(1, 3)
    names = ["arrived", "collided", "stuck", "timeout", "failed"]
    counts = [agg.arrived, agg.collided, agg.stuck, agg.timeout, agg.failed]
    a0.bar(names, counts, color=[_OUTCOME_COLOUR.get(k, "0.5") for k in names])
    a0.set_title(f"outcomes of {agg.runs} runs")
    clear = [1000 * r["min_clearance"] for r in ok if r.get("min_clearance") is not None]
    if clear:
        a1.hist(clear, bins=40, color="tab:blue")
    a1.axvline(0.0, color="tab:red", lw=1.0)
    a1.set_xlabel("least clearance Dt - R [mm]")
    a1.set_ylabel("runs")
    arrive = [r["arrival_time"] for r in ok if r.get("arrival_time") is not None]
    if arrive:
        a2.hist(arrive, bins=40, color="tab:green")
    a2.set_xlabel("arrival time [s]")
    return fig


def worst_runs(rows: Sequence[dict[str, Any]], n: int) -> list[dict[str, Any]]:
    """The ``n`` worst rows: not arrived first, then the least clearance."""
    ok = [r for r in rows if not r.get("error") and r.get("outcome")]

    def badness(r: dict[str, Any]) -> tuple[int, float]:
        c = r.get("min_clearance")
        return (0 if r["outcome"] != "arrived" else 1, math.inf if c is None else c)

    return sorted(ok, key=badness)[:n]


def _describe(run: RunSpec, row: dict[str, Any]) -> str:
    bits = [f"#{run.index} {run.base}"]
    bits += [f"{_label(k)}={_text(v)}" for k, v in run.params.items()]
    if run.field_index is not None:
        bits.append(f"field {run.field_index}")
    return " ".join(bits)


def paths_figure(items: Sequence[tuple[RunSpec, dict[str, Any], RunResult]]) -> Figure:
    """The flown paths of some runs, one panel each, with obstacles and boundary spheres (a
    moving obstacle where it was at the vehicle's closest approach, with its track)."""
    n = max(1, len(items))
    cols = min(3, n)
    nrows = math.ceil(n / cols)
    fig = _figure((4.2 * cols, 4.2 * nrows))
    axes = np.atleast_1d(fig.subplots(nrows, cols)).ravel()
    for ax in axes[len(items):]:
        ax.set_visible(False)
    for ax, (run, row, res) in zip(axes, items, strict=False):
        sc = run.scenario
        traj = res.trajectory
        for ob in sc.obstacles:
            centre = ob.position[:2]
            moving = moving_track(traj, ob.id)
            if moving is not None:  # as run --plot draws it: at the closest approach, its track dotted
                track, at = moving
                centre = (float(track[at, 0]), float(track[at, 1]))
                ax.plot(track[:, 0], track[:, 1], ls=":", color="0.45", lw=0.9)
            ax.add_patch(Circle(centre, ob.radius, color="0.45", alpha=0.8))
            ax.add_patch(Circle(centre, ob.radius + sc.vehicle.radius, fill=False,
                                ls="--", color="0.3", lw=0.8))
        ax.plot(traj.column("x"), traj.column("y"), color=_OUTCOME_COLOUR.get(res.outcome.value, "k"), lw=1.4)
        ax.plot(*sc.start[:2], "o", color="tab:blue", ms=5)
        ax.plot(*sc.target[:2], "*", color="tab:red", ms=9)
        ax.set_aspect("equal", adjustable="datalim")
        clear = row.get("min_clearance")
        ctext = "-" if clear is None else f"{1000 * clear:.2f} mm"
        outcome = res.outcome.value
        if outcome != "arrived" and len(traj):
            # "timeout" alone hides a run that ended a few centimetres from T
            left = math.hypot(float(traj.raw("x")[-1]) - sc.target[0],
                              float(traj.raw("y")[-1]) - sc.target[1])
            outcome += f" {left:.2f} m from T"
        ax.set_title(f"{_describe(run, row)}\n{outcome}, least clearance {ctext}", fontsize=8)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, lw=0.3)
    return fig


def plot_batch(rows: Sequence[dict[str, Any]], plan: BatchPlan, out_dir: str | Path,
               worst: int = 6) -> list[str]:
    """Write the batch's figures as PNG files into ``out_dir``; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[str] = []

    def save(fig: Figure, name: str) -> None:
        path = out / name
        fig.savefig(path)
        written.append(str(path))

    keys = plan.grid_keys
    if any(is_replicate(k) for k in keys):  # a robustness sweep: one figure per quantity
        for key in swept_keys(keys):
            save(robustness_figure(rows, key), f"sweep-{key.rsplit('.', 1)[-1]}.png")
    elif len(keys) >= 2:
        save(heatmap_figure(rows, keys[0], keys[1]), "heatmap.png")
    elif len(keys) == 1:
        save(sweep_figure(rows, keys[0]), "sweep.png")
    save(distribution_figure(rows), "distribution.png")
    chosen = worst_runs(rows, worst)
    if chosen:
        items = []
        for row in chosen:
            run = plan.runs[row["run"]]
            items.append((run, row, simulate(run.scenario, log=True)))
        save(paths_figure(items), "worst_paths.png")
    return written
