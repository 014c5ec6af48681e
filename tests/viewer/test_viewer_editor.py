"""The viewer as an editor, server side through viser's handles: the timeline, flights that
end, camera presets, layers, selection, click to place, undo/redo, the title, and the rough
edges a first use meets (plots after a reset, readouts after a paused drag, events, refused
entries)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import viser
from conftest import free_port, wait_until

from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession
from quadavoid_app.viewer import Viewer
from quadavoid_app.viewer.gui import NOTHING, TARGET
from quadavoid_app.viewer.scene import camera_pose, handles_shown, ray_plane, scene_bounds
from viewer.test_viewer_protocol import Browser


@pytest.fixture
def multi(scenario_dir):
    session = LiveSession(load_scenario("paper-multi-18-24", scenario_dir))
    viewer = Viewer(session, port=free_port(), scenario_dir=scenario_dir)
    viewer.start()
    yield session, viewer
    viewer.stop()
    session.stop()


def _step(session, viewer, seconds):
    session.step(round(seconds * session.scenario.sim.control_rate))
    assert viewer.wait_drawn()
    return session.state()


def _click(session, viewer, origin, direction):
    """A click in the scene as viser delivers it, straight to the viewer's handler."""
    event = viser.SceneClickEvent(client=None, client_id=0, ray_origin=tuple(origin),  # type: ignore[arg-type]
                                  ray_direction=tuple(direction), screen_pos=(0.5, 0.5), modifier=None)
    viewer.scene.on_scene_click(event)
    session.step(1)
    assert viewer.wait_drawn()


def _down_at(x, y, height=40.0, plane=10.0):
    """A ray from above, slightly slanted, that meets the plane z = ``plane`` at (x, y)."""
    return (x, y + 1.0, height), (0.0, -1.0 / (height - plane), -1.0)


# --- item 1: plots after a reset or a load ------------------------------------------


def test_plots_start_empty_after_reset_and_load(multi):
    session, viewer = multi
    _step(session, viewer, 3.0)
    assert len(viewer.panel.plot_speed.data[0]) > 10
    session.reset()
    assert viewer.wait_drawn()
    for plot in (viewer.panel.plot_speed, viewer.panel.plot_rate, viewer.panel.plot_angles,
                 viewer.panel.plot_distance):
        assert len(plot.data[0]) == 0
    _step(session, viewer, 1.0)
    session.load(load_scenario("paper-single-left", viewer._dir))
    assert viewer.wait_drawn()
    assert len(viewer.panel.plot_speed.data[0]) == 0
    assert len(viewer.panel.plot_distance.data) == 3 + 1  # t, Dt O1, D_active, D_detect


# --- item 2 and the flight that ends ----------------------------------------------------


def test_the_flight_ends_paused_and_says_so(scenario_dir):
    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    viewer = Viewer(session, port=free_port(), scenario_dir=scenario_dir)
    viewer.start()
    browser = Browser(viewer.url)
    try:
        wait_until(lambda: len(viewer.server.get_clients()) == 1, what="the client")
        session.set_time_scale(10.0)
        session.play()
        session.start()
        wait_until(lambda: session.state().outcome is not None and not session.state().playing, timeout=20.0,
              what="the arrival")
        st = session.state()
        assert st.outcome == "arrived"
        wait_until(lambda: viewer.ended_messages, what="the notification")
        assert "arrived at T" in viewer.ended_messages[-1]
        notes = [m for m in browser.messages(1.0) if m["type"].startswith("Notification")]
        assert any("arrived at T" in str(m) for m in notes)
        assert viewer.wait_drawn()
        assert "Play flies it again from the start" in viewer.panel.readouts.content
        # the plots' time axis ends with the flight, whatever the wall clock does after
        time.sleep(0.5)
        assert viewer.wait_drawn()
        lo, hi = viewer.panel.plot_speed.scales["x"]["range"]
        assert lo == 0.0 and hi == pytest.approx(st.t)
        assert viewer.panel.plot_speed.data[0][-1] == pytest.approx(st.t, abs=0.03)
        assert len(viewer.ended_messages) == 1  # said once
        # Play flies again from the start
        session.play()
        assert session.state().epoch == st.epoch + 1
    finally:
        browser.close()
        session.stop()
        viewer.stop()


# --- the timeline ---------------------------------------------------------------------


def test_the_timeline_slider_scrubs_scene_readouts_and_plots(multi):
    session, viewer = multi
    _step(session, viewer, 6.0)
    panel = viewer.panel
    assert panel.timeline.max == pytest.approx(6.0) and panel.timeline.value == pytest.approx(6.0)
    traj = session.trajectory()
    panel.timeline.value = 2.5  # the user drags the slider
    st = session.state()
    assert st.cursor == pytest.approx(2.5) and not st.playing
    assert viewer.wait_drawn()
    k = int(np.argmin(np.abs(traj.t - 2.5)))
    assert np.allclose(viewer.scene.vehicle.position, (traj.raw("x")[k], traj.raw("y")[k], traj.raw("z")[k]))
    assert "Showing t = 2.50 s of 6.00 s" in panel.readouts.content
    assert "| t | 2.50 s |" in panel.readouts.content
    assert panel.plot_speed.data[0][-1] == pytest.approx(2.5, abs=0.03)  # the lines stop at the cursor
    assert panel.plot_speed.scales["x"]["range"] == (0.0, pytest.approx(6.0))  # the axis spans the flight
    assert all(e.t <= 2.5 for e in st.events)
    # fly on from here: asks first, then branches and plays
    assert not panel.branch_button.disabled
    panel.branch_button.value = True
    assert session.state().cursor == pytest.approx(2.5)
    assert "Press again" in panel.status.content or "Press again" in panel.status_text()
    panel.branch_button.value = True
    st = session.state()
    assert st.cursor is None and st.playing and st.live_t == pytest.approx(2.5, abs=0.05)
    session.pause()


def test_no_line_joins_the_trails_end_to_a_scrubbed_vehicle(multi):
    session, viewer = multi
    _step(session, viewer, 8.0)
    assert viewer.scene.trail.head_shown  # the trail reaches the vehicle
    viewer.panel.timeline.value = 3.0
    assert viewer.wait_drawn() and session.state().cursor == pytest.approx(3.0)
    # scrubbed back: the vehicle is at 3 s, the trail's last sample at 8 s; nothing joins them
    assert not viewer.scene.trail.head_shown
    session.play()
    session.pause()
    assert viewer.wait_drawn() and session.state().cursor is None
    assert viewer.scene.trail.head_shown


def test_play_after_a_scrub_resumes_from_the_present(multi):
    session, viewer = multi
    _step(session, viewer, 3.0)
    viewer.panel.timeline.value = 1.0
    viewer.panel.run_buttons.value = "Play"
    st = session.state()
    assert st.playing and st.cursor is None and st.t >= 3.0
    session.pause()


# --- camera presets ---------------------------------------------------------------------


def test_camera_presets_and_framing_on_load(multi, scenario_dir):
    session, viewer = multi
    browser = Browser(viewer.url)
    try:
        wait_until(lambda: len(viewer.server.get_clients()) == 1, what="the client")
        client = next(iter(viewer.server.get_clients().values()))
        st = session.state()
        viewer.panel.camera.value = "Top-down"
        eye, look = np.array(client.camera.position), np.array(client.camera.look_at)
        assert eye[2] - look[2] > 10.0 and np.hypot(*(eye - look)[:2]) < 0.1  # straight down
        lo, hi = scene_bounds(st)
        assert lo[0] - 1 <= look[0] <= hi[0] + 8 and lo[1] <= look[1] <= hi[1]
        viewer.panel.camera.value = "Frame all"
        eye = np.array(client.camera.position)
        assert eye[1] < np.array(client.camera.look_at)[1]  # from the south
        viewer.panel.camera.value = "Follow"
        _step(session, viewer, 1.0)
        assert np.allclose(client.camera.look_at, session.state().position, atol=0.02)
        viewer.panel.camera.value = "Frame all"  # leaves follow
        # a newly loaded scenario is framed at once
        session.load(load_scenario("paper-single-left", scenario_dir))
        assert viewer.wait_drawn()
        expected_eye, expected_look = camera_pose(session.state(), "Frame all", fov=client.camera.fov,
                                                  aspect=1280 / 800)
        assert np.allclose(client.camera.look_at, expected_look, atol=1e-6)
        # an obstacle added outside the framed box re-frames the view around it too
        session.add_obstacle((60.0, 60.0, 10.0), 1.0)
        assert viewer.wait_drawn()
        lo, hi = scene_bounds(session.state())
        assert hi[0] >= 60.0
        _, look = camera_pose(session.state(), "Frame all", fov=client.camera.fov, aspect=1280 / 800)
        assert np.allclose(client.camera.look_at, look, atol=1e-6)
    finally:
        browser.close()


def _screen(eye, look, point, fov, aspect) -> tuple[float, float]:
    """Where ``point`` shows on a camera at ``eye`` looking at ``look`` (+z up), as fractions of
    the view's width (from the left) and height (from the top)."""
    eye, look, point = (np.asarray(v, float) for v in (eye, look, point))
    forward = (look - eye) / np.linalg.norm(look - eye)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = point - eye
    depth = d @ forward
    assert depth > 0, "behind the camera"
    t = math.tan(0.5 * fov)
    return 0.5 + 0.5 * (d @ right) / (depth * t * aspect), 0.5 - 0.5 * (d @ up) / (depth * t)


@pytest.mark.parametrize("name, far", [("paper-multi-18-24", None), ("paper-single-left", None),
                                       ("paper-single-left", (40.0, 40.0)),
                                       ("paper-multi-20-22", (60.0, -30.0)), ("city-block", None)])
@pytest.mark.parametrize("preset", ["Frame all", "Top-down"])
@pytest.mark.parametrize("aspect", [1400 / 900, 1.0])
def test_a_framed_scene_lies_wholly_in_the_free_part_of_the_view(scenario_dir, name, far, preset, aspect):
    """Every corner of the scene's box (start, target, vehicle, obstacles) shows in the view, left
    of the control panel (the right 35 %), and the scene fills a good part of it."""
    session = LiveSession(load_scenario(name, scenario_dir))
    if far is not None:
        session.add_obstacle((*far, 10.0), 1.0)
    st = session.state()
    fov = math.radians(50.0)
    eye, look = camera_pose(st, preset, fov=fov, aspect=aspect)
    lo, hi = scene_bounds(st)
    pts = np.array([_screen(eye, look, (x, y, z), fov, aspect)
                    for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    assert pts[:, 0].min() >= 0.0 and pts[:, 0].max() <= 0.65, pts[:, 0]
    assert pts[:, 1].min() >= 0.0 and pts[:, 1].max() <= 1.0, pts[:, 1]
    assert max(np.ptp(pts[:, 0]) / 0.65, np.ptp(pts[:, 1])) > 0.6  # not lost in the middle


# --- layers ---------------------------------------------------------------------------


def test_the_layer_panel_toggles_each_layer(multi):
    session, viewer = multi
    _step(session, viewer, 6.0)
    scene, layers = viewer.scene, viewer.panel.layers
    assert scene.tangents.visible and scene.cones_frame.visible and scene.trail_frame.visible
    for name in ("cones", "tangent lines", "rings", "trail", "labels"):
        layers[name].value = False
    _step(session, viewer, 0.1)
    assert not scene.cones_frame.visible and not scene.trail_frame.visible
    assert not scene.tangents.visible and not scene.tracked_tangent.visible
    assert not scene.detect_ring.visible and not scene.active_ring.visible
    assert not scene.obstacles["O1"].label.visible and not scene.target_label.visible
    for box in layers.values():
        box.value = True
    _step(session, viewer, 0.1)
    assert scene.cones_frame.visible and scene.tangents.visible and scene.obstacles["O1"].label.visible


# --- selection, click to place ----------------------------------------------------------


def test_handles_only_on_the_selected_object_and_click_to_select(multi):
    session, viewer = multi
    assert viewer.wait_drawn()
    scene = viewer.scene
    assert viewer.panel.selected.value == NOTHING
    assert not any(handles_shown(n.gizmo) for n in scene.obstacles.values())
    assert not handles_shown(scene.target)
    # a click on O2 selects it: only its handles appear
    o2 = session.scenario.obstacle("O2").position
    _click(session, viewer, *_down_at(o2[0], o2[1]))
    assert viewer.panel.selected.value == "O2"
    assert handles_shown(scene.obstacles["O2"].gizmo)
    assert not handles_shown(scene.obstacles["O1"].gizmo) and not handles_shown(scene.target)
    # the target
    t = session.scenario.target
    _click(session, viewer, *_down_at(t[0], t[1]))
    assert viewer.panel.selected.value == TARGET and handles_shown(scene.target)
    # empty ground deselects
    _click(session, viewer, *_down_at(-30.0, -30.0))
    assert viewer.panel.selected.value == NOTHING
    assert not any(handles_shown(n.gizmo) for n in scene.obstacles.values())
    assert not handles_shown(scene.target)


def test_click_places_an_obstacle_or_the_target(multi):
    session, viewer = multi
    assert viewer.wait_drawn()
    n = len(session.scenario.obstacles)
    viewer.panel.click_mode.value = "adds an obstacle"
    z = session.scenario.target[2]
    origin, direction = (20.0, 1.0, 40.0), (0.0123, 0.0456, -1.0)
    _click(session, viewer, origin, direction)
    assert len(session.scenario.obstacles) == n + 1
    new = session.scenario.obstacles[-1]
    hit = ray_plane(origin, direction, z)
    assert new.position == (round(hit[0], 3), round(hit[1], 3), z)
    assert viewer.panel.selected.value == new.id and new.id in viewer.scene.obstacles
    viewer.panel.click_mode.value = "moves the target"
    _click(session, viewer, *_down_at(26.0, 28.0))
    assert session.scenario.target[:2] == pytest.approx((26.0, 28.0), abs=1e-3)


# --- undo, redo, title ------------------------------------------------------------------


def test_undo_and_redo_buttons(multi):
    session, viewer = multi
    assert viewer.wait_drawn()
    panel = viewer.panel
    assert panel.undo_button.disabled and panel.redo_button.disabled
    before = session.scenario.obstacle("O1").position
    panel.selected.value = "O1"
    assert viewer.wait_drawn()
    panel.edit_xy.value = (before[0] + 2.0, before[1])
    assert session.scenario.obstacle("O1").position[0] == pytest.approx(before[0] + 2.0)
    assert viewer.wait_drawn()
    assert not panel.undo_button.disabled
    panel.undo_button.value = True
    assert session.scenario.obstacle("O1").position == before
    assert viewer.wait_drawn()
    assert not panel.redo_button.disabled
    panel.redo_button.value = True
    assert session.scenario.obstacle("O1").position[0] == pytest.approx(before[0] + 2.0)


def test_the_title_is_editable(multi):
    session, viewer = multi
    viewer.panel.title.value = "four obstacles, one moved"
    assert session.scenario.title == "four obstacles, one moved"
    assert viewer.wait_drawn()
    assert "four obstacles, one moved" in viewer.panel.readouts.content
    session.undo()
    assert viewer.wait_drawn()
    assert viewer.panel.title.value == session.scenario.title != "four obstacles, one moved"


# --- item 5: readouts after a paused drag -----------------------------------------------


def test_readouts_agree_with_the_scene_after_a_paused_drag(multi):
    session, viewer = multi
    st = _step(session, viewer, 6.0)
    focus = st.focus
    assert focus is not None
    ob = st.obstacle(focus)
    p = np.array(st.position)
    centre = np.array(ob.position)
    away = centre + 2.2 * (centre - p) / np.linalg.norm(centre - p)
    session.set_obstacle(focus, position=tuple(away))
    assert viewer.wait_drawn()
    st = session.state()
    true = st.obstacle(focus).distance
    assert f"| Dt ({focus}) | {true:.2f} m |" in viewer.panel.readouts.content


# --- item 11: events, refused entries -----------------------------------------------------


def test_the_events_readout_says_how_many_it_shows(multi):
    session, viewer = multi
    st = _step(session, viewer, 20.0)
    n = len(st.events)
    assert f"Events ({n}):" in viewer.panel.events.content
    many = st.model_copy(update={"events": st.events * 3})  # more than the readout lists
    text = viewer.panel._events(many)
    assert f"the last 8 of {3 * n}" in text and len(text.splitlines()) == 9


def test_a_refused_entry_reverts_at_once(multi):
    session, viewer = multi
    assert viewer.wait_drawn()
    panel = viewer.panel
    panel.selected.value = TARGET
    wait_until(lambda: tuple(panel.edit_xy.value) == session.scenario.target[:2], what="the target's fields")
    before = tuple(panel.edit_xy.value)
    o1 = session.scenario.obstacle("O1").position
    panel.edit_xy.value = (o1[0], o1[1])  # inside O1's boundary sphere: refused
    # at once, with no drawing in between
    assert tuple(panel.edit_xy.value) == before
    assert session.scenario.target[:2] == pytest.approx(before)
    assert "⚠" in panel.status_text() and "target" in panel.status_text()
