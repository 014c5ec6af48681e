"""The solvability oracle against the flight, and against the grid oracle of an older build.

Two parts, in one sitting:

1. **Agreement** on the clutter benchmark's fields (benchmarks/bench_clutter.py's
   generators, ``--fields`` per density): this build's exact oracle (the tangent
   visibility graph) and the grid oracle of the build in ``--against`` (0.1 m grid,
   pulled tight), on the same circles. Counted per density: fields whose
   ``solvable`` differs (each listed with its reason: which oracle sees a way
   through where), and, where both find a path, how much longer the grid's is
   than the exact one against the grid's documented error (corridor/2 x the angle
   the path turns, plus 0.5 %), with the largest excess.
2. **Cost** on ``--batch`` random fields of 3-6 obstacles
   (examples/batch-random-fields.json): CPU seconds of the flight and of the
   oracle's columns, summed over the threads (``quadavoid batch --json``'s
   ``flight_time`` and ``oracle_time``), and the whole command's wall time with
   the default columns and with ``--no-oracle``, for this build and the one in
   ``--against`` (which has no split: its oracle's share is its time with the
   columns less its time without).

Figures go to benchmarks/results/oracle.json (benchmarks/sitting.py's record).

    .venv/bin/python benchmarks/bench_oracle.py --against OLDER_CHECKOUT [--fields 200] [--batch 2000]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_clutter import DENSITIES, batch  # noqa: E402
from sitting import header, record  # noqa: E402

from quadavoid_app.batch.spec import plan_batch  # noqa: E402
from quadavoid_app.oracle import CORRIDOR, plane_circles, solvabilities  # noqa: E402

_GRID = """
import json, sys, time
from quadavoid_app.oracle import solvability_of_circles
problems = json.load(open(sys.argv[1]))
t = time.thread_time()
out = [solvability_of_circles(s, g, [tuple(c) for c in cs]) for s, g, cs in problems]
print(json.dumps({"cpu": time.thread_time() - t,
                  "found": [[f.solvable, f.shortest] for f in out]}))
"""


SLACK = 0.15
"""How much wider than the corridor a gap the 0.1 m grid may still close [m]."""


def problems_of(density: str, fields: int, seed: int) -> list:
    plan = plan_batch(batch(density, fields, "follow", seed), scenario_dir=ROOT / "scenarios")
    return [(list(r.scenario.start[:2]), list(r.scenario.target[:2]),
             [list(c) for c in plane_circles(r.scenario)]) for r in plan.runs]


def grid_oracle(against: Path, problems: list) -> dict:
    """The older build's oracle on ``problems``, in its own interpreter."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump(problems, fh)
    try:
        python = against / ".venv" / "bin" / "python"
        done = subprocess.run([str(python if python.exists() else sys.executable), "-c", _GRID,
                               fh.name], cwd=against, capture_output=True, text=True, check=True,
                              env={**os.environ, "PYTHONPATH": str(against)})
    finally:
        os.unlink(fh.name)
    return json.loads(done.stdout)


def agreement(density: str, fields: int, seed: int, against: Path) -> tuple[dict, list[dict]]:
    problems = problems_of(density, fields, seed)
    solvabilities(problems[:1])  # load the compiled graph builder first
    t = time.thread_time()
    new = solvabilities(problems, turned=True)
    cpu_new = time.thread_time() - t
    old = grid_oracle(against, problems)
    flips, excess, longer, shorter, unexplained, beyond = [], 0.0, [], 0, 0, 0
    # the grid closes a gap a little wider than the corridor (its free cells must
    # clear both circles by half the corridor on a 0.1 m lattice): with gaps up to
    # SLACK wider than the corridor closed too, the exact oracle takes the grid's way
    wide = solvabilities(problems, corridor=CORRIDOR + SLACK, turned=True)
    for k, (p, n, (o_ok, o_len)) in enumerate(zip(problems, new, old["found"], strict=True)):
        if n.solvable != o_ok:
            s, g, circles = p
            gaps = sorted(math.hypot(b[0] - a[0], b[1] - a[1]) - a[2] - b[2]
                          for i, a in enumerate(circles) for b in circles[i + 1:])
            near = [round(x, 3) for x in gaps if abs(x - CORRIDOR) < 0.15]
            flips.append({"density": density, "field": k, "grid": o_ok, "exact": n.solvable,
                          "gaps_near_corridor_m": near})
            continue
        if not n.solvable:
            continue
        bound = 0.5 * CORRIDOR * n.turned + 0.005 * n.shortest
        diff = o_len - n.shortest
        longer.append(diff)
        if diff < -1e-9:
            shorter += 1
        if diff > bound:
            beyond += 1
            w = wide[k]
            if not (w.solvable and o_len - w.shortest <= 0.5 * CORRIDOR * w.turned
                    + 0.005 * w.shortest + 1e-9 and w.shortest >= n.shortest):
                unexplained += 1
                excess = max(excess, diff - bound)
    longer.sort()
    row = {
        "density": density, "fields": fields,
        "solvable_exact": sum(f.solvable for f in new),
        "solvable_grid": sum(bool(o[0]) for o in old["found"]),
        "flipped": len(flips),
        "grid_minus_exact_median_m": round(longer[len(longer) // 2], 4) if longer else None,
        "grid_minus_exact_max_m": round(longer[-1], 4) if longer else None,
        "grid_shorter": shorter,
        "beyond_grid_error": beyond,
        "beyond_grid_error_unexplained": unexplained,
        "largest_unexplained_excess_m": round(excess, 4),
        "exact_us_per_field": round(1e6 * cpu_new / fields, 1),
        "grid_ms_per_field": round(1e3 * old["cpu"] / fields, 2),
    }
    return row, flips


def batch_times(build: Path, fields: int, oracle: bool) -> dict:
    """``quadavoid batch --json`` of ``build`` on ``fields`` random fields of 3-6 obstacles."""
    data = json.loads((ROOT / "examples" / "batch-random-fields.json").read_text())
    data["random"]["fields"] = fields
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump(data, fh)
    exe = build / ".venv" / "bin" / "quadavoid"
    cmd = [str(exe), "batch", fh.name, "--json", "--no-progress"]
    if not oracle:
        cmd.append("--no-oracle")
    t = time.perf_counter()
    try:
        if not oracle and b"--no-oracle" not in subprocess.run(
                [str(exe), "batch", "--help"], capture_output=True,
                env={**os.environ, "PYTHONPATH": str(build)}).stdout:
            return {}  # that build cannot leave the columns out
        # that build's own code, whatever this process was started with
        done = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=build,
                              env={**os.environ, "PYTHONPATH": str(build)})
    finally:
        os.unlink(fh.name)
    whole = time.perf_counter() - t
    out = json.loads(done.stdout)
    return {"command_s": round(whole, 2), "wall_time_s": out["wall_time"],
            "vehicle_steps": out["vehicle_steps"], "flight_cpu_s": out.get("flight_time"),
            "oracle_cpu_s": out.get("oracle_time")}


def _commit(root: Path) -> str:
    done = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True)
    return done.stdout.strip() or "unknown"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fields", type=int, default=200, help="fields per density for the agreement")
    p.add_argument("--batch", type=int, default=2000, help="random fields for the cost")
    p.add_argument("--seed", type=int, default=2018)
    p.add_argument("--against", type=Path, required=True,
                   help="the older build's checkout (with its .venv)")
    p.add_argument("--densities", default=",".join(DENSITIES))
    args = p.parse_args()
    print(header(), file=sys.stderr)
    agree, flips = [], []
    for density in args.densities.split(","):
        row, flipped = agreement(density, args.fields, args.seed, args.against)
        agree.append(row)
        flips.extend(flipped)
        print(row, file=sys.stderr)
    cost = []
    older = f"older build {_commit(args.against)}"
    for name, build in (("this build", ROOT), (older, args.against)):
        batch_times(build, 8, True)  # warm-up: the kernel loads from (or first fills) numba's cache
        on = batch_times(build, args.batch, True)
        off = batch_times(build, args.batch, False)
        row = {"build": name, "fields": args.batch, **{f"with_oracle_{k}": v for k, v in on.items()
                                                      if k != "vehicle_steps"}}
        row.update({f"no_oracle_{k}": v for k, v in off.items() if k in ("command_s", "wall_time_s")})
        if on.get("oracle_cpu_s") is not None:
            row["oracle_share_of_flight"] = round(on["oracle_cpu_s"] / on["flight_cpu_s"], 4)
        cost.append(row)
        print(row, file=sys.stderr)
    figures: dict = {"agreement": agree, "cost": cost}
    if flips:  # fields whose solvable differs, with the gaps near the corridor's width
        figures["flipped"] = flips
    record("oracle", figures)
    print(json.dumps({"agreement": agree, "cost": cost, "flipped": flips}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
