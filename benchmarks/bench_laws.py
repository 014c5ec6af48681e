"""The four guidance laws on the same seeded fields, at rest and moving: outcomes and paths.

Flies ``examples/batch-laws.json`` (the paper's law, its relative variant, a
potential field and velocity obstacles over the same seeded random fields of
3 to 6 obstacles, first at rest and then moving at up to half the cruise
speed) through the batch runner, the path ``quadavoid batch`` takes, with the
solvability oracle's verdict on the fields at rest, and prints and records
one row per law and motion. Outcomes are simulated, so the machine's load does
not change them; the wall time is printed beside them.

    .venv/bin/python benchmarks/bench_laws.py [--fields 1000] [--threads 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitting import header, load, record  # noqa: E402

from quadavoid_app.batch.aggregate import format_laws, law_tables  # noqa: E402
from quadavoid_app.batch.runner import default_threads, run_batch  # noqa: E402
from quadavoid_app.batch.spec import load_batch_file, plan_batch  # noqa: E402


def motion(point: dict) -> str:
    lo, hi = point.get("random.speed") or (0, 0)
    return "at rest" if hi == 0 else f"moving, {lo:g}-{hi:g} m/s"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fields", type=int, default=1000, help="seeded fields (each flown by every law, twice)")
    p.add_argument("--threads", type=int, default=default_threads())
    args = p.parse_args()
    batch = load_batch_file(ROOT / "examples" / "batch-laws.json").model_dump()
    batch["random"]["fields"] = args.fields
    plan = plan_batch(batch, scenario_dir=ROOT / "scenarios")
    print(header())
    t0 = time.perf_counter()
    rows = run_batch(plan, threads=args.threads).rows
    wall = time.perf_counter() - t0
    print(format_laws(rows, plan.grid_keys))
    print(f"\n{len(rows)} runs in {wall:.1f} s, load average after: {load()}")
    table = []
    for t in law_tables(rows, plan.grid_keys):
        for r in t["laws"]:
            judged = r["solvable"] is not None
            table.append({
                "obstacles": motion(t["point"]), "law": r["law"], "collided": r["collided"],
                "arrived": f"{r['arrived']} / {r['solvable']} solvable" if judged else str(r["arrived"]),
                "stuck": r["stuck"], "timeout": r["timeout"],
                "path ratio p50 / path p50": (f"{r['path']:.3f}" if judged else f"{r['path']:.2f} m")
                if r["path"] is not None else None,
                "arrival p50 [s]": None if r["arrival p50 [s]"] is None else round(r["arrival p50 [s]"], 2),
                "least clearance [mm]": None if r["least clearance [mm]"] is None
                else round(r["least clearance [mm]"], 1)})
    print(f"written: {record('laws', table)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
