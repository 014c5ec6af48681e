"""The ``quadavoid batch FILE`` command.

Expands the batch description, flies every run with a progress bar (in
this process on every core, or on a Dask cluster with ``--scheduler``),
prints the aggregate and, for a sweep, a table per grid point, writes one
row per run (``--out`` .csv or .parquet) and draws the sweep (``--plot``).
Ctrl-C stops promptly and still writes the rows finished so far.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

from ..errors import InvalidInput

__all__ = ["add_batch_parser", "run_batch_command"]


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError("must be at least 1")
    return value


def add_batch_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``batch`` subcommand to an argparse subparsers object; return its parser."""
    b = subparsers.add_parser(
        "batch", help="a parameter sweep or random obstacle fields, many runs at once",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run a batch description (see examples/batch-*.json): a base scenario "
                    "times a grid over named parameters and/or seeded random obstacle fields. "
                    "Flies in this process on every core, or on a Dask cluster with --scheduler; "
                    "prints the aggregate and a table per grid point.",
        epilog=("examples:\n"
                "  quadavoid batch examples/batch-k1-k2-grid.json --out out/grid.csv --plot out/grid\n"
                "  quadavoid batch examples/batch-random-fields.json --out out/fields.parquet\n"
                "  quadavoid batch examples/batch-laws.json --scheduler tcp://HOST:8786"))
    b.add_argument("file", metavar="FILE", help="batch description (JSON)")
    b.add_argument("--out", metavar="FILE", help="one row per run, .csv or .parquet")
    b.add_argument("--plot", metavar="DIR",
                   help="write the heat map and the worst runs' paths as PNG files")
    b.add_argument("--worst", type=int, default=6, metavar="N",
                   help="worst runs drawn with --plot or written with --mcap (default 6)")
    b.add_argument("--mcap", metavar="DIR",
                   help="fly the worst runs again and write each as an MCAP file for Foxglove")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this Dask scheduler (tcp://host:8786); default: in-process on every core")
    b.add_argument("--threads", type=_positive_int, default=None, metavar="N",
                   help="threads in-process (default: one per core)")
    b.add_argument("--block", type=_positive_int, default=None, metavar="N",
                   help="runs per block / Dask task (default: automatic)")
    b.add_argument("--no-oracle", action="store_true",
                   help="leave out the oracles' columns (solvable, avoidable, shortest_path, "
                        "path_ratio): the flights alone")
    b.add_argument("--json", action="store_true", help="print the aggregate as JSON")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.set_defaults(func=run_batch_command)
    return b


def _worst_mcap(rows: list[dict[str, Any]], plan: Any, out_dir: Path, worst: int) -> list[str]:
    """The ``worst`` worst runs flown again (runs are deterministic) as MCAP files."""
    from ..core import simulate
    from ..mcap_export import write_mcap
    from .plots import worst_runs

    written = []
    for row in worst_runs(rows, worst):
        run = plan.runs[row["run"]]
        result = simulate(run.scenario)
        path = out_dir / f"run-{run.index:05d}-{row.get('outcome') or 'failed'}.mcap"
        write_mcap(path, run.scenario, result.trajectory, result.events)
        written.append(str(path))
    return written


def run_batch_command(args: argparse.Namespace) -> int:
    """Run ``quadavoid batch``; returns the exit status (errors raise QuadavoidError)."""
    from tqdm import tqdm

    from .aggregate import aggregate, format_aggregate, format_grid, format_laws, write_rows
    from .runner import row_columns, run_batch
    from .spec import CLI_LIMITS, expand, load_batch_file

    out = Path(args.out) if args.out else None
    if out is not None and out.suffix.lower() not in (".csv", ".parquet"):
        raise InvalidInput("--out", "must end in .csv or .parquet")
    if args.worst < 0:
        raise InvalidInput("--worst", "must be 0 or more")
    from ..paths import scenario_dir

    plan = expand(load_batch_file(args.file), scenario_dir=scenario_dir(args), limits=CLI_LIMITS)
    parts = [f"{len({r.base for r in plan.runs})} base scenario(s)"]
    if plan.grid_keys:
        parts.append(f"grid over {', '.join(plan.grid_keys)}")
    if plan.description.get("random"):
        parts.append(f"{plan.description['random']['fields']} random fields")
    where = f" on {args.scheduler}" if args.scheduler else ""
    print(f"{plan.name}: {len(plan)} runs ({', '.join(parts)}){where}", file=sys.stderr)

    rows: list[dict[str, Any]] = []
    steps = 0
    t0 = time.perf_counter()
    bar = tqdm(total=len(plan), unit="run", desc=plan.name, disable=args.no_progress,
               file=sys.stderr, dynamic_ncols=True)

    def on_rows(block: list[dict[str, Any]]) -> None:
        nonlocal steps
        rows.extend(block)
        steps += sum(int(r.get("steps") or 0) for r in block)
        bar.update(len(block))
        rate = steps / max(1e-9, time.perf_counter() - t0)
        bar.set_postfix_str(f"{rate / 1e6:.1f} M vehicle-steps/s", refresh=False)

    cancel = threading.Event()
    interrupted = False
    result = None
    try:
        result = run_batch(plan, scheduler=args.scheduler, threads=args.threads, block=args.block,
                           cancel=cancel, on_rows=on_rows,
                           oracle=False if args.no_oracle else None)
    except KeyboardInterrupt:
        cancel.set()
        interrupted = True
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    # how the time went: CPU seconds flying and in the oracle, summed over the threads
    # (None if interrupted)
    flight = None if result is None else round(result.flight_time, 3)
    judged = None if result is None else round(result.oracle_time, 3)
    rows.sort(key=lambda r: r["run"])
    agg = aggregate(rows)
    columns = row_columns(plan.grid_keys)
    if out is not None:
        write_rows(out, rows, columns)
    plots: list[str] = []
    if args.plot and rows and not interrupted:
        from .plots import plot_batch

        plots = plot_batch(rows, plan, args.plot, worst=args.worst)

    if args.mcap and rows and not interrupted:
        plots.extend(_worst_mcap(rows, plan, Path(args.mcap), args.worst))

    if args.json:
        print(json.dumps({"name": plan.name, "total": len(plan), "finished": len(rows),
                          "wall_time": round(wall, 3), "vehicle_steps": steps,
                          "flight_time": flight, "oracle_time": judged,
                          "aggregate": agg.to_dict(), "rows_file": str(out) if out else None,
                          "plots": plots}, indent=2))
    else:
        print(format_aggregate(agg))
        grid = format_laws(rows, plan.grid_keys) or format_grid(rows, plan.grid_keys)
        if grid:
            print()
            print(grid)
        print()
        split = "" if flight is None else (f"; CPU time flight {flight:.2f} s, "
                                           f"oracle {judged:.2f} s")
        print(f"{len(rows)} of {len(plan)} runs in {wall:.2f} s, "
              f"{steps / max(1e-9, wall) / 1e6:.2f} million vehicle-steps/s{split}")
        if out is not None:
            print(f"rows: {out} ({len(rows)} rows)")
        if plots:
            print(f"plots: {', '.join(plots)}")
    if agg.failed:
        print(f"quadavoid: warning: {agg.failed} run(s) failed; their rows carry the error", file=sys.stderr)
    if interrupted:
        print("quadavoid: interrupted; the rows finished so far were kept", file=sys.stderr)
        return 130
    return 0
