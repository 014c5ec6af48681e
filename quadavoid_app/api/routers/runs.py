"""/api/runs: headless runs (not in the live session), stored, with their trajectories."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Path, Query, Response, status

from ..deps import RunnerDep, ScenarioDirDep, StoreDep
from ..errors import ERROR_RESPONSES
from ..schemas import RunCreate, RunPublic, RunSummaryPublic, TrajectoryPublic
from ..services import (
    download_responses,
    mcap_response,
    run_public,
    scenario_from_request,
    trajectory_response,
)

router = APIRouter(prefix="/api/runs", tags=["runs"], responses=ERROR_RESPONSES)

RunId = Annotated[str, Path(description="Run id from POST /api/runs.", examples=["3f9a0c1b2d4e"])]
FormatQuery = Annotated[Literal["csv", "json", "parquet"],
                        Query(alias="format", description="csv, json or parquet (the same columns).")]
RateQuery = Annotated[float | None, Query(gt=0, le=1000, description="Sampling rate [Hz], at most "
                                          "1/dt; default the scenario's sim.log_rate (50 Hz).")]

_RUN_EXAMPLES = {
    "by name": {"summary": "A scenario of the folder", "value": {"name": "paper-single-left"}},
    "with overrides": {"summary": "Changed gains, like the CLI's --set",
                       "value": {"name": "paper-single-left", "overrides": {"k1": 0.5, "k2": 0.6}}},
    "inline": {"summary": "A whole scenario", "value": {
        "scenario": {"name": "my-scene", "start": {"position": [1, 1, 10]},
                     "target": {"position": [11, 23, 10]},
                     "obstacles": [{"id": "O1", "position": [8, 15, 10], "radius": 2.0}]}}},
}


@router.post("", response_model=RunPublic, response_model_exclude_unset=True,
             status_code=status.HTTP_201_CREATED, summary="Run a scenario headless")
def create_run(body: Annotated[RunCreate, Body(openapi_examples=_RUN_EXAMPLES)], response: Response,
               runner: RunnerDep, scenario_dir: ScenarioDirDep) -> dict[str, Any]:
    """Run to the end (arrival, collision, stuck or timeout) and return the run result
    with the run's ``id``. The run is stored (the most recent few hundred are kept,
    across restarts)."""
    req = scenario_from_request(body.name, body.scenario, body.overrides, scenario_dir)
    stored = runner.run(req, prefix="scenario" if body.scenario is not None else "")
    response.headers["Location"] = f"/api/runs/{stored.id}"
    return run_public(stored)


@router.get("", response_model=list[RunSummaryPublic], summary="Recent runs, newest first")
def list_runs(store: StoreDep, limit: Annotated[int, Query(ge=1, le=500, description="How many.")] = 50,
              ) -> list[dict[str, Any]]:
    return [{"id": r.id, "created": r.created_iso, "scenario": r.scenario_name, "outcome": r.outcome,
             "arrival_time": r.result.get("arrival_time"), "min_clearance": r.result.get("min_clearance")}
            for r in store.recent(limit)]


@router.get("/{run_id}", response_model=RunPublic, response_model_exclude_unset=True,
            summary="One run's result")
def read_run(run_id: RunId, store: StoreDep) -> dict[str, Any]:
    return run_public(store.get(run_id))


@router.get("/{run_id}/scenario", summary="The scenario a run flew (file form, defaults filled in)")
def read_run_scenario(run_id: RunId, store: StoreDep) -> dict[str, Any]:
    return store.get(run_id).scenario


@router.get("/{run_id}/trajectory", summary="A run's trajectory as CSV, JSON or Parquet",
            response_model=TrajectoryPublic,
            responses=download_responses("JSON (TrajectoryPublic), CSV with a header row, or "
                                         "Parquet: the same columns in each"))
def read_run_trajectory(run_id: RunId, store: StoreDep, runner: RunnerDep,
                        fmt: FormatQuery = "json", rate: RateQuery = None) -> Response:
    """One row per sample with the trajectory columns (angles in degrees) and Dt to each
    obstacle. ``rate`` replays the run at another sampling rate (runs are deterministic)."""
    run = store.get(run_id)
    traj, actual = runner.trajectory(run, rate)
    return trajectory_response(runner, traj, fmt, actual, filename=f"{run.scenario_name}-{run.id}",
                               extra={"run": run.id, "scenario": run.scenario_name})


@router.get("/{run_id}/export", summary="A run as an MCAP file for Foxglove",
            response_class=Response,
            responses={200: {"content": {"application/octet-stream": {
                "schema": {"type": "string", "format": "binary"}}},
                "description": "The run in Foxglove's schemas: the 3D scene, the collision "
                               "cones, plots and events on the simulation's timeline"}})
def export_run(run_id: RunId, store: StoreDep, runner: RunnerDep,
               fmt: Annotated[Literal["mcap"], Query(alias="format", description="mcap.")] = "mcap",
               ) -> Response:
    """The run flown again at its own log rate (runs are deterministic), with its events."""
    run = store.get(run_id)
    traj, _ = runner.trajectory(run, None)
    events = run.result.get("events") or []
    if isinstance(traj, list):  # a scene's vehicles, each under its own frame and topics
        from ...mcap_export import scene_label

        return mcap_response(run.scenario, [(scene_label(v), t) for v, _, t in traj],
                             [(scene_label(e.get("vehicle", "")), e) for e in events],
                             filename=f"{run.scenario_name}-{run.id}")
    return mcap_response(run.scenario, [("vehicle", traj)], events,
                         filename=f"{run.scenario_name}-{run.id}")
