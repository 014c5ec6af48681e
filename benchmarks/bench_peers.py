"""quadavoid beside other open quadcopter simulators, timed in the same run on this machine.

Peers are optional and never a dependency of quadavoid: each is timed when it
imports, and reported as "not installed" otherwise. Install them in a venv of
their own beside quadavoid's dependencies, for example
``pip install -e . rotorpy crazyflow jax jaxlib`` (crazyflow needs JAX; the CPU
build is enough), and run this file with that venv's python.

What is timed, each the median of ``--repeats`` runs after a warm-up:

- quadavoid, one vehicle: ``simulate()`` of the paper's single-obstacle scenario,
  6-DOF rigid body, RK4 at 1 kHz, cascaded inner loop, the avoidance guidance at
  100 Hz, trajectory logged at 50 Hz (real-time factor, one core);
- quadavoid, a fleet: N random fields of 3 to 6 obstacles through the batch
  runner in lockstep, float64, same dynamics, every core (vehicle-steps/s),
  twice: with the default columns (the oracles' verdicts on each field, what
  ``quadavoid batch`` gives) and the flight alone (``quadavoid batch --no-oracle``);
- rotorpy: ``Environment.run`` with its Crazyflie parameters, SE(3) controller
  and a hover trajectory in free space, at its default 100 Hz (real-time factor);
- crazyflow: ``Sim`` with its default dynamics and integrator (first
  principles, Euler, 500 Hz, float32 on the CPU through JAX) and its state
  controller, one drone and N worlds (real-time factor and vehicle-steps/s),
  holding a hover set point.

The peers run without obstacle avoidance: they are simulators with controllers,
and the figures compare the cost of a simulated second, not the same work.

    python benchmarks/bench_peers.py [--repeats 5] [--n 10000] [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
# crazyflow refuses to import after scipy unless scipy was imported in array-API mode
os.environ.setdefault("SCIPY_ARRAY_API", "1")

from sitting import header, record  # noqa: E402

from quadavoid_app.batch.runner import default_threads, run_batch  # noqa: E402
from quadavoid_app.batch.spec import load_batch_file, plan_batch  # noqa: E402
from quadavoid_app.core import simulate  # noqa: E402
from quadavoid_app.scenario_io import load_scenario  # noqa: E402

Row = tuple[str, str, str, float, float | None]
"""(simulator, what, rate, real-time factor, vehicle-steps/s or None)."""


def timed(fn: Callable[[], object], repeats: int, warm_up: bool = True) -> float:
    """Median wall time of ``fn`` in [s], after one warm-up call unless told."""
    if warm_up:
        fn()
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def quadavoid_rows(repeats: int, n: int) -> list[Row]:
    sc = load_scenario("paper-single-left", ROOT / "scenarios")
    end = simulate(sc).end_time
    wall = timed(lambda: simulate(sc), repeats)
    batch = load_batch_file(ROOT / "examples" / "batch-random-fields.json").model_dump()
    batch["random"]["fields"] = n
    runs = list(plan_batch(batch, scenario_dir=ROOT / "scenarios").runs)
    steps = run_batch(runs).vehicle_steps  # the warm-up
    # with the default columns (the solvability and avoidability oracles' verdicts, what
    # `quadavoid batch` gives) and the flight alone (`quadavoid batch --no-oracle`)
    with_oracle = timed(lambda: run_batch(runs), max(1, repeats // 2), warm_up=False)
    flight = timed(lambda: run_batch(runs, oracle=False), max(1, repeats // 2), warm_up=False)
    cores = default_threads()
    return [
        ("quadavoid", "1 vehicle, avoidance", "1 kHz RK4, f64", end / wall, None),
        ("quadavoid", f"{n} vehicles, avoidance, {cores} cores, with the oracle", "1 kHz RK4, f64", 0.0,
         steps / with_oracle),
        ("quadavoid", f"{n} vehicles, avoidance, {cores} cores, flight alone", "1 kHz RK4, f64", 0.0,
         steps / flight),
    ]


def rotorpy_rows(repeats: int, seconds: float) -> list[Row]:
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.hover_traj import HoverTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    def run() -> None:
        env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                          trajectory=HoverTraj(), sim_rate=100)
        env.run(t_final=seconds, plot=False, animate_bool=False, verbose=False)

    wall = timed(run, repeats)
    return [("rotorpy", "1 vehicle, hover", "100 Hz, f64", seconds / wall, 100 * seconds / wall)]


def crazyflow_rows(repeats: int, seconds: float, n: int) -> list[Row]:
    import jax
    import numpy as np
    from crazyflow import Control, Sim

    rows: list[Row] = []
    for worlds in (1, n):
        sim = Sim(n_worlds=worlds, n_drones=1, control=Control.state, device="cpu")
        sim.reset()
        hover = np.zeros((worlds, 1, 16), dtype=np.float32)
        hover[..., 2] = 1.0  # 1 m up
        hover[..., 12] = 1.0  # identity attitude (qw)
        sim.state_control(hover)
        steps = int(round(seconds * sim.freq))

        def run(sim: Sim = sim, steps: int = steps) -> None:
            sim.step(steps)
            jax.block_until_ready(sim.data)

        wall = timed(run, repeats if worlds == 1 else max(1, repeats // 2))
        rows.append(("crazyflow", f"{worlds} vehicle{'s' if worlds > 1 else ''}, hover",
                     f"{sim.freq} Hz Euler, f32", seconds / wall if worlds == 1 else 0.0,
                     worlds * steps / wall))
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5, help="timed runs per figure (median reported)")
    p.add_argument("--n", type=int, default=10000, help="vehicles in the fleet figures")
    p.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per peer run")
    args = p.parse_args()
    print(header())
    rows = quadavoid_rows(args.repeats, args.n)
    for name, fn in (("rotorpy", lambda: rotorpy_rows(args.repeats, args.seconds)),
                     ("crazyflow", lambda: crazyflow_rows(args.repeats, args.seconds, args.n))):
        try:
            rows.extend(fn())
        except ImportError as exc:
            print(f"{name}: not installed ({exc.name}), skipped")
    head = f"{'simulator':<10} {'what':<52} {'rate':<18} {'real-time x':>12} {'M steps/s':>10}"
    print(head)
    print("-" * len(head))
    table = []
    for sim, what, rate, rt, vs in rows:
        table.append({"simulator": sim, "what": what, "rate": rate,
                      "real-time x": float(f"{rt:.3g}") if rt else None,
                      "M steps/s": float(f"{vs / 1e6:.3g}") if vs else None})
        rt_text = f"{rt:.0f}" if rt else "-"
        vs_text = f"{vs / 1e6:.3g}" if vs else "-"
        print(f"{sim:<10} {what:<52} {rate:<18} {rt_text:>12} {vs_text:>10}")
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"written: {record('peers', table)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
