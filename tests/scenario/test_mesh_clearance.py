"""A mesh obstacle measured as it is: its covering holds every section of each slab,
and collision and clearance are the mesh's own (core/facets.py), checked with trimesh."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from quadavoid_app.core import Fleet
from quadavoid_app.scenario_io import scenario_from_dict
from quadavoid_app.shapes import cover_mesh

BALL_R = 2.5


def _ball(tmp_path):
    ball = trimesh.creation.icosphere(subdivisions=3, radius=BALL_R)
    ball.apply_translation((0.0, 0.0, BALL_R))  # its base on the ground
    path = tmp_path / "meshes" / "ball.stl"
    path.parent.mkdir(parents=True, exist_ok=True)
    ball.export(path)
    return ball


def test_the_covering_holds_every_section_of_its_slab():
    # a column covers its whole slab: a section cut at the slab's middle alone misses
    # the slab's wider end (at the ball's top slab by 0.3 m)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=BALL_R)
    cover = cover_mesh(ball)
    points = np.vstack([ball.vertices, trimesh.sample.sample_surface(ball, 20000, seed=3)[0]])
    outside = np.full(len(points), np.inf)
    for c in cover.columns:
        band = (points[:, 2] >= c.z_lo - 1e-9) & (points[:, 2] <= c.z_hi + 1e-9)
        d = np.hypot(points[:, 0] - c.x, points[:, 1] - c.y) - c.radius
        outside = np.where(band, np.minimum(outside, d), outside)
    assert np.all(np.isfinite(outside))  # every point lies in some column's band
    assert outside.max() <= 1e-6


@pytest.mark.parametrize("altitude, offset", [(2.5, 3.05), (4.0, 2.2), (3.3, 0.4), (1.2, 2.6),
                                              (4.6, 1.5), (0.4, 0.0)])
def test_a_ball_pass_reports_the_ball_s_own_clearance(tmp_path, altitude, offset):
    # passes of an icosphere (1280 triangles) at several heights and offsets: the least
    # clearance a run reports is trimesh's at its logged positions (logged at every
    # guidance update), within 1 mm, so neither arrived nor collided is decided by the
    # covering's circles
    ball = _ball(tmp_path)
    sc = scenario_from_dict({
        "name": "ball", "start": {"position": [-10.0, offset, altitude]},
        "target": {"position": [10.0, offset, altitude]},
        "obstacles": [{"id": "B", "shape": "mesh", "mesh": "meshes/ball.stl", "position": [0, 0, 0]}],
        "sim": {"duration": 30.0, "log_rate": 100.0}}, tmp_path)
    fleet = Fleet([sc], halt=True, log=True)
    fleet.run()
    res = fleet.result(0)
    traj = res.trajectory
    points = np.column_stack([traj.raw("x"), traj.raw("y"), traj.raw("z")])
    exact = -trimesh.proximity.signed_distance(ball, points) - sc.vehicle.radius
    assert res.min_clearance == pytest.approx(float(exact.min()), abs=1e-3)
    if res.outcome.value == "collided":
        assert exact[-1] <= 1e-3
    else:
        assert exact.min() >= -1e-3


def test_the_surface_distance_is_trimesh_s_inside_and_out():
    from quadavoid_app.core import layout as L
    from quadavoid_app.core.facets import surface_distance

    ball = trimesh.creation.icosphere(subdivisions=2, radius=BALL_R)
    tri = ball.triangles.reshape(-1, 9).copy()
    OBS = np.zeros((1, 1, L.N_OB))
    OBS[0, 0, L.OB_BASE], OBS[0, 0, L.OB_TOP] = -BALL_R, BALL_R
    OBS[0, 0, L.OB_NTRI] = len(tri)
    rng = np.random.default_rng(5)
    points = rng.uniform(-3.5, 3.5, (300, 3))
    ours = [surface_distance(OBS, tri, 0, 0, *p) for p in points]
    theirs = -trimesh.proximity.signed_distance(ball, points)
    assert np.allclose(ours, theirs, atol=1e-9)
