"""What a measurement was made on: the time, the commit and the machine's load."""

from __future__ import annotations

import datetime
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def commit() -> str:
    """The checkout's short commit, with ``+changes`` when its files differ from it."""
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    return rev + ("+changes" if dirty else "")


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def header() -> str:
    """One line for the top of a benchmark's output."""
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return f"measured {now} on commit {commit()}, {os.cpu_count()} cores, load average {load()}"


def cpu_model() -> str:
    """The processor's model name as the kernel reports it (``/proc/cpuinfo``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or "unknown"


def vector_width() -> str:
    """The widest SIMD the processor offers: ``AVX-512``, ``AVX2`` or ``scalar/other``."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return "unknown"
    if " avx512f" in flags:
        return "AVX-512"
    if " avx2" in flags:
        return "AVX2"
    return "scalar/other"


def machine() -> dict:
    """What a figure was measured on: CPU, vector width, cores, load, date, commit."""
    return {
        "cpu": cpu_model(),
        "vector_width": vector_width(),
        "cores": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "commit": commit(),
    }


RESULTS = ROOT / "benchmarks" / "results"


def _argv_from_root() -> list[str]:
    """This process's command line, its script named from the repository's root (a result
    file says how to run it again in any checkout, not where it once ran)."""
    import sys

    argv = list(sys.argv)
    if argv:
        try:
            argv[0] = str(Path(argv[0]).resolve().relative_to(ROOT))
        except ValueError:
            pass
    return argv


def record(name: str, figures: object, command: str | None = None) -> Path:
    """Write a benchmark's figures to ``benchmarks/results/<name>.json`` with the machine.

    ``figures`` is any JSON-serialisable value (a table as a list of rows is usual);
    ``command`` the command line that produced it (default: this process's argv).
    The documentation's benchmark pages render their tables from these files.
    """
    import json
    import shlex

    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    doc = {
        "benchmark": name,
        "command": command or "python " + shlex.join(_argv_from_root()),
        "machine": machine(),
        "figures": figures,
    }
    path.write_text(json.dumps(doc, indent=2, default=float) + "\n")
    return path
