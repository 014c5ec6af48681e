"""The numbered examples in examples/ run as a reader would run them."""

from __future__ import annotations

import subprocess
import sys

from conftest import ROOT


def test_01_headless_run(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "01_headless_run.py"), str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "paper-single-left: arrived" in p.stdout
    assert len(list(tmp_path.glob("*.png"))) == 8


def test_02_gain_sweep():
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "02_gain_sweep.py")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("k1 = ") == 9
    assert "9 runs" in p.stdout
