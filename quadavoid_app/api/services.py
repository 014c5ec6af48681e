"""What the routers share: limits, scenarios from requests, headless runs, trajectory answers.

Headless runs never touch the live session: each is a fresh
:func:`~quadavoid_app.core.simulate` in a worker process
(:mod:`.workers`), at most ``max_concurrent_runs`` at once, at a lower
priority than the live session; the bodies of trajectory downloads are
written there too, so that neither holds the live process's GIL. A stored run keeps its
scenario in file form with every default filled in, so a trajectory at
another sampling rate is the same run again with ``sim.log_rate`` changed
(runs are deterministic) rather than a stored copy per rate; a small cache
keeps the latest trajectories.
"""

from __future__ import annotations

import logging
import math
import re
import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from fastapi.responses import JSONResponse, Response

from ..core import LIMITS, TRAJECTORY_COLUMNS, Scenario, Trajectory
from ..errors import InvalidInput
from ..export import PARQUET_MEDIA_TYPE, Flight, scene_flights
from ..scenario_io import (
    ScenarioFile,
    apply_overrides,
    dump_file_model,
    find_scenario_file,
    iter_scenario_files,
    model_to_scenario,
    parse_file_model,
    read_json_file,
    scenario_from_dict,
)
from ..store import RunStore, StoredRun
from .workers import WorkerPool, render_trajectory, shared_pool, simulate_scenario, simulate_scene_of

__all__ = [
    "ApiLimits",
    "ApiSettings",
    "ScenarioRequest",
    "read_scenario",
    "scenario_from_request",
    "HeadlessRunner",
    "run_public",
    "trajectory_response",
    "download_responses",
    "attachment",
]

log = logging.getLogger("quadavoid.api")


@dataclass(frozen=True)
class ApiLimits:
    """Bounds that keep any one request from tying the server up."""

    max_body: int = 1_000_000
    """Largest request body in [bytes] (a scenario file may be as large)."""
    body_timeout: float = 10.0
    """Longest wait for a request's whole body in [s] (408 after)."""
    max_steps: int = LIMITS.max_steps
    """Most physics steps in one headless run or one step request (an hour at 1 ms: 1-2 s
    of CPU at 2300-4700x)."""
    max_samples: int = 100_000
    """Most trajectory samples in one run or export."""
    max_values: int = 3_000_000
    """Most numbers (samples x (columns + obstacles)) in one run's log or one export:
    about 25 MB of memory, 30 MB of CSV, a second to write."""
    max_concurrent_runs: int = 2
    """Worker processes for headless runs and trajectory downloads (computing at once;
    more wait their turn)."""
    max_session_step_rate: float = 10_000.0
    """Largest 1/dt in the live session in [Hz], so real time at 10x stays affordable."""
    max_session_log_rate: float = 200.0
    """Highest sampling rate of the live session's trajectory in [Hz]: it keeps up to
    15 minutes of flight in memory."""
    max_scenarios: int = 1000
    """Most files in the scenarios folder."""
    trajectory_cache: int = 16
    """Trajectories kept in memory for quick exports."""


@dataclass(frozen=True)
class ApiSettings:
    """What the app was built with."""

    scenario_dir: Path
    """The scenarios folder: the only place the API writes files."""
    viewer_url: str | None
    """The live 3D viewer, when it runs."""
    limits: ApiLimits
    session_max_obstacles: int = 32
    """Obstacle slots of the live session."""


@dataclass(frozen=True)
class ScenarioRequest:
    """A scenario resolved from a request: the value, and its file form with defaults."""

    scenario: Scenario
    file: dict[str, Any]


def read_scenario(name: str, directory: Path, field: str = "name") -> dict[str, Any]:
    """The raw JSON of scenario ``name``: the user's in ``directory``, else the shipped one
    (never a path elsewhere)."""
    return read_json_file(find_scenario_file(name, directory, field))


def _prefixed(exc: InvalidInput, prefix: str) -> InvalidInput:
    return InvalidInput(f"{prefix}.{exc.field}" if exc.field else prefix, exc.message)


def scenario_from_request(name: str | None, model: ScenarioFile | None,
                          overrides: dict[str, Any] | None, directory: Path) -> ScenarioRequest:
    """Resolve ``{"name": ...}`` or ``{"scenario": {...}}`` plus overrides into a validated scenario.

    Errors in an inline scenario name its field under ``scenario.``.
    """
    prefix = "" if model is None else "scenario"
    if model is None:
        assert name is not None
        data: Any = read_scenario(name, directory)
    else:
        data = model.model_dump(exclude_unset=True)  # python mode keeps NaN for the domain check
    try:
        if overrides:
            data = apply_overrides(data, overrides)
        parsed = parse_file_model(data)
        sc = model_to_scenario(parsed, directory)
    except InvalidInput as exc:
        raise (_prefixed(exc, prefix) if prefix else exc) from None
    return ScenarioRequest(sc, dump_file_model(parsed))


def count_scenarios(directory: Path) -> int:
    return sum(1 for _ in iter_scenario_files(directory))


class HeadlessRunner:
    """Runs scenarios headless and serves their trajectories at any rate.

    Args:
        store: Where runs are kept.
        limits: The bounds to enforce.
        pool: The worker processes (default: this process's shared pool of
            ``limits.max_concurrent_runs`` workers).
    """

    def __init__(self, store: RunStore, limits: ApiLimits, pool: WorkerPool | None = None) -> None:
        self.store = store
        self.limits = limits
        self.pool = pool or shared_pool(limits.max_concurrent_runs)
        self._owns_pool = pool is not None
        self._cache: OrderedDict[tuple[str, int], Trajectory | list[Flight]] = OrderedDict()
        self._cache_lock = threading.Lock()

    def check(self, sc: Scenario, prefix: str = "") -> Scenario:
        """Refuse a scenario whose run would cost more than the limits allow."""
        p = f"{prefix}." if prefix else ""
        steps = sc.sim.n_steps
        if steps > self.limits.max_steps:
            raise InvalidInput(
                f"{p}sim.dt",
                f"duration / dt = {steps} physics steps, more than the limit of {self.limits.max_steps}; "
                "raise sim.dt or shorten sim.duration",
            )
        samples = (steps // sc.sim.log_every + 1) * sc.n_vehicles  # one trajectory each
        self.check_size(samples, len(sc.obstacles), f"{p}sim.log_rate")
        return sc

    def check_size(self, samples: int, n_obstacles: int, field: str = "rate") -> None:
        """Refuse a trajectory of ``samples`` rows (and a distance column per obstacle) over the limits."""
        values = samples * (len(TRAJECTORY_COLUMNS) + n_obstacles)
        if samples > self.limits.max_samples or values > self.limits.max_values:
            raise InvalidInput(
                field,
                f"gives {samples} trajectory samples ({values} values), more than the limit of "
                f"{self.limits.max_samples} samples or {self.limits.max_values} values; "
                "ask for a lower rate",
            )

    def _simulate(self, sc: Scenario):
        return self.pool.call(simulate_scenario, sc)

    def render(self, traj: Trajectory | list[Flight], fmt: Literal["csv", "json", "parquet"],
               extra: dict[str, Any] | None = None) -> bytes:
        """The body of a trajectory download, written in a worker process."""
        return self.pool.call(render_trajectory, traj, fmt, extra)

    def close(self) -> None:
        """Stop the worker processes given to this runner (after the work in flight); the shared
        pool stops when the process exits."""
        if self._owns_pool:
            self.pool.close()

    def run(self, req: ScenarioRequest, prefix: str = "") -> StoredRun:
        """Run ``req`` headless, store it, and return the stored run."""
        sc = self.check(req.scenario, prefix)
        if sc.vehicles:
            scene = self.pool.call(simulate_scene_of, sc)
            stored = self.store.add(req.file, scene.to_dict())
            self._remember((stored.id, sc.sim.log_every), scene_flights(sc, scene))
            return stored
        result = self._simulate(sc)
        stored = self.store.add(req.file, result.to_dict())
        self._remember((stored.id, sc.sim.log_every), result.trajectory)
        return stored

    def trajectory(self, run: StoredRun, rate: float | None) -> tuple[Trajectory | list[Flight], float]:
        """The trajectory of a stored run at ``rate`` [Hz] (default: the run's own), and the
        rate it really has (a whole number of physics steps per sample); a run of several
        vehicles gives each vehicle's, as (id, law, trajectory)."""
        sc = scenario_from_dict(run.scenario)
        dt = sc.sim.dt
        if rate is None:
            every = sc.sim.log_every
        else:
            if not math.isfinite(rate) or rate <= 0.0:
                raise InvalidInput("rate", "must be a number greater than 0")
            if rate > min(LIMITS.max_log_rate, 1.0 / dt) * (1 + 1e-9):
                raise InvalidInput("rate", f"must not exceed {min(LIMITS.max_log_rate, 1.0 / dt):g} Hz "
                                           f"(1/dt for this run)")
            every = max(1, round(min(1.0 / dt / rate, 1e9)))  # a tiny rate gives one sample
        end = run.result.get("end_time") or sc.sim.duration
        self.check_size((int(end / (every * dt)) + 1) * sc.n_vehicles, len(sc.obstacles))
        key = (run.id, every)
        traj = self._recall(key)
        if traj is None and sc.vehicles:
            sim = replace(sc.sim, log_rate=1.0 / (every * dt))
            scene = self.pool.call(simulate_scene_of, replace(sc, sim=sim))
            if scene.to_dict()["events"] != run.result.get("events"):
                log.warning("run %s did not replay identically", run.id)
            traj = scene_flights(sc, scene)
            self._remember(key, traj)
        if traj is None:
            sim = replace(sc.sim, log_rate=1.0 / (every * dt))
            result = self._simulate(replace(sc, sim=sim))
            if [e.to_dict() for e in result.events] != run.result.get("events"):
                log.warning("run %s did not replay identically", run.id)
            traj = result.trajectory
            self._remember(key, traj)
        return traj, 1.0 / (every * dt)

    def _recall(self, key: tuple[str, int]) -> Trajectory | list[Flight] | None:
        with self._cache_lock:
            traj = self._cache.get(key)
            if traj is not None:
                self._cache.move_to_end(key)
            return traj

    def _remember(self, key: tuple[str, int], traj: Trajectory | list[Flight]) -> None:
        size = len(traj) if isinstance(traj, Trajectory) else sum(len(f[2]) for f in traj)
        if size > 20_000:
            return
        with self._cache_lock:
            self._cache[key] = traj
            self._cache.move_to_end(key)
            while len(self._cache) > self.limits.trajectory_cache:
                self._cache.popitem(last=False)


def run_public(run: StoredRun) -> dict[str, Any]:
    """A stored run as the API shows it: the run result plus id, time and links."""
    return {
        "id": run.id, "created": run.created_iso, **run.result,
        "trajectory_url": f"/api/runs/{run.id}/trajectory",
    }


_UNSAFE_IN_FILENAME = re.compile(r"[^A-Za-z0-9._-]")


def attachment(filename: str) -> str:
    """A well-formed ``Content-Disposition`` for a download: any character outside
    ``A-Za-z0-9._-`` in the name becomes ``_`` (no quote, newline or non-ASCII can reach the header)."""
    return f'attachment; filename="{_UNSAFE_IN_FILENAME.sub("_", filename)[:200] or "download"}"'


def download_responses(description: str) -> dict[int | str, dict[str, Any]]:
    """The OpenAPI answer of a download in CSV, JSON (the route's model) or Parquet."""
    return {200: {"description": description, "content": {
        "text/csv": {"schema": {"type": "string"}},
        PARQUET_MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}}}}


def trajectory_response(runner: HeadlessRunner, traj: Trajectory | list[Flight],
                        fmt: Literal["csv", "json", "parquet"], rate: float, *, filename: str,
                        extra: dict[str, Any] | None = None) -> Response:
    """The trajectory as a CSV or Parquet download (the same columns) or as the JSON of
    :class:`~.schemas.TrajectoryPublic`, its body written by ``runner``'s workers."""
    headers = {"X-Sample-Rate": f"{rate:g}"}
    if fmt == "csv":
        headers["Content-Disposition"] = attachment(f"{filename}.csv")
        return Response(runner.render(traj, "csv"), media_type="text/csv; charset=utf-8", headers=headers)
    if fmt == "parquet":
        headers["Content-Disposition"] = attachment(f"{filename}.parquet")
        return Response(runner.render(traj, "parquet"), media_type=PARQUET_MEDIA_TYPE, headers=headers)
    body = runner.render(traj, "json", {"rate": rate, **(extra or {})})
    return Response(body, media_type=JSONResponse.media_type, headers=headers)


def mcap_response(scenario: Scenario | dict[str, Any], flights: list[tuple[str, Trajectory]],
                  events: Any, *, filename: str) -> Response:
    """A run (or the live session's vehicle and ghost) as an MCAP download for Foxglove."""
    from ..mcap_export import mcap_bytes

    sc = scenario if isinstance(scenario, Scenario) else scenario_from_dict(scenario)
    return Response(mcap_bytes(sc, flights, events), media_type="application/octet-stream",
                    headers={"Content-Disposition": attachment(f"{filename}.mcap")})
