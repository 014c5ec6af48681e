"""Same results from two checkouts: a speed-up must change no number.

Flies, in each checkout (this one and ``--against``, e.g. main at the merge
being tested), the batch rows of every ``examples/batch-*.json``, a clutter
sample (``--fields`` seeded fields per density of benchmarks/bench_clutter.py,
escape on and off), the same rows on the sequential path (``lockstep=False``),
and the logged trajectories of the four paper scenarios as single runs; then
compares them value for value (floats bit for bit). Each checkout runs in a
fresh interpreter of this environment with its own source first on the path,
so each loads its own compiled kernel.

    .venv/bin/python benchmarks/identity.py --against /path/to/other/checkout [--fields 200]

Exit status 0 when everything is identical; else the first differences are printed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PAPER = ["paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"]


def dump(root: Path, fields: int, threads: int) -> dict:
    """Every result compared, flown by the checkout at ``root`` (called in its own interpreter)."""
    sys.path.insert(0, str(root / "benchmarks"))
    sys.path.insert(0, str(root))
    from bench_clutter import DENSITIES, batch

    import quadavoid_app
    from quadavoid_app.batch.runner import run_batch
    from quadavoid_app.batch.spec import load_batch_file, plan_batch
    from quadavoid_app.core import simulate
    from quadavoid_app.scenario_io import load_scenario

    assert Path(quadavoid_app.__file__).resolve().is_relative_to(root.resolve()), quadavoid_app.__file__
    out: dict = {}
    plans = {}
    for path in sorted((root / "examples").glob("batch-*.json")):
        plans[path.name] = plan_batch(load_batch_file(path).model_dump(), scenario_dir=root / "scenarios")
    for density in DENSITIES:
        for escape in ("follow", "none"):
            plans[f"clutter-{density}-{escape}"] = plan_batch(
                batch(density, fields, escape, 2018), scenario_dir=root / "scenarios")
    for name, plan in plans.items():
        out[name] = run_batch(plan, threads=threads, oracle=False).rows
        if name.startswith("batch-"):
            out[f"{name} sequential"] = run_batch(plan, threads=threads, lockstep=False,
                                                  oracle=False).rows
    for name in PAPER:
        res = simulate(load_scenario(name, root / "scenarios"))
        traj = res.trajectory
        out[f"single {name}"] = {"outcome": res.outcome.value, "end_time": res.end_time,
                                 "events": [e.to_dict() for e in res.events],
                                 "trajectory": traj.rows()}
    return out


def _flatten(x: object, prefix: str = ""):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _flatten(v, f"{prefix}/{k}")
    elif isinstance(x, list):
        for k, v in enumerate(x):
            yield from _flatten(v, f"{prefix}[{k}]")
    else:
        yield prefix, x


def differences(a: dict, b: dict, limit: int = 20) -> list[str]:
    """Paths and values where a and b differ (NaN equals NaN), at most ``limit``."""
    fa = dict(_flatten(a))
    fb = dict(_flatten(b))
    out = []
    for key in sorted(set(fa) | set(fb)):
        va, vb = fa.get(key, "<missing>"), fb.get(key, "<missing>")
        same = va == vb or (isinstance(va, float) and isinstance(vb, float) and va != va and vb != vb)
        if not same:
            out.append(f"{key}: {va!r} != {vb!r}")
            if len(out) >= limit:
                break
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", type=Path, help="the other checkout (e.g. main)")
    p.add_argument("--fields", type=int, default=200, help="clutter fields per density")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--dump", type=Path, help=argparse.SUPPRESS)  # internal: one checkout's results
    p.add_argument("--root", type=Path, default=ROOT, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.dump:
        args.dump.write_text(json.dumps(dump(args.root, args.fields, args.threads)))
        return 0
    if args.against is None:
        p.error("--against is required")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, root in enumerate((ROOT, args.against.resolve())):
            out = Path(tmp) / f"{k}.json"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, __file__, "--dump", str(out), "--root", str(root),
                            "--fields", str(args.fields), "--threads", str(args.threads)], check=True)
            print(f"{root}: flown in {time.perf_counter() - t0:.0f} s", flush=True)
            results.append(json.loads(out.read_text()))
    a, b = results
    n_rows = sum(len(v) for k, v in a.items() if not k.startswith("single"))
    diff = differences(a, b)
    if diff:
        print(f"DIFFERENT ({len(diff)} differences shown):")
        print("\n".join(diff))
        return 1
    print(f"identical: {len(a)} result sets, {n_rows} batch rows, "
          f"{len(PAPER)} single-run trajectories")
    return 0


if __name__ == "__main__":
    sys.exit(main())
