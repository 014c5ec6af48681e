"""Dependencies of the routes, as ``Annotated`` aliases (FastAPI template style).

Everything lives on ``app.state``, put there by :func:`~.app.create_app`:
the live session, the run store, the headless runner and the settings.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request

from ..session.calls import SessionCalls
from ..store import RunStore
from .services import ApiLimits, ApiSettings, HeadlessRunner

__all__ = ["SessionDep", "StoreDep", "RunnerDep", "SettingsDep", "LimitsDep", "ScenarioDirDep"]


def get_session(request: Request) -> SessionCalls:
    return request.app.state.session


def get_store(request: Request) -> RunStore:
    return request.app.state.store


def get_runner(request: Request) -> HeadlessRunner:
    return request.app.state.runner


def get_settings(request: Request) -> ApiSettings:
    return request.app.state.settings


def get_limits(request: Request) -> ApiLimits:
    return request.app.state.settings.limits


def get_scenario_dir(request: Request) -> Path:
    return request.app.state.settings.scenario_dir


SessionDep = Annotated[SessionCalls, Depends(get_session)]
StoreDep = Annotated[RunStore, Depends(get_store)]
RunnerDep = Annotated[HeadlessRunner, Depends(get_runner)]
SettingsDep = Annotated[ApiSettings, Depends(get_settings)]
LimitsDep = Annotated[ApiLimits, Depends(get_limits)]
ScenarioDirDep = Annotated[Path, Depends(get_scenario_dir)]
