"""Batch jobs flown in a process of their own (as ``quadavoid serve`` flies them): the same rows
as in this process, errors and cancelling as there, and a killed batch process leaves its job
interrupted with its rows, resumable on a new one."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

from batch.test_batch_jobs import LARGE, SCENARIOS, SMALL, wait_for
from quadavoid_app.batch.jobs import TERMINAL, JobManager, JobStatus
from quadavoid_app.batch.process import BatchProcess
from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import plan_batch

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads process priorities")

SLOW = 120.0
"""Generous bound for a process's start on a loaded machine (imports, the kernel loading) [s]."""


@pytest.fixture(scope="module")
def jobs(tmp_path_factory):
    manager = JobManager(tmp_path_factory.mktemp("data") / "runs.sqlite3", scenario_dir=SCENARIOS,
                         process=True)
    manager.warm()
    yield manager
    pid = manager.process_pid
    manager.close()
    assert pid is None or not Path(f"/proc/{pid}").exists() or \
        Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"


def test_jobs_fly_in_their_own_process_with_the_rows_of_this_one(jobs):
    pid = jobs.process_pid
    assert pid is not None and pid != os.getpid()
    # below this process's priority, as the workers of headless runs
    assert os.getpriority(os.PRIO_PROCESS, pid) > os.getpriority(os.PRIO_PROCESS, 0)
    job = jobs.submit(SMALL)
    wait_for(jobs, job["id"], lambda j: j["status"] in TERMINAL, SLOW)
    done = jobs.get(job["id"])
    assert done["status"] == JobStatus.DONE
    expected = run_batch(plan_batch(SMALL, scenario_dir=SCENARIOS))
    assert done["rows"] == list(expected.rows)
    assert done["aggregate"] == expected.aggregate().to_dict()
    assert jobs.process_pid == pid  # one process for every job


def test_a_run_found_invalid_there_fails_the_job_with_its_error(jobs):
    bad = {"base": "paper-single-left",
           "grid": {"controller.d_active": [6.0, 9.0], "controller.d_detect": [10.0, 8.0]}}
    job = jobs.submit(bad)
    done = wait_for(jobs, job["id"], lambda j: j["status"] in TERMINAL, SLOW)
    assert done["status"] == JobStatus.FAILED
    assert done["error"].startswith("grid:") and "d_active" in done["error"]


def test_cancel_there_and_a_killed_batch_process(jobs):
    job = jobs.submit(LARGE)
    wait_for(jobs, job["id"], lambda j: j["progress"]["done"] > 0, SLOW)
    assert jobs.cancel(job["id"], wait=SLOW)["status"] == JobStatus.CANCELLED
    kept = len(jobs.get(job["id"])["rows"])
    assert 0 < kept < 400
    jobs.resume(job["id"])
    wait_for(jobs, job["id"], lambda j: j["progress"]["done"] > kept, SLOW)
    killed = jobs.process_pid
    assert killed is not None
    os.kill(killed, signal.SIGKILL)
    # the job stops as interrupted, what it finished kept; resumed, a new process flies the rest
    stopped = wait_for(jobs, job["id"], lambda j: j["status"] in TERMINAL, SLOW)
    assert stopped["status"] == JobStatus.INTERRUPTED and stopped["progress"]["done"] > kept
    jobs.resume(job["id"])
    done = wait_for(jobs, job["id"], lambda j: j["status"] in TERMINAL, SLOW)
    assert done["status"] == JobStatus.DONE and done["progress"]["done"] == 400
    assert jobs.process_pid not in (None, killed)
    rows = jobs.get(job["id"])["rows"]
    assert [r["run"] for r in rows] == list(range(400))


def test_closing_while_it_loads_the_kernel_ends_it_at_once():
    """A server stopped during its first seconds does not wait out the close's grace for a
    process that is still loading the kernel (it cannot read the pipe until it has)."""
    proc = BatchProcess()
    with proc._lock:
        proc._running()  # started, its kernel not yet loaded
    started = proc._proc
    assert not proc._ready.is_set()
    proc.close()
    assert started.exitcode == -signal.SIGKILL


def test_closing_once_ready_lets_it_end_by_itself():
    proc = BatchProcess()
    proc.warm().wait(SLOW)
    started = proc._proc
    proc.close()
    assert started.exitcode == 0


def test_a_job_cancelled_while_the_process_loads_its_kernel_stops_at_once():
    """A job cancelled while the batch process still loads its kernel (minutes with a cold cache or
    on a loaded machine) stopped only once the kernel was there, "running" until then: the load
    benchmark's job still flying 120 s after its cancel."""
    import contextlib
    import threading

    from quadavoid_app.batch.process import CancelledBeforeFlight

    proc = BatchProcess(threads=1)
    cancel = threading.Event()
    cancel.set()
    description = {"base": "paper-single-left", "grid": {"controller.k1": [0.2]}}
    try:
        # the process has only just been started: it cannot have loaded its kernel yet
        with pytest.raises(CancelledBeforeFlight):
            proc.fly(description, scenario_dir=SCENARIOS, skip=frozenset(), cancel=cancel,
                     on_rows=lambda rows: None)
        assert proc.pid is not None
        # and while warm() holds the process, waiting for its kernel
        def warm() -> None:
            with contextlib.suppress(Exception):  # ended by the close below, still loading
                proc.warm()

        warming = threading.Thread(target=warm, daemon=True)
        warming.start()
        with pytest.raises(CancelledBeforeFlight):
            proc.fly(description, scenario_dir=SCENARIOS, skip=frozenset(), cancel=cancel,
                     on_rows=lambda rows: None)
    finally:
        proc.close()
