"""The ghost: a second vehicle flying another law through the same scene at the same time.

It is the second vehicle of the same fleet (:mod:`.flight`): every edit reaches
both, the timeline records both (scrub shows both at the scrubbed time, a branch
flies both on from it, a reset restarts both), and each stops at its own outcome;
the flight ends when both have theirs.
"""

from __future__ import annotations

from dataclasses import replace

from ..core import LAWS, Scenario
from ..errors import InvalidInput

__all__ = ["Ghost"]


class Ghost:
    """Which law the ghost flies, if one flies."""

    def __init__(self) -> None:
        self.law: str | None = None
        """The law it flies, one of :data:`~quadavoid_app.core.LAWS`; None: no ghost."""

    @staticmethod
    def check(law: object) -> None:
        """Refuse a law that is not one of LAWS (None: no ghost)."""
        if law is not None and (not isinstance(law, str) or law not in LAWS):
            raise InvalidInput("ghost.law", f"must be one of {', '.join(LAWS)}, or null for no ghost "
                                            f"(got {law!r})")

    def flown(self, scenario: Scenario) -> list[Scenario]:
        """The scenario of each vehicle: the vehicle's, and the ghost's (its law) if one flies."""
        if self.law is None:
            return [scenario]
        ghost = replace(scenario, controller=replace(scenario.controller, law=self.law))
        return [scenario, ghost]
