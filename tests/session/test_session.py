"""The live session: commands, edits seen within one control period, the real-time loop."""

from __future__ import annotations

import threading
import time

import pytest
from conftest import SCENARIOS, put_just_ahead

from quadavoid_app.errors import InvalidInput, NotFound
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession


@pytest.fixture
def session():
    s = LiveSession(load_scenario(str(SCENARIOS / "paper-single-left.json")))
    yield s
    s.stop()


def test_step_advances_one_control_period(session):
    st = session.step()
    assert st.t == pytest.approx(0.01)
    st = session.step(99)
    assert st.t == pytest.approx(1.0)
    assert st.mode == "cruise" and not st.playing


def test_edit_is_seen_within_one_control_period(session):
    session.step(300)  # 3 s: not yet detected
    assert session.state().obstacles[0].state == "unseen"
    x, y, _ = session.state().position
    session.set_obstacle("O1", position=(x + 4.0 * 0.41, y + 4.0 * 0.91, 10.0))  # 4 m ahead
    st = session.step(1)
    ob = st.obstacle("O1")
    assert ob.distance == pytest.approx(4.0, abs=0.05)
    assert ob.state in ("tracked", "threat")
    assert st.mode == "avoid"
    assert [e.type for e in st.events][-2:] == ["detect", "activate"]


def test_paused_edit_shows_at_once(session):
    st = session.state()
    assert st.obstacle("O1").distance == pytest.approx(15.65, abs=0.01)  # observed at load
    x, y, z = st.position
    st = session.set_obstacle("O1", position=(x + 3.0, y, z))  # beside the paused vehicle
    assert st.obstacle("O1").distance == pytest.approx(3.0)
    assert not st.obstacle("O1").colliding
    assert st.t == 0.0


def test_states_are_ordered_and_resets_counted(session):
    a = session.state()
    session.step(3)
    b = session.state()
    assert b.seq > a.seq and b.epoch == a.epoch
    c = session.reset()
    assert c.epoch == a.epoch + 1 and c.seq > b.seq


def test_trajectory_since_and_distances_follow_their_obstacle(session):
    session.add_obstacle((30.0, 2.0, 10.0), 1.0, obstacle_id="far")
    session.step(100)
    traj = session.trajectory()
    assert len(traj) == 50 and traj.obstacle_ids == ("O1", "far")
    assert len(session.trajectory(since=0.5)) == 25
    far = traj.distances[:, 1].copy()
    session.remove_obstacle("O1")
    traj2 = session.trajectory()
    assert traj2.obstacle_ids == ("far",)
    assert traj2.distances[:, 0] == pytest.approx(far)


def test_reset_restarts_the_edited_scenario(session):
    session.set_target((12.0, 22.0, 10.0))
    session.add_obstacle((20.0, 5.0, 10.0), 1.0)
    session.step(200)
    st = session.reset()
    assert st.t == 0.0 and st.events == ()
    assert st.target == (12.0, 22.0, 10.0)
    assert [o.id for o in st.obstacles] == ["O1", "O2"]
    assert session.scenario.target == (12.0, 22.0, 10.0)


def test_bad_edits_are_refused_and_change_nothing(session):
    before = session.state()
    with pytest.raises(InvalidInput) as info:
        session.set_obstacle("O1", radius=-1.0)
    assert "radius" in info.value.field
    with pytest.raises(NotFound):
        session.set_obstacle("nope", position=(0, 0, 10))
    with pytest.raises(InvalidInput):
        session.set_target((8.0, 15.0, 10.0))  # inside O1's sphere
    with pytest.raises(InvalidInput):
        session.set_time_scale(50.0)
    with pytest.raises(InvalidInput):
        session.add_obstacle((30.0, 30.0, 10.0), 1.0, obstacle_id="O1")
    with pytest.raises(InvalidInput):
        session.set_controller(d_active=20.0)
    after = session.state()
    def shape(st):
        return [(o.id, o.position, o.radius) for o in st.obstacles]
    assert shape(after) == shape(before) and after.target == before.target
    assert after.version == before.version


def test_obstacle_the_vehicle_cannot_stop_for_is_a_collision_and_the_numbers_stay_finite(session):
    session.step(500)
    x, y, z = session.state().position
    put_just_ahead(session, "O1")
    st = session.step(20)
    assert st.obstacle("O1").colliding
    assert "collision" in [e.type for e in st.events]
    assert st.outcome == "collided"
    st = session.step(50)  # flies on, nothing breaks
    assert all(v == v for v in st.position)
    session.set_obstacle("O1", position=(x + 30, y + 30, z))
    st = session.step(50)
    assert not st.obstacle("O1").colliding


def test_real_time_loop_runs_at_the_time_scale_and_publishes(session):
    states = []
    unsubscribe = session.subscribe(states.append)
    session.set_time_scale(2.0)
    session.start()
    session.play()
    time.sleep(1.0)
    session.pause()
    t = session.state().t
    unsubscribe()
    assert 1.2 <= t <= 2.3  # about 2 simulated seconds in 1 wall second
    assert len(states) >= 25
    assert len(session.trajectory()) == pytest.approx(t * 50, abs=3)


def test_commands_from_many_threads_keep_the_session_consistent(session):
    session.start()
    session.play()
    errors = []

    def worker(k):
        try:
            for n in range(30):
                session.set_obstacle("O1", position=(8.0 + 0.01 * n, 15.0, 10.0))
                session.state()
                if n % 10 == 0:
                    session.set_target((11.0, 23.0 + 0.1 * k, 10.0))
                time.sleep(0.002)  # let the simulation thread interleave
        except Exception as exc:  # pragma: no cover - the assertion below reports it
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(6)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    time.sleep(0.1)
    session.pause()
    assert not errors
    st = session.state()
    assert st.obstacle("O1").position == (8.29, 15.0, 10.0)
    assert st.t > 0


def test_history_is_bounded():
    s = LiveSession(load_scenario(str(SCENARIOS / "paper-single-left.json")), history=2.0)
    s.step(700)  # 7 s
    traj = s.trajectory()
    assert 75 <= len(traj) <= 100  # at most 2 s at 50 Hz, oldest dropped a quarter at a time
    assert traj.t[-1] == pytest.approx(6.98)
    assert abs(traj.t[1] - traj.t[0] - 0.02) < 1e-9


def test_readouts_are_undefined_until_an_obstacle_is_in_focus(session):
    st = session.state()
    assert st.focus is None and st.alpha != st.alpha and st.e != st.e  # NaN, shown as "-"


def test_moving_the_target_after_arrival_starts_a_new_flight(session):
    session.set_time_scale(10.0)
    for _ in range(30):
        if session.step(100).outcome == "arrived":
            break
    assert session.state().outcome == "arrived"
    session.set_target((20.0, 5.0, 10.0))
    st = session.step(50)
    assert st.outcome is None and st.mode in ("cruise", "approach")
    for _ in range(40):
        if session.step(100).outcome == "arrived":
            break
    assert session.state().outcome == "arrived"
    assert [e.type for e in session.state().events].count("arrive") == 2


def test_a_dragged_moving_obstacle_is_dropped_where_it_is_and_moves_on():
    from quadavoid_app.scenario_io import scenario_from_dict
    sc = scenario_from_dict({"name": "m", "start": {"position": [0, 0, 10]},
                             "target": {"position": [40, 0, 10]},
                             "obstacles": [{"id": "O1", "position": [10, 30, 10], "radius": 1.0,
                                            "velocity": [0.5, 0.0, 0.0]}]})
    s = LiveSession(sc)
    try:
        st = s.step(200)  # 2 s
        assert st.obstacle("O1").position[0] == pytest.approx(11.0)
        s.set_obstacle("O1", position=(20.0, 25.0, 10.0))
        assert s.state().obstacle("O1").position == pytest.approx((20.0, 25.0, 10.0))
        st = s.step(100)  # 1 s on: moving on at 0.5 m/s from the drop
        assert st.obstacle("O1").position == pytest.approx((20.5, 25.0, 10.0), abs=1e-9)
        assert s.scenario.obstacle("O1").velocity == (0.5, 0.0, 0.0)
    finally:
        s.stop()


def test_a_loop_woken_late_still_publishes_at_the_publish_rate(session, monkeypatch):
    # the loop's clock and waits, faked: each wait of the loop comes back 12 ms later (a busy
    # machine) instead of 4. Publishing 1/60 s after each late publish gave 42 states a second.
    import quadavoid_app.session.runner as runner_module

    clock = [100.0]
    waits = [0]

    class Stop:
        def is_set(self) -> bool:
            return waits[0] >= 600  # 7.2 s of loop

        def set(self) -> None:
            pass

        def wait(self, timeout: float) -> bool:
            waits[0] += 1
            clock[0] += 0.012
            return self.is_set()

    class FakeTime:
        @staticmethod
        def perf_counter() -> float:
            return clock[0]

    published: list[float] = []
    session.subscribe(lambda st: published.append(clock[0]))
    session.play()
    published.clear()
    monkeypatch.setattr(runner_module, "time", FakeTime)
    monkeypatch.setattr(session._runner, "_stop", Stop())
    session._runner.run()
    assert session.state().playing
    rate = (len(published) - 1) / (published[-1] - published[0])
    assert rate == pytest.approx(60.0, rel=0.03)
    gaps = [b - a for a, b in zip(published, published[1:], strict=False)]
    assert min(gaps) >= 0.012 - 1e-9  # never two in one pass of the loop


def test_the_state_says_warming_until_the_kernel_is_ready(session):
    # (the real server's test: tests/app/test_api_server.py, with a cold cache)
    assert session.state().warming
    assert session.step(3).t == pytest.approx(0.03)  # a step makes it ready first, outside the lock
    assert not session.state().warming
