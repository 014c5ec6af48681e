"""Mesh obstacles: loading, checks, sections, covering, and flying among them."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import shapely
import trimesh
from conftest import ROOT, SCENARIOS
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import box as rect

from quadavoid_app.core import simulate
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_named_scenario, scenario_from_dict, scenario_to_dict
from quadavoid_app.shapes import COVER_TOL, cover_mesh, cover_polygon, load_mesh, resolve_mesh


def _box_mesh(tmp_path, extents=(4.0, 2.0, 6.0), name="box.stl"):
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation([0.0, 0.0, extents[2] / 2])
    path = tmp_path / "meshes" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    return path


def test_a_box_mesh_is_covered_as_its_analytic_rectangle(tmp_path):
    cover = cover_mesh(load_mesh(_box_mesh(tmp_path)))
    circles, err = cover_polygon(rect(-2.0, -1.0, 2.0, 1.0))
    assert len(cover.columns) == len(circles)
    for col, (x, y, r) in zip(cover.columns, circles, strict=True):
        assert (col.x, col.y, col.radius) == pytest.approx((x, y, r), abs=1e-6)
        assert (col.z_lo, col.z_hi) == pytest.approx((0.0, 6.0))
    assert cover.error == pytest.approx(err, abs=1e-6)


@settings(max_examples=25, deadline=None)
@given(w=st.floats(0.3, 12.0), h=st.floats(0.3, 12.0), angle=st.floats(0.0, 180.0))
def test_a_covering_contains_its_polygon_within_the_stated_error(w, h, angle):
    poly = shapely.affinity.rotate(rect(0.0, 0.0, w, h), angle)
    circles, err = cover_polygon(poly)
    union = shapely.union_all([shapely.Point(x, y).buffer(r + 1e-6, quad_segs=32) for x, y, r in circles])
    # a circle drawn as a 128-gon lies inside it by up to r (1 - cos(pi / 128)): 1 mm at r = 3 m
    assert union.buffer(0.01).contains(poly)
    a = np.linspace(0.0, 2.0 * np.pi, 360)
    stray = max(float(np.max(shapely.distance(shapely.points(x + r * np.cos(a), y + r * np.sin(a)), poly)))
                for x, y, r in circles)
    assert stray <= err + 0.02  # err bounds how far the covering strays from the polygon
    if len(circles) < 12:  # split until within tolerance, unless the budget ran out
        assert err <= COVER_TOL + 1e-9


def test_the_shipped_meshes_are_covered_closely():
    errors = {p.name: cover_mesh(load_mesh(p)).error for p in sorted((SCENARIOS / "meshes").iterdir())}
    assert set(errors) == {"block.stl", "l-building.stl", "tree.ply"}
    assert errors["block.stl"] < 0.5 and errors["tree.ply"] < 0.1 and errors["l-building.stl"] < 1.0


def test_the_shipped_meshes_are_the_example_s(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "03_city_meshes.py"), str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    for made in tmp_path.iterdir():
        shipped = SCENARIOS / "meshes" / made.name
        assert cover_mesh(load_mesh(made)) == cover_mesh(load_mesh(shipped))


def _scenario(mesh: str, **extra) -> dict:
    return {"name": "m", "start": {"position": [-6, 0, 3]}, "target": {"position": [8, 0, 3]},
            "obstacles": [{"id": "B1", "shape": "mesh", "mesh": mesh, "position": [1, 0.3, 0], **extra}]}


def test_a_mesh_scenario_loads_round_trips_and_is_avoided(tmp_path):
    _box_mesh(tmp_path)
    sc = scenario_from_dict(_scenario("meshes/box.stl", yaw_deg=30, scale=1.0), tmp_path)
    ob = sc.obstacles[0]
    assert ob.shape == "mesh" and len(ob.rows()) >= 1
    again = scenario_from_dict(json.loads(json.dumps(scenario_to_dict(sc))), tmp_path)
    assert again == sc
    r = simulate(sc)
    assert r.outcome.value == "arrived" and r.min_clearance >= 0.0
    assert [e.obstacle for e in r.events if e.type == "activate"] == ["B1"]


def test_flying_above_a_mesh_sees_nothing(tmp_path):
    _box_mesh(tmp_path)
    data = _scenario("meshes/box.stl")
    data["start"]["position"][2] = data["target"]["position"][2] = 7.0  # 1 m over its roof
    r = simulate(scenario_from_dict(data, tmp_path))
    assert [e.type for e in r.events] == ["arrive"]
    assert r.min_clearance == pytest.approx(1.0 - 0.35, abs=0.02)


@pytest.mark.parametrize("name", ["../box.stl", "/etc/passwd.stl", "meshes/../../x.stl",
                                  "meshes\\box.stl", "", "meshes/box.txt", "meshes/none.stl"])
def test_a_mesh_path_outside_the_scenarios_folder_is_refused(tmp_path, name):
    _box_mesh(tmp_path)
    (tmp_path.parent / "box.stl").write_bytes((tmp_path / "meshes" / "box.stl").read_bytes())
    with pytest.raises(InvalidInput) as exc:
        scenario_from_dict(_scenario(name), tmp_path)
    assert exc.value.field == "obstacles[0].mesh"


def test_a_symlink_out_of_the_folder_is_refused(tmp_path):
    outside = _box_mesh(tmp_path / "elsewhere")
    (tmp_path / "scen").mkdir()
    (tmp_path / "scen" / "out.stl").symlink_to(outside)
    with pytest.raises(InvalidInput, match="leaves the scenarios folder"):
        resolve_mesh("out.stl", tmp_path / "scen")


@pytest.mark.parametrize("content, why", [
    (b"solid nothing\nendsolid nothing\n", "no triangles"),
    (b"\x00\x01garbage" * 10, "could not be read|no triangles"),
])
def test_a_mesh_that_cannot_load_gets_one_clear_error_naming_the_file(tmp_path, content, why):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "bad.stl").write_bytes(content)
    with pytest.raises(InvalidInput, match=why) as exc:
        scenario_from_dict(_scenario("meshes/bad.stl"), tmp_path)
    assert "meshes/bad.stl" in str(exc.value)


def test_an_open_mesh_is_refused(tmp_path):
    mesh = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    mesh.update_faces(np.arange(len(mesh.faces)) > 1)  # two triangles gone: a hole
    (tmp_path / "meshes").mkdir()
    mesh.export(tmp_path / "meshes" / "open.stl")
    with pytest.raises(InvalidInput, match="not watertight"):
        scenario_from_dict(_scenario("meshes/open.stl"), tmp_path)


def test_mesh_fields_belong_to_meshes():
    data = _scenario("meshes/block.stl")
    data["obstacles"][0] = {"id": "O1", "position": [1, 0, 0], "radius": 1.0, "mesh": "meshes/block.stl"}
    with pytest.raises(InvalidInput) as exc:
        scenario_from_dict(data, SCENARIOS)
    assert exc.value.field == "obstacles[0].mesh"


def test_city_block_flies_through_without_touching():
    r = simulate(load_named_scenario("city-block", SCENARIOS))
    assert r.outcome.value == "arrived"
    assert r.min_clearance >= 0.0
    assert {e.obstacle for e in r.events if e.type == "activate"} >= {"block", "L1"}
    assert math.isfinite(r.path_length)


def test_a_mesh_is_detected_once_not_once_a_column():
    from quadavoid_app.session import LiveSession

    sc = load_named_scenario("city-block", SCENARIOS)
    r = simulate(sc)
    detects = [e.obstacle for e in r.events if e.type == "detect"]
    assert sorted(detects) == sorted(set(detects)) and set(detects) >= {"block", "L1"}
    session = LiveSession(sc)
    try:
        for _ in range(40):  # drained in small pieces, as the live session does
            session.step(50)
        live = [e.obstacle for e in session.state().events if e.type == "detect"]
        assert sorted(live) == sorted(set(live)) and set(live) >= {"block", "L1"}
    finally:
        session.stop()
