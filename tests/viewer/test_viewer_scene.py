"""The viewer's scene and panel, server side, through viser's handles (no browser).

The session is stepped by hand (paused), then the viewer's drawing thread is
waited for, and the handles are compared with the numbers the guidance put
in the session's state.
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest
from conftest import free_port, put_just_ahead, wait_until

from quadavoid_app.scenario_io import load_scenario, save_scenario
from quadavoid_app.session import LiveSession
from quadavoid_app.viewer import COLLISION_COLOR, STATE_COLORS, TRACKED_TANGENT_COLOR, Viewer
from quadavoid_app.viewer.gui import NO_GHOST, NOTHING, TARGET
from quadavoid_app.viewer.scene import GHOST_COLOR, tangent_length


def _viewer(scenario_dir, name):
    session = LiveSession(load_scenario(name, scenario_dir))
    viewer = Viewer(session, port=free_port(), scenario_dir=scenario_dir)
    viewer.start()
    return session, viewer


@pytest.fixture
def single(scenario_dir):
    session, viewer = _viewer(scenario_dir, "paper-single-left")
    yield session, viewer
    viewer.stop()
    session.stop()


@pytest.fixture
def multi(scenario_dir):
    session, viewer = _viewer(scenario_dir, "paper-multi-18-24")
    yield session, viewer
    viewer.stop()
    session.stop()


def _step(session, viewer, seconds):
    session.step(round(seconds * session.scenario.sim.control_rate))
    assert viewer.wait_drawn()
    return session.state()


def _click(handle, value=None):
    """Press a button (or pick one of a button group) as a browser would, server side."""
    handle.value = value if value is not None else True


# --- the scene --------------------------------------------------------------------


def test_every_part_exists_at_start(single):
    session, viewer = single
    assert viewer.wait_drawn()
    st = session.state()
    scene = viewer.scene
    assert np.allclose(scene.vehicle.position, st.position)
    assert np.allclose(scene.vehicle.wxyz, st.quat_wxyz)
    assert np.allclose(scene.start.position, st.start)
    assert np.allclose(scene.target.position, st.target)
    nodes = scene.obstacles["O1"]
    assert np.allclose(nodes.gizmo.position, (8.0, 15.0, 10.0))
    assert nodes.body.radius == pytest.approx(2.0)
    assert nodes.boundary.radius == pytest.approx(2.35)
    assert nodes.boundary.opacity < 1.0
    assert tuple(nodes.boundary.color) == STATE_COLORS["unseen"]
    assert not nodes.cone.visible and not scene.tangents.visible
    # Ranges are circles of radius D_detect and D_active around the vehicle.
    detect = np.linalg.norm(scene.detect_ring.points.reshape(-1, 3), axis=1)
    active = np.linalg.norm(scene.active_ring.points.reshape(-1, 3), axis=1)
    assert np.allclose(detect, st.d_detect, atol=1e-4)
    assert np.allclose(active, st.d_active, atol=1e-4)
    assert np.allclose(scene.vehicle_plane.position, st.position)
    # The velocity vector is the state's velocity.
    assert scene.velocity.visible
    assert np.allclose(scene.velocity.points[0, 1], st.velocity, atol=1e-5)
    assert scene.grid.grids and scene.grid.labels


def test_vehicle_and_ranges_follow_the_state(single):
    session, viewer = single
    st = _step(session, viewer, 2.0)
    assert st.t == pytest.approx(2.0)
    assert np.allclose(viewer.scene.vehicle.position, st.position)
    assert np.allclose(viewer.scene.vehicle.wxyz, st.quat_wxyz)
    assert np.allclose(viewer.scene.vehicle_plane.position, st.position)


def test_cone_and_tangents_are_the_guidance_numbers(single):
    session, viewer = single
    st = _step(session, viewer, 4.2)  # detected at 3.9 s, heading in the cone, not yet active
    ob = st.obstacle("O1")
    assert ob.state == "threat"
    nodes = viewer.scene.obstacles["O1"]
    assert nodes.cone.visible
    assert tuple(nodes.cone.color) == STATE_COLORS["threat"]
    L = math.sqrt(ob.distance**2 - ob.boundary_radius**2)
    assert tangent_length(ob) == pytest.approx(L)
    assert np.allclose(nodes.cone.scale, (L * math.cos(ob.beta), L * math.sin(ob.beta), 1.0), rtol=1e-5)
    assert np.allclose(nodes.cone.position, st.position)
    assert np.allclose(nodes.cone.wxyz, (math.cos(ob.bearing / 2), 0, 0, math.sin(ob.bearing / 2)), atol=1e-6)
    pts = viewer.scene.tangents.points
    assert pts.shape == (2, 2, 3)
    p = np.array(st.position)
    for seg, sign in zip(pts, (1.0, -1.0), strict=True):
        angle = ob.bearing + sign * ob.beta
        assert np.allclose(seg[0, :2], p[:2], atol=1e-4)
        end = p + L * np.array([math.cos(angle), math.sin(angle), 0.0])
        assert np.allclose(seg[1, :2], end[:2], atol=1e-4)
        # drawn just above the translucent cone, so that the cone does not wash the colour out
        assert np.all(seg[:, 2] > nodes.cone.position[2] + 0.01) and np.all(seg[:, 2] < p[2] + 0.1)
    assert np.all(viewer.scene.tangents.colors == STATE_COLORS["threat"])
    # The tangent points lie on the boundary circle: drawn from the guidance's numbers, they agree
    # with the geometry of eqs. 4-10.
    centre = np.array(ob.position)
    for seg in pts:
        assert np.linalg.norm(seg[1, :2] - centre[:2]) == pytest.approx(ob.boundary_radius, abs=0.05)
    assert not viewer.scene.tracked_tangent.visible


def test_colours_follow_the_obstacle_state(single):
    session, viewer = single
    nodes = viewer.scene.obstacles["O1"]
    seen = []
    for t in (1.0, 4.2, 6.0, 25.0):
        st = _step(session, viewer, t - session.state().t)
        ob = st.obstacle("O1")
        seen.append(ob.state)
        assert tuple(nodes.boundary.color) == STATE_COLORS[ob.state]
        if ob.state != "unseen":
            assert tuple(nodes.cone.color) == STATE_COLORS[ob.state]
    assert seen == ["unseen", "threat", "tracked", "cleared"]


def test_tracked_tangent_is_highlighted_on_the_tracked_side(single):
    session, viewer = single
    st = _step(session, viewer, 6.0)
    assert st.tracked == "O1" and st.side == "left"
    ob = st.obstacle("O1")
    scene = viewer.scene
    assert scene.tracked_tangent.visible
    assert tuple(scene.tracked_tangent.colors) == TRACKED_TANGENT_COLOR
    left = ob.bearing + ob.beta
    seg = scene.tracked_tangent.points[0]
    direction = seg[1] - seg[0]
    assert math.atan2(direction[1], direction[0]) == pytest.approx(left, abs=1e-5)
    assert np.all(scene.tangents.colors == STATE_COLORS["tracked"])


def test_several_obstacles_each_get_a_cone_coloured_by_state(multi):
    session, viewer = multi
    st = _step(session, viewer, 6.0)
    drawn = 0
    for ob in st.obstacles:
        nodes = viewer.scene.obstacles[ob.id]
        assert tuple(nodes.boundary.color) == STATE_COLORS[ob.state]
        assert nodes.cone.visible == (ob.state != "unseen")
        drawn += nodes.cone.visible
    assert drawn == 3
    assert viewer.scene.tangents.points.shape == (6, 2, 3)
    assert viewer.scene.tracked_tangent.visible


def test_collision_is_shown_and_nothing_crashes(single):
    session, viewer = single
    st = _step(session, viewer, 2.0)
    x, y, z = st.position
    put_just_ahead(session, "O1")  # too close to stop: it flies into the sphere
    for _ in range(30):
        st = _step(session, viewer, 0.01)
        if st.obstacle("O1").colliding:
            break
    assert st.obstacle("O1").colliding
    nodes = viewer.scene.obstacles["O1"]
    assert tuple(nodes.boundary.color) == COLLISION_COLOR
    assert not nodes.cone.visible
    assert viewer.scene.collision_label.visible
    assert "COLLISION" in viewer.panel.readouts.content
    # It flies on; moving the obstacle away clears the collision.
    session.set_obstacle("O1", position=(30.0, 30.0, z))
    st = _step(session, viewer, 0.5)
    assert not st.obstacle("O1").colliding
    assert not viewer.scene.collision_label.visible
    assert "COLLISION" not in viewer.panel.readouts.content


def test_api_edits_move_the_scene(single):
    session, viewer = single
    session.set_obstacle("O1", position=(6.0, 16.0, 9.0), radius=1.5)
    session.set_target((12.0, 22.0, 10.0))
    assert viewer.wait_drawn()
    nodes = viewer.scene.obstacles["O1"]
    assert np.allclose(nodes.gizmo.position, (6.0, 16.0, 9.0))
    assert nodes.body.radius == pytest.approx(1.5)
    assert nodes.boundary.radius == pytest.approx(1.85)
    assert np.allclose(viewer.scene.target.position, (12.0, 22.0, 10.0))
    # ... and the editor shows them.
    viewer.panel.selected.value = "O1"
    assert viewer.wait_drawn()
    wait_until(lambda: tuple(viewer.panel.edit_xy.value) == (6.0, 16.0))
    assert viewer.panel.edit_z.value == pytest.approx(9.0)
    assert viewer.panel.edit_radius.value == pytest.approx(1.5)


def test_a_gizmo_being_dragged_is_not_moved_by_the_server(single):
    session, viewer = single
    scene = viewer.scene
    name = scene.obstacles["O1"].gizmo.name
    scene.drags.mark_drag(name, "start")
    session.set_obstacle("O1", position=(5.0, 15.0, 10.0))
    assert viewer.wait_drawn()
    assert np.allclose(scene.obstacles["O1"].gizmo.position, (8.0, 15.0, 10.0))
    scene.drags.end_drag(name, session.state().version)
    _step(session, viewer, 0.01)
    assert np.allclose(scene.obstacles["O1"].gizmo.position, (5.0, 15.0, 10.0))


def test_added_and_removed_obstacles_rebuild_the_nodes(single):
    session, viewer = single
    _click(viewer.panel.add_button)
    assert viewer.wait_drawn()
    ids = [o.id for o in session.state().obstacles]
    assert ids == ["O1", "O2"]
    assert set(viewer.scene.obstacles) == {"O1", "O2"}
    wait_until(lambda: viewer.panel.selected.value == "O2")
    assert "O2" in viewer.panel.selected.options and TARGET in viewer.panel.selected.options
    _click(viewer.panel.remove_button)
    assert viewer.wait_drawn()
    assert [o.id for o in session.state().obstacles] == ["O1"]
    assert set(viewer.scene.obstacles) == {"O1"}
    assert "O2" not in viewer.panel.selected.options
    session.add_obstacle((20.0, 5.0, 10.0), 1.0, obstacle_id="API1")  # from the API
    assert viewer.wait_drawn()
    assert set(viewer.scene.obstacles) == {"O1", "API1"}
    assert "API1" in viewer.panel.selected.options


def test_trail_grows_and_restarts_on_reset(single):
    session, viewer = single
    _step(session, viewer, 3.0)
    n = viewer.scene.trail.n_samples
    assert n >= 0.9 * 3.0 * session.scenario.sim.log_rate
    session.set_obstacle("O1", position=(9.0, 15.0, 10.0))  # an edit keeps the trail
    _step(session, viewer, 1.0)
    assert viewer.scene.trail.n_samples > n
    _click(viewer.panel.run_buttons, "Reset")
    _step(session, viewer, 0.2)
    assert viewer.scene.trail.n_samples <= 0.2 * session.scenario.sim.log_rate + 1
    # The reset restarted the edited scenario.
    assert session.state().obstacle("O1").position == (9.0, 15.0, 10.0)


# --- the panel --------------------------------------------------------------------


def test_run_buttons_and_time_scale(single):
    session, viewer = single
    panel = viewer.panel
    _click(panel.run_buttons, "Step")
    assert session.state().t == pytest.approx(0.1)
    panel.time_scale.value = 4.0
    assert session.state().time_scale == pytest.approx(4.0)
    _click(panel.run_buttons, "Play")
    assert session.state().playing
    _click(panel.run_buttons, "Pause")
    assert not session.state().playing
    _click(panel.run_buttons, "Reset")
    assert session.state().t == 0.0


def test_controller_parameters_reach_the_session(single):
    session, viewer = single
    panel = viewer.panel
    panel.controller["k1"].value = 0.5
    panel.controller["d_active"].value = 5.0
    panel.controller["completion_margin"].value = 1.0
    panel.controller["cruise_speed"].value = 1.5
    c = session.scenario.controller
    assert c.k1 == pytest.approx(0.5)
    assert c.d_active == pytest.approx(5.0)
    assert c.completion_margin == pytest.approx(math.radians(1.0))
    assert c.cruise_speed == pytest.approx(1.5)
    # A refused value names the field and changes nothing.
    panel.controller["d_active"].value = 20.0
    assert session.scenario.controller.d_active == pytest.approx(5.0)
    assert viewer.wait_drawn()
    wait_until(lambda: "d_active" in panel.status.content)
    # The slider is put back to what the session holds.
    wait_until(lambda: panel.controller["d_active"].value == pytest.approx(5.0))
    # Values set over the API show in the panel.
    session.set_controller(k2=0.25)
    assert viewer.wait_drawn()
    wait_until(lambda: panel.controller["k2"].value == pytest.approx(0.25))
    # The readouts name what is drawn.
    st = _step(session, viewer, 0.5)
    text = panel.readouts.content
    for key in ("t", "mode", "Dt", "α", "β", "e", "v", "ω", "clearance"):
        assert f"| {key}" in text
    assert f"{st.t:.2f} s" in text


def test_editor_moves_and_resizes_obstacles_and_the_target(single):
    session, viewer = single
    panel = viewer.panel
    panel.selected.value = "O1"
    panel.edit_xy.value = (7.0, 14.0)
    assert session.scenario.obstacle("O1").position[:2] == (7.0, 14.0)
    panel.edit_z.value = 8.0  # height separately
    assert session.scenario.obstacle("O1").position == (7.0, 14.0, 8.0)
    panel.edit_radius.value = 2.5
    assert session.scenario.obstacle("O1").radius == pytest.approx(2.5)
    panel.selected.value = TARGET
    assert viewer.wait_drawn()
    wait_until(lambda: tuple(panel.edit_xy.value) == (11.0, 23.0))
    panel.edit_xy.value = (12.0, 22.0)
    assert session.scenario.target == (12.0, 22.0, 10.0)
    # A target inside a sphere is refused and said so.
    panel.edit_xy.value = (7.0, 14.0)
    assert session.scenario.target == (12.0, 22.0, 10.0)
    wait_until(lambda: "target" in panel.status.content)


def _download(single, button: str) -> tuple[str, bytes]:
    """A second of flight, then the panel's download ``button`` pressed: (file name, bytes)."""
    session, viewer = single
    _step(session, viewer, 1.0)
    _click(getattr(viewer.panel, button))
    return viewer.panel.last_download


def test_download_is_the_trajectory_as_csv(single):
    session, _ = single
    name, content = _download(single, "download")
    assert name == "paper-single-left-trajectory.csv"
    lines = content.decode().splitlines()
    header = lines[0].split(",")
    for col in ("t", "x", "y", "z", "vx", "speed", "yaw_rate", "mode", "alpha", "beta", "e", "clearance"):
        assert col in header
    assert len(lines) - 1 == len(session.trajectory())
    row = dict(zip(header, lines[-1].split(","), strict=True))
    assert float(row["t"]) == pytest.approx(session.trajectory().t[-1], abs=1e-4)
    assert header[-2:] == ["vehicle", "law"] and row["vehicle"] == "vehicle" and row["law"] == "thanh2018"


def test_download_carries_the_ghost_labelled_by_its_law(single):
    session, viewer = single
    session.set_ghost("vo")
    _step(session, viewer, 1.0)
    _click(viewer.panel.download)
    _, content = viewer.panel.last_download
    rows = list(csv.DictReader(io.StringIO(content.decode())))
    n = len(session.trajectory())
    assert [(r["vehicle"], r["law"]) for r in rows] == ([("vehicle", "thanh2018")] * n
                                                       + [("ghost", "vo")] * len(session.ghost_trajectory()))
    assert float(rows[-1]["x"]) == pytest.approx(session.ghost_trajectory().raw("x")[-1], abs=1e-6)


def test_download_for_foxglove_is_the_flight_as_mcap(single):
    from mcap.reader import make_reader

    session, _ = single
    name, content = _download(single, "download_mcap")
    assert name == "paper-single-left-flight.mcap"
    summary = make_reader(io.BytesIO(content)).get_summary()
    counts = {summary.channels[c].topic: n
              for c, n in summary.statistics.channel_message_counts.items()}
    assert counts["/vehicle/pose"] == len(session.trajectory()) and counts["/scene"] == 1


def test_save_and_picker(single, scenario_dir):
    session, viewer = single
    panel = viewer.panel
    session.set_obstacle("O1", position=(7.0, 15.0, 10.0))
    panel.save_name.value = "edited-one"
    _click(panel.save_button)
    saved = json.loads((scenario_dir / "edited-one.json").read_text())
    assert saved["obstacles"][0]["position"] == [7.0, 15.0, 10.0]
    assert load_scenario("edited-one", scenario_dir).obstacles[0].position == (7.0, 15.0, 10.0)
    # A file written by someone else (the API) shows up in the picker.
    other = load_scenario("paper-single-right", scenario_dir)
    from dataclasses import replace

    save_scenario(replace(other, name="from-api"), scenario_dir)
    panel.request_scan()
    assert viewer.wait_drawn()
    wait_until(lambda: {"from-api", "edited-one"} <= set(panel.scenario_names))
    # The picker shows each file's title beside its name.
    label = panel.label_of("from-api")
    assert label.startswith(f"from-api · {other.title[:20]}") and label in panel.picker.options
    # Picking one loads it.
    panel.picker.value = panel.label_of("paper-multi-18-24")
    assert session.scenario.name == "paper-multi-18-24"
    assert viewer.wait_drawn()
    assert set(viewer.scene.obstacles) == {"O1", "O2", "O3"}
    # A bad name is refused with words.
    panel.save_name.value = "../escape"
    _click(panel.save_button)
    wait_until(lambda: "name" in panel.status.content)
    assert not (scenario_dir.parent / "escape.json").exists()


def test_plots_update_with_the_trajectory(multi):
    session, viewer = multi
    _step(session, viewer, 6.0)
    panel = viewer.panel
    wait_until(lambda: len(panel.plot_speed.data[0]) > 10)
    t, v, _ = panel.plot_speed.data
    assert t[-1] == pytest.approx(session.trajectory().t[-1])
    assert len(panel.plot_distance.data) == 1 + 3 + 2  # t, Dt per obstacle, D_active, D_detect
    assert len(panel.plot_distance.series) == len(panel.plot_distance.data)
    assert len(panel.plot_angles.data) == 4
    for data in (panel.plot_speed.data, panel.plot_rate.data, panel.plot_angles.data):
        assert all(np.isfinite(a).all() for a in data)


def test_a_scenario_without_obstacles(scenario_dir):
    from dataclasses import replace

    session = LiveSession(replace(load_scenario("paper-single-left", scenario_dir), obstacles=()))
    viewer = Viewer(session, port=free_port(), scenario_dir=scenario_dir)
    viewer.start()
    try:
        _step(session, viewer, 2.0)
        assert viewer.scene.obstacles == {}
        assert not viewer.scene.tangents.visible and not viewer.scene.tracked_tangent.visible
        assert viewer.panel.selected.options == (NOTHING, TARGET)
        plot = viewer.panel.plot_distance
        assert len(plot.series) == len(plot.data) == 3  # t, D_active, D_detect
        _click(viewer.panel.remove_button)  # nothing to remove: said, not crashed
        assert viewer.wait_drawn()
        wait_until(lambda: "select an obstacle to remove" in viewer.panel.status.content)
    finally:
        viewer.stop()
        session.stop()


def test_reload_file_drops_the_edits(single):
    session, viewer = single
    session.set_obstacle("O1", position=(6.0, 12.0, 10.0))
    assert session.scenario.obstacle("O1").position == (6.0, 12.0, 10.0)
    _click(viewer.panel.reload_button)
    assert session.scenario.obstacle("O1").position == (8.0, 15.0, 10.0)
    assert session.state().t == 0.0


def test_save_rounds_to_millimetres_and_tells_the_count(single, scenario_dir):
    session, viewer = single
    panel = viewer.panel
    assert viewer.wait_drawn()
    title = session.scenario.title
    session.set_obstacle("O1", position=(7.123456789, 15.000049, 10.0), radius=1.23456)
    session.add_obstacle((14.98765432, 20.0000001, 10.0), 1.0)
    panel.save_name.value = "four-things"
    _click(panel.save_button)
    saved = json.loads((scenario_dir / "four-things.json").read_text())
    assert saved["obstacles"][0]["position"] == [7.123, 15.0, 10.0]
    assert saved["obstacles"][0]["radius"] == 1.235
    assert saved["obstacles"][1]["position"] == [14.988, 20.0, 10.0]
    # the shipped title counted one obstacle: the saved file says it has two
    assert saved["title"] == f"{title} (edited: 2 obstacles)"
    # a title the user typed is saved as typed
    panel.title.value = "two obstacles"
    panel.save_name.value = "two-things"
    _click(panel.save_button)
    assert json.loads((scenario_dir / "two-things.json").read_text())["title"] == "two obstacles"


def test_real_shapes_and_the_sections_in_use_are_drawn(scenario_dir):
    session, viewer = _viewer(scenario_dir, "city-block")
    try:
        st = _step(session, viewer, 3.0)
        scene = viewer.scene
        for ob in st.obstacles:
            body = scene.obstacles[ob.id].body
            assert len(body.vertices) >= 8 and body.opacity is not None and body.opacity < 1.0
            assert not scene.obstacles[ob.id].boundary.visible
        circles = [c for ob in st.obstacles for c in ob.sections]
        assert circles and scene.sections.visible
        drawn = np.asarray(scene.sections.points)
        assert len(drawn) == 48 * len(circles)
        assert np.allclose(drawn[:, :, 2], st.position[2])  # in the vehicle's plane
        # the circle of each section: every drawn point at its radius from its centre
        x, y, r = circles[0]
        first = drawn[:48, 0, :2]
        assert np.allclose(np.hypot(first[:, 0] - x, first[:, 1] - y), r, atol=1e-4)
        # raising the vehicle's plane above the block: its sections go
        block = session.scenario.obstacle("block")
        session.set_obstacle("block", position=(block.position[0], block.position[1], -10.0))
        assert viewer.wait_drawn()
        st = session.state()
        assert not [ob for ob in st.obstacles if ob.id == "block"][0].sections
    finally:
        viewer.stop()
        session.stop()


# --- the law picker and the ghost ---------------------------------------------------


def test_the_law_picker_sets_the_law_and_follows_the_session(single):
    session, viewer = single
    panel = viewer.panel
    assert panel.law.value == "thanh2018" and panel.ghost.value == NO_GHOST
    panel.law.value = "apf"
    assert session.scenario.controller.law == "apf"
    st = _step(session, viewer, 0.1)
    assert "law **apf**" in panel.readouts.content
    session.set_controller(law="vo")  # from elsewhere (the API): the picker follows
    assert viewer.wait_drawn()
    assert panel.law.value == "vo"
    assert st.ghost is None and not viewer.scene.ghost.visible and not viewer.scene.vehicle_law.visible


def test_the_ghost_picker_flies_a_ghost_drawn_translucent_with_its_own_trail(single):
    session, viewer = single
    panel, scene = viewer.panel, viewer.scene
    panel.ghost.value = "vo"
    assert session.ghost_law == "vo"
    st = _step(session, viewer, 12.0)
    g = st.ghost
    assert g is not None
    assert scene.ghost.visible and np.allclose(scene.ghost.position, g.position)
    assert np.allclose(scene.ghost.wxyz, g.quat_wxyz)
    assert 0.0 < scene.ghost.opacity < 1.0 and tuple(scene.ghost.color) == GHOST_COLOR
    assert scene.ghost_label.text.startswith("ghost · vo")
    assert scene.vehicle_law.visible and scene.vehicle_law.text.startswith("thanh2018")
    # its own trail, as long as its log, in its colour, apart from the vehicle's
    assert scene.ghost_trail.n_samples == len(session.ghost_trajectory()) > 100
    assert scene.trail.n_samples == len(session.trajectory())
    gap = np.linalg.norm(np.subtract(g.position, st.position))
    assert gap > 0.5  # the paths have diverged
    # readouts: one column a vehicle, each headed by its law
    text = panel.readouts.content
    assert "| vehicle · thanh2018 | ghost · vo (translucent) |" in text
    # plots: the ghost's speed and heading rate beside the vehicle's, named by law
    labels = [s["label"] for s in panel.plot_speed.series]
    assert labels[1] == "v · thanh2018" and labels[-1] == "ghost · vo"
    assert len(panel.plot_speed.data) == len(panel.plot_speed.series) == 4
    assert [s["label"] for s in panel.plot_rate.series][-1] == "ghost · vo"
    ghost_speed = np.asarray(panel.plot_speed.data[3])
    assert np.isfinite(ghost_speed).all() and abs(ghost_speed[-1] - g.speed) < 0.05


def test_the_ghost_follows_the_timeline(single):
    session, viewer = single
    viewer.panel.ghost.value = "apf"
    _step(session, viewer, 8.0)
    traj = session.ghost_trajectory()
    st = session.scrub(3.0)
    assert viewer.wait_drawn()
    k = int(np.argmin(np.abs(traj.t - 3.0)))
    assert np.allclose(viewer.scene.ghost.position, (traj.raw("x")[k], traj.raw("y")[k], traj.raw("z")[k]))
    assert np.allclose(viewer.scene.ghost.position, st.ghost.position)
    # the plots stop at the scrubbed time, for both vehicles
    t_plot = np.asarray(viewer.panel.plot_speed.data[0])
    assert t_plot[-1] == pytest.approx(3.0, abs=0.03)
    session.reset()
    assert viewer.wait_drawn()
    st = session.state()
    assert np.allclose(viewer.scene.ghost.position, st.position)
    assert viewer.scene.ghost_trail.n_samples <= 1


def test_removing_the_ghost_hides_it_and_its_trail(single):
    session, viewer = single
    viewer.panel.ghost.value = "vo"
    _step(session, viewer, 3.0)
    assert viewer.scene.ghost_trail.n_samples > 10
    viewer.panel.ghost.value = NO_GHOST
    assert session.ghost_law is None
    _step(session, viewer, 0.5)
    scene = viewer.scene
    assert not scene.ghost.visible and scene.ghost_trail.n_samples == 0 and not scene.vehicle_law.visible
    assert "ghost" not in viewer.panel.readouts.content
    assert len(viewer.panel.plot_speed.series) == 3


def test_the_end_of_the_flight_names_both_vehicles(single):
    session, viewer = single
    viewer.panel.ghost.value = "vo"  # vo arrives first, at about 15 s; the paper's law at about 20 s
    session.set_time_scale(10.0)
    session.play()
    for _ in range(400):
        if not session.tick(0.25):
            break
    session.pause()  # publishes the state the ticks reached (the sim thread would)
    assert viewer.wait_drawn()
    st = session.state()
    assert st.ended and not st.playing
    assert "**The flight has ended**, both vehicles" in viewer.panel.readouts.content
    message = viewer.ended_messages[-1]
    assert message.startswith("The flight has ended: the vehicle (thanh2018) arrived at T at t = ")
    assert f"the ghost (vo) arrived at T at t = {st.ghost.end_t:.2f} s" in message
