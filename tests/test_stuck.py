"""The stuck rule with the escape off (the paper's law alone): stuck only in true local
minima, and only after STUCK_WINDOWS stuck windows without progress (SPEC 3.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ROOT
from test_guidance import scenario, u_shape

from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import load_batch_file, plan_batch
from quadavoid_app.core.guidance.monitor import STUCK_WINDOWS
from quadavoid_app.core.simulate import simulate
from quadavoid_app.oracle import local_minima


def clutter(fields: int, duration: float = 290.0):
    """The first ``fields`` fields of benchmarks/bench_clutter.py's 8-15 density (seed
    2018), the escape off; field k is the benchmark's field k."""
    b = load_batch_file(ROOT / "examples" / "batch-random-fields.json").model_dump()
    b["overrides"] = {"sim.duration": duration, "controller.escape": "none"}
    b["random"].update(fields=fields, seed=2018, obstacles=[8, 15], radius=[0.5, 2.5],
                       spacing=0.3, clearance=2.0)
    return plan_batch(b, scenario_dir=ROOT / "scenarios")


@pytest.fixture(scope="module")
def first_forty():
    plan = clutter(40)
    rows = run_batch(plan, threads=2, oracle=False).rows
    return plan, rows


def test_detours_the_old_rule_called_stuck_arrive(first_forty):
    # 8-15 fields 5, 6 and 15: no 0.5 m of progress for 20 s and back within 1 m of an
    # earlier place (out of a pocket, the way it came) ended them stuck at 34, 28 and
    # 26 s; flown on, they arrive at 72, 43 and 68 s
    _, rows = first_forty
    for k in (5, 6, 15):
        assert rows[k]["outcome"] == "arrived", rows[k]


def test_every_stuck_run_is_a_true_local_minimum_and_none_times_out(first_forty):
    plan, rows = first_forty
    assert [r["outcome"] for r in rows].count("collided") == 0
    assert [r["run"] for r in rows if r["outcome"] == "timeout"] == []
    stuck = [r["run"] for r in rows if r["outcome"] == "stuck"]
    assert stuck, "no stuck run among the fields: the check would check nothing"
    found = local_minima([plan.runs[k].scenario for k in stuck])
    assert [k for k, lm in zip(stuck, found, strict=True) if not lm.confirmed] == []


def test_stuck_waits_five_windows_without_progress():
    # a U of spheres: the last 0.5 m of progress towards T, then revisiting; stuck comes
    # STUCK_WINDOWS stuck windows after that progress, not one
    start, target, obstacles = u_shape(12.0, 3.0, 1.0)
    r = simulate(scenario(start, target, obstacles, duration=290.0, escape="none"))
    assert r.outcome.value == "stuck"
    (t_stuck,) = [e.t for e in r.events if e.type == "stuck"]
    tr = r.trajectory
    d = np.hypot(target[0] - tr.raw("x"), target[1] - tr.raw("y"))
    best, t_best = math.inf, 0.0
    for t, dk in zip(tr.t, d, strict=True):
        if t > t_stuck:
            break
        if dk < best - 0.5:
            best, t_best = dk, t
    window = 20.0
    assert STUCK_WINDOWS * window < t_stuck - t_best < (STUCK_WINDOWS + 1) * window


def test_a_loop_too_wide_to_revisit_is_stuck_after_twice_as_long():
    # 8-15 field 754 circles most of the field, about 45 s a lap (no place within 1 m of
    # one the trail holds, 10-40 s back): no revisiting, stuck at 2 STUCK_WINDOWS
    # windows without progress
    plan = clutter(755)
    r = simulate(plan.runs[754].scenario, log=False)
    assert r.outcome.value == "stuck"
    assert r.end_time > 2 * STUCK_WINDOWS * 20.0
