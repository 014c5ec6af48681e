"""The flown trail of a vehicle: bounded chunks of line segments, coloured by the guidance mode."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from .palette import MODE_COLORS, RGB

TRAIL_CHUNK = 200
TRAIL_MAX_CHUNKS = 40
"""Closed trail chunks kept: beyond, the two oldest merge into one at half the sample density,
so a long session's trail (nodes, points and a new browser's first payload) stays bounded."""


@dataclass(frozen=True)
class TrailUpdate:
    """Logged samples to draw as the flown trail."""

    xyz: np.ndarray
    """(k, 3) positions in [m] of samples not drawn yet (all of them when ``restart``)."""
    modes: tuple[str, ...]
    """Guidance mode at each sample."""
    restart: bool
    """Forget the trail drawn so far (after a load or reset)."""


class Trail:
    """The flown trail as immutable chunks of segments plus one open chunk and a head.

    A closed chunk is never resent; the open one holds fewer than
    ``TRAIL_CHUNK`` segments; the head joins the last logged sample to the
    vehicle's current position every frame. At most ``TRAIL_MAX_CHUNKS``
    closed chunks are kept: the two oldest are then merged into one of every
    other sample, so the oldest part of a long flight is drawn coarser. A
    removed chunk's node name is used again by a later chunk: viser keeps the
    removal of each name for the browsers that connect later until that name
    is added again, so with a new name for every chunk those removals piled up
    (1800 a simulated hour at 50 samples a second, in the live process's
    memory and in every new browser's first payload).

    Args:
        scene: The scene the nodes go in.
        root: The parent node of the trail's nodes.
        color: One colour for the whole trail; None: by the guidance mode at each sample.
    """

    def __init__(self, scene: viser.SceneApi, root: str = "/trail", color: RGB | None = None) -> None:
        self._scene = scene
        self._root = root
        self._color = color
        self._closed: list[viser.LineSegmentsHandle] = []
        self._closed_data: list[tuple[np.ndarray, np.ndarray]] = []
        self._xyz = np.zeros((0, 3))
        self._colors = np.zeros((0, 3), dtype=np.uint8)
        self._open: viser.LineSegmentsHandle | None = None
        self._head = scene.add_line_segments(f"{root}/head", np.zeros((1, 2, 3)),
                                             color or MODE_COLORS["cruise"], thickness=3.0,
                                             thickness_units="screen", visible=False)
        self._n_chunks = 0
        self._free_names: list[str] = []
        """Names of removed chunks, for the next ones."""
        self.n_samples = 0

    def _remove(self, handle: viser.LineSegmentsHandle) -> None:
        handle.remove()
        self._free_names.append(handle.name)

    def clear(self) -> None:
        """Forget the trail drawn so far."""
        for h in self._closed:
            self._remove(h)
        self._closed.clear()
        self._closed_data.clear()
        if self._open is not None:
            self._open.remove()
            self._open = None
        self._xyz = np.zeros((0, 3))
        self._colors = np.zeros((0, 3), dtype=np.uint8)
        self._head.visible = False
        self.n_samples = 0

    def _segments(self, xyz: np.ndarray, colors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = np.stack([xyz[:-1], xyz[1:]], axis=1)
        cols = np.repeat(colors[:-1, None, :], 2, axis=1)
        return pts, cols

    def extend(self, update: TrailUpdate) -> None:
        """Draw the samples of ``update`` (after forgetting the trail when it restarts)."""
        if update.restart:
            self.clear()
        if len(update.xyz) == 0:
            return
        colors = np.array([self._mode_color(m) for m in update.modes], dtype=np.uint8).reshape(-1, 3)
        self._xyz = np.concatenate([self._xyz, update.xyz])
        self._colors = np.concatenate([self._colors, colors])
        self.n_samples += len(update.xyz)
        while len(self._xyz) > TRAIL_CHUNK:
            self._close_chunk(self._xyz[:TRAIL_CHUNK + 1], self._colors[:TRAIL_CHUNK + 1])
            self._xyz = self._xyz[TRAIL_CHUNK:]
            self._colors = self._colors[TRAIL_CHUNK:]
        while len(self._closed) > TRAIL_MAX_CHUNKS:
            (xa, ca), (xb, cb) = self._closed_data[0], self._closed_data[1]
            for h in self._closed[:2]:
                self._remove(h)
            del self._closed[:2], self._closed_data[:2]
            xyz, colors = np.concatenate([xa, xb[1:]]), np.concatenate([ca, cb[1:]])
            keep = np.unique(np.r_[np.arange(0, len(xyz), 2), len(xyz) - 1])  # both ends stay joined
            self._close_chunk(xyz[keep], colors[keep], oldest=True)
        if len(self._xyz) >= 2:
            pts, cols = self._segments(self._xyz, self._colors)
            if self._open is None:
                self._open = self._scene.add_line_segments(f"{self._root}/open", pts, cols, thickness=3.0,
                                                           thickness_units="screen")
            else:
                self._open.points = pts
                self._open.colors = cols
                self._open.visible = True
        elif self._open is not None:
            self._open.visible = False

    def _close_chunk(self, xyz: np.ndarray, colors: np.ndarray, *, oldest: bool = False) -> None:
        pts, cols = self._segments(xyz, colors)
        if self._free_names:
            name = self._free_names.pop()
        else:
            self._n_chunks += 1
            name = f"{self._root}/chunk{self._n_chunks}"
        handle = self._scene.add_line_segments(name, pts, cols, thickness=3.0, thickness_units="screen")
        at = 0 if oldest else len(self._closed)
        self._closed.insert(at, handle)
        self._closed_data.insert(at, (xyz.copy(), colors.copy()))

    @property
    def n_points(self) -> int:
        """Points held by the closed and open chunks."""
        return sum(len(x) for x, _ in self._closed_data) + len(self._xyz)

    @property
    def head_shown(self) -> bool:
        """Is the line from the last logged sample to the vehicle drawn?"""
        return bool(self._head.visible)

    def set_head(self, position: np.ndarray, mode: str, *, shown: bool = True) -> None:
        """Join the last logged sample to the vehicle at ``position`` (not ``shown`` while the
        timeline shows a past time: the vehicle is then behind the trail's end)."""
        if self.n_samples == 0 or not shown:
            self._head.visible = False
            return
        self._head.points = np.stack([self._xyz[-1], position])[None]
        self._head.colors = np.array(self._mode_color(mode), dtype=np.uint8)
        self._head.visible = True

    def _mode_color(self, mode: str) -> RGB:
        return self._color or MODE_COLORS.get(mode, MODE_COLORS["cruise"])
