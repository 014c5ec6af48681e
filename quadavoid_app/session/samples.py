"""The samples each vehicle of the live session has logged, bounded, with its distance to
each obstacle, where each obstacle was and the law each sample was flown under."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core import LAWS, Obstacle, Trajectory
from ..export import FlightLaw

__all__ = ["SampleLog"]


class SampleLog:
    """One vehicle's logged samples and distances to each obstacle, bounded.

    Args:
        width: Obstacle columns of the distances.
    """

    def __init__(self, width: int) -> None:
        self._width = width
        self.samples = np.empty((256, Trajectory.WIDTH))
        self.dists = np.full((256, width), np.nan)
        self.positions = np.full((256, width, 3), np.nan)
        """Each obstacle's centre at each sample [m] (NaN where it was not in the scene)."""
        self.laws = np.zeros(256, dtype=np.int8)
        """The law each sample was flown under, an index into LAWS."""
        self.moved = False
        """Some obstacle moved while these samples were flown: the export carries positions."""
        self.n = 0

    def append(self, traj: Trajectory, limit: int, law: str, obstacles: Sequence[Obstacle]) -> None:
        """Add drained samples flown under ``law`` among ``obstacles`` (the scene's, in the
        order of the trajectory's columns), keeping at most ``limit`` (the oldest go first)."""
        samples, dists = traj.samples, traj.distances
        k = len(samples)
        n = self.n
        if n + k > limit:
            # drop the oldest quarter at once, so that shifting is rare
            drop = max(n + k - limit, limit // 4)
            drop = min(drop, n)
            for a in (self.samples, self.dists, self.positions, self.laws):
                a[: n - drop] = a[drop:n]
            n -= drop
        if n + k > len(self.samples):
            cap = max(2 * len(self.samples), n + k)
            grown = np.empty((cap, Trajectory.WIDTH))
            grown[:n] = self.samples[:n]
            self.samples = grown
            grown_d = np.full((cap, self._width), np.nan)
            grown_d[:n] = self.dists[:n]
            self.dists = grown_d
            grown_p = np.full((cap, self._width, 3), np.nan)
            grown_p[:n] = self.positions[:n]
            self.positions = grown_p
            grown_l = np.zeros(cap, dtype=np.int8)
            grown_l[:n] = self.laws[:n]
            self.laws = grown_l
        m = dists.shape[1]
        self.samples[n:n + k] = samples
        self.dists[n:n + k] = np.nan
        self.dists[n:n + k, :m] = dists
        self.positions[n:n + k] = np.nan
        if traj.obstacle_positions is not None:
            self.positions[n:n + k, :m] = traj.obstacle_positions
            self.moved = True
        elif m:  # every obstacle at rest where it stands
            self.positions[n:n + k, :m] = [o.position for o in obstacles[:m]]
        self.laws[n:n + k] = LAWS.index(law)
        self.n = n + k

    def cut(self, t: float) -> None:
        """Drop the samples at and after time ``t`` [s]."""
        n = self.n
        self.n = int(np.searchsorted(Trajectory.times(self.samples[:n]), t - 1e-9, side="left"))

    def remap(self, old_ids: list[str], new_ids: list[str]) -> None:
        """Keep each obstacle's logged distances in its column when obstacles come and go."""
        if old_ids == new_ids or not self.n:
            return
        n = self.n
        remapped = np.full((n, self._width), np.nan)
        moved = np.full((n, self._width, 3), np.nan)
        for j, oid in enumerate(new_ids):
            if oid in old_ids:
                remapped[:, j] = self.dists[:n, old_ids.index(oid)]
                moved[:, j] = self.positions[:n, old_ids.index(oid)]
        self.dists[:n] = remapped
        self.positions[:n] = moved

    def _span(self, since: float | None, until: float | None) -> tuple[int, int]:
        """The samples [start, end) from ``since`` to ``until`` [s]."""
        n = self.n
        start = 0
        if since is not None and n:
            start = int(np.searchsorted(Trajectory.times(self.samples[:n]), since, side="left"))
        if until is not None and n:
            n = int(np.searchsorted(Trajectory.times(self.samples[:n]), until + 1e-9, side="right"))
        return min(start, n), n

    def trajectory(self, ids: tuple[str, ...], since: float | None, until: float | None,
                   vehicle: str = "", vehicle_ids: tuple[str, ...] = ()) -> Trajectory:
        """The samples from ``since`` to ``until`` [s] among obstacles ``ids``; ``vehicle``: the
        vehicle's id in a scene of several, ``vehicle_ids`` the scene's."""
        start, n = self._span(since, until)
        positions = self.positions[start:n, :len(ids)].copy() if self.moved else None
        return Trajectory(self.samples[start:n].copy(), self.dists[start:n, :len(ids)].copy(), ids,
                          positions, vehicle, vehicle_ids)

    def law(self, now: str, since: float | None, until: float | None) -> FlightLaw:
        """The law of the samples of :meth:`trajectory` for the export: ``now`` (the law
        flown now) when every sample was flown under it, else (``now``, the law of each)."""
        start, n = self._span(since, until)
        rows = self.laws[start:n]
        if (rows == LAWS.index(now)).all():
            return now
        return now, [LAWS[int(i)] for i in rows]
