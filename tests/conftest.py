"""Shared fixtures: scenario folders, free ports, and a real Chromium driven by Playwright."""

from __future__ import annotations

import os
import shutil
import socket
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
MOVING_SCENE = {
    "name": "inline-moving",
    "start": {"position": [0, 0, 10]},
    "target": {"position": [40, 0, 10]},
    "obstacles": [
        {"id": "O1", "position": [12, 6, 10], "radius": 1.0},
        {"id": "O2", "position": [25, 0.5, 10], "radius": 1.2, "velocity": [-1, 0, 0]},
        {"id": "O3", "position": [20, -6, 10], "radius": 1.0,
         "path": {"waypoints": [[20, -6, 10], [20, 6, 10], [26, 6, 10]], "speed": 1.5, "loop": True}},
    ],
}
"""A scene with one obstacle at rest, one at a constant velocity, one on a looping path."""
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


@pytest.fixture(scope="session", autouse=True)
def _private_user_folders(tmp_path_factory: pytest.TempPathFactory):
    """Keep every test, and every process a test starts, out of the real per-user folders:
    a throwaway data folder and HOME for the whole session."""
    home = tmp_path_factory.mktemp("home")
    saved = {k: os.environ.get(k) for k in ("QUADAVOID_DATA", "QUADAVOID_SCENARIOS", "HOME",
                                            "XDG_DATA_HOME", "PIP_CACHE_DIR")}
    # pip (the wheel test) keeps using the real download cache
    cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    os.environ.setdefault("PIP_CACHE_DIR", os.path.join(cache, "pip"))
    os.environ["QUADAVOID_DATA"] = str(home / "quadavoid-data")
    os.environ.pop("QUADAVOID_SCENARIOS", None)
    os.environ["XDG_DATA_HOME"] = str(home / ".local" / "share")
    os.environ["HOME"] = str(home)
    yield home
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


@pytest.fixture(scope="session", autouse=True)
def _compiled_kernel(_private_user_folders: Path) -> None:
    """Compile the kernel into numba's cache (or load it) once, before the first test.

    With a cold cache (a fresh clone: CI) whichever test came first paid the compile, minutes on
    a loaded machine: ``quadavoid run --animate`` in a subprocess timed out after its 120 s in
    test_animation. The processes the tests start load what this compiled."""
    from quadavoid_app.core import Fleet, simulate
    from quadavoid_app.scenario_io import load_scenario

    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    simulate(sc)
    Fleet([sc]).observe()
    from dataclasses import replace

    from quadavoid_app.core import SwarmVehicle

    pair = (SwarmVehicle("A", (0.0, 0.0, 10.0), (5.0, 0.0, 10.0)),
            SwarmVehicle("B", (0.0, 5.0, 10.0), (5.0, 5.0, 10.0)))
    Fleet([replace(sc, vehicles=pair)]).advance(1)  # the path of scenes of several vehicles


def wait_until(cond, timeout: float = 20.0, what: str = "condition", interval: float = 0.02) -> float:
    """Wait for ``cond()`` to be true; return the seconds it took, or fail naming ``what``.

    Every test that waits on something another thread or process does waits here, on the
    condition itself rather than for a fixed time."""
    t0 = time.monotonic()
    while True:
        if cond():
            return time.monotonic() - t0
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(interval)


def drifting_scenario():
    """A sphere drifting across the line of flight and a cylinder beside it: the case
    in which the recordings (MCAP, Rerun) must show an obstacle where it is."""
    from quadavoid_app.scenario_io import scenario_from_dict

    return scenario_from_dict({
        "name": "drift",
        "start": {"position": [0.0, 0.0, 10.0]},
        "target": {"position": [20.0, 0.0, 10.0]},
        "sim": {"duration": 6.0, "log_rate": 10.0},
        "obstacles": [{"id": "drifter", "position": [10.0, -3.0, 10.0], "radius": 1.0,
                       "velocity": [0.0, 0.5, 0.0]},
                      {"id": "post", "shape": "cylinder", "position": [5.0, 6.0, 0.0],
                       "radius": 0.5, "height": 20.0}],
    })


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def scenario_dir(tmp_path: Path) -> Path:
    """A writable copy of the shipped scenarios folder."""
    d = tmp_path / "scenarios"
    shutil.copytree(SCENARIOS, d)
    return d


@pytest.fixture(scope="session")
def browser():
    """Debian's Chromium under Playwright. Missing in CI is a failure, not a skip."""
    if not os.path.exists(CHROMIUM):
        msg = f"Chromium not found at {CHROMIUM}; .ci/run installs Debian's chromium package"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="session")
def artifacts_dir() -> Path:
    """Where tests leave screenshots for people to look at."""
    d = ROOT / "test-artifacts"
    d.mkdir(exist_ok=True)
    return d


@pytest.fixture
def live_viewer(scenario_dir):
    """A playing live session on the paper's three obstacles, drawn by a real Viewer."""
    from quadavoid_app.scenario_io import load_scenario
    from quadavoid_app.session import LiveSession
    from quadavoid_app.viewer import Viewer

    session = LiveSession(load_scenario("paper-multi-18-24", scenario_dir))
    viewer = Viewer(session, port=free_port(), scenario_dir=scenario_dir)
    viewer.start()
    session.start()
    yield session, viewer
    session.stop()
    viewer.stop()


def put_just_ahead(session, obstacle_id: str, gap: float = 0.02):
    """Move a sphere to just ahead of the flying vehicle, ``gap`` [m] clear of its boundary:
    the vehicle, too fast to stop in that gap, flies into it within a few control periods.
    (An obstacle put onto the vehicle itself is refused.) Returns the state after the move."""
    import math

    st = session.state()
    x, y, z = st.position
    vx, vy, _ = st.velocity
    v = math.hypot(vx, vy)
    reach = session.scenario.obstacle(obstacle_id).radius + session.scenario.vehicle.radius + gap
    return session.set_obstacle(obstacle_id, position=(x + reach * vx / v, y + reach * vy / v, z))


@pytest.fixture(scope="module")
def real_api(tmp_path_factory):
    """The API on a real uvicorn server over a live session of paper-single-left, with its own
    scenarios folder, run store and batch jobs (flown in this process, whose kernel is loaded);
    yields (an httpx client on it, the session, the app)."""
    import httpx

    from quadavoid_app.api import create_app
    from quadavoid_app.batch.jobs import JobManager
    from quadavoid_app.scenario_io import load_scenario
    from quadavoid_app.server import BackgroundServer
    from quadavoid_app.session import LiveSession
    from quadavoid_app.store import RunStore

    root = tmp_path_factory.mktemp("api")
    shutil.copytree(SCENARIOS, root / "scenarios")
    session = LiveSession(load_scenario("paper-single-left", root / "scenarios"))
    store = RunStore.open(root / "data")
    jobs = JobManager(store.path, scenario_dir=root / "scenarios", threads=1)
    app = create_app(session, scenario_dir=root / "scenarios", store=store, jobs=jobs)
    server = BackgroundServer(app).start()
    with httpx.Client(base_url=server.url, timeout=60.0) as client:
        yield client, session, app
    server.stop()
    jobs.close()
    store.close()
