"""The viewer in a real browser: Debian's Chromium (SwiftShader WebGL) driven by Playwright.

Loads the page, waits for the scene, takes a screenshot (left in
test-artifacts/viewer.png), checks that the canvas shows the scene and not an
empty page, downloads the trajectory with the panel's button, then drags an
obstacle's handle with the mouse and checks that the session's obstacle
moved. To find the handle on screen the test puts the browser's camera at a
known pose and projects the handle with the pose, field of view and canvas
size the browser reports back. Clicking an obstacle selects it, Escape
deselects it, and the handle's colours are not the states' colours.
"""

from __future__ import annotations

import colorsys
import math
import time

import matplotlib.image
import numpy as np
import pytest
from conftest import wait_until
from playwright.sync_api import Error as PlaywrightError

from quadavoid_app.viewer import COLLISION_COLOR, STATE_COLORS
from quadavoid_app.viewer.gui import NOTHING
from quadavoid_app.viewer.scene import HANDLE_SQUARE_AT, gizmo_scale, handles_shown

pytestmark = pytest.mark.browser


def _rotation(wxyz) -> np.ndarray:
    w, x, y, z = wxyz
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _project(camera, box, point) -> tuple[float, float]:
    """Page pixel of a world point, from the camera the browser reported (OpenCV: +z forward, +y down)."""
    r = _rotation(camera.wxyz)
    p_cam = r.T @ (np.asarray(point, float) - camera.position)
    assert p_cam[2] > 0, "point behind the camera"
    f = 0.5 * camera.image_height / math.tan(0.5 * camera.fov)
    u = f * p_cam[0] / p_cam[2] + 0.5 * camera.image_width
    v = f * p_cam[1] / p_cam[2] + 0.5 * camera.image_height
    sx = box["width"] / camera.image_width
    sy = box["height"] / camera.image_height
    return box["x"] + u * sx, box["y"] + v * sy


def _connect(page, viewer):
    """Open the viewer in ``page`` and wait until the server lists the browser; its client."""
    page.goto(viewer.url)
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')", timeout=30_000)
    wait_until(lambda: len(viewer.server.get_clients()) == 1, what="the browser to be listed")
    return next(iter(viewer.server.get_clients().values()))


def _open(browser, viewer, **page_options):
    """A new page on the viewer, connected, its camera reported, its notifications closed."""
    page = browser.new_page(viewport={"width": 1200, "height": 760}, **page_options)
    client = _connect(page, viewer)
    wait_until(lambda: client.camera.image_width > 0, what="the browser's camera")
    for close in page.locator(".mantine-Notification-closeButton").all():
        try:
            close.click(timeout=3000)
        except PlaywrightError:  # closed on its own meanwhile
            pass
    return page, client


def _from_above(client) -> bool:
    """The browser reports its camera straight above the scene (the Top-down preset)."""
    eye, look = np.array(client.camera.position), np.array(client.camera.look_at)
    return eye[2] - look[2] > 10.0 and float(np.hypot(*(eye - look)[:2])) < 0.2


def test_page_renders_the_scene_and_a_mouse_drag_moves_an_obstacle(browser, live_viewer, artifacts_dir):
    session, viewer = live_viewer
    session.step(600)  # 6 s: avoiding O1, all three cones drawn
    viewer.panel.vehicle_scale.value = 3.0
    assert viewer.wait_drawn()
    page, client = _open(browser, viewer, accept_downloads=True)
    try:
        shot = artifacts_dir / "viewer.png"
        box = page.locator("canvas").first.bounding_box()
        top, left = int(box["y"]), int(box["x"])

        def canvas_now() -> np.ndarray:
            page.screenshot(path=str(shot))
            img = matplotlib.image.imread(str(shot))[..., :3]
            # The left 60 % of the canvas: the control panel floats over the right.
            return img[top:top + int(box["height"]), left:left + int(0.6 * box["width"])]

        # SwiftShader draws the first frames slowly, more so on a loaded machine: look again
        # for a while before calling the canvas blank.
        end = time.monotonic() + 15.0
        canvas = canvas_now()
        while canvas.std() <= 0.05 and time.monotonic() < end:
            time.sleep(1.0)
            canvas = canvas_now()
        assert canvas.std() > 0.05, "the canvas is blank"
        colours = np.unique((canvas[::3, ::3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
        assert len(colours) > 200, "too few colours for a rendered 3D scene"
        # Somewhere a boundary sphere shows the colour of its state (tracked: red).
        red = np.array(STATE_COLORS["tracked"]) / 255.0
        assert (np.abs(canvas - red).max(axis=2) < 0.25).sum() > 50

        # The download button hands the browser the trajectory as a CSV file.
        with page.expect_download(timeout=15_000) as download:
            page.get_by_text("Download trajectory (CSV)").click()
        csv_text = open(download.value.path(), encoding="utf-8").read()
        assert download.value.suggested_filename == "paper-multi-18-24-trajectory.csv"
        assert csv_text.startswith("t,x,y,z,")
        assert len(csv_text.splitlines()) == len(session.trajectory()) + 1

        # A known camera: above and south of O3, looking at it.
        o3 = np.array(session.scenario.obstacle("O3").position)
        _aim(client, o3 + (0.0, -7.0, 16.0), o3)
        viewer.panel.selected.value = "O3"  # handles are drawn on the selected object only
        assert viewer.wait_drawn()
        time.sleep(1.5)
        box = page.locator("canvas").first.bounding_box()
        s = gizmo_scale(session.state().obstacle("O3").boundary_radius)
        grab = o3 + (HANDLE_SQUARE_AT * s, HANDLE_SQUARE_AT * s, 0.0)  # the handle square's centre
        x0, y0 = _project(client.camera, box, grab)
        x1, y1 = _project(client.camera, box, grab + (3.0, 0.0, 0.0))
        page.screenshot(path=str(artifacts_dir / "viewer-before-drag.png"))
        page.mouse.move(x0, y0)
        page.mouse.down()
        for k in range(1, 9):
            page.mouse.move(x0 + (x1 - x0) * k / 8, y0 + (y1 - y0) * k / 8)
        time.sleep(0.3)
        page.mouse.up()
        wait_until(lambda: session.scenario.obstacle("O3").position[0] > o3[0] + 1.0, timeout=5.0,
              what="the obstacle to move")
        moved = np.array(session.scenario.obstacle("O3").position)
        assert moved[0] == pytest.approx(o3[0] + 3.0, abs=0.8)
        assert moved[1] == pytest.approx(o3[1], abs=0.5)  # the square follows the mouse in the plane
        assert moved[2] == pytest.approx(o3[2])  # dragging keeps the height
        # The scene shows the moved obstacle, and the guidance uses it at its next period.
        session.step(1)
        assert viewer.wait_drawn()
        assert np.allclose(viewer.scene.obstacles["O3"].gizmo.position, moved, atol=1e-6)
        assert session.state().obstacle("O3").position == tuple(moved)
        time.sleep(1.0)
        page.screenshot(path=str(artifacts_dir / "viewer-after-drag.png"))
    finally:
        page.close()


def test_timeline_slider_and_camera_preset_in_the_browser(browser, live_viewer, artifacts_dir):
    session, viewer = live_viewer
    session.pause()
    session.step(500)  # 5 s flown
    assert viewer.wait_drawn()
    page, client = _open(browser, viewer)
    try:
        # The time slider: focus its thumb and press Home, the start of the history.
        thumb = page.get_by_role("slider").filter(has=page.locator("[aria-valuemax]")).first
        sliders = page.locator("[role=slider]")
        found = None
        for k in range(sliders.count()):
            el = sliders.nth(k)
            if abs(float(el.get_attribute("aria-valuemax") or 0) - 5.0) < 0.02:
                found = el
                break
        assert found is not None, "no slider spanning the 5 s flown"
        del thumb
        found.focus()
        page.keyboard.press("Home")
        wait_until(lambda: session.state().cursor is not None and session.state().t < 0.5, timeout=10.0,
              what="the session to show the scrubbed time")
        assert viewer.wait_drawn()
        assert np.allclose(viewer.scene.vehicle.position, session.state().position)
        for _ in range(5):  # a frame (0.1 s) a press
            page.keyboard.press("ArrowRight")
            time.sleep(0.2)
        wait_until(lambda: session.state().cursor == pytest.approx(0.5),
                   what="the arrow keys to scrub forward")
        assert session.state().t == pytest.approx(0.5)
        # A camera preset: the browser reports its camera straight above the scene.
        page.get_by_role("button", name="Top-down").click()
        wait_until(lambda: _from_above(client), what="the browser's camera to look straight down")
        time.sleep(1.5)
        page.screenshot(path=str(artifacts_dir / "viewer-top-down.png"))
    finally:
        page.close()


def _pick(page, label: str, option: str) -> None:
    """Choose ``option`` in the panel's dropdown ``label``, as a user does: open it, click."""
    field = page.get_by_label(label, exact=True)
    field.scroll_into_view_if_needed(timeout=60_000)
    field.click(timeout=60_000)
    page.get_by_role("option", name=option, exact=True).click(timeout=60_000)


def _purple(img: np.ndarray) -> np.ndarray:
    """Mask of the purple pixels (the ghost's colour; the browser draws lines lighter than
    their sRGB value, so the hue is matched, not the value)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (b > g + 40) & (r > g + 25)


def test_law_picker_and_ghost_show_two_vehicles_whose_paths_diverge(browser, live_viewer, artifacts_dir):
    session, viewer = live_viewer  # the paper's three obstacles, O1 O2 O3, target (18, 24)
    session.pause()
    # the stuck rule waits five stuck windows without progress: at 4 s a window the
    # potential field held in the pocket is stuck at 27.5 s (at 20 s, at 107.5 s)
    session.set_controller(stuck_window=4.0)
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    try:
        client = _connect(page, viewer)
        _pick(page, "Law", "apf")
        wait_until(lambda: session.scenario.controller.law == "apf", what="the law picked in the browser")
        _pick(page, "Ghost law", "thanh2018")
        wait_until(lambda: session.ghost_law == "thanh2018", what="the ghost picked in the browser")
        st = session.state()
        assert st.t == 0.0 and st.ghost is not None and st.ghost.position == st.position
        session.set_time_scale(8.0)
        viewer.panel.vehicle_scale.value = 3.0
        page.get_by_role("button", name="Play").click()
        wait_until(lambda: session.state().ended, timeout=120.0, what="both vehicles to end their flights")
        st = session.state()
        assert viewer.wait_drawn()
        # the paper's law passes left of O1 to T; the potential field is held in the pocket
        # between the three spheres (see the table of laws, docs/clutter.md)
        assert st.ghost.outcome == "arrived" and st.outcome == "stuck"
        gap = float(np.hypot(*np.subtract(st.ghost.position, st.position)[:2]))
        assert gap > 5.0, gap
        page.get_by_role("button", name="Top-down").click()
        wait_until(lambda: _from_above(client), what="the browser's camera to look straight down")
        time.sleep(2.0)
        wait_until(lambda: "ghost · thanh2018" in page.inner_text("body"),
                   what="the readouts to name the ghost")
        text = page.inner_text("body")
        assert "vehicle · apf" in text and "law apf" in text
        page.get_by_text("vehicle · apf").scroll_into_view_if_needed(timeout=30_000)  # the readouts
        time.sleep(0.5)
        shot = artifacts_dir / "viewer-ghost.png"
        page.screenshot(path=str(shot))
        img = (matplotlib.image.imread(str(shot)) * 255).astype(np.uint8)
        # The ghost's trail is drawn in its own colour, where the session says the ghost flew:
        # its pixels lie round the ghost's path and away from the vehicle's.
        canvas = page.locator("canvas").first.bounding_box()
        ghost_px = np.argwhere(_purple(img))
        assert len(ghost_px) > 100, len(ghost_px)
        cam = client.camera
        traj, gtraj = session.trajectory(), session.ghost_trajectory()
        end_v = _project(cam, canvas, (traj.raw("x")[-1], traj.raw("y")[-1], traj.raw("z")[-1]))
        end_g = _project(cam, canvas, (gtraj.raw("x")[-1], gtraj.raw("y")[-1], gtraj.raw("z")[-1]))
        assert math.dist(end_v, end_g) > 20.0  # two vehicles, apart on screen
        d_ghost = np.hypot(ghost_px[:, 1] - end_g[0], ghost_px[:, 0] - end_g[1]).min()
        assert d_ghost < 15.0, d_ghost  # the ghost's trail reaches the ghost
    finally:
        page.close()


def _aim(client, eye, look) -> None:
    """Put the browser's camera at ``eye`` looking at ``look``.

    The setters change the server's copy at once; what counts is the browser's camera, which
    reports back: set the pose until the browser's reports keep it for a second."""
    def there() -> bool:
        cam = client.camera
        return bool(np.allclose(cam.position, eye, atol=0.05) and np.allclose(cam.look_at, look, atol=0.05))

    for _ in range(10):
        client.camera.position = tuple(eye)
        client.camera.look_at = tuple(look)
        time.sleep(1.0)
        if there():
            time.sleep(1.0)  # a report the browser sent before it took the pose may come late
            if there():
                return
    raise AssertionError("the browser's camera did not take the pose")


def _open_at_o3(browser, viewer):
    """A page on the viewer with the camera above and south of O3, looking at it."""
    page, client = _open(browser, viewer)
    o3 = np.array(viewer.session.scenario.obstacle("O3").position)
    _aim(client, o3 + (0.0, -5.0, 11.0), o3)
    return page, client, o3


def _canvas(page, path) -> np.ndarray:
    """The left 60 % of the canvas as RGB in [0, 1] (the control panel floats over the right)."""
    box = page.locator("canvas").first.bounding_box()
    page.screenshot(path=str(path))
    img = matplotlib.image.imread(str(path))[..., :3]
    top, left = int(box["y"]), int(box["x"])
    return img[top:top + int(box["height"]), left:left + int(0.6 * box["width"])]


def _settled_canvas(page, path, seconds=1.5) -> np.ndarray:
    """The canvas once two screenshots in a row agree (SwiftShader is slow under load)."""
    time.sleep(seconds)
    last = _canvas(page, path)
    for _ in range(10):
        time.sleep(0.5)
        now = _canvas(page, path)
        if np.abs(now - last).max() < 0.02:
            return now
        last = now
    return last


def _hue_gap(a: float, b: float) -> float:
    d = abs(a - b) % 360.0
    return min(d, 360.0 - d)


def _hue(rgb) -> float:
    return 360.0 * colorsys.rgb_to_hls(*(float(c) for c in rgb))[0]


def test_the_handle_does_not_share_a_hue_with_the_states(browser, live_viewer, artifacts_dir):
    """What the selection adds to the picture round O3's gizmo (its handle) is compared, pixel by
    pixel, with the colours of the obstacle states: at most 10 % of its colourful pixels are within
    25 deg of their hues (the axis arrows the gizmo had: 47 %)."""
    session, viewer = live_viewer
    session.pause()
    session.step(600)  # 6 s: O1 tracked, the others detected or threat
    assert viewer.wait_drawn()
    page, client, o3 = _open_at_o3(browser, viewer)
    try:
        page.mouse.move(5, 5)
        # Where the gizmo may draw (arrows reach one scale along x and y), on the canvas.
        box = page.locator("canvas").first.bounding_box()
        s = gizmo_scale(session.state().obstacle("O3").boundary_radius)
        corners = [_project(client.camera, box, o3 + (dx * s, dy * s, 0.0))
                   for dx in (-0.2, 1.2) for dy in (-0.2, 1.2)]
        origin = np.array([box["x"], box["y"]])
        (x0, y0), (x1, y1) = np.min(corners, axis=0) - origin, np.max(corners, axis=0) - origin
        for _attempt in range(3):  # the picture must be still but for the handle
            viewer.panel.selected.value = NOTHING
            assert viewer.wait_drawn()
            before = _settled_canvas(page, artifacts_dir / "viewer-handle-off.png")
            viewer.panel.selected.value = "O3"
            assert viewer.wait_drawn()
            after = _settled_canvas(page, artifacts_dir / "viewer-handle-on.png")
            changed = np.abs(after - before).max(axis=2) > 0.15
            window = np.zeros_like(changed)
            window[max(int(y0), 0):int(y1) + 1, max(int(x0), 0):int(x1) + 1] = True
            if (changed & ~window).sum() < 50:
                break
        else:
            raise AssertionError(f"the picture changed away from the handle: {(changed & ~window).sum()} px")
        assert (changed & window).sum() > 200, "the handle did not appear"
        pixels = after[changed & window]
        hls = np.array([colorsys.rgb_to_hls(*p) for p in pixels])
        colourful = pixels[(hls[:, 2] > 0.3) & (hls[:, 1] > 0.15) & (hls[:, 1] < 0.92)]
        assert len(colourful) > 100
        hues = np.array([_hue(p) for p in colourful])
        states = {name: _hue(np.array(c) / 255.0) for name, c in
                  {**STATE_COLORS, "collision": COLLISION_COLOR}.items() if name != "unseen"}
        near = {name: float(np.mean([_hue_gap(x, h) < 25.0 for x in hues])) for name, h in states.items()}
        assert max(near.values()) <= 0.10, (
            f"share of the handle's {len(hues)} colourful pixels within 25 deg of each state's hue: {near}; "
            f"handle hues (median) {np.median(hues):.0f} deg")
    finally:
        page.close()


def test_click_selects_and_escape_deselects_in_the_browser(browser, live_viewer, artifacts_dir):
    session, viewer = live_viewer
    session.pause()
    assert viewer.wait_drawn()
    page, client, o3 = _open_at_o3(browser, viewer)
    try:
        clicks = []
        viewer.server.scene.on_click()(lambda event: clicks.append(event.ray_origin))
        box = page.locator("canvas").first.bounding_box()
        for attempt in range(3):  # on a loaded machine the camera may still have moved
            page.mouse.move(*_project(client.camera, box, o3))  # over O3's boundary sphere, then a click
            time.sleep(0.3)
            page.mouse.down()
            time.sleep(0.1)
            page.mouse.up()
            try:
                wait_until(lambda: viewer.panel.selected.value == "O3", timeout=5.0,
                           what="the click to select O3")
                break
            except AssertionError:
                if attempt == 2:
                    raise AssertionError(f"no click selected O3; clicks seen from {clicks}") from None
                _aim(client, o3 + (0.0, -5.0, 11.0), o3)
        assert viewer.wait_drawn()
        assert handles_shown(viewer.scene.obstacles["O3"].gizmo)
        page.mouse.move(5, 5)
        selected = _settled_canvas(page, artifacts_dir / "viewer-selected.png")
        page.keyboard.press("Escape")
        wait_until(lambda: viewer.panel.selected.value == NOTHING, timeout=10.0, what="Escape to deselect")
        assert viewer.wait_drawn()
        assert not any(handles_shown(n.gizmo) for n in viewer.scene.obstacles.values())
        deselected = _settled_canvas(page, artifacts_dir / "viewer-deselected.png")
        assert (np.abs(selected - deselected).max(axis=2) > 0.15).sum() > 200, "the handle is still drawn"
        # Escape typed in a text field of the panel is the field's, not a deselect.
        viewer.panel.selected.value = "O3"
        assert viewer.wait_drawn()
        boxes = page.get_by_role("textbox")
        title = next(boxes.nth(k) for k in range(boxes.count())
                     if boxes.nth(k).input_value() == session.scenario.title)
        title.focus()
        page.keyboard.press("Escape")
        time.sleep(1.0)
        assert viewer.wait_drawn()
        assert viewer.panel.selected.value == "O3"
    finally:
        page.close()
