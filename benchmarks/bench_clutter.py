"""Avoidance in clutter: outcomes over seeded random fields at three densities.

For each density, ``--fields`` seeded fields (default 1000) between the
paper's start and target (the region of examples/batch-random-fields.json,
start and target kept 2 m clear of every boundary sphere) are flown with the
escape on (``controller.escape = "follow"``, 90 s each) and off (``"none"``,
the paper's law alone, 1800 s each: the stuck rule waits for rest or a state that
has kept recurring for 15 stuck windows, which in clutter can take over ten minutes)
through the batch runner. The
solvability oracle (quadavoid_app/oracle.py: a path keeping a 0.3 m corridor)
says which fields can be solved and how long their shortest path is.

Printed per density and escape: the budget, runs, collisions, arrivals on the solvable
fields, stuck and timeout, path ratio (flown / shortest, arrived runs)
median and p95, arrival time median and p95, and how many of the stuck runs
were true local minima (quadavoid_app.oracle.local_minima: flown on for three
more stuck windows they get no closer to T, and the line from where they
stopped to T is blocked), and for the others (the check) whether, flown on,
they got on or stayed with the line to T open. The targets: no collision anywhere; with the
escape, arrival on at least 99.5 % of the solvable fields; without it, stuck
the only other outcome and only in true local minima; path ratio median at
most 1.3 on the 8-15 density.

    .venv/bin/python benchmarks/bench_clutter.py [--fields 1000] [--threads 2] [--rows FILE]
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitting import record  # noqa: E402

from quadavoid_app.batch.aggregate import aggregate  # noqa: E402
from quadavoid_app.batch.runner import default_threads, run_batch  # noqa: E402
from quadavoid_app.batch.spec import load_batch_file, plan_batch  # noqa: E402
from quadavoid_app.oracle import local_minima  # noqa: E402

DENSITIES = {
    # the three densities, name: (obstacles, radius [m], spacing [m])
    "3-6": ((3, 6), (0.5, 2.0), 0.5),
    "8-15": ((8, 15), (0.5, 2.5), 0.3),
    "30-50": ((30, 50), (0.2, 1.0), 0.8),
}


# The escape's budget [s]. The paper's law alone creeps and loops for
# minutes before it gets on or settles: the stuck rule waits until the vehicle is at
# rest for a stuck window or its state has kept recurring for STUCK_HOLD stuck windows
# after the last progress (core/guidance/monitor.py), no fixed time, so the budget is
# long enough for every run to end arrived or stuck: about twice the latest stuck event
# and the latest arrival of the 3000 fields (docs/clutter.md).
BUDGET = 90.0
BUDGET_NONE = 1800.0


def budget(escape: str) -> float:
    """Simulated time a run gets [s]."""
    return BUDGET_NONE if escape == "none" else BUDGET


def batch(density: str, fields: int, escape: str, seed: int) -> dict:
    base = load_batch_file(ROOT / "examples" / "batch-random-fields.json").model_dump()
    b = copy.deepcopy(base)
    count, radius, spacing = DENSITIES[density]
    b["name"] = f"clutter-{density}-{escape}"
    b["overrides"] = {"sim.duration": budget(escape), "controller.escape": escape}
    b["random"].update(fields=fields, seed=seed, obstacles=list(count), radius=list(radius),
                       spacing=spacing, clearance=2.0)
    return b


def pct(agg_part: dict | None, p: int) -> str:
    if not agg_part or agg_part.get(f"p{p}") is None:
        return "-"
    return f"{agg_part[f'p{p}']:.2f}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fields", type=int, default=1000, help="fields per density")
    p.add_argument("--threads", type=int, default=default_threads())
    p.add_argument("--seed", type=int, default=2018)
    p.add_argument("--density", choices=[*DENSITIES, "all"], default="all")
    p.add_argument("--escape", choices=["follow", "none", "both"], default="both")
    p.add_argument("--rows", type=Path, help="write every run that did not arrive here (JSON lines)")
    args = p.parse_args()
    densities = list(DENSITIES) if args.density == "all" else [args.density]
    print(f"fields per density: {args.fields}, seed {args.seed}, threads {args.threads}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    head = ("| density | escape | budget [s] | runs | solvable | collided | arrived on solvable | "
            "stuck | of them true local minima | timeout | path ratio p50 | p95 | "
            "arrival time p50 [s] | p95 [s] |")
    lines = [head, "|---" * 14 + "|"]
    notes = []
    table: list[dict] = []
    escapes = ("follow", "none") if args.escape == "both" else (args.escape,)
    out = args.rows.open("w") if args.rows else None
    t0 = time.perf_counter()
    for escape in escapes:  # the escape's rows first: they are the targets' own
        for density in densities:
            plan = plan_batch(batch(density, args.fields, escape, args.seed),
                              scenario_dir=ROOT / "scenarios")
            result = run_batch(plan, threads=args.threads)
            agg = aggregate(result.rows).to_dict()
            stuck_runs = [plan.runs[r["run"]] for r in result.rows if r["outcome"] == "stuck"]
            minima = local_minima([run.scenario for run in stuck_runs])
            confirmed = sum(1 for lm in minima if lm is not None and lm.confirmed)
            # the check: which stuck runs were no true local minimum, and why
            got_on = [run.field_index for run, lm in zip(stuck_runs, minima, strict=True)
                      if lm is not None and not lm.no_way_on]
            line_open = [run.field_index for run, lm in zip(stuck_runs, minima, strict=True)
                         if lm is not None and lm.no_way_on and not lm.line_blocked]
            latest = max((r["end_time"] for r in result.rows if r["outcome"] == "stuck"),
                         default=None)
            notes.append(f"{density} {escape}: stuck, not a true local minimum: flown on it got "
                         f"on in fields {got_on or 'none'}; it got no further with the line to T "
                         f"open in fields {line_open or 'none'}; the latest stuck event at "
                         f"{'-' if latest is None else f'{latest:.1f} s'}")
            if out is not None:
                by_run = {run.index: lm for run, lm in zip(stuck_runs, minima, strict=True)}
                for r in result.rows:
                    if r["outcome"] != "arrived":
                        lm = by_run.get(r["run"])
                        out.write(json.dumps({"density": density, "escape": escape, **r,
                                              "local_minimum": None if lm is None else vars(lm)})
                                  + "\n")
                out.flush()
            share = ("-" if agg["arrival_on_solvable"] is None
                     else f"{agg['arrived_solvable']} ({100 * agg['arrival_on_solvable']:.1f} %)")
            lines.append(
                f"| {density} | {escape} | {budget(escape):.0f} | {agg['runs']} | {agg['solvable']} | "
                f"{agg['collided']} | "
                f"{share} | {agg['stuck']} | {confirmed} | {agg['timeout']} | {pct(agg['path_ratio'], 50)} | "
                f"{pct(agg['path_ratio'], 95)} | {pct(agg['arrival_time'], 50)} | "
                f"{pct(agg['arrival_time'], 95)} |")
            table.append({"density": density, "escape": escape, "budget [s]": budget(escape),
                          "runs": agg["runs"], "solvable": agg["solvable"], "collided": agg["collided"],
                          "arrived on solvable": share, "stuck": agg["stuck"],
                          "of them true local minima": confirmed, "timeout": agg["timeout"],
                          "path ratio p50": pct(agg["path_ratio"], 50),
                          "path ratio p95": pct(agg["path_ratio"], 95),
                          "arrival time p50 [s]": pct(agg["arrival_time"], 50),
                          "arrival time p95 [s]": pct(agg["arrival_time"], 95)})
            print(lines[-1], flush=True)
            print(notes[-1], flush=True)
    print()
    print("\n".join(lines))
    print()
    print("\n".join(notes))
    print(f"written: {record('clutter', table)}")
    print(f"\nwall time {time.perf_counter() - t0:.0f} s; "
          f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
