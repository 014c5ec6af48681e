"""A scene of several vehicles in the live session and over its API: every vehicle flies as
headless, one is selected, starts, targets and vehicles are edited with undo."""

from __future__ import annotations

import csv
import io
import warnings

import numpy as np
import pytest

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from quadavoid_app.api import create_app
from quadavoid_app.core import simulate_scene
from quadavoid_app.errors import InvalidInput, NotFound
from quadavoid_app.scenario_io import scenario_from_dict
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

SCENE = {
    "name": "four",
    "obstacles": [{"id": "O1", "position": [0.0, 6.0, 10.0], "radius": 1.0}],
    "controller": {"law": "thanh2018-relative", "reciprocity": "reciprocal"},
    "vehicles": [
        {"id": "A", "start": [-8.0, 0.0, 10.0], "target": [8.0, 0.0, 10.0]},
        {"id": "B", "start": [8.0, 0.5, 10.0], "target": [-8.0, 0.5, 10.0]},
        {"id": "C", "start": [0.0, -8.0, 10.0], "target": [0.0, 14.0, 10.0]},
        {"id": "D", "start": [3.0, 12.0, 10.0], "target": [3.0, -8.0, 10.0]},
    ],
    "sim": {"duration": 30.0},
}


def _scene(**changes: object):
    return scenario_from_dict(SCENE | changes)


@pytest.fixture
def session():
    return LiveSession(_scene())


def test_every_vehicle_flies_as_the_headless_run_of_the_scene(session):
    st = session.step(150)
    assert [v.id for v in st.vehicles] == ["A", "B", "C", "D"]
    assert st.vehicle == "A" and st.ghost is None
    headless = simulate_scene(_scene())
    for (label, law, traj), run in zip(session.flights(), headless.vehicles, strict=True):
        assert label == traj.vehicle == run.vehicle and law == "thanh2018-relative"
        n = len(traj)
        assert n > 50
        np.testing.assert_array_equal(traj.samples, run.trajectory.samples[:n])
    moved = [np.hypot(v.position[0] - v.start[0], v.position[1] - v.start[1]) for v in st.vehicles]
    assert min(moved) > 2.0


def test_the_selected_vehicle_is_read_out_and_sees_the_others(session):
    session.step(100)
    st = session.select_vehicle("C")
    assert st.vehicle == "C" and st.position == st.vehicles[2].position
    assert st.start == (0.0, -8.0, 10.0) and st.target == (0.0, 14.0, 10.0)
    assert [n.id for n in st.neighbours] == ["A", "B", "D"]
    assert all(n.boundary_radius == pytest.approx(2 * session.scenario.vehicle.radius)
               for n in st.neighbours)
    assert st.neighbours[2].position == st.vehicles[3].position
    assert st.events == dict(session.vehicle_events())["C"]
    with pytest.raises(NotFound):
        session.select_vehicle("Z")


def test_a_target_moved_is_flown_to_from_where_the_vehicle_is_and_undone(session):
    before = session.step(50)
    st = session.set_target((-8.0, 4.0, 10.0), vehicle="B")
    assert st.epoch == before.epoch and st.t == before.t
    assert st.vehicles[1].target == (-8.0, 4.0, 10.0)
    assert session.scenario.vehicles[1].target == (-8.0, 4.0, 10.0)
    st = session.undo()
    assert st.vehicles[1].target == (-8.0, 0.5, 10.0) and st.t == before.t


def test_a_start_moved_or_a_vehicle_added_or_removed_starts_afresh_with_undo(session):
    session.play()
    first = session.step(20)
    st = session.set_vehicle("D", start=(4.0, 12.0, 10.0))
    assert st.epoch == first.epoch + 1 and st.t == 0.0 and not st.playing
    assert st.vehicles[3].position == pytest.approx((4.0, 12.0, 10.0))
    st = session.add_vehicle((-6.0, 10.0, 10.0), (6.0, -6.0, 10.0))
    assert st.vehicle == "V5" and [v.id for v in st.vehicles] == ["A", "B", "C", "D", "V5"]
    st = session.remove_vehicle("A")
    assert [v.id for v in st.vehicles] == ["B", "C", "D", "V5"]
    st = session.undo()
    assert [v.id for v in st.vehicles] == ["A", "B", "C", "D", "V5"]
    st = session.undo()
    st = session.undo()
    assert st.vehicles[3].start == (3.0, 12.0, 10.0) and st.t == 0.0
    st = session.redo()
    assert st.vehicles[3].start == (4.0, 12.0, 10.0)


def test_bad_vehicle_edits_name_the_field_and_change_nothing(session):
    version = session.state().version
    with pytest.raises(InvalidInput) as exc:
        session.set_vehicle("B", start=(-8.1, 0.0, 10.0))  # onto A's start
    assert exc.value.field == "vehicles[1].start.position"
    with pytest.raises(InvalidInput) as exc:
        session.set_vehicle("C", target=(0.0, 6.0, 10.0))  # inside O1
    assert exc.value.field.startswith("vehicles[2].target")
    with pytest.raises(InvalidInput) as exc:
        session.add_vehicle((0.0, 0.0, 10.0), (1.0, 1.0, 10.0), "A")
    assert exc.value.field == "id"
    with pytest.raises(InvalidInput) as exc:
        session.set_ghost("vo")
    assert exc.value.field == "ghost.law"
    assert session.state().version == version and len(session.scenario.vehicles) == 4


def test_a_scene_of_one_gains_a_second_vehicle_and_is_one_again():
    one = scenario_from_dict({"name": "one", "obstacles": [], "start": {"position": [0, 0, 10]},
                              "target": {"position": [20, 0, 10]}})
    s = LiveSession(one)
    st = s.add_vehicle((20.0, 1.0, 10.0), (0.0, 1.0, 10.0))
    assert [v.id for v in st.vehicles] == ["V1", "V2"] and st.vehicles[0].start == (0.0, 0.0, 10.0)
    st = s.remove_vehicle("V2")
    assert st.vehicles == () and st.vehicle is None and s.scenario.vehicles == ()


def test_more_vehicles_than_the_live_session_flies_are_refused():
    data = dict(SCENE)
    data["vehicles"] = [{"id": f"V{k}", "start": [3.0 * k, 0.0, 10.0], "target": [3.0 * k, 20.0, 10.0]}
                        for k in range(33)]
    s = LiveSession(_scene())
    with pytest.raises(InvalidInput) as exc:
        s.load(scenario_from_dict(data))
    assert exc.value.field == "vehicles"
    assert len(s.scenario.vehicles) == 4


# --- over the API ---------------------------------------------------------------------


@pytest.fixture
def client(tmp_path, scenario_dir, session):
    with RunStore.open(tmp_path / "data") as store, TestClient(
            create_app(session, scenario_dir=scenario_dir, store=store, viewer_url="http://127.0.0.1:9"),
            base_url="http://127.0.0.1") as c:
        yield c


def test_the_api_edits_and_exports_a_scene_by_vehicle_id(client):
    st = client.post("/api/session/load", json={"scenario": SCENE}).json()
    assert [v["id"] for v in st["vehicles"]] == ["A", "B", "C", "D"] and st["vehicle"] == "A"
    st = client.post("/api/session/step", json={"periods": 60}).json()
    st = client.put("/api/session/selected", json={"vehicle": "B"}).json()
    assert st["vehicle"] == "B" and [n["id"] for n in st["neighbours"]] == ["A", "C", "D"]
    st = client.put("/api/session/target", json={"position": [-8, 3, 10], "vehicle": "C"}).json()
    assert st["vehicles"][2]["target"] == [-8, 3, 10] and st["t"] > 0
    st = client.put("/api/session/vehicles/D", json={"target": [2, -8, 10]}).json()
    assert st["vehicles"][3]["target"] == [2, -8, 10]
    r = client.post("/api/session/vehicles", json={"id": "E", "start": [-6, 10, 10], "target": [6, -6, 10]})
    assert r.status_code == 201 and r.json()["vehicle"] == "E" and r.json()["t"] == 0
    st = client.delete("/api/session/vehicles/A").json()
    assert [v["id"] for v in st["vehicles"]] == ["B", "C", "D", "E"]
    client.post("/api/session/step", json={"periods": 30})
    rows = list(csv.DictReader(io.StringIO(client.get("/api/session/trajectory?format=csv").text)))
    assert {r["vehicle"] for r in rows} == {"B", "C", "D", "E"}
    only = client.get("/api/session/trajectory?format=csv&vehicle=C").text
    assert {r["vehicle"] for r in csv.DictReader(io.StringIO(only))} == {"C"}
    mcap = client.get("/api/session/export").content
    assert b"vehicle/E" in mcap and b"vehicle/B" in mcap


@pytest.mark.parametrize("method, path, body, status, field", [
    ("put", "/api/session/selected", {"vehicle": "Z"}, 404, None),
    ("put", "/api/session/vehicles/Z", {"target": [0, 0, 10]}, 404, None),
    ("put", "/api/session/vehicles/B", {}, 422, None),
    ("put", "/api/session/vehicles/B", {"start": [-8.1, 0, 10]}, 422, "vehicles[1].start.position"),
    ("post", "/api/session/vehicles", {"id": "B", "start": [5, 5, 10], "target": [6, 6, 10]}, 422, "id"),
    ("post", "/api/session/vehicles", {"start": [0, 6, 10], "target": [6, 6, 10]}, 422,
     "vehicles[4].start.position"),
    ("delete", "/api/session/vehicles/Z", None, 404, None),
    ("get", "/api/session/trajectory?vehicle=Z", None, 404, None),
])
def test_bad_vehicle_requests_are_refused_naming_the_field(client, method, path, body, status, field):
    client.post("/api/session/load", json={"scenario": SCENE})
    before = client.get("/api/session/scenario").json()
    kwargs = {"json": body} if body is not None else {}
    r = client.request(method.upper(), path, **kwargs)
    assert r.status_code == status, r.text
    if field is not None:
        assert field in r.text
    assert client.get("/api/session/scenario").json() == before
    assert client.get("/api/health").status_code == 200
