"""Mesh obstacles: load with trimesh, cut on an altitude grid, cover with circles.

The guidance is planar and sees circles, and the kernel sees plain rows of
spheres and vertical cylinders. A mesh is therefore turned, once, into a
stack of vertical cylinders (:class:`~quadavoid_app.core.scenario.Column`)
that covers it:

1. the mesh's height is divided into slabs of about ``GRID_DZ`` metres, and
   each slab's shadow is taken: the part of the mesh inside the slab
   projected onto the ground plane (:func:`slab_shadow`: the cuts just inside
   its two faces, united with the projections of the triangles clipped to the
   slab), as shapely polygons;
2. each shadow is covered by circles: the minimum enclosing circle of the
   polygon, or, where that circle strays more than ``COVER_TOL`` from the
   polygon or is wider than ``MAX_CIRCLE_RADIUS``, the piece is cut in two
   across its long axis and each half covered the same way (at most
   ``MAX_CIRCLES`` circles a slab). The covering error of a slab is the largest
   distance from a point of one of its circles to the polygon;
3. consecutive slabs whose coverings agree (same number of circles, centres
   and radii within ``MERGE_TOL``) become one column, whose circle encloses
   all of theirs and whose height band spans them.

Every circle encloses its piece and every slab's column holds its whole
shadow, so the stack contains the mesh: the section at any height inside a
slab lies in the slab's shadow (a section at the slab's middle alone does not
hold the rest of the slab: an icosphere's was up to 11 mm short of its surface).
The covering is what the guidance steers round; collision and clearance are
measured against the triangles themselves (:func:`mesh_triangles`, packed for
the kernel's monitor). Nothing else here runs inside the kernel.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import shapely
import trimesh
from shapely import affinity
from shapely.geometry import MultiPolygon, Polygon, box

from .core.scenario import Column, Facets, Obstacle
from .errors import InvalidInput

__all__ = [
    "MESH_SUFFIXES",
    "MeshCovering",
    "resolve_mesh",
    "load_mesh",
    "cover_mesh",
    "cover_polygon",
    "mesh_covering",
    "loaded_mesh",
    "obstacle_body",
    "save_mesh",
]

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb")
"""Mesh formats accepted (trimesh reads them all)."""
MAX_MESH_BYTES = 20_000_000
"""Largest mesh file in bytes."""
MAX_FACES = 200_000
"""Most triangles in one mesh."""
MAX_EXTENT = 200.0
"""Largest size of a mesh along any axis, in its own units [m]."""
GRID_DZ = 0.25
"""Altitude step of the cuts [m]."""
COVER_TOL = 0.5
"""A cut's piece is split while its circle strays farther than this from it [m]."""
MAX_CIRCLE_RADIUS = 3.0
"""... or while its circle is wider than this (the paper's R_ob_max) [m]."""
MAX_CIRCLES = 12
"""Most circles covering one cut."""
MERGE_TOL = 0.1
"""Consecutive cuts share a column while their circles differ by at most this [m]."""

_PART = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class MeshCovering:
    """A mesh's stack of covering columns and what it cost."""

    columns: tuple[Column, ...]
    """The columns, in the mesh's own frame."""
    error: float
    """Largest covering error over the cuts [m] (see the module's docstring)."""
    watertight: bool
    """The mesh is closed (every cut is a closed polygon)."""
    bounds: tuple[tuple[float, float, float], tuple[float, float, float]]
    """Axis-aligned bounds (min, max) in the mesh's frame [m]."""
    facets: Facets | None = None
    """The mesh's own triangles, in its frame (collision and clearance are measured
    against them)."""


def resolve_mesh(name: str, directory: Path | Sequence[Path], field_name: str = "mesh") -> Path:
    """The file of mesh ``name`` (``meshes/block.stl``) inside a scenarios folder.

    ``directory`` is the scenarios folder, or the folders looked in, first
    first (the user's, then the shipped one). Only relative paths of plain
    names, with a mesh suffix, that stay inside the folder they are found in
    are accepted; anything else is refused naming ``field_name``.
    """
    if not isinstance(name, str) or not name:
        raise InvalidInput(field_name, "must name a mesh file in the scenarios folder")
    parts = name.split("/")
    if len(parts) > 4 or not all(_PART.match(p) and ".." not in p for p in parts):
        raise InvalidInput(field_name, f"{name!r} is not a plain relative path inside the "
                           "scenarios folder (no '..', no leading '/', no backslashes)")
    if Path(name).suffix.lower() not in MESH_SUFFIXES:
        raise InvalidInput(field_name, f"{name!r} must end in one of {', '.join(MESH_SUFFIXES)}")
    for folder in [directory] if isinstance(directory, Path) else directory:
        root = folder.resolve()
        path = (root / name).resolve()
        if (root / name).is_symlink() or path.exists():
            if not path.is_relative_to(root):
                raise InvalidInput(field_name, f"{name!r} leaves the scenarios folder")
            if path.is_file():
                return path
    raise InvalidInput(field_name, f"no mesh file {name!r} in the scenarios folder")


def load_mesh(path: Path, label: str | None = None) -> trimesh.Trimesh:
    """Load and check one mesh file; InvalidInput naming the file when it will not do."""
    label = label or path.name
    size = path.stat().st_size
    if size > MAX_MESH_BYTES:
        raise InvalidInput(label, f"is larger than {MAX_MESH_BYTES} bytes")
    try:
        loaded = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many kinds on a broken file
        raise InvalidInput(label, f"could not be read as a mesh ({type(exc).__name__}: {exc})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InvalidInput(label, "holds no triangles")
    if len(loaded.faces) > MAX_FACES:
        raise InvalidInput(label, f"has {len(loaded.faces)} triangles, more than {MAX_FACES}")
    if not np.all(np.isfinite(loaded.vertices)):
        raise InvalidInput(label, "has vertices that are not finite numbers")
    extent = float(np.max(loaded.extents))
    if extent > MAX_EXTENT:
        raise InvalidInput(label, f"is {extent:.1f} m across, more than {MAX_EXTENT:g} m")
    if not loaded.is_watertight:
        raise InvalidInput(label, "is not watertight (closed): its cuts would not be polygons")
    return loaded


def _circle_error(cx: float, cy: float, r: float, piece: Polygon) -> float:
    """How far the circle strays from the piece it encloses [m]: the largest
    distance from a point of the circle (64 points around it) to the piece."""
    a = np.linspace(0.0, 2.0 * math.pi, 64, endpoint=False)
    points = shapely.points(cx + r * np.cos(a), cy + r * np.sin(a))
    return float(np.max(shapely.distance(points, piece)))


def _enclosing(piece: Polygon) -> tuple[float, float, float]:
    circle = shapely.minimum_bounding_circle(piece)
    c = circle.centroid
    return float(c.x), float(c.y), float(shapely.minimum_bounding_radius(piece))


def _split(piece: Polygon, at: float, angle: float) -> list[Polygon]:
    """The piece cut by a line across direction ``angle`` [deg] at fraction ``at`` of its extent."""
    c = piece.centroid
    flat = affinity.rotate(piece, -angle, origin=c)
    x0, y0, x1, y1 = flat.bounds
    xm = x0 + at * (x1 - x0)
    out = []
    for lo, hi in ((x0 - 1.0, xm), (xm, x1 + 1.0)):
        part = affinity.rotate(flat.intersection(box(lo, y0 - 1.0, hi, y1 + 1.0)), angle, origin=c)
        out += [g for g in getattr(part, "geoms", [part]) if isinstance(g, Polygon) and g.area > 1e-9]
    return out


def _halves(piece: Polygon) -> list[Polygon]:
    """The piece cut in two where its halves' circles fit them best: across either
    side of its minimum rotated rectangle, at a third, a half or two thirds."""
    rect = np.asarray(piece.minimum_rotated_rectangle.exterior.coords)[:4]
    best: list[Polygon] = []
    best_score = math.inf
    for e in (rect[1] - rect[0], rect[2] - rect[1]):
        # the same direction whichever way the rectangle's corners run
        angle = round(math.degrees(math.atan2(e[1], e[0])) % 180.0, 6)
        for at in (0.5, 1.0 / 3.0, 2.0 / 3.0):
            parts = _split(piece, at, angle)
            if len(parts) < 2:
                continue
            score = max(_circle_error(*_enclosing(p), p) for p in parts)
            if score < best_score - 1e-9:
                best, best_score = parts, score
    return best


def cover_polygon(poly: Polygon | MultiPolygon, tol: float = COVER_TOL,
                  max_radius: float = MAX_CIRCLE_RADIUS,
                  max_circles: int = MAX_CIRCLES) -> tuple[list[tuple[float, float, float]], float]:
    """Circles (x, y, r) [m] whose union contains ``poly``, and the covering error [m].

    One minimum enclosing circle per piece; the worst piece is halved while its
    circle strays more than ``tol`` from it or is wider than ``max_radius``.
    """
    poly = shapely.normalize(poly.simplify(1e-6))  # as _cut does, for polygons from elsewhere
    pieces = [g for g in getattr(poly, "geoms", [poly]) if g.area > 1e-9]
    circles = [_enclosing(p) for p in pieces]
    errors = [_circle_error(*c, p) for c, p in zip(circles, pieces, strict=True)]
    while len(pieces) < max_circles:
        worst = max(range(len(pieces)), key=lambda k: (circles[k][2] > max_radius, errors[k]))
        if errors[worst] <= tol and circles[worst][2] <= max_radius:
            break
        halves = _halves(pieces[worst])
        if len(pieces) - 1 + len(halves) > max_circles or len(halves) < 2:
            break
        del pieces[worst], circles[worst], errors[worst]
        for h in halves:
            pieces.append(h)
            circles.append(_enclosing(h))
            errors.append(_circle_error(*circles[-1], h))
    return sorted(circles), max(errors, default=0.0)


def _cut(mesh: trimesh.Trimesh, z: float) -> Polygon | MultiPolygon | None:
    """The mesh's cut by the plane at height z, as polygons in the xy plane.

    The cut's segments (``trimesh.intersections.mesh_plane``) are polygonized
    and united: a courtyard (a hole in the cut) is filled, which only makes
    the covering larger.
    """
    segments = trimesh.intersections.mesh_plane(mesh, plane_normal=[0.0, 0.0, 1.0],
                                                plane_origin=[0.0, 0.0, z])
    # rounded so the same outline at two heights gives the same polygon
    if len(segments) == 0:
        return None
    lines = shapely.linestrings(np.round(segments[:, :, :2], 9))
    polys = shapely.get_parts(shapely.polygonize(lines))
    if len(polys) == 0:
        return None
    # collinear vertices (where the side triangles meet the plane) off, one vertex order:
    # the same outline at two heights is then the same polygon
    return shapely.normalize(shapely.union_all(polys).simplify(1e-6))


SLAB_INSET = 1e-6
"""The cuts bounding a slab's shadow are taken this far inside its faces [m] (a cut
exactly on a horizontal face of the mesh is ill-defined); the triangles clipped to
the slab cover the rest."""


def slab_shadow(mesh: trimesh.Trimesh, z_lo: float, z_hi: float) -> Polygon | MultiPolygon | None:
    """The part of ``mesh`` between heights z_lo and z_hi [m], projected onto the
    ground plane, as polygons in the xy plane (None where the slab misses the mesh).

    A vertical line through the solid inside the slab either meets its surface
    inside the slab (then it lies in the shadow of a triangle clipped to the slab)
    or crosses the whole slab inside it (then it lies in the cuts at both faces):
    the union of the two holds every section of the slab.
    """
    inset = min(SLAB_INSET, 0.25 * (z_hi - z_lo))
    parts = [p for p in (_cut(mesh, z_lo + inset), _cut(mesh, z_hi - inset)) if p is not None]
    tri = mesh.triangles
    inside = np.nonzero((tri[:, :, 2].max(axis=1) >= z_lo) & (tri[:, :, 2].min(axis=1) <= z_hi))[0]
    if len(inside):
        part = mesh.submesh([inside], append=True)
        part = trimesh.intersections.slice_mesh_plane(part, [0.0, 0.0, 1.0], [0.0, 0.0, z_lo])
        part = trimesh.intersections.slice_mesh_plane(part, [0.0, 0.0, -1.0], [0.0, 0.0, z_hi])
        if len(part.faces):
            shadows = shapely.polygons(np.round(part.triangles[:, :, :2], 9))
            parts += list(shadows[shapely.area(shadows) > 1e-12])
    if not parts:
        return None
    # as _cut does: collinear vertices off, one vertex order, so that a prism's slabs
    # give the same polygon
    return shapely.normalize(shapely.union_all(parts).simplify(1e-6))


def _encloses(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """The smallest circle enclosing circles a and b."""
    (ax, ay, ar), (bx, by, br) = a, b
    d = math.hypot(bx - ax, by - ay)
    if d + br <= ar:
        return a
    if d + ar <= br:
        return b
    r = 0.5 * (d + ar + br)
    f = (r - ar) / d
    return ax + f * (bx - ax), ay + f * (by - ay), r


def cover_mesh(mesh: trimesh.Trimesh, dz: float = GRID_DZ, tol: float = COVER_TOL,
               max_radius: float = MAX_CIRCLE_RADIUS) -> MeshCovering:
    """The stack of columns covering ``mesh`` (see the module's docstring)."""
    (x0, y0, z0), (x1, y1, z1) = mesh.bounds
    n = max(1, math.ceil((z1 - z0) / dz))
    step = (z1 - z0) / n
    # each slab's whole shadow: its column spans the slab and holds every section of it
    levels: list[tuple[float, float, list[tuple[float, float, float]]]] = []
    error = 0.0
    last: Polygon | MultiPolygon | None = None
    circles: list[tuple[float, float, float]] = []
    for k in range(n):
        poly = slab_shadow(mesh, z0 + k * step, z0 + (k + 1) * step)
        if poly is None:
            continue
        if last is None or not shapely.equals_exact(poly, last, tolerance=1e-7):  # prisms: once
            circles, err = cover_polygon(poly, tol, max_radius)
            error = max(error, err)
        last = poly
        levels.append((float(z0 + k * step), float(z0 + (k + 1) * step), circles))

    columns: list[Column] = []
    open_: list[tuple[float, float, float]] = []
    lo = hi = 0.0
    first: list[tuple[float, float, float]] = []

    def close() -> None:
        columns.extend(Column(x, y, r, lo, hi) for x, y, r in open_)

    for z_lo, z_hi, circles in levels:
        if open_ and z_lo - hi < 1e-9 and len(circles) == len(first) and all(
                math.hypot(c[0] - f[0], c[1] - f[1]) + abs(c[2] - f[2]) <= MERGE_TOL
                for c, f in zip(circles, first, strict=True)):
            open_ = [_encloses(o, c) for o, c in zip(open_, circles, strict=True)]
            hi = z_hi
            continue
        close()
        open_, first, lo, hi = list(circles), list(circles), z_lo, z_hi
    close()
    corners = np.array(mesh.triangles, dtype=float)
    corners.flags.writeable = False
    return MeshCovering(tuple(columns), error, bool(mesh.is_watertight),
                        (tuple(float(v) for v in mesh.bounds[0]), tuple(float(v) for v in mesh.bounds[1])),  # type: ignore[arg-type]
                        Facets(corners))


@lru_cache(maxsize=64)
def _loaded(path: str, mtime_ns: int, size: int, label: str) -> trimesh.Trimesh:
    return load_mesh(Path(path), label)


_COVERINGS: dict[str, MeshCovering] = {}
"""Coverings by the SHA-256 of the mesh file's bytes: a copy of a file is not covered again."""
_LAST_LOADED: dict[str, tuple[str, int, int, str]] = {}
"""Mesh name -> the key of the file version last covered under that name (for drawing)."""


def mesh_covering(name: str, directory: Path | Sequence[Path], field_name: str = "mesh") -> MeshCovering:
    """The covering of scenario mesh ``name``, computed once per file content."""
    path = resolve_mesh(name, directory, field_name)
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size, f"{field_name} ({name})")
    if st.st_size > MAX_MESH_BYTES:
        raise InvalidInput(key[3], f"is larger than {MAX_MESH_BYTES} bytes")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    cover = _COVERINGS.get(digest)
    if cover is None:
        cover = cover_mesh(_loaded(*key))
        if len(_COVERINGS) >= 64:
            _COVERINGS.pop(next(iter(_COVERINGS)))
        _COVERINGS[digest] = cover
    _LAST_LOADED[name] = key
    return cover


def loaded_mesh(name: str) -> trimesh.Trimesh | None:
    """The mesh last covered under ``name`` (for the viewer to draw), None if none
    was or its file can no longer be read."""
    key = _LAST_LOADED.get(name)
    if key is None:
        return None
    try:
        return _loaded(*key)
    except (InvalidInput, OSError):
        return None


MESH_FOLDER = "meshes"
"""Uploaded meshes live in this folder of the scenarios folder."""


def save_mesh(name: str, content: bytes, directory: Path,
              max_bytes: int = MAX_MESH_BYTES) -> tuple[Path, bool]:
    """Check and write mesh ``content`` as ``<directory>/meshes/<name>``, atomically.

    ``name`` is a plain file name with a mesh suffix. The bytes are loaded and
    covered first (:func:`load_mesh`, :func:`cover_mesh`): a file that fails
    is refused and the old one, if any, stays whole. Returns (path, created).
    """
    from .core import check_name
    from .files import write_atomically

    check_name(name, "name")
    suffix = Path(name).suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InvalidInput("name", f"must end in one of {', '.join(MESH_SUFFIXES)}")
    if not content:
        raise InvalidInput("body", "is empty: send the mesh file's bytes")
    if len(content) > max_bytes:
        raise InvalidInput("body", f"is larger than {max_bytes} bytes")
    folder = directory / MESH_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    created = not path.exists()
    # the temporary file keeps the mesh's suffix: trimesh reads the format from it
    write_atomically(path, content, suffix=suffix,
                     check=lambda tmp: cover_mesh(load_mesh(tmp, f"{MESH_FOLDER}/{name}")))
    return path, created


def obstacle_body(ob: Obstacle) -> tuple[np.ndarray, np.ndarray] | None:
    """The real shape of a cylinder or mesh obstacle, relative to its ``position``
    (its gizmo), as (vertices (n, 3), faces (m, 3)); None for a sphere.

    A mesh is drawn from its file as the guidance loaded it; if the file can no
    longer be read, the stack of cylinders covering it is drawn instead.
    """
    if ob.shape == "cylinder":
        body = trimesh.creation.cylinder(radius=ob.radius, height=ob.height, sections=32)
        body.apply_translation((0.0, 0.0, 0.5 * ob.height))
    elif ob.shape == "mesh":
        loaded = loaded_mesh(ob.mesh)
        if loaded is not None:
            body = loaded.copy()
        else:
            parts = []
            for col in ob.columns:
                part = trimesh.creation.cylinder(radius=col.radius, height=col.z_hi - col.z_lo, sections=24)
                part.apply_translation((col.x, col.y, 0.5 * (col.z_lo + col.z_hi)))
                parts.append(part)
            body = trimesh.util.concatenate(parts)
        body.apply_scale(ob.scale)
        body.apply_transform(trimesh.transformations.rotation_matrix(ob.yaw, (0.0, 0.0, 1.0)))
    else:
        return None
    return np.asarray(body.vertices, dtype=np.float32), np.asarray(body.faces, dtype=np.uint32)
