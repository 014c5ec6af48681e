"""The viewer's gate on a real port: the favicon, viser's page with our key script, and the key
reports it sends (Escape deselects), under the same checks as everything else on that port."""

from __future__ import annotations

import warnings

import httpx
import pytest
from conftest import free_port

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from quadavoid_app.api import create_app
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.security import AccessPolicy
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore
from quadavoid_app.viewer import Viewer
from quadavoid_app.viewer.gate import KEY_PATH
from quadavoid_app.viewer.gui import NOTHING
from quadavoid_app.viewer.scene import handles_shown

EVIL = "http://evil.example"


@pytest.fixture
def viewer(scenario_dir):
    session = LiveSession(load_scenario("paper-multi-18-24", scenario_dir))
    v = Viewer(session, port=free_port(), scenario_dir=scenario_dir)
    v.start()
    yield v
    v.stop()


def _select(viewer: Viewer, which: str) -> None:
    viewer.panel.selected.value = which
    assert viewer.wait_drawn()
    assert viewer.scene.selected == which and handles_shown(viewer.scene.obstacles[which].gizmo)


def test_the_viewer_port_serves_the_api_ports_favicon(viewer, scenario_dir, tmp_path):
    store = RunStore.open(tmp_path / "data")
    app = create_app(viewer.session, scenario_dir=scenario_dir, store=store)
    with TestClient(app, base_url="http://127.0.0.1") as api:
        expected = api.get("/favicon.ico")
    store.close()
    assert expected.status_code == 200
    r = httpx.get(viewer.url + "/favicon.ico")
    assert r.status_code == 200
    assert r.headers["content-type"] == "image/x-icon"
    assert r.content == expected.content and len(r.content) > 100
    head = httpx.head(viewer.url + "/favicon.ico")
    assert head.status_code == 200 and head.content == b""
    assert httpx.post(viewer.url + "/favicon.ico").status_code == 405
    assert httpx.get(viewer.url + "/favicon.ico", headers={"host": "evil.example"}).status_code == 400


@pytest.mark.parametrize("encoding", ["gzip, deflate", None])
def test_the_page_is_vipers_with_our_key_script(viewer, encoding):
    headers = {"accept-encoding": encoding} if encoding else {"accept-encoding": "identity"}
    r = httpx.get(viewer.url + "/", headers=headers)
    assert r.status_code == 200
    assert int(r.headers["content-length"]) == len(r.content)
    page = r.text
    assert '<div id="root">' in page and "<title>Viser</title>" in page  # viser's own page, whole
    head = page[:page.index("</head>")]
    assert f'fetch("{KEY_PATH}"' in head and '["Escape"]' in head
    assert '<link rel="icon" href="/favicon.ico">' in head
    assert page.count(KEY_PATH) == 1


def test_escape_reported_by_the_page_deselects(viewer):
    _select(viewer, "O2")
    r = httpx.post(viewer.url + KEY_PATH, json={"key": "Escape"}, headers={"origin": viewer.url})
    assert r.status_code == 204
    assert viewer.wait_drawn()
    assert viewer.panel.selected.value == NOTHING and viewer.scene.selected is None
    assert not any(handles_shown(n.gizmo) for n in viewer.scene.obstacles.values())


@pytest.mark.parametrize("body, status, words", [
    (b'{"key": "F1"}', 400, "key: 'F1' is not a key the viewer answers (Escape)"),
    (b'{"key": 27}', 400, "key: 27 is not"),
    (b"{}", 400, "key: missing"),
    (b'["Escape"]', 400, "key: missing"),
    (b"Escape", 400, "not JSON"),
    (b'{"key": "' + b"x" * 2000 + b'"}', 413, "at most 1024 bytes"),
])
def test_a_bad_key_report_is_refused_with_its_reason(viewer, body, status, words):
    _select(viewer, "O1")
    r = httpx.post(viewer.url + KEY_PATH, content=body, headers={"content-type": "application/json"})
    assert r.status_code == status
    assert words in r.json()["detail"]
    assert viewer.wait_drawn()
    assert viewer.panel.selected.value == "O1"  # nothing changed
    assert httpx.get(viewer.url + "/favicon.ico").status_code == 200  # and it goes on serving


def test_key_reports_obey_the_ports_rules(viewer):
    _select(viewer, "O1")
    r = httpx.post(viewer.url + KEY_PATH, json={"key": "Escape"}, headers={"origin": EVIL})
    assert r.status_code == 403 and "may not control this server" in r.json()["detail"]
    r = httpx.post(viewer.url + KEY_PATH, json={"key": "Escape"}, headers={"host": "evil.example"})
    assert r.status_code == 400
    r = httpx.get(viewer.url + KEY_PATH)
    assert r.status_code == 405 and r.headers["allow"] == "POST"
    assert viewer.wait_drawn()
    assert viewer.panel.selected.value == "O1"


def test_with_a_token_a_key_report_needs_it(scenario_dir):
    session = LiveSession(load_scenario("paper-multi-18-24", scenario_dir))
    v = Viewer(session, port=0, scenario_dir=scenario_dir,
               policy=AccessPolicy.for_server("127.0.0.1", token="s3cret"))
    v.start()
    try:
        _select(v, "O3")
        url = v.url + KEY_PATH
        assert httpx.post(url, json={"key": "Escape"}).status_code == 401
        assert httpx.get(v.url + "/favicon.ico").status_code == 401
        assert v.wait_drawn() and v.panel.selected.value == "O3"
        own = {"cookie": "quadavoid_token=s3cret", "origin": v.url}
        r = httpx.post(url, json={"key": "Escape"}, headers=own)
        assert r.status_code == 204
        assert v.wait_drawn() and v.panel.selected.value == NOTHING
    finally:
        v.stop()
