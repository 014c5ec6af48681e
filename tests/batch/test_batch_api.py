"""/api/batches through a client: start, progress, rows, errors, cancel, a server restart."""

from __future__ import annotations

import csv
import io
import time
import warnings

import pytest

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from quadavoid_app.api import create_app
from quadavoid_app.batch.jobs import JobManager
from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import plan_batch
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]
GRID = {"name": "api-grid", "base": PAPER, "grid": {"controller.k1": [0.2, 0.4], "controller.k2": [0.3, 0.5]}}
LARGE = {"name": "api-large", "base": PAPER,
         "grid": {"k1": [0.1 + 0.004 * i for i in range(50)], "k2": [0.3, 0.5]}}


def make_app(tmp_path, scenario_dir):
    store = RunStore.open(tmp_path / "data")
    app = create_app(LiveSession(load_scenario("paper-single-left", scenario_dir)),
                     scenario_dir=scenario_dir, store=store)
    assert isinstance(app.state.jobs, JobManager)
    return app, store


@pytest.fixture
def server(tmp_path, scenario_dir):
    app, store = make_app(tmp_path, scenario_dir)
    with TestClient(app, base_url="http://127.0.0.1") as client:
        yield client, app
    app.state.jobs.close()
    store.close()


def poll(client, job_id, pred, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        body = client.get(f"/api/batches/{job_id}", params={"rows": False}).json()
        if pred(body):
            return body
        time.sleep(0.02)
    raise AssertionError(body)


def test_start_poll_and_read_the_rows(server, scenario_dir):
    client, _ = server
    r = client.post("/api/batches", json=GRID)
    assert r.status_code == 202, r.text
    job = r.json()  # accepted before it is flown: queued or running, not done
    assert r.headers["location"] == f"/api/batches/{job['id']}"
    assert job["progress"]["total"] == 16 and job["status"] in ("queued", "running")
    poll(client, job["id"], lambda b: b["status"] == "done")
    body = client.get(f"/api/batches/{job['id']}").json()
    expected = run_batch(plan_batch(GRID, scenario_dir=scenario_dir))
    assert body["rows"] == list(expected.rows)  # identical to the in-process batch
    assert body["aggregate"]["runs"] == 16
    assert body["aggregate"]["success_rate"] == expected.aggregate().success_rate
    page = client.get(f"/api/batches/{job['id']}", params={"offset": 10, "limit": 3}).json()
    assert [row["run"] for row in page["rows"]] == [10, 11, 12]
    text = client.get(f"/api/batches/{job['id']}/rows", params={"format": "csv"})
    assert text.headers["content-type"].startswith("text/csv")
    assert len(list(csv.DictReader(io.StringIO(text.text)))) == 16
    assert [b["id"] for b in client.get("/api/batches").json()] == [job["id"]]


def test_a_job_without_the_oracle_leaves_its_columns_empty(server):
    client, _ = server
    body = {"name": "api-no-oracle", "base": "paper-single-left", "oracle": False,
            "random": {"fields": 3, "obstacles": [1, 3], "radius": [0.5, 1.5]}}
    r = client.post("/api/batches", json=body)
    assert r.status_code == 202, r.text
    poll(client, r.json()["id"], lambda b: b["status"] == "done")
    rows = client.get(f"/api/batches/{r.json()['id']}").json()["rows"]
    assert len(rows) == 3 and all(row["outcome"] for row in rows)
    assert all(row["solvable"] is None and row["shortest_path"] is None for row in rows)
    with_oracle = client.post("/api/batches", json={**body, "oracle": True}).json()["id"]
    poll(client, with_oracle, lambda b: b["status"] == "done")
    assert all(isinstance(row["solvable"], bool)
               for row in client.get(f"/api/batches/{with_oracle}").json()["rows"])


@pytest.mark.parametrize(("body", "field"), [
    ({"base": "paper-single-left", "grid": {"k1": [0.3, -1.0]}}, "grid"),
    ({"base": "paper-single-left", "grdi": {}}, "body.grdi"),
    ({"base": "../secret"}, "base"),
    ({"name": "../x", "base": "paper-single-left"}, "name"),
    ({"name": "a\r\nX-Evil: 1", "base": "paper-single-left"}, "name"),
    ({"base": "paper-single-left", "random": {"fields": 2, "seed": -1}}, "body.random.seed"),
    ({"base": "paper-single-left", "grid": {"k1": [0.1 + 0.0001 * i for i in range(150)],
                                            "k2": [0.2 + 0.001 * i for i in range(150)]}}, "grid"),
])
def test_bad_batches_get_422_naming_the_field(server, body, field):
    client, _ = server
    r = client.post("/api/batches", json=body)
    assert r.status_code == 422, r.text
    detail = r.json()
    assert detail.get("field") == field or detail["detail"].startswith(field)


def test_unknown_ids_are_404(server):
    client, _ = server
    assert client.get("/api/batches/0123456789ab").status_code == 404
    assert client.post("/api/batches/0123456789ab/cancel").status_code == 404
    assert client.post("/api/batches", json={"base": "no-such"}).status_code == 404


def test_cancel_and_delete(server):
    client, _ = server
    job = client.post("/api/batches", json=LARGE).json()
    poll(client, job["id"], lambda b: b["progress"]["done"] > 0)
    r = client.post(f"/api/batches/{job['id']}/cancel")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    kept = client.get(f"/api/batches/{job['id']}").json()
    assert 0 < len(kept["rows"]) < 400
    assert client.delete(f"/api/batches/{job['id']}").status_code == 204
    assert client.get(f"/api/batches/{job['id']}").status_code == 404


def test_jobs_survive_a_server_restart(tmp_path, scenario_dir):
    app, store = make_app(tmp_path, scenario_dir)
    with TestClient(app, base_url="http://127.0.0.1") as client:
        job = client.post("/api/batches", json=LARGE).json()
        poll(client, job["id"], lambda b: b["progress"]["done"] >= 40)
    app.state.jobs.close()
    store.close()

    app, store = make_app(tmp_path, scenario_dir)
    try:
        with TestClient(app, base_url="http://127.0.0.1") as client:
            body = client.get(f"/api/batches/{job['id']}").json()
            assert body["status"] == "interrupted" and len(body["rows"]) >= 40
            assert client.post(f"/api/batches/{job['id']}/resume").status_code == 200
            done = poll(client, job["id"], lambda b: b["status"] == "done")
            assert done["progress"]["done"] == 400
    finally:
        app.state.jobs.close()
        store.close()


def test_openapi_lists_the_batch_routes(server):
    client, _ = server
    paths = client.get("/openapi.json").json()["paths"]
    assert set(paths["/api/batches"]) == {"get", "post"}
    assert "/api/batches/{batch_id}" in paths and "/api/batches/{batch_id}/cancel" in paths
