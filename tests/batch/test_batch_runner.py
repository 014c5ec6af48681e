"""The batch runner: N runs in a batch equal N single runs; failures isolated; cancel prompt."""

from __future__ import annotations

import math
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest

from quadavoid_app.batch.runner import row_columns, run_batch
from quadavoid_app.batch.spec import plan_batch
from quadavoid_app.core import simulate

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]
METRICS = ("outcome", "arrival_time", "min_clearance", "path_length", "end_time")


def single(sc) -> dict:
    res = simulate(sc, log=False)
    return {"outcome": res.outcome.value, "arrival_time": res.arrival_time,
            "min_clearance": None if math.isinf(res.min_clearance) else res.min_clearance,
            "path_length": res.path_length, "end_time": res.end_time}


@pytest.fixture(scope="module")
def sweep():
    return plan_batch({"base": PAPER, "grid": {"k1": [0.2, 0.4], "k2": [0.3, 0.6]}}, scenario_dir=SCENARIOS)


@pytest.fixture(scope="module")
def fields():
    return plan_batch({"base": "paper-single-left",
                       "random": {"fields": 12, "seed": 3, "obstacles": [2, 5], "radius": [0.5, 2.0]}},
                      scenario_dir=SCENARIOS)


@pytest.mark.parametrize("which", ["sweep", "fields"])
def test_batch_equals_single_runs_exactly(which, request):
    plan = request.getfixturevalue(which)
    result = run_batch(plan, threads=2)
    assert result.complete and not result.cancelled
    assert [r["run"] for r in result.rows] == list(range(len(plan)))
    for run, row in zip(plan.runs, result.rows, strict=True):
        assert {k: row[k] for k in METRICS} == single(run.scenario), f"run {run.index}"
        assert row["error"] is None
        assert row["steps"] == round(row["end_time"] / run.scenario.sim.dt)


def test_blocks_and_threads_do_not_change_the_rows(sweep):
    a = run_batch(sweep, threads=1, block=len(sweep))
    b = run_batch(sweep, threads=2, block=1)
    c = run_batch(sweep, threads=2, block=3)
    assert a.rows == b.rows == c.rows


def test_rows_carry_their_parameters_and_columns(sweep):
    result = run_batch(sweep)
    assert result.columns == row_columns(sweep.grid_keys)
    for run, row in zip(sweep.runs, result.rows, strict=True):
        assert set(row) == set(result.columns)
        assert row["scenario"] == run.base
        assert row["controller.k1"] == run.params["controller.k1"]
        assert row["field_seed"] is None and row["field_index"] is None
        assert isinstance(row["gains_ok"], bool)


def test_a_failing_run_is_recorded_and_the_batch_carries_on(sweep):
    runs = list(sweep.runs[:6])
    bad = runs[2]
    # an unvalidated scenario with a NaN step makes the fleet raise when it is packed
    runs[2] = replace(bad, scenario=replace(bad.scenario, sim=replace(bad.scenario.sim, dt=math.nan)))
    result = run_batch(runs, threads=2, block=6, grid_keys=sweep.grid_keys)
    assert len(result.rows) == 6
    failed = result.rows[2]
    assert failed["error"] and "ValueError" in failed["error"]
    assert failed["outcome"] is None
    for run, row in zip(runs, result.rows, strict=True):
        if run.index != bad.index:
            assert row["error"] is None
            assert {k: row[k] for k in METRICS} == single(run.scenario)
    agg = result.aggregate()
    assert agg.failed == 1 and agg.runs == 6


def test_progress_and_rows_callbacks(sweep):
    seen: list[tuple[int, int]] = []
    delivered: list[dict] = []
    run_batch(sweep, block=2, progress=lambda d, t: seen.append((d, t)), on_rows=delivered.extend)
    assert seen[0] == (0, len(sweep)) and seen[-1] == (len(sweep), len(sweep))
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)
    assert sorted(r["run"] for r in delivered) == list(range(len(sweep)))


def test_skip_leaves_finished_runs_alone(sweep):
    result = run_batch(sweep, skip={0, 1, 2})
    assert [r["run"] for r in result.rows] == list(range(3, len(sweep)))


def test_cancel_stops_promptly_and_keeps_finished_rows():
    plan = plan_batch({"base": PAPER, "overrides": {"sim.duration": 120},
                       "grid": {"k1": [0.1 + 0.01 * i for i in range(40)], "k2": [0.3, 0.5]}},
                      scenario_dir=SCENARIOS)  # 320 runs: several seconds of both cores
    cancel = threading.Event()
    out: dict = {}

    first_rows = threading.Event()

    def fly():
        out["result"] = run_batch(plan, cancel=cancel, block=8, on_rows=lambda rows: first_rows.set())
        out["stopped"] = time.perf_counter()

    t = threading.Thread(target=fly)
    t.start()
    assert first_rows.wait(60)  # a block has finished (however loaded the machine is) ...
    cancel.set()  # ... and the others are in flight or waiting
    asked = time.perf_counter()
    t.join(10)
    assert not t.is_alive()
    result = out["result"]
    assert out["stopped"] - asked < 0.5, "cancel took too long"
    assert result.cancelled and 0 < len(result.rows) < len(plan)
    assert all(r["error"] is None and r["outcome"] for r in result.rows)
