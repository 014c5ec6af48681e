"""02: a k1 x k2 sweep from Python, through the same runner as `quadavoid batch`.

Sweeps k1 and k2 over the paper's three-obstacle scenario and prints the
success rate and least clearance of each pair.

    .venv/bin/python examples/02_gain_sweep.py
"""

from __future__ import annotations

import quadavoid_app as qa

result = qa.run_batch(  # base names: your scenarios folder, then the shipped ones
    {
        "name": "sweep-from-python",
        "base": "paper-multi-18-24",
        "grid": {"controller.k1": [0.2, 0.3, 0.4], "controller.k2": [0.3, 0.4, 0.6]},
    },
)
for row in result.rows:
    print(f"k1 = {row['controller.k1']:.1f}  k2 = {row['controller.k2']:.1f}  "
          f"{row['outcome']:<8}  least clearance {row['min_clearance'] * 1000:6.2f} mm")
summary = result.aggregate()
print(f"{summary.runs} runs, success rate {summary.success_rate:.0%}, "
      f"{result.vehicle_steps / result.wall_time / 1e6:.1f} M vehicle-steps/s")
