"""Memory of the live session's timeline: bytes per frame and the bound it flattens at.

Flies paper-multi-18-24 in the live session with a short history (60 s, 600 frames)
for 3 minutes of simulated time, and reports the Python heap the session holds after
each simulated minute (tracemalloc): it must stop growing once the history is full.
Then prints what one frame costs and so what the default bound (15 minutes, 9000
frames) costs. Run: .venv/bin/python benchmarks/bench_timeline.py
"""

from __future__ import annotations

import os
import tracemalloc
from pathlib import Path

from sitting import record

from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.session import FRAME_RATE, LiveSession

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    sc = load_scenario(str(ROOT / "scenarios" / "paper-multi-18-24.json"))
    tracemalloc.start()
    s = LiveSession(sc, history=60.0)
    base = tracemalloc.get_traced_memory()[0]
    period = sc.sim.dt * sc.sim.control_every
    per_minute = round(60.0 / period)
    held = []
    rows = []
    for minute in range(1, 4):
        for _ in range(per_minute // 1000):
            s._playing = True
            for _ in range(1000):
                s._advance_period()
                if s._fleet.outcome(0) is not None:  # keep it flying: move the target away
                    s.set_target((s.state().position[0] + 30.0, s.state().position[1] + 30.0, 10.0))
        held.append(tracemalloc.get_traced_memory()[0] - base)
        print(f"after {minute} min simulated: {len(s._frames)} frames, {held[-1] / 1e6:.2f} MB held")
        rows.append({"simulated [min]": minute, "frames": len(s._frames),
                     "held [MB]": round(held[-1] / 1e6, 2)})
    frames = list(s._frames)
    per_frame = sum(sum(a.nbytes for a in f.arrays.values()) for f in frames) / len(frames)
    print(f"array bytes per frame (3 obstacles): {per_frame:.0f} B; with object overhead about "
          f"{(held[-1]) / len(frames) / 1e3:.1f} kB (heap per frame, samples included)")
    print(f"default bound: 900 s x {FRAME_RATE:g} frames/s = {int(900 * FRAME_RATE)} frames "
          f"~ {int(900 * FRAME_RATE) * held[-1] / len(frames) / 1e6:.0f} MB; load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"written: {record('timeline', rows)}")


if __name__ == "__main__":
    main()
