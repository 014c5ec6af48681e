"""The metre grid in the flight plane with its labels, and a faint ground grid, sized to the scene."""

from __future__ import annotations

import numpy as np
import viser

from ..session import SessionPublic


class GridLayer:
    """``/grid`` (metres, in the flight plane), ``/grid_labels/*`` and ``/ground``.

    Args:
        scene: The scene the nodes go in.
    """

    def __init__(self, scene: viser.SceneApi) -> None:
        self._scene = scene
        self.grids: list[viser.GridHandle] = []
        self.labels: list[viser.LabelHandle] = []

    def build(self, state: SessionPublic) -> None:
        """Grids with metre labels sized to the scenario of ``state``.

        The metre grid lies in the flight plane (the target's altitude), where
        the vehicle, cones and tangent lines are, so positions read true in
        any perspective; a faint ground grid of 5 m cells lies at z = 0.
        """
        pts = [state.start, state.target, *(o.position for o in state.obstacles)]
        xy = np.array([[p[0], p[1]] for p in pts])
        margin = 5.0
        lo = np.floor((xy.min(axis=0) - margin) / 5.0) * 5.0
        hi = np.ceil((xy.max(axis=0) + margin) / 5.0) * 5.0
        size = hi - lo
        centre = 0.5 * (lo + hi)
        z = float(state.target[2])
        for h in [*self.grids, *self.labels]:
            h.remove()
        self.grids, self.labels = [], []
        self.grids.append(self._scene.add_grid(
            "/grid", width=float(size[0]), height=float(size[1]), plane="xy", cell_size=1.0,
            section_size=5.0, position=(float(centre[0]), float(centre[1]), z),
            cell_color=(225, 225, 225), section_color=(160, 160, 160), shadow_opacity=0.0,
            fade_distance=1000.0,
        ))
        self.grids.append(self._scene.add_grid(
            "/ground", width=float(size[0]), height=float(size[1]), plane="xy", cell_size=5.0,
            section_size=5.0, position=(float(centre[0]), float(centre[1]), 0.0),
            cell_color=(235, 235, 235), section_color=(235, 235, 235), shadow_opacity=0.0,
            fade_distance=1000.0,
        ))

        def label(name: str, text: str, x: float, y: float, scale: float = 0.75) -> None:
            self.labels.append(self._scene.add_label(
                f"/grid_labels/{name}", text, position=(x, y, z), font_screen_scale=scale))

        for x in np.arange(lo[0], hi[0] + 0.5, 5.0):
            label(f"x{int(x)}", f"{x:g}", float(x), float(lo[1]) - 0.8)
        for y in np.arange(lo[1], hi[1] + 0.5, 5.0):
            label(f"y{int(y)}", f"{y:g}", float(lo[0]) - 0.8, float(y))
        label("xaxis", "x [m]", float(hi[0]) + 2.0, float(lo[1]) - 0.8, 0.9)
        label("yaxis", "y [m]", float(lo[0]) - 0.8, float(hi[1]) + 2.0, 0.9)
        label("plane", f"grid in the flight plane z = {z:g} m", float(lo[0]) + 4.0, float(hi[1]) + 2.0, 0.7)
