"""quadavoid: Thanh, Phi and Hong's geometric collision-avoidance controller on 6-DOF quadcopter dynamics.

The Python API for scripts and notebooks (each function documented, with an
example, in :mod:`quadavoid_app.notebook`)::

    import quadavoid_app as qa

    sc = qa.load("paper-single-left")                 # a shipped scenario, or yours, or a file
    result = qa.simulate(qa.change(sc, {"controller.k1": 0.5}))
    qa.events(result)                                 # detect, activate, leave_cone, ...
    qa.trajectory_frame(result)                       # pandas; qa.trajectory_arrays: numpy
    qa.plot(result, "figures/", sc)                   # the paper's figure set

``import quadavoid_app`` itself is light: the simulation (numba), pandas and
matplotlib load at the first call that needs them.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

_NOTEBOOK = ("list_scenarios", "load", "from_dict", "to_dict", "change", "simulate", "trajectory_arrays",
             "trajectory_frame", "events", "plot", "run_batch", "batch_frame")
_CORE = ("Scenario", "Obstacle", "RunResult", "Trajectory", "Event", "Outcome")

__all__ = [
    "__version__",
    "list_scenarios", "load", "from_dict", "to_dict", "change", "simulate", "trajectory_arrays",
    "trajectory_frame", "events", "plot", "run_batch", "batch_frame",
    "Scenario", "Obstacle", "RunResult", "Trajectory", "Event", "Outcome",
    "BatchResult", "InvalidInput", "NotFound",
]


def __getattr__(name: str) -> Any:
    # PEP 562: the heavy modules load at first use, not at `import quadavoid_app` (and the
    # modules below, which import __version__ from here, never import them through it)
    import importlib

    if name in _NOTEBOOK:
        module = importlib.import_module(".notebook", __name__)
    elif name in _CORE:
        module = importlib.import_module(".core", __name__)
    elif name == "BatchResult":
        module = importlib.import_module(".batch", __name__)
    elif name in ("InvalidInput", "NotFound"):
        module = importlib.import_module(".errors", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
