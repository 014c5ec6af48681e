"""The timeline: the flown history the live session can show again, and the replay of a stored run.

Every 1/:data:`FRAME_RATE` simulated seconds the session records a frame (the
vehicles' and the guidance's state and the scenario then), at most
``history * FRAME_RATE`` frames: when full, the oldest goes. The cursor is the
time shown when the timeline is scrubbed (None: the present); a replay is a
stored run flown to its end at once, whose cursor Play moves.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from ..core import FleetState, Scenario

__all__ = ["FRAME_RATE", "Frame", "Timeline"]

FRAME_RATE = 10.0
"""Timeline frames recorded per simulated second."""


@dataclass(frozen=True)
class Frame:
    """The state of the flight at one time: enough to draw it and to fly on from it."""

    t: float
    """Simulated time [s]."""
    scenario: Scenario
    """The scene then."""
    flight: FleetState
    """The fleet's state then (every vehicle, its guidance and its memory of the obstacles)."""


class Timeline:
    """The frames of the flight, the time shown and the run replayed.

    Args:
        history: Seconds of flight kept [s].
    """

    def __init__(self, history: float) -> None:
        self._frames: deque[Frame] = deque(maxlen=max(2, int(history * FRAME_RATE)))
        self.cursor: float | None = None
        """The scrubbed time asked for [s]; None: the present."""
        self.replay: str | None = None
        """The stored run replayed (read-only), if any."""

    def restart(self, first: Frame) -> None:
        """Forget the frames (a flight started afresh) and show the present."""
        self._frames.clear()
        self._frames.append(first)
        self.cursor = None

    def __len__(self) -> int:
        """Frames held."""
        return len(self._frames)

    def record(self, frame: Frame) -> None:
        self._frames.append(frame)

    def due(self, t: float) -> bool:
        """A frame is due at time ``t`` [s]: 1/FRAME_RATE after the last."""
        return t >= self._frames[-1].t + 1.0 / FRAME_RATE - 1e-9

    @property
    def start(self) -> float:
        """Earliest time held [s]."""
        return self._frames[0].t if self._frames else 0.0

    def at(self, t: float) -> Frame:
        """The latest frame at or before ``t`` (the first one if ``t`` is earlier)."""
        frames = self._frames
        lo, hi = 0, len(frames) - 1
        if t <= frames[0].t:
            return frames[0]
        while lo < hi:  # binary search on the (sorted) frame times
            mid = (lo + hi + 1) // 2
            if frames[mid].t <= t + 1e-9:
                lo = mid
            else:
                hi = mid - 1
        return frames[lo]

    def shown(self) -> Frame | None:
        """The frame the cursor shows; None at the present."""
        return None if self.cursor is None else self.at(self.cursor)

    def drop_after(self, t: float) -> None:
        """Forget the frames after time ``t`` [s] (a branch flies on from it)."""
        while len(self._frames) > 1 and self._frames[-1].t > t + 1e-9:
            self._frames.pop()
