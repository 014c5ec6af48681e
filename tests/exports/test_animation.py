"""``quadavoid run --animate``: a top-down animation of the flight, written with matplotlib."""

from __future__ import annotations

import pytest
from app.test_cli import run
from conftest import SCENARIOS
from PIL import Image

from quadavoid_app.animation import animate_run
from quadavoid_app.core import simulate
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_scenario


def test_run_writes_a_gif_of_the_flight(tmp_path):
    out = tmp_path / "flight.gif"
    p = run("run", "paper-single-left", "--set", "sim.duration=3", "--animate", str(out))
    assert p.returncode == 0, p.stderr
    assert f"animation: {out}" in p.stdout
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == 31  # 3 s at 10 frames a second, both ends included
        first = im.convert("RGB").copy()
        im.seek(im.n_frames - 1)
        last = im.convert("RGB").copy()
    assert first.size == last.size and first.tobytes() != last.tobytes()  # it moves


def test_cones_are_drawn_while_an_obstacle_is_detected(tmp_path):
    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    result = simulate(sc)
    import numpy as np

    frames = {}
    for label, t in (("before", 1.0), ("during", 6.0)):
        out = tmp_path / f"{label}.gif"
        # one frame at time t: a trajectory cut at t
        from dataclasses import replace

        k = int(np.searchsorted(result.trajectory.t, t))
        cut = replace(result, trajectory=replace(result.trajectory, samples=result.trajectory.samples[:k + 1],
                                                 distances=result.trajectory.distances[:k + 1]))
        animate_run(cut, sc, out, fps=1.0, speed=100.0)
        with Image.open(out) as im:
            im.seek(im.n_frames - 1)
            frames[label] = np.asarray(im.convert("RGB"), dtype=int)
    red = np.array([0xE1, 0x2D, 0x3C])
    cyan = np.array([0x00, 0xBE, 0xFF])

    def count(img, colour, tol=40):
        return int((np.abs(img - colour).max(axis=2) < tol).sum())

    assert count(frames["before"], cyan) == 0
    assert count(frames["during"], cyan) > 20  # the tracked tangent line, thick
    assert count(frames["during"], red) > count(frames["before"], red)  # the tracked cone


def test_bad_animation_files_are_refused(tmp_path):
    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    result = simulate(sc)
    with pytest.raises(InvalidInput, match="--animate"):
        animate_run(result, sc, tmp_path / "flight.avi")
    p = run("run", "paper-single-left", "--animate", str(tmp_path / "x.png"))
    assert p.returncode == 2 and "--animate: must end in .gif or .mp4" in p.stderr


def test_worst_paths_say_how_far_from_t_a_run_ended():
    from dataclasses import replace

    from quadavoid_app.batch.plots import paths_figure
    from quadavoid_app.batch.spec import RunSpec

    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    short = replace(sc, sim=replace(sc.sim, duration=12.0))  # out of time on the way
    result = simulate(short)
    assert result.outcome.value == "timeout"
    fig = paths_figure([(RunSpec(index=0, scenario=short, base=sc.name), result.to_dict(), result)])
    title = fig.axes[0].get_title()
    x, y = result.trajectory.raw("x")[-1], result.trajectory.raw("y")[-1]
    left = ((x - sc.target[0]) ** 2 + (y - sc.target[1]) ** 2) ** 0.5
    assert f"timeout {left:.2f} m from T" in title


def test_serve_replay_of_an_unknown_run_is_one_clear_line(tmp_path):
    from conftest import free_port

    p = run("serve", "--replay", "0123456789ab", "--data", str(tmp_path / "data"),
            "--port", str(free_port()), "--viser-port", str(free_port()))
    assert p.returncode == 2
    assert "run '0123456789ab' not found" in p.stderr and "Traceback" not in p.stderr
