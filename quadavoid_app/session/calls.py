"""The calls the API makes on the live session, declared once.

:class:`SessionCalls` is what the API's routes use of
:class:`~quadavoid_app.session.LiveSession`: the API is typed against it, the
session implements it (a test compares each signature), and the link between the
API's process and the live process is made from it
(:class:`~quadavoid_app.session_link.RemoteSession` has exactly these methods, with
these signatures; :class:`~quadavoid_app.session_link.SessionHost` answers exactly
these names). A new call or argument is written here and in the session.
"""

from __future__ import annotations

import inspect
from typing import Any, Protocol

from ..core import Event, Obstacle, Scenario, Trajectory
from ..export import Flight
from .schema import SessionPublic

__all__ = ["SessionCalls", "call_signatures", "property_names"]

Point = tuple[float, float, float]
"""A point (x, y, z) [m]."""


class SessionCalls(Protocol):
    """The live session as the API sees it (in the live process, or across the link)."""

    @property
    def scenario(self) -> Scenario:
        """The current scenario, edits included."""
        ...

    @property
    def max_obstacles(self) -> int:
        """Obstacle slots of the live session."""
        ...

    def state(self) -> SessionPublic: ...

    def trajectory(self, since: float | None = None, until: float | None = None) -> Trajectory: ...

    def flights(self, since: float | None = None, until: float | None = None) -> list[Flight]: ...

    def flights_with_scenario(self) -> tuple[list[Flight], Scenario]: ...

    def load(self, scenario: Scenario) -> SessionPublic: ...

    def replay(self, scenario: Scenario, label: str) -> SessionPublic: ...

    def play(self) -> SessionPublic: ...

    def pause(self) -> SessionPublic: ...

    def reset(self) -> SessionPublic: ...

    def step(self, periods: int = 1) -> SessionPublic: ...

    def set_ghost(self, law: str | None) -> SessionPublic: ...

    def set_time_scale(self, scale: float) -> SessionPublic: ...

    def set_controller(self, **changes: Any) -> SessionPublic: ...

    def add_obstacle(self, position: Point, radius: float, obstacle_id: str | None = None) -> Obstacle: ...

    def set_obstacle(self, obstacle_id: str, position: Point | None = None,
                     radius: float | None = None, group: str | None = None) -> SessionPublic: ...

    def remove_obstacle(self, obstacle_id: str) -> SessionPublic: ...

    def set_target(self, position: Point, group: str | None = None,
                   vehicle: str | None = None) -> SessionPublic: ...

    def select_vehicle(self, vehicle: str) -> SessionPublic: ...

    def set_vehicle(self, vehicle: str, start: Point | None = None, target: Point | None = None,
                    group: str | None = None) -> SessionPublic: ...

    def add_vehicle(self, start: Point, target: Point, vehicle_id: str | None = None) -> SessionPublic: ...

    def remove_vehicle(self, vehicle: str) -> SessionPublic: ...

    def vehicle_events(self) -> list[tuple[str, tuple[Event, ...]]]: ...

    def wait_warm(self, timeout: float) -> bool: ...


def _members() -> dict[str, Any]:
    return {name: member for name, member in vars(SessionCalls).items()
            if not name.startswith("_") and (inspect.isfunction(member) or isinstance(member, property))}


def call_signatures() -> dict[str, inspect.Signature]:
    """Each method of :class:`SessionCalls` and its signature (``self`` first, the types
    themselves rather than their names)."""
    return {name: inspect.signature(m, eval_str=True) for name, m in _members().items()
            if inspect.isfunction(m)}


def property_names() -> frozenset[str]:
    """The properties of :class:`SessionCalls` (read-only values)."""
    return frozenset(name for name, m in _members().items() if isinstance(m, property))
