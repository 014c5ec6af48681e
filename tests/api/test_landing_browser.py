"""The landing page in a real browser (Playwright, Debian's Chromium) on a real uvicorn server.

Lists the scenarios, runs one headless with the button, draws the paper's
figures as interactive plots (a mouse drag zooms), offers the downloads,
loads a scenario into the live session, and never reaches past the server
(the page works offline). Leaves test-artifacts/landing.png.
"""

from __future__ import annotations

import csv
import io
import time

import pytest

from quadavoid_app.api import create_app
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.server import BackgroundServer
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

pytestmark = pytest.mark.browser

PLOTS = ["path", "path3d", "distance", "yawrate", "alphabeta", "e", "speed", "attitude"]
VIEWER_URL = "http://127.0.0.1:8089"


@pytest.fixture
def served(tmp_path, scenario_dir):
    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store, viewer_url=VIEWER_URL)
    server = BackgroundServer(app).start()
    yield server, session
    server.stop()
    store.close()


@pytest.fixture
def page(browser, served):
    server, _ = served
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    pg = context.new_page()
    pg.outside: list[str] = []
    pg.errors: list[str] = []

    def route(r):
        if r.request.url.startswith(server.url + "/"):
            r.continue_()
        else:
            pg.outside.append(r.request.url)
            r.abort()

    pg.route("**/*", route)
    pg.on("console", lambda m: pg.errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    yield pg
    context.close()


def _plot_data_length(pg, plot: str, trace: int = 0) -> int:
    return pg.evaluate(f"document.getElementById('plot-{plot}').data[{trace}].x.length")


def test_landing_page_runs_and_plots(page, served, artifacts_dir):
    server, session = served
    t0 = time.perf_counter()
    page.goto(server.url + "/")
    page.wait_for_selector('#scenarios tbody tr[data-name="paper-single-left"]')
    names = page.eval_on_selector_all("#scenarios tbody tr", "rows => rows.map(r => r.dataset.name)")
    assert {"paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"} <= set(names)
    page.wait_for_selector("#viewer-link", state="visible")  # filled from /api/health, in parallel
    assert page.get_attribute("#viewer-link", "href") == VIEWER_URL
    assert page.get_attribute("#docs-link", "href") == "/docs"
    load_s = time.perf_counter() - t0

    # Run one headless with the button
    t0 = time.perf_counter()
    page.click('#scenarios tbody tr[data-name="paper-single-left"] button.run')
    page.wait_for_selector('body[data-state="ready"]', timeout=30_000)
    run_s = time.perf_counter() - t0
    assert page.text_content('#summary [data-field="outcome"] dd') == "arrived"
    types = page.eval_on_selector_all("#events tbody tr", "rows => rows.map(r => r.dataset.type)")
    assert types == ["detect", "activate", "leave_cone", "complete", "arrive"]
    assert page.text_content('#events tbody tr[data-type="activate"] td:nth-child(4)') == "left"

    # The paper's figures, drawn by plotly in the page
    for plot in PLOTS:
        assert page.locator(f"#plot-{plot} .main-svg").count() >= 1, plot
    run_id = page.text_content("#run-id")
    traj = page.evaluate("window.currentRun.traj")
    assert _plot_data_length(page, "path") == traj["samples"] > 500
    assert page.evaluate("document.getElementById('plot-distance').data.length") == 1  # one obstacle
    assert page.evaluate("document.getElementById('plot-path').layout.shapes.length") == 2  # body + boundary

    # Interactive: a mouse drag on the speed plot zooms its time axis
    drag = page.locator("#plot-speed .nsewdrag").first
    drag.scroll_into_view_if_needed()
    box = drag.bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + 0.3 * box["width"], y)
    page.mouse.down()
    page.mouse.move(box["x"] + 0.5 * box["width"], y, steps=8)
    page.mouse.up()
    page.wait_for_function("document.getElementById('plot-speed').layout.xaxis.autorange === false")
    lo, hi = page.evaluate("document.getElementById('plot-speed').layout.xaxis.range")
    assert 0 < lo < hi < traj["rows"][-1][0]

    # Downloads: the CSV link gives the documented columns
    href = page.get_attribute("#csv-link", "href")
    assert href == f"/api/runs/{run_id}/trajectory?format=csv"
    text = page.request.get(server.url + href).text()
    header = next(csv.reader(io.StringIO(text)))
    assert header[:18] == ["t", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "speed", "yaw_rate",
                           "mode", "obstacle", "alpha", "beta", "e", "clearance"]

    # Another sampling rate redraws from the replayed run
    page.select_option("#rate", "10")
    page.wait_for_function("window.currentRun && window.currentRun.traj.rate === 10")
    page.wait_for_selector('body[data-state="ready"]')
    assert _plot_data_length(page, "path") == page.evaluate("window.currentRun.traj.samples") < 300

    # The recent runs list, and a link to a run survives a reload
    page.wait_for_selector(f'#recent tbody tr[data-id="{run_id}"]')
    page.screenshot(path=str(artifacts_dir / "landing.png"), full_page=True)
    page.goto(f"{server.url}/#run={run_id}")
    page.wait_for_selector('body[data-state="ready"]')
    assert page.text_content("#run-id") == run_id

    # Fly live: the live session loads and plays it
    page.click('#scenarios tbody tr[data-name="paper-multi-18-24"] button.live')
    page.wait_for_function("document.getElementById('status').textContent.includes('live session')")
    assert session.scenario.name == "paper-multi-18-24" and session.state().playing
    session.pause()

    assert page.outside == [], page.outside  # nothing fetched from outside: works offline
    assert page.errors == [], page.errors
    print(f"\nlanding page: loaded in {load_s:.2f} s, run + 8 plots in {run_s:.2f} s")


def test_landing_page_reports_api_errors(page, served, scenario_dir):
    server, _ = served
    (scenario_dir / "broken.json").write_text("{")
    page.goto(server.url + "/")
    page.wait_for_selector('#scenarios tbody tr[data-name="broken"]')
    assert "broken" in page.text_content('#scenarios tbody tr[data-name="broken"]')
    assert page.locator('#scenarios tbody tr[data-name="broken"] button').count() == 0
    page.goto(server.url + "/#run=0123456789ab")
    page.wait_for_selector('body[data-state="error"]')
    assert "404" in page.text_content("#status")
    assert page.outside == []


def test_api_docs_render_offline(page, served):
    server, _ = served
    page.goto(server.url + "/docs")
    page.wait_for_selector(".swagger-ui .info .title", timeout=20_000)
    assert "quadavoid" in page.inner_text(".swagger-ui .info .title")
    page.wait_for_selector(".opblock-summary-path", timeout=10_000)
    paths = [t.replace("\u200b", "") for t in page.locator(".opblock-summary-path").all_inner_texts()]
    assert "/api/runs" in paths and "/api/session/obstacles/{obstacle_id}" in paths
    assert not page.outside, page.outside


def _nice(step: float) -> bool:
    """1, 2, 2.5 or 5 times a power of ten."""
    import math

    e = math.floor(math.log10(step))
    m = step / 10 ** e
    return any(abs(m - n) < 1e-6 for n in (1.0, 2.0, 2.5, 5.0, 10.0))


def test_figures_toolbar_ticks_and_replay(page, served):
    server, session = served
    page.goto(server.url + "/")
    page.wait_for_selector('#scenarios tbody tr[data-name="paper-single-left"]')
    page.click('#scenarios tbody tr[data-name="paper-single-left"] button.run')
    page.wait_for_selector('body[data-state="ready"]', timeout=30_000)
    run_id = page.text_content("#run-id")
    # The toolbar shows on hover: it must not cover the figure's title.
    for plot in PLOTS:
        el = page.locator(f"#plot-{plot}")
        el.scroll_into_view_if_needed()
        el.hover()
        page.wait_for_selector(f"#plot-{plot} .modebar", state="visible")
        title = page.locator(f"#plot-{plot} .gtitle").bounding_box()
        bar = page.locator(f"#plot-{plot} .modebar").bounding_box()
        overlap = not (bar["x"] >= title["x"] + title["width"] or bar["x"] + bar["width"] <= title["x"]
                       or bar["y"] >= title["y"] + title["height"] or bar["y"] + bar["height"] <= title["y"])
        assert not overlap, plot
    # The yaw axis has ticks of its own, at round numbers.
    labels = page.locator("#plot-attitude .y2tick text").all_text_contents()
    ticks = [float(t.replace("\u2212", "-")) for t in labels]
    assert len(ticks) >= 3
    steps = {round(b - a, 6) for a, b in zip(ticks, ticks[1:], strict=False)}
    assert len(steps) == 1 and _nice(steps.pop()), ticks
    # Replay: the stored run, read-only, in the live session (the viewer's timeline scrubs it)
    page.wait_for_selector(f'#recent tbody tr[data-id="{run_id}"] button.replay')
    with page.expect_popup() as popup:
        page.click(f'#recent tbody tr[data-id="{run_id}"] button.replay')
    popup.value.close()
    page.wait_for_function("document.getElementById('status').textContent.includes('replaying')")
    st = session.state()
    assert st.replay == run_id and st.read_only and st.scenario == "paper-single-left"
    session.pause()
    assert page.outside == [VIEWER_URL + "/"] or page.outside == [], page.outside  # only the viewer's tab
    assert page.errors == [], page.errors


def test_redoc_renders_offline(page, served):
    server, _ = served
    page.goto(server.url + "/redoc")
    page.wait_for_selector("h1", timeout=30_000)
    page.wait_for_function("document.body.innerText.includes('/api/session/replay')", timeout=30_000)
    page.wait_for_timeout(1500)
    assert not page.outside, page.outside


def test_the_lists_do_not_wait_for_the_plotting_library_and_the_path_is_framed(browser, served):
    server, _ = served
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    pg = context.new_page()
    held: list = []

    def hold_plotly(route):
        held.append(route)  # answered only once the lists have shown

    pg.route("**/vendor/plotly.min.js", hold_plotly)
    try:
        pg.goto(server.url + "/", wait_until="commit")
        # before: plotly.js (3.5 MB) was a deferred script, and the page's requests waited for it:
        # "loading…" for seconds on a busy server; here it would wait for ever
        pg.wait_for_selector('#scenarios tbody tr[data-name="paper-single-left"]', timeout=60_000)
        pg.wait_for_selector("#viewer-link", state="visible", timeout=60_000)
        assert held, "the page asks for plotly.js beside its data"
        release = list(held)
        pg.route("**/vendor/plotly.min.js", lambda route: route.continue_())  # from now on
        for route in release:
            route.continue_()
        pg.click('#scenarios tbody tr[data-name="paper-single-left"] button.run')
        pg.wait_for_selector('body[data-state="ready"]', timeout=60_000)
        xs = pg.evaluate("window.currentRun.traj.rows.map(r => r[1])")
        x_range = pg.evaluate("document.getElementById('plot-path')._fullLayout.xaxis.range")
        y_range = pg.evaluate("document.getElementById('plot-path')._fullLayout.yaxis.range")
        scenario = pg.evaluate("window.currentRun.scenario")
        ob = scenario["obstacles"][0]
        reach = ob["radius"] + scenario["vehicle"]["radius"]
        lo = min(min(xs), ob["position"][0] - reach, scenario["start"]["position"][0])
        hi = max(max(xs), ob["position"][0] + reach, scenario["target"]["position"][0])
        # framed: all of it shown, and little else (before: -20...40 for a path inside 0...20)
        assert x_range[0] <= lo and hi <= x_range[1]
        assert x_range[1] - x_range[0] < 1.3 * (hi - lo), (x_range, lo, hi)
        assert y_range[0] <= min(r[2] for r in pg.evaluate("window.currentRun.traj.rows"))
        # at equal scales still: a metre is as long across as up
        ratio = pg.evaluate("""(() => { const l = document.getElementById('plot-path')._fullLayout;
            return (l.xaxis._length / (l.xaxis.range[1] - l.xaxis.range[0]))
                 / (l.yaxis._length / (l.yaxis.range[1] - l.yaxis.range[0])); })()""")
        assert abs(ratio - 1.0) < 0.02, ratio
    finally:
        context.close()
