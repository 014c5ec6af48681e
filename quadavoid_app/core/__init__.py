"""The core: dynamics, inner loop, guidance, geometry and runs (numpy and the standard library)."""

from .gains import GainBounds, gain_bounds
from .params import (
    LAWS,
    ControllerParams,
    Environment,
    InnerLoopGains,
    PerceptionParams,
    SimParams,
    VehicleParams,
    WindParams,
)
from .readout import FleetState, ObstacleReadout, VehicleReadout
from .scenario import LIMITS, Obstacle, ObstaclePath, Scenario, SwarmVehicle, check_name, validate
from .simulate import (
    TRAJECTORY_COLUMNS,
    Event,
    Fleet,
    Outcome,
    RunResult,
    SceneResult,
    Trajectory,
    simulate,
    simulate_scene,
)

__all__ = [
    "ControllerParams", "InnerLoopGains", "SimParams", "VehicleParams",
    "Environment", "WindParams", "PerceptionParams",
    "LAWS", "Obstacle", "ObstaclePath", "Scenario", "SwarmVehicle", "validate", "check_name", "LIMITS",
    "GainBounds", "gain_bounds",
    "Event", "Fleet", "Outcome", "RunResult", "SceneResult", "Trajectory", "simulate",
    "simulate_scene", "TRAJECTORY_COLUMNS",
    "FleetState", "VehicleReadout", "ObstacleReadout",
]
