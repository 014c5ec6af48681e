"""Plots and animations draw moving obstacles where they are, not where they started."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MOVING_SCENE
from matplotlib import animation as mpl_animation
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from quadavoid_app import plots
from quadavoid_app.animation import animate_run
from quadavoid_app.core import layout as L
from quadavoid_app.core import simulate
from quadavoid_app.scenario_io import scenario_from_dict


@pytest.fixture(scope="module")
def flown():
    sc = scenario_from_dict(MOVING_SCENE)
    return sc, simulate(sc)


def _circles(ax) -> list[Circle]:
    return [p for p in ax.patches if isinstance(p, Circle)]


def test_the_path_plot_draws_a_moving_obstacle_at_the_closest_approach(flown):
    sc, result = flown
    fig = Figure()
    plots._path_2d(fig, result, plots._refs(result, sc))
    ax = fig.axes[0]
    traj = result.trajectory
    k = int(np.nanargmin(traj.distances[:, 1]))
    assert traj.t[k] > 3.0  # it has moved well away from its start by then
    where = traj.obstacle_positions[k, 1, :2]
    centres = [tuple(np.round(c.center, 6)) for c in _circles(ax)]
    assert tuple(np.round(where, 6)) in centres  # R_ob and the boundary, where it was
    assert (25.0, 0.5) not in centres  # not where it started
    assert (12.0, 6.0) in centres  # the one at rest stays where it is
    track = [ln for ln in ax.lines if ln.get_label() == "moving obstacle's centre track"]
    assert len(track) == 1
    assert np.allclose(track[0].get_xdata(), traj.obstacle_positions[:, 1, 0])
    assert plots.moving_track(traj, "O1") is None


def test_the_animation_draws_each_moving_obstacle_where_it_is_at_each_frame(flown, tmp_path, monkeypatch):
    sc, result = flown
    seen = {}

    class Capture(mpl_animation.FuncAnimation):
        def __init__(self, fig, func, *args, **kwargs):
            super().__init__(fig, func, *args, **kwargs)
            seen["fig"], seen["draw"] = fig, func

        def save(self, *args, **kwargs):  # draw the frames by hand instead of writing them
            self._draw_was_started = True

    monkeypatch.setattr(mpl_animation, "FuncAnimation", Capture)
    animate_run(result, sc, tmp_path / "a.gif", fps=1.0, speed=1.0)
    ax = seen["fig"].axes[0]
    traj = result.trajectory
    for frame in (0, 4, 8):
        seen["draw"](frame)
        k = int(np.searchsorted(traj.t, float(frame), side="right")) - 1
        where = traj.obstacle_positions[k, 1, :2]
        centres = [c.center for c in _circles(ax)]
        assert sum(np.allclose(c, where, atol=1e-9) for c in centres) == 2  # body and boundary
        if frame:
            assert not any(np.allclose(c, (25.0, 0.5)) for c in centres)
    # the cone of O2 at frame 8 points at it there: one of the cone's polygons has its
    # bisector towards the obstacle's centre of that frame
    seen["draw"](8)
    k = int(np.searchsorted(traj.t, 8.0, side="right")) - 1
    p = traj.samples[k, [L.LG_X, L.LG_Y]]
    where = traj.obstacle_positions[k, 1, :2]
    cones = next(c for c in ax.collections if isinstance(c, PolyCollection))
    bearing = np.arctan2(*(where - p)[::-1])
    tips = [pth.vertices for pth in cones.get_paths()]  # vehicle, then the two tangent points
    bisectors = [np.arctan2(*((v[1] + v[2]) / 2 - v[0])[::-1]) for v in tips]
    assert bisectors and min(abs(b - bearing) for b in bisectors) < 1e-6


def test_batch_worst_paths_draw_a_moving_obstacle_where_it_was(flown):
    from quadavoid_app.batch.plots import paths_figure
    from quadavoid_app.batch.spec import RunSpec

    sc, result = flown
    run = RunSpec(index=0, scenario=sc, base="inline-moving")
    fig = paths_figure([(run, {"min_clearance": result.min_clearance}, result)])
    traj = result.trajectory
    k = int(np.nanargmin(traj.distances[:, 1]))
    centres = [tuple(np.round(c.center, 6)) for c in _circles(fig.axes[0])]
    assert centres.count(tuple(np.round(traj.obstacle_positions[k, 1, :2], 6))) == 2
    assert (25.0, 0.5) not in centres
