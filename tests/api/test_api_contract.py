"""The API's answers on a real uvicorn server: live edits that keep the flight meaningful (an
obstacle put onto the vehicle is a 409), exports with the same columns in CSV, JSON and Parquet,
and the cases a schemathesis client found (each answer checked against the OpenAPI description)."""

from __future__ import annotations

import csv
import io
import time

import httpx
import pyarrow.parquet as pq
import pytest
import schemathesis


@pytest.fixture(scope="module")
def api(real_api):
    client, session, app = real_api
    return client, session, schemathesis.openapi.from_dict(app.openapi())


def _conforms(described, path: str, method: str, response: httpx.Response) -> None:
    """The answer has a documented status, content type and body (schemathesis's check)."""
    described[path][method].validate_response(response)


def _load(client, name: str = "paper-single-left") -> dict:
    r = client.post("/api/session/load", json={"name": name})
    assert r.status_code == 200, r.text
    return r.json()


# --- live edits that keep the flight meaningful -------------------------------------------


def test_an_obstacle_moved_onto_the_vehicle_is_a_409_naming_it_and_changes_nothing(api):
    client, session, described = api
    _load(client)
    client.post("/api/session/step", json={"periods": 620})  # t = 6.2 s
    before = client.get("/api/session").json()
    # the move the README once showed: it dropped O1 onto the vehicle (a collision made by the edit)
    r = client.put("/api/session/obstacles/O1", json={"position": [6, 12, 10]})
    assert r.status_code == 409, r.text
    assert "onto the vehicle" in r.json()["detail"] and r.json()["field"] == "position"
    _conforms(described, "/api/session/obstacles/{obstacle_id}", "PUT", r)
    after = client.get("/api/session").json()
    assert after["version"] == before["version"] and after["obstacles"][0]["position"] == [8.0, 15.0, 10.0]
    # grown onto it, or added onto it: the same
    x, y, z = after["position"]
    r = client.put("/api/session/obstacles/O1", json={"position": [x + 2.6, y, z]})
    assert r.status_code == 200, r.text
    r = client.put("/api/session/obstacles/O1", json={"radius": 2.5})
    assert r.status_code == 409 and r.json()["field"] == "radius"
    r = client.post("/api/session/obstacles", json={"position": [x, y + 0.5, z], "radius": 1.0})
    assert r.status_code == 409 and "onto the vehicle" in r.json()["detail"]
    _conforms(described, "/api/session/obstacles", "POST", r)
    assert [o["id"] for o in client.get("/api/session").json()["obstacles"]] == ["O1"]


def test_an_obstacle_moved_ahead_is_avoided(api):
    client, session, _ = api
    _load(client)
    client.post("/api/session/step", json={"periods": 300})
    x, y, z = client.get("/api/session").json()["position"]
    # 6 m ahead on the way to the target: detected, avoided, arrived
    r = client.put("/api/session/obstacles/O1", json={"position": [x + 6 * 0.41, y + 6 * 0.91, z]})
    assert r.status_code == 200, r.text
    st = client.post("/api/session/step", json={"periods": 3000}).json()
    assert st["outcome"] == "arrived" and st["min_clearance"] > 0.0


# --- exports: the same columns in every format ----------------------------------------------


def _csv(r: httpx.Response) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(io.StringIO(r.text)))
    return rows[0], rows[1:]


def test_a_run_trajectory_has_the_same_columns_in_csv_json_and_parquet(api):
    client, _, described = api
    run = client.post("/api/runs", json={"name": "paper-multi-18-24"}).json()
    url = f"/api/runs/{run['id']}/trajectory"
    header, rows = _csv(client.get(url, params={"format": "csv", "rate": 10}))
    assert "dist_O1" in header
    j = client.get(url, params={"format": "json", "rate": 10})
    _conforms(described, "/api/runs/{run_id}/trajectory", "GET", j)
    assert j.json()["columns"] == header and len(j.json()["rows"]) == len(rows)
    k = header.index("dist_O2")
    assert [r[k] for r in j.json()["rows"]] == pytest.approx([float(r[k]) for r in rows])
    p = client.get(url, params={"format": "parquet", "rate": 10})
    assert p.status_code == 200 and p.headers["content-type"] == "application/vnd.apache.parquet"
    assert p.headers["content-disposition"].endswith('.parquet"')
    _conforms(described, "/api/runs/{run_id}/trajectory", "GET", p)
    table = pq.read_table(io.BytesIO(p.content))
    assert table.column_names == header and table.num_rows == len(rows)
    assert table.column("dist_O2").to_pylist() == pytest.approx([float(r[k]) for r in rows])
    assert table.column("mode").to_pylist() == [r[header.index("mode")] for r in rows]
    assert table.schema.field("x").metadata == {b"unit": b"m"}


def test_the_live_trajectory_has_the_same_columns_in_every_format_ghost_included(api):
    client, _, described = api
    _load(client)
    client.put("/api/session/ghost", json={"law": "vo"})
    client.post("/api/session/step", json={"periods": 200})
    header, rows = _csv(client.get("/api/session/trajectory", params={"format": "csv"}))
    assert header[-2:] == ["vehicle", "law"] and "dist_O1" in header
    j = client.get("/api/session/trajectory", params={"format": "json"})
    _conforms(described, "/api/session/trajectory", "GET", j)
    body = j.json()
    assert body["columns"] == header and body["ghost"]["columns"] == header
    assert len(body["rows"]) + len(body["ghost"]["rows"]) == len(rows)
    assert body["rows"][0][-2:] == ["vehicle", "thanh2018"]
    assert body["ghost"]["rows"][0][-2:] == ["ghost", "vo"]
    p = client.get("/api/session/trajectory", params={"format": "parquet"})
    assert p.status_code == 200, p.text
    table = pq.read_table(io.BytesIO(p.content))
    assert table.column_names == header and table.num_rows == len(rows)
    assert table.column("vehicle").to_pylist() == [r[-2] for r in rows]
    client.put("/api/session/ghost", json={"law": None})


def test_batch_rows_have_the_same_columns_in_csv_json_and_parquet(api):
    client, _, described = api
    # no oracle: its columns are not what this is about, and its first use compiles it
    job = client.post("/api/batches", json={"base": "paper-single-left", "overrides": {"sim.duration": 5},
                                            "grid": {"controller.k1": [0.2, 0.4]}, "oracle": False}).json()
    deadline = time.monotonic() + 300
    while client.get(f"/api/batches/{job['id']}", params={"rows": False}).json()["status"] in ("queued",
                                                                                             "running"):
        assert time.monotonic() < deadline
        time.sleep(0.2)
    assert client.get(f"/api/batches/{job['id']}", params={"rows": False}).json()["status"] == "done"
    url = f"/api/batches/{job['id']}/rows"
    header, rows = _csv(client.get(url, params={"format": "csv"}))
    j = client.get(url, params={"format": "json"})
    _conforms(described, "/api/batches/{batch_id}/rows", "GET", j)
    assert [list(r) for r in j.json()] == [header] * len(rows)
    p = client.get(url, params={"format": "parquet"})
    assert p.status_code == 200 and p.headers["content-type"] == "application/vnd.apache.parquet"
    table = pq.read_table(io.BytesIO(p.content))
    assert table.column_names == header and table.num_rows == 2
    assert table.column("controller.k1").to_pylist() == [0.2, 0.4]


# --- what a schemathesis client found ----------------------------------------------------------


def test_a_whole_number_written_with_a_point_is_an_integer(api):
    client, _, described = api
    _load(client)
    r = client.post("/api/session/step", json={"periods": 869.0})  # JSON Schema's integer
    assert r.status_code == 200, r.text
    assert r.json()["t"] == pytest.approx(8.69)
    _conforms(described, "/api/session/step", "POST", r)
    for bad in (869.5, True, "869"):
        assert client.post("/api/session/step", json={"periods": bad}).status_code == 422


def _methods(r: httpx.Response) -> set[str]:
    return {m.strip() for m in r.headers["allow"].split(",")}


def test_a_405_lists_every_method_of_the_path(api):
    client, _, described = api
    r = client.patch("/api/session/obstacles/O1", json={"radius": 1.0})
    assert r.status_code == 405
    assert _methods(r) == {"PUT", "DELETE"}
    r = client.delete("/api/scenarios")
    assert r.status_code == 405 and _methods(r) == {"GET", "HEAD"}
    r = client.post("/api/scenarios/paper-single-left")
    assert r.status_code == 405 and {"GET", "PUT", "DELETE"} <= _methods(r)


def test_a_mesh_must_be_sent_as_octet_stream(api):
    client, _, _ = api
    r = client.put("/api/meshes/box.stl", content=b'{"not": "a mesh"}',
                   headers={"content-type": "application/json"})
    assert r.status_code == 415 and "application/octet-stream" in r.json()["detail"]
    assert all(m["name"] != "box.stl" for m in client.get("/api/meshes").json())


def test_the_live_state_and_a_cancelled_empty_batch_conform_to_their_schemas(api):
    client, _, described = api
    _load(client)
    _conforms(described, "/api/session", "GET", client.get("/api/session"))
    job = client.post("/api/batches", json={"base": "paper-single-left",
                                            "random": {"fields": 500, "obstacles": 3, "radius": [1, 2]}})
    assert job.status_code == 202, job.text
    bid = job.json()["id"]
    cancelled = client.post(f"/api/batches/{bid}/cancel")
    _conforms(described, "/api/batches/{batch_id}/cancel", "POST", cancelled)
    r = client.get(f"/api/batches/{bid}")
    _conforms(described, "/api/batches/{batch_id}", "GET", r)
    client.delete(f"/api/batches/{bid}")
