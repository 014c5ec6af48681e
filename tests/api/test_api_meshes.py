"""/api/meshes: upload, list, delete mesh files; a scenario that uses one; bad uploads."""

from __future__ import annotations

import io
import warnings

import pytest
import trimesh

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from quadavoid_app.api import ApiLimits, create_app
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

BINARY = {"content-type": "application/octet-stream"}


def _stl(extents=(2.0, 2.0, 4.0)) -> bytes:
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation([0.0, 0.0, extents[2] / 2])
    buf = io.BytesIO()
    mesh.export(buf, file_type="stl")
    return buf.getvalue()


@pytest.fixture
def client(tmp_path, scenario_dir):
    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store,
                     limits=ApiLimits(max_body=200_000))
    with TestClient(app, base_url="http://127.0.0.1") as c:
        yield c
    store.close()
    session.stop()


def test_upload_list_use_and_delete_a_mesh(client, scenario_dir):
    r = client.put("/api/meshes/pillar.stl", content=_stl(), headers=BINARY)
    assert r.status_code == 201, r.text
    assert r.json()["mesh"] == "meshes/pillar.stl"
    assert (scenario_dir / "meshes" / "pillar.stl").read_bytes() == _stl()
    assert client.put("/api/meshes/pillar.stl", content=_stl((3, 3, 4)), headers=BINARY).status_code == 200
    names = {m["name"] for m in client.get("/api/meshes").json()}
    assert {"pillar.stl", "block.stl", "tree.ply"} <= names
    scenario = {"name": "pillar", "start": {"position": [-6, 0, 2]}, "target": {"position": [6, 0, 2]},
                "obstacles": [{"id": "P", "shape": "mesh", "mesh": "meshes/pillar.stl",
                               "position": [0, 0.4, 0], "yaw_deg": 20}]}
    assert client.put("/api/scenarios/pillar", json=scenario).status_code == 201
    run = client.post("/api/runs", json={"name": "pillar"}).json()
    assert run["outcome"] == "arrived" and run["min_clearance"] >= 0.0
    assert [e["obstacle"] for e in run["events"] if e["type"] == "activate"] == ["P"]
    assert client.post("/api/session/load", json={"name": "pillar"}).status_code == 200
    obs = client.get("/api/session").json()["obstacles"]
    assert obs[0]["shape"] == "mesh" and obs[0]["sections"]
    assert client.delete("/api/meshes/pillar.stl").status_code == 204
    assert client.delete("/api/meshes/pillar.stl").status_code == 404


@pytest.mark.parametrize("name", ["..%2Fx.stl", "x.txt", ".hidden.stl", "a%5Cb.stl"])
def test_bad_mesh_names_are_refused(client, name):
    r = client.put(f"/api/meshes/{name}", content=_stl(), headers=BINARY)
    assert r.status_code in (404, 422), r.text


def test_a_broken_or_oversized_mesh_is_refused_and_the_old_file_kept(client, scenario_dir):
    assert client.put("/api/meshes/keep.stl", content=_stl(), headers=BINARY).status_code == 201
    r = client.put("/api/meshes/keep.stl", content=b"solid x\nendsolid x\n", headers=BINARY)
    assert r.status_code == 422 and "meshes/keep.stl" in r.text
    r = client.put("/api/meshes/keep.stl", content=b"\0" * 300_000, headers=BINARY)
    assert r.status_code == 413
    assert (scenario_dir / "meshes" / "keep.stl").read_bytes() == _stl()
    assert not [p for p in (scenario_dir / "meshes").iterdir() if p.name.startswith(".")]
    assert client.get("/api/health").status_code == 200


def test_a_scenario_naming_a_path_outside_is_refused(client):
    scenario = {"name": "sneaky", "start": {"position": [-6, 0, 2]}, "target": {"position": [6, 0, 2]},
                "obstacles": [{"id": "P", "shape": "mesh", "mesh": "../../etc/passwd.stl",
                               "position": [0, 0, 0]}]}
    r = client.put("/api/scenarios/sneaky", json=scenario)
    assert r.status_code == 422
    assert "obstacles[0].mesh" in r.text
