"""What keeps the viewer's frames cheap while many obstacles are added and moved (server side,
through viser's handles): only the nodes of an obstacle that came or went are built or removed, a
far obstacle left alone still follows every change of its own, and each frame is sent at once."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import free_port

from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession
from quadavoid_app.viewer import STATE_COLORS, Viewer


@pytest.fixture
def viewed(scenario_dir):
    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    viewer = Viewer(session, port=free_port(), scenario_dir=scenario_dir)
    viewer.start()
    yield session, viewer
    viewer.stop()
    session.stop()


def test_adding_and_removing_obstacles_keeps_the_nodes_of_the_others(viewed):
    session, viewer = viewed
    o1 = viewer.scene.obstacles["O1"]
    for k in range(3):
        session.add_obstacle((40.0 + 4 * k, -20.0, 10.0), 1.0, obstacle_id=f"W{k}")
        assert viewer.wait_drawn()
    nodes = viewer.scene.obstacles
    assert list(nodes) == ["O1", "W0", "W1", "W2"]
    assert nodes["O1"] is o1
    w1 = nodes["W1"]
    session.remove_obstacle("W0")
    assert viewer.wait_drawn()
    assert list(viewer.scene.obstacles) == ["O1", "W1", "W2"]
    assert viewer.scene.obstacles["O1"] is o1 and viewer.scene.obstacles["W1"] is w1
    session.add_obstacle((40.0, -20.0, 10.0), 1.0, obstacle_id="W0")  # the same id again: new nodes
    assert viewer.wait_drawn()
    assert viewer.scene.obstacles["W0"].gizmo.position == pytest.approx((40.0, -20.0, 10.0))


def test_a_far_obstacle_left_alone_still_follows_its_own_changes(viewed):
    session, viewer = viewed
    session.add_obstacle((40.0, -20.0, 10.0), 1.0, obstacle_id="W0")
    for _ in range(3):  # frames in which nothing of W0 changes
        session.step(5)
        assert viewer.wait_drawn()
    w0 = viewer.scene.obstacles["W0"]
    assert w0.drawn_key is not None  # drawn once, then left as it is
    session.set_obstacle("W0", position=(41.0, -18.0, 10.0), radius=2.0)
    assert viewer.wait_drawn()
    assert np.allclose(w0.gizmo.position, (41.0, -18.0, 10.0))
    assert w0.body.radius == pytest.approx(2.0)
    assert w0.boundary.radius == pytest.approx(session.state().obstacle("W0").boundary_radius)
    assert tuple(w0.boundary.color) == STATE_COLORS["unseen"] and w0.label.text == "W0"
    # brought close, it is detected: its colour, label and cone follow at once
    x, y, z = session.state().position
    session.set_obstacle("W0", position=(x + 1.0, y + 3.0, z))
    session.step(1)
    assert viewer.wait_drawn()
    ob = session.state().obstacle("W0")
    assert ob.state != "unseen"
    assert tuple(w0.boundary.color) == STATE_COLORS[ob.state] and w0.label.text == f"W0 {ob.state}"


def test_each_frame_is_flushed_to_the_browsers(viewed, monkeypatch):
    session, viewer = viewed
    assert viewer.server is not None
    flushes = []
    monkeypatch.setattr(viewer.server, "flush", lambda: flushes.append(1))
    frames = viewer.frames
    session.step(5)
    assert viewer.wait_drawn()
    drawn = viewer.frames - frames
    # a frame begun before the patch may have used the real flush
    assert drawn >= 2 and len(flushes) >= drawn - 1


def test_a_frame_that_changes_nothing_sends_no_section_circles_again(viewed, monkeypatch):
    # the section circles of every obstacle went out again at every frame (a thousand segments
    # with the load benchmark's obstacles): now only when a circle or the plane moved
    import quadavoid_app.viewer.obstacles as drawn

    session, viewer = viewed
    session.add_obstacle((40.0, -20.0, 10.0), 1.0, obstacle_id="W0")
    assert viewer.wait_drawn()
    built: list[int] = []
    real = drawn.section_segments
    monkeypatch.setattr(drawn, "section_segments", lambda *a, **k: built.append(1) or real(*a, **k))
    state = session.state()
    assert len(state.obstacles) == 2 and all(ob.sections for ob in state.obstacles)
    shown = viewer.scene.sections.points.copy()
    frames = viewer.frames
    assert viewer.wait_drawn()  # frames of the same state
    assert viewer.frames >= frames + 2 and built == []
    assert np.array_equal(viewer.scene.sections.points, shown)
    session.set_obstacle("W0", position=(40.0, -25.0, 10.0))
    assert viewer.wait_drawn()
    assert len(built) >= 2  # every obstacle's circles, drawn again
    x, y, r = session.state().obstacle("W0").sections[0]
    assert any(np.allclose(seg[0], (x + r, y, state.position[2]), atol=1e-4)
               for seg in viewer.scene.sections.points)


def test_hidden_labels_stay_hidden_on_an_obstacle_added_later(viewed):
    session, viewer = viewed
    viewer.panel.layers["labels"].value = False
    assert viewer.wait_drawn()
    assert not viewer.scene.obstacles["O1"].label.visible
    session.add_obstacle((40.0, -20.0, 10.0), 1.0, obstacle_id="W0")
    assert viewer.wait_drawn()
    assert not viewer.scene.obstacles["W0"].label.visible
    viewer.panel.layers["labels"].value = True
    assert viewer.wait_drawn()
    assert viewer.scene.obstacles["W0"].label.visible and viewer.scene.obstacles["O1"].label.visible
