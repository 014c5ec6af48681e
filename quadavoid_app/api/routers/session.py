"""/api/session: the live session, the second adapter beside the viewer.

Every command is one of the session's calls
(:class:`~quadavoid_app.session.calls.SessionCalls`); the session publishes
the new state to its subscribers (the viewer) before the answer leaves, so an
edit made here is drawn at the viewer's next frame,
and a drag in the viewer shows in the next GET here.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Path, Query, Response, status

from ...core import Scenario, check_name
from ...errors import InvalidInput, NotFound, NotReady
from ...export import every_nth_flight
from ...scenario_io import ScenarioFile, scenario_to_dict
from ...session.calls import SessionCalls
from ..deps import LimitsDep, RunnerDep, ScenarioDirDep, SessionDep, StoreDep
from ..errors import CONFLICT_RESPONSE, ERROR_RESPONSES
from ..schemas import (
    ControllerUpdate,
    GhostUpdate,
    ObstacleCreate,
    ObstaclePublic,
    ObstacleUpdate,
    SessionLoad,
    SessionPublic,
    SessionReplay,
    SessionStep,
    SessionTrajectoryPublic,
    TargetUpdate,
    TimeScaleUpdate,
    VehicleCreate,
    VehicleSelect,
    VehicleUpdate,
)
from ..services import (
    ApiLimits,
    download_responses,
    mcap_response,
    scenario_from_request,
    trajectory_response,
)

router = APIRouter(prefix="/api/session", tags=["session"], responses=ERROR_RESPONSES)

ObstacleId = Annotated[str, Path(description="Obstacle id.", examples=["O1"])]
VehicleId = Annotated[str, Path(description="Vehicle id in the scene.", examples=["V02"])]
_STATE: dict[str, Any] = {"response_model": SessionPublic}


def _answer(state: SessionPublic) -> Response:
    """The state's JSON form (:meth:`SessionPublic.to_json`), which ``response_model`` describes."""
    return Response(state.to_json(), media_type="application/json")


def _check_live(sc: Scenario, limits: ApiLimits, prefix: str) -> None:
    p = f"{prefix}." if prefix else ""
    if 1.0 / sc.sim.dt > limits.max_session_step_rate:
        raise InvalidInput(f"{p}sim.dt", f"must be at least {1.0 / limits.max_session_step_rate:g} s "
                                         "in the live session")
    if sc.sim.log_rate > limits.max_session_log_rate:
        raise InvalidInput(f"{p}sim.log_rate", f"must be at most {limits.max_session_log_rate:g} Hz "
                                               "in the live session")


WARMING_RETRY_S = 5
"""Retry-After of a session call refused while the kernel loads [s]."""
WARMING_WAIT_S = 2.0
"""How long a call that flies waits for the kernel before it is refused [s]: loading it from the
cache takes a second or two, compiling it a minute or more."""


def _check_warm(session: SessionCalls) -> None:
    """Refuse, with 503 and Retry-After, a call that would fly before the live process has its
    compiled kernel: it waited for it, 42.6 s with a cold cache (minutes on a loaded machine)."""
    if not session.wait_warm(WARMING_WAIT_S):
        raise NotReady("the live session is still loading its compiled kernel (the first start after "
                       "an install compiles it: a minute or more); try again shortly",
                       retry_after=WARMING_RETRY_S)


@router.get("", summary="Live state: t, mode, pose, guidance, obstacles, events", **_STATE)
def read_state(session: SessionDep) -> Response:
    return _answer(session.state())


@router.get("/scenario", response_model=ScenarioFile, response_model_exclude_none=True,
            summary="The current scenario, live edits included")
def read_scenario(session: SessionDep) -> dict[str, Any]:
    """The scene as it is now, in file form: PUT it to /api/scenarios/{name} to keep it."""
    return scenario_to_dict(session.scenario)


@router.post("/load", summary="Load a scenario (paused unless play is true)", **_STATE)
def load(body: SessionLoad, session: SessionDep, scenario_dir: ScenarioDirDep,
         limits: LimitsDep) -> Response:
    req = scenario_from_request(body.name, body.scenario, None, scenario_dir)
    prefix = "scenario" if body.scenario is not None else ""
    _check_live(req.scenario, limits, prefix)
    try:
        state = session.load(req.scenario)
    except InvalidInput as exc:
        raise InvalidInput(f"{prefix}.{exc.field}" if prefix else exc.field, exc.message) from None
    if body.play:
        state = session.play()
    return _answer(state)


@router.post("/replay", summary="Replay a stored run, read-only (the viewer's timeline scrubs it)", **_STATE)
def replay(body: SessionReplay, session: SessionDep, store: StoreDep, limits: LimitsDep) -> Response:
    """The run is flown again in the live session to its end at once (runs are deterministic),
    and shown from its start; Play moves through it, edits are refused until a scenario is loaded."""
    from ...scenario_io import scenario_from_dict

    run = store.get(body.run)
    sc = scenario_from_dict(run.scenario)
    _check_live(sc, limits, "")
    _check_warm(session)
    state = session.replay(sc, run.id)
    if body.play:
        state = session.play()
    return _answer(state)


@router.post("/play", summary="Play in real time", **_STATE)
def play(session: SessionDep) -> Response:
    return _answer(session.play())


@router.post("/pause", summary="Pause", **_STATE)
def pause(session: SessionDep) -> Response:
    return _answer(session.pause())


@router.post("/reset", summary="Restart the current scenario (edits kept) from its start, paused", **_STATE)
def reset(session: SessionDep) -> Response:
    return _answer(session.reset())


@router.post("/step", summary="Advance by control periods (pauses first)", **_STATE)
def step(session: SessionDep, limits: LimitsDep,
         body: Annotated[SessionStep | None, Body(openapi_examples={
             "one period": {"value": {"periods": 1}}, "one second": {"value": {"periods": 100}}})] = None,
         ) -> Response:
    periods = body.periods if body is not None else 1
    if periods * session.scenario.sim.control_every > limits.max_steps:
        raise InvalidInput("periods", f"would take more than {limits.max_steps} physics steps")
    _check_warm(session)
    return _answer(session.step(periods))


@router.put("/ghost", summary="Fly a ghost: a second vehicle with another law (null: none)", **_STATE)
def set_ghost(body: GhostUpdate, session: SessionDep) -> Response:
    """Both vehicles start afresh from the start (paused) and fly the same scene at the same time,
    each its own law (the vehicle's is controller.law); every edit reaches both."""
    _check_warm(session)
    try:
        return _answer(session.set_ghost(body.law))
    except InvalidInput as exc:
        raise InvalidInput(exc.field.removeprefix("ghost."), exc.message) from None


@router.put("/time-scale", summary="Simulated seconds per wall-clock second", **_STATE)
def set_time_scale(body: TimeScaleUpdate, session: SessionDep) -> Response:
    return _answer(session.set_time_scale(body.time_scale))


@router.patch("/controller", summary="Change controller parameters mid-flight", **_STATE)
def set_controller(body: ControllerUpdate, session: SessionDep) -> Response:
    """Fields as in a scenario file (degrees); the guidance uses them from its next update."""
    changes = body.changes()
    if not changes:
        return _answer(session.state())
    try:
        return _answer(session.set_controller(**changes))
    except InvalidInput as exc:
        raise InvalidInput(ControllerUpdate.field_name(exc.field.removeprefix("controller.")),
                           exc.message) from None


@router.post("/obstacles", response_model=ObstaclePublic, status_code=status.HTTP_201_CREATED,
             summary="Add an obstacle", responses=CONFLICT_RESPONSE)
def add_obstacle(body: ObstacleCreate, session: SessionDep) -> dict[str, Any]:
    if body.id is not None:
        check_name(body.id, "id")
    ob = session.add_obstacle(body.position, body.radius, body.id)
    return {"id": ob.id, "position": list(ob.position), "radius": ob.radius}


@router.put("/obstacles/{obstacle_id}", summary="Move and/or resize an obstacle",
            responses=CONFLICT_RESPONSE, **_STATE)
def update_obstacle(obstacle_id: ObstacleId, body: ObstacleUpdate, session: SessionDep) -> Response:
    """A moving obstacle is dropped where it is now and moves on from there. An obstacle
    moved or grown onto the vehicle (or the ghost) where it flies now is refused (409)."""
    return _answer(session.set_obstacle(obstacle_id, position=body.position, radius=body.radius))


@router.delete("/obstacles/{obstacle_id}", summary="Remove an obstacle", **_STATE)
def remove_obstacle(obstacle_id: ObstacleId, session: SessionDep) -> Response:
    return _answer(session.remove_obstacle(obstacle_id))


@router.put("/target", summary="Move the target (of a vehicle of the scene: by default the "
            "selected one's)", **_STATE)
def set_target(body: TargetUpdate, session: SessionDep) -> Response:
    return _answer(session.set_target(body.position, vehicle=body.vehicle))


@router.put("/selected", summary="Select the vehicle whose guidance the state reads out", **_STATE)
def select_vehicle(body: VehicleSelect, session: SessionDep) -> Response:
    """In a scene of several vehicles: the pose, focus, cones (``obstacles``, ``neighbours``) and
    events of the state are then this vehicle's."""
    return _answer(session.select_vehicle(body.vehicle))


@router.post("/vehicles", status_code=status.HTTP_201_CREATED, responses=CONFLICT_RESPONSE,
             summary="Add a vehicle (the flight starts afresh with it, paused)", **_STATE)
def add_vehicle(body: VehicleCreate, session: SessionDep) -> Response:
    """A scene of one vehicle becomes a scene of two (the first one's id is ``V1``). The new
    vehicle is selected; its id is the state's ``vehicle``."""
    if body.id is not None:
        check_name(body.id, "id")
    state = session.add_vehicle(body.start, body.target, body.id)
    return Response(state.to_json(), media_type="application/json", status_code=status.HTTP_201_CREATED)


@router.put("/vehicles/{vehicle_id}", summary="Move a vehicle's start and/or target",
            responses=CONFLICT_RESPONSE, **_STATE)
def update_vehicle(vehicle_id: VehicleId, body: VehicleUpdate, session: SessionDep) -> Response:
    """A start moved starts the flight afresh (paused); a target moved is flown to from where
    the vehicle is."""
    return _answer(session.set_vehicle(vehicle_id, start=body.start, target=body.target))


@router.delete("/vehicles/{vehicle_id}", summary="Remove a vehicle (the flight starts afresh "
               "without it, paused)", **_STATE)
def remove_vehicle(vehicle_id: VehicleId, session: SessionDep) -> Response:
    return _answer(session.remove_vehicle(vehicle_id))


@router.get("/trajectory", summary="The flown trajectory since the last load or reset, the "
            "ghost's too", response_model=SessionTrajectoryPublic,
            responses=download_responses("JSON (SessionTrajectoryPublic), CSV with a header row, "
                                         "or Parquet: the same columns in each, each row "
                                         "labelled by vehicle and law"))
def read_trajectory(
    session: SessionDep, runner: RunnerDep,
    fmt: Annotated[Literal["csv", "json", "parquet"],
                   Query(alias="format", description="csv, json or parquet (the same columns).")] = "json",
    rate: Annotated[float | None, Query(gt=0, le=1000, description="Sampling rate [Hz], at most the "
                                        "logged rate; default the logged rate.")] = None,
    vehicle: Annotated[str | None, Query(description="In a scene of several vehicles, only this "
                                         "vehicle's rows; default every vehicle's.")] = None,
) -> Response:
    flights, sc = session.flights_with_scenario()
    if vehicle is not None:
        if not sc.vehicles or all(label != vehicle for label, _, _ in flights):
            raise NotFound("vehicle", vehicle)
        flights = [f for f in flights if f[0] == vehicle]
    logged = 1.0 / (sc.sim.log_every * sc.sim.dt)
    every = 1
    if rate is not None:
        if rate > logged * (1 + 1e-9):
            raise InvalidInput("rate", f"must not exceed the logged rate of {logged:g} Hz")
        every = max(1, round(min(logged / rate, 1e9)))  # a tiny rate gives one sample
    flights = [every_nth_flight(f, every) for f in flights]
    runner.check_size(sum(len(traj) for _, _, traj in flights), len(flights[0][2].obstacle_ids))
    return trajectory_response(runner, flights, fmt, logged / every, filename=f"{sc.name}-live",
                               extra={"scenario": sc.name})


@router.get("/export", summary="The flown trajectory since the last load or reset as an MCAP "
            "file for Foxglove, the ghost's too", response_class=Response,
            responses={200: {"content": {"application/octet-stream": {
                "schema": {"type": "string", "format": "binary"}}},
                "description": "The flight in Foxglove's schemas (the ghost as a second "
                               "vehicle, ``ghost``)"}})
def export_session(
    session: SessionDep, runner: RunnerDep,
    fmt: Annotated[Literal["mcap"], Query(alias="format", description="mcap.")] = "mcap",
) -> Response:
    flights, sc = session.flights_with_scenario()
    runner.check_size(sum(len(traj) for _, _, traj in flights), len(flights[0][2].obstacle_ids))
    if sc.vehicles:  # a scene's vehicles, each under its own frame and topics
        from ...mcap_export import scene_label

        events = [(scene_label(label), e) for label, evs in session.vehicle_events() for e in evs]
        return mcap_response(sc, [(scene_label(label), traj) for label, _, traj in flights], events,
                             filename=f"{sc.name}-live")
    return mcap_response(sc, [(label, traj) for label, _, traj in flights], session.state().events,
                         filename=f"{sc.name}-live")
