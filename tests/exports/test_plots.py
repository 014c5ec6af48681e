"""quadavoid_app.plots: the paper's figure set written as PNG files."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg

from quadavoid_app.core import RunResult, Scenario, simulate
from quadavoid_app.core import layout as L
from quadavoid_app.plots import FIGURE_FILES, plot_run
from quadavoid_app.scenario_io import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXPECTED = [
    "path_2d.png", "path_3d.png", "distance.png", "heading_rate.png",
    "alpha_beta.png", "tracking_error.png", "speed.png", "attitude.png",
]


@pytest.fixture(scope="module")
def single() -> tuple[Scenario, RunResult]:
    sc = load_scenario("paper-single-left", SCENARIOS)
    return sc, simulate(sc)


@pytest.fixture(scope="module")
def multi() -> tuple[Scenario, RunResult]:
    sc = load_scenario("paper-multi-20-22", SCENARIOS)
    return sc, simulate(sc)


def assert_figure_set(paths: list[str], out_dir: Path) -> None:
    """All eight figures, in order, each a real PNG with a picture on it."""
    assert paths == [str(out_dir / name) for name in EXPECTED]
    for p in paths:
        data = Path(p).read_bytes()
        assert data[:8] == PNG_SIGNATURE, p
        assert len(data) > 10_000, p
        img = mpimg.imread(p)
        assert img.ndim == 3 and img.shape[2] in (3, 4), p
        assert img.shape[0] >= 400 and img.shape[1] >= 600, (p, img.shape)
        rgb = (img[:, :, :3].reshape(-1, 3) * 255).astype(np.uint32)
        # a blank or flat image has one colour; a plot has axes, text and coloured lines
        assert rgb.std() > 5, p
        colours = np.unique((rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2])
        assert len(colours) > 20, p


def test_figure_names_are_the_documented_set():
    assert list(FIGURE_FILES) == EXPECTED


def test_plot_run_writes_every_figure(tmp_path, single):
    sc, result = single
    out = tmp_path / "a" / "b"  # nested and missing: created
    paths = plot_run(result, out, sc)
    assert_figure_set(paths, out)


def test_plot_run_without_scenario(tmp_path, single):
    _sc, result = single
    paths = plot_run(result, str(tmp_path), None)
    assert_figure_set(paths, tmp_path)


def test_plot_run_several_obstacles(tmp_path, multi):
    sc, result = multi
    assert len(result.trajectory.obstacle_ids) == 3
    assert_figure_set(plot_run(result, tmp_path, sc), tmp_path)


def test_overwrites_existing_files(tmp_path, single):
    sc, result = single
    (tmp_path / "speed.png").write_bytes(b"old")
    paths = plot_run(result, tmp_path, sc)
    assert Path(paths[EXPECTED.index("speed.png")]).read_bytes()[:8] == PNG_SIGNATURE


def test_nan_angles_are_gaps_not_errors(tmp_path, single):
    sc, result = single
    samples = result.trajectory.samples.copy()
    half = len(samples) // 2
    for col in (L.LG_ALPHA, L.LG_BETA, L.LG_E):
        samples[:half, col] = np.nan
    samples[:, L.LG_OBSTACLE] = np.where(np.arange(len(samples)) < half, -1, 0)
    traj = dataclasses.replace(result.trajectory, samples=samples)
    odd = dataclasses.replace(result, trajectory=traj)
    assert_figure_set(plot_run(odd, tmp_path, sc), tmp_path)


def test_run_without_events_plots(tmp_path, single):
    sc, result = single
    quiet = dataclasses.replace(result, events=())
    assert_figure_set(plot_run(quiet, tmp_path, sc), tmp_path)


def test_empty_trajectory_is_refused(tmp_path, single):
    sc, result = single
    traj = result.trajectory
    empty = dataclasses.replace(
        result,
        trajectory=dataclasses.replace(traj, samples=traj.samples[:0], distances=traj.distances[:0]),
    )
    with pytest.raises(ValueError, match="no trajectory samples"):
        plot_run(empty, tmp_path, sc)


def test_no_pyplot_figures_leak(tmp_path, single):
    from matplotlib import pyplot as plt

    sc, result = single
    before = plt.get_fignums()
    plot_run(result, tmp_path, sc)
    plot_run(result, tmp_path, None)
    assert plt.get_fignums() == before


def test_plotting_from_threads(tmp_path, single, multi):
    errors: list[BaseException] = []
    outputs: dict[str, list[str]] = {}

    def work(tag: str, sc: Scenario, result: RunResult) -> None:
        try:
            outputs[tag] = plot_run(result, tmp_path / tag, sc)
        except BaseException as exc:  # noqa: BLE001 - reported to the main thread
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(tag, *run))
               for tag, run in (("single", single), ("multi", multi))]
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=120)
    assert not errors
    for tag in ("single", "multi"):
        assert_figure_set(outputs[tag], tmp_path / tag)


def test_core_does_not_import_matplotlib():
    code = ("import sys, quadavoid_app.core, quadavoid_app.scenario_io; "
            "print(any(m == 'matplotlib' or m.startswith('matplotlib.') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
