"""Trajectory exports: CSV and JSON with the documented columns, strict JSON, lower rates."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from quadavoid_app.core import TRAJECTORY_COLUMNS, simulate
from quadavoid_app.export import DISTANCE_PREFIX, every_nth, export_columns, trajectory_csv, trajectory_json
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict

COLUMNS = ["t", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "speed", "yaw_rate",
                "mode", "obstacle", "alpha", "beta", "e", "clearance"]
MODES = {"cruise", "avoid", "coast", "approach", "arrived", "follow"}
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def result():
    return simulate(load_scenario("paper-multi-18-24", SCENARIOS))


@pytest.fixture(scope="module")
def open_field():
    """A run without obstacles: clearance is infinite, angles undefined."""
    return simulate(scenario_from_dict({"name": "open", "start": {"position": [0, 0, 10]},
                                        "target": {"position": [6, 0, 10]}, "obstacles": []}))


def test_csv_has_the_spec_columns_then_one_distance_per_obstacle(result):
    text = trajectory_csv(result.trajectory)
    rows = list(csv.reader(io.StringIO(text)))
    header = rows[0]
    assert header[:len(COLUMNS)] == COLUMNS
    assert header[:len(TRAJECTORY_COLUMNS)] == [c for c, _ in TRAJECTORY_COLUMNS]
    assert header[len(TRAJECTORY_COLUMNS):] == [DISTANCE_PREFIX + i for i in ("O1", "O2", "O3")]
    assert len(rows) == len(result.trajectory) + 1
    assert all(len(r) == len(header) for r in rows)
    mode = header.index("mode")
    assert {r[mode] for r in rows[1:]} <= MODES
    t = [float(r[0]) for r in rows[1:]]
    step = np.diff(t)
    assert np.allclose(step[:-1], 1 / 50)  # the default rate is 50 Hz ...
    assert 0.0 < step[-1] <= 1 / 50 + 1e-9  # ... and the last sample is the outcome's


def test_csv_angles_are_degrees(result):
    rows = list(csv.DictReader(io.StringIO(trajectory_csv(result.trajectory))))
    sc = load_scenario("paper-multi-18-24", SCENARIOS)
    assert float(rows[0]["yaw"]) == pytest.approx(math.degrees(sc.heading0), abs=1e-4)
    assert max(abs(float(r["yaw_rate"])) for r in rows) <= 100.0 + 1.0  # omega_max in deg/s


def test_json_matches_csv(result):
    traj = result.trajectory
    j = trajectory_json(traj)
    # the CSV's columns: the trajectory's, then Dt to each obstacle
    dists = ["dist_O1", "dist_O2", "dist_O3"]
    assert j["columns"] == [c for c, _ in TRAJECTORY_COLUMNS] + dists
    assert j["units"] == [u for _, u in TRAJECTORY_COLUMNS] + ["m"] * 3
    assert j["samples"] == len(traj) == len(j["rows"]) == len(j["distances"])
    assert j["obstacles"] == ["O1", "O2", "O3"]
    lines = list(csv.reader(io.StringIO(trajectory_csv(traj))))
    assert lines[0] == j["columns"]
    rows = lines[1:]
    k = len(traj) // 2
    assert j["rows"][k][-3:] == j["distances"][k]
    for value, text in zip(j["rows"][k], rows[k], strict=True):
        if value is None:
            assert text == ""
        elif isinstance(value, str):
            assert value == text
        else:
            assert float(text) == pytest.approx(value)
    np.testing.assert_allclose(np.array(j["distances"], dtype=float), traj.distances, atol=1e-6)


def test_json_is_strict_json_without_obstacles(open_field):
    j = trajectory_json(open_field.trajectory)
    text = json.dumps(j, allow_nan=False)  # inf clearance and NaN angles became null
    assert j["obstacles"] == [] and all(d == [] for d in j["distances"])
    clearance = j["columns"].index("clearance")
    assert all(r[clearance] is None for r in j["rows"])
    assert json.loads(text)["samples"] == len(open_field.trajectory)
    csv_rows = list(csv.DictReader(io.StringIO(trajectory_csv(open_field.trajectory))))
    assert {r["clearance"] for r in csv_rows} == {""}


def test_column_choice_and_unknown_columns(result):
    text = trajectory_csv(result.trajectory, ["t", "x", "mode"], distances=False)
    assert text.splitlines()[0] == "t,x,mode"
    chosen = trajectory_json(result.trajectory, ["t", "e"])  # as the CSV: then Dt to each obstacle
    assert chosen["columns"] == ["t", "e", "dist_O1", "dist_O2", "dist_O3"]
    assert chosen["units"] == ["s", "deg", "m", "m", "m"]
    with pytest.raises(ValueError, match="nope"):
        export_columns(["t", "nope"])


def test_every_nth_lowers_the_rate(result):
    traj = result.trajectory
    low = every_nth(traj, 5)
    assert len(low) == (len(traj) + 4) // 5
    np.testing.assert_allclose(np.diff(low.t), 0.1)
    assert every_nth(traj, 1) is traj
    with pytest.raises(ValueError):
        every_nth(traj, 0)


def test_empty_trajectory():
    from quadavoid_app.core import Trajectory
    from quadavoid_app.core import layout as L

    empty = Trajectory(np.zeros((0, L.N_LG)), np.zeros((0, 1)), ("O1",))
    assert trajectory_csv(empty).strip().endswith("dist_O1")
    assert trajectory_json(empty)["rows"] == []
