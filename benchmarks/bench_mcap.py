"""Size and speed of the MCAP export: MB and CPU seconds per simulated minute.

Flies a few scenes at their log rate (50 Hz) and writes each as MCAP
(quadavoid_app.mcap_export.write_mcap); per scene: simulated seconds,
samples, messages, file size, the export's CPU time (the flight not
included), and both per simulated minute. Figures go to
benchmarks/results/mcap.json.

    .venv/bin/python benchmarks/bench_mcap.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from sitting import header, record  # noqa: E402

from quadavoid_app.core.simulate import simulate  # noqa: E402
from quadavoid_app.mcap_export import write_mcap  # noqa: E402
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict, scenario_to_dict  # noqa: E402


def scenes() -> list:
    out = [load_scenario(str(ROOT / "scenarios" / f"{name}.json"))
           for name in ("paper-single-left", "paper-multi-20-22", "city-block")]
    # the paper's scene of several obstacles with each drifting at 0.5 m/s across the way
    moving = scenario_to_dict(out[1])
    moving["name"] = "paper-multi-20-22-drifting"
    for k, ob in enumerate(moving["obstacles"]):
        ob["velocity"] = [0.0, 0.5 if k % 2 else -0.5, 0.0]
    out.append(scenario_from_dict(moving))
    return [replace(sc, sim=replace(sc.sim, log_rate=50.0)) for sc in out]


def main() -> int:
    print(header(), file=sys.stderr)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for sc in scenes():
            result = simulate(sc)
            path = Path(tmp) / f"{sc.name}.mcap"
            write_mcap(path, sc, result.trajectory, result.events)  # warm: imports, caches
            t = time.process_time()
            counts = write_mcap(path, sc, result.trajectory, result.events)
            cpu = time.process_time() - t
            minutes = result.end_time / 60.0
            mb = path.stat().st_size / 1e6
            rows.append({"scene": sc.name, "simulated_s": round(result.end_time, 2),
                         "samples": len(result.trajectory), "messages": sum(counts.values()),
                         "MB": round(mb, 3), "MB_per_simulated_minute": round(mb / minutes, 3),
                         "export_cpu_s": round(cpu, 3),
                         "cpu_s_per_simulated_minute": round(cpu / minutes, 3)})
            print(rows[-1], file=sys.stderr)
    record("mcap", rows, command="python benchmarks/bench_mcap.py")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
