"""Random obstacle fields: valid scenarios, spacing and clearance kept, reproducible."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadavoid_app.batch.fields import FieldSpec, random_field
from quadavoid_app.batch.spec import plan_batch
from quadavoid_app.core import validate
from quadavoid_app.errors import InvalidInput

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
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


def test_forest_and_raised_sphere_fields():
    forest = plan_batch({"base": "paper-single-left",
                         "random": {"fields": 20, "seed": 3, "obstacles": [3, 6], "radius": [0.3, 1.5],
                                    "shape": "cylinder", "height": [5, 30]}}, scenario_dir=SCENARIOS)
    spheres = plan_batch({"base": "paper-single-left",
                          "random": {"fields": 20, "seed": 3, "obstacles": [3, 6], "radius": [0.3, 1.5],
                                     "dz": [-1.5, 1.5]}}, scenario_dir=SCENARIOS)
    for f, s in zip(forest.runs, spheres.runs, strict=True):
        validate(f.scenario)
        assert all(o.shape == "cylinder" and o.position[2] == 0.0 and 5 <= o.height <= 30
                   for o in f.scenario.obstacles)
        assert all(o.shape == "sphere" and abs(o.position[2] - TARGET[2]) <= 1.5
                   for o in s.scenario.obstacles)
        # shapes and heights come from their own generator: the plan of the field is the same
        plan = [o.position[:2] for o in f.scenario.obstacles]
        assert plan == [o.position[:2] for o in s.scenario.obstacles]
    with pytest.raises(InvalidInput) as info:
        plan_batch({"base": "paper-single-left",
                    "random": {"fields": 2, "obstacles": 2, "radius": [1, 1.5], "height": [0, 3],
                               "shape": "cylinder"}}, scenario_dir=SCENARIOS)
    assert info.value.field == "random.height"


def test_shape_and_height_are_sweepable(tmp_path):
    import json

    (tmp_path / "tree.json").write_text(json.dumps({
        "name": "tree", "start": {"position": [0, 0, 6]}, "target": {"position": [20, 0, 6]},
        "obstacles": [{"id": "T", "shape": "cylinder", "position": [10, 0.2, 0], "radius": 1.0,
                       "height": 4.0}]}))
    p = plan_batch({"base": "tree", "grid": {"obstacles.0.height": [3.0, 12.0]}}, scenario_dir=tmp_path)
    assert [r.scenario.obstacles[0].height for r in p.runs] == [3.0, 12.0]


@pytest.mark.slow
def test_a_thousand_forests_without_a_collision():
    import json

    from quadavoid_app.batch.runner import run_batch

    root = SCENARIOS.parent
    plan = plan_batch(json.loads((root / "examples" / "batch-forest.json").read_text()),
                      scenario_dir=SCENARIOS)
    rows = run_batch(plan).rows
    assert len(rows) == 1000
    assert not [r for r in rows if r["outcome"] == "collided"]
    assert min(r["min_clearance"] for r in rows) >= 0.0
    assert sum(r["outcome"] == "arrived" for r in rows) >= 990


def test_shape_and_height_are_swept_over_the_very_same_fields():
    root = Path(__file__).resolve().parents[2]
    data = json.loads((root / "examples" / "batch-forest.json").read_text())
    data["random"]["fields"] = 3
    data["grid"] = {"random.shape": ["sphere", "cylinder"], "random.height": [[5, 5], [20, 20]]}
    plan = plan_batch(data)
    assert len(plan.runs) == 3 * 2 * 2
    by_field: dict[int, list] = {}
    for run in plan.runs:
        by_field.setdefault(run.field_index, []).append(run)
    for runs in by_field.values():
        shapes = {(r.params["random.shape"], tuple(r.params["random.height"])):
                  [o.shape for o in r.scenario.obstacles] for r in runs}
        assert set(shapes[("sphere", (5, 5))]) == {"sphere"}
        assert set(shapes[("cylinder", (20, 20))]) == {"cylinder"}
        xy = {tuple((round(o.position[0], 9), round(o.position[1], 9)) for o in r.scenario.obstacles)
              for r in runs}
        assert len(xy) == 1  # one layout, four ways
        heights = {r.params["random.height"][0]: {o.height for o in r.scenario.obstacles}
                   for r in runs if r.params["random.shape"] == "cylinder"}
        assert heights == {5: {5.0}, 20: {20.0}}


@pytest.mark.parametrize("grid, field", [({"random.shape": ["cube"]}, "grid.random.shape"),
                                         ({"random.height": [[0, 5]]}, "grid.random.height")])
def test_a_bad_swept_generator_value_names_its_field(grid, field):
    data = {"base": "paper-single-left", "random": {"fields": 2, "obstacles": [3, 4], "radius": [0.5, 1.0]},
            "grid": grid}
    with pytest.raises(InvalidInput) as err:
        plan_batch(data)
    assert err.value.field == field
