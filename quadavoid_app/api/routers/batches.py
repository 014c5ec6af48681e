"""/api/batches: parameter sweeps and random obstacle fields as background jobs.

``POST /api/batches`` checks the batch description (the format of
``quadavoid batch``, see :mod:`quadavoid_app.batch.spec`; base scenarios by
name from the scenarios folder, or inline) and answers 202 at once with the
job; ``GET /api/batches/{id}`` gives its progress and, once it has stopped,
the aggregate and one row per run. Jobs and their rows live in the server's
SQLite file, so they survive a restart (a job flying at the time is
``interrupted``, its finished rows kept; ``POST .../resume`` flies the rest).
Where jobs fly (in-process or a Dask scheduler) is server configuration,
never part of a request.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Depends, Path, Query, Request, Response, status
from pydantic import BaseModel, ConfigDict, Field

from ...batch.aggregate import rows_csv, rows_parquet
from ...batch.jobs import JobManager
from ...batch.spec import BatchFile
from ...export import PARQUET_MEDIA_TYPE
from ..errors import ERROR_RESPONSES
from ..schemas import ErrorPublic
from ..services import attachment, download_responses

__all__ = ["router", "get_jobs", "JobsDep", "BatchPublic"]

router = APIRouter(prefix="/api/batches", tags=["batches"], responses={
    **ERROR_RESPONSES,
    429: {"model": ErrorPublic, "description": "As many jobs queued or running as the server takes; "
                                               "see Retry-After"},
})

def get_jobs(request: Request) -> JobManager:
    """The app's :class:`JobManager` (``app.state.jobs``, made by ``create_app``)."""
    return request.app.state.jobs


JobsDep = Annotated[JobManager, Depends(get_jobs)]
BatchId = Annotated[str, Path(description="Batch id from POST /api/batches.", examples=["5c2e9f01a7b3"])]


class _Response(BaseModel):
    model_config = ConfigDict(extra="allow", ser_json_inf_nan="null")


class ProgressPublic(_Response):
    done: int = Field(description="Runs finished.")
    total: int = Field(description="Runs in the batch.")
    fraction: float = Field(description="done / total.")


class AggregatePublic(_Response):
    """Counts and percentiles (p0 is the least, p100 the largest) over the finished runs."""

    runs: int
    arrived: int
    collided: int
    stuck: int
    timeout: int
    failed: int = Field(description="Runs that raised; their rows carry the error.")
    success_rate: float | None = Field(None, description="arrived / runs; absent with no runs.")
    clearance: dict[str, float | None] = Field(description="Percentiles of the least Dt - R [m].")
    arrival_time: dict[str, float | None] = Field(description="Percentiles of the arrival time [s].")
    avoidable: int | None = Field(None, description="Runs whose field some escape within the "
                                                    "vehicle's limits keeps clear of every "
                                                    "obstacle (the avoidability oracle).")
    collided_avoidable: int | None = Field(None, description="Of those, the runs that collided.")


class BatchPublic(_Response):
    """A batch job."""

    id: str
    name: str
    status: Literal["queued", "running", "done", "cancelled", "failed", "interrupted"]
    created: str = Field(description="ISO 8601 UTC.")
    started: str | None = None
    finished: str | None = None
    progress: ProgressPublic
    grid_keys: list[str] = Field(description="The swept parameters (dotted paths).")
    columns: list[str] = Field(description="Keys of each row: run, scenario, the swept parameters, "
                                           "field_seed, field_index, obstacles, outcome, arrival_time, "
                                           "min_clearance, path_length, end_time, steps, gains_ok, "
                                           "solvable, avoidable, shortest_path, path_ratio, error.")
    aggregate: AggregatePublic | None = Field(None, description="Once the job has stopped.")
    error: str | None = Field(None, description="Why the job failed.")
    rows: list[dict[str, Any]] | None = Field(None, description="One per finished run, in run order, "
                                                                "once the job has stopped.")
    rows_offset: int | None = None


_EXAMPLES = {
    "grid": {"summary": "k1 x k2 over two paper scenarios", "value": {
        "name": "k1-k2", "base": ["paper-single-left", "paper-single-right"],
        "grid": {"controller.k1": [0.2, 0.3, 0.4], "controller.k2": [0.3, 0.4, 0.5]}}},
    "random fields": {"summary": "100 seeded random fields", "value": {
        "name": "fields", "base": "paper-single-left",
        "random": {"fields": 100, "seed": 7, "obstacles": [3, 6], "radius": [0.5, 2.0], "spacing": 0.5}}},
    "both": {"summary": "fields times a sweep, with an override", "value": {
        "base": "paper-single-left", "overrides": {"sim.duration": 60},
        "grid": {"k1": [0.2, 0.4]}, "random": {"fields": 10, "obstacles": 4, "radius": [1, 2]}}},
}


@router.post("", response_model=BatchPublic, response_model_exclude_none=True,
             status_code=status.HTTP_202_ACCEPTED, summary="Start a batch job")
def create_batch(body: Annotated[BatchFile, Body(openapi_examples=_EXAMPLES)], response: Response,
                 jobs: JobsDep) -> dict[str, Any]:
    """Check the description (sizes, limits, base scenarios, every swept value) and queue it;
    answers at once (429 with ``Retry-After`` when the server already has as many jobs
    queued or running as it takes). Runs are numbered base by base, then field by field, then grid point
    by grid point (first key slowest)."""
    job = jobs.submit(body)
    response.headers["Location"] = f"/api/batches/{job['id']}"
    return job


@router.get("", response_model=list[BatchPublic], response_model_exclude_none=True,
            summary="Recent batch jobs, newest first")
def list_batches(jobs: JobsDep, limit: Annotated[int, Query(ge=1, le=200, description="How many.")] = 50,
                 ) -> list[dict[str, Any]]:
    return jobs.recent(limit)


@router.get("/{batch_id}", response_model=BatchPublic, response_model_exclude_none=True,
            summary="A batch job: progress, then aggregate and rows")
def read_batch(batch_id: BatchId, jobs: JobsDep,
               rows: Annotated[bool, Query(description="Include the rows once stopped.")] = True,
               offset: Annotated[int, Query(ge=0, description="First row returned.")] = 0,
               limit: Annotated[int | None, Query(ge=1, le=100_000,
                                                  description="Most rows returned.")] = None,
               ) -> dict[str, Any]:
    return jobs.get(batch_id, rows=rows, offset=offset, limit=limit)


@router.get("/{batch_id}/rows", summary="A batch's finished rows as CSV, JSON or Parquet",
            response_model=list[dict[str, Any]],
            responses=download_responses("A JSON list of rows, CSV with a header row, or Parquet: "
                                         "the job's columns in each"))
def read_batch_rows(batch_id: BatchId, jobs: JobsDep,
                    fmt: Annotated[Literal["csv", "json", "parquet"],
                                   Query(alias="format", description="csv, json or parquet.")] = "json",
                    ) -> Any:
    """The rows finished so far (while it flies too), in run order, each with the job's
    ``columns`` (null where a value does not apply)."""
    job = jobs.get(batch_id, rows=False)
    rows = jobs.rows(batch_id)
    columns = job["columns"]
    name = f"{job['name']}-{batch_id}"
    if fmt == "csv":
        return Response(rows_csv(rows, columns), media_type="text/csv",
                        headers={"Content-Disposition": attachment(f"{name}.csv")})
    if fmt == "parquet":
        return Response(rows_parquet(rows, columns), media_type=PARQUET_MEDIA_TYPE,
                        headers={"Content-Disposition": attachment(f"{name}.parquet")})
    return [{c: r.get(c) for c in columns} for r in rows]


@router.post("/{batch_id}/cancel", response_model=BatchPublic, response_model_exclude_none=True,
             summary="Cancel a batch job")
def cancel_batch(batch_id: BatchId, jobs: JobsDep) -> dict[str, Any]:
    """Stops within a fraction of a second; the rows finished so far are kept."""
    return jobs.cancel(batch_id)


@router.post("/{batch_id}/resume", response_model=BatchPublic, response_model_exclude_none=True,
             summary="Fly the rest of an interrupted or cancelled job")
def resume_batch(batch_id: BatchId, jobs: JobsDep) -> dict[str, Any]:
    return jobs.resume(batch_id)


@router.delete("/{batch_id}", status_code=status.HTTP_204_NO_CONTENT, summary="Forget a batch job")
def delete_batch(batch_id: BatchId, jobs: JobsDep) -> Response:
    """Cancels it if it flies, then drops it and its rows."""
    jobs.delete(batch_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
