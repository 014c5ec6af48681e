"""Scenario files: the format and every bad input it refuses."""

from __future__ import annotations

import copy
import json
import math

import pytest

from quadavoid_app.core import gain_bounds, simulate
from quadavoid_app.errors import InvalidInput, NotFound
from quadavoid_app.scenario_io import (
    apply_overrides,
    delete_scenario,
    list_scenarios,
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)

MINIMAL = {
    "name": "mini",
    "start": {"position": [1, 1, 10]},
    "target": {"position": [11, 23, 10]},
    "obstacles": [{"id": "O1", "position": [8, 15, 10], "radius": 2.0}],
}


def with_(path, value, base=MINIMAL):
    return apply_overrides(base, {path: value})


def test_minimal_file_gets_the_paper_defaults():
    sc = scenario_from_dict(MINIMAL)
    assert sc.controller.k1 == 0.3 and sc.controller.k2 == 0.4
    assert sc.controller.d_detect == 8.0 and sc.controller.d_active == 6.0
    assert math.isclose(math.degrees(sc.controller.max_yaw_rate), 100.0)
    assert sc.vehicle.radius == 0.35 and sc.vehicle.mass == 1.12
    assert sc.sim.dt == 0.001 and sc.sim.log_rate == 50.0
    assert sc.start_speed == 2.0
    assert math.isclose(sc.heading0, math.atan2(22, 10))


def test_heading_override_in_degrees():
    sc = scenario_from_dict(with_("start.heading_deg", 90.0))
    assert math.isclose(sc.start_heading, math.pi / 2)


def test_round_trip(scenario_dir):
    for item in list_scenarios(scenario_dir):
        sc = load_scenario(item["name"], scenario_dir)
        assert scenario_from_dict(scenario_to_dict(sc)) == sc
        assert scenario_from_dict(json.loads(json.dumps(scenario_to_dict(sc, full=False)))) == sc


BAD = [
    ("name", "../evil", "name"),
    ("name", "a/b", "name"),
    ("name", "", "name"),
    ("start.position", [float("nan"), 1, 10], "start.position"),
    ("target.position", [float("inf"), 1, 10], "target.position"),
    ("obstacles.0.radius", 0.0, "obstacles[0].radius"),
    ("obstacles.0.radius", -1.0, "obstacles[0].radius"),
    ("obstacles.0.radius", 3.5, "obstacles[0].radius"),
    ("obstacles.0.radius", 0.05, "obstacles[0].radius"),
    ("obstacles.0.position", [8, 15], "obstacles[0].position"),
    ("obstacles.0.id", "O/1", "obstacles[0].id"),
    ("controller.d_active", 9.0, "controller.d_active"),
    ("controller.k1", float("nan"), "controller.k1"),
    ("controller.k2", 0.0, "controller.k2"),
    ("sim.dt", 0.02, "sim.dt"),
    ("sim.dt", 0.0, "sim.dt"),
    ("sim.duration", 1e6, "sim.duration"),
    ("sim.log_rate", 5000.0, "sim.log_rate"),
    ("start.position", [8, 15, 10], "start.position"),
    ("target.position", [8.5, 15.5, 10], "target.position"),
    ("target.position", [1, 1, 10], "target.position"),
    ("controller.bogus", 1, "controller.bogus"),
    ("vehicle.inertia", [0.01, -0.01, 0.02], "vehicle.inertia[1]"),
    ("vehicle.mass", "heavy", "vehicle.mass"),
    ("controller.k1", True, "controller.k1"),
    ("obstacles.0.radius", "2", "obstacles[0].radius"),
]


@pytest.mark.parametrize("path, value, field", BAD)
def test_bad_input_names_the_field(path, value, field):
    with pytest.raises(InvalidInput) as info:
        scenario_from_dict(with_(path, value))
    assert info.value.field == field, str(info.value)
    assert field in str(info.value)


def test_unknown_top_level_field():
    data = dict(MINIMAL, colour="red")
    with pytest.raises(InvalidInput, match="colour: is not a known field"):
        scenario_from_dict(data)


def test_missing_required_field():
    data = {k: v for k, v in MINIMAL.items() if k != "target"}
    with pytest.raises(InvalidInput, match="target: is required"):
        scenario_from_dict(data)


def test_duplicate_obstacle_ids():
    data = copy.deepcopy(MINIMAL)
    data["obstacles"].append({"id": "O1", "position": [20, 5, 10], "radius": 1.0})
    with pytest.raises(InvalidInput, match=r"obstacles\[1\].id: duplicate"):
        scenario_from_dict(data)


def test_too_many_obstacles():
    data = copy.deepcopy(MINIMAL)
    data["obstacles"] = [{"id": f"O{k}", "position": [100 + 10 * k, 100, 10], "radius": 1.0}
                         for k in range(65)]
    with pytest.raises(InvalidInput, match="obstacles: at most 64"):
        scenario_from_dict(data)


def test_radius_range_can_be_widened():
    data = with_("obstacles.0.radius", 3.5)
    data = with_("controller.radius_max", 4.0, data)
    data = with_("controller.d_active", 7.0, data)
    assert scenario_from_dict(data).obstacles[0].radius == 3.5


def test_gains_breaking_eqs_30_32_warn_in_the_result():
    sc = scenario_from_dict(with_("controller.k2", 5.0))
    bounds = gain_bounds(sc.controller, sc.vehicle)
    assert not bounds.ok and "eq. 32" in bounds.warnings[0]
    result = simulate(sc).to_dict()
    assert result["gains_ok"] is False
    assert any("eq. 32" in w for w in result["warnings"])
    paper = scenario_from_dict(MINIMAL)
    assert gain_bounds(paper.controller, paper.vehicle).ok


def test_save_is_atomic_and_a_rejected_write_keeps_the_old_file(scenario_dir, monkeypatch):
    sc = load_scenario("paper-single-left", scenario_dir)
    path = scenario_dir / "paper-single-left.json"
    before = path.read_text()
    # a write that fails half-way (disk full) leaves the old file whole and no temp file
    import os as _os

    real_fsync = _os.fsync

    def failing_fsync(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_os, "fsync", failing_fsync)
    with pytest.raises(OSError):
        save_scenario(sc, scenario_dir)
    monkeypatch.setattr(_os, "fsync", real_fsync)
    assert path.read_text() == before
    assert not list(scenario_dir.glob(".*.tmp"))
    # a rejected scenario is never written
    from dataclasses import replace

    from quadavoid_app.core import Obstacle

    bad = replace(sc, obstacles=(Obstacle("O1", sc.start, 2.0),))
    with pytest.raises(InvalidInput):
        save_scenario(bad, scenario_dir)
    assert path.read_text() == before


def test_save_load_delete(scenario_dir):
    sc = scenario_from_dict(MINIMAL)
    path = save_scenario(sc, scenario_dir)
    assert path.stat().st_mode & 0o777 == 0o644
    assert load_scenario("mini", scenario_dir) == sc
    assert "mini" in [i["name"] for i in list_scenarios(scenario_dir)]
    delete_scenario("mini", scenario_dir)
    with pytest.raises(NotFound):
        load_scenario("mini", scenario_dir)


def test_broken_file_is_listed_with_its_error(scenario_dir):
    (scenario_dir / "broken.json").write_text("{not json")
    items = {i["name"]: i for i in list_scenarios(scenario_dir)}
    assert "error" in items["broken"] and "not valid JSON" in items["broken"]["error"]
    assert "error" not in items["paper-single-left"]


def test_overrides_default_to_the_controller_section():
    out = apply_overrides(MINIMAL, {"k1": 0.5, "sim.duration": 60})
    assert out["controller"]["k1"] == 0.5 and out["sim"]["duration"] == 60
    assert "controller" not in MINIMAL


def test_oversized_file_is_refused(tmp_path):
    from quadavoid_app.scenario_io import MAX_FILE_BYTES

    big = tmp_path / "big.json"
    big.write_text('{"name": "big", "title": "' + "x" * MAX_FILE_BYTES + '"}')
    with pytest.raises(InvalidInput, match="larger than"):
        load_scenario(str(big))


def test_every_parameter_has_its_file_field():
    from dataclasses import fields

    from quadavoid_app.core import ControllerParams, InnerLoopGains, SimParams, VehicleParams
    from quadavoid_app.scenario_io import ControllerModel, InnerModel, SimModel, VehicleModel

    for params, model in ((ControllerParams, ControllerModel), (VehicleParams, VehicleModel),
                          (InnerLoopGains, InnerModel), (SimParams, SimModel)):
        in_file = {n.removesuffix("_deg") for n in model.model_fields}
        assert in_file == {f.name for f in fields(params)}, params.__name__
