"""Batch figures: heat map over two swept parameters, sweep, distributions, worst paths."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from quadavoid_app.batch.plots import heatmap_figure, plot_batch, worst_runs
from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import plan_batch

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_heat_map_cells_and_worst_runs():
    rows = [{"run": i, "controller.k1": k1, "controller.k2": k2,
             "outcome": "arrived" if k2 > 0.3 else "collided", "arrival_time": 20.0,
             "min_clearance": 0.001 * i, "error": None}
            for i, (k1, k2) in enumerate([(a, b) for a in (0.1, 0.2, 0.3) for b in (0.3, 0.5)])]
    fig = heatmap_figure(rows, "controller.k1", "controller.k2")
    assert isinstance(fig, Figure)
    rate = fig.axes[0].images[0].get_array()
    assert rate.shape == (3, 2) and list(rate[:, 0]) == [0, 0, 0] and list(rate[:, 1]) == [100] * 3
    assert [r["run"] for r in worst_runs(rows, 2)] == [0, 2]  # collided first, least clearance first


def test_plot_batch_writes_pngs(tmp_path):
    plan = plan_batch({"base": ["paper-single-left", "paper-single-right"],
                       "grid": {"k1": [0.2, 0.4], "k2": [0.2, 0.4]}}, scenario_dir=SCENARIOS)
    rows = run_batch(plan).rows
    paths = plot_batch(rows, plan, tmp_path, worst=3)
    assert [Path(p).name for p in paths] == ["heatmap.png", "distribution.png", "worst_paths.png"]
    assert all(Path(p).stat().st_size > 5000 for p in paths)
    one = plan_batch({"base": "paper-single-left", "grid": {"k1": [0.2, 0.4]}}, scenario_dir=SCENARIOS)
    assert [Path(p).name for p in plot_batch(run_batch(one).rows, one, tmp_path / "one", worst=1)] == [
        "sweep.png", "distribution.png", "worst_paths.png"]
