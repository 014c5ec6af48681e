"""Families of the safety benchmark (``benchmarks/bench_safety.py``).

Every module of this package is a family: it defines

    run(n: int, seed: int, laws: list[str]) -> list[dict]

which flies about ``n`` seeded cases per law and returns rows of flat dicts, each at
least ``{"family", "variant", "law", "cases", "collided", "arrived", "stuck",
"timeout"}`` plus the family's own columns. :func:`fly` and :func:`tally` below are
the shared plumbing: fly scenarios through the batch runner, count their outcomes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from quadavoid_app.batch.runner import default_threads, run_batch  # noqa: E402
from quadavoid_app.batch.spec import RunSpec  # noqa: E402
from quadavoid_app.core import Scenario  # noqa: E402

__all__ = ["OUTCOMES", "fly", "markdown", "standalone", "tally"]

OUTCOMES = ("collided", "arrived", "stuck", "timeout")
"""The outcomes every row counts, in its column order."""


def fly(scenarios: Sequence[Scenario], threads: int | None = None,
        oracle: bool = False) -> list[dict[str, Any]]:
    """Fly validated ``scenarios`` through the batch runner (lockstep, every core unless
    ``threads``) and return their rows in the order given (see
    :func:`quadavoid_app.batch.runner.run_batch`: outcome, min_clearance, ...)."""
    runs = [RunSpec(index=k, scenario=sc, base=sc.name) for k, sc in enumerate(scenarios)]
    result = run_batch(runs, threads=threads or default_threads(), oracle=oracle)
    return sorted(result.rows, key=lambda r: r["run"])


def tally(family: str, variant: str, law: str, rows: Iterable[dict[str, Any]],
          **extra: Any) -> dict[str, Any]:
    """One table row: the outcome counts of ``rows`` (batch rows) and ``extra`` columns."""
    rows = list(rows)
    out: dict[str, Any] = {"family": family, "variant": variant, "law": law, "cases": len(rows)}
    for name in OUTCOMES:
        out[name] = sum(1 for r in rows if r.get("outcome") == name)
    out.update(extra)
    return out


def markdown(rows: list[dict[str, Any]]) -> str:
    """Rows as one Markdown table, the columns in the order they first appear (blank where
    a row has none)."""
    cols: list[str] = []
    for r in rows:
        cols.extend(k for k in r if k not in cols)

    def cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return f"{v:.3g}"
        return str(v)

    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def standalone(run: Callable[[int, int, list[str]], list[dict[str, Any]]], doc: str, *,
               n: int = 200, seed: int = 0, laws: str = "thanh2018") -> None:
    """A family flown alone (``python -m benchmarks.safety.<family> [--n] [--seed] [--laws]``):
    its table printed, no results file written (``benchmarks/bench_safety.py`` records the
    whole table as ``safety``). ``n``, ``seed`` and ``laws`` are the family's defaults."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=n, help="cases per law")
    ap.add_argument("--seed", type=int, default=seed)
    ap.add_argument("--laws", default=laws, help="comma-separated guidance laws")
    args = ap.parse_args()
    print(markdown(run(args.n, args.seed, [x for x in args.laws.split(",") if x])))
