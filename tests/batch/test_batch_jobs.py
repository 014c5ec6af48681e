"""Batch jobs: run in the background, cancel, kept in SQLite across a restart, resumed."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadavoid_app.batch.jobs import TERMINAL, JobManager, JobStatus
from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import BatchLimits, plan_batch
from quadavoid_app.errors import InvalidInput, NotFound
from quadavoid_app.store import RunStore

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]
SMALL = {"name": "small", "base": PAPER, "grid": {"k1": [0.2, 0.4], "k2": [0.4]}}
# 400 runs of 20-30 s simulated: a few seconds of both cores
LARGE = {"name": "large", "base": PAPER,
         "grid": {"k1": [0.1 + 0.004 * i for i in range(50)], "k2": [0.3, 0.5]}}


def wait_for(jobs: JobManager, job_id: str, pred, timeout: float = 60.0) -> dict:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        job = jobs.get(job_id, rows=False)
        if pred(job):
            return job
        time.sleep(0.02)
    raise AssertionError(f"timed out: {jobs.get(job_id, rows=False)}")


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "data" / "runs.sqlite3"


def test_a_job_runs_in_the_background_and_gives_the_batch_rows(db):
    with JobManager(db, scenario_dir=SCENARIOS) as jobs:
        job = jobs.submit(SMALL)
        assert job["status"] in (JobStatus.QUEUED, JobStatus.RUNNING)
        assert job["progress"]["total"] == 8 and "rows" not in job
        wait_for(jobs, job["id"], lambda j: j["status"] == JobStatus.DONE)
        done = jobs.get(job["id"])
        assert done["progress"] == {"done": 8, "total": 8, "fraction": 1.0}
        expected = run_batch(plan_batch(SMALL, scenario_dir=SCENARIOS))
        assert done["rows"] == list(expected.rows)
        assert done["aggregate"] == expected.aggregate().to_dict()
        assert done["columns"][:4] == ["run", "scenario", "controller.k1", "controller.k2"]
        assert jobs.get(job["id"], offset=5, limit=2)["rows"] == list(expected.rows[5:7])
        assert [j["id"] for j in jobs.recent()] == [job["id"]]


def test_bad_descriptions_are_refused_at_once(db):
    with JobManager(db, scenario_dir=SCENARIOS, limits=BatchLimits(max_runs=10)) as jobs:
        with pytest.raises(InvalidInput) as info:
            jobs.submit({"base": "paper-single-left", "grid": {"k1": [0.1 * i for i in range(1, 20)]}})
        assert info.value.field == "grid"
        with pytest.raises(InvalidInput):  # no file paths from a request
            jobs.submit({"base": str(SCENARIOS / "paper-single-left.json")})
        with pytest.raises(NotFound):
            jobs.submit({"base": "nope"})
        with pytest.raises(NotFound):
            jobs.get("0123456789ab")
        assert jobs.recent() == []


def test_cancel_stops_promptly_and_keeps_the_rows(db):
    with JobManager(db, scenario_dir=SCENARIOS) as jobs:
        job = jobs.submit(LARGE)
        wait_for(jobs, job["id"], lambda j: j["progress"]["done"] > 0)
        out = jobs.cancel(job["id"])
        # promptly: it answers cancelled with most of the batch unflown (not by a wall-clock
        # bound, which a loaded machine broke), and nothing flies after the answer
        assert out["status"] == JobStatus.CANCELLED
        full = jobs.get(job["id"])
        assert 0 < len(full["rows"]) < 400
        assert full["aggregate"]["runs"] == len(full["rows"])
        time.sleep(0.5)
        assert len(jobs.get(job["id"])["rows"]) == len(full["rows"])


def test_cancel_a_queued_job(db):
    with JobManager(db, scenario_dir=SCENARIOS) as jobs:
        first = jobs.submit(LARGE)
        second = jobs.submit(SMALL)
        assert jobs.cancel(second["id"])["status"] == JobStatus.CANCELLED
        jobs.cancel(first["id"])
        assert jobs.get(second["id"])["rows"] == []


def test_jobs_survive_a_restart_and_resume(db):
    jobs = JobManager(db, scenario_dir=SCENARIOS)
    job = jobs.submit(LARGE)
    queued = jobs.submit(SMALL)
    wait_for(jobs, job["id"], lambda j: j["progress"]["done"] >= 40)
    jobs.close()  # the server stops in the middle

    jobs = JobManager(db, scenario_dir=SCENARIOS)
    try:
        kept = jobs.get(job["id"])
        assert kept["status"] == JobStatus.INTERRUPTED
        assert 40 <= len(kept["rows"]) < 400
        assert kept["progress"]["done"] == len(kept["rows"])
        assert jobs.get(queued["id"])["status"] == JobStatus.INTERRUPTED

        jobs.resume(job["id"])
        wait_for(jobs, job["id"], lambda j: j["status"] in TERMINAL)
        final = jobs.get(job["id"])
        assert final["status"] == JobStatus.DONE
        assert [r["run"] for r in final["rows"]] == list(range(400))
        # finished rows were kept, not re-flown (blocks finish out of order: match by run)
        by_run = {r["run"]: r for r in final["rows"]}
        assert all(by_run[r["run"]] == r for r in kept["rows"])
        with pytest.raises(InvalidInput):
            jobs.resume(job["id"])  # done: nothing to resume
        jobs.resume(queued["id"])
        wait_for(jobs, queued["id"], lambda j: j["status"] == JobStatus.DONE)
    finally:
        jobs.close()


def test_a_killed_server_leaves_its_job_interrupted_with_its_rows(db):
    code = (
        "import sys, time\n"
        "from quadavoid_app.batch.jobs import JobManager\n"
        f"jobs = JobManager({str(db)!r}, scenario_dir={str(SCENARIOS)!r})\n"
        f"print(jobs.submit({LARGE!r})['id'], flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        job_id = proc.stdout.readline().strip()
        end = time.monotonic() + 60
        while time.monotonic() < end:
            with sqlite3.connect(db) as con:
                done = con.execute("SELECT done FROM batches WHERE id = ?", (job_id,)).fetchone()[0]
            if done >= 40:
                break
            time.sleep(0.05)
        proc.kill()  # no clean shutdown: the job is left 'running' in the file
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    with JobManager(db, scenario_dir=SCENARIOS) as jobs:
        job = jobs.get(job_id)
        assert job["status"] == JobStatus.INTERRUPTED
        assert len(job["rows"]) >= 40 and job["progress"]["done"] == len(job["rows"])
        assert job["aggregate"]["runs"] == len(job["rows"])


def test_tables_live_beside_the_run_store(db):
    store = RunStore(db)
    store.add({"name": "x"}, {"scenario": "x", "outcome": "arrived"})
    with JobManager(db, scenario_dir=SCENARIOS) as jobs:
        job = jobs.submit(SMALL)
        wait_for(jobs, job["id"], lambda j: j["status"] == JobStatus.DONE)
    assert len(store) == 1
    store.close()
    RunStore(db).close()  # the run store still opens the shared file
    with sqlite3.connect(db) as con:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    assert {"runs", "batches", "batch_rows"} <= tables


def test_delete(db):
    with JobManager(db, scenario_dir=SCENARIOS) as jobs:
        job = jobs.submit(SMALL)
        jobs.delete(job["id"])
        with pytest.raises(NotFound):
            jobs.get(job["id"])


def test_a_combination_found_invalid_later_fails_the_job_with_its_error(db):
    bad = {"base": "paper-single-left",
           "grid": {"controller.d_active": [6.0, 9.0], "controller.d_detect": [10.0, 8.0]}}
    with JobManager(db, scenario_dir=SCENARIOS) as jobs:
        job = jobs.submit(bad)  # accepted: every value is valid on its own
        done = wait_for(jobs, job["id"], lambda j: j["status"] in TERMINAL)
        assert done["status"] == JobStatus.FAILED
        assert done["error"].startswith("grid:") and "d_active" in done["error"]
