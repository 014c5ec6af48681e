"""GET /api/health: is the server up, what does it fly, what are the limits."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Request

from ... import __version__
from ...core import LIMITS
from ...errors import NotReady
from ..deps import SessionDep, SettingsDep, StoreDep
from ..errors import ERROR_RESPONSES
from ..schemas import HealthPublic

router = APIRouter(prefix="/api/health", tags=["health"], responses=ERROR_RESPONSES)


def _processes(request: Request) -> dict[str, Any] | None:
    """The supervisor's view of both processes (``quadavoid serve`` only)."""
    path = getattr(request.app.state, "server_status_file", None)
    if path is None:
        return None
    try:
        return json.loads(path.read_text())  # type: ignore[no-any-return]
    except (OSError, ValueError):
        return None


def _workers(request: Request) -> dict[str, Any] | None:
    warm = getattr(request.app.state, "warm", None)
    if warm is None:
        return None
    jobs = request.app.state.jobs.process_pid
    return {"ready": warm.is_set(),
            "pids": request.app.state.runner.pool.pids() + ([jobs] if jobs is not None else []),
            "interrupted_jobs": list(request.app.state.jobs.interrupted_at_start)}


@router.get("", response_model=HealthPublic, summary="Server status and limits")
def read_health(request: Request, session: SessionDep, store: StoreDep,
                settings: SettingsDep) -> dict[str, Any]:
    lim = settings.limits
    try:
        scenario: str | None = session.scenario.name
    except NotReady:  # the live process is starting again: the API still answers
        scenario = None
    return {
        "status": "ok" if scenario is not None else "degraded",
        "version": __version__,
        "session_scenario": scenario,
        "processes": _processes(request),
        "workers": _workers(request),
        "runs_stored": len(store),
        "viewer_url": settings.viewer_url,
        "limits": {
            "max_body_bytes": lim.max_body,
            "max_obstacles": LIMITS.max_obstacles,
            "max_session_obstacles": settings.session_max_obstacles,
            "max_duration": LIMITS.max_duration,
            "max_steps": lim.max_steps,
            "max_samples": lim.max_samples,
            "max_values": lim.max_values,
            "max_rate": LIMITS.max_log_rate,
        },
    }
