"""The shipped 16-vehicle swap in the viewer: every vehicle drawn in its colour with its
trail, the selected one's cones of the others, a click selects a vehicle, starts and
targets are edited from the panel (server side, through viser's handles); and in a real
browser (Debian's Chromium under Playwright) the vehicles fly in their colours and a
click on one selects it."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import free_port, wait_until
from playwright.sync_api import Error as PlaywrightError

from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession
from quadavoid_app.viewer import Viewer
from quadavoid_app.viewer.swarm import vehicle_color
from viewer.test_viewer_browser import _aim, _open, _project, _settled_canvas


@pytest.fixture
def swap(scenario_dir):
    """The swap's live session (its loop running: Play plays it) and its viewer."""
    session = LiveSession(load_scenario("swap-16", scenario_dir))
    with Viewer(session, port=free_port(), scenario_dir=scenario_dir) as viewer:
        session.start()
        try:
            yield session, viewer
        finally:
            session.stop()


def _step(session, viewer, seconds):
    """Fly ``seconds`` simulated seconds (paused), drawn."""
    state = session.step(round(seconds * session.scenario.sim.control_rate))
    assert viewer.wait_drawn()
    return state


def test_every_vehicle_is_drawn_in_its_colour_with_its_trail(swap):
    session, viewer = swap
    st = _step(session, viewer, 4.0)
    nodes = viewer.scene.swarm.nodes
    assert list(nodes) == [v.id for v in st.vehicles] and len(nodes) == 16
    assert len({n.color for n in nodes.values()}) == 16
    for k, v in enumerate(st.vehicles):
        n = nodes[v.id]
        assert n.color == vehicle_color(k)
        np.testing.assert_allclose(n.body.position, v.position, atol=1e-6)
        np.testing.assert_allclose(n.start.position, v.start, atol=1e-6)
        np.testing.assert_allclose(n.target.position, v.target, atol=1e-6)
        assert n.trail.n_samples > 100
    assert not viewer.scene.vehicle.visible and not viewer.scene.target.visible
    # the selected vehicle's cones of the others: one for each it sees
    seen = [ob.id for ob in st.neighbours if ob.state != "unseen"]
    assert seen
    cones = viewer.scene.swarm._cones
    assert all(cones[vid].visible for vid in seen if vid in cones)
    assert viewer.panel.vehicles.selected.value == "V01"
    assert "| ▶ V01 |" in viewer.panel.vehicles.table.content


def test_a_click_on_a_vehicle_selects_it_and_the_panel_follows(swap):
    session, viewer = swap
    st = _step(session, viewer, 2.0)
    v5 = st.vehicles[4]
    eye = np.array(v5.position) + (0.0, -3.0, 4.0)
    direction = np.array(v5.position) - eye
    assert viewer.scene.pick(tuple(eye), tuple(direction)) == "vehicle V05"

    class Click:
        ray_origin, ray_direction, client = tuple(eye), tuple(direction), None

    viewer.scene.on_scene_click(Click())  # type: ignore[arg-type]
    assert session.state().vehicle == "V05"
    assert viewer.wait_drawn()
    assert viewer.panel.vehicles.selected.value == "V05"
    np.testing.assert_allclose(viewer.scene.vehicle_plane.position, session.state().position, atol=1e-6)
    viewer.panel.vehicles.selected.value = "V09"  # the list selects too
    wait_until(lambda: session.state().vehicle == "V09", what="the list to select V09")


def test_the_panel_moves_a_start_and_removes_a_vehicle_with_undo(swap):
    session, viewer = swap
    assert viewer.wait_drawn()
    viewer.panel.selected.value = "start V03"
    assert viewer.wait_drawn()
    x, y = viewer.panel.edit_xy.value
    viewer.panel.edit_xy.value = (x + 0.5, y)
    wait_until(lambda: session.scenario.vehicles[2].start[0] == pytest.approx(x + 0.5, abs=1e-3),
               what="the start to move")
    viewer.panel.vehicles.selected.value = "V03"
    wait_until(lambda: session.state().vehicle == "V03", what="V03 selected")
    viewer.panel.vehicles.remove_button.value = True
    wait_until(lambda: len(session.scenario.vehicles) == 15, what="V03 removed")
    assert viewer.wait_drawn()
    assert "V03" not in viewer.scene.swarm.nodes
    session.undo()
    assert viewer.wait_drawn()
    assert "V03" in viewer.scene.swarm.nodes and len(viewer.scene.swarm.nodes) == 16


# --- in a real browser ----------------------------------------------------------------


def _changed_near(before, after, box, pixel, half=7) -> bool:
    """Did the screenshots change within ``half`` pixels of a page ``pixel``?"""
    u, v = int(pixel[0] - box["x"]), int(pixel[1] - box["y"])
    if not (half <= u < after.shape[1] - half and half <= v < after.shape[0] - half):
        return False
    a, b = before[v - half:v + half, u - half:u + half], after[v - half:v + half, u - half:u + half]
    return int((np.abs(a - b).max(axis=2) > 0.15).sum()) >= 5


@pytest.mark.browser
def test_sixteen_vehicles_fly_and_a_click_selects_one(browser, swap, artifacts_dir):
    session, viewer = swap
    page, client = _open(browser, viewer)
    page.set_default_timeout(180_000)  # a screenshot of sixteen vehicles in software WebGL, shared CPU
    try:
        _aim(client, (0.0, -0.5, 46.0), (0.0, 0.0, 10.0))
        box = page.locator("canvas").first.bounding_box()
        session.play()
        wait_until(lambda: session.state().t > 1.0, timeout=120.0, what="a simulated second")
        session.pause()
        assert viewer.wait_drawn(30.0)
        before = _settled_canvas(page, artifacts_dir / "viewer-swap-16-before.png")
        session.play()
        wait_until(lambda: session.state().t > 4.0, timeout=120.0, what="four simulated seconds")
        session.pause()
        st = session.state()
        assert viewer.wait_drawn(30.0)
        after = _settled_canvas(page, artifacts_dir / "viewer-swap-16.png")
        # each vehicle where it has flown to is drawn there now, not before (on the canvas's
        # left 60 %, which the panel does not cover)
        moved = [v.id for v in st.vehicles
                 if _changed_near(before, after, box, _project(client.camera, box, v.position))]
        assert len(moved) >= 8, moved
        # click the vehicle drawn farthest from every other one (not the selected one, and left
        # of the panel): where two are drawn on each other, a click may rightly select the other
        pixels = {v.id: np.array(_project(client.camera, box, v.position)) for v in st.vehicles}
        left = box["x"] + 0.6 * box["width"]  # what the panel does not cover
        v7 = max((v for v in st.vehicles if v.id != st.vehicle and pixels[v.id][0] < left),
                 key=lambda v: min(float(np.linalg.norm(pixels[v.id] - pixels[u.id]))
                                   for u in st.vehicles if u.id != v.id))
        for attempt in range(3):
            page.mouse.move(*_project(client.camera, box, v7.position))
            time.sleep(0.3)
            page.mouse.down()
            time.sleep(0.1)
            page.mouse.up()
            try:
                wait_until(lambda: session.state().vehicle == v7.id, timeout=5.0,
                           what=f"the click to select {v7.id}")
                break
            except (AssertionError, PlaywrightError):
                if attempt == 2:
                    raise
        assert viewer.wait_drawn(30.0)
        assert viewer.panel.vehicles.selected.value == v7.id
    finally:
        page.close()
