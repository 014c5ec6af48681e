"""The escape (core/guidance/escape.py): its plan against known geometry, and the
clutter fields its earlier boundary follower did not get out of."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from conftest import SCENARIOS
from hypothesis import given, settings
from hypothesis import strategies as st

from core.test_guidance import scenario, u_shape
from quadavoid_app.batch.spec import plan_batch
from quadavoid_app.core import Fleet, simulate
from quadavoid_app.core import layout as L
from quadavoid_app.core.guidance.escape import (
    N_SF_PLAN,
    N_SI_PLAN,
    PLAN_MIN_CLEAR,
    SF_COST,
    SI_POS,
    _lower,
    _pop,
    circle,
    follow,
    plan,
)
from quadavoid_app.core.guidance.perceive import N_SI, SI_ACTIVE
from quadavoid_app.core.kernel import guidance_scratch
from quadavoid_app.scenario_io import scenario_from_dict


def planned(start, target, obstacles, seen=None):
    """The plan from start towards target round every obstacle (all taken as detected,
    or those of ``seen`` as seen by the escape and no longer detected, the others as
    not seen): (way's length [m], aim point (x, y) [m], way found)."""
    fleet = Fleet([scenario(start, target, obstacles)], halt=True, log=False)
    fleet.OI[0, :, L.OI_DETECTED] = 1
    fleet.OI[0, :, L.OI_ESC_SEEN] = 1
    fleet.observe()
    if seen is not None:
        fleet.OI[0, :, L.OI_DETECTED] = 0
        fleet.OI[0, :, L.OI_ESC_SEEN] = 0
        fleet.OI[0, list(seen), L.OI_ESC_SEEN] = 1
    m = int(fleet.NOBS[0])
    scratch_f, scratch_i = guidance_scratch(fleet.OBS)
    length = plan(fleet.CF, fleet.P, fleet.TGT, fleet.OBS, fleet.OI, fleet.OF, 0, m, start[0],
                  start[1], scratch_f, scratch_i)
    aim = (fleet.CF[0, L.CF_ESC_AIMX], fleet.CF[0, L.CF_ESC_AIMY])
    return length, aim, fleet.CF[0, L.CF_ESC_WAY] == 1.0, fleet


def test_open_plane_plans_the_straight_line():
    length, aim, way, _ = planned((0.0, 0.0), (6.0, 2.0), [])
    straight = math.hypot(6.0, 2.0)
    assert way
    assert straight - 0.2 <= length <= 1.09 * straight  # 8-neighbour grid steps
    # the aim lies towards T
    assert math.cos(math.atan2(aim[1], aim[0]) - math.atan2(2.0, 6.0)) > math.cos(math.radians(15))


def test_one_sphere_is_planned_round_on_its_tangents_and_arc():
    # T beyond the sensor's square: the way leaves it towards T after rounding the sphere
    length, aim, way, _ = planned((0.0, 0.0), (7.0, 0.0), [(3.5, 0.0, 1.5)])
    R, d = 1.85, 3.5  # R_ob + R_mc, distance to the centre (T as far beyond)
    exact = 2 * math.sqrt(d * d - R * R) + R * (math.pi - 2 * math.acos(R / d))
    assert way
    assert exact <= length <= 1.25 * exact  # it keeps off the sphere where it can
    assert abs(aim[1]) > 0.3  # steering round, not into it


def test_walled_in_there_is_no_way_and_the_escape_hovers():
    ring = [(4.0 * math.cos(a), 4.0 * math.sin(a), 1.0)
            for a in (2 * math.pi * k / 10 for k in range(10))]
    length, aim, way, fleet = planned((0.0, 0.0), (20.0, 0.0), ring)
    assert length == math.inf and not way
    scratch_i = np.zeros((N_SI, len(ring)), dtype=np.int64)
    scratch_i[SI_ACTIVE] = 1
    v, omega, along, vx, vy = follow(fleet.CF, fleet.P, fleet.OF, 0, len(ring), 0.0, 0.0, 0.0,
                                     scratch_i)
    assert (v, omega, vx, vy) == (0.0, 0.0, 0.0, 0.0)


def test_the_plan_remembers_a_wall_the_square_has_left_behind():
    # a deep U open towards -x, T behind its bottom; the vehicle near the mouth, the
    # bottom (x 10.65-13.35 m) beyond the 8 m square: forgotten, the way out of the square
    # runs on into the U, to the wall it came from (the escape swung between the two
    # until stuck); remembered, the way leaves by the mouth
    _, target, obstacles = u_shape(12.0, 3.0, 1.0)
    here = (0.55, -1.0)
    everything = range(len(obstacles))
    near = [j for j, (x, _, _) in enumerate(obstacles) if x < 11.0]
    _, aim_forgot, way, _ = planned(here, target, obstacles, seen=near)
    assert way and aim_forgot[0] > here[0] + 1.0
    _, aim, way, _ = planned(here, target, obstacles, seen=everything)
    assert way and aim[0] < here[0] - 1.0


def test_the_memory_holds_static_obstacles_and_moving_ones_only_in_sight():
    fleet = Fleet([scenario((0.0, 0.0), (20.0, 0.0), [(15.0, 0.0, 1.0)])], halt=True, log=False)
    fleet.observe()
    fleet.OI[0, 0, L.OI_ESC_SEEN] = 1  # seen in this escape, beyond the sensor now
    assert circle(fleet.OBS, fleet.OI, fleet.OF, 0, 0)[2] > 1.0
    fleet.OBS[0, 0, L.OB_MOTION] = L.MOTION_VELOCITY
    assert circle(fleet.OBS, fleet.OI, fleet.OF, 0, 0)[2] == 0.0
    fleet.OI[0, 0, L.OI_DETECTED] = 1
    assert circle(fleet.OBS, fleet.OI, fleet.OF, 0, 0)[2] > 1.0
    fleet.OI[0, 0, L.OI_ESC_SEEN] = 0  # not seen in this escape
    assert circle(fleet.OBS, fleet.OI, fleet.OF, 0, 0)[2] == 0.0


def test_a_gap_the_oracle_passes_is_planned_through():
    # two spheres whose boundary circles leave 0.4 m: more than the oracle's 0.3 m corridor
    # and twice the plan's wall clearance; round their ends is 4 m longer
    half_gap = 0.2
    wall = [(3.0, y * (1.85 + half_gap), 1.5) for y in (-1.0, 1.0)]
    length, aim, way, _ = planned((0.0, 0.0), (9.0, 0.0), wall)
    assert 2 * half_gap > 2 * PLAN_MIN_CLEAR
    assert way and length < 9.0 * 1.6
    assert abs(aim[1]) < 0.3


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-6.0, 6.0), st.floats(-6.0, 6.0), st.floats(0.3, 2.0)),
                max_size=12),
       st.floats(-30.0, 30.0), st.floats(-30.0, 30.0))
def test_plan_is_finite_and_steers_outside_every_wall(obstacles, tx, ty):
    start = (0.0, 0.0)
    if math.hypot(tx, ty) < 1.0:
        tx += 5.0
    obstacles = [(x, y, r) for x, y, r in obstacles
                 if math.hypot(x, y) > r + 0.35 + 0.05 and math.hypot(x - tx, y - ty) > r + 0.4]
    length, aim, way, _ = planned(start, (tx, ty), obstacles)
    assert math.isfinite(aim[0]) and math.isfinite(aim[1])
    assert way == math.isfinite(length)
    if way:
        assert length >= math.hypot(tx, ty) - 0.2
        for x, y, r in obstacles:
            # the aim is a cell outside every wall (or T itself)
            assert math.hypot(aim[0] - x, aim[1] - y) >= r + 0.35 - 1e-9 or aim == (tx, ty)


def clutter_field(index, obstacles, radius, spacing, escape):
    """Field ``index`` of the clutter benchmark's kind (seed 2018), 90 s."""
    batch = {
        "name": "clutter", "base": "paper-single-left",
        "overrides": {"sim.duration": 90, "controller.escape": escape},
        "random": {"fields": index + 1, "seed": 2018, "obstacles": list(obstacles),
                   "radius": list(radius), "spacing": spacing, "clearance": 2.0,
                   "region": [[-2, 3], [14, 21]]}}
    return plan_batch(batch, scenario_dir=SCENARIOS).runs[index].scenario


def fly_dense_field(index, safety="brake"):
    """Field ``index`` of the 30-50 density flown with the escape on: it must arrive
    without touching a sphere; returns the result for the test's own checks."""
    sc = clutter_field(index, (30, 50), (0.2, 1.0), 0.8, "follow")
    if safety != sc.controller.safety:
        sc = replace(sc, controller=replace(sc.controller, safety=safety))
    r = simulate(sc)
    assert r.outcome.value == "arrived"
    assert r.min_clearance > 0.0
    return r


def test_escape_leaves_a_pocket_it_entered_through_a_narrow_gap():
    # 30-50 field 12: the law slips into a pocket through a gap narrower than twice the
    # earlier follower's 0.5 m clearance, which then circled the pocket until stuck. The
    # safety layer leaves the law's pass through the gap alone (no brake from it could
    # come inside a sphere), so with the layer on as off the escape leads it out
    for safety in ("off", "brake"):
        r = fly_dense_field(12, safety=safety)
        assert "follow" in [e.type for e in r.events]


def test_escape_hands_back_only_with_the_line_to_t_open():
    # 30-50 field 79: an escape on the plan that handed back as soon as T's bearing left
    # the armed cones (the boundary follower's rule) let the law fall back into the same
    # pocket, and the run timed out in a second escape
    r = fly_dense_field(79)
    kinds = [e.type for e in r.events]
    assert kinds.count("follow") == 1 and "leave_follow" in kinds


def test_escape_engages_on_a_loop_too_wide_to_revisit():
    # 30-50 field 162: the law circles the whole field, a loop of some 45 s that never
    # came back within stuck_radius of the trail's reach, so the escape (which waited
    # for revisiting) never engaged and the run timed out
    r = fly_dense_field(162)
    assert "follow" in [e.type for e in r.events]


def test_the_field_where_the_escape_touched_a_sphere_arrives_untouched():
    # 30-50 field 884: without departure 15 the law leaves the vehicle wedged at rest a
    # few micrometres off a sphere for 11 s, and an escape engaged there touches the
    # sphere (-1e-7 m) as it turns along its way. With the line to T open past it the
    # law hands over to the approach (docs/method.md, departure 15): the run arrives
    # untouched without the escape, which never starts from that wedge
    r = fly_dense_field(884)
    assert "follow" not in r.trajectory.column("mode")


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 39), st.floats(0.0, 100.0)), min_size=1, max_size=120))
def test_the_plans_heap_settles_cells_in_order_of_cost(pushes):
    # the indexed heap in the scratch rows (no allocation): a cell pushed again with a
    # lower cost moves up, with a higher one it is left as it is (what plan() does)
    scratch_f = np.full((N_SF_PLAN, 40), np.inf)
    scratch_i = np.full((N_SI_PLAN, 40), -1, dtype=np.int64)
    size = 0
    best = {}
    for k, c in pushes:
        if c < scratch_f[SF_COST, k]:
            size = _lower(scratch_f, scratch_i, size, k, c)
            best[k] = c
    assert size == len(best)
    popped = []
    while size > 0:
        k, size = _pop(scratch_f, scratch_i, size)
        popped.append(k)
    assert sorted(popped) == sorted(best)
    costs = [best[k] for k in popped]
    assert costs == sorted(costs)
    assert (scratch_i[SI_POS] == -1).all()


def test_the_plan_reads_only_cells_it_has_written():
    # a fleet's scratch rows are zeroed only in the obstacle slots' columns
    # (kernel.guidance_scratch): the plan must write every cell of its grid, and put a
    # cell in its heap, before it reads it. With anything at all in the rest, and in
    # the float rows, which are never zeroed, an escape flies the very same numbers.
    start, target, obstacles = u_shape(12.0, 3.0, 1.0)
    sc = scenario(start, target, obstacles, duration=120.0, escape="follow")
    flown = []
    for dirty in (False, True):
        fleet = Fleet([sc], halt=True, log=True)
        m = fleet.OBS.shape[1]
        assert fleet.scratch_f.shape[1] > m and not fleet.scratch_i[:, :m].any()
        if dirty:
            fleet.scratch_f[:] = np.nan
            fleet.scratch_i[:, m:] = -7  # a place in the heap, a next cell: both wrong
        fleet.run()
        flown.append((fleet.X.copy(), fleet.CF.copy(), fleet.CI.copy(),
                      [e.to_dict() for e in fleet.events(0)]))
    (x0, cf0, ci0, ev0), (x1, cf1, ci1, ev1) = flown
    assert "follow" in [e["type"] for e in ev0]
    assert ev0 == ev1
    assert np.array_equal(x0, x1) and np.array_equal(ci0, ci1)
    assert np.array_equal(cf0, cf1, equal_nan=True)


def test_from_the_mouth_of_a_u_the_escape_goes_round_it_instead_of_swinging_in_and_out():
    # The vehicle starts inside a U of overlapping spheres (rotated 54 deg), T behind its
    # bottom. The escape planned over the square of the sensor's reach round the vehicle:
    # out at the mouth the bottom had left the square, every way out of it crossed a wall
    # seen before and was as dear as any other, and the nearest to T led back in; inside,
    # the way led out again. It swung 3 m in and out every 8 s until stuck at 120 s. The
    # memory's map of every wall seen gives the way round the outside its true length.
    spheres = [[7.277, 6.876], [6.177, 5.352], [5.076, 3.827], [3.976, 2.302], [2.875, 0.777],
               [15.79, 0.732], [11.388, -5.367], [14.088, 1.961], [9.686, -4.138],
               [12.385, 3.19], [7.983, -2.909], [10.683, 4.418], [6.281, -1.68], [8.98, 5.647],
               [4.578, -0.451]]
    sc = scenario_from_dict({
        "name": "u", "start": {"position": [12.403, -0.699, 10], "speed": 0.414,
                               "heading_deg": 167.464},
        "target": {"position": [-0.863, 9.866, 10]},
        "obstacles": [{"id": f"O{k}", "position": [x, y, 10], "radius": 1.079}
                      for k, (x, y) in enumerate(spheres)],
        "controller": {"escape": "follow"}, "sim": {"duration": 200}})
    r = simulate(sc)
    assert r.outcome.value == "arrived", (r.outcome, r.end_time)
    assert r.min_clearance > 0.0 and r.end_time < 80.0
