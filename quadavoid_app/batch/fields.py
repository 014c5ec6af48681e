"""Seeded random obstacle fields.

A field is a set of circular obstacles scattered over a rectangle of the
flight plane by rejection sampling, so that

- every radius lies in the requested range (itself within the scenario's
  ``controller.radius_min`` / ``radius_max``);
- obstacles keep at least ``spacing`` between their surfaces;
- start and target lie outside every boundary sphere R = R_mc + R_ob, by at
  least ``clearance``.

Field ``k`` of a generator with seed ``s`` draws from
``numpy.random.default_rng([s, k])``: one field can be rebuilt alone from
``(seed, index)``, and the fields do not depend on how many are asked for.

With ``speed`` the obstacles move, each at a constant horizontal velocity
(speed uniform in the range, direction uniform), drawn from a second stream
``default_rng([s, k, 1])`` after the placement: the moving field ``k`` starts
from the very positions of the static field ``k``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import VehicleParams
from ..errors import InvalidInput

__all__ = ["FieldSpec", "random_field", "field_obstacles"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class FieldSpec:
    """How to draw random obstacle fields."""

    fields: int
    """Number of fields."""
    obstacles: tuple[int, int]
    """Least and most obstacles per field (the count is drawn uniformly)."""
    radius: tuple[float, float]
    """Least and largest obstacle radius R_ob in [m] (drawn uniformly)."""
    spacing: float = 0.5
    """Least gap between two obstacles' surfaces in [m]."""
    clearance: float = 0.5
    """Least gap between start or target and any boundary sphere in [m]."""
    region: tuple[tuple[float, float], tuple[float, float]] | None = None
    """((x_min, y_min), (x_max, y_max)) where centres fall in [m]; None: the box
    spanned by start and target."""
    seed: int = 0
    """Seed of the generator; field k uses ``default_rng([seed, k])``."""
    max_tries: int = 2000
    """Draws per obstacle before the field is declared impossible."""
    shape: str = "sphere"
    """``sphere``, ``cylinder`` (a forest of vertical cylinders standing on z = 0)
    or ``mixed`` (each obstacle either, with even odds)."""
    height: tuple[float, float] = (20.0, 20.0)
    """Least and largest cylinder height in [m] (drawn uniformly)."""
    dz: tuple[float, float] = (0.0, 0.0)
    """Least and largest height of a sphere's centre above the flight plane in [m]."""
    speed: tuple[float, float] | None = None
    """Least and largest obstacle speed in [m/s]; None: the obstacles are at rest."""


def _region(spec: FieldSpec, start: Sequence[float],
            target: Sequence[float]) -> tuple[float, float, float, float]:
    if spec.region is not None:
        (x0, y0), (x1, y1) = spec.region
    else:
        x0, x1 = sorted((float(start[0]), float(target[0])))
        y0, y1 = sorted((float(start[1]), float(target[1])))
    return x0, y0, x1, y1


def random_field(spec: FieldSpec, index: int, *, start: Sequence[float], target: Sequence[float],
                 vehicle_radius: float) -> list[tuple[float, float, float]]:
    """Field ``index`` as a list of (x [m], y [m], R_ob [m]).

    Args:
        spec: The generator.
        index: Which field, 0 <= index < spec.fields.
        start, target: Start and target positions in [m] (x, y used).
        vehicle_radius: R_mc in [m].

    Raises:
        InvalidInput: when an obstacle cannot be placed within ``max_tries``
            draws (region too small for the count, radii and spacing asked).
    """
    rng = np.random.default_rng([int(spec.seed), int(index)])
    x0, y0, x1, y1 = _region(spec, start, target)
    n_lo, n_hi = spec.obstacles
    r_lo, r_hi = spec.radius
    n = int(rng.integers(n_lo, n_hi + 1))
    sx, sy = float(start[0]), float(start[1])
    tx, ty = float(target[0]), float(target[1])
    placed: list[tuple[float, float, float]] = []
    for k in range(n):
        for _ in range(spec.max_tries):
            r = float(rng.uniform(r_lo, r_hi))
            x = float(rng.uniform(x0, x1))
            y = float(rng.uniform(y0, y1))
            keep_out = vehicle_radius + r + spec.clearance
            if math.hypot(x - sx, y - sy) <= keep_out or math.hypot(x - tx, y - ty) <= keep_out:
                continue
            if any(math.hypot(x - px, y - py) < r + pr + spec.spacing for px, py, pr in placed):
                continue
            placed.append((x, y, r))
            break
        else:
            raise InvalidInput(
                "random",
                f"field {index}: could not place obstacle {k + 1} of {n} in the region "
                f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] after {spec.max_tries} draws; "
                "widen random.region or lower random.obstacles, random.radius or random.spacing",
            )
    return placed


def field_obstacles(spec: FieldSpec, index: int, scenario: dict[str, Any]) -> list[dict[str, Any]]:
    """Field ``index`` for a scenario in file form, as its ``obstacles`` list.

    Obstacles are named O1..On. Spheres sit at the target's altitude, raised
    by a draw from ``spec.dz``; cylinders stand on z = 0 with a height drawn
    from ``spec.height``. Shapes and heights come from a generator of their
    own (``default_rng([seed, index, 2])``), so the plan of the field is the
    same whatever its shapes; velocities (``spec.speed``) from a third, so the
    same shapes stand still or move.
    """
    start = scenario["start"]["position"]
    target = scenario["target"]["position"]
    r_mc = float(scenario.get("vehicle", {}).get("radius", VehicleParams().radius))
    z = float(target[2])
    placed = random_field(spec, index, start=start, target=target, vehicle_radius=r_mc)
    out: list[dict[str, Any]] = []
    shapes = (np.random.default_rng([int(spec.seed), int(index), 2])
              if spec.shape != "sphere" or spec.dz != (0.0, 0.0) else None)
    for k, (x, y, r) in enumerate(placed):
        if shapes is None:
            out.append({"id": f"O{k + 1}", "position": [x, y, z], "radius": r})
        elif spec.shape == "cylinder" or (spec.shape == "mixed" and shapes.random() < 0.5):
            out.append({"id": f"O{k + 1}", "shape": "cylinder", "position": [x, y, 0.0],
                        "radius": r, "height": float(shapes.uniform(*spec.height))})
        else:
            out.append({"id": f"O{k + 1}", "position": [x, y, z + float(shapes.uniform(*spec.dz))],
                        "radius": r})
    if spec.speed is not None:
        rng = np.random.default_rng([int(spec.seed), int(index), 1])
        for ob in out:
            v = float(rng.uniform(*spec.speed))
            h = float(rng.uniform(0.0, 2.0 * math.pi))
            ob["velocity"] = [v * math.cos(h), v * math.sin(h), 0.0]
    return out
