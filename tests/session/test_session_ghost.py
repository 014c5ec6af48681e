"""The live session's ghost: a second vehicle flying another law through the same scene."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import SCENARIOS

from quadavoid_app.core import simulate
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession


def _scenario(name: str = "paper-single-left"):
    return load_scenario(str(SCENARIOS / f"{name}.json"))


@pytest.fixture
def session():
    s = LiveSession(_scenario())
    yield s
    s.stop()


def _with_law(sc, law):
    return replace(sc, controller=replace(sc.controller, law=law))


def _play_out(s: LiveSession, wall_limit: int = 400) -> int:
    """Play at 10x with the session's own tick until it pauses by itself; returns the ticks."""
    s.set_time_scale(10.0)
    s.play()
    for n in range(wall_limit):
        if not s.tick(0.25):
            return n
    raise AssertionError("the flight did not end")


def _gap(a, b) -> float:
    return float(np.linalg.norm(np.subtract(a, b)))


def test_no_ghost_by_default_and_a_ghost_starts_with_the_vehicle(session):
    st = session.state()
    assert st.ghost is None and st.law == "thanh2018" and session.ghost_law is None
    assert session.ghost_trajectory().samples.shape[0] == 0
    session.step(200)
    st = session.set_ghost("vo")  # both start afresh from the start, paused
    assert st.t == 0.0 and not st.playing and st.ghost is not None and st.ghost.law == "vo"
    assert st.ghost.position == st.position and st.ghost.outcome is None
    assert st.to_dict()["ghost"]["law"] == "vo"


def test_the_ghost_flies_exactly_the_headless_run_of_its_law(session):
    sc = session.scenario
    session.set_ghost("apf")
    _play_out(session)
    st = session.state()
    alone = simulate(_with_law(sc, "apf"))
    own = simulate(sc)
    g = st.ghost
    assert g is not None and g.outcome == alone.outcome.value == "arrived"
    assert g.end_t == pytest.approx(alone.end_time, abs=1e-9)
    assert g.min_clearance == pytest.approx(alone.min_clearance, abs=1e-12)
    assert [(e.t, e.type) for e in g.events] == [(e.t, e.type) for e in alone.events]
    # the vehicle beside it flies its own law, untouched by the ghost
    assert st.outcome == own.outcome.value and st.min_clearance == pytest.approx(own.min_clearance, abs=1e-12)
    traj = session.ghost_trajectory()
    assert np.allclose(traj.raw("x"), alone.trajectory.raw("x")[:len(traj)], atol=1e-9)
    # the two paths diverge: APF keeps more than a metre from O1, the paper's law skims it
    mine = session.trajectory()
    n = min(len(traj), len(mine))
    gaps = np.hypot(traj.raw("x")[:n] - mine.raw("x")[:n], traj.raw("y")[:n] - mine.raw("y")[:n])
    assert gaps[0] == 0.0 and gaps.max() > 1.0


def test_the_flight_ends_when_both_vehicles_are_done(session):
    # vo arrives at about 15 s, the paper's law at about 20 s: the flight plays on between
    session.set_ghost("vo")
    session.set_time_scale(10.0)
    session.play()
    seen_ghost_done_while_playing = False
    for _ in range(400):
        moved = session.tick(0.25)
        st = session.state()
        if st.ghost.outcome is not None and st.outcome is None:
            seen_ghost_done_while_playing = st.playing and not st.ended
            frozen = st.ghost.position
        if not moved:
            break
    st = session.state()
    assert seen_ghost_done_while_playing
    assert st.ended and not st.playing and st.outcome == "arrived" and st.ghost.outcome == "arrived"
    assert st.ghost.end_t < st.t  # the ghost ended first and stopped where it ended
    assert st.ghost.position == frozen
    assert session.ghost_trajectory().t[-1] == pytest.approx(st.ghost.end_t, abs=0.03)
    assert session.trajectory().t[-1] == pytest.approx(st.t, abs=0.03)
    # Play flies both again from the start
    again = session.play()
    assert again.t == 0.0 and again.ghost is not None and again.ghost.outcome is None
    assert again.ghost.position == again.position


def test_scrub_shows_the_ghost_at_the_scrubbed_time_and_branch_flies_both_on(session):
    session.set_ghost("apf")
    session.step(800)  # 8 s
    ref_ghost = session.ghost_trajectory()
    ref_vehicle = session.trajectory()
    st = session.scrub(3.0)
    k = int(np.argmin(np.abs(ref_ghost.t - 3.0)))
    assert st.t == pytest.approx(3.0)
    assert np.allclose(st.ghost.position, (ref_ghost.raw("x")[k], ref_ghost.raw("y")[k],
                                           ref_ghost.raw("z")[k]), atol=1e-9)
    assert all(e.t <= 3.0 for e in st.ghost.events)
    assert session.ghost_trajectory(until=st.t).t[-1] == pytest.approx(3.0)
    st = session.branch()
    assert st.t == pytest.approx(3.0) and st.ghost is not None
    assert 2.9 < session.ghost_trajectory().t[-1] < 3.0
    session.step(500)  # to 8 s again: both the same deterministic flights
    assert np.allclose(session.ghost_trajectory().samples, ref_ghost.samples, equal_nan=True, atol=1e-9)
    assert np.allclose(session.trajectory().samples, ref_vehicle.samples, equal_nan=True, atol=1e-9)


def test_edits_reach_both_and_reset_restarts_both(session):
    session.set_ghost("vo")
    session.step(300)
    session.set_target((12.0, 22.0, 10.0))
    session.set_controller(k1=0.35)
    st = session.step(1)
    assert st.target == (12.0, 22.0, 10.0)
    assert session.scenario.controller.law == "thanh2018"  # the ghost's law is not the scenario's
    # changing the vehicle's law leaves the ghost's
    st = session.set_controller(law="thanh2018-relative")
    assert st.law == "thanh2018-relative" and st.ghost.law == "vo"
    assert session.scenario.controller.law == "thanh2018-relative"
    st = session.reset()
    assert st.t == 0.0 and st.ghost is not None and st.ghost.position == st.position
    assert len(session.ghost_trajectory()) == 0
    # the ghost keeps flying the edited scene: it arrives on the moved target
    _play_out(session)
    st = session.state()
    assert st.ghost.outcome == "arrived"
    assert _gap(st.ghost.position[:2], (12.0, 22.0)) < 0.5


def test_a_ghost_stays_over_a_load_and_goes_when_removed(session):
    session.set_ghost("apf")
    st = session.load(_scenario("paper-multi-18-24"))
    assert st.ghost is not None and st.ghost.law == "apf" and st.ghost.position == st.position
    st = session.set_ghost(None)
    assert st.ghost is None and session.ghost_law is None
    assert st.to_dict()["ghost"] is None
    session.step(100)
    assert len(session.ghost_trajectory()) == 0


@pytest.mark.parametrize("bad", ["rrt", "", "APF", 3])
def test_an_unknown_ghost_law_names_the_field_and_changes_nothing(session, bad):
    session.set_ghost("vo")
    session.step(100)
    with pytest.raises(InvalidInput) as exc:
        session.set_ghost(bad)
    assert exc.value.field == "ghost.law" and "thanh2018" in exc.value.message
    st = session.state()
    assert st.ghost.law == "vo" and st.t == pytest.approx(1.0)


def test_a_replay_flies_the_ghost_beside_the_stored_run(session):
    sc = session.scenario
    session.set_ghost("vo")
    st = session.replay(sc, "abc123")
    assert st.read_only and st.ghost is not None and st.ghost.position == st.position
    assert session.ghost_trajectory().t[-1] > 10.0  # flown to its end at once
    st = session.set_ghost("apf")  # the replay is flown again with the new ghost
    assert st.replay == "abc123" and st.ghost.law == "apf"
    assert session.state().ghost.law == "apf"
