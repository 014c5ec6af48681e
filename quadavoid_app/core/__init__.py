"""The core: dynamics, inner loop, guidance, geometry and runs (numpy and the standard library)."""

from .gains import GainBounds, gain_bounds
from .params import LAWS, ControllerParams, InnerLoopGains, SimParams, VehicleParams
from .readout import FleetState, ObstacleReadout, VehicleReadout
from .scenario import LIMITS, Obstacle, ObstaclePath, Scenario, check_name, validate
from .simulate import TRAJECTORY_COLUMNS, Event, Fleet, Outcome, RunResult, Trajectory, simulate

__all__ = [
    "ControllerParams", "InnerLoopGains", "SimParams", "VehicleParams",
    "LAWS", "Obstacle", "ObstaclePath", "Scenario", "validate", "check_name", "LIMITS",
    "GainBounds", "gain_bounds",
    "Event", "Fleet", "Outcome", "RunResult", "Trajectory", "simulate", "TRAJECTORY_COLUMNS",
    "FleetState", "VehicleReadout", "ObstacleReadout",
]
