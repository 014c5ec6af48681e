"""A hostile page in a real browser (Playwright, Debian's Chromium) cannot control the server.

The server (API on one port, the 3D viewer behind its gate on another) and a
second little web server on a third port that serves a page which tries what
any site a user visits could: POST runs and play commands (as fetch with a
JSON type, as "simple" text/plain requests that need no preflight, as a
form), move an obstacle, and open the viewer's websocket. None of it may
take effect. The server's own landing page and viewer still work.
"""

from __future__ import annotations

import http.server
import threading

import pytest
from conftest import wait_until

from quadavoid_app.api import create_app
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.server import BackgroundServer
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

pytestmark = pytest.mark.browser

HOSTILE = """<!doctype html><html><body>
<iframe name="sink"></iframe>
<form id="f" method="POST" target="sink" enctype="text/plain" action="{api}/api/session/play">
  <input name='{{"x": "' value='"}}'>
</form>
<script>
const api = "{api}", viewer = "{viewer}";
window.results = {{}};
async function attempt(key, fn) {{
  try {{ const r = await fn(); window.results[key] = r && r.type === "opaque" ? "sent" : String(r.status); }}
  catch (e) {{ window.results[key] = "blocked"; }}
}}
(async () => {{
  const run = JSON.stringify({{name: "paper-single-left"}});
  await attempt("run_json", () => fetch(api + "/api/runs", {{method: "POST",
      headers: {{"content-type": "application/json"}}, body: run}}));
  await attempt("run_simple", () => fetch(api + "/api/runs", {{method: "POST", mode: "no-cors",
      headers: {{"content-type": "text/plain"}}, body: run}}));
  await attempt("play_simple", () => fetch(api + "/api/session/play", {{method: "POST", mode: "no-cors"}}));
  await attempt("move", () => fetch(api + "/api/session/obstacles/O1", {{method: "PUT",
      headers: {{"content-type": "application/json"}}, body: JSON.stringify({{position: [30, 30, 10]}})}}));
  const load = JSON.stringify({{name: "paper-multi-18-24", play: true}});
  await attempt("load_simple", () => fetch(api + "/api/session/load", {{method: "POST", mode: "no-cors",
      headers: {{"content-type": "text/plain"}}, body: load}}));
  document.getElementById("f").submit();
  window.results.ws = await new Promise((done) => {{
    const ws = new WebSocket(viewer.replace("http", "ws"), ["viser-v{version}"]);
    ws.onopen = () => done("open");
    ws.onerror = () => done("refused");
    setTimeout(() => done("timeout"), 8000);
  }});
  window.results.done = true;
}})();
</script></body></html>"""


class _Hostile(http.server.BaseHTTPRequestHandler):
    page = b""

    def do_GET(self):  # noqa: N802 - the http.server API
        self.send_response(200)
        self.send_header("Content-Type", "text/html; charset=utf-8")
        self.send_header("Content-Length", str(len(self.page)))
        self.end_headers()
        self.wfile.write(self.page)

    def log_message(self, *args):
        pass


@pytest.fixture
def served(tmp_path, scenario_dir):
    from quadavoid_app.viewer import Viewer

    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    store = RunStore.open(tmp_path / "data")
    viewer = Viewer(session, port=0, scenario_dir=scenario_dir)
    viewer.start()
    app = create_app(session, scenario_dir=scenario_dir, store=store, viewer_url=viewer.url)
    server = BackgroundServer(app).start()
    session.start()
    yield server, viewer, session, store
    server.stop()
    viewer.stop()
    session.stop()
    store.close()


def test_a_page_of_another_origin_cannot_control_the_server(browser, served):
    import viser

    server, viewer, session, store = served
    _Hostile.page = HOSTILE.format(api=server.url, viewer=viewer.url, version=viser.__version__).encode()
    hostile = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Hostile)
    threading.Thread(target=hostile.serve_forever, daemon=True).start()
    before = session.state()
    context = browser.new_context()
    try:
        page = context.new_page()
        page.goto(f"http://127.0.0.1:{hostile.server_address[1]}/")
        page.wait_for_function("window.results && window.results.done === true", timeout=30_000)
        results = page.evaluate("window.results")
        page.wait_for_timeout(500)  # the form post lands in its iframe
    finally:
        context.close()
        hostile.shutdown()
    # a preflighted request is stopped by the browser (no CORS here); a simple one reaches the
    # server, which refuses it: the page learns nothing either way, and nothing changes
    assert results["run_json"] == "blocked" and results["move"] == "blocked", results
    assert results["ws"] == "refused", results
    assert len(store) == 0
    after = session.state()
    assert not after.playing and after.version == before.version
    assert session.scenario.name == "paper-single-left"
    assert session.scenario.obstacles[0].position == before.obstacles[0].position
    assert len(viewer.server.get_clients()) == 0

    # the server's own pages still can
    context = browser.new_context()
    try:
        page = context.new_page()
        page.goto(server.url + "/")
        status = page.evaluate("""async () => {
            const r = await fetch("/api/runs", {method: "POST", headers: {"content-type": "application/json"},
                                                body: JSON.stringify({name: "paper-single-left"})});
            const m = await fetch("/api/session/obstacles/O1", {method: "PUT",
                headers: {"content-type": "application/json"},
                body: JSON.stringify({position: [9, 15, 10]})});
            return [r.status, m.status];
        }""")
        assert status == [201, 200]
        assert len(store) == 1 and session.scenario.obstacles[0].position == (9.0, 15.0, 10.0)
        page.goto(viewer.url + "/")
        wait_until(lambda: len(viewer.server.get_clients()) == 1, 60.0, "the viewer's own page to connect")
    finally:
        context.close()
