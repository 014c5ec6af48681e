"""01: one headless run from Python, its events, and the paper's figures.

Loads the paper's single-obstacle scenario, moves the obstacle a little,
runs it, prints the events and writes the figure set next to this file
(or into the folder given as the first argument).

    .venv/bin/python examples/01_headless_run.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from quadavoid_app.core import Obstacle, simulate, validate
from quadavoid_app.plots import plot_run
from quadavoid_app.scenario_io import load_scenario

ROOT = Path(__file__).resolve().parent.parent
out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "out" / "01"

scenario = load_scenario("paper-single-left")  # shipped with the package (or yours of that name)
# scenarios are frozen values: edits make new ones, validated like a file
moved = validate(scenario.with_obstacle(Obstacle("O1", (7.0, 14.0, 10.0), 2.5)))
moved = replace(moved, name="paper-single-left-moved")

for sc in (scenario, moved):
    result = simulate(sc)
    print(f"{sc.name}: {result.outcome.value}, least clearance {result.min_clearance * 1000:.2f} mm")
    for ev in result.events:
        print("   ", ev.to_dict())

paths = plot_run(result, out, moved)
print(f"{len(paths)} figures in {out}")
