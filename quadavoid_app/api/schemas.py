"""Request and response bodies of the HTTP API, with OpenAPI examples.

Named as in the FastAPI template: ``XCreate`` / ``XUpdate`` for what a
client sends, ``XPublic`` for what it gets back. The scenario body is the
scenario file's own model, :class:`~quadavoid_app.scenario_io.ScenarioFile`,
so a file and a request are checked by the same rules. Bodies a client
sends forbid unknown fields and non-finite numbers; responses allow extra
fields (more fields may be added).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, StrictBool, model_validator

from ..scenario_io import Num, ScenarioFile
from ..session.schema import (
    ControllerUpdate,
    EventPublic,
    GhostPublic,
    GhostUpdate,
    ObstacleBase,
    ObstacleCreate,
    ObstaclePublic,
    ObstacleStatePublic,
    ObstacleUpdate,
    SessionPublic,
    TargetUpdate,
    Vec3,
    VehicleCreate,
    VehiclePublic,
    VehicleSelect,
    VehicleUpdate,
)

__all__ = [
    "Vec3", "ErrorPublic", "FieldErrorPublic",
    "LimitsPublic", "HealthPublic",
    "ScenarioSummaryPublic", "ScenarioFile",
    "EventPublic", "RunBase", "RunCreate", "RunPublic", "RunSummaryPublic",
    "TrajectoryPublic",
    "GhostTrajectoryPublic",
    "SessionTrajectoryPublic",
    "ObstacleStatePublic", "SessionPublic", "SessionLoad", "SessionStep", "TimeScaleUpdate",
    "ControllerUpdate", "ObstacleBase", "ObstacleCreate", "ObstacleUpdate", "ObstaclePublic",
    "TargetUpdate", "GhostPublic", "GhostUpdate",
    "VehiclePublic", "VehicleCreate", "VehicleUpdate", "VehicleSelect",
]

def _number(v: Any) -> Any:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"must be a whole number (got {str(v)[:40]!r})")
    return v


Whole = Annotated[int, BeforeValidator(_number)]
"""A whole number: an int, or a float with nothing after the point (JSON Schema's integer
takes 869.0 as well as 869), never a bool or a string."""

_EXAMPLE_SCENARIO: dict[str, Any] = {
    "name": "my-scene",
    "title": "One obstacle off the straight line",
    "start": {"position": [1, 1, 10], "speed": 2.0},
    "target": {"position": [11, 23, 10]},
    "obstacles": [{"id": "O1", "position": [8, 15, 10], "radius": 2.0}],
    "controller": {"k1": 0.3, "k2": 0.4},
}


class _Request(BaseModel):
    """What a client sends: unknown fields and NaN/inf are errors."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class _Response(BaseModel):
    """What a client gets: later versions may add fields."""

    model_config = ConfigDict(extra="allow", ser_json_inf_nan="null")


# --- errors -----------------------------------------------------------------------


class FieldErrorPublic(_Response):
    field: str = Field(description="Dotted path, e.g. body.scenario.obstacles[0].radius.")
    message: str


class ErrorPublic(_Response):
    """Every error answer: a readable ``detail`` naming the field where there is one."""

    detail: str = Field(examples=["obstacles[0].radius: must be within [0.1, 3] m"])
    field: str | None = Field(None, description="The field at fault (domain checks).")
    errors: list[FieldErrorPublic] | None = Field(None, description="Each schema error (request checks).")


# --- health -----------------------------------------------------------------------


class LimitsPublic(_Response):
    """The bounds every request is held to."""

    max_body_bytes: int = Field(description="Largest request body [bytes]; more gets 413.")
    max_obstacles: int = Field(description="Most obstacles in a scenario.")
    max_session_obstacles: int = Field(description="Most obstacles in the live session.")
    max_duration: float = Field(description="Longest simulated duration [s].")
    max_steps: int = Field(description="Most physics steps (duration / dt) in one run or step request.")
    max_samples: int = Field(description="Most trajectory samples in one run or export.")
    max_values: int = Field(description="Most numbers, samples x (columns + obstacles), in one run "
                                        "or export.")
    max_rate: float = Field(description="Highest trajectory sampling rate [Hz].")


class ProcessPublic(_Response):
    """One of the server's two processes, as its supervisor sees it."""

    pid: int | None = Field(None, description="Its process id now.")
    restarts: int = Field(0, description="Times it ended without being asked and was started again.")
    last_exit: str | None = Field(None, description="How it last ended, e.g. `killed by SIGKILL`.")
    last_restart: str | None = Field(None, description="When it was last started again (ISO 8601, UTC).")


class ProcessesPublic(_Response):
    live: ProcessPublic = Field(description="The live process: the session, the 3D viewer.")
    api: ProcessPublic = Field(description="The API's process: this API, the batch jobs, the workers.")


class WorkersPublic(_Response):
    ready: bool = Field(description="The workers of headless runs are up and the kernel is loaded in "
                                    "them and for batch jobs (from the server's start, not the first "
                                    "request).")
    pids: list[int] = Field(default_factory=list, description="Process ids of the workers.")
    interrupted_jobs: list[str] = Field(
        default_factory=list, description="Batch jobs this process found queued or running when it "
                                          "started (the previous one ended): marked `interrupted`, "
                                          "resumable.")


class HealthPublic(_Response):
    status: Literal["ok", "degraded"] = Field(
        "ok", description="`degraded`: the live process is starting again; session calls answer 503.")
    version: str
    session_scenario: str | None = Field(
        description="Scenario flying in the live session (null while the live process starts again).")
    runs_stored: int
    viewer_url: str | None = Field(None, description="The live 3D viewer, when it runs.")
    limits: LimitsPublic
    processes: ProcessesPublic | None = Field(
        None, description="The two processes of `quadavoid serve` (null for an app served otherwise).")
    workers: WorkersPublic | None = None


# --- scenarios --------------------------------------------------------------------


class ScenarioSummaryPublic(_Response):
    """One scenario: a file of the user's scenarios folder or one shipped with quadavoid."""

    name: str = Field(examples=["paper-single-left"])
    title: str = ""
    obstacles: int = Field(0, description="Number of obstacles.")
    source: Literal["user", "shipped"] = Field(
        description="`user`: a file of the scenarios folder (PUT and DELETE act on these); "
                    "`shipped`: read-only, installed with quadavoid.")
    shadows: Literal["shipped"] | None = Field(
        None, description="`shipped` when this user file takes the place of a shipped scenario "
                          "of the same name (deleting it brings the shipped one back).")
    error: str | None = Field(None, description="Why the file does not load, for a broken file.")


# --- runs -------------------------------------------------------------------------


class RunBase(_Response):
    """The result of a run: outcome, times, clearance, events."""

    scenario: str
    outcome: Literal["arrived", "collided", "stuck", "timeout"]
    arrival_time: float | None = Field(description="[s], null unless it arrived.")
    min_clearance: float | None = Field(description="Least Dt - R over the run and all obstacles [m].")
    path_length: float = Field(description="[m]")
    end_time: float | None = Field(None, description="Simulated time at the end [s].")
    events: list[EventPublic]
    warnings: list[str] = Field(default_factory=list, description="Broken gain bounds (eqs. 30-32).")
    gains_ok: bool | None = None


class RunCreate(_Request):
    """A headless run: a scenario from the folder by ``name``, or one given inline."""

    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False,
        json_schema_extra={"examples": [
            {"name": "paper-single-left"},
            {"name": "paper-single-left", "overrides": {"k1": 0.5, "sim.duration": 30}},
            {"scenario": _EXAMPLE_SCENARIO},
        ]},
    )

    name: str | None = Field(None, description="A scenario of the scenarios folder.",
                             examples=["paper-single-left"])
    scenario: ScenarioFile | None = Field(None, description="A whole scenario, as in a file.")
    overrides: dict[str, Any] | None = Field(
        None, max_length=64,
        description="Dotted fields to set before the run, like the CLI's --set: "
                    "`{\"k1\": 0.5}` (a bare name is a controller field), "
                    "`{\"sim.duration\": 30}`, `{\"obstacles.0.radius\": 1.5}`.",
    )

    @model_validator(mode="after")
    def _one_source(self) -> RunCreate:
        if (self.name is None) == (self.scenario is None):
            raise ValueError("give exactly one of 'name' or 'scenario'")
        return self


class RunPublic(RunBase):
    """A stored run: the run result plus its id."""

    id: str = Field(description="Run id, for /api/runs/{id}/...", examples=["3f9a0c1b2d4e"])
    created: str = Field(description="When it ran, ISO 8601 UTC.")
    trajectory_url: str = Field(description="Where its trajectory downloads.")


class RunSummaryPublic(_Response):
    id: str
    created: str
    scenario: str
    outcome: str
    arrival_time: float | None = None
    min_clearance: float | None = None


class TrajectoryPublic(_Response):
    """A trajectory export (``format=json``); ``format=csv`` gives the same columns as CSV
    with a header row, then one ``dist_<id>`` column per obstacle."""

    columns: list[str] = Field(description="Columns: t, x, y, z, vx, vy, vz, roll, pitch, yaw, "
                                           "speed, yaw_rate, mode, obstacle, alpha, beta, e, "
                                           "clearance, and more.")
    units: list[str] = Field(description="Unit of each column (angles in degrees).")
    rows: list[list[float | str | None]] = Field(description="One list per sample, in column order; "
                                                             "null where a value is undefined.")
    obstacles: list[str] = Field(description="Obstacle ids, in the order of each row of distances.")
    distances: list[list[float | None]] = Field(description="Dt to each obstacle per sample [m].")
    samples: int
    rate: float = Field(description="Sampling rate [Hz].")
    obstacle_positions: list[list[list[float | None]]] | None = Field(
        None, description="When any obstacle moves: per sample, per obstacle, its centre "
                          "[x, y, z] [m] (null where it was not in the scene).")


class GhostTrajectoryPublic(_Response):
    """The ghost's trajectory in the live session's export: the columns of the vehicle's."""

    law: str = Field(description="The law the ghost flies.")
    laws: list[str] = Field(description="The law each row was flown under.")
    columns: list[str]
    units: list[str]
    rows: list[list[float | str | None]]
    obstacles: list[str]
    distances: list[list[float | None]]
    samples: int
    obstacle_positions: list[list[list[float | None]]] | None = None


class SessionTrajectoryPublic(TrajectoryPublic):
    """The live session's export (``format=json``): the vehicle's trajectory, its law, and the
    ghost's when one flies. ``format=csv`` gives the vehicle's rows, then the ghost's, each
    ending with its ``vehicle`` (vehicle or ghost) and the ``law`` it was flown under."""

    law: str = Field(description="The law the vehicle flies.")
    laws: list[str] = Field(description="The law each row was flown under (a law changed in "
                                        "flight labels only the rows after it).")
    ghost: GhostTrajectoryPublic | None = Field(description="The ghost's trajectory; null "
                                                            "without a ghost.")


# --- live session -----------------------------------------------------------------


class SessionReplay(_Request):
    """Replay a stored run in the live session, read-only (runs are deterministic)."""

    model_config = ConfigDict(extra="forbid",
                              json_schema_extra={"examples": [{"run": "3f9a0c1b2d4e", "play": True}]})

    run: str = Field(description="Run id from POST /api/runs.", min_length=1, max_length=64,
                     pattern=r"^[0-9a-f]+$")
    play: bool = Field(False, description="Start the replay right away.")


class SessionLoad(_Request):
    """Load a scenario into the live session by ``name`` or inline (it starts paused)."""

    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False,
        json_schema_extra={"examples": [{"name": "paper-multi-18-24", "play": True},
                                        {"scenario": _EXAMPLE_SCENARIO}]},
    )

    name: str | None = None
    scenario: ScenarioFile | None = None
    play: StrictBool = Field(False, description="Start playing right away.")

    @model_validator(mode="after")
    def _one_source(self) -> SessionLoad:
        if (self.name is None) == (self.scenario is None):
            raise ValueError("give exactly one of 'name' or 'scenario'")
        return self


class SessionStep(_Request):
    periods: Whole = Field(1, ge=1, le=10_000, description="Control periods to advance (pauses first).")


class TimeScaleUpdate(_Request):
    time_scale: Num = Field(ge=0.1, le=10.0, description="Simulated seconds per wall-clock second.",
                              examples=[2.0])
