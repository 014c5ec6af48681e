"""The live session across a process boundary: what the API's process calls reaches the one
session, answers as it does and raises its errors; a stranger without the key is refused."""

from __future__ import annotations

import inspect
import socket
import struct
import threading
from multiprocessing import AuthenticationError
from multiprocessing.connection import Client

import pytest
from conftest import SCENARIOS, wait_until
from fastapi.testclient import TestClient

from quadavoid_app.api import create_app
from quadavoid_app.errors import InvalidInput, NotFound
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import LiveSession, SessionPublic
from quadavoid_app.session.calls import SessionCalls, call_signatures, property_names
from quadavoid_app.session_link import REMOTE_CALLS, RemoteSession, SessionHost
from quadavoid_app.store import RunStore


@pytest.fixture
def linked():
    session = LiveSession(load_scenario(str(SCENARIOS / "paper-single-left.json")))
    host = SessionHost(session).start()
    remote = RemoteSession(host.address, host.authkey)
    yield session, remote
    remote.close()
    host.close()
    session.stop()


def test_calls_reach_the_one_session_and_answer_as_it_does(linked):
    session, remote = linked
    seen = []
    session.subscribe(seen.append)  # the viewer's way of following the session
    here, there = session.state().to_dict(), remote.state().to_dict()
    assert there.pop("seq") == here.pop("seq") + 1  # the next snapshot of the same session
    assert there == here
    assert remote.scenario == session.scenario and remote.max_obstacles == session.max_obstacles
    ob = remote.add_obstacle((40.0, -20.0, 10.0), 1.0, "W0")
    assert ob.id == "W0" and session.scenario.obstacle("W0").position == (40.0, -20.0, 10.0)
    st = remote.set_obstacle("W0", position=(41.0, -20.0, 10.0))
    assert st.obstacle("W0").position == (41.0, -20.0, 10.0) and seen[-1].version == st.version
    st = remote.step(5)
    assert st.t == pytest.approx(0.05) and session.state().t == st.t
    flights, sc = remote.flights_with_scenario()
    assert [(label, law) for label, law, _ in flights] == [("vehicle", sc.controller.law)]
    assert len(flights[0][2]) == len(session.trajectory()) > 0 and sc == session.scenario
    remote.set_ghost("apf")
    assert [label for label, _, _ in remote.flights()] == ["vehicle", "ghost"]


def _signature(fn) -> inspect.Signature:
    return inspect.signature(fn, eval_str=True)  # the types themselves, not their names


def test_the_session_and_the_link_have_the_declared_calls_with_the_declared_signatures():
    # the calls were written four times (route, RemoteSession, the host's list, LiveSession) and
    # had drifted: RemoteSession.set_obstacle had lost ``group``
    declared = call_signatures()
    assert set(REMOTE_CALLS) == set(declared) and "set_obstacle" in declared
    for name, signature in declared.items():
        here = getattr(LiveSession, name)
        assert _signature(here) == signature, name  # names, kinds, defaults and types
        assert _signature(getattr(RemoteSession, name)) == signature, name
    for name in property_names():
        assert isinstance(getattr(LiveSession, name), property), name
        assert _signature(getattr(LiveSession, name).fget) == _signature(getattr(SessionCalls, name).fget)
        assert isinstance(getattr(RemoteSession, name), property), name
    public = {n for n in dir(RemoteSession) if not n.startswith("_")}
    assert public == set(declared) | property_names() | {"calls", "close", "connections"}


def test_a_call_with_a_wrong_argument_fails_in_the_callers_process(linked):
    session, remote = linked
    with pytest.raises(TypeError, match="colour"):
        remote.set_obstacle("O1", colour="red")
    st = remote.set_obstacle("O1", radius=1.5, group="radius:O1")  # the argument it had lost
    assert st.obstacle("O1").radius == 1.5


def test_the_served_state_has_exactly_the_declared_fields(linked):
    # ten fields of the state reached clients only as undeclared extras (title, cursor, live_t, ...)
    session, remote = linked
    session.set_ghost("apf")
    session.step(600)
    session.scrub(5.0)  # after the detection (3.84 s) and the activation (4.84 s)
    served = remote.state().to_dict()
    schema = SessionPublic.model_json_schema(mode="serialization", by_alias=True)
    assert set(served) == set(schema["properties"])
    for name, model in (("obstacles", "ObstacleStatePublic"), ("events", "EventPublic")):
        declared = set(schema["$defs"][model]["properties"])
        assert served[name] and all(set(item) <= declared for item in served[name]), name
    assert set(served["ghost"]) == set(schema["$defs"]["GhostPublic"]["properties"])
    assert served["cursor"] == 5.0 and served["title"] == session.scenario.title


def test_errors_cross_with_their_type_and_field(linked):
    session, remote = linked
    with pytest.raises(NotFound) as lost:
        remote.set_obstacle("nope", position=(0.0, 0.0, 10.0))
    assert (lost.value.kind, lost.value.name) == ("obstacle", "nope")
    with pytest.raises(InvalidInput) as bad:
        remote.set_time_scale(100.0)
    assert bad.value.field == "time_scale"
    assert remote.state().time_scale == 1.0  # and the link goes on answering


def test_threads_call_at_once_each_on_its_own_connection(linked):
    session, remote = linked
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            remote.add_obstacle((40.0 + 4 * k, -20.0, 10.0), 1.0, f"W{k}")
            for _ in range(20):
                remote.set_obstacle(f"W{k}", position=(40.0 + 4 * k, -21.0, 10.0))
                assert remote.state().obstacle(f"W{k}").position[1] == -21.0
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert errors == []
    assert {f"W{k}" for k in range(6)} <= {o.id for o in session.scenario.obstacles}


def test_a_caller_without_the_key_is_refused_and_others_go_on(linked):
    session, remote = linked
    with pytest.raises(AuthenticationError):
        Client(remote._address, family="AF_UNIX", authkey=b"not the key")
    assert remote.state().scenario == session.scenario.name


def _in_a_thread(fn, timeout: float = 60.0):
    """``fn()`` in another thread: its value, or None if it had not returned within ``timeout``
    (a guard against a hang, not a measure of speed)."""
    out: list = []
    t = threading.Thread(target=lambda: out.append(fn()), daemon=True)
    t.start()
    t.join(timeout)
    return out[0] if out else None


def test_strangers_that_never_answer_or_claim_a_huge_message_hold_up_no_one(linked):
    # the key was checked in the one thread that accepts: a caller that connected and never
    # answered the challenge held up every caller after it, and so every new request thread of the API
    session, remote = linked
    silent = socket.socket(socket.AF_UNIX)
    silent.connect(remote._address)
    huge = socket.socket(socket.AF_UNIX)
    huge.connect(remote._address)
    huge.sendall(struct.pack("!i", 2**31 - 1))  # a length prefix, and nothing after it
    try:
        fresh = RemoteSession(remote._address, remote._authkey)  # new connections: new threads
        try:
            state = _in_a_thread(fresh.state)
            assert state is not None and state.scenario == session.scenario.name
        finally:
            fresh.close()
        huge.settimeout(30)
        assert huge.recv(1 << 16)  # the challenge; then the claimed message is refused unread
        assert huge.recv(1 << 16) == b""  # and the connection closed
    finally:
        silent.close()
        huge.close()


def test_a_malformed_call_is_answered_with_an_error_and_the_connection_serves_on(linked):
    # it ended the thread serving the connection (an uncaught ValueError) and closed it
    session, remote = linked
    conn = Client(remote._address, family="AF_UNIX", authkey=remote._authkey)
    try:
        for request in ("state", ("state",), (42, (), {}), ("state", 1, {})):
            conn.send(request)
            ok, error = conn.recv()
            assert not ok and isinstance(error, TypeError), (request, error)
        conn.send(("__class__", (), {}))
        ok, error = conn.recv()
        assert not ok and "no remote call '__class__'" in str(error)
        conn.send(("state", (), {}))
        ok, state = conn.recv()
        assert ok and state.scenario == session.scenario.name
    finally:
        conn.close()


def test_closing_the_host_ends_its_accepting_thread():
    # closing the listener did not wake the thread blocked in accept(): close() waited 5 s for it,
    # most of the time serve took to stop on SIGTERM, and left it behind
    session = LiveSession(load_scenario(str(SCENARIOS / "paper-single-left.json")))
    host = SessionHost(session).start()
    remote = RemoteSession(host.address, host.authkey)
    try:
        assert remote.state().t == 0.0
    finally:
        remote.close()
        host.close()
        session.stop()
    assert host._thread is not None and not host._thread.is_alive()


def test_the_api_on_the_link_answers_as_on_the_session(linked, tmp_path, scenario_dir):
    session, remote = linked
    store = RunStore.open(tmp_path / "data")
    app = create_app(remote.calls, scenario_dir=scenario_dir, store=store)
    try:
        with TestClient(app, base_url="http://127.0.0.1") as client:
            assert client.get("/api/session").json()["t"] == 0.0
            r = client.put("/api/session/obstacles/O1", json={"position": [12.0, 12.0, 10.0]})
            assert r.status_code == 200, r.text
            assert session.scenario.obstacle("O1").position == (12.0, 12.0, 10.0)
            r = client.put("/api/session/obstacles/nope", json={"position": [12.0, 12.0, 10.0]})
            assert r.status_code == 404
            r = client.put("/api/session/time-scale", json={"time_scale": 50.0})
            assert r.status_code == 422
            client.post("/api/session/step", json={"periods": 10})
            r = client.get("/api/session/trajectory", params={"format": "csv"})
            assert r.status_code == 200 and len(r.text.splitlines()) == 1 + len(session.trajectory())
    finally:
        app.state.jobs.close()
        store.close()


def test_a_thread_that_ends_closes_its_connection(linked):
    # the API's request threads come and go (anyio ends idle ones): each left a connection, and
    # a thread of the live process waiting on it, for good
    import gc

    session, remote = linked
    for _ in range(3):
        t = threading.Thread(target=remote.state)
        t.start()
        t.join()
    gc.collect()
    assert remote.connections == 0
    remote.state()
    assert remote.connections == 1


def test_closing_the_host_ends_the_threads_serving_connections_still_open():
    # close() closed each open connection's descriptor from its own thread: a serving thread
    # blocked in recv() on it was not woken, and closed the same descriptor again when it ended
    # (OSError: Bad file descriptor), or one that another socket had been given meanwhile
    session = LiveSession(load_scenario(str(SCENARIOS / "paper-single-left.json")))
    host = SessionHost(session).start()
    callers = [RemoteSession(host.address, host.authkey) for _ in range(3)]
    for remote in callers:
        assert remote.state().t == 0.0  # each holds a connection open, served by a thread there

    def serving() -> int:
        return sum(t.name == "quadavoid-session-call" and t.is_alive() for t in threading.enumerate())

    wait_until(lambda: serving() >= 3, what="a thread serves each caller")
    errors: list[BaseException] = []
    hook, threading.excepthook = threading.excepthook, lambda args: errors.append(args.exc_value)
    try:
        host.close()
        wait_until(lambda: serving() == 0, what="the serving threads end")
    finally:
        threading.excepthook = hook
        for remote in callers:
            remote.close()
        session.stop()
    assert errors == []
    for remote in callers:  # the callers see the link closed
        with pytest.raises(Exception):  # noqa: B017, PT011 - NotReady, or the connection's error
            remote.state()


def test_a_live_process_down_is_a_503_and_the_one_after_it_is_found_again(tmp_path):
    from quadavoid_app.errors import NotReady

    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    address, key = str(tmp_path / "session"), b"k" * 32
    first = SessionHost(LiveSession(sc), address, key).start()
    remote = RemoteSession(address, key)
    try:
        assert remote.state().t == 0.0
        first.close()  # the live process ended (a socket file may stay behind: see below)
        with pytest.raises(NotReady) as down:
            remote.state()
        assert down.value.retry_after > 0
        (tmp_path / "session").touch()  # what a killed process leaves
        second_session = LiveSession(sc)
        second_session.step(3)
        second = SessionHost(second_session, address, key).start()
        try:
            assert remote.state().t == pytest.approx(0.03)  # the new one, on a new connection
        finally:
            second.close()
    finally:
        remote.close()
