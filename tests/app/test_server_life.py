"""``quadavoid serve`` survives its parts: a process killed outright is started again, and what it
started ends with it; a session call during the kernel's warm-up and a health check during a
mesh check answer at once; the workers are up from the start, below the live session's priority.

Every test here starts real processes and kills them: each waits for conditions (never for a
wall-clock rate) and leaves nothing running, whatever fails.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
from conftest import ROOT, free_port

from app.test_api_server import Served, _listening_inode, _port_is_free, _socket_inodes

pytestmark = [pytest.mark.slow, pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")]

SLOW = 120.0
"""Generous bound for what waits on a loaded machine (imports, the kernel loading) [s]."""


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def _tree(pid: int) -> list[int]:
    """``pid``'s descendants, depth first."""
    out = []
    for child in _children(pid):
        out += [child, *_tree(child)]
    return out


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:  # it has just ended
        return b""


def _started(pid: int) -> set[int]:
    """``pid``'s children but multiprocessing's resource tracker."""
    return {c for c in _children(pid) if b"resource_tracker" not in _cmdline(c)}


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _owner_of_port(root: int, port: int) -> int:
    """The process of ``root``'s tree (``root`` included) listening on ``port``."""
    inode = _listening_inode(port)
    assert inode is not None
    for pid in [root, *_tree(root)]:
        if inode in _socket_inodes(pid):
            return pid
    raise AssertionError(f"nobody of {root}'s tree listens on {port}")


def _wait(condition, what: str, timeout: float = SLOW):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"not within {timeout:g} s: {what}")


def _health(url: str) -> dict | None:
    try:
        r = httpx.get(url + "/api/health", timeout=SLOW)
    except httpx.TransportError:
        return None
    return r.json() if r.status_code == 200 else None


@pytest.fixture
def served():
    """Start ``Served`` servers; everything of their process trees is ended at the end."""
    started: list[Served] = []
    trees: list[int] = []

    def start(*args, **kwargs) -> Served:
        started.append(Served(*args, **kwargs))
        return started[-1]

    def remember(pids) -> None:
        trees.extend(pids)

    start.remember = remember  # type: ignore[attr-defined]
    yield start
    for s in started:
        trees.extend(_tree(s.proc.pid))
        s.kill()
    for pid in trees:  # what a failing test left behind (a server that did not clean up)
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)


LONG_BATCH = {"name": "long", "base": "paper-multi-18-24",
              "grid": {"k1": [0.1 + 0.002 * i for i in range(150)],
                       "k2": [0.3 + 0.01 * i for i in range(20)]}}
"""3000 runs: still flying when its process is killed."""


def test_a_killed_api_process_is_started_again_its_workers_end_and_its_jobs_resume(
        tmp_path, scenario_dir, served):
    s = served(scenario_dir, tmp_path / "data", tmp_path)
    api = _owner_of_port(s.proc.pid, s.port)
    live = _owner_of_port(s.proc.pid, s.viser_port)
    # the workers of headless runs and the batch jobs' process are up from the start, their kernel
    # loaded, without a request asking for them (before: at the first batch; a REST batch of 4 runs
    # showed done: 0 for 25 s), below the API's priority, itself below the live process's; the
    # batch jobs fly in a process of their own, not in the API's (there they held its request
    # threads' GIL: session reads p99 4.5 s beside a batch)
    health = _wait(lambda: (h := _health(s.url)) and h["workers"]["ready"] and h, "the workers are ready")
    workers = health["workers"]["pids"]
    assert len(workers) == 3 and sorted(_children(api)) == sorted(workers)
    nice = {pid: os.getpriority(os.PRIO_PROCESS, pid) for pid in [live, api, *workers]}
    assert all(nice[w] > nice[api] > nice[live] for w in workers), nice
    r = httpx.post(s.url + "/api/batches", json=LONG_BATCH, timeout=SLOW)
    assert r.status_code == 202, r.text
    job = r.json()
    _wait(lambda: httpx.get(f"{s.url}/api/batches/{job['id']}", timeout=SLOW).json()["status"] == "running",
          "the batch flies")
    doomed = [api, *_tree(api)]
    served.remember(doomed)

    os.kill(api, signal.SIGKILL)
    # before: nothing restarted the API, and its workers and the resource tracker stayed under PID 1
    for pid in doomed:
        _wait(lambda pid=pid: not _alive(pid), f"process {pid} of the killed API's tree ends", 60)
    health = _wait(lambda: _health(s.url), "the API answers again")
    assert health["status"] == "ok"
    assert health["processes"]["api"]["restarts"] == 1
    assert health["processes"]["api"]["last_exit"] == "killed by SIGKILL"
    assert health["processes"]["api"]["pid"] not in doomed
    assert health["workers"]["interrupted_jobs"] == [job["id"]]
    assert not set(health["workers"]["pids"]) & set(workers)
    again = httpx.get(f"{s.url}/api/batches/{job['id']}", timeout=SLOW).json()
    assert again["status"] == "interrupted"
    r = httpx.post(f"{s.url}/api/batches/{job['id']}/resume", timeout=SLOW)
    assert r.status_code == 200 and r.json()["status"] in ("queued", "running"), r.text
    assert httpx.post(f"{s.url}/api/batches/{job['id']}/cancel", timeout=SLOW).status_code == 200
    code, out, err = s.stop(signal.SIGTERM)
    assert code == 0, err
    assert "the API's process ended (killed by SIGKILL); starting it again" in err, err
    assert "stopped" in out
    assert _port_is_free(s.port) and _port_is_free(s.viser_port)


def test_a_killed_live_process_comes_back_with_its_scene_and_the_api_keeps_answering(
        tmp_path, scenario_dir, served):
    s = served(scenario_dir, tmp_path / "data", tmp_path)
    live = _owner_of_port(s.proc.pid, s.viser_port)
    api = _owner_of_port(s.proc.pid, s.port)
    assert live != api and s.proc.pid not in (live, api)  # a supervisor above both
    r = httpx.put(s.url + "/api/session/obstacles/O1", json={"position": [9.0, 4.0, 10.0]}, timeout=SLOW)
    assert r.status_code == 200, r.text
    # beside them, once the live session has its kernel, a spare of each: imported, the spare live
    # process with its kernel loaded, waiting (before: a new live process took 18 s of imports and
    # kernel loading to serve again at load 13, against 10 s)
    spares = _wait(lambda: len(kids := _started(s.proc.pid) - {live, api}) == 2 and kids,
                   "a spare API process and a spare live process wait")
    doomed = [live, *_tree(live)]
    served.remember(doomed)

    os.kill(live, signal.SIGKILL)
    # before: the API's process ended with it; now it answers throughout, the session calls at once
    health = _health(s.url)
    assert health is not None
    _wait(lambda: not _alive(live), "the live process ends", 60)
    state = httpx.get(s.url + "/api/session", timeout=SLOW)
    assert state.status_code in (200, 503), state.text
    if state.status_code == 503:
        assert int(state.headers["retry-after"]) > 0
    back = _wait(lambda: (h := _health(s.url)) and h["status"] == "ok" and h["processes"]["live"]["restarts"]
                 and h, "the live process is back")
    assert back["processes"]["live"]["last_exit"] == "killed by SIGKILL"
    assert back["processes"]["api"]["pid"] == api  # the API's process went on
    new_live = _owner_of_port(s.proc.pid, s.viser_port)
    assert new_live != live and new_live in spares  # the spare took over
    for pid in doomed:  # nothing of the killed process is left running
        _wait(lambda pid=pid: not _alive(pid), f"process {pid} of the killed live process ends", 60)
    state = _wait(lambda: (r := httpx.get(s.url + "/api/session", timeout=SLOW)).status_code == 200
                  and not r.json()["warming"] and r.json(), "the new live process serves its session")
    assert state["t"] == 0.0
    assert httpx.get(f"http://127.0.0.1:{s.viser_port}/", timeout=SLOW).status_code == 200
    # and a new spare live process waits again
    _wait(lambda: len(_started(s.proc.pid) - {new_live, api}) == 2, "a new spare live process")
    scene = httpx.get(s.url + "/api/session/scenario", timeout=SLOW).json()
    assert [o["position"] for o in scene["obstacles"] if o["id"] == "O1"] == [[9.0, 4.0, 10.0]]
    stepped = httpx.post(s.url + "/api/session/step", json={"periods": 10}, timeout=SLOW)
    assert stepped.status_code in (200, 503), stepped.text  # 503 while the kernel loads: try again
    _wait(lambda: httpx.post(s.url + "/api/session/step", json={"periods": 10},
                             timeout=SLOW).status_code == 200, "the new live process steps")
    # the supervisor itself killed outright: everything it started ends with it
    everything = _tree(s.proc.pid)
    served.remember(everything)
    s.proc.kill()
    out, err = s.proc.communicate()
    assert "the live process ended (killed by SIGKILL); starting it again with the scene" in err, err
    for pid in everything:
        _wait(lambda pid=pid: not _alive(pid), f"process {pid} ends with the supervisor", 60)
    _wait(lambda: _port_is_free(s.port) and _port_is_free(s.viser_port), "both ports free", 60)


def test_make_run_takes_the_ports(tmp_path):
    port, viser_port = free_port(), free_port()
    bin_dir = Path(sys.executable).parent
    proc = subprocess.Popen(
        ["make", "-s", "-o", ".venv/.installed", "run", f"PORT={port}", f"VISER_PORT={viser_port}",
         f"DATA={tmp_path / 'data'}", f"BIN={bin_dir}"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait(lambda: proc.poll() is not None or _health(f"http://127.0.0.1:{port}"),
              "make run answers on PORT")
        assert proc.poll() is None, proc.communicate()
        assert _listening_inode(viser_port) is not None
    finally:
        tree = _tree(proc.pid)
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
        for pid in tree:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert (tmp_path / "data" / "runs.sqlite3").is_file()  # DATA= took effect too


# --- the event loop and the warm-up, on a real uvicorn in this process ------------------------


@pytest.fixture
def app_server(tmp_path, scenario_dir):
    from quadavoid_app.api import create_app
    from quadavoid_app.scenario_io import load_scenario
    from quadavoid_app.server import BackgroundServer
    from quadavoid_app.session import LiveSession
    from quadavoid_app.store import RunStore

    store = RunStore.open(tmp_path / "data")
    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    app = create_app(session, scenario_dir=scenario_dir, store=store)
    with BackgroundServer(app) as srv:
        yield srv, session, app
    app.state.jobs.close()
    store.close()


def test_session_calls_during_the_warm_up_answer_at_once(app_server):
    srv, session, app = app_server
    # the kernel still compiling (held here: a cold cache takes a minute or more)
    session._warmup._ready.clear()
    with session._warmup._lock:
        assert session.state().warming
        with httpx.Client(base_url=srv.url, timeout=10.0) as client:
            # before: both waited for the compile (42.6 s), and here until the client gave up
            for method, path, body in (("POST", "/api/session/step", {"periods": 1}),
                                       ("PUT", "/api/session/ghost", {"law": "paper"})):
                r = client.request(method, path, json=body)
                assert r.status_code == 503, r.text
                assert int(r.headers["retry-after"]) > 0
                assert "kernel" in r.json()["detail"]
            assert client.get("/api/session").json()["warming"] is True
    session.warm_up()
    r = httpx.post(srv.url + "/api/session/step", json={"periods": 1}, timeout=SLOW)
    assert r.status_code == 200 and r.json()["t"] > 0


def test_a_mesh_check_leaves_the_event_loop_free(app_server, monkeypatch):
    import trimesh

    from quadavoid_app.api.routers import meshes

    srv, session, app = app_server
    checking, answered = threading.Event(), threading.Event()
    real = meshes.save_mesh

    def slow_save(*args, **kwargs):
        checking.set()
        answered.wait(20.0)  # a large mesh's check: seconds (3.5 s for 20,480 faces)
        return real(*args, **kwargs)

    monkeypatch.setattr(meshes, "save_mesh", slow_save)
    body = trimesh.creation.icosphere(subdivisions=2).export(file_type="stl")
    result: dict = {}

    def upload() -> None:
        result["r"] = httpx.put(srv.url + "/api/meshes/ball.stl", content=body, timeout=60,
                                headers={"content-type": "application/octet-stream"})

    t = threading.Thread(target=upload)
    t.start()
    try:
        assert checking.wait(30.0)
        # before: the check ran on the event loop, and /api/health waited behind it
        health = httpx.get(srv.url + "/api/health", timeout=10.0)
        assert health.status_code == 200
        assert "r" not in result  # the check is still going on
    finally:
        answered.set()
        t.join(60)
    assert result["r"].status_code == 201, result["r"].text
