"""The stuck rule with the escape off (the paper's law alone): stuck only where the law can
make no progress, hovering at rest or flying a cycle whose state keeps recurring (docs/method.md, departure 3,
made honest; docs/method.md, departure 3), never on a detour, a drift or a cycle that gets on."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT

from core.test_guidance import scenario, u_shape
from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import load_batch_file, plan_batch
from quadavoid_app.core import layout as L
from quadavoid_app.core.guidance import monitor
from quadavoid_app.core.simulate import Fleet, simulate
from quadavoid_app.oracle import local_minima
from quadavoid_app.scenario_io import load_scenario

FIELDS = ROOT / "tests" / "fields"


def _law_alone(sc):
    """The scenario with the safety layer off: the stuck rule judges the paper's law itself."""
    return replace(sc, controller=replace(sc.controller, safety="off"))
"""Fields of benchmarks/bench_clutter.py (seed 2018), the escape off, as scenario files."""
WINDOW = 20.0  # the default stuck_window [s]


def clutter(fields: int, duration: float = 400.0):
    """The first ``fields`` fields of benchmarks/bench_clutter.py's 8-15 density (seed
    2018), the escape off; field k is the benchmark's field k."""
    b = load_batch_file(ROOT / "examples" / "batch-random-fields.json").model_dump()
    b["overrides"] = {"sim.duration": duration, "controller.escape": "none"}
    b["random"].update(fields=fields, seed=2018, obstacles=[8, 15], radius=[0.5, 2.5],
                       spacing=0.3, clearance=2.0)
    return plan_batch(b, scenario_dir=ROOT / "scenarios")


def last_progress(result, target, until):
    """Time [s] of the last stuck_progress (0.5 m) towards ``target`` (x, y) [m] before
    ``until`` [s], as the rule counts it."""
    tr = result.trajectory
    d = np.hypot(target[0] - tr.raw("x"), target[1] - tr.raw("y"))
    best, t_best = math.inf, 0.0
    for t, dk in zip(tr.t, d, strict=True):
        if t > until:
            break
        if dk < best - 0.5:
            best, t_best = dk, t
    return t_best


def stuck_time(result):
    """When a headless run ended stuck [s] (its end: the stuck event itself may be one a
    long flight's full event buffer left out)."""
    assert result.outcome.value == "stuck"
    return result.end_time


@pytest.fixture(scope="module")
def first_forty():
    plan = clutter(40)
    rows = run_batch(plan, threads=2, oracle=False).rows
    return plan, rows


def test_detours_the_old_rule_called_stuck_arrive(first_forty):
    # 8-15 fields 5, 6 and 15: no 0.5 m of progress for 20 s and back within 1 m of an
    # earlier place (out of a pocket, the way it came) ended them stuck at 34, 28 and
    # 26 s under the first rule; flown on, they arrive at 72, 43 and 68 s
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


# --- each mechanism ----------------------------------------------------------------------


def test_a_slow_drift_that_gets_on_is_not_stuck():
    # 30-50 field 209 turns and creeps among the spheres for minutes without 0.5 m of
    # progress, never quite in the same state, then finds its way: the rule of five
    # windows without progress, and revisiting, ended it stuck at 103 s; it arrives at 225 s
    r = simulate(load_scenario(str(FIELDS / "clutter-30-50-209.json")), log=False)
    assert r.outcome.value == "arrived"
    assert r.arrival_time > 5 * WINDOW + 100.0
    assert not [e for e in r.events if e.type == "stuck"]


@pytest.mark.parametrize("name, arrival", [("clutter-30-50-73", 380.0), ("clutter-30-50-358", 430.0)])
def test_a_cycle_that_does_not_hold_is_not_stuck(name, arrival):
    # 30-50 fields 73 and 358 shadow a cycle that does not hold them: the state at the
    # minima of the distance to T came back twice to 0.2 and 4 mm, which ended them stuck
    # at 119 and 144 s, and went on recurring for 201 and 217 s before they left it and
    # found their way; held for STUCK_HOLD windows, the rule lets them arrive. The paper's
    # law alone (the safety layer off): with the layer on, field 73 is braked to rest in
    # front of a sphere and ends stuck at 80.5 s, field 358 arrives at 128.5 s
    r = simulate(_law_alone(load_scenario(str(FIELDS / f"{name}.json"))), log=False)
    assert r.outcome.value == "arrived"
    assert abs(r.arrival_time - arrival) < 1.0
    assert not [e for e in r.events if e.type == "stuck"]


def test_a_creep_of_fourteen_minutes_arrives_within_the_limit():
    # 30-50 field 90 loops in laps of about 14 s that drift by 1-2.5 cm, the distance to T
    # falling slowly, never the same state: not stuck, it timed out at the old limit of
    # 600 s (the file's 900 s was refused) and arrives at 864 s. The paper's law alone (with
    # the safety layer on its laps recur and it ends stuck at 695.8 s)
    r = simulate(_law_alone(load_scenario(str(FIELDS / "clutter-30-50-90.json"))), log=False)
    assert r.outcome.value == "arrived"
    assert 800.0 < r.arrival_time < 900.0
    assert r.min_clearance > 0.0


@pytest.mark.parametrize("name", ["clutter-30-50-0", "clutter-30-50-73", "clutter-30-50-90"])
def test_the_safety_layer_leaves_the_law_to_arrive_where_it_arrives_alone(name):
    # 30-50 fields 0, 73 and 90 arrive with the law alone (88, 380 and 864 s). A layer
    # that engages wherever a brake from the cone's edge comes within a quarter of the
    # clearance there is (about half the rows) brakes field 73 to rest in front of a
    # sphere (stuck at 80.5 s), makes field 90's laps recur (stuck at 695.8 s) and field 0
    # stuck at 473.6 s. The layer engages only where a brake could come inside the
    # obstacle, or within the model's error of it
    r = simulate(load_scenario(str(FIELDS / f"{name}.json")), log=False)
    assert r.outcome.value == "arrived", (r.outcome, r.end_time)
    assert not [e for e in r.events if e.type == "stuck"]
    assert r.min_clearance > 0.0


def test_a_slide_past_a_sphere_turns_the_vehicle_and_does_not_brake_it():
    # 30-50 field 146 passes a sphere at 2 m/s at 162.7 s on its cone's edge, where a
    # brake would keep 1.2 mm less than the layer asks, and the layer slides it (the set
    # point less its part towards the sphere) for 0.08 s. The slide used to shorten the
    # speed the shaping remembers as well, so each update's set point, risen from the
    # shorter one, was slid shorter again: 2 m/s to 0.3 m/s in 0.08 s, held slow by the
    # rise limit after, a path the law never recovered (stuck at 217 s in front of a
    # sphere, where the law alone arrives at 214.75 s). The slide only turns it
    sc = load_scenario(str(FIELDS / "clutter-30-50-146.json"))
    alone = simulate(_law_alone(sc), log=False)
    fleet = Fleet([sc], log=False)
    fleet.advance(int(163.0 / sc.sim.dt))
    assert fleet.CF[0, L.CF_SAFE_N] > 0.0, "the layer did not engage: the test checks nothing"
    speed = math.hypot(fleet.X[0, L.X_VX], fleet.X[0, L.X_VY])
    assert speed > 1.5, speed
    fleet.run()
    r = fleet.metrics(0)
    assert fleet.outcome(0).value == "arrived", (fleet.outcome(0), fleet.time(0))
    assert abs(r["arrival_time"] - alone.arrival_time) < 2.0, (r["arrival_time"], alone.arrival_time)
    assert r["min_clearance"] > 0.0


def test_a_cycle_is_stuck_once_its_state_has_kept_recurring():
    # a U of spheres, T behind its bottom: the law flies the same loop inside it; its state
    # at a minimum of the distance to T has come back twice at about 92 s, within the five
    # windows without progress a rule of progress alone would wait, and it is stuck once that has gone on
    # for STUCK_HOLD windows (at about 394 s)
    start, target, obstacles = u_shape(12.0, 3.0, 1.0)
    sc = scenario(start, target, obstacles, duration=600.0, escape="none")
    r = simulate(sc)
    assert r.outcome.value == "stuck"
    t_stuck = stuck_time(r)
    hold = monitor.STUCK_HOLD * WINDOW
    assert WINDOW + hold < t_stuck - last_progress(r, target, t_stuck) < monitor.STUCK_WINDOWS * WINDOW + hold
    # it is a cycle: flown on, the vehicle comes back to the state it was stuck in
    fleet = Fleet([sc], halt=False, log=True)
    fleet.advance(int((t_stuck + 60.0) / sc.sim.dt))
    tr = fleet.trajectory(0)
    k = int(np.argmin(np.abs(tr.t - t_stuck)))
    later = tr.t > t_stuck + 2.0
    dp = np.hypot(tr.raw("x")[later] - tr.raw("x")[k], tr.raw("y")[later] - tr.raw("y")[k])
    dv = np.hypot(tr.raw("vx")[later] - tr.raw("vx")[k], tr.raw("vy")[later] - tr.raw("vy")[k])
    assert np.min(np.maximum(dp / 0.05, dv / 0.1)) < 1.0


def test_at_rest_is_stuck_after_a_window_at_rest():
    # the potential field comes to rest in a U (its local minimum): stuck once it has held
    # still for a window, not five windows without progress
    start, target, obstacles = u_shape(12.0, 3.0, 1.0)
    r = simulate(scenario(start, target, obstacles, duration=290.0, escape="none", law="apf"))
    assert r.outcome.value == "stuck"
    tr = r.trajectory
    t_stuck = stuck_time(r)
    assert t_stuck < monitor.STUCK_WINDOWS * WINDOW
    last = tr.t > t_stuck - WINDOW
    assert np.ptp(tr.raw("x")[last]) < 2 * monitor.REST_RADIUS
    assert np.ptp(tr.raw("y")[last]) < 2 * monitor.REST_RADIUS


def sections(points, dt=0.01):
    """Feed the positions (x, y) [m], one a guidance period, to the section and the
    recurrence test of one vehicle (T far along +x, progress never made); the times
    [s] at which the state was found to recur."""
    CF = np.zeros((1, L.N_CF))
    CI = np.zeros((1, L.N_CI), dtype=np.int64)
    P = np.zeros((1, L.N_P))
    P[0, L.P_DT] = 0.001
    P[0, L.P_CTRL_EVERY] = 10
    CF[0, L.CF_SEC_EXT] = math.inf
    CF[0, L.CF_BEST_T] = -1.0
    found = []
    for k in range(1, len(points)):
        (x0, y0), (x, y) = points[k - 1], points[k]
        vx, vy = (x - x0) / dt, (y - y0) / dt
        d_t = math.hypot(1000.0 - x, y)
        if monitor.section(CF, CI, 0, k * dt, L.MODE_AVOID, x, y, vx, vy, math.atan2(vy, vx), d_t) \
                and monitor.recurs(CF, CI, P, 0):
            found.append(k * dt)
    return found


@pytest.mark.parametrize("drift, recurs", [(0.0, True), (0.002, True), (0.08, False)])
def test_a_cycle_recurs_and_a_drifting_one_does_not(drift, recurs):
    # a loop of 1 m radius, 10 s a lap, whose centre moves sideways (no progress towards
    # T) by ``drift`` [m] a lap: 8 cm a lap is field 814's creep, which arrived after
    # 261 s of it; a loop that comes back within a few millimetres is the same cycle
    t = np.arange(0.0, 60.0, 0.01)
    w = 2 * math.pi / 10.0
    points = list(zip(np.cos(w * t), np.sin(w * t) + drift * t / 10.0, strict=True))
    found = sections(points)
    assert bool(found) == recurs
    if recurs:
        assert 20.0 < found[0] < 32.0  # two laps after the first minimum, not sooner


# --- the law's stalls with the line to T open ---------------------------------------------


@pytest.mark.parametrize("name", ["clutter-3-6-231", "clutter-8-15-572", "clutter-30-50-742"])
def test_with_the_line_to_T_open_the_law_heads_for_T(name):
    # 3-6 field 231 and 8-15 field 572: activated with the heading a hair inside a far
    # cone, alpha left it at the next update, and the coast's course, lagging the turn,
    # carried the vehicle onto the sphere, where the barrier held it at rest with the line
    # to T open (stuck at 122 and 111 s). 30-50 field 742: beside a sphere with the line
    # to T open, the approach's heading, turning to T, swung through a neighbour's cone
    # and armed avoidance round the pocket again, a cycle of 17.5 s (stuck at 134 s)
    r = simulate(load_scenario(str(FIELDS / f"{name}.json")), log=False)
    assert r.outcome.value == "arrived"
    assert r.min_clearance > 0.0
