"""The live session's timeline, flights that end, undo and redo, replays."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS, put_just_ahead

from quadavoid_app.core import simulate
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import FRAME_RATE, LiveSession


@pytest.fixture
def session():
    s = LiveSession(load_scenario(str(SCENARIOS / "paper-single-left.json")))
    yield s
    s.stop()


def _play_out(s: LiveSession, wall_limit: int = 400) -> None:
    """Play at 10x with the session's own tick until it pauses by itself."""
    s.set_time_scale(10.0)
    s.play()
    for _ in range(wall_limit):
        if not s.tick(0.25):
            break


def test_the_flight_pauses_at_arrival_and_play_flies_again(session):
    _play_out(session)
    st = session.state()
    assert not st.playing and st.outcome == "arrived"
    assert 10.0 < st.t < 25.0  # paused at the outcome, not flying on
    assert session.tick(0.25) is False and session.state().t == st.t
    # the trajectory (and so the plots' time axis) ends with the flight
    assert session.trajectory().t[-1] == pytest.approx(st.t, abs=0.03)
    again = session.play()
    assert again.playing and again.t == 0.0 and again.outcome is None and again.epoch == st.epoch + 1


def test_the_flight_pauses_at_a_collision(session):
    session.step(100)
    put_just_ahead(session, "O1")  # too close to stop
    st = session.play()
    session.tick(0.25)
    st = session.state()
    assert st.outcome == "collided" and not st.playing


def test_scrub_shows_the_past_and_play_resumes_from_the_present(session):
    session.step(500)  # 5 s
    traj = session.trajectory()
    st = session.scrub(2.0)
    assert st.cursor == pytest.approx(2.0) and st.t == pytest.approx(2.0) and st.live_t == pytest.approx(5.0)
    k = int(np.argmin(np.abs(traj.t - 2.0)))
    assert np.allclose(st.position, (traj.raw("x")[k], traj.raw("y")[k], traj.raw("z")[k]), atol=1e-9)
    assert all(e.t <= 2.0 for e in st.events)
    assert session.trajectory(until=st.t).t[-1] == pytest.approx(2.0)
    st = session.play()
    assert st.cursor is None and st.t == pytest.approx(5.0)
    # scrubbing to or past the present is the present
    session.pause()
    assert session.scrub(99.0).cursor is None


def test_branch_flies_on_from_the_scrubbed_state_exactly(session):
    session.step(800)  # 8 s: into the avoidance
    reference = session.trajectory()
    session.scrub(3.0)
    st = session.branch()
    assert st.cursor is None and st.t == pytest.approx(3.0) and st.live_t == pytest.approx(3.0)
    assert 2.9 < session.trajectory().t[-1] < 3.0
    assert all(e.t <= 3.0 for e in st.events)
    session.step(500)  # to 8 s again: the same deterministic flight
    again = session.trajectory()
    assert len(again) == len(reference)
    assert np.allclose(again.samples, reference.samples, equal_nan=True, atol=1e-9)
    assert [e.type for e in session.state().events] == [e.type for e in st.events] + \
        [e.type for e in session.state().events[len(st.events):]]


def test_branch_needs_a_scrubbed_time(session):
    session.step(10)
    with pytest.raises(InvalidInput, match="scrub"):
        session.branch()


def test_history_is_bounded(tmp_path):
    s = LiveSession(load_scenario(str(SCENARIOS / "paper-single-left.json")), history=2.0)
    s.step(500)  # 5 s of flight, 2 s kept
    assert len(s._timeline) <= 2.0 * FRAME_RATE
    st = s.state()
    assert 2.9 <= st.history_start <= 3.2
    assert len(s.trajectory()) <= 2.0 * s.scenario.sim.log_rate
    assert s.scrub(0.0).t == pytest.approx(st.history_start)  # earlier than kept: the earliest frame


def test_undo_and_redo_every_edit(session):
    o1 = session.scenario.obstacle("O1").position
    session.set_obstacle("O1", position=(1.0, 5.0, 10.0))
    session.set_target((30.0, 30.0, 10.0))
    session.set_title("moved about")
    assert session.state().title == "moved about" and session.state().can_undo
    session.undo()
    assert session.state().title != "moved about"
    session.undo()
    assert session.scenario.target != (30.0, 30.0, 10.0)
    session.undo()
    assert session.scenario.obstacle("O1").position == o1
    assert not session.state().can_undo
    with pytest.raises(InvalidInput, match="nothing to undo"):
        session.undo()
    session.redo()
    assert session.scenario.obstacle("O1").position == (1.0, 5.0, 10.0)
    assert session.state().can_redo
    session.set_obstacle("O1", radius=1.5)  # a new edit drops what could be redone
    assert not session.state().can_redo


def test_a_drag_is_one_undo_step(session):
    o1 = session.scenario.obstacle("O1").position
    for k in range(10):
        session.set_obstacle("O1", position=(o1[0] + 0.1 * k, o1[1], o1[2]), group="drag:1")
    session.undo()
    assert session.scenario.obstacle("O1").position == o1


def test_readouts_agree_with_the_scene_after_an_edit_while_paused(session):
    session.step(600)  # avoiding O1
    st = session.state()
    assert st.focus == "O1" and st.mode == "avoid"
    x, y, z = st.position
    o1 = np.array(session.scenario.obstacle("O1").position)
    away = o1 + 2.0 * (o1 - (x, y, z)) / np.linalg.norm(o1 - (x, y, z))
    st = session.set_obstacle("O1", position=tuple(away))
    assert st.distance == pytest.approx(st.obstacle("O1").distance)
    assert st.alpha == pytest.approx(st.obstacle("O1").alpha)
    assert abs(st.beta) == pytest.approx(st.obstacle("O1").beta)


def test_a_replay_is_the_stored_flight_and_read_only():
    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    result = simulate(sc)
    s = LiveSession(sc)
    st = s.replay(sc, "abc123")
    assert st.read_only and st.replay == "abc123" and st.cursor == 0.0 and st.t == 0.0
    assert st.live_t == pytest.approx(result.end_time, abs=0.011)
    final = s.scrub(st.live_t)
    assert final.outcome == result.outcome.value
    assert final.min_clearance == pytest.approx(result.min_clearance, abs=1e-6)
    for edit in (lambda: s.set_target((20.0, 20.0, 10.0)), lambda: s.step(1), s.undo, s.branch):
        with pytest.raises(InvalidInput, match="read-only"):
            edit()
    s.reset()
    s.set_time_scale(10.0)
    s.play()
    s.tick(0.25)
    assert s.state().cursor == pytest.approx(2.5)
    while s.tick(0.25):
        pass
    st = s.state()
    assert not st.playing and st.cursor is None and st.t == pytest.approx(result.end_time, abs=0.011)
    loaded = s.load(sc)  # a load ends the replay
    assert not loaded.read_only and loaded.t == 0.0
