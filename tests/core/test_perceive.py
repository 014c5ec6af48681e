"""Perception's distance bound: obstacles sure to be beyond the sensor are not measured,
and no number the guidance decides, and no result, changes."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT, SCENARIOS

from quadavoid_app.batch.spec import load_batch_file, plan_batch
from quadavoid_app.core import Fleet
from quadavoid_app.core import layout as L
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict

PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]


def lane_with_far_obstacles():
    """Start (0, 0), target (0, 30), one sphere in the way and three 25-40 m aside."""
    obstacles = [(0.3, 12.0, 1.5), (30.0, 5.0, 1.0), (-25.0, 20.0, 2.0), (40.0, 28.0, 1.0)]
    return scenario_from_dict({
        "name": "far",
        "start": {"position": [0.0, 0.0, 10.0]},
        "target": {"position": [0.0, 30.0, 10.0]},
        "obstacles": [{"id": f"O{k}", "position": [x, y, 10.0], "radius": r}
                      for k, (x, y, r) in enumerate(obstacles)],
        "sim": {"duration": 40.0},
    })


def test_obstacles_beyond_the_sensor_are_skipped_where_no_distance_is_logged():
    sc = lane_with_far_obstacles()
    quiet = Fleet([sc], halt=True, log=False)  # a batch's fleet
    logged = Fleet([sc], halt=True, log=True)  # single runs and the live session
    for fleet in (quiet, logged):
        fleet.advance(4000)
    far = [1, 2, 3]
    # not measured at the last update (read inf), but measured once, where the bound starts
    assert np.all(np.isinf(quiet.OF[0, far, L.OF_DT]))
    assert np.all(quiet.OF[0, far, L.OF_LOOK_DT] > 20.0)
    # measured at every update where the distances are logged or drawn
    d = np.hypot(logged.OBS[0, far, L.OB_X] - logged.X[0, L.X_X],
                 logged.OBS[0, far, L.OB_Y] - logged.X[0, L.X_Y])
    assert np.allclose(logged.OF[0, far, L.OF_DT], d, rtol=0, atol=0.05)  # 0.1 s of flight ago
    # the sphere in the way is measured in both, and the flights are the same
    assert quiet.OF[0, 0, L.OF_DT] == logged.OF[0, 0, L.OF_DT] < 15.0
    assert np.array_equal(quiet.X, logged.X)


def test_an_obstacle_moved_in_the_live_session_is_measured_afresh():
    sc = lane_with_far_obstacles()
    fleet = Fleet([sc], halt=True, log=False)
    fleet.advance(2000)
    assert np.isinf(fleet.OF[0, 1, L.OF_DT])
    fleet.set_obstacles(0, sc)
    assert np.all(fleet.OF[0, :4, L.OF_LOOK_DT] == 0.0)  # no bound: measured at the next update
    fleet.advance(10)
    assert np.isfinite(fleet.OF[0, 1, L.OF_DT])


READOUTS_CF = (L.CF_ALPHA, L.CF_BETA, L.CF_E, L.CF_FOCUS_DT)
"""What monitor.publish writes for a log and a viewer (with CI_FOCUS, OI_STATE, OI_GROUP)."""


def test_a_quiet_fleet_publishes_no_readouts_and_flies_the_same():
    sc = load_scenario("paper-multi-18-24", SCENARIOS)
    quiet = Fleet([sc], halt=True, log=False)  # a batch's fleet
    logged = Fleet([sc], halt=True, log=True)
    for fleet in (quiet, logged):
        fleet.advance(9000)  # into the avoidance: a focus with its readouts
    assert logged.CI[0, L.CI_FOCUS] >= 0 and np.all(np.isfinite(logged.CF[0, READOUTS_CF[:2]]))
    assert np.any(logged.OI[0, :, L.OI_STATE] != L.OBS_UNSEEN)
    # the quiet one left them as they were packed: no focus, NaN, every obstacle unseen
    assert quiet.CI[0, L.CI_FOCUS] == -1 and np.all(np.isnan(quiet.CF[0, READOUTS_CF]))
    assert np.all(quiet.OI[0, :, L.OI_STATE] == 0) and np.all(quiet.OI[0, :, L.OI_GROUP] == 0)
    assert np.array_equal(quiet.X, logged.X)
    assert quiet.events(0) == logged.events(0)


def fields(n, obstacles=None, seed=None):
    batch = load_batch_file(ROOT / "examples" / "batch-random-fields.json").model_dump()
    batch["random"]["fields"] = n
    if obstacles is not None:
        batch["random"].update(obstacles=list(obstacles), radius=[0.3, 0.8], spacing=0.5, seed=seed)
    return [r.scenario for r in plan_batch(batch, scenario_dir=SCENARIOS).runs]


@pytest.mark.slow
@pytest.mark.parametrize("lockstep", [True, False])
def test_skipping_far_obstacles_changes_no_number(lockstep):
    scenarios = ([load_scenario(n, SCENARIOS) for n in PAPER] + fields(40)
                 + fields(12, obstacles=(30, 64), seed=5))
    quiet = Fleet(scenarios, halt=True, log=False, lockstep=lockstep)
    logged = Fleet(scenarios, halt=True, log=True, lockstep=lockstep)
    skipped = 0
    for _ in range(30):  # 60 s
        for fleet in (quiet, logged):
            fleet.advance(2000)
        skipped += int(np.isinf(quiet.OF[..., L.OF_DT]).sum())
    assert skipped > 1000  # the bound did skip obstacles
    assert all(quiet.outcome(i) is not None for i in range(len(scenarios)))
    # the state, the controller (least clearance included), every event and outcome: bit for
    # bit, but for the log's own counters and the readouts a quiet fleet does not publish
    assert np.array_equal(quiet.X, logged.X)
    cf = [c for c in range(L.N_CF) if c not in READOUTS_CF]
    assert np.array_equal(quiet.CF[:, cf], logged.CF[:, cf], equal_nan=True)
    kept = [c for c in range(L.N_CI) if c not in (L.CI_NLOG, L.CI_LOG_LOST, L.CI_FOCUS)]
    assert np.array_equal(quiet.CI[:, kept], logged.CI[:, kept])
    oi = [c for c in range(L.N_OI) if c not in (L.OI_STATE, L.OI_GROUP)]
    assert np.array_equal(quiet.OI[..., oi], logged.OI[..., oi])
    assert np.array_equal(quiet.EV, logged.EV)
    assert [quiet.metrics(i) for i in range(len(scenarios))] == \
        [logged.metrics(i) for i in range(len(scenarios))]
