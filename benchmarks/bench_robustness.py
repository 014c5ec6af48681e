"""Robustness: success of the four guidance laws against wind, noise and latency.

Each sweep flies the paper's four scenarios and seeded clutter fields of 8 to 15
obstacles (the 8-15 density of benchmarks/bench_clutter.py, 90 s each, escape on)
under one disturbance at a time, every law, ``--seeds`` seeds per value (the
turbulence's or the perception's seed: the replicates of a cell):

- ``turbulence``: Dryden none / light / moderate / severe (environment.wind);
- ``position_noise``: the vehicle's own position noise 0 - 0.5 m (perception);
- ``obstacle_noise``: each obstacle's centre noise 0 - 0.5 m (perception);
- ``latency``: obstacle detection latency 0 - 300 ms (perception).

Success is arrival without a collision (a collided run halts). Printed and recorded
("robustness") per sweep, set and value: runs, success, collisions and the least
clearance's p5 and p50, one column group per law; and per law the least disturbance
at which success falls below 95 %. The plots (success against the swept quantity,
a line per law) go to docs/robustness-<sweep>-<set>.png.

    .venv/bin/python benchmarks/bench_robustness.py [--seeds 20] [--fields 10] [--threads 2]
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_clutter import batch as clutter_batch  # noqa: E402
from sitting import record  # noqa: E402

from quadavoid_app.batch.aggregate import sweep_cells  # noqa: E402
from quadavoid_app.batch.plots import robustness_figure  # noqa: E402
from quadavoid_app.batch.runner import default_threads, run_batch  # noqa: E402
from quadavoid_app.batch.spec import plan_batch  # noqa: E402
from quadavoid_app.core import LAWS  # noqa: E402

PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]

SWEEPS = {
    # name: (the swept field, its values, the replicates' seed)
    "turbulence": ("environment.wind.turbulence", ["none", "light", "moderate", "severe"],
                   "environment.wind.seed"),
    "position_noise": ("perception.position_noise", [0.0, 0.05, 0.1, 0.2, 0.5], "perception.seed"),
    "obstacle_noise": ("perception.obstacle_noise", [0.0, 0.05, 0.1, 0.2, 0.5], "perception.seed"),
    "latency": ("perception.latency", [0.0, 0.05, 0.1, 0.2, 0.3], "perception.seed"),
}
SUCCESS_FLOOR = 0.95
"""The success rate below which a law is said to break down."""


def batches(sweep: str, seeds: int, fields: int) -> dict[str, dict]:
    """The sweep's batch descriptions, by set: the paper's scenarios, the clutter fields."""
    key, values, seed_key = SWEEPS[sweep]
    grid = {"controller.law": list(LAWS), key: values, seed_key: list(range(seeds))}
    out = {"paper": {"name": f"robustness-{sweep}-paper", "base": PAPER, "grid": grid}}
    if fields > 0:
        b = clutter_batch("8-15", fields, "follow", 2018)
        b["name"] = f"robustness-{sweep}-clutter"
        b["grid"] = copy.deepcopy(grid)
        out["clutter 8-15"] = b
    return out


def breakdown(cells: list[dict], values: list) -> dict[str, object]:
    """Per law, the least swept value at which success is below SUCCESS_FLOOR (None: never)."""
    out: dict[str, object] = {}
    for law in LAWS:
        mine = {str(c["value"]): c for c in cells if c["law"] == law}
        out[law] = next((v for v in values if mine.get(str(v)) is not None
                         and (mine[str(v)]["success_rate"] or 0.0) < SUCCESS_FLOOR), None)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20, help="seeds per value (replicates)")
    p.add_argument("--fields", type=int, default=10, help="clutter fields (0: the paper's alone)")
    p.add_argument("--sweeps", nargs="+", choices=list(SWEEPS), default=list(SWEEPS))
    p.add_argument("--threads", type=int, default=default_threads())
    p.add_argument("--plots", type=Path, default=ROOT / "docs", help="folder of the plots")
    args = p.parse_args()
    print(f"seeds {args.seeds}, clutter fields {args.fields}, threads {args.threads}; load average "
          f"before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    rows_out: list[dict] = []
    breakdowns: list[dict] = []
    cpu0, t0 = time.process_time(), time.perf_counter()
    steps = 0
    for sweep in args.sweeps:
        key, values, _ = SWEEPS[sweep]
        for name, desc in batches(sweep, args.seeds, args.fields).items():
            plan = plan_batch(desc, scenario_dir=ROOT / "scenarios")
            result = run_batch(plan, threads=args.threads, oracle=False)
            steps += sum(int(r["end_time"] / 0.001) for r in result.rows if r.get("end_time"))
            cells = sweep_cells(result.rows, key)
            by = {(str(c["value"]), c["law"]): c for c in cells}
            for v in values:
                row: dict = {"sweep": sweep, "set": name, "value": v}
                for law in LAWS:
                    c = by[(str(v), law)]
                    rate = c["success_rate"]
                    row[f"{law} success [%]"] = None if rate is None else round(100 * rate, 1)
                    row[f"{law} collided"] = c["collided"]
                    p5 = c["clearance"]["p5"]
                    row[f"{law} clearance p5 [m]"] = None if p5 is None else round(p5, 3)
                row["runs per law"] = by[(str(v), LAWS[0])]["runs"]
                rows_out.append(row)
                print(row, flush=True)
            broke = breakdown(cells, values)
            breakdowns.append({"sweep": sweep, "set": name, **{f"{law} below 95 % at": broke[law]
                                                             for law in LAWS}})
            print(breakdowns[-1], flush=True)
            fig = robustness_figure(result.rows, key)
            fig.suptitle(f"{name}: {len(result.rows)} runs, {args.seeds} seeds per value and law")
            args.plots.mkdir(parents=True, exist_ok=True)
            fig.savefig(args.plots / f"robustness-{sweep}-{name.split()[0]}.png")
    cpu = time.process_time() - cpu0
    wall = time.perf_counter() - t0
    load = os.getloadavg()
    print(f"wall {wall:.0f} s, CPU {cpu:.0f} s, about {steps / 1e6:.0f} M vehicle-steps; load "
          f"average after: {' '.join(f'{x:.2f}' for x in load)}")
    path = record("robustness", {"rows": rows_out, "breakdown": breakdowns,
                                 "seeds": args.seeds, "clutter_fields": args.fields,
                                 "wall_s": round(wall), "cpu_s": round(cpu),
                                 "load_after": [round(x, 2) for x in load]})
    print(f"written: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
