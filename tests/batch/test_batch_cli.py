"""``quadavoid batch``: progress bar, table, rows as CSV or Parquet, plots, one-line errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from quadavoid_app.cli import main

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "batch.json"
    path.write_text(json.dumps(data))
    return path


GRID = {"name": "cli-grid", "base": ["paper-single-left", "paper-multi-20-22"],
        "grid": {"controller.k1": [0.2, 0.4], "controller.k2": [0.2, 0.4]}}


def test_grid_with_progress_table_csv_and_heat_map(tmp_path, capsys):
    out = tmp_path / "rows.csv"
    plots = tmp_path / "plots"
    code = main(["batch", str(write(tmp_path, GRID)), "--scenarios", str(SCENARIOS),
                 "--out", str(out), "--plot", str(plots), "--worst", "2"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    assert "8/8" in cap.err and "run/s" in cap.err  # the tqdm bar
    assert "success" in cap.out and "k1 \\ k2" in cap.out and "clearance [mm]" in cap.out
    with out.open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8
    assert list(rows[0])[:4] == ["run", "scenario", "controller.k1", "controller.k2"]
    assert {r["outcome"] for r in rows} <= {"arrived", "collided", "stuck", "timeout"}
    assert (plots / "heatmap.png").stat().st_size > 10_000
    assert (plots / "worst_paths.png").is_file()


def test_parquet_rows_and_json_summary(tmp_path, capsys):
    import pyarrow.parquet as pq
    out = tmp_path / "rows.parquet"
    data = {"base": "paper-single-left", "random": {"fields": 6, "obstacles": [1, 3], "radius": [0.5, 1.5]}}
    code = main(["batch", str(write(tmp_path, data)), "--scenarios", str(SCENARIOS), "--out", str(out),
                 "--json", "--no-progress"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    summary = json.loads(cap.out)
    assert summary["total"] == 6 and summary["aggregate"]["runs"] == 6
    table = pq.read_table(out)
    assert table.num_rows == 6
    assert table.column("field_index").to_pylist() == list(range(6))
    assert table.schema.field("min_clearance").type == "double"


def test_no_oracle_leaves_its_columns_empty_and_json_splits_the_time(tmp_path, capsys):
    data = {"base": "paper-single-left", "random": {"fields": 4, "obstacles": [1, 3],
                                                    "radius": [0.5, 1.5]}}
    rows = {}
    for flag in ([], ["--no-oracle"]):
        out = tmp_path / f"rows{len(flag)}.csv"
        code = main(["batch", str(write(tmp_path, data)), "--scenarios", str(SCENARIOS),
                     "--out", str(out), "--json", "--no-progress", *flag])
        cap = capsys.readouterr()
        assert code == 0, cap.err
        summary = json.loads(cap.out)
        assert summary["flight_time"] > 0.0 and summary["oracle_time"] >= 0.0
        with out.open() as f:
            rows[bool(flag)] = list(csv.DictReader(f))
    assert all(r["solvable"] == "True" for r in rows[False])
    assert all(r["solvable"] == r["shortest_path"] == r["path_ratio"] == "" for r in rows[True])
    keep = ("outcome", "path_length", "min_clearance", "steps")
    assert [[r[k] for k in keep] for r in rows[False]] == [[r[k] for k in keep] for r in rows[True]]
    # the description's own switch does the same, and the summary line names both times
    code = main(["batch", str(write(tmp_path, {**data, "oracle": False})), "--scenarios",
                 str(SCENARIOS), "--out", str(tmp_path / "off.csv"), "--no-progress"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    assert "CPU time flight" in cap.out and "oracle 0.00 s" in cap.out
    with (tmp_path / "off.csv").open() as f:
        assert all(r["solvable"] == "" for r in csv.DictReader(f))


@pytest.mark.parametrize(("data", "field"), [
    ({"base": "paper-single-left", "grid": {"k1": [0.3, -1]}}, "grid"),
    ({"base": "paper-single-left", "random": {"fields": 2, "obstacles": 1, "radius": [0.01, 1]}},
     "random.radius"),
    ({"base": "paper-single-left", "typo": 1}, "typo"),
])
def test_errors_are_one_line_naming_the_field(tmp_path, capsys, data, field):
    code = main(["batch", str(write(tmp_path, data)), "--scenarios", str(SCENARIOS)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and f"error: {field}:" in err and "Traceback" not in err


def test_bad_out_extension_and_missing_file(tmp_path, capsys):
    assert main(["batch", str(write(tmp_path, GRID)), "--out", str(tmp_path / "x.xlsx")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "missing.json")]) == 2
    assert "not found" in capsys.readouterr().err


def test_the_installed_command_runs_the_example(tmp_path):
    """The example grid (5 x 5 over the four paper scenarios) through the real entry point."""
    out = tmp_path / "rows.csv"
    proc = subprocess.run([sys.executable, "-m", "quadavoid_app", "batch", "examples/batch-k1-k2-grid.json",
                           "--out", str(out), "--plot", str(tmp_path / "plots")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "100/100" in proc.stderr
    assert "success rate [%]" in proc.stdout
    assert out.read_text().count("\n") == 101
    assert (tmp_path / "plots" / "heatmap.png").is_file()
