"""Moving obstacles: positions a function of simulated time, in the kernel and in results."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadavoid_app.core import Fleet, simulate
from quadavoid_app.errors import InvalidInput
from quadavoid_app.export import trajectory_csv, trajectory_json
from quadavoid_app.scenario_io import scenario_from_dict, scenario_to_dict


def scenario(obstacles, duration=20.0):
    return scenario_from_dict({
        "name": "m", "start": {"position": [0, 0, 10]}, "target": {"position": [40, 0, 10]},
        "obstacles": obstacles, "sim": {"duration": duration}})


FAR = 30.0  # obstacles kept far off the vehicle's line, so the runs are about motion only


def test_constant_velocity_positions_over_a_run():
    sc = scenario([{"id": "O1", "position": [10, FAR, 10], "radius": 1.0, "velocity": [0.5, -0.25, 0.1]}])
    r = simulate(sc)
    pos = r.trajectory.obstacle_positions
    t = r.trajectory.t
    assert pos is not None and pos.shape == (len(t), 1, 3)
    expected = np.stack([10 + 0.5 * t, FAR - 0.25 * t, 10 + 0.1 * t], axis=1)
    assert np.allclose(pos[:, 0, :], expected, atol=1e-12)


def test_path_loops_and_stops():
    square = [[0, FAR, 10], [4, FAR, 10], [4, FAR + 4, 10], [0, FAR + 4, 10]]
    loop = scenario([{"id": "O1", "radius": 1.0, "path": {"waypoints": square, "speed": 2.0}}])
    once = scenario([{"id": "O1", "radius": 1.0,
                      "path": {"waypoints": square, "speed": 2.0, "loop": False}}])
    assert loop.obstacles[0].position == (0.0, FAR, 10.0)  # the first waypoint by default
    f = Fleet([loop, once], log=True)
    f.run()
    for i in range(2):
        tr = f.trajectory(i)
        at = {round(t, 2): p for t, p in zip(tr.t, tr.obstacle_positions[:, 0, :], strict=True)}
        assert np.allclose(at[1.0], [2, FAR, 10])
        assert np.allclose(at[3.0], [4, FAR + 2, 10])
        # a lap is 16 m: at 8 s the loop is back at the start, the other has stopped at the end
        assert np.allclose(at[8.0], [0, FAR, 10] if i == 0 else [0, FAR + 4, 10])
        assert np.allclose(at[9.0], [2, FAR, 10] if i == 0 else [0, FAR + 4, 10])


def test_a_path_shifted_to_the_obstacle_position():
    sc = scenario([{"id": "O1", "position": [10, FAR, 10], "radius": 1.0,
                    "path": {"waypoints": [[0, 0, 0], [0, 10, 0]], "speed": 1.0, "loop": False}}])
    r = simulate(sc)
    k = int(np.searchsorted(r.trajectory.t, 4.0))
    assert np.allclose(r.trajectory.obstacle_positions[k, 0], [10, FAR + 4, 10])


def test_static_results_carry_no_positions_and_exports_carry_moving_ones():
    static = simulate(scenario([{"id": "O1", "position": [10, FAR, 10], "radius": 1.0}]))
    assert static.trajectory.obstacle_positions is None
    assert "O1_x" not in trajectory_csv(static.trajectory).splitlines()[0]
    moving = simulate(scenario([{"id": "O1", "position": [10, FAR, 10], "radius": 1.0,
                                 "velocity": [1, 0, 0]}]))
    header = trajectory_csv(moving.trajectory).splitlines()[0].split(",")
    assert header[-3:] == ["O1_x", "O1_y", "O1_z"]
    js = trajectory_json(moving.trajectory)
    json.dumps(js, allow_nan=False)
    assert js["obstacle_positions"][0][0] == [10, FAR, 10]
    assert len(js["obstacle_positions"]) == js["samples"]


def test_round_trip_of_moving_obstacles():
    sc = scenario([{"id": "O1", "position": [10, FAR, 10], "radius": 1.0, "velocity": [1, 0, 0]},
                   {"id": "O2", "radius": 1.0, "path": {"waypoints": [[5, -FAR, 10], [6, -FAR, 10]],
                                                        "speed": 0.5, "loop": False}}])
    again = scenario_from_dict(json.loads(json.dumps(scenario_to_dict(sc))))
    assert again == sc


def test_the_same_moving_run_twice_is_the_same():
    obs = [{"id": "O1", "position": [20, -6, 10], "radius": 1.0, "velocity": [0, 0.8, 0]}]
    a, b = simulate(scenario(obs, 40)), simulate(scenario(obs, 40))
    assert np.array_equal(a.trajectory.samples, b.trajectory.samples, equal_nan=True)


@pytest.mark.parametrize(("obstacle", "field"), [
    ({"path": {"waypoints": [[0, 0, 10]], "speed": 1.0}}, "obstacles[0].path.waypoints"),
    ({"path": {"waypoints": [[0, 9, 10], [1, 9, 10]], "speed": -1.0}}, "obstacles[0].path.speed"),
    ({"velocity": [1.0, math.inf, 0.0]}, "obstacles[0].velocity"),
    ({"velocity": [1.0, math.nan, 0.0]}, "obstacles[0].velocity"),
    ({"velocity": [1.0, 0.0, 0.0], "path": {"waypoints": [[0, 9, 10], [1, 9, 10]], "speed": 1.0}},
     "obstacles[0].velocity"),
    ({"path": {"waypoints": [[0, 9, 10]] * 9, "speed": 1.0}}, "obstacles[0].path.waypoints"),
])
def test_bad_motion_names_the_field(obstacle, field):
    ob = {"id": "O1", "position": [10, 9, 10], "radius": 1.0, **obstacle}
    with pytest.raises(InvalidInput) as exc:
        scenario([ob])
    assert exc.value.field == field


# --- moving shapes: a cylinder's faces and every column of a mesh move with it --------------


def _moved_rows(sc, t_end):
    """Fleet of ``sc`` advanced to about t_end [s]: (guidance time, rows at t = 0, OBS rows)."""
    from quadavoid_app.core import layout as L

    f = Fleet([sc], log=False)
    f.advance(int(round(t_end / sc.sim.dt)))
    rows0 = [r for ob in sc.obstacles for r in ob.rows()]
    obs = f.OBS[0, :len(rows0)]
    # the obstacles stand where they were at the last guidance update
    t = (obs[0, L.OB_X] - obs[0, L.OB_X0]) / sc.obstacles[0].velocity[0]
    return t, rows0, obs


def test_a_moving_cylinder_takes_its_base_and_top_along():
    from quadavoid_app.core import layout as L

    v = (0.5, 0.0, 0.25)
    sc = scenario([{"id": "C1", "shape": "cylinder", "position": [10, FAR, 0], "radius": 1.0,
                    "height": 4.0, "velocity": list(v)}])
    t, rows0, obs = _moved_rows(sc, 3.0)
    assert 2.5 < t <= 3.0
    (_, x, y, z, _, base, top), = rows0
    assert np.allclose(obs[0, [L.OB_X, L.OB_Y, L.OB_Z]], [x + v[0] * t, y, z + v[2] * t])
    assert obs[0, L.OB_BASE] == pytest.approx(base + v[2] * t)
    assert obs[0, L.OB_TOP] == pytest.approx(top + v[2] * t)
    assert obs[0, L.OB_TOP] - obs[0, L.OB_BASE] == pytest.approx(4.0)


def test_a_moving_mesh_moves_every_column_alike():
    from conftest import SCENARIOS

    from quadavoid_app.core import layout as L

    v = (0.4, -0.2, 0.3)
    sc = scenario_from_dict({
        "name": "m", "start": {"position": [0, 0, 10]}, "target": {"position": [40, 0, 10]},
        "obstacles": [{"id": "B1", "shape": "mesh", "mesh": "meshes/block.stl",
                       "position": [10, FAR, 0], "velocity": list(v)}],
        "sim": {"duration": 20.0}}, SCENARIOS)
    t, rows0, obs = _moved_rows(sc, 3.0)
    assert len(rows0) > 1 and 2.5 < t <= 3.0
    for j, (_, x, y, z, r, base, top) in enumerate(rows0):
        assert np.allclose(obs[j, [L.OB_X, L.OB_Y, L.OB_Z]],
                           [x + v[0] * t, y + v[1] * t, z + v[2] * t]), j
        assert obs[j, L.OB_R] == r
        assert obs[j, [L.OB_BASE, L.OB_TOP]] == pytest.approx([base + v[2] * t, top + v[2] * t])
    # results carry the mesh's own position (its origin), one per obstacle
    r = simulate(sc)
    pos = r.trajectory.obstacle_positions
    assert pos.shape == (len(r.trajectory.t), 1, 3)
    assert np.allclose(pos[:, 0, :], np.array([10, FAR, 0]) + np.outer(r.trajectory.t, v))


def test_a_rising_cylinder_enters_the_flight_plane():
    """A cylinder standing below the flight plane, on the vehicle's line, is no
    obstacle at first; rising at 1 m/s, its top reaches the plane and the
    guidance sees its section (and avoids it, no collision)."""
    sc = scenario([{"id": "C1", "shape": "cylinder", "position": [20, 0, 0], "radius": 1.0,
                    "height": 4.0, "velocity": [0, 0, 1.0]}], duration=40.0)
    r = simulate(sc)
    detect = [e for e in r.events if e.type == "detect"]
    assert detect and detect[0].t > 4.0  # the top (4 m, rising) is within reach of 10 m only then
    assert "activate" in [e.type for e in r.events]
    assert r.outcome.value == "arrived"
    at_rest = simulate(scenario([{"id": "C1", "shape": "cylinder", "position": [20, 0, 0],
                                  "radius": 1.0, "height": 4.0}], duration=40.0))
    assert [e.type for e in at_rest.events] == ["arrive"]  # flown over, never seen


def test_static_rows_are_packed_as_the_kernel_places_them():
    # a static obstacle is packed without the compiled displacement (zero): the same row,
    # signed zeros included, as the kernel's position at any time
    from quadavoid_app.core import layout as L
    from quadavoid_app.core.simulate import obstacle_positions, pack_obstacle

    sc = scenario([{"id": "S", "position": [-0.0, 9.0, 10.0], "radius": 1.0},
                   {"id": "C", "shape": "cylinder", "position": [3.0, -0.0, 0.0], "radius": 0.5,
                    "height": 4.0}])
    for ob in sc.obstacles:
        out = np.zeros((1, L.N_OB))
        pack_obstacle(out, ob, 7.5)
        kernel = obstacle_positions(out[0], np.array([7.5]))[0]
        assert out[0, L.OB_MOTION] == L.MOTION_STATIC
        assert [math.copysign(1.0, v) for v in out[0, L.OB_X:L.OB_Z + 1]] == \
            [math.copysign(1.0, v) for v in kernel]
        assert np.array_equal(out[0, L.OB_X:L.OB_Z + 1], kernel)
        (_, x, y, z, _, base, top), = ob.rows()
        assert (out[0, L.OB_BASE], out[0, L.OB_TOP]) == (base, top)
