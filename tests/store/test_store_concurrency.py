"""The SQLite file under concurrent writers: the run store and the batch jobs share it.

Threads store runs while others submit, cancel and resume batch jobs on the
same file, as API requests do under load. No call may fail because another
one writes, and afterwards every job has stopped (done, cancelled, failed or
interrupted): none is left queued or running for good.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from quadavoid_app.batch.jobs import TERMINAL, JobManager, JobStatus
from quadavoid_app.errors import Busy, InvalidInput
from quadavoid_app.store import RunStore

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
TINY = {"base": "paper-single-left", "overrides": {"sim.duration": 2.0}, "grid": {"k1": [0.2, 0.3, 0.4]}}


def _hammer(n_threads: int, work, seconds: float) -> list[BaseException]:
    errors: list[BaseException] = []
    stop = time.monotonic() + seconds

    def loop(k: int) -> None:
        i = 0
        while time.monotonic() < stop:
            try:
                work(k, i)
            except BaseException as exc:  # noqa: BLE001 - collected for the assertion
                errors.append(exc)
            i += 1

    threads = [threading.Thread(target=loop, args=(k,)) for k in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return errors


def test_runs_and_jobs_write_the_same_file_without_failing(tmp_path):
    db = tmp_path / "data" / "runs.sqlite3"
    store = RunStore(db, capacity=50)
    jobs = JobManager(db, scenario_dir=SCENARIOS, threads=1, max_queued=1000, capacity=100_000)
    result = {"outcome": "arrived", "events": [], "pad": "x" * 2000}
    ids: list[str] = []

    def work(k: int, i: int) -> None:
        kind = (k + i) % 5
        if kind == 0:
            store.add({"name": "s"}, result)
            store.recent(20)
        elif kind == 1:
            try:
                ids.append(jobs.submit(TINY)["id"])
            except Busy:
                pass  # the queue is full (a fast machine submits faster than one thread flies): an answer
        elif kind == 2 and ids:
            jobs.cancel(ids[-1], wait=0.2)
        elif kind == 3 and ids:
            try:
                jobs.resume(ids[i % len(ids)])
            except (InvalidInput, Busy):
                pass  # not resumable now: an answer, not a failure
        else:
            jobs.recent(10)
            len(store)

    try:
        errors = _hammer(8, work, seconds=4.0)
        assert errors == [], f"{len(errors)} calls failed, first: {errors[0]!r}"
        for job_id in set(ids):
            jobs.cancel(job_id, wait=10.0)
        states = [jobs.get(i, rows=False)["status"] for i in set(ids)]
        assert states and all(s in TERMINAL for s in states), states
        # and each is resumable or finished: a cancelled one resumes
        cancelled = [i for i in set(ids) if jobs.get(i, rows=False)["status"] == JobStatus.CANCELLED]
        if cancelled:
            assert jobs.resume(cancelled[0])["status"] in (JobStatus.QUEUED, JobStatus.RUNNING,
                                                          JobStatus.DONE)
    finally:
        jobs.close()
        store.close()


def test_cancelling_a_queued_job_is_at_once(tmp_path):
    db = tmp_path / "runs.sqlite3"
    with JobManager(db, scenario_dir=SCENARIOS, threads=1) as jobs:
        sweep = {"k1": [0.1 + 0.002 * i for i in range(200)]}
        long = jobs.submit({"base": "paper-single-left", "grid": sweep})
        queued = jobs.submit(TINY)
        out = jobs.cancel(queued["id"])
        # at once: cancelled while the job before it still flies (it did not wait its turn; a
        # wall-clock bound here broke on a loaded machine)
        assert out["status"] == JobStatus.CANCELLED
        assert jobs.get(long["id"], rows=False)["status"] in (JobStatus.QUEUED, JobStatus.RUNNING)
        jobs.cancel(long["id"])
        assert jobs.get(long["id"], rows=False)["status"] == JobStatus.CANCELLED
        # a cancelled job resumes, and its stale queue entry does not fly it twice
        jobs.resume(queued["id"])
        end = time.monotonic() + 60
        while jobs.get(queued["id"], rows=False)["status"] not in TERMINAL and time.monotonic() < end:
            time.sleep(0.05)
        final = jobs.get(queued["id"])
        assert final["status"] == JobStatus.DONE and [r["run"] for r in final["rows"]] == [0, 1, 2]


def test_a_job_whose_worker_crashes_is_not_left_running(tmp_path, monkeypatch):
    import quadavoid_app.batch.jobs as jobs_module

    def boom(*args, **kwargs):
        raise RuntimeError("worker bug")

    monkeypatch.setattr(jobs_module, "aggregate", boom)  # _finish itself raises
    with JobManager(tmp_path / "runs.sqlite3", scenario_dir=SCENARIOS, threads=1) as jobs:
        job = jobs.submit(TINY)
        end = time.monotonic() + 30
        while jobs.get(job["id"], rows=False)["status"] in (JobStatus.QUEUED, JobStatus.RUNNING):
            assert time.monotonic() < end, "the job stayed running"
            time.sleep(0.05)
        monkeypatch.undo()
        assert jobs.get(job["id"], rows=False)["status"] == JobStatus.FAILED


@pytest.mark.parametrize("damage", ["garbage", "pages"])
def test_a_damaged_database_is_one_clear_error(tmp_path, damage):
    from quadavoid_app.errors import QuadavoidError

    db = tmp_path / "runs.sqlite3"
    if damage == "garbage":
        db.write_bytes(b"not a database at all " * 200)
    else:
        with RunStore(db) as store:
            for _ in range(40):
                store.add({"name": "x", "pad": "y" * 3000}, {"outcome": "arrived", "pad": "z" * 3000})
        raw = bytearray(db.read_bytes())
        for i in range(8192, min(len(raw), 60000)):
            raw[i] = (raw[i] * 7 + 13) % 256
        db.write_bytes(bytes(raw))
    with pytest.raises(QuadavoidError) as info:
        RunStore(db)
    assert str(db) in str(info.value) and "\n" not in str(info.value)
