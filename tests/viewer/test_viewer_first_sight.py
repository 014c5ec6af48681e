"""What a new user first sees in a real browser (Debian's Chromium under Playwright): the flight
starts at the browser's first drawn frame (a client that has not drawn does not start it:
test_viewer_protocol), the vehicle is never a few pixels, and its arrival is marked where it can
be found."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import free_port, wait_until

from quadavoid_app.viewer.scene import MIN_VEHICLE_PX
from viewer.test_viewer_browser import _aim, _from_above, _open

pytestmark = pytest.mark.browser


@pytest.fixture
def waiting_viewer(scenario_dir):
    """A live session paused at t = 0, drawn by a Viewer that plays at the first drawn frame."""
    from quadavoid_app.scenario_io import load_scenario
    from quadavoid_app.session import LiveSession
    from quadavoid_app.viewer import Viewer

    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    viewer = Viewer(session, port=free_port(), scenario_dir=scenario_dir, autoplay=True)
    viewer.start()
    session.start()
    yield session, viewer
    session.stop()
    viewer.stop()


def _pixels_across(client, scale: float, span: float, position) -> float:
    """How many pixels an object ``span`` m across, drawn at ``scale``, spans in the browser's view."""
    cam = client.camera
    distance = float(np.linalg.norm(np.asarray(cam.position) - np.asarray(position)))
    return scale * span * cam.image_height / (2.0 * distance * math.tan(cam.fov / 2.0))


def test_the_vehicle_keeps_a_size_on_screen_and_its_arrival_is_marked(browser, waiting_viewer):
    session, viewer = waiting_viewer
    page, client = _open(browser, viewer)
    try:
        # the real browser draws, answers the server's render request, and that starts the flight
        wait_until(lambda: session.state().playing, 120.0, "the first drawn frame to start the flight")
        session.pause()
        viewer.scene.set_camera("Top-down", client)
        wait_until(lambda: _from_above(client), 30.0, "the browser's camera to look from above")
        sc = session.scenario
        span = 2.0 * max(sc.vehicle.radius, sc.vehicle.arm_length)
        position = session.state().position

        def drawn_px() -> float:
            viewer.wait_drawn()
            return _pixels_across(client, float(viewer.scene.vehicle.scale), span, position)

        # before: at its true 0.7 m the vehicle was a few pixels in a view of the whole scene
        assert _pixels_across(client, 1.0, span, position) < MIN_VEHICLE_PX
        wait_until(lambda: drawn_px() >= MIN_VEHICLE_PX * 0.95, 30.0, "the vehicle drawn at its minimum size")
        # close up it is drawn true to size
        p = np.array(position)
        _aim(client, p + (0.0, -1.5, 1.0), p)
        wait_until(lambda: viewer.wait_drawn() and float(viewer.scene.vehicle.scale) == 1.0, 30.0,
              "the vehicle true to size close up")
        assert not viewer.scene.arrival_label.visible
        # flown to the end: a marker of constant size on screen says where it arrived
        while session.state().outcome is None:
            session.step(1000)
        assert session.state().outcome == "arrived"
        viewer.scene.set_camera("Frame all", client)
        assert viewer.wait_drawn()
        assert viewer.scene.arrival_label.visible and viewer.scene.arrival_ring.visible
        assert viewer.scene.arrival_label.text.startswith("arrived, t = ")
    finally:
        page.close()
