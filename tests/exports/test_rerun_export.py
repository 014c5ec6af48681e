"""The Rerun export read back with rerun-sdk's RRD reader: entities, counts, poses, events."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import SCENARIOS, drifting_scenario
from rerun.chunk import RrdReader  # an optional extra of the package; the test extras have it

from quadavoid_app.core import layout as L
from quadavoid_app.core.simulate import simulate
from quadavoid_app.rerun_export import PLOTS, write_rrd
from quadavoid_app.scenario_io import load_scenario


def read(path: Path) -> dict[str, list[dict]]:
    """Each entity's rows (time and components) in the recording, static ones with no time."""
    rows: dict[str, list[dict]] = {}
    for chunk in RrdReader(path).stream():
        rows.setdefault(chunk.entity_path, []).extend(chunk.to_record_batch().to_pylist())
    return rows


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    result = simulate(sc)
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    counts = write_rrd(path, sc, result.trajectory, result.events)
    return sc, result, read(path), counts


def test_every_sample_is_logged_once_per_entity(paper):
    sc, result, rows, counts = paper
    n = len(result.trajectory)
    per_sample = ["/world/vehicle", "/world/vehicle/cones",
                  *(f"/plots/vehicle/{name}" for name in PLOTS),
                  *(f"/plots/vehicle/distance/{oid}" for oid in result.trajectory.obstacle_ids)]
    for entity in per_sample:
        assert len(rows[entity]) == n == counts[entity.lstrip("/")], entity
    assert {"/world/target", "/world/vehicle/body", "/world/vehicle/trail"} <= set(rows)
    assert rows["/world/obstacles/O1"][0]["Ellipsoids3D:half_sizes"] == [[sc.obstacles[0].radius] * 3]


def test_the_poses_and_the_plots_are_the_trajectory(paper):
    _, result, rows, _ = paper
    s = result.trajectory.samples
    got = sorted(rows["/world/vehicle"], key=lambda r: r["sim_time"])
    times = np.array([r["sim_time"].total_seconds() for r in got])
    assert np.allclose(times, s[:, L.LG_T], atol=1e-9)
    xyz = np.array([r["Transform3D:translation"][0] for r in got])
    # Rerun keeps positions in float32: within its rounding of the coordinates
    assert np.allclose(xyz, s[:, [L.LG_X, L.LG_Y, L.LG_Z]], rtol=2e-7, atol=1e-6)
    speed = sorted(rows["/plots/vehicle/speed"], key=lambda r: r["sim_time"])
    assert np.allclose([r["Scalars:scalars"][0] for r in speed], s[:, L.LG_SPEED], atol=1e-12)


def test_the_events_are_the_runs(paper):
    _, result, rows, _ = paper
    logged = sorted((round(r["sim_time"].total_seconds(), 9), r["TextLog:text"][0].split()[0])
                    for r in rows["/events"])
    assert logged == sorted((round(e.t, 9), e.type) for e in result.events)
    assert logged  # the paper's run has events to log


def test_a_moving_obstacle_is_logged_where_it_is(tmp_path):
    sc = drifting_scenario()
    result = simulate(sc)
    write_rrd(tmp_path / "moving.rrd", sc, result.trajectory, result.events)
    rows = read(tmp_path / "moving.rrd")
    got = sorted(rows["/world/obstacles/drifter"], key=lambda r: r["sim_time"])
    assert len(got) == len(result.trajectory)
    positions = result.trajectory.obstacle_positions[:, 0]
    assert np.allclose([r["Ellipsoids3D:centers"][0] for r in got], positions, atol=1e-5)
    post = rows["/world/obstacles/post"][0]
    assert post["Cylinders3D:lengths"] == [pytest.approx(20.0)]
    assert post["Cylinders3D:centers"][0][2] == pytest.approx(10.0)


def test_the_command_line_writes_it(tmp_path):
    from quadavoid_app.cli import main

    out = tmp_path / "run.rrd"
    assert main(["run", str(SCENARIOS / "paper-single-left.json"), "--out", str(out)]) == 0
    rows = read(out)
    assert rows["/world/vehicle"] and rows["/events"]
