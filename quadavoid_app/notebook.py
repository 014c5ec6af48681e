"""The Python API for scripts and notebooks, exported by `quadavoid_app`.

Load a scenario (shipped or your own), change a parameter, fly it, read the
trajectory as numpy arrays or a pandas table, list its events, draw the
paper's figures and run a batch:

```python
import quadavoid_app as qa

sc = qa.load("paper-single-left")
result = qa.simulate(qa.change(sc, {"controller.k1": 0.5}))
table = qa.trajectory_frame(result)      # pandas, one row per 50 Hz sample
qa.plot(result, "figures/", sc)          # the paper's figure set as PNG files
```

Every example below runs as a test (`tests/app/test_notebook_api.py` runs this
module's doctests). Units are the scenario files': metres, seconds, degrees.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

    from .batch import BatchResult
    from .core import RunResult, Scenario

__all__ = [
    "list_scenarios",
    "load",
    "from_dict",
    "to_dict",
    "change",
    "simulate",
    "trajectory_arrays",
    "trajectory_frame",
    "events",
    "plot",
    "run_batch",
    "batch_frame",
]


def list_scenarios(directory: str | os.PathLike[str] | None = None) -> list[dict[str, Any]]:
    """The scenarios you can load by name: the shipped ones and yours.

    Args:
        directory: Your scenarios folder (default: `$QUADAVOID_SCENARIOS`,
            else `scenarios/` in your data folder).

    Returns:
        One dict per scenario, by name: `name`, `title`, `obstacles`
            (how many) and `source` (`"shipped"` or `"user"`).

    Examples:
        >>> import quadavoid_app as qa
        >>> shipped = [s["name"] for s in qa.list_scenarios() if s["source"] == "shipped"]
        >>> [name for name in shipped if name.startswith("paper-")]
        ['paper-multi-18-24', 'paper-multi-20-22', 'paper-single-left', 'paper-single-right']
    """
    from .scenario_io import list_scenarios as _list

    return _list(Path(directory) if directory is not None else None)


def load(name_or_path: str | os.PathLike[str], directory: str | os.PathLike[str] | None = None) -> Scenario:
    """A scenario by name (yours first, then the shipped ones) or by file path.

    Args:
        name_or_path: A scenario name such as `"paper-single-left"`, or the
            path of a scenario file (`.json`).
        directory: Your scenarios folder, searched before the shipped ones.

    Returns:
        The validated [`Scenario`][quadavoid_app.core.Scenario] (a frozen value;
            angles inside are in radians).

    Raises:
        quadavoid_app.errors.InvalidInput: The file breaks a rule; the message
            names the field.
        quadavoid_app.errors.NotFound: No scenario of that name or path.

    Examples:
        >>> import quadavoid_app as qa
        >>> sc = qa.load("paper-single-left")
        >>> sc.start, sc.target, [ob.id for ob in sc.obstacles], sc.controller.k1
        ((1.0, 1.0, 10.0), (11.0, 23.0, 10.0), ['O1'], 0.3)
    """
    from .scenario_io import load_scenario

    return load_scenario(os.fspath(name_or_path), Path(directory) if directory is not None else None)


def from_dict(data: Mapping[str, Any]) -> Scenario:
    """A scenario from the JSON object of a scenario file (see the scenario files page).

    Examples:
        >>> import quadavoid_app as qa
        >>> sc = qa.from_dict({
        ...     "name": "one-sphere",
        ...     "start": {"position": [0, 0, 10]},
        ...     "target": {"position": [0, 20, 10]},
        ...     "obstacles": [{"id": "O1", "position": [0.5, 10, 10], "radius": 1.5}],
        ... })
        >>> qa.simulate(sc).outcome.value
        'arrived'
    """
    from .scenario_io import scenario_from_dict

    return scenario_from_dict(dict(data))


def to_dict(scenario: Scenario, *, full: bool = False) -> dict[str, Any]:
    """The scenario as a scenario file's JSON object (degrees, as in files).

    Args:
        scenario: The scenario.
        full: Give every section with every default; by default sections
            left at their defaults are left out.

    Examples:
        >>> import quadavoid_app as qa
        >>> qa.to_dict(qa.load("paper-single-left"))["obstacles"]
        [{'id': 'O1', 'position': [8.0, 15.0, 10.0], 'radius': 2.0}]
    """
    from .scenario_io import scenario_to_dict

    return scenario_to_dict(scenario, full=full)


def change(scenario: Scenario, changes: Mapping[str, Any] | None = None, /, *,
           directory: str | os.PathLike[str] | None = None, **controller: Any) -> Scenario:
    """A copy of `scenario` with fields changed by their dotted paths, validated.

    The paths are those of a scenario file, as `quadavoid run --set` takes
    them: `"controller.k1"`, `"sim.duration"`, `"obstacles.0.radius"`,
    `"target.position"`. Keyword arguments name controller fields
    (`k1=0.5` is `"controller.k1"`). Mesh files are looked up in
    `directory` (your scenarios folder by default), then the shipped one.

    Raises:
        quadavoid_app.errors.InvalidInput: A path does not exist or a value
            breaks a rule; the message names the field.

    Examples:
        >>> import quadavoid_app as qa
        >>> sc = qa.load("paper-multi-18-24")
        >>> faster = qa.change(sc, {"obstacles.0.radius": 1.5}, k1=0.5, cruise_speed=3.0)
        >>> faster.controller.k1, faster.controller.cruise_speed, faster.obstacles[0].radius
        (0.5, 3.0, 1.5)
        >>> try:
        ...     qa.change(sc, {"controller.k1": -1})
        ... except qa.InvalidInput as error:
        ...     print(error.field)
        controller.k1
    """
    from .scenario_io import apply_overrides, scenario_from_dict, scenario_to_dict

    overrides = dict(changes or {})
    overrides.update({f"controller.{k}": v for k, v in controller.items()})
    data = apply_overrides(scenario_to_dict(scenario, full=True), overrides)
    return scenario_from_dict(data, Path(directory) if directory is not None else None)


def simulate(scenario: Scenario, *, log: bool = True) -> RunResult:
    """Fly `scenario` headless to its end: arrival, collision, stuck or timeout.

    The first call after an install compiles the simulation (about a minute;
    it is cached on disk after that); a paper scenario then takes well under
    a second.

    Args:
        scenario: What to fly (from [`load`][quadavoid_app.notebook.load],
            [`change`][quadavoid_app.notebook.change], ...).
        log: Keep the trajectory (the default); False flies faster and keeps
            only the outcome, metrics and events.

    Returns:
        A [`RunResult`][quadavoid_app.core.RunResult]: `outcome`,
            `arrival_time` [s], `min_clearance` [m], `path_length` [m],
            `events` and `trajectory`.

    Examples:
        >>> import quadavoid_app as qa
        >>> result = qa.simulate(qa.load("paper-single-left"))
        >>> result.outcome.value, 20.0 < result.arrival_time < 21.0
        ('arrived', True)
    """
    from .core import simulate as _simulate

    return _simulate(scenario, log=log)


def trajectory_arrays(result: RunResult) -> dict[str, np.ndarray]:
    """The trajectory as numpy arrays, one per column, in the export's units.

    Columns: `t` [s]; `x`, `y`, `z` [m]; `vx`, `vy`, `vz`,
    `speed` [m/s]; `roll`, `pitch`, `yaw`, `heading`, `alpha`,
    `beta`, `e` [deg]; `yaw_rate`, `omega_cmd` [deg/s]; `distance`
    (Dt to the focused obstacle) and `clearance` [m]; `rotor1`-`rotor4`
    [rad/s]; and, as lists of text, `mode` and `obstacle`. Values are
    NaN where a column does not apply (alpha with no obstacle in focus).

    Examples:
        >>> import quadavoid_app as qa
        >>> cols = qa.trajectory_arrays(qa.simulate(qa.load("paper-single-left")))
        >>> cols["t"][:3], float(cols["y"].max()) > 22
        (array([0.  , 0.02, 0.04]), True)
    """
    import numpy as np

    from .core import TRAJECTORY_COLUMNS

    traj = result.trajectory
    out: dict[str, Any] = {}
    for name, _unit in TRAJECTORY_COLUMNS:
        col = traj.column(name)
        out[name] = col if isinstance(col, list) else np.asarray(col, dtype=float)
    return out


def trajectory_frame(result: RunResult) -> pd.DataFrame:
    """The trajectory as a pandas DataFrame (one row per logged sample, indexed by `t` [s]).

    The columns and units are those of [`trajectory_arrays`][quadavoid_app.notebook.trajectory_arrays]; the
    distances to every obstacle follow as `D_<id>` [m]. Needs pandas
    (`pip install 'quadavoid[notebook]'`).

    Examples:
        >>> import quadavoid_app as qa
        >>> df = qa.trajectory_frame(qa.simulate(qa.load("paper-single-left")))
        >>> bool(df.loc[df["mode"] == "avoid", "alpha"].max() > 60), "D_O1" in df.columns
        (True, True)
    """
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - the notebook extra is missing
        raise ImportError("trajectory_frame needs pandas: pip install 'quadavoid[notebook]'") from None
    cols = trajectory_arrays(result)
    frame = pd.DataFrame(cols).set_index("t")
    traj = result.trajectory
    for j, ob_id in enumerate(traj.obstacle_ids):
        frame[f"D_{ob_id}"] = traj.distances[:, j]
    return frame


def events(result: RunResult) -> list[dict[str, Any]]:
    """The run's events in time order, as dicts.

    Each has `t` [s], `type` (`detect`, `activate`, `leave_cone`,
    `complete`, `arrive`, `collide`, ...), the `obstacle` id and, where
    they apply, `side`, `distance` [m] and `alpha_deg`.

    Examples:
        >>> import quadavoid_app as qa
        >>> [(e["type"], e["t"]) for e in qa.events(qa.simulate(qa.load("paper-single-left")))][:2]
        [('detect', 3.84), ('activate', 4.84)]
    """
    return [e.to_dict() for e in result.events]


def plot(result: RunResult, out_dir: str | os.PathLike[str], scenario: Scenario | None = None) -> list[str]:
    """Draw the paper's figure set for one run as PNG files; return their paths.

    Eight figures, as in Thanh et al. 2018: the path in 2D and 3D, Dt to each
    obstacle, heading rate, alpha against beta, tracking error e, speed and
    attitude, the time plots marked with the paper's three areas.

    Args:
        result: The run, from [`simulate`][quadavoid_app.notebook.simulate].
        out_dir: Folder for the files; created if missing.
        scenario: The scenario flown: draws the obstacles and the reference
            lines with its values (without it, the paper's defaults).

    Examples:
        >>> import tempfile, quadavoid_app as qa
        >>> sc = qa.load("paper-single-left")
        >>> paths = qa.plot(qa.simulate(sc), tempfile.mkdtemp(), sc)
        >>> [Path(p).name for p in paths][:3]
        ['path_2d.png', 'path_3d.png', 'distance.png']
    """
    from .plots import plot_run

    return plot_run(result, out_dir, scenario)


def run_batch(description: Mapping[str, Any] | str | os.PathLike[str], *, scheduler: Any = None,
          threads: int | None = None) -> BatchResult:
    """Run a batch: a parameter sweep and/or seeded random obstacle fields.

    Args:
        description: A batch description (the JSON object of
            `examples/batch-*.json`, see the batch page) or the path of
            such a file.
        scheduler: A Dask scheduler's address (`"tcp://host:8786"`) or a
            `distributed.Client`; None flies in this process on every core.
        threads: Threads in this process (default: one per core).

    Returns:
        A [`BatchResult`][quadavoid_app.batch.BatchResult]: `rows` (one dict per
            run), `aggregate()`, `wall_time` [s].

    Examples:
        >>> import quadavoid_app as qa
        >>> result = qa.run_batch({"name": "k1", "base": "paper-single-left",
        ...                    "grid": {"controller.k1": [0.2, 0.3, 0.4]}})
        >>> [(r["controller.k1"], r["outcome"]) for r in result.rows]
        [(0.2, 'arrived'), (0.3, 'arrived'), (0.4, 'arrived')]
        >>> result.aggregate().success_rate
        1.0
    """
    from .batch import expand, plan_batch
    from .batch import run_batch as _run
    from .batch.spec import load_batch_file

    if isinstance(description, Mapping):
        plan = plan_batch(dict(description))
    else:
        plan = expand(load_batch_file(description))
    return _run(plan, scheduler=scheduler, threads=threads)


def batch_frame(result: BatchResult) -> pd.DataFrame:
    """A batch's rows as a pandas DataFrame, one row per run (needs pandas).

    Examples:
        >>> import quadavoid_app as qa
        >>> rows = qa.batch_frame(qa.run_batch({"name": "two", "base": "paper-single-left",
        ...                                 "grid": {"controller.k2": [0.3, 0.5]}}))
        >>> rows[["controller.k2", "outcome"]].to_dict("records")
        [{'controller.k2': 0.3, 'outcome': 'arrived'}, {'controller.k2': 0.5, 'outcome': 'arrived'}]
    """
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - the notebook extra is missing
        raise ImportError("batch_frame needs pandas: pip install 'quadavoid[notebook]'") from None
    return pd.DataFrame(list(result.rows), columns=result.columns)
