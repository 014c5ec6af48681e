"""03: the meshes of the city-block scenario, made with trimesh.creation.

Writes a 4 x 4 x 8 m box block (STL), a 12 m tall L-shaped building (STL)
and a tree, a trunk under a round crown (PLY), into scenarios/meshes/ (or
the folder given as the first argument), then prints how each is covered by
the vertical cylinders the guidance sees.

    .venv/bin/python examples/03_city_meshes.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh
from trimesh.creation import box, cylinder, icosphere

from quadavoid_app.shapes import cover_mesh, load_mesh

ROOT = Path(__file__).resolve().parent.parent
out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "scenarios" / "meshes"
out.mkdir(parents=True, exist_ok=True)


def l_building(width: float = 8.0, wing: float = 3.0, height: float = 12.0) -> trimesh.Trimesh:
    """An L-shaped prism: two wings ``wing`` deep meeting at the origin's corner."""
    outline = [(0, 0), (width, 0), (width, wing), (wing, wing), (wing, width), (0, width)]
    n = len(outline)
    vertices = [(x, y, 0.0) for x, y in outline] + [(x, y, height) for x, y in outline]
    roof = [(0, 1, 2), (0, 2, 3), (0, 3, 5), (3, 4, 5)]  # the L cut into four triangles
    faces = [(a + n, b + n, c + n) for a, b, c in roof] + [(c, b, a) for a, b, c in roof]
    for k in range(n):
        a, b = k, (k + 1) % n
        faces += [(a, b, b + n), (a, b + n, a + n)]
    mesh = trimesh.Trimesh(np.array(vertices, float), np.array(faces))
    mesh.fix_normals()
    return mesh


block = box(extents=[4.0, 4.0, 8.0])
block.apply_translation([0.0, 0.0, 4.0])  # base on z = 0
trunk = cylinder(radius=0.3, height=4.0, sections=16)
trunk.apply_translation([0.0, 0.0, 2.0])
crown = icosphere(subdivisions=2, radius=2.0)
crown.apply_translation([0.0, 0.0, 6.0])  # rests on the trunk's top
meshes = {
    "block.stl": block,
    "l-building.stl": l_building(),
    "tree.ply": trimesh.util.concatenate([trunk, crown]),
}
for name, mesh in meshes.items():
    path = out / name
    mesh.export(path)
    cover = cover_mesh(load_mesh(path))
    print(f"{name}: {len(mesh.faces)} triangles, watertight {mesh.is_watertight}, "
          f"{len(cover.columns)} columns, covering error {cover.error:.2f} m")
