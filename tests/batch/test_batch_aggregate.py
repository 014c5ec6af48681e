"""Aggregates, per-point tables and row files from plain rows."""

from __future__ import annotations

import csv

import pytest

from quadavoid_app.batch.aggregate import (
    aggregate,
    format_aggregate,
    format_grid,
    grid_table,
    rows_csv,
    write_rows,
)
from quadavoid_app.errors import InvalidInput

COLUMNS = ["run", "scenario", "controller.k1", "outcome", "arrival_time", "min_clearance", "error"]


def row(run, k1, outcome, arrival=None, clear=0.1, error=None):
    return {"run": run, "scenario": "s", "controller.k1": k1, "outcome": outcome,
            "arrival_time": arrival, "min_clearance": clear, "error": error}


ROWS = [row(0, 0.2, "arrived", 20.0, 0.5), row(1, 0.2, "arrived", 22.0, 0.1),
        row(2, 0.4, "collided", None, -0.01), row(3, 0.4, "stuck", None, 0.3),
        row(4, 0.4, None, None, None, error="ValueError: boom"), row(5, 0.2, "timeout", None, 1.0)]


def test_counts_rate_and_percentiles():
    a = aggregate(ROWS)
    assert (a.runs, a.arrived, a.collided, a.stuck, a.timeout, a.failed) == (6, 2, 1, 1, 1, 1)
    assert a.success_rate == pytest.approx(2 / 6)
    assert a.clearance["p0"] == -0.01 and a.clearance["p100"] == 1.0
    assert a.clearance["p50"] == pytest.approx(0.3)
    assert a.arrival_time["p0"] == 20.0 and a.arrival_time["p100"] == 22.0
    assert aggregate([]).success_rate is None and aggregate([]).clearance["p50"] is None


def test_grid_table_and_text():
    cells = grid_table(ROWS, ["controller.k1"])
    assert [c.point for c in cells] == [(0.2,), (0.4,)]
    assert cells[0].summary.success_rate == pytest.approx(2 / 3)
    assert cells[1].summary.arrived == 0
    text = format_aggregate(aggregate(ROWS))
    assert "33.3 %" in text and "clearance [mm]" in text and "-10.00" in text
    assert "k1" in format_grid(ROWS, ["controller.k1"])
    two = [{**r, "controller.k2": 0.5} for r in ROWS]
    assert "k1 \\ k2" in format_grid(two, ["controller.k1", "controller.k2"])


def test_rows_as_csv_and_parquet(tmp_path):
    text = rows_csv(ROWS, COLUMNS)
    back = list(csv.DictReader(text.splitlines()))
    assert len(back) == 6 and back[4]["error"] == "ValueError: boom" and back[4]["outcome"] == ""
    path = write_rows(tmp_path / "r.csv", ROWS, COLUMNS)
    assert path.read_text() == text
    import pyarrow.parquet as pq
    table = pq.read_table(write_rows(tmp_path / "r.parquet", ROWS, COLUMNS))
    assert table.column("min_clearance").to_pylist() == [r["min_clearance"] for r in ROWS]
    assert table.column("controller.k1").type == "double"
    with pytest.raises(InvalidInput):
        write_rows(tmp_path / "r.xlsx", ROWS, COLUMNS)
