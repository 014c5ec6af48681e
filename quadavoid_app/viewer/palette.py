"""How the scene draws: colours by state and mode, opacities and line widths.

One place for the look shared by the scene's layers (and the panel's plots,
which colour the ghost as the scene does).
"""

from __future__ import annotations

RGB = tuple[int, int, int]

STATE_COLORS: dict[str, RGB] = {
    "unseen": (150, 150, 150),
    "detected": (80, 80, 220),
    "threat": (245, 160, 20),
    "tracked": (225, 45, 60),
    "cleared": (40, 180, 90),
}
"""Colour of an obstacle's boundary sphere, cone and tangent lines by its state. None shares
the hue of a gizmo's handle, a light blue square (hue 209 deg): "detected" is indigo (240 deg),
between the square and the ghost's violet (264 deg)."""
COLLISION_COLOR: RGB = (255, 0, 255)
"""Boundary sphere of an obstacle the vehicle is inside."""
TRACKED_TANGENT_COLOR: RGB = (0, 190, 255)
"""The tangent line the guidance steers along (eqs. 11-25)."""
MODE_COLORS: dict[str, RGB] = {
    "cruise": (90, 90, 100),
    "avoid": (225, 45, 60),
    "coast": (245, 160, 20),
    "approach": (40, 180, 90),
    "arrived": (0, 120, 120),
    "follow": (170, 60, 200),
}
"""Trail colour by the guidance mode at each sample."""

BODY_COLOR: RGB = (185, 185, 192)
GHOST_COLOR: RGB = (100, 40, 190)
"""The ghost vehicle (another law) and its trail."""
GHOST_OPACITY = 0.4
DETECT_COLOR: RGB = STATE_COLORS["detected"]
ACTIVE_COLOR: RGB = (245, 160, 20)
VELOCITY_COLOR: RGB = (30, 30, 30)
START_COLOR: RGB = (40, 180, 90)
TARGET_COLOR: RGB = (255, 190, 0)
BOUNDARY_OPACITY = 0.3
COLLISION_OPACITY = 0.55
CONE_OPACITY = 0.3
SHAPE_OPACITY = 0.45
"""Cylinders and meshes are drawn see-through, so the section circles inside show."""
LINE_PX = 2.5
"""Width of tangent lines, ranges and trail on screen in [px]."""
LINE_LIFT = 0.04
"""Tangent lines are drawn this far above the cones [m]."""
