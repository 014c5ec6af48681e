"""A sweep over the law, on the same fields at rest and moving: expansion, tables, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quadavoid_app.batch.aggregate import format_laws
from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import plan_batch
from quadavoid_app.errors import InvalidInput

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "batch-laws.json"


def small(fields=3):
    data = json.loads(EXAMPLE.read_text())
    data["random"]["fields"] = fields
    data["overrides"] = {"sim.duration": 30}
    return data


def test_the_example_expands_to_every_law_on_the_same_fields_at_rest_and_moving():
    plan = plan_batch(small(), scenario_dir=SCENARIOS)
    assert len(plan) == 3 * 2 * 4
    by_field: dict = {}
    for run in plan.runs:
        speed = tuple(run.params["random.speed"])
        by_field.setdefault((run.field_index, speed), []).append(run.scenario)
    for (f, speed), scs in by_field.items():
        assert [s.controller.law for s in scs] == ["thanh2018", "thanh2018-relative", "apf", "vo"]
        assert len({s.obstacles for s in scs}) == 1  # the laws meet the very same field
        static = by_field[(f, (0, 0))][0]
        # the moving field starts from the static field's positions
        assert [o.position for o in scs[0].obstacles] == [o.position for o in static.obstacles]
        moving = [o.moving for o in scs[0].obstacles]
        assert all(moving) if speed != (0, 0) else not any(moving)
        for o in scs[0].obstacles:
            if o.velocity is not None:
                assert 0.0 <= (o.velocity[0] ** 2 + o.velocity[1] ** 2) ** 0.5 <= 1.0 + 1e-12


def test_the_law_table():
    plan = plan_batch(small(2), scenario_dir=SCENARIOS)
    rows = run_batch(plan, threads=2).rows
    text = format_laws(rows, plan.grid_keys)
    assert text.count("law ") == 2  # one table at rest, one moving
    for law in ("thanh2018 ", "thanh2018-relative", "apf", "vo"):
        assert text.count("\n" + law) == 2
    assert format_laws(rows, ["controller.k1"]) == ""
    # the solvability oracle's verdict: arrivals counted on the solvable fields, and the
    # median of flown / shortest path over the runs that arrived
    head = text.splitlines()[1]
    assert "arrived/solvable" in head and "path ratio p50" in head
    line = next(x for x in text.splitlines() if x.startswith("thanh2018 "))
    at_rest = [r for r in rows if r["controller.law"] == "thanh2018" and r["random.speed"] == [0, 0]]
    solvable = [r for r in at_rest if r["solvable"]]
    assert f"{sum(r['outcome'] == 'arrived' for r in solvable)}/{len(solvable)}" in line.split()
    ratios = sorted(r["path_ratio"] for r in at_rest if r["path_ratio"] is not None)
    # flown / shortest: about 1 or more (a run ends within the arrival radius of T, so a
    # little under 1 is possible)
    assert ratios and all(x > 0.95 for x in ratios), ratios
    assert f"{float(np.median(ratios)):.3f}" in line.split()
    # the oracle judges fields at rest: the moving table counts every arrival, and path lengths
    moving = text.split("\n\n")[1].splitlines()[1]
    assert "arrived/solvable" not in moving and "path p50 [m]" in moving


@pytest.mark.parametrize(("change", "field"), [
    ({"grid": {"controller.law": ["thanh2018", "rrt"]}}, "grid"),
    ({"grid": {"random.speed": [[0, -1]]}}, "grid.random.speed"),
    ({"grid": {"random.speed": [[2, 1]]}}, "grid.random.speed"),
])
def test_bad_sweeps_name_the_field(change, field):
    data = {**small(), **change}
    with pytest.raises(InvalidInput) as exc:
        plan_batch(data, scenario_dir=SCENARIOS)
    assert exc.value.field == field


def test_random_speed_needs_random_fields():
    with pytest.raises(InvalidInput) as exc:
        plan_batch({"base": "paper-single-left", "grid": {"random.speed": [[0, 1]]}},
                   scenario_dir=SCENARIOS)
    assert exc.value.field == "grid.random.speed"


def test_the_relative_law_collides_on_none_of_the_moving_fields():
    # The target for moving obstacles on a part of its benchmark: the first 200 moving fields of
    # examples/batch-laws.json, where the relative law collided on 16 before its barrier
    # held the closing speed relative to each moving obstacle (docs/clutter.md, docs/method.md).
    data = json.loads(EXAMPLE.read_text())
    data["random"]["fields"] = 200
    data["grid"] = {"random.speed": [[0, 1.0]], "controller.law": ["thanh2018-relative"]}
    rows = run_batch(plan_batch(data, scenario_dir=SCENARIOS), threads=2).rows
    assert len(rows) == 200
    collided = [r["field_index"] for r in rows if r["outcome"] == "collided"]
    assert collided == [], collided
    assert min(r["min_clearance"] for r in rows) > 0.02
    assert sum(r["outcome"] == "arrived" for r in rows) >= 198
