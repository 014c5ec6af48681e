"""The security model and bounded work: host names, origins, content types, the token, HEAD,
stalled and deep bodies, plain names, well-formed downloads, and the viewer's gate."""

from __future__ import annotations

import json
import socket
import warnings

import httpx
import pytest
import websockets.sync.client as ws_client
from websockets.exceptions import InvalidStatus

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from conftest import free_port

from quadavoid_app.api import create_app
from quadavoid_app.api.services import ApiLimits, attachment
from quadavoid_app.scenario_io import load_scenario, remove_leftover_saves
from quadavoid_app.security import AccessPolicy, host_name, is_loopback
from quadavoid_app.server import BackgroundServer
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

LOCAL = "http://127.0.0.1"
EVIL = "http://evil.example"


@pytest.fixture
def session(scenario_dir):
    return LiveSession(load_scenario("paper-single-left", scenario_dir))


@pytest.fixture
def store(tmp_path):
    s = RunStore.open(tmp_path / "data")
    yield s
    s.close()


def _client(app) -> TestClient:
    return TestClient(app, base_url=LOCAL, raise_server_exceptions=False)


@pytest.fixture
def client(session, store, scenario_dir):
    with _client(create_app(session, scenario_dir=scenario_dir, store=store)) as c:
        yield c


def test_host_names():
    assert host_name("[::1]:8000") == "::1" and host_name("LocalHost:80") == "localhost"
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5") and not is_loopback("example.org")


def test_a_foreign_host_name_is_refused(client, session):
    # DNS rebinding: evil.example now resolves to 127.0.0.1, and the page sends its own name
    for method, url, body in [("GET", "/api/session", None), ("GET", "/", None),
                              ("POST", "/api/runs", {"name": "paper-single-left"})]:
        r = client.request(method, url, json=body, headers={"host": "evil.example:8000"})
        assert r.status_code == 400, r.text
        assert "evil.example" in r.json()["detail"]
    assert client.get("/api/runs").json() == []
    for host in ["localhost:8000", "127.0.0.1:8000", "[::1]:8000"]:
        assert client.get("/api/health", headers={"host": host}).status_code == 200


def test_allowed_host_adds_a_name(session, store, scenario_dir):
    policy = AccessPolicy.for_server("127.0.0.1", ["quad.lab"])
    with _client(create_app(session, scenario_dir=scenario_dir, store=store, policy=policy)) as c:
        assert c.get("/api/health", headers={"host": "quad.lab:8000"}).status_code == 200
        assert c.get("/api/health", headers={"host": "other.lab:8000"}).status_code == 400


def test_a_page_of_another_origin_cannot_change_anything(client, session):
    before = session.state()
    attempts = [
        ("POST", "/api/runs", {"name": "paper-single-left"}),
        ("PUT", "/api/session/obstacles/O1", {"position": [30, 30, 10]}),
        ("POST", "/api/session/load", {"name": "paper-multi-18-24", "play": True}),
        ("POST", "/api/batches", {"base": "paper-single-left"}),
        ("POST", "/api/session/play", None),
        ("DELETE", "/api/scenarios/paper-single-left", None),
    ]
    for origin in [EVIL, "http://127.0.0.1:9999", "null"]:
        for method, url, body in attempts:
            r = client.request(method, url, json=body, headers={"origin": origin})
            assert r.status_code == 403, (origin, url, r.text)
    after = session.state()
    assert after.version == before.version and not after.playing
    assert client.get("/api/runs").json() == [] and client.get("/api/batches").json() == []
    assert client.get("/api/scenarios/paper-single-left").status_code == 200
    # reading is not a change: a GET with a foreign Origin still reads
    assert client.get("/api/session", headers={"origin": EVIL}).status_code == 200
    # the server's own pages and tools without an Origin may
    own = client.put("/api/session/obstacles/O1", json={"position": [9, 15, 10]},
                     headers={"origin": LOCAL})
    assert own.status_code == 200, own.text
    assert client.post("/api/session/play").status_code == 200


@pytest.mark.parametrize("ctype", ["text/plain", "application/x-www-form-urlencoded", "multipart/form-data"])
def test_simple_cross_site_bodies_are_415(client, session, ctype):
    # the three content types a page may POST anywhere without a preflight
    r = client.put("/api/session/obstacles/O1", content=b'{"position": [30, 30, 10]}',
                   headers={"content-type": ctype})
    assert r.status_code == 415, r.text
    assert session.scenario.obstacles[0].position != (30.0, 30.0, 10.0)


def test_the_token(session, store, scenario_dir):
    app = create_app(session, scenario_dir=scenario_dir, store=store,
                     policy=AccessPolicy.for_server("127.0.0.1", token="s3cret"))
    with _client(app) as c:
        r = c.get("/api/health")
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert c.get("/api/health", headers={"authorization": "Bearer wrong"}).status_code == 401
        assert c.get("/api/health", headers={"authorization": "Bearer s3cret"}).status_code == 200
        assert c.post("/api/session/play").status_code == 401
        assert not session.state().playing
        # the banner's link: once, then a cookie (and the token leaves the address bar)
        r = c.get("/?token=s3cret", follow_redirects=False)
        assert r.status_code == 303 and r.headers["location"] == "/"
        assert "HttpOnly" in r.headers["set-cookie"] and "SameSite=Strict" in r.headers["set-cookie"]
        assert c.get("/api/health").status_code == 200  # the client keeps the cookie
        assert c.post("/api/session/play").status_code == 200


def test_head_works_on_get_routes(client):
    client.post("/api/runs", json={"name": "paper-single-left"})
    run_id = client.get("/api/runs").json()[0]["id"]
    for url in ["/api/health", "/api/session", "/api/scenarios", "/api/scenarios/paper-single-left",
                "/api/runs", f"/api/runs/{run_id}", f"/api/runs/{run_id}/trajectory?format=csv",
                "/api/session/trajectory", "/api/batches", "/", "/openapi.json"]:
        get, head = client.get(url), client.head(url)
        assert head.status_code == get.status_code == 200, url
        assert head.content == b"", url
        assert head.headers["content-type"] == get.headers["content-type"], url
    assert client.head("/api/scenarios/nope").status_code == 404


def test_malformed_and_too_deep_json_are_422(client):
    for raw in [b'{"name": ', b"[" * 5000 + b"]" * 5000, b'{"name": "x", "overrides": ' + b'{"a": ' * 100
                + b"1" + b"}" * 101]:
        r = client.post("/api/runs", content=raw, headers={"content-type": "application/json"})
        assert r.status_code == 422, r.text[:200]
        assert r.json()["detail"].startswith("body")
    assert client.get("/api/health").status_code == 200


@pytest.mark.parametrize("url, body, field", [
    ("/api/session/time-scale", {"time_scale": True}, "time_scale"),
    ("/api/session/time-scale", {"time_scale": "1.5"}, "time_scale"),
    ("/api/session/target", {"position": [11, "23", 10]}, "position"),
    ("/api/session/obstacles/O1", {"radius": True}, "radius"),
    ("/api/session/step", {"periods": True}, "periods"),
    ("/api/session/step", {"periods": "3"}, "periods"),
    ("/api/session/load", {"name": "paper-single-left", "play": "yes"}, "play"),
])
def test_session_bodies_are_strict_about_numbers(client, session, url, body, field):
    method = "POST" if url.endswith(("step", "load")) else "PUT"
    before = session.state()
    r = client.request(method, url, json=body)
    assert r.status_code == 422, r.text
    assert field in r.json()["detail"]
    after = session.state()
    assert (after.version, after.t) == (before.version, before.t)


def test_names_with_a_trailing_newline_are_refused(client, session):
    doc = client.get("/api/scenarios/paper-single-left").json()
    r = client.put("/api/scenarios/bad%0A", json=dict(doc, name="bad\n"))
    assert r.status_code == 422, r.text
    r = client.post("/api/batches", json={"name": "sweep\n", "base": "paper-single-left"})
    assert r.status_code == 422 and "name" in r.json()["detail"]
    r = client.post("/api/session/obstacles", json={"id": "O9\n", "position": [30, 30, 10], "radius": 1})
    assert r.status_code == 422 and "id" in r.json()["detail"]
    assert [o.id for o in session.scenario.obstacles] == ["O1"]


def test_content_disposition_is_always_well_formed():
    assert attachment("run-3f9a.csv") == 'attachment; filename="run-3f9a.csv"'
    for nasty in ['a"b.csv', "a\nb.csv", "a\r\nSet-Cookie: x=1.csv", "é.csv", "", "a/b\\c.csv"]:
        value = attachment(nasty)
        inner = value.removeprefix('attachment; filename="').removesuffix('"')
        assert all(ch.isalnum() and ch.isascii() or ch in "._-" for ch in inner), value


def test_too_many_queued_batches_is_429(session, store, scenario_dir):
    app = create_app(session, scenario_dir=scenario_dir, store=store, max_queued_jobs=2)
    big = {"base": "paper-single-left", "grid": {"k1": [0.1 + 0.002 * i for i in range(150)]}}
    with _client(app) as c:
        first = c.post("/api/batches", json=big)
        second = c.post("/api/batches", json=big)
        assert first.status_code == second.status_code == 202
        third = c.post("/api/batches", json=big)
        assert third.status_code == 429, third.text
        assert int(third.headers["retry-after"]) > 0
        assert len(c.get("/api/batches").json()) == 2
        c.post(f"/api/batches/{second.json()['id']}/cancel")
        assert c.post("/api/batches", json={"base": "paper-single-left"}).status_code == 202
        for job in c.get("/api/batches").json():
            c.post(f"/api/batches/{job['id']}/cancel")


def test_a_stalled_body_is_408_and_the_server_goes_on(session, store, scenario_dir):
    app = create_app(session, scenario_dir=scenario_dir, store=store,
                     limits=ApiLimits(body_timeout=0.5))
    with BackgroundServer(app) as srv, socket.create_connection(("127.0.0.1", srv.port), timeout=10) as s:
        s.sendall(b"POST /api/runs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                  b"Content-Length: 100\r\n\r\n{\"name\": ")
        answer = b""
        while b"\r\n\r\n" not in answer:  # the body never comes: only the server's timeout answers
            chunk = s.recv(4096)
            if not chunk:
                break
            answer += chunk
        assert answer.startswith(b"HTTP/1.1 408"), answer
        assert httpx.get(srv.url + "/api/health").status_code == 200


def test_leftover_saves_are_removed(scenario_dir):
    left = scenario_dir / ".my-scene.k2j4h_9x.tmp"
    left.write_text("{half a fil")
    keep = [scenario_dir / "notes.tmp", scenario_dir / ".hidden"]
    for p in keep:
        p.write_text("x")
    assert remove_leftover_saves(scenario_dir) == [left]
    assert not left.exists() and all(p.exists() for p in keep)
    assert (scenario_dir / "paper-single-left.json").exists()


# --- the viewer's gate ---------------------------------------------------------------

@pytest.fixture
def gated_viewer(scenario_dir):
    from quadavoid_app.viewer import Viewer

    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    viewer = Viewer(session, port=0, scenario_dir=scenario_dir,
                    policy=AccessPolicy.for_server("127.0.0.1", token="s3cret"))
    viewer.start()
    yield viewer
    viewer.stop()


def _ws(viewer, **kw):
    import viser

    return ws_client.connect(f"ws://127.0.0.1:{viewer.port}", subprotocols=[f"viser-v{viser.__version__}"],
                             open_timeout=10, **kw)


def test_the_viewer_gate(gated_viewer):
    v = gated_viewer
    url = f"http://127.0.0.1:{v.port}"
    assert httpx.get(url + "/").status_code == 401
    r = httpx.get(url + "/?token=s3cret", follow_redirects=False)
    assert r.status_code == 303 and "quadavoid_token=s3cret" in r.headers["set-cookie"]
    cookie = {"cookie": "quadavoid_token=s3cret"}
    page = httpx.get(url + "/", headers=cookie)
    assert page.status_code == 200 and "<html" in page.text.lower()
    assert httpx.get(url + "/", headers={**cookie, "host": "evil.example"}).status_code == 400
    # the websocket: own origin with the token passes; a foreign origin or no token does not
    with _ws(v, additional_headers={**cookie, "origin": url}) as ws:
        assert ws.recv(timeout=10)
    for headers in [{**cookie, "origin": EVIL}, {**cookie, "origin": "http://127.0.0.1:1"}, {"origin": url}]:
        with pytest.raises(InvalidStatus) as info:
            _ws(v, additional_headers=headers)
        assert info.value.response.status_code in (401, 403)
        assert json.loads(info.value.response.body)["detail"]


def test_a_busy_viewer_port_is_one_clear_error(scenario_dir):
    from quadavoid_app.errors import QuadavoidError
    from quadavoid_app.viewer import Viewer

    port = free_port()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", port))
        taken.listen(1)
        viewer = Viewer(LiveSession(load_scenario("paper-single-left", scenario_dir)), port=port)
        with pytest.raises(QuadavoidError, match=f"127.0.0.1:{port}"):
            viewer.start()
        assert viewer.server is None
