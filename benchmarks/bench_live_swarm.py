"""A scene of several vehicles played live: does it keep real time, at what frame rate?

The live session plays ``--scenario`` (by default the shipped 16-vehicle swap) at time
scale 1 while the viewer draws it, optionally watched by a real browser (``--browser``:
Debian's Chromium under Playwright, software WebGL, as the viewer's tests use it). Over
``--seconds`` wall seconds after a warm-up second, it reports the simulated seconds per
wall second (1.0 is real time), the scene frames the viewer drew per second, the
states the session published per second and the process's CPU time per wall second
(every thread: the flight, the drawing, viser). Repeated ``--repeats`` times, medians
reported; the machine may be shared, so the load average is printed beside them.

On a shared machine those rates are the machine's spare CPU more than the code's cost,
so the CPU time of each part is measured too (medians): the flight's per simulated
second (``session.step``, in this thread) and the viewer's per frame (its drawing
thread's own CPU time in each call of ``Viewer.draw``: the scene alone, and the scene
with the panel, trails and plots, four times a second). ``frames_hz_one_core`` is what
one core then draws while flying in real time: (1 - flight CPU per simulated second)
divided by the CPU of an average frame.

    .venv/bin/python benchmarks/bench_live_swarm.py [--scenario swap-16] [--seconds 10]
        [--repeats 3] [--browser]
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitting import header, load, record  # noqa: E402

from quadavoid_app.scenario_io import load_scenario  # noqa: E402
from quadavoid_app.session import LiveSession  # noqa: E402
from quadavoid_app.viewer import Viewer  # noqa: E402

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _timed_draws(viewer: Viewer) -> dict[bool, list[float]]:
    """Wrap ``viewer.draw`` to keep its thread's CPU time per call [s], by panel or not."""
    spent: dict[bool, list[float]] = {False: [], True: []}
    draw = viewer.draw

    def timed(state: Any, *, panel: bool) -> None:
        c0 = time.thread_time()
        draw(state, panel=panel)
        spent[panel].append(time.thread_time() - c0)

    viewer.draw = timed  # type: ignore[method-assign]
    return spent


def _flight_cpu(session: LiveSession, repeats: int) -> float:
    """Median CPU time of one simulated second of the flight, stepped in this thread [s]."""
    periods = round(session.scenario.sim.control_rate)
    session.reset()
    out = []
    for _ in range(max(3, repeats)):
        c0 = time.thread_time()
        session.step(periods)
        out.append(time.thread_time() - c0)
    return statistics.median(out)


def _play(session: LiveSession, viewer: Viewer, seconds: float) -> dict[str, float]:
    """Play ``seconds`` wall seconds from the start; the rates over them."""
    published = [0]
    unsubscribe = session.subscribe(lambda state: published.__setitem__(0, published[0] + 1))
    session.reset()
    session.play()
    time.sleep(1.0)  # the first frames, the trails' first samples
    t0, f0, p0 = session.state().t, viewer.frames, published[0]
    w0, c0 = time.perf_counter(), time.process_time()
    time.sleep(seconds)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    t1, f1, p1 = session.state().t, viewer.frames, published[0]
    session.pause()
    unsubscribe()
    return {"real_time": (t1 - t0) / wall, "frames_hz": (f1 - f0) / wall,
            "published_hz": (p1 - p0) / wall, "cpu_per_wall": cpu / wall}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="swap-16", help="a shipped scenario of several vehicles")
    p.add_argument("--seconds", type=float, default=10.0, help="wall seconds measured per repeat")
    p.add_argument("--repeats", type=int, default=3, help="repeats (medians reported)")
    p.add_argument("--browser", action="store_true", help="watched by Chromium under Playwright")
    args = p.parse_args()
    print(header())
    sc = load_scenario(args.scenario, ROOT / "scenarios")
    session = LiveSession(sc)
    session.warm_up()
    viewer = Viewer(session, port=_free_port(), scenario_dir=ROOT / "scenarios")
    spent = _timed_draws(viewer)
    viewer.start()
    session.start()
    pw = browser = None
    try:
        if args.browser:
            from playwright.sync_api import sync_playwright

            pw = sync_playwright().start()
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1200, "height": 760})
            page.goto(viewer.url)
            page.wait_for_function("() => !document.body.innerText.includes('Connecting')", timeout=60_000)
            deadline = time.monotonic() + 60.0
            while not viewer.server.get_clients() and time.monotonic() < deadline:  # type: ignore[union-attr]
                time.sleep(0.1)
        runs = [_play(session, viewer, args.seconds) for _ in range(args.repeats)]
        session.pause()
        flight = _flight_cpu(session, args.repeats)
    finally:
        if browser is not None:
            browser.close()
        if pw is not None:
            pw.stop()
        session.stop()
        viewer.stop()
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    scene_s = statistics.median(spent[False]) if spent[False] else float("nan")
    panel_s = statistics.median(spent[True]) if spent[True] else float("nan")
    frames = len(spent[False]) + len(spent[True])
    mean_s = (sum(spent[False]) + sum(spent[True])) / frames if frames else float("nan")
    row = {"scenario": sc.name, "vehicles": sc.n_vehicles, "browser": bool(args.browser),
           "seconds": args.seconds, "repeats": args.repeats,
           **{k: round(v, 3) for k, v in med.items()},
           "min_frames_hz": round(min(r["frames_hz"] for r in runs), 2),
           "min_real_time": round(min(r["real_time"] for r in runs), 3),
           "flight_cpu_per_sim_s": round(flight, 4), "scene_frame_cpu_ms": round(1e3 * scene_s, 2),
           "panel_frame_cpu_ms": round(1e3 * panel_s, 2), "mean_frame_cpu_ms": round(1e3 * mean_s, 2),
           "frames_hz_one_core": round((1.0 - flight) / mean_s, 1) if mean_s > 0 else None,
           "load": load(), "cpus": os.cpu_count()}
    print(f"{'scenario':<10} {'vehicles':>8} {'browser':>7} {'real time x':>11} {'frames/s':>9} "
          f"{'(min)':>6} {'published/s':>11} {'cpu/wall':>8}")
    print(f"{row['scenario']:<10} {row['vehicles']:>8} {str(row['browser']):>7} {row['real_time']:>11.3f} "
          f"{row['frames_hz']:>9.1f} {row['min_frames_hz']:>6.1f} {row['published_hz']:>11.1f} "
          f"{row['cpu_per_wall']:>8.2f}")
    print(f"CPU: flight {row['flight_cpu_per_sim_s']:.3f} s per simulated s; a frame "
          f"{row['scene_frame_cpu_ms']:.1f} ms (scene), {row['panel_frame_cpu_ms']:.1f} ms (with the panel), "
          f"{row['mean_frame_cpu_ms']:.1f} ms on average: one core draws {row['frames_hz_one_core']} "
          "frames/s while flying in real time")
    print(f"load average: {row['load']}")
    print(f"written: {record('live-swarm', [row])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
