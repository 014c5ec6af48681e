"""Safety family ``meshes``: passes of mesh obstacles, clearance checked with trimesh.

Three meshes, each at the origin turned by a random yaw: a ball (icosphere of
radius 2.5 m, 1280 triangles), a torus lying flat (radii 2.0 and 0.6 m) and an
L prism (legs 4 x 1.5 m, 4 m tall). Each case flies straight across at an
altitude drawn within the mesh's height and a lateral offset drawn from 0 to
the covering's reach plus 0.6 m, at cruise speed, logged at the guidance's rate.

The clearance is computed independently, with trimesh's signed distance
(``trimesh.proximity.signed_distance``) at every logged position minus the
vehicle's radius. Counted per mesh and law: runs reported ``arrived`` whose
trimesh clearance was ever below -TOL (a penetration hidden), runs reported
``collided`` whose trimesh clearance at the collision was above TOL (a false
collision), and the largest difference between the run's reported least
clearance and trimesh's over the runs that came within EXACT_REACH (1 m) of the
covering, where the monitor measures the mesh itself; ``beyond_reach`` counts
the passes that stayed farther, whose reported clearance is the covering's (a
lower bound). Targets: 0 and 0, and the difference within 1 mm.

    .venv/bin/python -m benchmarks.safety.meshes [--n 240] [--seed 1] [--laws thanh2018]
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import trimesh

from quadavoid_app.core import Fleet, Obstacle
from quadavoid_app.core.facets import EXACT_REACH
from quadavoid_app.scenario_io import scenario_from_dict
from quadavoid_app.shapes import cover_mesh

from . import standalone

TOL = 1e-6
"""Clearance [m] within which a run's ending is not counted against it (rounding)."""
SHAPES = ("ball", "torus", "L prism")


def mesh(shape: str) -> trimesh.Trimesh:
    """The mesh of a shape, in its own frame (its base at z = 0)."""
    if shape == "ball":
        m = trimesh.creation.icosphere(subdivisions=3, radius=2.5)
    elif shape == "torus":
        m = trimesh.creation.torus(major_radius=2.0, minor_radius=0.6)
    else:
        m = _l_prism()
    m.apply_translation((0.0, 0.0, -m.bounds[0][2]))
    return m


def _l_prism() -> trimesh.Trimesh:
    """An L-shaped prism, 4 m tall, from its outline (legs 4 x 1.5 m)."""
    outline = [(0.0, 0.0), (4.0, 0.0), (4.0, 1.5), (1.5, 1.5), (1.5, 4.0), (0.0, 4.0)]
    n = len(outline)
    verts = [(x - 1.5, y - 1.5, z) for z in (0.0, 4.0) for x, y in outline]
    faces = []
    for k in range(n):  # the sides, two triangles each, facing out (outline counter-clockwise)
        a, b = k, (k + 1) % n
        faces += [(a, b, b + n), (a, b + n, a + n)]
    # bottom and top: the L split into two convex pieces, fanned
    for piece in ((0, 1, 2, 3), (0, 3, 4, 5)):
        p = list(piece)
        faces += [(p[0], p[j + 1], p[j]) for j in range(1, len(p) - 1)]
        faces += [(p[0] + n, p[j] + n, p[j + 1] + n) for j in range(1, len(p) - 1)]
    m = trimesh.Trimesh(vertices=np.array(verts), faces=np.array(faces), process=True)
    trimesh.repair.fix_normals(m)
    return m


def cases(n: int, seed: int) -> list[dict]:
    """n seeded passes, the three shapes in turn."""
    rng = np.random.default_rng([seed, 4])
    out = []
    for k in range(n):
        shape = SHAPES[k % len(SHAPES)]
        out.append({"shape": shape, "yaw": float(rng.uniform(-math.pi, math.pi)),
                    "z_frac": float(rng.uniform(0.02, 0.98)), "offset": float(rng.uniform(0.0, 1.0)),
                    "side": float(rng.choice([-1.0, 1.0]))})
    return out


class Shapes:
    """Each shape's mesh and covering, made once."""

    def __init__(self) -> None:
        self.meshes = {s: mesh(s) for s in SHAPES}
        self.covers = {s: cover_mesh(m) for s, m in self.meshes.items()}


def scenario(case: dict, shapes: Shapes, law: str, base_altitude: float = 5.0):
    """The pass as a scenario (the mesh's base at ``base_altitude`` [m])."""
    shape = case["shape"]
    m, cover = shapes.meshes[shape], shapes.covers[shape]
    height = float(m.bounds[1][2])
    z = base_altitude + case["z_frac"] * height
    reach = max(math.hypot(c.x, c.y) + c.radius for c in cover.columns)
    y = case["side"] * case["offset"] * (reach + 0.6)
    sc = scenario_from_dict({
        "name": "mesh-pass",
        "start": {"position": [-12.0, y, z]},
        "target": {"position": [12.0, y, z]},
        "obstacles": [{"id": "M", "position": [0.0, 0.0, base_altitude], "radius": 1.0}],
        "controller": {"law": law},
        "sim": {"duration": 40.0, "log_rate": 100.0},
    })
    ob = Obstacle("M", (0.0, 0.0, base_altitude), max(c.radius for c in cover.columns), shape="mesh",
                  mesh=shape, yaw=case["yaw"], columns=cover.columns, facets=cover.facets)
    return dataclasses.replace(sc, obstacles=(ob,))


def exact_clearance(case: dict, shapes: Shapes, points: np.ndarray, r_mc: float,
                    base_altitude: float = 5.0) -> np.ndarray:
    """trimesh's clearance [m] at each point (n, 3): signed distance to the placed
    mesh (trimesh's sign: positive inside) turned outward, minus the vehicle radius."""
    m = shapes.meshes[case["shape"]].copy()
    m.apply_transform(trimesh.transformations.rotation_matrix(case["yaw"], (0.0, 0.0, 1.0)))
    m.apply_translation((0.0, 0.0, base_altitude))
    return -trimesh.proximity.signed_distance(m, points) - r_mc


def fly(case_list: list[dict], shapes: Shapes, law: str) -> list[dict]:
    """Each pass flown and checked: outcome, reported and trimesh least clearance [m],
    trimesh clearance at the end [m]."""
    scs = [scenario(c, shapes, law) for c in case_list]
    fleet = Fleet(scs, halt=True, log=True, lockstep=True)
    fleet.run()
    out = []
    for i, (c, sc) in enumerate(zip(case_list, scs, strict=True)):
        traj = fleet.trajectory(i)
        pts = np.column_stack([traj.raw("x"), traj.raw("y"), traj.raw("z")])
        exact = exact_clearance(c, shapes, pts, sc.vehicle.radius)
        met = fleet.metrics(i)
        out.append({"shape": c["shape"], "outcome": met["outcome"] or "timeout",
                    "reported": met["min_clearance"], "exact": float(exact.min()),
                    "exact_end": float(exact[-1])})
    return out


def run(n: int, seed: int, laws: list[str]) -> list[dict]:
    """Rows of the family: one per mesh and law (see the module's docstring)."""
    shapes = Shapes()
    drawn = cases(n, seed)
    rows = []
    for law in laws:
        flown = fly(drawn, shapes, law)
        for shape in SHAPES:
            mine = [f for f in flown if f["shape"] == shape]
            outcomes = [f["outcome"] for f in mine]
            rows.append({
                "family": "meshes", "variant": shape, "law": law, "cases": len(mine),
                "collided": outcomes.count("collided"), "arrived": outcomes.count("arrived"),
                "stuck": outcomes.count("stuck"), "timeout": outcomes.count("timeout"),
                "arrived_penetrating": sum(f["outcome"] == "arrived" and f["exact"] < -TOL for f in mine),
                "false_collided": sum(f["outcome"] == "collided" and f["exact_end"] > TOL for f in mine),
                "clearance_error_mm": round(1000.0 * max(
                    [abs(f["reported"] - f["exact"]) for f in mine if f["reported"] < EXACT_REACH],
                    default=0.0), 3),
                "beyond_reach": sum(f["reported"] >= EXACT_REACH for f in mine),
                "least_clearance_mm": round(1000.0 * min(f["exact"] for f in mine), 1),
            })
    return rows


if __name__ == "__main__":
    standalone(run, __doc__, n=240, seed=1)
