"""Every endpoint through a client, good requests (bad ones: test_api_bad_input.py)."""

from __future__ import annotations

import csv
import io
import json
import math
import warnings

import numpy as np
import pytest
from conftest import MOVING_SCENE

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from quadavoid_app.api import create_app
from quadavoid_app.core import simulate
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

COLUMNS = ["t", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "speed", "yaw_rate",
                "mode", "obstacle", "alpha", "beta", "e", "clearance"]

ONE_OBSTACLE = {
    "name": "inline-one",
    "start": {"position": [0, 0, 10]},
    "target": {"position": [0, 20, 10]},
    "obstacles": [{"id": "A", "position": [1, 10, 10], "radius": 1.5}],
}


@pytest.fixture
def session(scenario_dir):
    return LiveSession(load_scenario("paper-single-left", scenario_dir))


@pytest.fixture
def client(tmp_path, scenario_dir, session):
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store, viewer_url="http://127.0.0.1:9")
    with TestClient(app, base_url="http://127.0.0.1") as c:
        yield c
    store.close()


# --- health, docs, page ------------------------------------------------------------


def test_health(client):
    r = client.get("/api/health")
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "ok" and body["session_scenario"] == "paper-single-left"
    assert body["viewer_url"] == "http://127.0.0.1:9"
    assert body["limits"]["max_body_bytes"] == 1_000_000 and body["limits"]["max_session_obstacles"] == 32


def test_openapi_and_docs(client):
    spec = client.get("/openapi.json").json()
    paths = spec["paths"]
    for path in ["/api/health", "/api/scenarios", "/api/scenarios/{name}", "/api/runs",
                 "/api/runs/{run_id}/trajectory", "/api/session", "/api/session/load",
                 "/api/session/play", "/api/session/pause", "/api/session/reset", "/api/session/step",
                 "/api/session/obstacles", "/api/session/obstacles/{obstacle_id}", "/api/session/target",
                 "/api/session/trajectory"]:
        assert path in paths, path
    assert set(paths["/api/scenarios/{name}"]) == {"get", "put", "delete"}
    examples = paths["/api/runs"]["post"]["requestBody"]["content"]["application/json"]["examples"]
    assert examples["by name"]["value"] == {"name": "paper-single-left"}
    assert "examples" in spec["components"]["schemas"]["ScenarioFile"]
    assert "rows" in spec["info"]["description"]
    assert client.get("/docs").status_code == 200


def test_landing_page_and_plotly(client):
    r = client.get("/")
    assert r.status_code == 200 and "text/html" in r.headers["content-type"]
    assert "/vendor/plotly.min.js" in r.text and "/docs" in r.text
    assert client.get("/static/app.js").status_code == 200
    js = client.get("/vendor/plotly.min.js")
    assert js.status_code == 200 and len(js.content) > 1_000_000
    assert "javascript" in js.headers["content-type"]


# --- scenarios ---------------------------------------------------------------------


def test_list_scenarios(client):
    items = {i["name"]: i for i in client.get("/api/scenarios").json()}
    assert {"paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"} <= set(items)
    assert items["paper-multi-18-24"]["obstacles"] == 3
    assert all("error" not in i for i in items.values())


def test_broken_file_is_listed_with_its_error(client, scenario_dir):
    (scenario_dir / "broken.json").write_text("{nope")
    items = {i["name"]: i for i in client.get("/api/scenarios").json()}
    assert "not valid JSON" in items["broken"]["error"]
    r = client.get("/api/scenarios/broken")
    assert r.status_code == 422 and "not valid JSON" in r.json()["detail"]


def test_read_scenario_fills_in_defaults(client):
    body = client.get("/api/scenarios/paper-single-left").json()
    assert body["name"] == "paper-single-left"
    assert body["obstacles"] == [{"id": "O1", "shape": "sphere", "position": [8.0, 15.0, 10.0],
                                  "radius": 2.0}]
    assert body["controller"]["k1"] == 0.3 and body["sim"]["log_rate"] == 50.0


def test_put_creates_then_replaces_then_delete(client, scenario_dir):
    doc = dict(ONE_OBSTACLE, name="mine", title="first")
    r = client.put("/api/scenarios/mine", json=doc)
    assert r.status_code == 201, r.text
    assert r.json()["title"] == "first"
    saved = json.loads((scenario_dir / "mine.json").read_text())
    assert saved["obstacles"][0]["id"] == "A"
    r = client.put("/api/scenarios/mine", json=dict(doc, title="second"))
    assert r.status_code == 200 and r.json()["title"] == "second"
    assert client.get("/api/scenarios/mine").json()["title"] == "second"
    assert "mine" in {i["name"] for i in client.get("/api/scenarios").json()}
    assert client.delete("/api/scenarios/mine").status_code == 204
    assert not (scenario_dir / "mine.json").exists()
    assert client.get("/api/scenarios/mine").status_code == 404
    assert client.delete("/api/scenarios/mine").status_code == 404


def test_put_keeps_every_write_inside_the_folder(client, scenario_dir, tmp_path):
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if "data" not in p.parts)
    for name in ["%2E%2E", "..", "a..b", ".hidden", "x%00y", "con%20sole"]:
        r = client.put(f"/api/scenarios/{name}", json=dict(ONE_OBSTACLE, name=name))
        assert r.status_code in (404, 405, 422), (name, r.status_code)
    after = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if "data" not in p.parts)
    assert after == before
    # a name with a dot is a plain name, never a path to a file elsewhere
    r = client.get("/api/scenarios/paper-single-left.json")
    assert r.status_code == 404


# --- runs ----------------------------------------------------------------------------


def test_run_by_name_returns_the_paper_events(client, scenario_dir):
    r = client.post("/api/runs", json={"name": "paper-single-left"})
    assert r.status_code == 201, r.text
    run = r.json()
    assert r.headers["location"] == f"/api/runs/{run['id']}"
    direct = simulate(load_scenario("paper-single-left", scenario_dir)).to_dict()
    assert run["events"] == direct["events"]
    assert [e["type"] for e in run["events"]] == ["detect", "activate", "leave_cone", "complete", "arrive"]
    activate = run["events"][1]
    assert activate["side"] == "left" and activate["obstacle"] == "O1"
    assert abs(activate["t"] - 4.9) < 0.3 and abs(activate["distance"] - 6.0) < 0.1   # the paper's figure 8
    assert run["outcome"] == "arrived" and run["min_clearance"] >= 0
    for key in ["scenario", "outcome", "arrival_time", "min_clearance", "path_length", "events"]:
        assert key in run
    assert "distance" not in run["events"][-1]  # absent fields stay absent
    assert client.get(f"/api/runs/{run['id']}").json() == run


@pytest.mark.parametrize("content_type", [None, "application/x-www-form-urlencoded", "text/plain"])
def test_a_body_without_a_json_content_type_is_415(client, content_type):
    # a web page may send these types to any site without asking first: never read them as JSON
    headers = {"content-type": content_type} if content_type else {}
    before = len(client.get("/api/runs").json())
    r = client.post("/api/runs", content=b'{"name": "paper-single-right"}', headers=headers)
    assert r.status_code == 415, r.text
    assert "application/json" in r.json()["detail"]
    assert len(client.get("/api/runs").json()) == before
    r = client.post("/api/runs", content=b'{"name": "paper-single-right"}',
                    headers={"content-type": "application/json; charset=utf-8"})
    assert r.status_code == 201, r.text


def test_run_inline_and_with_overrides(client):
    r = client.post("/api/runs", json={"scenario": ONE_OBSTACLE})
    assert r.status_code == 201, r.text
    assert r.json()["scenario"] == "inline-one"
    base = client.post("/api/runs", json={"name": "paper-single-left"}).json()
    tuned = client.post("/api/runs", json={"name": "paper-single-left",
                                           "overrides": {"k1": 0.2, "sim.duration": 35}}).json()
    assert tuned["events"] != base["events"]
    sc = client.get(f"/api/runs/{tuned['id']}/scenario").json()
    assert sc["controller"]["k1"] == 0.2 and sc["sim"]["duration"] == 35
    r = client.post("/api/runs", json={"name": "paper-single-left", "overrides": {"k1": 2.0}})
    assert r.status_code == 201 and r.json()["gains_ok"] is False and r.json()["warnings"]


def test_list_runs(client):
    ids = [client.post("/api/runs", json={"name": n}).json()["id"]
           for n in ("paper-single-left", "paper-single-right")]
    listed = client.get("/api/runs").json()
    assert [r["id"] for r in listed[:2]] == ids[::-1]
    assert listed[0]["scenario"] == "paper-single-right" and listed[0]["outcome"] == "arrived"
    assert len(client.get("/api/runs?limit=1").json()) == 1


def test_run_trajectory_csv_and_json(client):
    run = client.post("/api/runs", json={"name": "paper-multi-18-24"}).json()
    r = client.get(f"/api/runs/{run['id']}/trajectory?format=csv")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert "attachment" in r.headers["content-disposition"]
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0][:len(COLUMNS)] == COLUMNS
    assert rows[0][-3:] == ["dist_O1", "dist_O2", "dist_O3"]
    t = np.array([float(row[0]) for row in rows[1:]])
    assert np.allclose(np.diff(t[:-1]), 0.02)  # 50 Hz by default (and a last sample at the end)
    assert t[-1] == pytest.approx(run["end_time"], abs=0.02)

    j = client.get(f"/api/runs/{run['id']}/trajectory?format=json").json()
    assert j["samples"] == len(rows) - 1 and j["rate"] == 50.0 and j["run"] == run["id"]
    assert j["columns"][:len(COLUMNS)] == COLUMNS and j["obstacles"] == ["O1", "O2", "O3"]
    assert client.get(f"/api/runs/{run['id']}/trajectory").json() == j  # json is the default


@pytest.mark.parametrize("rate", [10, 200, 1000])
def test_run_trajectory_rate_replays_the_run(client, rate):
    run = client.post("/api/runs", json={"name": "paper-single-left"}).json()
    j = client.get(f"/api/runs/{run['id']}/trajectory?format=json&rate={rate}").json()
    assert j["rate"] == pytest.approx(rate)
    t = np.array([row[0] for row in j["rows"]])
    assert np.allclose(np.diff(t[:-1]), 1.0 / rate, atol=1e-9)
    assert 0 < t[-1] - t[-2] <= 1.0 / rate + 1e-9  # the last sample is the end of the run
    default = client.get(f"/api/runs/{run['id']}/trajectory?format=json").json()
    # the same flight, sampled more or less often
    x = j["columns"].index("x")
    dense = {round(r[0], 6): r[x] for r in j["rows"]}
    for row in default["rows"][::10]:
        if round(row[0], 6) in dense:
            assert dense[round(row[0], 6)] == pytest.approx(row[x], abs=1e-6)


# --- the live session ----------------------------------------------------------------


def test_session_state_play_pause_step_reset(client, session):
    s = client.get("/api/session").json()
    assert s["scenario"] == "paper-single-left" and s["t"] == 0.0 and not s["playing"]
    assert s["obstacles"][0]["id"] == "O1" and s["target"] == [11.0, 23.0, 10.0]
    assert client.post("/api/session/play").json()["playing"] is True
    assert client.post("/api/session/pause").json()["playing"] is False
    s = client.post("/api/session/step", json={"periods": 500}).json()
    assert s["t"] == pytest.approx(5.0) and not s["playing"]
    assert [e["type"] for e in s["events"]] == ["detect", "activate"]
    assert client.post("/api/session/step").json()["t"] == pytest.approx(5.01)
    assert client.post("/api/session/reset").json()["t"] == 0.0


def test_session_time_scale_and_controller(client, session):
    assert client.put("/api/session/time-scale", json={"time_scale": 2.5}).json()["time_scale"] == 2.5
    r = client.patch("/api/session/controller", json={"k1": 0.35, "max_yaw_rate_deg": 90.0})
    assert r.status_code == 200, r.text
    c = session.scenario.controller
    assert c.k1 == 0.35 and c.max_yaw_rate == pytest.approx(math.radians(90.0))
    assert client.get("/api/session/scenario").json()["controller"]["max_yaw_rate_deg"] == pytest.approx(90.0)


def test_session_obstacles_and_target(client, session):
    v0 = client.get("/api/session").json()["version"]
    r = client.put("/api/session/obstacles/O1", json={"position": [9, 15, 10]})
    assert r.status_code == 200 and r.json()["obstacles"][0]["position"] == [9.0, 15.0, 10.0]
    r = client.put("/api/session/obstacles/O1", json={"radius": 2.5})
    assert r.json()["obstacles"][0]["radius"] == 2.5 and r.json()["obstacles"][0]["position"][0] == 9.0
    r = client.post("/api/session/obstacles", json={"position": [20, 10, 10], "radius": 1.0})
    assert r.status_code == 201 and r.json() == {"id": "O2", "position": [20.0, 10.0, 10.0], "radius": 1.0}
    r = client.post("/api/session/obstacles", json={"id": "rock", "position": [25, 5, 10], "radius": 0.5})
    assert r.json()["id"] == "rock"
    assert [o["id"] for o in client.get("/api/session").json()["obstacles"]] == ["O1", "O2", "rock"]
    assert [o["id"] for o in client.delete("/api/session/obstacles/O2").json()["obstacles"]] == ["O1", "rock"]
    s = client.put("/api/session/target", json={"position": [12, 22, 10]}).json()
    assert s["target"] == [12.0, 22.0, 10.0] and s["version"] >= v0 + 5
    assert session.scenario.target == (12.0, 22.0, 10.0)


def test_session_load(client, session):
    s = client.post("/api/session/load", json={"name": "paper-multi-20-22"}).json()
    assert s["scenario"] == "paper-multi-20-22" and len(s["obstacles"]) == 3 and not s["playing"]
    s = client.post("/api/session/load", json={"scenario": ONE_OBSTACLE, "play": True}).json()
    assert s["scenario"] == "inline-one" and s["playing"]
    assert session.scenario.name == "inline-one"


def test_session_trajectory(client):
    client.post("/api/session/step", json={"periods": 300})
    r = client.get("/api/session/trajectory?format=csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    assert r.status_code == 200 and rows[0][:len(COLUMNS)] == COLUMNS
    assert len(rows) - 1 == pytest.approx(150, abs=2)  # 3 s at 50 Hz
    j = client.get("/api/session/trajectory?format=json&rate=10").json()
    assert j["rate"] == 10.0 and j["samples"] == pytest.approx(30, abs=1)
    assert j["obstacles"] == ["O1"] and len(j["distances"]) == j["samples"]


def test_session_edit_is_published_before_the_answer(client, session):
    """What the viewer relies on: the new state reaches subscribers within the request."""
    seen = []
    unsubscribe = session.subscribe(seen.append)
    try:
        client.put("/api/session/obstacles/O1", json={"position": [7, 16, 10]})
        assert seen and seen[-1].obstacle("O1").position == (7.0, 16.0, 10.0)
        client.put("/api/session/target", json={"position": [13, 24, 10]})
        assert seen[-1].target == (13.0, 24.0, 10.0)
    finally:
        unsubscribe()


def test_a_viewer_side_edit_shows_in_the_api(client, session):
    session.set_obstacle("O1", position=(6.0, 14.0, 10.0))  # what a drag in the viewer does
    assert client.get("/api/session").json()["obstacles"][0]["position"] == [6.0, 14.0, 10.0]


def test_gains_that_break_the_bounds_are_reported_on_every_path(client):
    import json as _json

    doc = client.get("/api/scenarios/paper-single-left").json()
    doc["name"] = "gainy"
    doc["controller"]["k1"] = 5.0
    r = client.put("/api/scenarios/gainy", json=doc)
    assert r.status_code == 201
    assert any("eq. 30" in w for w in _json.loads(r.headers["x-quadavoid-warnings"]))
    assert "x-quadavoid-warnings" not in client.put(
        "/api/scenarios/gainy", json=dict(doc, controller=dict(doc["controller"], k1=0.3))).headers
    live = client.post("/api/session/load", json={"name": "paper-single-left"}).json()
    assert live["warnings"] == []
    live = client.patch("/api/session/controller", json={"k1": 5.0}).json()
    assert any("eq. 30" in w for w in live["warnings"])


def test_session_law(client, session):
    r = client.patch("/api/session/controller", json={"law": "thanh2018-relative"})
    assert r.status_code == 200, r.text
    assert session.scenario.controller.law == "thanh2018-relative"


def test_session_law_and_ghost(client, session):
    r = client.patch("/api/session/controller", json={"law": "thanh2018-relative"})
    assert r.status_code == 200, r.text
    assert r.json()["law"] == "thanh2018-relative" and r.json()["ghost"] is None
    s = client.put("/api/session/ghost", json={"law": "vo"}).json()
    assert s["ghost"]["law"] == "vo" and s["ghost"]["position"] == s["position"] and s["t"] == 0.0
    s = client.post("/api/session/step", json={"periods": 800}).json()
    g = s["ghost"]
    assert g["outcome"] is None and g["mode"] in ("cruise", "avoid", "coast", "approach")
    assert math.dist(g["position"], s["position"]) > 0.5  # the two laws part ways round O1
    assert set(g) >= {"velocity", "quat_wxyz", "speed", "yaw_rate_deg", "clearance", "min_clearance",
                      "events", "end_t"}
    assert client.get("/api/session").json()["ghost"]["position"] == g["position"]
    bad = client.put("/api/session/ghost", json={"law": "rrt"})
    assert bad.status_code == 422 and bad.json()["field"] == "law"
    assert client.get("/api/session").json()["ghost"]["law"] == "vo"  # a refused change changes nothing
    assert client.put("/api/session/ghost", json={"law": None}).json()["ghost"] is None


def test_session_trajectory_carries_the_ghost_labelled_by_law(client, session):
    j = client.get("/api/session/trajectory?format=json").json()
    assert j["law"] == "thanh2018" and j["ghost"] is None  # no ghost: the vehicle's alone
    client.put("/api/session/ghost", json={"law": "apf"})
    client.post("/api/session/step", json={"periods": 800})
    mine, ghost = session.trajectory(), session.ghost_trajectory()
    j = client.get("/api/session/trajectory?format=json&rate=10").json()
    g = j["ghost"]
    assert j["law"] == "thanh2018" and g["law"] == "apf"
    assert g["columns"] == j["columns"] and g["obstacles"] == j["obstacles"] == ["O1"]
    assert g["samples"] == len(g["rows"]) == len(g["distances"]) == pytest.approx(len(ghost) / 5, abs=1)
    x = j["columns"].index("x")
    assert [r[x] for r in g["rows"]] == pytest.approx(list(ghost.raw("x")[::5]), abs=1e-6)
    assert [r[x] for r in j["rows"]] == pytest.approx(list(mine.raw("x")[::5]), abs=1e-6)
    assert max(math.dist(a[x:x + 2], b[x:x + 2]) for a, b in zip(j["rows"], g["rows"], strict=False)) > 0.5
    # CSV: the vehicle's rows, then the ghost's, each ending with its vehicle and law
    rows = list(csv.DictReader(io.StringIO(client.get("/api/session/trajectory?format=csv").text)))
    assert list(rows[0])[-2:] == ["vehicle", "law"]
    labels = [(r["vehicle"], r["law"]) for r in rows]
    assert labels == [("vehicle", "thanh2018")] * len(mine) + [("ghost", "apf")] * len(ghost)
    assert float(rows[len(mine)]["t"]) == 0.0
    assert float(rows[-1]["x"]) == pytest.approx(ghost.raw("x")[-1], abs=1e-6)


# --- the live session's export: moving obstacles, the law of each row, the ghost ----------


def _session_csv(client):
    r = client.get("/api/session/trajectory?format=csv")
    assert r.status_code == 200
    return list(csv.DictReader(io.StringIO(r.text)))


def test_the_session_export_carries_where_moving_obstacles_were(client):
    assert client.post("/api/session/load", json={"scenario": MOVING_SCENE}).status_code == 200
    assert client.put("/api/session/ghost", json={"law": "vo"}).status_code == 200
    client.post("/api/session/step", json={"periods": 1500})
    headless = simulate(scenario_from_dict(MOVING_SCENE)).trajectory
    assert headless.obstacle_positions is not None
    j = client.get("/api/session/trajectory?format=json").json()
    for flown in (j, j["ghost"]):
        pos = np.array(flown["obstacle_positions"], dtype=float)
        n = flown["samples"]
        assert pos.shape == (n, 3, 3) and n > 100
        t = np.array([r[0] for r in flown["rows"]])
        # where each obstacle was at each row's time: the headless run's track, to the sample
        k = np.searchsorted(headless.t, t)
        ok = k < len(headless)
        assert ok.sum() > 100
        assert np.allclose(pos[ok], headless.obstacle_positions[k[ok]], atol=1e-6)
        assert np.allclose(pos[:, 0], [12, 6, 10])  # O1 stays
        assert pos[-1, 1, 0] < 25 - 0.9 * t[-1]  # O2 came towards the start
    rows = _session_csv(client)
    assert {"O2_x", "O2_y", "O2_z", "O3_x", "O3_y", "O3_z"} <= set(rows[0])
    vehicle = [r for r in rows if r["vehicle"] == "vehicle"]
    ghost = [r for r in rows if r["vehicle"] == "ghost"]
    assert len(vehicle) == j["samples"] and len(ghost) == j["ghost"]["samples"]
    for part in (vehicle, ghost):
        last = part[-1]
        assert float(last["O2_x"]) == pytest.approx(25 - float(last["t"]), abs=1e-5)
        assert float(part[0]["O3_y"]) == pytest.approx(-6, abs=1e-6)


def test_a_static_scene_exports_no_positions(client):
    client.post("/api/session/step", json={"periods": 100})
    j = client.get("/api/session/trajectory?format=json").json()
    assert "obstacle_positions" not in j
    assert "O1_x" not in _session_csv(client)[0]


def test_an_obstacle_added_in_flight_has_no_position_before(client):
    client.post("/api/session/load", json={"scenario": MOVING_SCENE})
    client.post("/api/session/step", json={"periods": 100})
    client.post("/api/session/obstacles", json={"position": [30, 10, 10], "radius": 1.0})
    client.post("/api/session/step", json={"periods": 100})
    j = client.get("/api/session/trajectory?format=json").json()
    assert j["obstacles"][-1] == "O4"
    first, last = j["obstacle_positions"][0], j["obstacle_positions"][-1]
    assert first[3] == [None, None, None] and last[3] == [30.0, 10.0, 10.0]  # strict JSON


def test_each_row_is_labelled_by_the_law_it_was_flown_under(client):
    client.post("/api/session/step", json={"periods": 500})  # 5 s under thanh2018
    r = client.patch("/api/session/controller", json={"law": "vo"})
    assert r.status_code == 200 and r.json()["law"] == "vo"
    client.post("/api/session/step", json={"periods": 300})
    rows = _session_csv(client)
    laws = [(round(float(x["t"]), 2), x["law"]) for x in rows]
    assert {law for t, law in laws if t < 4.99} == {"thanh2018"}
    assert {law for t, law in laws if t > 5.01} == {"vo"}
    j = client.get("/api/session/trajectory?format=json&rate=10").json()
    assert j["law"] == "vo" and len(j["laws"]) == j["samples"]
    assert j["laws"][0] == "thanh2018" and j["laws"][-1] == "vo"


def test_removing_an_absent_ghost_changes_nothing(client, session):
    client.post("/api/session/step", json={"periods": 300})
    before = session.state()
    r = client.put("/api/session/ghost", json={"law": None})
    assert r.status_code == 200
    after = session.state()
    assert after.t == before.t == pytest.approx(3.0) and after.position == before.position
    assert len(session.trajectory()) == pytest.approx(150, abs=2)
    # removing a present one starts the flight afresh, as adding one does
    client.put("/api/session/ghost", json={"law": "apf"})
    client.post("/api/session/step", json={"periods": 300})
    client.put("/api/session/ghost", json={"law": None})
    st = session.state()
    assert st.ghost is None and st.t == 0.0 and not st.playing


def test_a_session_without_obstacles_logs_and_exports(client):
    empty = {**ONE_OBSTACLE, "obstacles": []}
    assert client.post("/api/session/load", json={"scenario": empty}).status_code == 200
    assert client.post("/api/session/step", json={"periods": 100}).status_code == 200
    j = client.get("/api/session/trajectory?format=json").json()
    assert j["samples"] == pytest.approx(50, abs=1) and j["obstacles"] == []
