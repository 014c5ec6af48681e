"""The lockstep batch path: the same numbers as single runs, in packed instructions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT, SCENARIOS

from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import load_batch_file, plan_batch
from quadavoid_app.core import Fleet, lockstep, simulate
from quadavoid_app.core import layout as L
from quadavoid_app.scenario_io import load_scenario

PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]


def paper_and_fields(n_fields):
    batch = load_batch_file(ROOT / "examples" / "batch-random-fields.json").model_dump()
    batch["random"]["fields"] = n_fields
    fields = [r.scenario for r in plan_batch(batch, scenario_dir=SCENARIOS).runs]
    return [load_scenario(n, SCENARIOS) for n in PAPER] + fields


@pytest.fixture(scope="module")
def flown():
    """The four paper scenarios and 100 random fields: single runs and one lockstep fleet."""
    scenarios = paper_and_fields(100)
    fleet = Fleet(scenarios, halt=True, log=True, lockstep=True)
    fleet.run()
    return scenarios, [simulate(sc) for sc in scenarios], fleet


def test_lockstep_rows_equal_single_runs(flown):
    scenarios, singles, fleet = flown
    avoided = 0
    for i, single in enumerate(singles):
        ours = fleet.result(i)
        assert ours.outcome == single.outcome, scenarios[i].name
        assert [e.to_dict() for e in ours.events] == [e.to_dict() for e in single.events]
        assert ours.end_time == single.end_time
        a, b = ours.trajectory.samples, single.trajectory.samples
        assert a.shape == b.shape
        assert np.max(np.abs(a[:, L.LG_X:L.LG_Z + 1] - b[:, L.LG_X:L.LG_Z + 1])) <= 1e-9
        assert abs(ours.path_length - single.path_length) <= 1e-9
        avoided += any(e.type == "activate" for e in single.events)
    assert avoided >= 50  # the fields make the guidance work, not just fly straight


def test_batch_runner_flies_in_lockstep_with_single_run_metrics():
    plan = plan_batch({"base": "paper-single-left",
                       "random": {"fields": 70, "seed": 11, "obstacles": [3, 6], "radius": [0.5, 2.0]}},
                      scenario_dir=SCENARIOS)
    rows = run_batch(plan, threads=2, block=40).rows  # more runs than lanes in each block
    for run, row in zip(plan.runs, rows, strict=True):
        single = simulate(run.scenario, log=False)
        assert row["outcome"] == single.outcome.value
        assert row["end_time"] == single.end_time
        assert abs(row["path_length"] - single.path_length) <= 1e-9


def test_slices_refills_and_live_vehicles_match_one_by_one():
    """Uneven durations and guidance rates, slices that end mid-flight and mid-period,
    vehicles that halt and vehicles that fly on: lanes empty and refill at every point
    of a step's bookkeeping, and a vehicle waits for a lane until its guidance is due
    with the block's."""
    base = paper_and_fields(3 * lockstep.LANES)
    scenarios = [replace(sc, sim=replace(sc.sim, duration=2.0 + (k % 7) * 1.3,
                                         control_rate=(100.0, 50.0, 200.0, 100.0)[k % 4]))
                 for k, sc in enumerate(base)]
    one = Fleet(scenarios, halt=True, log=True)
    many = Fleet(scenarios, halt=True, log=True, lockstep=True)
    for f in (one, many):
        f.P[::5, L.P_HALT] = 0.0  # every fifth flies on past its outcome, as in the live session
        for n in (1, 9, 137, 1000, 4000, 20000):
            f.advance(n)
    assert np.array_equal(one.CI, many.CI)
    assert np.allclose(one.X, many.X, rtol=0, atol=1e-9)
    assert np.allclose(one.CF, many.CF, rtol=0, atol=1e-9, equal_nan=True)
    assert np.allclose(one.LG, many.LG, rtol=0, atol=1e-9, equal_nan=True)
    assert np.array_equal(one.EV, many.EV)


def test_no_vehicle_and_zero_steps_leave_the_fleet_alone():
    f = Fleet([load_scenario(n, SCENARIOS) for n in PAPER[:2]], lockstep=True)
    before = f.X.copy(), f.CI.copy()
    f.advance(0)
    assert np.array_equal(f.X, before[0]) and np.array_equal(f.CI, before[1])


@pytest.mark.slow
def test_the_lane_loop_compiles_to_packed_instructions():
    packed, scalar = lockstep.packed_instructions()
    # the step is about 700 floating-point operations: vectorised, most are packed (the
    # scalar ones are the remainder loop for the last lanes, the same body unpacked)
    assert packed > 400, (packed, scalar)


@pytest.mark.slow
def test_the_guidance_counts_no_references():
    # numba counted an atomic reference to every array argument of every stage, even
    # inlined (199 counts were left in the compiled function before the arrays were
    # borrowed, about a third of a batch's time); its own, on its 12 arguments and 4
    # allocations, are all that may be left
    assert lockstep.reference_counts() <= 16


def _steps_to_attention(active, left, step, ctrl_phase, log_phase, ctrl_every, log_every, vehicle,
                        CI, P, join_in):
    """run_ahead's answer by stepping the lanes one step at a time, as the lane loop did
    before it flew ahead: the first step after which some lane's update or sample is due,
    its steps are used up, its timeout is looked for and found, or the waiting one is due."""
    s = 0
    left, step, cp, lp = left.copy(), step.copy(), ctrl_phase.copy(), log_phase.copy()
    while True:
        s += 1
        for lane in range(active):
            step[lane] += 1
            left[lane] -= 1
            cp[lane] = (cp[lane] + 1) % ctrl_every[lane]
            lp[lane] = (lp[lane] + 1) % log_every[lane]
            i = vehicle[lane]
            if (cp[lane] == 0 or lp[lane] == 0 or left[lane] == 0
                    or (step[lane] >= P[i, L.P_NSTEPS] and CI[i, L.CI_OUTCOME] == L.OUT_NONE)):
                return s
        if join_in > 0 and s == join_in:
            return s


def test_lanes_fly_ahead_exactly_to_the_next_step_that_needs_them():
    rng = np.random.default_rng(13)
    n = 5
    bound = {"phases": 0, "steps allowed": 0, "timeout": 0, "join": 0}
    for _ in range(1000):
        active = int(rng.integers(1, n + 1))
        ctrl_every = rng.choice([1, 5, 10, 20, 500], n)
        log_every = rng.choice([1, 10, 20, 40, 500], n)
        ctrl_phase = rng.integers(0, ctrl_every)
        log_phase = rng.integers(0, log_every)
        step = rng.integers(0, 200, n)
        left = rng.integers(1, 120, n)
        vehicle = rng.permutation(n)
        CI = np.zeros((n, L.N_CI), dtype=np.int64)
        CI[:, L.CI_OUTCOME] = rng.choice([L.OUT_NONE, L.OUT_ARRIVED], n)
        P = np.zeros((n, L.N_P))
        P[:, L.P_NSTEPS] = step + rng.integers(-5, 100, n)  # some reached already
        join_in = int(rng.choice([0, int(rng.integers(1, 25))]))
        args = (active, left, step, ctrl_phase, log_phase, ctrl_every, log_every, vehicle, CI, P,
                join_in)
        k = _steps_to_attention(*args)
        assert lockstep.run_ahead(*args) == k, args
        # which of them came first (each must, in some of the cases)
        lanes = [(vehicle[a], step[a], left[a]) for a in range(active)]
        if any(k == left_ for _, _, left_ in lanes):
            bound["steps allowed"] += 1
        if any(CI[i, L.CI_OUTCOME] == L.OUT_NONE and step_ + k >= P[i, L.P_NSTEPS] for i, step_, _ in lanes):
            bound["timeout"] += 1
        if any((ctrl_phase[a] + k) % ctrl_every[a] == 0 or (log_phase[a] + k) % log_every[a] == 0
               for a in range(active)):
            bound["phases"] += 1
        bound["join"] += k == join_in
    assert min(bound.values()) >= 20, bound
