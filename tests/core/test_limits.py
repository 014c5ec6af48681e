"""One table of physical bounds (core/bounds.py): every parameter has one, with its unit and a
reason; the shipped scenarios, examples and test fields are within it; a value past either end
is refused naming the field and its range; flights within it stay finite; the docs page is
written from it. (The API and the command line: test_limits_api.py.)"""

from __future__ import annotations

import dataclasses
import json
import math
import random

import numpy as np
import pytest
from conftest import ROOT, SCENARIOS

from quadavoid_app.core import (
    ControllerParams,
    InnerLoopGains,
    PerceptionParams,
    SimParams,
    VehicleParams,
    WindParams,
    simulate,
)
from quadavoid_app.core.bounds import BOUNDS
from quadavoid_app.core.limits_page import limits_markdown
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_scenario, read_json_file, scenario_from_dict

BASE = read_json_file(SCENARIOS / "paper-single-left.json")


VECTORS = {"vehicle.inertia", "vehicle.air_drag", "environment.wind.velocity",
           "perception.obstacle_bias", "perception.obstacle_velocity_bias"}
"""The bounded fields that are vectors: each component within the range."""


def _set(data: dict, field: str, value) -> None:
    *sections, name = field.split(".")
    if sections == ["start"]:
        data["start"]["speed"] = value
        return
    node = data
    for section in sections:
        node = node.setdefault(section, {})
    node[name] = [value] * 3 if field in VECTORS else value


def _with(field: str, value) -> dict:
    data = json.loads(json.dumps(BASE))
    _set(data, field, value)
    return data


# --- the table ------------------------------------------------------------------------


def test_every_parameter_has_a_bound_with_a_unit_and_a_reason():
    files = {"controller": ControllerParams, "vehicle": VehicleParams, "inner": InnerLoopGains,
             "sim": SimParams, "environment.wind": WindParams, "perception": PerceptionParams}
    degrees = {"max_yaw_rate", "completion_margin", "guard_margin", "max_tilt"}
    bounded = {b.field for b in BOUNDS}
    for section, cls in files.items():
        for f in dataclasses.fields(cls):
            if f.type in ("str",) or f.name in ("law", "escape", "turbulence"):
                continue
            name = f"{f.name}_deg" if f.name in degrees else f.name
            assert f"{section}.{name}" in bounded, f"{section}.{name} has no bound"
    for b in BOUNDS:
        assert b.reason and b.low < b.high and math.isfinite(b.high)


def test_shipped_scenarios_examples_and_test_fields_are_within_the_bounds():
    from quadavoid_app.batch.spec import expand, load_batch_file

    for path in [*SCENARIOS.glob("*.json"), *(ROOT / "tests" / "fields").glob("*.json")]:
        load_scenario(str(path))
    for path in (ROOT / "examples").glob("batch-*.json"):
        assert expand(load_batch_file(str(path)))


@pytest.mark.parametrize("b", BOUNDS, ids=lambda b: b.field)
def test_a_value_past_either_end_names_the_field_and_its_range(b):
    def outside(end: float, open_: bool, direction: int) -> float:
        if open_:
            return end
        return end + direction * max(abs(end) * 1e-3, 1e-6)

    for value in (outside(b.low, b.low_open, -1), outside(b.high, b.high_open, +1), 1e308, -1e308):
        data = _with(b.field, value)
        with pytest.raises(InvalidInput) as err:
            scenario_from_dict(data)
        assert err.value.field.startswith(b.field), (b.field, value, err.value)
        assert b.range_text in err.value.message


def test_the_docs_page_is_written_from_the_table():
    page = (ROOT / "docs" / "limits.md").read_text(encoding="utf-8")
    assert page == limits_markdown(), "run: python -m quadavoid_app.core.limits_page > docs/limits.md"
    for b in BOUNDS:
        assert f"| `{b.field}` | {b.range_text} |" in page


def test_flights_at_the_corners_of_the_bounds_stay_finite():
    # Seeded corners: a few parameters at once at an end of their range (or between, log-spread),
    # each scenario that the rules take flown for 2 s; every state stays finite and near.
    rng = random.Random(2018)
    flown = 0
    for _ in range(120):
        data = json.loads(json.dumps(BASE))
        data["sim"] = {"duration": 2.0}
        for b in rng.sample(BOUNDS, rng.randint(1, 5)):
            lo = b.low if not b.low_open else (b.high * 1e-4 if b.low == 0 else b.low * 1.001)
            hi = b.high * 0.999 if b.high_open else b.high
            pick = rng.random()
            value = lo if pick < 0.4 else hi if pick < 0.8 else (
                math.exp(rng.uniform(math.log(lo), math.log(hi))) if lo > 0 else rng.uniform(lo, hi))
            _set(data, b.field, value)
        try:
            sc = scenario_from_dict(data)
        except InvalidInput:
            continue
        if sc.sim.n_steps > 100_000:
            continue
        r = simulate(sc)
        x = r.trajectory.samples
        assert np.isfinite(x).any(axis=1).all() and np.isfinite(r.path_length), data
        pos = np.stack([r.trajectory.raw(c) for c in "xyz"], axis=1)
        assert np.isfinite(pos).all() and np.abs(pos).max() < 1e4, data
        json.dumps(r.to_dict(), allow_nan=False)  # what the run store writes
        flown += 1
    assert flown >= 40
