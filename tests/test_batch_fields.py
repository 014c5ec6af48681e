"""Random obstacle fields: valid scenarios, spacing and clearance kept, reproducible."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadavoid_app.batch.fields import FieldSpec, random_field
from quadavoid_app.batch.spec import plan_batch
from quadavoid_app.core import validate
from quadavoid_app.errors import InvalidInput

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
START, TARGET = (1.0, 1.0, 10.0), (11.0, 23.0, 10.0)
R_MC = 0.35


def spec(**kw) -> FieldSpec:
    base = dict(fields=10, obstacles=(3, 6), radius=(0.5, 2.0), spacing=0.5, clearance=0.5,
                region=((-2.0, 3.0), (14.0, 21.0)), seed=7)
    base.update(kw)
    return FieldSpec(**base)


def field(s: FieldSpec, k: int):
    return random_field(s, k, start=START, target=TARGET, vehicle_radius=R_MC)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10_000),
       spacing=st.floats(0.0, 1.5), clearance=st.floats(0.0, 1.0))
def test_fields_keep_radius_spacing_and_clearance(seed, index, spacing, clearance):
    s = spec(seed=seed, spacing=spacing, clearance=clearance)
    obs = field(s, index)
    assert 3 <= len(obs) <= 6
    (x0, y0), (x1, y1) = s.region
    for k, (x, y, r) in enumerate(obs):
        assert 0.5 <= r <= 2.0
        assert x0 <= x <= x1 and y0 <= y <= y1
        for p in (START, TARGET):
            assert math.hypot(x - p[0], y - p[1]) > R_MC + r + clearance
        for (x2, y2, r2) in obs[k + 1:]:
            assert math.hypot(x - x2, y - y2) >= r + r2 + spacing


def test_same_seed_and_index_give_the_same_field():
    assert field(spec(), 3) == field(spec(), 3)
    assert field(spec(fields=1000), 3) == field(spec(fields=4), 3)  # independent of the count
    assert field(spec(), 3) != field(spec(), 4)
    assert field(spec(), 3) != field(spec(seed=8), 3)


def test_expanded_fields_are_valid_scenarios():
    p = plan_batch({"base": "paper-single-left",
                    "random": {"fields": 50, "seed": 1, "obstacles": [2, 8], "radius": [0.3, 2.5]}},
                   scenario_dir=SCENARIOS)
    assert len(p) == 50
    for r in p.runs:
        validate(r.scenario)  # raises if a start or target is inside a boundary sphere
        assert r.scenario.start == START and r.scenario.target == TARGET
        assert 2 <= len(r.scenario.obstacles) <= 8
        assert all(o.position[2] == TARGET[2] for o in r.scenario.obstacles)
    again = plan_batch(p.description, scenario_dir=SCENARIOS)
    assert [r.scenario for r in again.runs] == [r.scenario for r in p.runs]


def test_fields_times_grid():
    p = plan_batch({"base": "paper-single-left", "grid": {"k1": [0.2, 0.3]},
                    "random": {"fields": 3, "obstacles": 2, "radius": [1, 1.5]}}, scenario_dir=SCENARIOS)
    assert [(r.field_index, r.params["controller.k1"]) for r in p.runs] == [
        (0, 0.2), (0, 0.3), (1, 0.2), (1, 0.3), (2, 0.2), (2, 0.3)]
    assert p.runs[0].scenario.obstacles == p.runs[1].scenario.obstacles


def test_an_impossible_field_is_an_error():
    with pytest.raises(InvalidInput) as info:
        field(spec(obstacles=(40, 40), radius=(2.0, 3.0), max_tries=200), 0)
    assert info.value.field == "random" and "could not place" in str(info.value)


def test_radius_range_must_fit_the_controller():
    with pytest.raises(InvalidInput) as info:
        plan_batch({"base": "paper-single-left",
                    "random": {"fields": 2, "obstacles": 2, "radius": [0.05, 1.0]}}, scenario_dir=SCENARIOS)
    assert info.value.field == "random.radius"
