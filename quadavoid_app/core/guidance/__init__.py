"""The guidance (outer loop) as its pipeline, one compiled function a stage.

One update of vehicle ``i`` runs, in order:

1. :func:`.perceive.perceive`: per-obstacle geometry (eqs. 4-16), detection,
   cones merged into groups (eqs. 33-42), the threatening group;
2. :func:`.monitor.check_contact`: collision and clearance;
3. :func:`.modes.decide`: the mode machine (cruise, avoid, coast, approach,
   arrived) and the side of the avoidance;
4. :func:`.laws.law`: the set point of the law in use (the paper's eqs.
   11-25 and 43-49 in :func:`.laws.thanh2018`);
5. :func:`.shaping.shape`: limits, acceleration limit, radial-speed barrier;
   then, with ``controller.safety = "brake"``, :func:`.safety.safety`: the set point
   checked against every obstacle's true shape, braked or turned where holding it
   would meet one before the vehicle could stop;
6. :func:`.monitor.check_stuck` and :func:`.monitor.publish`: progress, and
   the numbers drawn and logged.

:func:`.pipeline.guidance` chains them; single runs, the live session and
batches all reach it through :func:`..kernel.advance`.
"""

from __future__ import annotations

from .perceive import observe
from .pipeline import guidance

__all__ = ["guidance", "observe"]
