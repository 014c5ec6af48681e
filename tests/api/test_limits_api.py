"""The bounds of docs/limits.md enforced alike by the API on a real uvicorn server (runs, saved
scenarios, batches, the live session's edits) and by the command line's ``--set``: a 422 (one
error line) naming the field, its range and its unit."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import ROOT, SCENARIOS

from quadavoid_app.scenario_io import read_json_file

BASE = read_json_file(SCENARIOS / "paper-single-left.json")


def _with(field: str, value) -> dict:
    data = json.loads(json.dumps(BASE))
    section, name = field.split(".", 1)
    data.setdefault(section, {})[name] = value
    return data


@pytest.fixture(scope="module")
def api(real_api):
    client, session, _ = real_api
    return client, session


def test_a_run_with_an_absurd_mass_is_a_422_naming_it(api):
    client, _ = api
    r = client.post("/api/runs", json={"name": "paper-single-left", "overrides": {"vehicle.mass": 1e-300}})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "vehicle.mass" and "[0.01, 50] kg" in r.json()["detail"]
    r = client.post("/api/runs", json={"scenario": _with("vehicle.mass", 1e-300)})
    assert r.status_code == 422 and r.json()["field"] == "scenario.vehicle.mass"


def test_a_live_edit_to_an_absurd_speed_is_a_422_and_changes_nothing(api):
    client, session = api
    before = session.scenario.controller
    r = client.patch("/api/session/controller", json={"cruise_speed": 1e308, "max_speed": 1e308})
    assert r.status_code == 422, r.text
    assert r.json()["field"] in ("cruise_speed", "max_speed") and "m/s" in r.json()["detail"]
    assert session.scenario.controller == before
    r = client.patch("/api/session/controller", json={"k1": 1e6})
    assert r.status_code == 422 and r.json()["field"] == "k1"
    r = client.post("/api/session/load", json={"scenario": _with("inner.kp_rate", 1e9)})
    assert r.status_code == 422 and r.json()["field"] == "scenario.inner.kp_rate"


def test_a_saved_scenario_with_a_vanishing_step_is_a_422(api):
    client, _ = api
    data = _with("sim.dt", 1e-300)
    data["name"] = "tiny-step"
    data["sim"]["duration"] = 1e-297  # a handful of steps: only the bound refuses it
    r = client.put("/api/scenarios/tiny-step", json=data)
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "sim.dt" and "[1e-05, 0.01] s" in r.json()["detail"]
    assert client.get("/api/scenarios/tiny-step").status_code == 404


def test_a_batch_override_out_of_bounds_is_a_422(api):
    client, _ = api
    r = client.post("/api/batches", json={"base": "paper-single-left", "overrides": {"vehicle.mass": 1e-300}})
    assert r.status_code == 422, r.text
    assert "vehicle.mass" in r.json()["detail"] and "kg" in r.json()["detail"]
    r = client.post("/api/batches", json={"base": "paper-single-left", "grid": {"controller.k1": [0.3, 1e6]}})
    assert r.status_code == 422 and "controller.k1" in r.json()["detail"]


def test_the_command_line_set_is_one_error_line_naming_the_field():
    p = subprocess.run([sys.executable, "-m", "quadavoid_app", "run", "paper-single-left",
                        "--set", "vehicle.mass=1e-300"], capture_output=True, text=True, timeout=120,
                       cwd=ROOT)
    assert p.returncode != 0
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "vehicle.mass" in lines[0] and "[0.01, 50] kg" in lines[0], p.stderr
