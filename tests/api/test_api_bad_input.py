"""Bad requests: 404 for unknown names and ids, 422 naming the field, 413 for big
bodies, limits on cost; nothing saved is lost, and the server keeps serving after each."""

from __future__ import annotations

import copy
import json
import os
import warnings

import pytest

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from quadavoid_app import scenario_io
from quadavoid_app.api import create_app
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

BASE = {
    "name": "bad",
    "start": {"position": [1, 1, 10], "speed": 2.0},
    "target": {"position": [11, 23, 10]},
    "obstacles": [{"id": "O1", "position": [8, 15, 10], "radius": 2.0}],
}


def _with(path: str, value):
    """BASE with the dotted ``path`` set to ``value`` (a list index is a number)."""
    doc = copy.deepcopy(BASE)
    node = doc
    parts = path.split(".")
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return doc


def _without(key: str):
    doc = copy.deepcopy(BASE)
    del doc[key]
    return doc


# (body, field the detail must name)
CATALOGUE = [
    pytest.param(_with("obstacles.0.position", [8, float("nan"), 10]), "obstacles[0].position", id="nan"),
    pytest.param(_with("obstacles.0.radius", float("inf")), "obstacles[0].radius", id="inf"),
    pytest.param(_with("start.position", [1, float("-inf"), 10]), "start.position", id="-inf"),
    pytest.param(_with("obstacles.0.radius", -1.0), "obstacles[0].radius", id="negative-radius"),
    pytest.param(_with("obstacles.0.radius", 0.0), "obstacles[0].radius", id="zero-radius"),
    pytest.param(_with("obstacles.0.radius", 3.5), "obstacles[0].radius", id="radius-over-max"),
    pytest.param(_with("obstacles.0.radius", 0.05), "obstacles[0].radius", id="radius-under-min"),
    pytest.param(_with("controller.d_active", 9.0), "controller.d_active", id="d_active>d_detect"),
    pytest.param(_with("sim.dt", 0.02), "sim.dt", id="dt-too-big"),
    pytest.param(_with("sim.dt", 0.0), "sim.dt", id="dt-zero"),
    pytest.param(_with("sim.dt", -0.001), "sim.dt", id="dt-negative"),
    pytest.param(_with("sim.duration", 3601.0), "sim.duration", id="duration-over-limit"),
    pytest.param(_with("obstacles", [{"id": f"O{i}", "position": [100 + 3 * i, 100, 10], "radius": 1.0}
                                     for i in range(65)]), "obstacles", id="too-many-obstacles"),
    pytest.param(_with("obstacles", [{"id": "O1", "position": [8, 15, 10], "radius": 1.0},
                                     {"id": "O1", "position": [20, 5, 10], "radius": 1.0}]),
                 "obstacles[1].id", id="duplicate-ids"),
    pytest.param(_with("start.position", [8, 14, 10]), "start.position", id="start-inside-sphere"),
    pytest.param(_with("target.position", [8.5, 15, 10]), "target.position", id="target-inside-sphere"),
    pytest.param(_with("target.position", [1, 1, 10]), "target.position", id="start-on-target"),
    pytest.param(_with("name", "../escape"), "name", id="name-with-dots"),
    pytest.param(_with("name", "a/b"), "name", id="name-with-slash"),
    pytest.param(_with("obstacles.0.id", "x/y"), "obstacles[0].id", id="obstacle-id-with-slash"),
    pytest.param(_with("colour", "red"), "colour", id="unknown-field"),
    pytest.param(_with("controller.kk", 1.0), "controller.kk", id="unknown-nested-field"),
    pytest.param(_without("start"), "start", id="missing-start"),
    pytest.param(_with("obstacles.0.radius", "big"), "obstacles[0].radius", id="wrong-type"),
    pytest.param(_with("target.position", [1, 2]), "target.position", id="short-vector"),
    pytest.param(_with("sim.dt", 1e-6), "sim.dt", id="too-many-steps"),
    pytest.param(_with("sim", {"duration": 600.0, "log_rate": 1000.0}), "sim.log_rate",
                 id="too-many-samples"),
]


@pytest.fixture
def session(scenario_dir):
    return LiveSession(load_scenario("paper-single-left", scenario_dir))


@pytest.fixture
def client(tmp_path, scenario_dir, session):
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store, max_body=100_000)
    with TestClient(app, base_url="http://127.0.0.1", raise_server_exceptions=False) as c:
        yield c
        assert c.get("/api/health").status_code == 200  # still serving after every bad request
    store.close()


def _post_json(client, url, doc, method="POST"):
    # json.dumps writes NaN / Infinity literals, which Python's JSON reader (and FastAPI's) accepts
    return client.request(method, url, content=json.dumps(doc), headers={"content-type": "application/json"})


def _assert_422(r, field):
    assert r.status_code == 422, (r.status_code, r.text)
    detail = r.json()["detail"]
    assert isinstance(detail, str) and field in detail, (field, detail)


@pytest.mark.parametrize(("doc", "field"), CATALOGUE)
def test_put_scenario_rejects_and_keeps_the_old_file(client, scenario_dir, doc, field):
    good = _post_json(client, "/api/scenarios/bad", BASE, "PUT")
    assert good.status_code == 201, good.text
    before = (scenario_dir / "bad.json").read_bytes()
    name = doc.get("name", "bad")
    r = _post_json(client, "/api/scenarios/bad", dict(doc, name="bad") if field != "name" else doc, "PUT")
    if field == "name":
        assert name != "bad"
    _assert_422(r, field)
    assert (scenario_dir / "bad.json").read_bytes() == before
    assert not [p for p in scenario_dir.iterdir() if p.name.startswith(".")]  # no temp files left


@pytest.mark.parametrize(("doc", "field"), [p for p in CATALOGUE if p.id not in ("name-with-dots",
                                                                                "name-with-slash")])
def test_run_rejects_an_inline_scenario(client, doc, field):
    r = _post_json(client, "/api/runs", {"scenario": doc})
    _assert_422(r, f"scenario.{field}")


@pytest.mark.parametrize(("doc", "field"), [p for p in CATALOGUE if p.id in ("nan", "negative-radius",
                                                                            "duplicate-ids", "unknown-field",
                                                                            "start-inside-sphere")])
def test_session_load_rejects_an_inline_scenario(client, session, doc, field):
    before = session.state()
    _assert_422(_post_json(client, "/api/session/load", {"scenario": doc}), f"scenario.{field}")
    assert session.state().version == before.version and session.scenario.name == before.scenario


def test_an_hour_is_within_the_limits():
    # the longest run a scenario may ask for: an hour at the default step (3.6 M steps)
    sc = scenario_io.scenario_from_dict(_with("sim.duration", 3600.0))
    assert sc.sim.duration == 3600.0 and sc.sim.n_steps == 3_600_000


def test_gains_that_break_the_bounds_are_a_warning(client):
    r = _post_json(client, "/api/runs", {"scenario": _with("controller.k1", 2.0)})
    assert r.status_code == 201
    assert r.json()["gains_ok"] is False and any("eq." in w for w in r.json()["warnings"])


def test_a_failed_write_leaves_the_old_file_whole(client, scenario_dir, monkeypatch):
    before = (scenario_dir / "paper-single-left.json").read_bytes()
    doc = client.get("/api/scenarios/paper-single-left").json()
    doc["title"] = "changed"

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(scenario_io.os, "replace", broken_replace)
    r = client.put("/api/scenarios/paper-single-left", json=doc)
    monkeypatch.undo()
    assert r.status_code == 500 and "detail" in r.json()
    assert (scenario_dir / "paper-single-left.json").read_bytes() == before
    assert not [p for p in scenario_dir.iterdir() if p.name.startswith(".")]


def test_body_name_must_match_the_path(client):
    _assert_422(client.put("/api/scenarios/other", json=BASE), "name")


def test_folder_limit(tmp_path, session, scenario_dir):
    from quadavoid_app.api import ApiLimits

    store = RunStore.open(tmp_path / "d2")
    room = len(list(scenario_dir.glob("*.json"))) + 1  # the shipped files and one more
    app = create_app(session, scenario_dir=scenario_dir, store=store, limits=ApiLimits(max_scenarios=room))
    with TestClient(app, base_url="http://127.0.0.1") as c:
        assert c.put("/api/scenarios/five", json=dict(BASE, name="five")).status_code == 201
        _assert_422(c.put("/api/scenarios/six", json=dict(BASE, name="six")), "name")
        # replacing a file is fine
        assert c.put("/api/scenarios/five", json=dict(BASE, name="five")).status_code == 200
    store.close()


# --- 404 ----------------------------------------------------------------------------


@pytest.mark.parametrize(("method", "url", "body"), [
    ("GET", "/api/scenarios/nope", None),
    ("DELETE", "/api/scenarios/nope", None),
    ("POST", "/api/runs", {"name": "nope"}),
    ("GET", "/api/runs/0123456789ab", None),
    ("GET", "/api/runs/0123456789ab/trajectory?format=csv", None),
    ("GET", "/api/runs/0123456789ab/scenario", None),
    ("POST", "/api/session/load", {"name": "nope"}),
    ("PUT", "/api/session/obstacles/O9", {"position": [1, 2, 10]}),
    ("DELETE", "/api/session/obstacles/O9", None),
    ("GET", "/api/nothing-here", None),
])
def test_unknown_names_and_ids_are_404(client, method, url, body):
    r = client.request(method, url, json=body)
    assert r.status_code == 404, r.text
    assert isinstance(r.json()["detail"], str)


# --- 422 on the other bodies and queries --------------------------------------------------------


@pytest.mark.parametrize(("method", "url", "body", "field"), [
    ("POST", "/api/runs", {}, "name"),
    ("POST", "/api/runs", {"name": "paper-single-left", "scenario": BASE}, "name"),
    ("POST", "/api/runs", {"name": "../scenarios/paper-single-left"}, "name"),
    ("POST", "/api/runs", {"name": "paper-single-left", "overrides": {"k1": -1}}, "controller.k1"),
    ("POST", "/api/runs", {"name": "paper-single-left", "overrides": {"nope.k1": 1}}, "nope.k1"),
    ("POST", "/api/runs", {"name": "paper-single-left", "colour": 1}, "body.colour"),
    ("POST", "/api/runs", [], "body"),
    ("PUT", "/api/session/obstacles/O1", {"radius": 0}, "radius"),
    ("PUT", "/api/session/obstacles/O1", {"radius": 9}, "radius"),
    ("PUT", "/api/session/obstacles/O1", {}, "body"),
    ("PUT", "/api/session/obstacles/O1", {"position": [1, 2]}, "body.position"),
    ("PUT", "/api/session/obstacles/O1", {"position": [1, 2, 10], "size": 3}, "body.size"),
    ("PUT", "/api/session/target", {"position": [8, 15, 10]}, "target.position"),
    ("PUT", "/api/session/target", {"position": "here"}, "body.position"),
    ("PUT", "/api/session/target", {"position": [1e6, 0, 10]}, "target.position"),
    ("POST", "/api/session/obstacles", {"id": "O1", "position": [30, 0, 10], "radius": 1}, "id"),
    ("POST", "/api/session/obstacles", {"id": "a/b", "position": [30, 0, 10], "radius": 1}, "id"),
    ("POST", "/api/session/obstacles", {"position": [30, 0, 10]}, "body.radius"),
    ("POST", "/api/session/obstacles", {"position": [11, 23, 10], "radius": 1}, "target.position"),
    ("POST", "/api/session/step", {"periods": 0}, "body.periods"),
    ("POST", "/api/session/step", {"periods": 10_001}, "body.periods"),
    ("PUT", "/api/session/time-scale", {"time_scale": 100}, "body.time_scale"),
    ("PATCH", "/api/session/controller", {"d_active": 10.0}, "d_active"),
    ("PATCH", "/api/session/controller", {"k2": -0.1}, "k2"),
    ("PATCH", "/api/session/controller", {"max_yaw_rate_deg": 0}, "max_yaw_rate_deg"),
    ("PATCH", "/api/session/controller", {"gain": 1}, "body.gain"),
    ("PATCH", "/api/session/controller", {"law": "rrt"}, "law"),
    ("PUT", "/api/session/ghost", {"law": "rrt"}, "law: must be one of"),
    ("PUT", "/api/session/ghost", {"law": 3}, "body.law"),
    ("PUT", "/api/session/ghost", {}, "body.law"),
    ("PUT", "/api/session/ghost", {"law": "vo", "colour": "red"}, "body.colour"),
    ("POST", "/api/session/load", {}, "body"),
    ("POST", "/api/session/load", {"scenario": _with("sim.dt", 0.00001)}, "scenario.sim.dt"),
    ("POST", "/api/session/load", {"scenario": _with("sim.log_rate", 500)}, "scenario.sim.log_rate"),
])
def test_bad_bodies_are_422_naming_the_field(client, session, method, url, body, field):
    before = session.scenario
    _assert_422(client.request(method, url, json=body), field)
    assert session.scenario == before


def test_non_finite_json_numbers_in_session_bodies(client):
    _assert_422(_post_json(client, "/api/session/target", {"position": [1, float("nan"), 10]}, "PUT"),
                "body.position[1]")
    _assert_422(_post_json(client, "/api/session/obstacles/O1", {"radius": float("inf")}, "PUT"),
                "body.radius")


@pytest.mark.parametrize("raw", [b'{"name": ', b"\xff\xfe{", b"null", b"[1, 2]", b'"text"'])
def test_invalid_json_is_422(client, raw):
    r = client.post("/api/runs", content=raw, headers={"content-type": "application/json"})
    _assert_422(r, "body")


def test_too_many_obstacles_for_the_live_session(client, session):
    doc = _with("obstacles", [{"id": f"O{i}", "position": [100 + 3 * i, 100, 10], "radius": 1.0}
                              for i in range(33)])
    _assert_422(client.post("/api/session/load", json={"scenario": doc}), "obstacles")
    for i in range(31):
        assert client.post("/api/session/obstacles", json={"position": [100 + 3 * i, 50, 10],
                                                           "radius": 1}).status_code == 201
    r = client.post("/api/session/obstacles", json={"position": [0, 90, 10], "radius": 1})
    _assert_422(r, "obstacles")
    assert len(session.scenario.obstacles) == 32


@pytest.mark.parametrize("query,field", [
    ("format=xml", "format"), ("rate=0", "rate"), ("rate=-5", "rate"), ("rate=2000", "rate"),
    ("rate=abc", "rate"), ("rate=nan", "rate"), ("rate=inf", "rate"),
])
def test_bad_trajectory_queries(client, query, field):
    run = client.post("/api/runs", json={"name": "paper-single-left"}).json()
    _assert_422(client.get(f"/api/runs/{run['id']}/trajectory?{query}"), field)
    _assert_422(client.get(f"/api/session/trajectory?{query}"), field)


def test_rate_above_one_over_dt(client):
    run = client.post("/api/runs", json={"scenario": _with("sim", {"dt": 0.005})}).json()
    _assert_422(client.get(f"/api/runs/{run['id']}/trajectory?rate=500"), "rate")
    assert client.get(f"/api/runs/{run['id']}/trajectory?rate=200").status_code == 200
    _assert_422(client.get("/api/session/trajectory?rate=80"), "rate")  # logged at 50 Hz


def test_step_over_the_step_limit(tmp_path, scenario_dir, session):
    from quadavoid_app.api import ApiLimits

    store = RunStore.open(tmp_path / "d3")
    app = create_app(session, scenario_dir=scenario_dir, store=store, limits=ApiLimits(max_steps=50_000))
    with TestClient(app, base_url="http://127.0.0.1") as c:
        _assert_422(c.post("/api/session/step", json={"periods": 6000}), "periods")
        assert c.post("/api/session/step", json={"periods": 40}).status_code == 200
    store.close()


# --- 413 ----------------------------------------------------------------------------


def test_oversized_body_is_413(client, scenario_dir):
    before = sorted(os.listdir(scenario_dir))
    big = dict(BASE, title="x" * 200_000)
    r = client.put("/api/scenarios/bad", json=big)
    assert r.status_code == 413 and "limit" in r.json()["detail"]
    assert sorted(os.listdir(scenario_dir)) == before


def test_oversized_streamed_body_is_413(client):
    def chunks():
        for _ in range(50):
            yield b" " * 10_000  # no Content-Length: sent chunked

    r = client.post("/api/runs", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413
    assert client.post("/api/runs", json={"name": "paper-single-left"}).status_code == 201


def test_values_limit_counts_the_distance_columns(client):
    far = {"name": "far", "start": {"position": [0, 0, 10]}, "target": {"position": [5000, 0, 10]},
           "obstacles": [{"id": f"O{i}", "position": [100 + 60 * i, 3, 10], "radius": 3} for i in range(64)],
           "sim": {"duration": 600, "log_rate": 100}}
    # 60001 samples x (26 columns + 64 distances) is over the 3M values of the default limits
    _assert_422(client.post("/api/runs", json={"scenario": far}), "scenario.sim.log_rate")
    far["sim"]["log_rate"] = 50
    run = client.post("/api/runs", json={"scenario": far}).json()
    assert run["outcome"] == "timeout"
    _assert_422(client.get(f"/api/runs/{run['id']}/trajectory?rate=100"), "rate")
    assert client.get(f"/api/runs/{run['id']}/trajectory?format=csv&rate=10").status_code == 200
