"""``serve()`` as a user meets it: a real process, real ports, real SQLite, signals.

Stored runs survive a restart (the trajectory replays identically); SIGTERM
and Ctrl-C stop it cleanly (exit 0, both ports free, no stray threads); a
port in use is one clear error line.
"""

from __future__ import annotations

import contextlib
import inspect
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import free_port

from quadavoid_app.server import serve

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = """
import sys, threading
from quadavoid_app.server import serve
serve(port=int(sys.argv[1]), viser_port=int(sys.argv[2]), scenario_dir=sys.argv[3], data_dir=sys.argv[4])
stray = sorted(t.name for t in threading.enumerate() if not t.daemon and t is not threading.main_thread())
print("stray threads:", stray, flush=True)
"""


class Served:
    """A ``serve()`` process on free ports."""

    def __init__(self, scenario_dir: Path, data_dir: Path, cwd: Path, env: dict[str, str] | None = None,
                 wait: float = 60.0, preexec: Any = None) -> None:
        self.port, self.viser_port = free_port(), free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc = subprocess.Popen(
            [sys.executable, "-c", SCRIPT, str(self.port), str(self.viser_port), str(scenario_dir),
             str(data_dir)],
            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True,  # a process group of its own, as a terminal gives the command
            env={**os.environ, **(env or {})},
            preexec_fn=preexec,
        )
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                out, err = self.proc.communicate()
                pytest.fail(f"serve() exited early ({self.proc.returncode}):\n{out}\n{err}")
            try:
                if httpx.get(self.url + "/api/health", timeout=1).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.proc.kill()
        pytest.fail(f"serve() did not answer within {wait:g} s")

    def kill(self) -> None:
        """Make sure nothing is left running (a failed test stopped midway)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.communicate(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.communicate()

    def stop(self, sig: int = signal.SIGTERM) -> tuple[int, str, str]:
        self.proc.send_signal(sig)
        try:
            out, err = self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
            pytest.fail(f"serve() did not stop on signal {sig}:\n{out}\n{err}")
        return self.proc.returncode, out, err


def _port_is_free(port: int) -> bool:
    """Whether a server could listen on the port again: nothing listens there (a closed
    connection's TIME_WAIT does not count, as the servers bind with SO_REUSEADDR)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def test_binds_localhost_by_default():
    assert inspect.signature(serve).parameters["host"].default == "127.0.0.1"


def test_the_banner_says_where_batch_jobs_fly():
    from quadavoid_app.server import _banner

    here = _banner("live session 'x'", ("127.0.0.1", 8000), 8080, None, None)
    assert "batch jobs:   in a process of their own, on every core, at a lower priority" in here
    assert "in-process" not in here
    dask = _banner("live session 'x'", ("127.0.0.1", 8000), 8080, "tcp://10.0.0.2:8786", None)
    assert "sent to the Dask scheduler tcp://10.0.0.2:8786" in dask


@pytest.fixture
def served():
    """Start servers with ``served(...)``; whatever a failing test leaves running is stopped."""
    started: list[Served] = []

    def start(*args: Path, **kwargs: Any) -> Served:
        started.append(Served(*args, **kwargs))
        return started[-1]

    yield start
    for s in started:
        s.kill()


# Headless runs and trajectories are computed by worker processes that may still be loading the
# compiled kernel when the server first answers (seconds on a loaded machine): what is checked is
# the answer, so the client waits for it.
SLOW = 120.0


@pytest.mark.slow
def test_runs_survive_a_restart_and_signals_stop_it_cleanly(tmp_path, scenario_dir, served):
    data = tmp_path / "data"
    first = served(scenario_dir, data, tmp_path)
    health = httpx.get(first.url + "/api/health").json()
    assert health["session_scenario"] == "paper-single-left"
    # the README's line: curl -H 'content-type: application/json' -d '{"name": "paper-single-left"}' ...
    r = httpx.post(first.url + "/api/runs", content=b'{"name": "paper-single-left"}',
                   headers={"content-type": "application/json"}, timeout=SLOW)
    assert r.status_code == 201, r.text
    run = r.json()
    assert [e["type"] for e in run["events"]] == ["detect", "activate", "leave_cone", "complete", "arrive"]
    csv_before = httpx.get(f"{first.url}/api/runs/{run['id']}/trajectory?format=csv", timeout=SLOW).text
    assert csv_before.startswith("t,x,y,z,vx,vy,vz,roll,pitch,yaw,speed,yaw_rate,mode,obstacle,alpha,beta,e,")
    live = httpx.get(first.url + "/api/session").json()
    assert not live["playing"] and live["t"] == 0  # waits for the first browser on the viewer
    assert httpx.post(first.url + "/api/session/play").json()["playing"]

    code, out, err = first.stop(signal.SIGTERM)
    assert code == 0, err
    assert "API and page: http://127.0.0.1:" in out and "stopped" in out
    assert "stray threads: []" in out
    assert _port_is_free(first.port) and _port_is_free(first.viser_port)
    assert (data / "runs.sqlite3").is_file()

    second = served(scenario_dir, data, tmp_path)
    assert httpx.get(f"{second.url}/api/runs/{run['id']}").json() == run
    assert httpx.get(second.url + "/api/runs").json()[0]["id"] == run["id"]
    # nothing cached after a restart: the run replays, sample for sample
    assert httpx.get(f"{second.url}/api/runs/{run['id']}/trajectory?format=csv",
                     timeout=SLOW).text == csv_before
    code, out, err = second.stop(signal.SIGINT)
    assert code == 0, err
    assert "stray threads: []" in out and "Traceback" not in err
    assert _port_is_free(second.port) and _port_is_free(second.viser_port)


@pytest.mark.slow
def test_ctrl_c_twice_in_a_terminal_stops_it_quietly(tmp_path, scenario_dir, served):
    # a terminal's Ctrl-C reaches the whole process group: the API's worker processes printed a
    # KeyboardInterrupt traceback each, and a second Ctrl-C landed wherever the stop had got to
    s = served(scenario_dir, tmp_path / "data", tmp_path)
    r = httpx.post(s.url + "/api/runs", json={"name": "paper-single-left"}, timeout=SLOW)
    assert r.status_code == 201, r.text  # the workers are up, waiting for work
    os.killpg(s.proc.pid, signal.SIGINT)
    time.sleep(0.2)
    with contextlib.suppress(ProcessLookupError):  # the group may be gone already
        os.killpg(s.proc.pid, signal.SIGINT)
    out, err = s.proc.communicate(timeout=60)
    # 130: the second Ctrl-C ended the stop (os._exit); -SIGINT: it came as the interpreter was
    # exiting, its handlers reset (a shell reports 130 for both)
    assert s.proc.returncode in (0, 130, -signal.SIGINT), err
    assert "Traceback" not in err and "Warning" not in err, err
    deadline = time.monotonic() + 60  # the API's process, told to stop, ends by itself
    while not (_port_is_free(s.port) and _port_is_free(s.viser_port)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _port_is_free(s.port) and _port_is_free(s.viser_port)


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            link = fd.readlink().name
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[len("socket:["):-1])
    return inodes


def _listening_inode(port: int) -> str | None:
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as fh:
            for line in fh.readlines()[1:]:
                cols = line.split()
                if int(cols[1].rsplit(":", 1)[1], 16) == port and cols[3] == "0A":  # LISTEN
                    return cols[9]
    return None


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_the_api_is_answered_by_another_process_than_the_live_one_and_both_end_with_the_server(
        tmp_path, scenario_dir, served):
    # requests handled in the live process held its interpreter lock, and the viewer's pose updates
    # fell to 18 a second: the API's port belongs to a process of its own; a supervisor (the
    # process started) watches both
    s = served(scenario_dir, tmp_path / "data", tmp_path)
    inode = _listening_inode(s.port)
    viewer_inode = _listening_inode(s.viser_port)
    assert inode is not None and viewer_inode is not None
    children = _children(s.proc.pid)
    live = [pid for pid in children if viewer_inode in _socket_inodes(pid)]
    api = [pid for pid in children if inode in _socket_inodes(pid)]
    assert len(live) == 1 and len(api) == 1 and live != api
    assert not {inode, viewer_inode} & _socket_inodes(s.proc.pid)
    # 503 while the kernel loads (the spares and workers load theirs beside it): try again
    deadline = time.monotonic() + 120
    def step() -> httpx.Response:
        return httpx.post(s.url + "/api/session/step", json={"periods": 10}, timeout=120)

    while (stepped := step()).status_code == 503 and time.monotonic() < deadline:
        time.sleep(0.5)
    assert stepped.json()["t"] == pytest.approx(0.1)
    # the supervisor killed outright: neither process stays behind holding its port
    s.proc.kill()
    s.proc.communicate()
    deadline = time.monotonic() + 60
    while not (_port_is_free(s.port) and _port_is_free(s.viser_port)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _port_is_free(s.port) and _port_is_free(s.viser_port)


@pytest.mark.slow
def test_a_port_in_use_is_one_clear_error(tmp_path, scenario_dir):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        viser_port = free_port()
        proc = subprocess.run(
            [sys.executable, "-c", "import sys; from quadavoid_app.cli import main; sys.exit(main())",
             "serve", "--port", str(port), "--viser-port", str(viser_port),
             "--scenarios", str(scenario_dir), "--data", str(tmp_path / "data")],
            cwd=tmp_path, capture_output=True, text=True, timeout=60,
        )
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == [f"quadavoid: error: could not listen on 127.0.0.1:{port} "
                                                "(Address already in use)"], proc.stderr
    assert _port_is_free(viser_port)  # nothing else was left listening


@pytest.mark.slow
def test_sigterm_waits_for_the_requests_in_flight_a_bounded_time(tmp_path, scenario_dir, served):
    # uvicorn waited for every request in flight with no limit (6.3 s median under 8 clients,
    # bench_stop.py): here, for a request whose body never comes, until the API's own 10 s for a
    # body ran out (a 408); now the stop's grace ends it first, with a 503 saying why
    s = served(scenario_dir, tmp_path / "data", tmp_path)
    body = b'{"name": "paper-single-left"}'
    with socket.create_connection(("127.0.0.1", s.port)) as slow:
        slow.sendall(b"POST /api/runs HTTP/1.1\r\nHost: 127.0.0.1:%d\r\ncontent-type: application/json\r\n"
                     b"content-length: %d\r\n\r\n%s" % (s.port, len(body), body[:5]))
        # a request sent after it is answered: the server has read the slow one's head
        assert httpx.get(s.url + "/api/health", timeout=SLOW).status_code == 200
        start = time.monotonic()
        code, out, err = s.stop(signal.SIGTERM)
        took = time.monotonic() - start
        slow.settimeout(5.0)
        answer = slow.recv(1 << 16)
    assert code == 0, err
    # answered at the end of the grace (not cut off with uvicorn's traceback of the cancelled
    # request and a 500)
    assert answer.startswith(b"HTTP/1.1 503 "), (answer, took)
    assert answer.endswith(b'{"detail": "the server is stopping"}'), answer
    assert "Traceback" not in err, err
    # nothing listens any more (the port itself waits out the closed connection's TIME_WAIT)
    assert _listening_inode(s.port) is None and _listening_inode(s.viser_port) is None


@pytest.mark.slow
def test_the_session_answers_while_the_kernel_compiles(tmp_path, scenario_dir, served):
    # the first flight compiled the kernel holding the session's lock: every session call (and the
    # viewer) waited for it, 198 s on a loaded machine; now it compiles beside, and the state says
    # so. A cold cache of its own, so that the compile really happens
    s = served(scenario_dir, tmp_path / "data", tmp_path, env={"NUMBA_CACHE_DIR": str(tmp_path / "cache")},
               wait=300.0)
    played = httpx.post(s.url + "/api/session/play", timeout=SLOW).json()
    assert played["playing"]
    waits, warming = [], []
    deadline = time.monotonic() + 900
    while time.monotonic() < deadline:
        start = time.monotonic()
        state = httpx.get(s.url + "/api/session", timeout=SLOW).json()
        waits.append(time.monotonic() - start)
        warming.append(state["warming"])
        if state["t"] > 0:
            break
        time.sleep(0.2)
    assert state["t"] > 0 and state["playing"] and not state["warming"]  # Play took effect once ready
    # it was compiling for a while: the answers above came meanwhile (a warm cache would make
    # this test prove nothing)
    assert warming.count(True) >= 5, warming
    assert max(waits) < 10.0, waits  # a generous bound: the compile takes minutes here
    code, out, err = s.stop(signal.SIGTERM)
    assert code == 0, err


@pytest.mark.slow
def test_ctrl_c_stops_it_even_if_started_with_sigint_ignored(tmp_path, scenario_dir, served):
    # CI's full suite started the served processes with SIGINT and SIGQUIT ignored (inherited from a
    # parent inside C's system()); serve then never stopped on Ctrl-C
    s = served(scenario_dir, tmp_path / "data", tmp_path,
               preexec=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    code, out, err = s.stop(signal.SIGINT)
    assert code == 0, err
    assert "stopped" in out
