"""The API and the viewer as two adapters on one live session, both on real ports.

A scenario written over the API shows up in the viewer's picker; an obstacle
or target moved over the API is where the viewer draws it within a frame or
two; a move made on the viewer's side shows in the API's next answer.
"""

from __future__ import annotations

import httpx
import numpy as np
import pytest
from conftest import free_port, wait_until

from quadavoid_app.api import create_app
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.server import BackgroundServer
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore
from quadavoid_app.viewer import app as viewer_app


@pytest.fixture
def both(tmp_path, scenario_dir):
    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    viewer = viewer_app.Viewer(session, host="127.0.0.1", port=free_port(), scenario_dir=scenario_dir)
    viewer.start()
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store, viewer_url=viewer.url)
    server = BackgroundServer(app).start()
    yield server, viewer, session
    server.stop()
    viewer.stop()
    store.close()


@pytest.mark.slow
def test_api_and_viewer_share_the_session(both):
    server, viewer, session = both
    api = httpx.Client(base_url=server.url, timeout=10)
    assert api.get("/api/health").json()["viewer_url"] == viewer.url

    # a scenario written over the API appears in the viewer's picker
    doc = {"name": "written-by-api", "start": {"position": [0, 0, 10]}, "target": {"position": [0, 20, 10]},
           "obstacles": [{"id": "A", "position": [1, 10, 10], "radius": 1.5}]}
    assert api.put("/api/scenarios/written-by-api", json=doc).status_code == 201
    picker_s = wait_until(lambda: "written-by-api" in viewer.panel.picker.options, 10.0, "the picker")

    # an obstacle moved over the API is where the viewer draws it, within a frame or two
    frames = viewer.frames
    assert api.put("/api/session/obstacles/O1", json={"position": [9.0, 16.0, 10.0]}).status_code == 200
    gizmo = viewer.scene.obstacles["O1"].gizmo
    move_s = wait_until(lambda: np.allclose(gizmo.position, (9.0, 16.0, 10.0)), 2.0, "the obstacle")
    assert viewer.frames - frames <= 3

    api.put("/api/session/target", json={"position": [12.0, 22.0, 10.0]})
    target_s = wait_until(lambda: np.allclose(viewer.scene.target.position[:2], (12.0, 22.0)), 2.0,
                          "the target")

    # a move on the viewer's side (what its drag handler does) shows in the API
    session.set_obstacle("O1", position=(7.5, 14.0, 10.0))
    assert api.get("/api/session").json()["obstacles"][0]["position"] == [7.5, 14.0, 10.0]

    # loading over the API swaps the viewer's scene
    api.post("/api/session/load", json={"name": "written-by-api"})
    wait_until(lambda: viewer.panel.picker.value == "written-by-api" and "A" in viewer.scene.obstacles, 5.0,
          "the loaded scene")
    api.close()
    print(f"\npicker saw the new file after {picker_s:.2f} s; obstacle drawn {move_s * 1e3:.0f} ms, "
          f"target {target_s * 1e3:.0f} ms after the API answered")
