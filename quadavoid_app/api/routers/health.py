"""GET /api/health: is the server up, what does it fly, what are the limits."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from ... import __version__
from ...core import LIMITS
from ..deps import SessionDep, SettingsDep, StoreDep
from ..errors import ERROR_RESPONSES
from ..schemas import HealthPublic

router = APIRouter(prefix="/api/health", tags=["health"], responses=ERROR_RESPONSES)


@router.get("", response_model=HealthPublic, summary="Server status and limits")
def read_health(session: SessionDep, store: StoreDep, settings: SettingsDep) -> dict[str, Any]:
    lim = settings.limits
    return {
        "status": "ok",
        "version": __version__,
        "session_scenario": session.scenario.name,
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
