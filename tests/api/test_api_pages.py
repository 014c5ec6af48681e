"""The API port's extras on a real uvicorn server: the favicon, /redoc offline, /docs and
--help free of internal document names, and replaying a stored run in the live session."""

from __future__ import annotations

import httpx
import pytest

from quadavoid_app.api import create_app
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.server import BackgroundServer
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore


@pytest.fixture
def served(tmp_path, scenario_dir):
    session = LiveSession(load_scenario("paper-multi-18-24", scenario_dir))
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store)
    with BackgroundServer(app) as server:
        with httpx.Client(base_url=server.url, timeout=30.0) as http:
            yield http, session
    store.close()


def test_favicon_is_served(served):
    http, _ = served
    r = http.get("/favicon.ico")
    assert r.status_code == 200 and r.headers["content-type"] == "image/x-icon"
    assert r.content[:4] == b"\x00\x00\x01\x00"  # an ICO file
    assert '<link rel="icon" href="/favicon.ico">' in http.get("/").text


def test_redoc_forbids_images_from_elsewhere(served):
    http, _ = served
    page = http.get("/redoc").text
    assert "/static-offline-docs/redoc.standalone.js" in page
    assert "img-src 'self' data: blob:" in page  # ReDoc's bundle shows its makers' logo from their site
    assert "fonts.googleapis" not in page and "cdn." not in page
    assert "/favicon.ico" in page and "/favicon.ico" in http.get("/docs").text


def test_openapi_names_no_internal_document(served):
    http, _ = served
    assert "SPEC" not in http.get("/openapi.json").text


def test_replay_a_stored_run(served):
    http, session = served
    run = http.post("/api/runs", json={"name": "paper-single-left"}).json()
    st = http.post("/api/session/replay", json={"run": run["id"]}).json()
    assert st["replay"] == run["id"] and st["read_only"] and st["cursor"] == 0.0
    assert st["live_t"] == pytest.approx(run["end_time"], abs=0.011)
    assert st["scenario"] == "paper-single-left"
    # read-only: an edit is refused with the field named, and nothing changes
    r = http.put("/api/session/target", json={"position": [20.0, 20.0, 10.0]})
    assert r.status_code == 422 and "read-only" in r.text
    assert session.scenario.target != (20.0, 20.0, 10.0)
    assert http.post("/api/session/replay", json={"run": "ffffffffffff"}).status_code == 404
    assert http.post("/api/session/replay", json={"run": "../x"}).status_code == 422
    # loading a scenario ends the replay
    st = http.post("/api/session/load", json={"name": "paper-multi-18-24"}).json()
    assert st["replay"] is None and not st["read_only"]
