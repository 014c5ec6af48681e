"""The FastAPI app: :func:`create_app` wires the live session, the run store and the routers."""

from __future__ import annotations

import logging
import os
from dataclasses import replace
from pathlib import Path

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline

from .. import __version__
from ..batch.jobs import DEFAULT_MAX_QUEUED, JobManager
from ..paths import static_dir as default_static_dir
from ..security import AccessPolicy
from ..session.calls import SessionCalls
from ..store import RunStore
from .errors import install_error_handlers
from .middleware import BodyGuard, SiteGuard
from .routers import batches, health, meshes, pages, runs, scenarios
from .routers import session as session_routes
from .services import ApiLimits, ApiSettings, HeadlessRunner

__all__ = ["create_app", "default_static_dir"]

log = logging.getLogger("quadavoid.api")

DESCRIPTION = """
JSON API of quadavoid: Thanh, Phi and Hong's (IJARS 2018) collision-avoidance
controller on 6-DOF quadcopter dynamics.

- **scenarios**: the files of the scenarios folder; PUT validates and saves atomically.
- **runs**: headless runs (not the live session). `POST /api/runs` with `{"name": ...}`
  or `{"scenario": {...}}` returns the run result (outcome, times, clearance, events) plus
  an `id`; the run is stored.
- **session**: the live session the 3D viewer shows; edits appear there at its next frame.
- **trajectories** (`/api/runs/{id}/trajectory`, `/api/session/trajectory`) and a batch's
  rows (`/api/batches/{id}/rows`): `?format=csv` is a header row and one row per sample;
  `?format=parquet` the same columns as a Parquet file; `?format=json` is
  `{"columns": [...], "units": [...], "rows": [[...], ...], "obstacles": ["O1", ...],
  "distances": [[Dt to each obstacle], ...], "samples": n, "rate": Hz}`, its columns
  those of the CSV. Columns: t, x, y, z, vx, vy, vz, roll, pitch, yaw, speed, yaw_rate,
  mode, obstacle, alpha, beta, e, clearance and more, then `dist_<id>` per obstacle;
  angles in degrees; undefined values are null (JSON, Parquet) or empty (CSV). `?rate=`
  picks the sampling rate (default 50 Hz).

Every parameter has a physical range (docs/limits.md): a value outside it is a 422 naming
the field and its range, wherever it comes from.

Errors are JSON with a readable `detail`: 404 unknown name or id, 422 invalid
input (the detail names the field; malformed JSON too), 409 a live edit that would put
an obstacle onto the vehicle where it flies now, 413 body over the limit
(see `/api/health`), 408 a body that did not arrive in time, 415 a body not sent
as `Content-Type: application/json` (a mesh file: `application/octet-stream`), 429 too
many batch jobs waiting (see `Retry-After`). The server answers only to its own host names (400 otherwise),
refuses changes from pages of other origins (403) and, started with a token,
wants `Authorization: Bearer <token>` (401 otherwise).
"""


def create_app(
    session: SessionCalls,
    *,
    scenario_dir: str | os.PathLike[str],
    store: RunStore,
    viewer_url: str | None = None,
    max_body: int | None = None,
    limits: ApiLimits | None = None,
    static_dir: str | os.PathLike[str] | None = None,
    scheduler: str | None = None,
    jobs: JobManager | None = None,
    policy: AccessPolicy | None = None,
    max_queued_jobs: int = DEFAULT_MAX_QUEUED,
    batch_process: bool = False,
) -> FastAPI:
    """The API and landing page on the live ``session``.

    Args:
        session: The live session (shared with the viewer).
        scenario_dir: The scenarios folder; the only place files are written.
        store: Where headless runs are kept.
        viewer_url: The viewer's address, linked from the page and /api/health.
        max_body: Largest request body in [bytes] (overrides ``limits.max_body``).
        limits: Bounds on requests (defaults: :class:`ApiLimits`).
        static_dir: The landing page's files (default :func:`default_static_dir`).
        scheduler: Dask scheduler address for batch jobs (server configuration,
            never from a request); None runs them in-process.
        jobs: The batch job manager; by default one on the run store's SQLite
            file, made now so that jobs a restart interrupted are marked at once.
        policy: Who may ask (host names, origin, token); default loopback names
            and no token, see :mod:`quadavoid_app.security`.
        max_queued_jobs: Batch jobs queued or flying at once (429 beyond).
        batch_process: Fly the batch jobs in a process of their own (``quadavoid serve``),
            not in threads of this one (see :mod:`quadavoid_app.batch.process`).
    """
    limits = limits or ApiLimits()
    if max_body is not None:
        limits = replace(limits, max_body=int(max_body))
    settings = ApiSettings(
        scenario_dir=Path(scenario_dir), viewer_url=viewer_url, limits=limits,
        session_max_obstacles=session.max_obstacles,
    )
    # Swagger UI and ReDoc from fastapi-offline's package files, not a CDN: /docs works offline
    app = FastAPIOffline(
        redoc_url=None,  # our own /redoc (pages.py): the same files, and nothing from elsewhere
        favicon_url="/favicon.ico",
        title="quadavoid",
        version=__version__,
        description=DESCRIPTION,
        openapi_tags=[
            {"name": "health", "description": "Status and limits."},
            {"name": "scenarios", "description": "Scenario files."},
            {"name": "meshes", "description": "Mesh files for mesh obstacles."},
            {"name": "runs", "description": "Headless runs and their trajectories."},
            {"name": "session", "description": "The live session shown in the viewer."},
            {"name": "batches", "description": "Many runs or a parameter sweep as a background job."},
        ],
    )
    app.state.session = session
    app.state.store = store
    app.state.runner = HeadlessRunner(store, limits)
    app.state.settings = settings
    app.state.static_dir = Path(static_dir) if static_dir is not None else default_static_dir()
    app.state.scheduler = scheduler
    app.state.jobs = jobs or JobManager(store.path, scenario_dir=settings.scenario_dir,
                                        scheduler=scheduler, max_queued=max_queued_jobs,
                                        process=batch_process)

    install_error_handlers(app)
    app.add_middleware(BodyGuard, max_body=limits.max_body, body_timeout=limits.body_timeout,
                       binary_prefixes=("/api/meshes/",))
    app.add_middleware(SiteGuard, policy=policy or AccessPolicy())  # outermost: first to look
    for module in (health, scenarios, meshes, runs, session_routes, batches, pages):
        app.include_router(module.router)
    if app.state.static_dir.is_dir():
        app.mount("/static", StaticFiles(directory=app.state.static_dir), name="static")
    return app
