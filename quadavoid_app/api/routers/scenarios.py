"""/api/scenarios: the files of the scenarios folder.

Names are plain file names (``check_name``); a file is written only as
``<folder>/<name>.json``, atomically, after the whole scenario validated.
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Path, Response, status

from ...core import check_name, gain_bounds
from ...errors import InvalidInput, NotFound
from ...scenario_io import (
    ScenarioFile,
    delete_scenario,
    dump_file_model,
    list_scenarios,
    model_to_scenario,
    parse_file_model,
    save_scenario,
    scenario_path,
)
from ..deps import LimitsDep, ScenarioDirDep
from ..errors import ERROR_RESPONSES
from ..schemas import ScenarioSummaryPublic
from ..services import count_scenarios, read_scenario

router = APIRouter(prefix="/api/scenarios", tags=["scenarios"], responses=ERROR_RESPONSES)

NameParam = Annotated[str, Path(description="Plain file name: letters, digits, '-', '_', '.'; "
                                            "no separators or '..'.", examples=["paper-single-left"])]


@router.get("", response_model=list[ScenarioSummaryPublic], response_model_exclude_none=True,
            summary="List the shipped scenarios and the user's")
def list_all(scenario_dir: ScenarioDirDep) -> list[dict[str, Any]]:
    """Name, title, obstacle count and source of every scenario, by name; a broken file is
    listed with its ``error``. A user's file named like a shipped scenario takes its place."""
    return list_scenarios(scenario_dir)


@router.get("/{name}", response_model=ScenarioFile, response_model_exclude_none=True,
            summary="One scenario, every default filled in")
def read_one(name: NameParam, scenario_dir: ScenarioDirDep) -> dict[str, Any]:
    parsed = parse_file_model(read_scenario(name, scenario_dir))
    model_to_scenario(parsed, scenario_dir)
    if parsed.name != name:
        raise InvalidInput("name", f"is {parsed.name!r} in the file but the file is {name}.json")
    return dump_file_model(parsed)


@router.put("/{name}", response_model=ScenarioFile, response_model_exclude_none=True,
            summary="Create or replace a scenario",
            responses={201: {"description": "Created", "model": ScenarioFile}})
def put_one(name: NameParam, body: ScenarioFile, response: Response, scenario_dir: ScenarioDirDep,
            limits: LimitsDep) -> dict[str, Any]:
    """Validate the whole scenario, then write ``<name>.json`` into the user's scenarios folder
    atomically (a shipped scenario of that name stays, shadowed): a rejected or failed
    write leaves the old file whole. The body's ``name`` must be the path's. Gains that
    break the bounds of eqs. 30-32 are saved, with the broken bounds listed as JSON in
    the ``X-Quadavoid-Warnings`` header."""
    check_name(name)
    if body.name != name:
        raise InvalidInput("name", f"is {body.name!r} but the path says {name!r}")
    sc = model_to_scenario(body, scenario_dir)
    existed = scenario_path(name, scenario_dir).is_file()
    if not existed and count_scenarios(scenario_dir) >= limits.max_scenarios:
        raise InvalidInput("name", f"the scenarios folder holds at most {limits.max_scenarios} files")
    save_scenario(sc, scenario_dir)
    response.status_code = status.HTTP_200_OK if existed else status.HTTP_201_CREATED
    warnings = gain_bounds(sc.controller, sc.vehicle).warnings
    if warnings:  # saved all the same: the bounds of eqs. 30-32 are advice (docs/method.md, departure 12)
        response.headers["X-Quadavoid-Warnings"] = json.dumps(list(warnings))
    return dump_file_model(parse_file_model(read_scenario(name, scenario_dir)))


@router.delete("/{name}", status_code=status.HTTP_204_NO_CONTENT, summary="Delete a scenario")
def delete_one(name: NameParam, scenario_dir: ScenarioDirDep) -> Response:
    """Delete the user's file; a shipped scenario is read-only (422)."""
    check_name(name)
    try:
        delete_scenario(name, scenario_dir)
    except FileNotFoundError:  # removed by someone else meanwhile
        raise NotFound("scenario", name) from None
    return Response(status_code=status.HTTP_204_NO_CONTENT)
