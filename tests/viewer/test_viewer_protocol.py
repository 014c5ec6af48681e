"""The running viewer, spoken to as a browser does: viser's websocket protocol.

A frame from the server is [u64 msgpack length][u64 zstd length][zstd
msgpack][binary buffers]; the msgpack holds ``{"messages": [...]}``, each a
dict with its ``type``. The client sends plain msgpack dicts. The server
lists a client once it has sent a ``ViewerCameraMessage``.
"""

from __future__ import annotations

import math
import time

import msgpack
import pytest
import viser
import zstandard
from conftest import put_just_ahead
from websockets.sync.client import connect

CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [10.0, -10.0, 30.0],
    "fov": 1.3,
    "near": 0.01,
    "far": 1000.0,
    "image_height": 800,
    "image_width": 1280,
    "look_at": [10.0, 10.0, 10.0],
    "up_direction": [0.0, 0.0, 1.0],
}


class Browser:
    """A minimal viser client: decodes the server's frames, sends msgpack messages."""

    def __init__(self, url: str) -> None:
        self.ws = connect(url.replace("http", "ws"), subprotocols=[f"viser-v{viser.__version__}"],
                          max_size=None, max_queue=None, open_timeout=10, close_timeout=2)
        self._zstd = zstandard.ZstdDecompressor()
        self.send(CAMERA)

    def send(self, message: dict) -> None:
        self.ws.send(msgpack.packb(message, use_bin_type=True))

    def frames(self, seconds: float):
        """Yield (arrival time, messages) for every frame that arrives within ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return
            yield time.monotonic(), self.decode(frame)

    def decode(self, frame: bytes) -> list[dict]:
        raw_len = int.from_bytes(frame[0:8], "little")
        zlen = int.from_bytes(frame[8:16], "little")
        inner = self._zstd.decompress(frame[16:16 + zlen], max_output_size=raw_len)
        return msgpack.unpackb(inner, raw=False, strict_map_key=False)["messages"]

    def messages(self, seconds: float) -> list[dict]:
        return [m for _, msgs in self.frames(seconds) for m in msgs]

    def close(self) -> None:
        self.ws.close()


def _created(messages: list[dict]) -> set[str]:
    return {m["name"] for m in messages if "props" in m and "name" in m}


def _vehicle_poses(browser: Browser, n: int, timeout: float = 30.0) -> list[tuple[float, ...]]:
    """The vehicle's poses the browser is sent, read until there are ``n`` (or ``timeout`` [s])."""
    poses: list[tuple[float, ...]] = []
    deadline = time.monotonic() + timeout
    while len(poses) < n and time.monotonic() < deadline:
        poses += [tuple(m["position"]) for _, msgs in browser.frames(0.5) for m in msgs
                  if m["type"] == "SetPositionMessage" and m.get("name") == "/vehicle"]
    return poses


def test_the_vehicle_pose_streams_while_playing(live_viewer):
    """While the flight plays, the viewer is sent the vehicle's pose again and again, and the
    poses move. (How often per second is a speed figure: benchmarks/bench_load.py measures it.)"""
    session, viewer = live_viewer
    browser = Browser(viewer.url)
    try:
        browser.messages(0.7)  # the scene replay
        session.play()
        poses = _vehicle_poses(browser, 10)
        assert len(poses) >= 10, f"{len(poses)} vehicle poses in 30 s of play"
        assert len(set(poses)) > 1, "the vehicle's pose never changed while playing"
    finally:
        browser.close()


def test_an_injected_drag_moves_the_obstacle_in_the_session(live_viewer):
    session, viewer = live_viewer
    browser = Browser(viewer.url)
    try:
        browser.messages(0.7)
        assert "/obstacles/O2" in viewer.server.scene._handle_from_transform_controls_name
        version = session.state().version
        name = "/obstacles/O2"
        browser.send({"type": "TransformControlsDragStartMessage", "name": name, "owner": ""})
        for k in range(1, 6):
            browser.send({"type": "TransformControlsUpdateMessage", "name": name,
                          "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [12.0 + k, 14.0 - k, 10.0],
                          "owner": ""})
            browser.messages(0.05)
        browser.send({"type": "TransformControlsDragEndMessage", "name": name, "owner": ""})
        end = time.monotonic() + 2.0
        while time.monotonic() < end and session.scenario.obstacle("O2").position != (17.0, 9.0, 10.0):
            browser.messages(0.05)
        assert session.scenario.obstacle("O2").position == (17.0, 9.0, 10.0)
        st = session.state()
        assert st.version > version
        assert st.obstacle("O2").position == (17.0, 9.0, 10.0)
        # The guidance sees the moved obstacle at its next control period.
        session.step(1)
        x, y, _ = session.state().position
        expected = math.hypot(17.0 - x, 9.0 - y)
        assert session.state().obstacle("O2").distance == pytest.approx(expected, abs=0.05)
    finally:
        browser.close()


def test_a_drag_onto_the_vehicle_is_refused_and_snaps_back_not_a_crash(live_viewer):
    session, viewer = live_viewer
    browser = Browser(viewer.url)
    try:
        browser.messages(0.5)
        x, y, z = session.state().position
        before = session.scenario.obstacle("O3").position
        version = session.state().version
        name = "/obstacles/O3"
        browser.send({"type": "TransformControlsDragStartMessage", "name": name, "owner": ""})
        browser.send({"type": "TransformControlsUpdateMessage", "name": name, "wxyz": [1.0, 0.0, 0.0, 0.0],
                      "position": [x + 0.3, y, z], "owner": ""})
        browser.send({"type": "TransformControlsDragEndMessage", "name": name, "owner": ""})
        gizmo = viewer.scene.obstacles["O3"].gizmo
        end = time.monotonic() + 5.0
        said = False
        while time.monotonic() < end:
            said = said or any("onto the vehicle" in str(m) for m in browser.messages(0.05))
            if said and all(abs(float(a) - b) < 1e-9 for a, b in zip(gizmo.position, before, strict=True)):
                break
        # refused: the obstacle stays where it was, the browser is told why, the gizmo is back
        assert said
        assert session.scenario.obstacle("O3").position == before
        assert session.state().version == version
        assert all(abs(float(a) - b) < 1e-9 for a, b in zip(gizmo.position, before, strict=True))
        # the viewer goes on: just ahead of the vehicle (too close to stop) it is a collision
        put_just_ahead(session, "O3")
        for _ in range(30):
            st = session.step(1)
            if st.outcome == "collided":
                break
        assert st.obstacle("O3").colliding or "collision" in [e.type for e in st.events]
        texts = [m for m in browser.messages(0.8) if m["type"] == "GuiUpdateMessage"]
        assert any("COLLISION" in str(m) for m in texts)
        # The flight has ended (paused at its outcome); Play flies it again from the start.
        assert st.outcome == "collided" and not st.playing
        again = session.play()
        assert again.epoch == st.epoch + 1 and again.outcome is None
        browser.messages(0.3)
        session.pause()
        assert session.state().t > 0.0 and session.state().epoch == again.epoch
    finally:
        browser.close()


def test_two_browsers_at_once_and_a_reconnect_get_the_whole_scene(live_viewer):
    session, viewer = live_viewer
    expected = {"/vehicle", "/obstacles/O1", "/obstacles/O1/boundary", "/obstacles/O1/body",
                "/obstacles/O3", "/guidance/cones/O1", "/guidance/tangents", "/guidance/tracked",
                "/vehicle_plane/detect", "/vehicle_plane/active", "/vehicle_plane/velocity",
                "/target", "/start", "/grid"}
    a = Browser(viewer.url)
    b = Browser(viewer.url)
    try:
        assert expected <= _created(a.messages(1.0))
        assert expected <= _created(b.messages(0.3))
        session.play()
        a.messages(0.2)
        assert len(set(_vehicle_poses(a, 10))) > 1  # both are sent the moving vehicle
        assert len(set(_vehicle_poses(b, 10))) > 1
        assert len(viewer.server.get_clients()) == 2
    finally:
        a.close()
    b.close()
    # An obstacle added while nobody watched is in the replay of a browser that comes back.
    session.add_obstacle((3.0, 20.0, 10.0), 1.0, obstacle_id="late")
    time.sleep(0.3)
    c = Browser(viewer.url)
    try:
        created = _created(c.messages(1.0))
        assert expected | {"/obstacles/late", "/obstacles/late/boundary"} <= created
    finally:
        c.close()


def test_a_refused_drag_is_said_and_the_gizmo_goes_back(live_viewer):
    session, viewer = live_viewer
    browser = Browser(viewer.url)
    try:
        browser.messages(0.7)
        target = session.scenario.target
        inside_o1 = [8.5, 15.0, 10.0]
        browser.send({"type": "TransformControlsDragStartMessage", "name": "/target", "owner": ""})
        browser.send({"type": "TransformControlsUpdateMessage", "name": "/target",
                      "wxyz": [1.0, 0.0, 0.0, 0.0], "position": inside_o1, "owner": ""})
        browser.send({"type": "TransformControlsDragEndMessage", "name": "/target", "owner": ""})
        messages = browser.messages(1.0)
        assert session.scenario.target == target
        back = [m for m in messages if m["type"] == "SetPositionMessage" and m.get("name") == "/target"]
        assert back and tuple(back[-1]["position"]) == pytest.approx(target)
        assert any(m["type"] == "NotificationShowMessage" and "boundary sphere" in str(m) for m in messages)
        assert "target" in viewer.panel.status.content and "boundary sphere" in viewer.panel.status.content
    finally:
        browser.close()


def _render_request(browser: Browser, seconds: float) -> dict | None:
    """The server's request for a render, if one comes within ``seconds``."""
    for _, msgs in browser.frames(seconds):
        for m in msgs:
            if m.get("type") == "GetRenderRequestMessage":
                return m
    return None


def _draw(browser: Browser, request: dict) -> None:
    """Answer a render request, as a browser does once it has drawn the scene."""
    import imageio.v3 as iio
    import numpy as np

    jpeg = iio.imwrite("<bytes>", np.zeros((request["height"], request["width"], 3), np.uint8),
                       extension=".jpeg")
    browser.send({"type": "GetRenderResponseMessage", "payload": jpeg, "render_uuid": request["render_uuid"]})


def test_the_first_browser_that_draws_starts_a_paused_flight(scenario_dir):
    from conftest import free_port

    from quadavoid_app.scenario_io import load_scenario
    from quadavoid_app.session import LiveSession
    from quadavoid_app.viewer import Viewer

    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    viewer = Viewer(session, port=free_port(), scenario_dir=scenario_dir, autoplay=True)
    viewer.start()
    session.start()
    try:
        time.sleep(0.3)
        assert not session.state().playing and session.state().t == 0.0  # nobody watching yet
        first = Browser(viewer.url)
        # connected, its camera sent, but nothing drawn yet: the clock waits (it started at the
        # connection, and a fresh browser first showed the scene at 20.4 s, already arrived)
        request = _render_request(first, 10.0)
        assert request is not None
        first.messages(0.5)
        assert not session.state().playing and session.state().t == 0.0
        _draw(first, request)
        deadline = time.monotonic() + 10
        while not session.state().playing and time.monotonic() < deadline:
            time.sleep(0.02)
        assert session.state().playing
        session.pause()
        second = Browser(viewer.url)  # only the first drawn frame plays
        assert _render_request(second, 1.0) is None
        assert not session.state().playing
        first.close()
        second.close()
    finally:
        session.stop()
        viewer.stop()


def test_the_ghost_goes_over_the_wire_beside_the_vehicle(live_viewer):
    session, viewer = live_viewer  # playing the paper's three obstacles
    browser = Browser(viewer.url)
    try:
        browser.messages(1.0)
        session.set_ghost("vo")  # as PUT /api/session/ghost does: both start again, paused
        session.set_time_scale(4.0)
        session.play()
        messages = browser.messages(3.0)
        poses = {name: [m["position"] for m in messages
                        if m["type"] == "SetPositionMessage" and m.get("name") == name]
                 for name in ("/vehicle", "/ghost")}
        assert len(poses["/ghost"]) >= 20 and len(poses["/vehicle"]) >= 20
        created = _created(messages)
        assert "/ghost_trail/open" in created, sorted(created)  # its trail, drawn as it flies
        session.pause()
        st = session.state()
        last = browser.messages(0.5)
        ghost = [m["position"] for m in messages + last
                 if m["type"] == "SetPositionMessage" and m.get("name") == "/ghost"][-1]
        assert math.dist(ghost, st.ghost.position) < 0.2  # what the browser was last told
        assert math.dist(st.ghost.position, st.position) > 0.5  # vo and the paper's law part ways
    finally:
        browser.close()
    # a browser that comes later gets the ghost and its trail in the scene's replay
    late = Browser(viewer.url)
    try:
        created = _created(late.messages(1.0))
        assert {"/ghost", "/ghost/label", "/vehicle_plane/law"} <= created
        assert any(name.startswith("/ghost_trail/") for name in created)
    finally:
        late.close()
