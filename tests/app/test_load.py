"""A small version of benchmarks/bench_load.py guarding its invariants on a real ``quadavoid serve``:
under mixed concurrent load no answer is a 5xx and no batch job is left stuck (each ends finished,
cancelled or resumable); over a long live session the server's memory flattens."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_load.py"
_spec = importlib.util.spec_from_file_location("bench_load", _PATH)
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["bench_load"] = bench  # its dataclasses look their module up
_spec.loader.exec_module(bench)


def test_mixed_load_gives_no_5xx_and_leaves_no_job_stuck(tmp_path):
    server = bench.Server(tmp_path)
    try:
        report = bench.run_load(server, clients=6, seconds=8.0)
    finally:
        server.stop()
    assert report.requests > 50
    assert report.server_errors == 0 and report.errors == [], report.errors[:5]
    assert report.stuck == [] and report.unresumable == []
    assert sum(report.jobs.values()) > 0 and set(report.jobs) <= bench.TERMINAL
    # the viewer kept drawing: a floor far below the benchmark's 30 Hz target (its rate is a
    # benchmark figure, measured there); with requests handled in the live process, a loaded
    # machine took it to 1-5 Hz in its worst seconds
    assert report.pose["mean_hz"] > 5.0, report.pose


def test_a_long_live_session_memory_flattens(tmp_path):
    server = bench.Server(tmp_path)
    try:
        soak = bench.run_soak(server, 2.0, fast=True, sample_every=120.0)
    finally:
        server.stop()
    # the trajectory history (15 min) and the viewer's trail (capped) are full after half an hour;
    # the growth is fitted over the 90 simulated minutes after that, of the live process and the
    # API's (bench.SOAKED: the idle workers' warm-up grows with wall time, not simulated time).
    # Stepped, an unbounded trail grew 20 MB per simulated hour here and its payload to 11 MB;
    # viser's kept removals of the trail's chunk names (fixed) 1-2; what is left, 0.8. A one-off
    # step of the allocator (1-2 MB, seen at random times) weighs 1.5 times its size per window
    # length: fitted over half an hour, one such step alone gave 4 MB per simulated hour
    growth = soak.growth_per_hour(after=1800.0)
    assert growth < 3.0, "\n".join(soak.table())
    start, end = soak.first_payload
    assert end < 2_000_000, soak.first_payload
