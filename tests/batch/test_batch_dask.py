"""The same batch on a local Dask cluster (two worker processes) gives the in-process rows."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import distributed
import pytest

from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import plan_batch

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as c:
        yield c


@pytest.fixture(scope="module")
def plan():
    return plan_batch({"base": PAPER, "grid": {"k1": [0.2, 0.4], "k2": [0.4]},
                       "random": {"fields": 2, "seed": 5, "obstacles": [1, 3], "radius": [0.5, 1.5]}},
                      scenario_dir=SCENARIOS)


def test_dask_rows_equal_in_process_rows(cluster, plan):
    local = run_batch(plan, threads=2)
    seen: list[int] = []
    remote = run_batch(plan, scheduler=cluster.scheduler_address, block=3,
                       progress=lambda done, total: seen.append(done))
    assert remote.complete and not remote.cancelled
    assert remote.rows == local.rows
    assert seen[-1] == len(plan)


def test_a_failing_run_on_a_worker_is_recorded(cluster, plan):
    runs = list(plan.runs[:4])
    runs[1] = replace(runs[1], scenario=replace(runs[1].scenario,
                                                sim=replace(runs[1].scenario.sim, dt=math.nan)))
    result = run_batch(runs, scheduler=cluster.scheduler_address, block=4, grid_keys=plan.grid_keys)
    assert [r["error"] is not None for r in result.rows] == [False, True, False, False]
    local = run_batch(plan.runs[:4], threads=1, grid_keys=plan.grid_keys)
    assert result.rows[0] == local.rows[0] and result.rows[2:] == local.rows[2:]


def test_api_jobs_on_the_cluster_equal_in_process(cluster, plan, tmp_path):
    import time

    from quadavoid_app.batch.jobs import TERMINAL, JobManager

    with JobManager(tmp_path / "runs.sqlite3", scenario_dir=SCENARIOS,
                    scheduler=cluster.scheduler_address) as jobs:
        job = jobs.submit(plan.description)
        end = time.monotonic() + 60
        while jobs.get(job["id"], rows=False)["status"] not in TERMINAL and time.monotonic() < end:
            time.sleep(0.05)
        done = jobs.get(job["id"])
    assert done["status"] == "done"
    assert done["rows"] == list(run_batch(plan, threads=2).rows)


LAWS_BATCH = {"base": "paper-single-left", "overrides": {"sim.duration": 40},
              "grid": {"random.speed": [[0, 0], [0, 1.0]],
                       "controller.law": ["thanh2018", "thanh2018-relative", "apf", "vo"]},
              "random": {"fields": 2, "seed": 11, "obstacles": [2, 4], "radius": [0.5, 1.5],
                         "clearance": 2.0, "region": [[-2, 3], [14, 21]]}}


def test_a_laws_batch_gives_the_same_rows_twice_and_on_dask(cluster):
    plan = plan_batch(LAWS_BATCH, scenario_dir=SCENARIOS)
    assert len(plan) == 16
    first = run_batch(plan, threads=2)
    again = run_batch(plan, threads=1)
    remote = run_batch(plan, scheduler=cluster.scheduler_address, block=5)
    assert first.rows == again.rows == remote.rows
    assert {r["controller.law"] for r in first.rows} == {"thanh2018", "thanh2018-relative", "apf", "vo"}
