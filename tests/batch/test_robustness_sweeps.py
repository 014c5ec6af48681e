"""Robustness sweeps: a batch sweeps wind, noise and latency like any parameter, with
seeds as replicates; the aggregate reports success, collisions and clearance per value
and law, and the plot draws success against the swept quantity, a line per law."""

from __future__ import annotations

import pytest

from quadavoid_app.batch.aggregate import format_sweeps, sweep_cells, swept_keys
from quadavoid_app.batch.plots import plot_batch, robustness_figure
from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import plan_batch
from quadavoid_app.errors import InvalidInput

GRID = {"controller.law": ["thanh2018", "apf"], "environment.wind.turbulence": ["none", "severe"],
        "environment.wind.seed": [0, 1]}


def _plan(grid=GRID, duration=4.0):
    return plan_batch({"name": "sweep", "base": ["paper-single-left"],
                       "overrides": {"sim.duration": duration}, "grid": grid})


def test_a_batch_sweeps_the_wind_and_the_perception_like_any_parameter():
    plan = _plan({"perception.latency": [0.0, 0.2], "perception.obstacle_noise": [0.0, 0.1],
                  "environment.wind.velocity": [[0, 0, 0], [1, 0, 0]]})
    scs = [r.scenario for r in plan.runs]
    assert {s.perception.latency for s in scs} == {0.0, 0.2}
    assert {s.perception.obstacle_noise for s in scs} == {0.0, 0.1}
    assert {s.environment.wind.velocity for s in scs} == {(0, 0, 0), (1, 0, 0)}
    with pytest.raises(InvalidInput) as err:
        _plan({"environment.wind.turbulence": ["light", "hurricane"]})
    assert "environment.wind.turbulence: must be one of" in err.value.message
    with pytest.raises(InvalidInput) as err:
        _plan({"perception.position_noise": [0.1, -0.1]})
    assert "perception.position_noise" in err.value.message


def test_the_sweep_aggregate_and_its_plot_per_value_and_law(tmp_path):
    plan = _plan()
    rows = run_batch(plan, threads=1, oracle=False).rows
    assert swept_keys(plan.grid_keys) == ["environment.wind.turbulence"]
    cells = sweep_cells(rows, "environment.wind.turbulence")
    assert {(c["value"], c["law"]) for c in cells} == {(v, law) for v in ("none", "severe")
                                                       for law in ("thanh2018", "apf")}
    assert all(c["runs"] == 2 for c in cells)  # the two seeds pooled
    for c in cells:
        assert set(c["clearance"]) == {"p0", "p5", "p50", "p95", "p100"}
    text = format_sweeps(rows, plan.grid_keys)
    assert "environment.wind.turbulence" in text and text.count("severe") == 2
    # still air: the two seeds are the same run; severe turbulence: not
    none = [r for r in rows if r["environment.wind.turbulence"] == "none" and r["controller.law"] == "apf"]
    severe = [r for r in rows if r["environment.wind.turbulence"] == "severe"
              and r["controller.law"] == "apf"]
    assert none[0]["min_clearance"] == none[1]["min_clearance"]
    assert severe[0]["min_clearance"] != severe[1]["min_clearance"]
    fig = robustness_figure(rows, "environment.wind.turbulence")
    assert [line.get_label() for line in fig.axes[0].get_lines()][:2] == ["thanh2018", "apf"]
    written = plot_batch(rows, plan, tmp_path, worst=0)
    assert str(tmp_path / "sweep-turbulence.png") in written
