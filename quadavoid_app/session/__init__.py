"""The live session: one object owns the running simulation; the viewer and the API drive it.

:class:`LiveSession` is the session; :mod:`.schema` declares its state and its edits
once, for the session, the API and the link between their processes; :mod:`.calls`
declares the calls the API's process makes on it.
"""

from .live import FRAME_RATE, LiveSession
from .schema import GhostPublic, ObstacleStatePublic, SessionPublic

__all__ = ["LiveSession", "FRAME_RATE", "SessionPublic", "ObstacleStatePublic", "GhostPublic"]
