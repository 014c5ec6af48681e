"""Concurrent clients on a real uvicorn server while the live session plays.

8 clients make 25 mixed requests each (state reads, obstacle and target
moves, steps, play, headless runs, scenario reads and writes, exports, bad
requests). No answer may be a 5xx, and afterwards the session must be
consistent: each client's obstacle is where that client last put it, the
target is the one of the newest edit, the clock only went forward.
"""

from __future__ import annotations

import statistics
import threading
import time

import httpx
import pytest

from quadavoid_app.api import create_app
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.server import BackgroundServer
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

CLIENTS = 8
REQUESTS = 25


@pytest.fixture
def live_server(tmp_path, scenario_dir):
    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    for k in range(CLIENTS):
        session.add_obstacle((40.0 + 6 * k, 0.0, 10.0), 1.0, f"W{k}")
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store)
    # real time: the flight (about 20 s) must not end while the clients run, for a play after
    # its end starts it again from t = 0 (by design), and the clock would go back (it did at 5x,
    # at load 5-8, where the clients took longer than 4 s)
    session.set_time_scale(1.0)
    session.start()
    session.play()
    server = BackgroundServer(app).start()
    yield server, session, store
    server.stop()
    session.stop()
    store.close()


def _client_work(k: int, url: str, log: list, last: dict, errors: list) -> None:
    run_ids: list[str] = []
    with httpx.Client(base_url=url, timeout=30.0) as c:
        for i in range(REQUESTS):
            kind = (i + k) % 10
            expect = {200, 201, 204}
            t0 = time.perf_counter()
            try:
                if kind == 0:
                    r = c.get("/api/session")
                elif kind == 1:
                    pos = [40.0 + 6 * k, 1.0 + i, 10.0]
                    r = c.put(f"/api/session/obstacles/W{k}", json={"position": pos})
                    if r.status_code == 200:
                        last[f"W{k}"] = pos
                elif kind == 2:
                    r = c.put("/api/session/target", json={"position": [11.0 + k % 3, 23.0 + i % 2, 10.0]})
                elif kind == 3:
                    r = c.post("/api/session/step", json={"periods": 5})
                elif kind == 4:
                    r = c.post("/api/session/play")
                elif kind == 5:
                    r = c.post("/api/runs", json={"name": "paper-single-right"})
                    if r.status_code == 201:
                        run_ids.append(r.json()["id"])
                elif kind == 6:
                    r = c.get("/api/scenarios/paper-multi-18-24" if i % 2 else "/api/scenarios")
                elif kind == 7:
                    doc = {"name": f"conc-{k}", "title": f"written {i}", "start": {"position": [0, 0, 10]},
                           "target": {"position": [0, 20, 10]}, "obstacles": []}
                    r = c.put(f"/api/scenarios/conc-{k}", json=doc)
                elif kind == 8:
                    r = c.put(f"/api/session/obstacles/W{k}", json={"radius": 0})
                    expect = {422}
                else:
                    if run_ids:
                        r = c.get(f"/api/runs/{run_ids[-1]}/trajectory?format=csv&rate=20")
                    else:
                        r = c.get("/api/session/trajectory?format=json&rate=10")
            except Exception as exc:  # noqa: BLE001 - any transport failure fails the test
                errors.append(f"client {k} request {i}: {exc!r}")
                continue
            dt = time.perf_counter() - t0
            state = None
            if r.headers.get("content-type", "").startswith("application/json") and r.status_code == 200:
                body = r.json()
                if isinstance(body, dict) and "version" in body and "obstacles" in body:
                    state = body
            log.append((k, i, kind, r.status_code, dt, state))
            if r.status_code not in expect:
                errors.append(f"client {k} request {i} (kind {kind}): {r.status_code} {r.text[:200]}")


@pytest.mark.slow
def test_eight_clients_while_playing(live_server):
    server, session, store = live_server
    t_start = session.state().t
    log: list = []
    errors: list = []
    last: dict = {}
    threads = [threading.Thread(target=_client_work, args=(k, server.url, log, last, errors))
               for k in range(CLIENTS)]
    wall = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    wall = time.perf_counter() - wall

    assert not errors, errors[:10]
    assert len(log) == CLIENTS * REQUESTS
    assert not [e for e in log if e[3] >= 500]

    final = httpx.get(server.url + "/api/session", timeout=10).json()
    states = [e[5] for e in log if e[5] is not None]
    newest = max(states, key=lambda s: s["version"])
    assert final["version"] >= newest["version"]
    assert final["t"] >= max(s["t"] for s in states) >= t_start
    assert final["t"] > t_start
    assert final["target"] == newest["target"]
    obstacles = {o["id"]: o for o in final["obstacles"]}
    assert list(obstacles) == ["O1"] + [f"W{k}" for k in range(CLIENTS)]
    for oid, pos in last.items():
        assert obstacles[oid]["position"] == pos, oid
        assert obstacles[oid]["radius"] == 1.0  # the bad edits changed nothing
    assert session.scenario.target == tuple(final["target"])
    times = [ev["t"] for ev in final["events"]]
    assert times == sorted(times)
    # every run was stored and exports
    runs = httpx.get(server.url + "/api/runs?limit=500", timeout=10).json()
    assert len(runs) == len(store) == sum(1 for e in log if e[2] == 5)
    assert httpx.get(server.url + "/api/session/trajectory?format=csv", timeout=10).status_code == 200

    lat = sorted(e[4] for e in log)
    print(f"\n{len(log)} requests from {CLIENTS} clients in {wall:.2f} s; latency median "
          f"{statistics.median(lat) * 1e3:.1f} ms, p95 {lat[int(0.95 * len(lat))] * 1e3:.1f} ms, "
          f"max {lat[-1] * 1e3:.1f} ms; session t {t_start:.2f} -> {final['t']:.2f} s")
