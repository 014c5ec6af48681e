"""Batch descriptions: parsing, errors naming the field, grid expansion, limits."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from quadavoid_app.batch.spec import (
    API_LIMITS,
    BatchLimits,
    check,
    expand,
    full_path,
    load_batch_file,
    parse_batch,
    plan_batch,
)
from quadavoid_app.errors import InvalidInput, NotFound

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
EXAMPLES = ROOT / "examples"
PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]


def plan(data, **kw):
    kw.setdefault("scenario_dir", SCENARIOS)
    return plan_batch(data, **kw)


def error_of(data, **kw) -> InvalidInput:
    with pytest.raises(InvalidInput) as info:
        plan(data, **kw)
    return info.value


# --- parsing -----------------------------------------------------------------------


def test_minimal_batch_is_one_run_of_the_base():
    p = plan({"base": "paper-single-left"})
    assert len(p) == 1
    assert p.runs[0].scenario.name == "paper-single-left"
    assert p.runs[0].params == {}
    assert p.grid_keys == ()


@pytest.mark.parametrize(("data", "field"), [
    ({}, "base"),
    ({"base": "paper-single-left", "gird": {}}, "gird"),
    ({"base": "paper-single-left", "grid": {"controller.k1": 0.3}}, "grid.controller.k1"),
    ({"base": "paper-single-left", "random": {"fields": 0, "obstacles": 2, "radius": [1, 2]}},
     "random.fields"),
    ({"base": "paper-single-left", "random": {"fields": 2, "obstacles": 2}}, "random.radius"),
    ({"base": "paper-single-left", "random": {"fields": 2, "obstacles": 2, "radius": [1, 2],
                                              "spacing": -1}}, "random.spacing"),
    ({"base": "paper-single-left", "name": "../evil"}, "name"),
])
def test_malformed_descriptions_name_the_field(data, field):
    assert error_of(data).field == field


def test_not_an_object():
    assert "JSON object" in str(error_of([1, 2]))


def test_unknown_base_is_not_found():
    with pytest.raises(NotFound):
        plan({"base": "no-such-scenario"})


def test_paths_are_refused_where_not_allowed(tmp_path):
    path = tmp_path / "x.json"
    path.write_text((SCENARIOS / "paper-single-left.json").read_text())
    assert len(plan({"base": str(path)})) == 1  # the command line may name a file
    assert error_of({"base": str(path)}, allow_paths=False).field == "base"


def test_inline_base_error_names_its_field():
    bad = json.loads((SCENARIOS / "paper-single-left.json").read_text())
    bad["obstacles"][0]["radius"] = -1.0
    err = error_of({"base": ["paper-single-left", bad]})
    assert err.field == "base[1].obstacles[0].radius"


def test_invalid_grid_value_names_the_parameter():
    err = error_of({"base": "paper-single-left", "grid": {"k1": [0.3, -0.1]}})
    assert err.field == "grid"
    assert "controller.k1" in str(err) and "-0.1" in str(err)


def test_grid_naming_the_same_parameter_twice():
    err = error_of({"base": "paper-single-left", "grid": {"k1": [0.3], "controller.k1": [0.4]}})
    assert err.field == "grid.controller.k1"


def test_bad_override_is_reported_as_such():
    err = error_of({"base": "paper-single-left", "overrides": {"controller.k9": 1}})
    assert err.field == "overrides" and "k9" in str(err)


# --- expansion ---------------------------------------------------------------------


def test_grid_is_the_cartesian_product_first_key_slowest():
    p = plan({"base": ["paper-single-left", "paper-single-right"],
              "grid": {"k1": [0.2, 0.3, 0.4], "controller.k2": [0.3, 0.5]}})
    assert len(p) == 2 * 3 * 2
    assert p.grid_keys == ("controller.k1", "controller.k2")
    assert [r.index for r in p.runs] == list(range(12))
    first = p.runs[:6]
    assert {r.base for r in first} == {"paper-single-left"}
    assert [(r.params["controller.k1"], r.params["controller.k2"]) for r in first] == [
        (0.2, 0.3), (0.2, 0.5), (0.3, 0.3), (0.3, 0.5), (0.4, 0.3), (0.4, 0.5)]
    for r in p.runs:
        assert r.scenario.controller.k1 == r.params["controller.k1"]
        assert r.scenario.controller.k2 == r.params["controller.k2"]
        assert r.scenario.name == r.base


def test_any_field_by_dotted_path_including_list_items():
    p = plan({"base": "paper-multi-18-24", "overrides": {"sim.duration": 30},
              "grid": {"obstacles.1.radius": [1.0, 1.5], "vehicle.mass": [1.0, 1.2]}})
    assert [r.scenario.obstacles[1].radius for r in p.runs] == [1.0, 1.0, 1.5, 1.5]
    assert [r.scenario.vehicle.mass for r in p.runs] == [1.0, 1.2, 1.0, 1.2]
    assert all(r.scenario.sim.duration == 30 for r in p.runs)


def test_description_expands_again_to_the_same_runs(tmp_path):
    p = plan({"base": PAPER[:2], "overrides": {"k2": 0.5}, "grid": {"k1": [0.2, 0.4]}})
    # the stored description carries the bases inline: no scenario folder needed
    again = plan_batch(p.description, scenario_dir=tmp_path, allow_paths=False)
    assert [r.scenario for r in again.runs] == [r.scenario for r in p.runs]
    assert [r.params for r in again.runs] == [r.params for r in p.runs]


def test_full_path():
    assert full_path("k1") == "controller.k1"
    assert full_path("sim.dt") == "sim.dt"
    assert full_path("obstacles.0.radius") == "obstacles.0.radius"


# --- limits ------------------------------------------------------------------------


def test_too_many_runs_is_refused_before_expanding():
    data = {"base": "paper-single-left", "grid": {"k1": [0.1 + 0.001 * i for i in range(200)],
                                                  "k2": [0.2 + 0.001 * i for i in range(200)]}}
    err = error_of(data, limits=API_LIMITS)
    assert err.field == "grid" and "40000 runs" in str(err)


def test_too_many_vehicle_steps():
    limits = BatchLimits(max_vehicle_steps=100_000)
    err = error_of({"base": "paper-single-left", "grid": {"k1": [0.2, 0.3, 0.4]}}, limits=limits)
    assert err.field == "sim.duration"


def test_too_many_values_on_one_axis():
    limits = BatchLimits(max_grid_values=3)
    err = error_of({"base": "paper-single-left", "grid": {"k1": [0.1, 0.2, 0.3, 0.4]}}, limits=limits)
    assert err.field == "grid.k1"


# --- the shipped examples ----------------------------------------------------------


def test_example_grid_is_5x5_over_the_four_paper_scenarios():
    p = expand(load_batch_file(EXAMPLES / "batch-k1-k2-grid.json"), scenario_dir=SCENARIOS)
    assert len(p) == 100
    assert p.grid_keys == ("controller.k1", "controller.k2")
    assert sorted({r.base for r in p.runs}) == sorted(PAPER)


def test_example_random_fields_has_a_thousand_fields():
    batch = load_batch_file(EXAMPLES / "batch-random-fields.json")
    assert batch.random is not None and batch.random.fields == 1000
    small = parse_batch({**batch.model_dump(), "random": {**batch.random.model_dump(), "fields": 20}})
    p = expand(small, scenario_dir=SCENARIOS)
    assert [r.field_index for r in p.runs] == list(range(20))
    assert {r.field_seed for r in p.runs} == {batch.random.seed}


# --- the quick check the API answers with --------------------------------------------


def test_check_counts_without_expanding_and_catches_a_bad_value():
    big = {"base": PAPER, "grid": {"k1": [0.1 + 0.001 * i for i in range(100)], "k2": [0.3, 0.4]}}
    found = check(parse_batch(big), scenario_dir=SCENARIOS)
    assert found.total == 800 and found.grid_keys == ("controller.k1", "controller.k2")
    assert len(found.description["base"]) == 4 and isinstance(found.description["base"][0], dict)
    with pytest.raises(InvalidInput) as info:
        check(parse_batch({"base": PAPER, "grid": {"k1": [0.3, 0.4], "k2": [0.3, 0.0]}}),
              scenario_dir=SCENARIOS)
    assert info.value.field == "grid" and "controller.k2" in str(info.value)


def test_a_bad_combination_is_found_by_the_full_expansion():
    # each value is valid with the other's first value; only (9, 8) breaks d_active <= d_detect
    data = {"base": "paper-single-left",
            "grid": {"controller.d_active": [6.0, 9.0], "controller.d_detect": [10.0, 8.0]}}
    assert check(parse_batch(data), scenario_dir=SCENARIOS).total == 4
    err = error_of(data)
    assert err.field == "grid" and "d_active" in str(err)
