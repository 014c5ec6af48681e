"""01: one headless run from Python, its events, and the paper's figures.

Loads the paper's single-obstacle scenario, moves the obstacle a little,
runs it, prints the events and writes the figure set next to this file
(or into the folder given as the first argument).

    .venv/bin/python examples/01_headless_run.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import quadavoid_app as qa

ROOT = Path(__file__).resolve().parent.parent
out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "out" / "01"

scenario = qa.load("paper-single-left")  # shipped with the package (or yours of that name)
# scenarios are frozen values: a change makes a new one, validated like a file
moved = qa.change(scenario, {"name": "paper-single-left-moved", "obstacles.0.position": [7.0, 14.0, 10.0],
                             "obstacles.0.radius": 2.5})

for sc in (scenario, moved):
    result = qa.simulate(sc)
    print(f"{sc.name}: {result.outcome.value}, least clearance {result.min_clearance * 1000:.2f} mm")
    for event in qa.events(result):
        print("   ", event)

paths = qa.plot(result, out, moved)
print(f"{len(paths)} figures in {out}")
