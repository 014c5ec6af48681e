"""What a batch amounts to: counts, success rate, percentiles; tables; row files.

Works on the plain rows of :mod:`.runner` (one dict per run), so it serves
the command line, the API and rows read back from the job store alike.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidInput

__all__ = [
    "PERCENTILES",
    "Aggregate",
    "aggregate",
    "GridCell",
    "point_key",
    "grid_table",
    "format_aggregate",
    "format_grid",
    "LAW_KEY",
    "law_tables",
    "format_laws",
    "is_replicate",
    "swept_keys",
    "sweep_cells",
    "format_sweeps",
    "rows_csv",
    "write_rows",
]

PERCENTILES = (0, 5, 50, 95, 100)
"""Percentiles reported for clearance and arrival time (0 is the least, 100 the largest)."""

OUTCOMES = ("arrived", "collided", "stuck", "timeout")


def _percentiles(values: Sequence[float | None]) -> dict[str, float | None]:
    vals = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if vals.size == 0:
        return {f"p{p}": None for p in PERCENTILES}
    return {f"p{p}": float(np.percentile(vals, p)) for p in PERCENTILES}


@dataclass(frozen=True)
class Aggregate:
    """Summary of a batch's rows."""

    runs: int
    """Rows summarised."""
    arrived: int
    """Runs that stopped on the target."""
    collided: int
    """Runs that entered a boundary sphere."""
    stuck: int
    """Runs that made no progress for the stuck window."""
    timeout: int
    """Runs whose duration ran out."""
    failed: int
    """Runs that raised an error (their row carries it)."""
    success_rate: float | None
    """arrived / runs, None without runs."""
    clearance: dict[str, float | None]
    """Percentiles (p0 ... p100) of the runs' least clearance Dt - R in [m]."""
    arrival_time: dict[str, float | None]
    """Percentiles of the arrival time of the runs that arrived in [s]."""
    solvable: int | None = None
    """Runs whose target the solvability oracle reaches (None: no oracle columns)."""
    arrived_solvable: int | None = None
    """Of those, the runs that arrived."""
    arrival_on_solvable: float | None = None
    """arrived_solvable / solvable."""
    path_ratio: dict[str, float | None] | None = None
    """Percentiles of flown / shortest path length over the runs that arrived."""
    avoidable: int | None = None
    """Runs whose field the avoidability oracle calls avoidable (None: no oracle columns)."""
    collided_avoidable: int | None = None
    """Of those, the runs that collided."""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values."""
        return asdict(self)


def aggregate(rows: Iterable[dict[str, Any]]) -> Aggregate:
    """Count outcomes and take percentiles over ``rows``."""
    rows = list(rows)
    counts = {k: 0 for k in OUTCOMES}
    failed = 0
    for r in rows:
        if r.get("error"):
            failed += 1
        elif r.get("outcome") in counts:
            counts[r["outcome"]] += 1
    ok = [r for r in rows if not r.get("error")]
    return Aggregate(
        runs=len(rows),
        arrived=counts["arrived"], collided=counts["collided"], stuck=counts["stuck"],
        timeout=counts["timeout"], failed=failed,
        success_rate=counts["arrived"] / len(rows) if rows else None,
        clearance=_percentiles([r.get("min_clearance") for r in ok]),
        arrival_time=_percentiles([r.get("arrival_time") for r in ok if r.get("outcome") == "arrived"]),
        **_solvable_summary(ok),
        **_avoidable_summary(ok),
    )


def _avoidable_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if r.get("avoidable")]
    if not any(r.get("avoidable") is not None for r in rows):
        return {}
    return {"avoidable": len(ok),
            "collided_avoidable": sum(1 for r in ok if r.get("outcome") == "collided")}


def _solvable_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    judged = [r for r in rows if r.get("solvable") is not None]
    if not judged:
        return {}
    solvable = [r for r in judged if r["solvable"]]
    arrived = sum(1 for r in solvable if r.get("outcome") == "arrived")
    return {
        "solvable": len(solvable),
        "arrived_solvable": arrived,
        "arrival_on_solvable": arrived / len(solvable) if solvable else None,
        "path_ratio": _percentiles([r.get("path_ratio") for r in judged]),
    }


@dataclass(frozen=True)
class GridCell:
    """The runs at one grid point (all bases and fields together)."""

    point: tuple[Any, ...]
    """The swept values, in grid-key order."""
    summary: Aggregate
    """Their aggregate."""


def point_key(v: Any) -> Any:
    """A hashable stand-in for a swept value (lists and dicts as JSON)."""
    return json.dumps(v, sort_keys=True) if isinstance(v, (list, dict)) else v


def grid_table(rows: Iterable[dict[str, Any]], keys: Sequence[str]) -> list[GridCell]:
    """One :class:`GridCell` per distinct point of ``keys``, in first-seen order."""
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    points: dict[tuple[Any, ...], tuple[Any, ...]] = {}
    for r in rows:
        point = tuple(r.get(k) for k in keys)
        hk = tuple(point_key(v) for v in point)
        groups.setdefault(hk, []).append(r)
        points.setdefault(hk, point)
    return [GridCell(points[hk], aggregate(g)) for hk, g in groups.items()]


def _fmt(x: float | None, spec: str = ".4f") -> str:
    return "-" if x is None else format(x, spec)


def format_aggregate(agg: Aggregate) -> str:
    """The aggregate as a small text table."""
    rate = "-" if agg.success_rate is None else f"{100 * agg.success_rate:.1f} %"
    lines = [
        "".join(f"{h:>9}" for h in ("runs", "arrived", "collided", "stuck", "timeout", "failed", "success")),
        "".join(f"{v:>9}" for v in (agg.runs, agg.arrived, agg.collided, agg.stuck, agg.timeout,
                                    agg.failed, rate)),
        "",
        f"{'':<20}" + "".join(f"{_pname(p):>10}" for p in PERCENTILES),
        f"{'clearance [mm]':<20}" + "".join(f"{_fmt(_mm(agg.clearance[f'p{p}']), '.2f'):>10}"
                                            for p in PERCENTILES),
        f"{'arrival time [s]':<20}" + "".join(f"{_fmt(agg.arrival_time[f'p{p}'], '.3f'):>10}"
                                              for p in PERCENTILES),
    ]
    if agg.avoidable is not None:
        lines.insert(2, f"avoidable (oracle): {agg.avoidable}, of which collided: "
                        f"{agg.collided_avoidable}")
    if agg.solvable is not None and agg.path_ratio is not None:
        share = "-" if agg.arrival_on_solvable is None else f"{100 * agg.arrival_on_solvable:.1f} %"
        lines.insert(2, f"solvable (oracle): {agg.solvable}, of which arrived: "
                        f"{agg.arrived_solvable} ({share})")
        lines.append(f"{'path ratio':<20}" + "".join(f"{_fmt(agg.path_ratio[f'p{p}'], '.3f'):>10}"
                                                     for p in PERCENTILES))
    return "\n".join(lines)


def _pname(p: int) -> str:
    return "min" if p == 0 else "max" if p == 100 else f"p{p}"


def _mm(x: float | None) -> float | None:
    return None if x is None else 1000.0 * x


def _short(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def format_grid(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    """Success rate and least clearance per grid point.

    With two swept parameters, two matrices (first parameter down, second
    across); otherwise one line per point.
    """
    if not keys:
        return ""
    cells = grid_table(rows, keys)
    if len(keys) == 2:
        xs = list(dict.fromkeys(point_key(c.point[1]) for c in cells))
        ys = list(dict.fromkeys(point_key(c.point[0]) for c in cells))
        by = {(point_key(c.point[0]), point_key(c.point[1])): c.summary for c in cells}
        out = []
        for title, fn in (("success rate [%]", lambda a: _fmt(None if a.success_rate is None
                                                             else 100 * a.success_rate, ".0f")),
                          ("least clearance [mm]", lambda a: _fmt(_mm(a.clearance["p0"]), ".2f"))):
            corner = f"{_short(keys[0])} \\ {_short(keys[1])}"
            head = f"{corner:>14}"
            out.append(f"{title}")
            out.append(head + "".join(f"{str(x):>9}" for x in xs))
            for y in ys:
                out.append(f"{str(y):>14}" + "".join(
                    f"{(fn(by[(y, x)]) if (y, x) in by else ''):>9}" for x in xs))
            out.append("")
        return "\n".join(out).rstrip()
    out = ["  ".join(f"{_short(k):>10}" for k in keys) + f"{'runs':>7}{'success':>9}{'least clear [mm]':>18}"]
    for c in cells:
        a = c.summary
        rate = "-" if a.success_rate is None else f"{100 * a.success_rate:.0f} %"
        out.append("  ".join(f"{str(v):>10}" for v in c.point)
                   + f"{a.runs:>7}{rate:>9}{_fmt(_mm(a.clearance['p0']), '.2f'):>18}")
    return "\n".join(out)


LAW_KEY = "controller.law"
"""The grid key of the guidance law: a sweep over it gets :func:`format_laws`'s tables."""


def law_tables(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> list[dict[str, Any]]:
    """One table per point of the other swept keys (one table without), one row per law.

    Each table is ``{"point": {key: value, ...}, "judged": bool, "laws": [row, ...]}``;
    a row holds the law, runs, collisions, arrivals (on the solvable fields when
    the table's rows carry the solvability oracle's verdict, which judges fields
    at rest: ``arrived`` and ``solvable``; else all arrivals), stuck, timeouts,
    the median path ratio (flown / shortest, of the runs that arrived; without a
    verdict the median path length [m]), the median arrival time [s] and the
    least clearance [mm]. Empty when the sweep is not over the law.
    """
    if LAW_KEY not in keys:
        return []
    others = [k for k in keys if k != LAW_KEY]
    groups: dict[tuple[Any, ...], dict[Any, list[dict[str, Any]]]] = {}
    points: dict[tuple[Any, ...], dict[str, Any]] = {}
    for r in rows:
        hk = tuple(point_key(r.get(k)) for k in others)
        groups.setdefault(hk, {}).setdefault(r.get(LAW_KEY), []).append(r)
        points.setdefault(hk, {k: r.get(k) for k in others})
    tables: list[dict[str, Any]] = []
    for hk, by_law in groups.items():
        # the oracle judges fields of obstacles at rest; a table of moving fields has no verdict
        judged = any(r.get("solvable") is not None for group in by_law.values() for r in group)
        laws = []
        for law, group in by_law.items():
            a = aggregate(group)
            if judged:
                ok = [r for r in group if r.get("solvable")]
                arrived, solvable = sum(r.get("outcome") == "arrived" for r in ok), len(ok)
                paths = [r["path_ratio"] for r in group if r.get("path_ratio") is not None]
            else:
                arrived, solvable = a.arrived, None
                paths = [r["path_length"] for r in group if r.get("path_length") is not None]
            laws.append({"law": law, "runs": a.runs, "collided": a.collided, "arrived": arrived,
                         "solvable": solvable, "stuck": a.stuck, "timeout": a.timeout,
                         "path": float(np.median(paths)) if paths else None,
                         "arrival p50 [s]": a.arrival_time["p50"],
                         "least clearance [mm]": _mm(a.clearance["p0"])})
        tables.append({"point": points[hk], "judged": judged, "laws": laws})
    return tables


def format_laws(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    """:func:`law_tables` as text: one table per point of the other swept keys, one line per law."""
    out: list[str] = []
    for t in law_tables(rows, keys):
        judged = t["judged"]
        arrived_head = "arrived/solvable" if judged else "arrived"
        path_head = "path ratio p50" if judged else "path p50 [m]"
        if t["point"]:
            out.append(", ".join(f"{_short(k)} = {point_key(v)}" for k, v in t["point"].items()))
        out.append(f"{'law':<20}{'runs':>6}{'collided':>10}{arrived_head:>18}{'stuck':>7}{'timeout':>9}"
                   f"{path_head:>16}{'arrival p50 [s]':>17}{'least clear [mm]':>18}")
        for r in t["laws"]:
            arrived = f"{r['arrived']}/{r['solvable']}" if judged else str(r["arrived"])
            path = _fmt(r["path"], ".3f" if judged else ".2f")
            out.append(f"{str(r['law']):<20}{r['runs']:>6}{r['collided']:>10}{arrived:>18}{r['stuck']:>7}"
                       f"{r['timeout']:>9}{path:>16}{_fmt(r['arrival p50 [s]'], '.2f'):>17}"
                       f"{_fmt(r['least clearance [mm]'], '.1f'):>18}")
        out.append("")
    return "\n".join(out).rstrip()


def is_replicate(key: str) -> bool:
    """A grid key that repeats a run with other draws (``environment.wind.seed``,
    ``perception.seed``): aggregated over, never a swept quantity of its own."""
    return key.endswith(".seed")


def swept_keys(keys: Sequence[str]) -> list[str]:
    """The grid keys that are swept quantities: neither the law nor a replicate."""
    return [k for k in keys if k != LAW_KEY and not is_replicate(k)]


def sweep_cells(rows: Sequence[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    """Per value of the swept ``key`` and per law (one law "" without a law key): runs,
    success rate (arrived, so without a collision), collisions, and the least clearance's
    percentiles [m] over the runs, every other key's runs (replicates, other bases, other
    fields, other swept keys) pooled."""
    groups: dict[tuple[Any, Any], list[dict[str, Any]]] = {}
    values: dict[Any, Any] = {}
    for r in rows:
        hk = point_key(r.get(key))
        values.setdefault(hk, r.get(key))
        groups.setdefault((hk, r.get(LAW_KEY, "")), []).append(r)
    out = []
    for (hk, law), group in groups.items():
        a = aggregate(group)
        out.append({"key": key, "value": values[hk], "law": law, "runs": a.runs,
                    "success_rate": a.success_rate, "collided": a.collided,
                    "clearance": a.clearance})
    return out


def format_sweeps(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    """One table per swept quantity of a grid with replicates (a ``*.seed`` key): a line
    per value and law with the runs, the success rate, the collisions and the least
    clearance's p5 and p50. Empty without a replicate key."""
    if not any(is_replicate(k) for k in keys):
        return ""
    out: list[str] = []
    for key in swept_keys(keys):
        out.append(key)
        out.append(f"{'value':>12}{'law':>20}{'runs':>7}{'success':>9}{'collided':>10}"
                   f"{'clear p5 [mm]':>15}{'clear p50 [mm]':>16}")
        for c in sweep_cells(rows, key):
            rate = "-" if c["success_rate"] is None else f"{100 * c['success_rate']:.1f} %"
            out.append(f"{str(c['value']):>12}{str(c['law']):>20}{c['runs']:>7}{rate:>9}"
                       f"{c['collided']:>10}{_fmt(_mm(c['clearance']['p5']), '.1f'):>15}"
                       f"{_fmt(_mm(c['clearance']['p50']), '.1f'):>16}")
        out.append("")
    return "\n".join(out).rstrip()


def _cell(v: Any) -> Any:
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return v


def rows_csv(rows: Iterable[dict[str, Any]], columns: Sequence[str]) -> str:
    """The rows as CSV with a header row; empty cells for None."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r.get(c) is None else _cell(r.get(c)) for c in columns])
    return buf.getvalue()


def write_rows(path: str | Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    """Write the rows as CSV or Parquet, by the file's extension."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in (".csv", ".parquet"):
        raise InvalidInput("--out", "must end in .csv or .parquet")
    p.parent.mkdir(parents=True, exist_ok=True)
    if ext == ".csv":
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(rows_csv(rows, columns), encoding="utf-8")
        tmp.replace(p)
        return p
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_bytes(rows_parquet(rows, columns))
    tmp.replace(p)
    return p


def rows_parquet(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> bytes:
    """The rows as a Parquet file: the columns of :func:`rows_csv`, null for None (a swept
    list or dict as its JSON text, as in the CSV)."""
    import pyarrow as pa  # a dependency; imported here so CSV-only users never load it
    import pyarrow.parquet as pq

    data = {c: [_cell(r.get(c)) for r in rows] for c in columns}
    table = pa.table({c: _column(v) for c, v in data.items()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return bytes(sink.getvalue().to_pybytes())


def _column(values: list[Any]):
    import pyarrow as pa

    kinds = {type(v) for v in values if v is not None}
    if kinds <= {int, float} and kinds - {int}:
        return pa.array([None if v is None else float(v) for v in values], type=pa.float64())
    if len(kinds) > 1:
        return pa.array([None if v is None else str(v) for v in values], type=pa.string())
    return pa.array(values)
