"""The quadavoid command as a user types it: real processes, real files."""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys

import pytest
from conftest import ROOT

EXE = [sys.executable, "-m", "quadavoid_app"]


def run(*args, cwd=ROOT):
    return subprocess.run([*EXE, *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_run_json_prints_the_spec_result():
    p = run("run", "scenarios/paper-single-left.json", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["scenario"] == "paper-single-left" and d["outcome"] == "arrived"
    for key in ("arrival_time", "min_clearance", "path_length", "events"):
        assert key in d
    kinds = [e["type"] for e in d["events"]]
    assert kinds == ["detect", "activate", "leave_cone", "complete", "arrive"]
    act = d["events"][1]
    assert act["side"] == "left" and act["obstacle"] == "O1" and abs(act["t"] - 4.9) <= 0.3


def test_run_summary_and_exports(tmp_path):
    out_csv = tmp_path / "traj.csv"
    p = run("run", "paper-single-right", "--out", str(out_csv))
    assert p.returncode == 0, p.stderr
    assert "arrived" in p.stdout and "activate" in p.stdout
    rows = list(csv.reader(out_csv.open()))
    header = rows[0]
    for col in ("t", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "speed", "yaw_rate",
                "mode", "obstacle", "alpha", "beta", "e", "clearance"):
        assert col in header
    t = [float(r[header.index("t")]) for r in rows[1:]]
    assert abs((t[1] - t[0]) - 0.02) < 1e-9  # 50 Hz by default
    modes = {r[header.index("mode")] for r in rows[1:]}
    assert modes <= {"cruise", "avoid", "coast", "approach", "arrived", "follow"} and "avoid" in modes
    out_json = tmp_path / "traj.json"
    p = run("run", "paper-single-right", "--out", str(out_json), "--rate", "10")
    assert p.returncode == 0, p.stderr
    data = json.loads(out_json.read_text())
    assert data  # shape checked in test_export


def test_set_overrides_a_parameter():
    base = json.loads(run("run", "paper-single-left", "--json").stdout)
    fast = json.loads(run("run", "paper-single-left", "--json", "--set", "k2=0.8",
                          "--set", "controller.d_active=5").stdout)
    act = [e for e in fast["events"] if e["type"] == "activate"][0]
    assert act["distance"] <= 5.0
    assert fast["events"] != base["events"]


def test_scenarios_lists_the_paper_files():
    p = run("scenarios")
    assert p.returncode == 0
    for name in ("paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"):
        assert name in p.stdout


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "no-such-scenario"], "scenario 'no-such-scenario' not found"),
        (["run", "paper-single-left", "--set", "k1=-1"], "controller.k1"),
        (["run", "paper-single-left", "--set", "bogus.x=1"], "bogus"),
        (["run", "paper-single-left", "--set", "k1"], "--set"),
        (["run", "paper-single-left", "--set", "sim.dt=0.5"], "sim.dt"),
        (["run", "paper-single-left", "--out", "x.txt"], "--out"),
        (["run", "paper-single-left", "--rate", "0"], "--rate"),
        (["run", "../etc/passwd"], "not found"),
        (["run"], "scenario"),
        (["frobnicate"], "frobnicate"),
        (["serve", "--port", "99999"], "--port"),
        (["serve", "--viser-port", "70000"], "--viser-port"),
        (["serve", "--port", "abc"], "--port"),
    ],
)
def test_bad_input_is_one_clear_line(args, needle, tmp_path):
    p = run(*args)
    assert p.returncode != 0
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert needle in lines[0]
    assert "Traceback" not in p.stderr


def test_bad_scenario_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"name": "bad", "start": {"position": [1, 1, 10]},
                               "target": {"position": [8, 15, 10]},
                               "obstacles": [{"id": "O1", "position": [8, 15, 10], "radius": 2}]}))
    p = run("run", str(bad))
    assert p.returncode == 2
    assert "target.position: is inside the boundary sphere of O1" in p.stderr
    bad.write_text("{")
    p = run("run", str(bad))
    assert p.returncode == 2 and "not valid JSON" in p.stderr


def test_plot_writes_the_figure_set(tmp_path):
    p = run("run", "paper-single-left", "--plot", str(tmp_path / "plots"))
    assert p.returncode == 0, p.stderr
    pngs = sorted(x.name for x in (tmp_path / "plots").glob("*.png"))
    assert len(pngs) >= 8


# --- what a first use reads --------------------------------------------------------


def test_a_mistyped_scenario_gets_a_suggestion():
    p = run("run", "paper-singel-left")
    assert p.returncode == 2
    assert "did you mean 'paper-single-left'" in p.stderr


def test_scenarios_list_counts_in_words():
    p = run("scenarios")
    assert p.returncode == 0, p.stderr
    line = next(ln for ln in p.stdout.splitlines() if ln.startswith("paper-single-left "))
    assert " 1 obstacle " in line and "1 obstacles" not in p.stdout


def test_run_echoes_overrides_and_says_how_it_ended():
    p = run("run", "paper-single-left", "--set", "k1=0.5", "--set", "sim.duration=12")
    assert p.returncode == 0, p.stderr
    assert "overrides     k1=0.5, sim.duration=12" in p.stdout
    first = p.stdout.splitlines()[0]
    assert first.startswith("paper-single-left: timeout at t = 12.00 s, ") and first.endswith(" m from T")
    assert "least clearance" in p.stdout and " mm " in p.stdout  # millimetres, as in batch


def test_a_grazing_run_says_so():
    p = run("run", "paper-multi-18-24", "--set", "k1=0.5")  # 0.29 mm at its closest
    assert p.returncode == 0, p.stderr
    assert "grazed the boundary sphere of O1" in p.stdout


def test_user_facing_text_names_no_internal_document():
    for args in (("--help",), ("run", "--help"), ("serve", "--help"), ("batch", "--help"),
                 ("scenarios", "--help")):
        p = run(*args)
        assert p.returncode == 0
        assert "SPEC" not in p.stdout, args
    assert "SPEC" not in (ROOT / "docs" / "viewer.md").read_text(encoding="utf-8")


def test_help_tells_what_each_command_does_with_an_example():
    from quadavoid_app.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, cmd in sub.choices.items():
        text = cmd.format_help()
        assert "examples:" in text and f"quadavoid {name} " in text.split("examples:")[1], name
    serve = sub.choices["serve"].format_help()
    assert "one process" not in serve
    for words in ("Two processes", "live process", "API's process", "8080", "8000", "data folder",
                  "--token", "127.0.0.1"):
        assert words in serve, words
