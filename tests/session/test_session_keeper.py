"""The scene kept for a restarted live process, written as the session publishes: edits from
many threads at once (the API's calls) never deadlock the keeper against the session, and the
file ends with the last scene."""

from __future__ import annotations

import json
import threading

from conftest import SCENARIOS, wait_until

from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.server import _SceneKeeper
from quadavoid_app.session import LiveSession


def test_obstacles_added_from_many_threads_at_once_are_all_kept(tmp_path):
    session = LiveSession(load_scenario(str(SCENARIOS / "paper-single-left.json")))
    kept = tmp_path / "scene.json"
    _SceneKeeper(session, kept).start()
    before = len(session.scenario.obstacles)
    done: list[str] = []

    def add(k: int) -> None:
        for j in range(3):  # far from the vehicle and from each other
            # an add publishes under the session's lock, a move after it
            session.add_obstacle((100.0 + 3.0 * k, 100.0 + 3.0 * j, 10.0), 0.5, f"T{k}-{j}")
            for _ in range(5):
                session.set_obstacle(f"T{k}-{j}", radius=0.6)
                session.set_obstacle(f"T{k}-{j}", radius=0.5)
        done.append(f"T{k}")

    threads = [threading.Thread(target=add, args=(k,), daemon=True) for k in range(8)]
    for t in threads:
        t.start()
    wait_until(lambda: len(done) == len(threads), timeout=60.0, what="every thread's edits")
    ids = {o["id"] for o in json.loads(kept.read_text())["scenario"]["obstacles"]}
    assert len(session.scenario.obstacles) == before + 24
    assert {f"T{k}-{j}" for k in range(8) for j in range(3)} <= ids
