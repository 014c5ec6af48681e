"""What a measurement was made on, and one sitting that measures two builds side by side.

As a module: the time, the commit and the machine (CPU model, vector width,
cores, load) of a measurement, and :func:`record`, which every benchmark
writes its figures with (``benchmarks/results/<name>.json``, rendered by the
documentation).

As a script: an older build (a checkout with its own ``.venv``) and this one,
measured interleaved in one sitting on the same machine, each in its own
interpreter, on the same seeded random fields of 3 to 6 obstacles
(``examples/batch-random-fields.json``):

- **end to end**: ``quadavoid batch FILE --json`` with the default columns
  (the oracles' included), its own ``wall_time`` and the whole command's wall
  time, start-up included, the command's CPU time, and the oracles' CPU time
  over the flight's (``oracle_time / flight_time``);
- **flight alone**: ``run_batch(plan, oracle=False)`` timed inside the
  interpreter after a warm-up (what ``quadavoid batch --no-oracle`` flies),
  in million vehicle-steps per second of wall time.

The builds alternate (old, new, new, old, ...), so that a change of the
machine's load hits both; each figure is the median of ``--repeats``, with
the load average and the build's commit beside it. Writes
``benchmarks/results/sitting.json``.

    python benchmarks/sitting.py --old ../base [--fields 2000] [--flight-fields 6000] [--repeats 3]
"""

from __future__ import annotations

import datetime
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def commit() -> str:
    """The checkout's short commit, with ``+changes`` when its files differ from it (the
    results files aside: a benchmark that wrote one leaves the code measured as it was)."""
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no",
                                "--", ".", ":(exclude)benchmarks/results"],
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


# --- a sitting: an older build and this one, interleaved --------------------------------------

_FLIGHT = """
import json, sys, time
from pathlib import Path
from quadavoid_app.batch.runner import run_batch
from quadavoid_app.batch.spec import plan_batch
batch, threads = json.loads(Path(sys.argv[1]).read_text()), int(sys.argv[2])
warm = dict(batch, random=dict(batch["random"], fields=8))
run_batch(plan_batch(warm, scenario_dir=Path("scenarios")), threads=threads, oracle=False)
plan = plan_batch(batch, scenario_dir=Path("scenarios"))
c0, t0 = time.process_time(), time.perf_counter()
result = run_batch(plan, threads=threads, oracle=False)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"wall": wall, "cpu": cpu, "vehicle_steps": result.vehicle_steps}))
"""
"""Flight alone, run by each build's own interpreter in its checkout."""


def _python(checkout: Path) -> str:
    import sys

    venv = checkout / ".venv" / "bin" / "python"
    return str(venv) if venv.exists() else sys.executable


def _run(checkout: Path, args: list[str]) -> tuple[str, float, float]:
    """Run ``args`` with the checkout's interpreter, in it; (stdout, wall [s], CPU [s] of the child)."""
    import resource
    import time

    env = {**os.environ, "PYTHONPATH": str(checkout), "QUADAVOID_SCENARIOS": str(checkout / "scenarios")}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run([_python(checkout), *args], cwd=checkout, env=env, capture_output=True,
                          text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{checkout}: {' '.join(args[:3])} failed:\n{done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return done.stdout, wall, cpu


def _commit_of(checkout: Path) -> str:
    try:
        return subprocess.run(["git", "-C", str(checkout), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def sitting(old: Path, new: Path, fields: int, flight_fields: int, repeats: int,
            threads: int) -> list[dict]:
    """The rows of :mod:`sitting`'s table (see the module's doc)."""
    import json
    import statistics
    import tempfile

    base = json.loads((ROOT / "examples" / "batch-random-fields.json").read_text(encoding="utf-8"))
    builds = {"old": old.resolve(), "new": new.resolve()}
    commits = {k: _commit_of(v) for k, v in builds.items()}
    commits["new"] = commit() if builds["new"] == ROOT else commits["new"]
    got: dict[tuple[str, str], list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for what, n in (("end to end", fields), ("flight alone", flight_fields)):
            files[what] = Path(tmp) / f"{n}.json"
            files[what].write_text(json.dumps(dict(base, random=dict(base["random"], fields=n))))
        warm = Path(tmp) / "warm.json"
        warm.write_text(json.dumps(dict(base, random=dict(base["random"], fields=8))))
        for build in builds.values():  # the kernel loads from (or first fills) numba's cache
            _run(build, ["-m", "quadavoid_app.cli", "batch", str(warm), "--json", "--no-progress"])
        for k in range(repeats):
            order = ["old", "new"] if k % 2 == 0 else ["new", "old"]
            for build in order:
                loads = os.getloadavg()[0]
                out, wall, cpu = _run(builds[build], ["-m", "quadavoid_app.cli", "batch",
                                                      str(files["end to end"]), "--json", "--no-progress",
                                                      "--threads", str(threads)])
                doc = json.loads(out[out.index("{"):])
                # the oracle's CPU time over the flight's, both summed over the threads
                # (a build that does not split them has None)
                share = (doc["oracle_time"] / doc["flight_time"]
                         if doc.get("oracle_time") is not None and doc.get("flight_time") else None)
                got.setdefault((build, "end to end"), []).append(
                    {"batch [s]": doc["wall_time"], "command [s]": wall, "CPU [s]": cpu,
                     "rate": doc["vehicle_steps"] / doc["wall_time"], "share": share, "load": loads})
                print(f"{build} end to end: batch {doc['wall_time']:.2f} s, command {wall:.2f} s, "
                      f"CPU {cpu:.2f} s, oracle/flight CPU {share}, load {loads:.2f}", flush=True)
            for build in order:
                loads = os.getloadavg()[0]
                out, _, _ = _run(builds[build], ["-c", _FLIGHT, str(files["flight alone"]), str(threads)])
                doc = json.loads(out.strip().splitlines()[-1])
                got.setdefault((build, "flight alone"), []).append(
                    {"batch [s]": doc["wall"], "command [s]": None, "CPU [s]": doc["cpu"],
                     "rate": doc["vehicle_steps"] / doc["wall"], "share": None, "load": loads})
                print(f"{build} flight alone: {doc['wall']:.2f} s, CPU {doc['cpu']:.2f} s, "
                      f"{doc['vehicle_steps'] / doc['wall'] / 1e6:.2f} M vehicle-steps/s, load {loads:.2f}",
                      flush=True)
    rows = []
    for what, n in (("end to end", fields), ("flight alone", flight_fields)):
        med = {b: {key: (statistics.median(x[key] for x in got[(b, what)])
                         if got[(b, what)][0][key] is not None else None)
                   for key in ("batch [s]", "command [s]", "CPU [s]", "rate", "share")}
               for b in builds}
        for b in builds:
            m, loads = med[b], [x["load"] for x in got[(b, what)]]
            rows.append({
                "measure": f"{what}, {n} fields", "build": b, "commit": commits[b],
                "batch wall [s]": round(m["batch [s]"], 2),
                "command wall [s]": None if m["command [s]"] is None else round(m["command [s]"], 2),
                "CPU [s]": round(m["CPU [s]"], 2),
                "M vehicle-steps/s": round(m["rate"] / 1e6, 2),
                "x old (batch wall)": round(med["old"]["batch [s]"] / m["batch [s]"], 2),
                "x old (command)": None if m["command [s]"] is None
                else round(med["old"]["command [s]"] / m["command [s]"], 2),
                "x old (CPU)": round(med["old"]["CPU [s]"] / m["CPU [s]"], 2),
                "oracle CPU / flight CPU": None if m["share"] is None else round(m["share"], 3),
                "load": f"{min(loads):.1f}-{max(loads):.1f}"})
    return rows


def main() -> int:
    import argparse

    p = argparse.ArgumentParser(description="An older build and this one, interleaved in one sitting.")
    p.add_argument("--old", type=Path, required=True, help="the older build's checkout (with its .venv)")
    p.add_argument("--new", type=Path, default=ROOT, help="the newer build's checkout (default: this one)")
    p.add_argument("--fields", type=int, default=2000, help="random fields end to end")
    p.add_argument("--flight-fields", type=int, default=6000, help="random fields flown alone")
    p.add_argument("--repeats", type=int, default=3, help="runs of each build and measure (median)")
    p.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    args = p.parse_args()
    print(header(), flush=True)
    rows = sitting(args.old, args.new, args.fields, args.flight_fields, args.repeats, args.threads)
    for row in rows:
        print(row)
    print(f"written: {record('sitting', rows)}")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
