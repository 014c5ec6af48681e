"""The safety benchmark: seeded families of hard cases, one table.

Every module of the package ``benchmarks/safety/`` is a family (see its
``__init__``): each is asked for ``--n`` cases per law from ``--seed`` and
returns rows ``{family, variant, law, cases, collided, arrived, stuck, timeout,
...}`` with its own columns after them. The runner prints one Markdown table
(every column any row has, blank where a row has none) and writes the rows to
``benchmarks/results/safety.json`` (docs/safety.md shows them).

    .venv/bin/python benchmarks/bench_safety.py [--families a,b] [--n 200] [--seed 0]
        [--laws thanh2018,thanh2018-relative,apf,vo] [--no-record]
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import safety  # noqa: E402
from safety import markdown  # noqa: E402
from sitting import header, record  # noqa: E402

from quadavoid_app.core import LAWS  # noqa: E402


def families() -> list[str]:
    """Every family module of the package, by name."""
    return sorted(m.name for m in pkgutil.iter_modules(safety.__path__) if not m.name.startswith("_"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--families", default="", help="comma-separated family modules (default: all)")
    ap.add_argument("--n", type=int, default=200, help="cases per family and law")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--laws", default=",".join(LAWS), help="comma-separated guidance laws")
    ap.add_argument("--no-record", action="store_true", help="print only, write no results file")
    args = ap.parse_args()
    names = [f for f in args.families.split(",") if f] or families()
    unknown = sorted(set(names) - set(families()))
    if unknown:
        raise SystemExit(f"--families: no such family {', '.join(unknown)} (have {', '.join(families())})")
    laws = [law for law in args.laws.split(",") if law]
    bad = sorted(set(laws) - set(LAWS))
    if bad:
        raise SystemExit(f"--laws: no such law {', '.join(bad)} (have {', '.join(LAWS)})")
    print(header())
    rows: list[dict[str, Any]] = []
    for name in names:
        module = importlib.import_module(f"safety.{name}")
        t0 = time.perf_counter()
        got = module.run(args.n, args.seed, laws)
        print(f"{name}: {len(got)} rows in {time.perf_counter() - t0:.0f} s", flush=True)
        rows.extend(got)
    print(markdown(rows))
    if not args.no_record:
        print("wrote", record("safety", rows))


if __name__ == "__main__":
    main()
