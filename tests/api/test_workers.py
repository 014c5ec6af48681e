"""Headless runs and trajectory downloads are computed in worker processes, not in the live
session's process (whose GIL the viewer needs), at a lower priority, and a dead worker is replaced."""

from __future__ import annotations

import csv
import importlib
import io
import os
import signal
import threading
import time
import warnings
from concurrent.futures.process import BrokenProcessPool

import pytest

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

import quadavoid_app.api.workers as workers
import quadavoid_app.export as export
from quadavoid_app.api import create_app
from quadavoid_app.api.workers import WorkerPool, worker_info
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

core_simulate = importlib.import_module("quadavoid_app.core.simulate")


@pytest.fixture
def client(tmp_path, scenario_dir):
    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store, viewer_url=None)
    with TestClient(app, base_url="http://127.0.0.1") as c:
        yield c
    store.close()


def _refuse(*args, **kwargs):
    raise AssertionError("computed in the live process")


def test_a_headless_run_and_its_downloads_are_not_computed_in_the_live_process(client, monkeypatch):
    # in this process simulating and writing trajectories now fail; the workers have their own modules
    for module, name in ((core_simulate, "simulate"), (workers, "simulate"), (export, "trajectory_csv"),
                         (export, "trajectory_json"), (workers, "trajectory_csv"),
                         (workers, "trajectory_json")):
        monkeypatch.setattr(module, name, _refuse)
    r = client.post("/api/runs", json={"name": "paper-single-left"})
    assert r.status_code == 201, r.text
    run = r.json()
    assert run["outcome"] == "arrived"
    for rate in (None, 10):  # the run's own trajectory, then one flown again at another rate
        params = {"format": "csv", **({"rate": rate} if rate else {})}
        r = client.get(f"/api/runs/{run['id']}/trajectory", params=params)
        assert r.status_code == 200, r.text
        rows = list(csv.DictReader(io.StringIO(r.text)))
        assert rows and float(rows[-1]["t"]) == pytest.approx(run["arrival_time"], abs=0.1)
        assert r.headers["content-disposition"].startswith('attachment; filename="paper-single-left-')
    r = client.get(f"/api/runs/{run['id']}/trajectory", params={"rate": 10})
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    body = r.json()
    assert body["rate"] == 10.0 and body["run"] == run["id"] and body["samples"] == len(body["rows"])
    client.post("/api/session/step", json={"periods": 20})
    r = client.get("/api/session/trajectory", params={"format": "csv"})
    assert r.status_code == 200 and len(r.text.splitlines()) > 2


def test_workers_are_other_processes_at_a_lower_priority():
    pool = WorkerPool(1)
    try:
        info = pool.call(worker_info)
    finally:
        pool.close()
    assert info["pid"] != os.getpid()
    if os.uname().sysname == "Linux" and os.getpriority(os.PRIO_PROCESS, 0) < 19:
        assert info["nice"] > os.getpriority(os.PRIO_PROCESS, 0)


def test_closing_the_pool_does_not_wait_for_the_work_in_flight():
    # a worker still loading the compiled kernel, or flying a run whose request was cut off, held
    # the server's stop for as long (up to 13 s measured under load): the workers are stopped now
    pool = WorkerPool(1)
    pool.call(worker_info)  # started
    outcome: list[BaseException] = []

    def work() -> None:
        try:
            pool.call(time.sleep, 3600)
        except BaseException as exc:  # noqa: BLE001 - checked below
            outcome.append(exc)

    caller = threading.Thread(target=work, daemon=True)
    caller.start()
    time.sleep(0.5)  # the call reaches the worker
    closer = threading.Thread(target=pool.close, daemon=True)
    closer.start()
    closer.join(120)  # a guard against a hang, not a measure of speed: the work takes an hour
    caller.join(120)
    assert not closer.is_alive() and not caller.is_alive()
    assert len(outcome) == 1 and isinstance(outcome[0], (BrokenProcessPool, RuntimeError)), outcome


def test_a_killed_worker_is_replaced_and_the_server_keeps_running(client):
    pool = client.app.state.runner.pool
    first = pool.call(worker_info)["pid"]
    os.kill(first, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not _dead(first):
        time.sleep(0.05)
    for name in ("paper-single-right", "paper-single-left"):  # a broken pool would refuse every one
        r = client.post("/api/runs", json={"name": name})
        assert r.status_code == 201, r.text
    assert pool.call(worker_info)["pid"] != first


def _dead(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as fh:
            return any(line.startswith("State:") and "Z" in line for line in fh)
    except FileNotFoundError:
        return True


def test_closing_ends_workers_spawned_with_sigterm_ignored():
    # the API's process, stopping, ignores SIGTERM; a worker spawned then inherits that (dispositions
    # survive exec), and closing waited for its work: past 20 s in CI, where a stop must take seconds
    pool = WorkerPool(1)
    old = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        busy = threading.Thread(target=lambda: _call_quietly(pool, time.sleep, 60.0), daemon=True)
        busy.start()
        deadline = time.monotonic() + 60.0
        while not _pool_processes(pool) and time.monotonic() < deadline:
            time.sleep(0.05)
        processes = _pool_processes(pool)
        assert processes, "the worker did not start"
    finally:
        signal.signal(signal.SIGTERM, old)
    time.sleep(1.0)  # the worker has taken the minute's work
    started = time.monotonic()
    pool.close()
    took = time.monotonic() - started
    assert all(not p.is_alive() for p in processes)
    assert took < 30.0, took  # the work alone would have held it 60 s


def _pool_processes(pool: WorkerPool) -> list:
    executor = pool._executor
    return list((getattr(executor, "_processes", None) or {}).values()) if executor is not None else []


def _call_quietly(pool: WorkerPool, fn, *args) -> None:
    try:
        pool.call(fn, *args)
    except Exception:  # closed under it: its caller gets an error
        pass
