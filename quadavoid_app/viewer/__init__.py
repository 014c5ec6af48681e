"""The live viewer: the session's simulation drawn in a Viser 3D scene, edited by dragging.

:class:`Viewer` owns the viser server; :mod:`.scene` draws the nodes (a class per
layer: :mod:`.vehicles`, :mod:`.obstacles`, :mod:`.grid`, :mod:`.trail`),
:mod:`.gui` the control panel, :mod:`.meshes` builds the vehicle once.
The viewer talks only to the :class:`~quadavoid_app.session.LiveSession`,
never to the API.
"""

from .app import Viewer
from .gui import ControlPanel
from .scene import COLLISION_COLOR, MODE_COLORS, STATE_COLORS, TRACKED_TANGENT_COLOR, SceneView

__all__ = [
    "Viewer",
    "SceneView",
    "ControlPanel",
    "STATE_COLORS",
    "COLLISION_COLOR",
    "TRACKED_TANGENT_COLOR",
    "MODE_COLORS",
]
