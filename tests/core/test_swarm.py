"""Several vehicles in one scene: the file form, its bad inputs, and the coupled kernel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid_app.core import Fleet, Outcome, simulate, simulate_scene, swarm
from quadavoid_app.core import layout as L
from quadavoid_app.core.bounds import MAX_VEHICLES
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict, scenario_to_dict


def circle(n: int, radius: float = 10.0, **controller: object) -> dict:
    """An antipodal swap: n vehicles on a circle, each bound for the opposite point."""
    vehicles = []
    for k in range(n):
        a = 2.0 * math.pi * k / n
        vehicles.append({"id": f"V{k}", "start": [radius * math.cos(a), radius * math.sin(a), 10.0],
                         "target": [-radius * math.cos(a), -radius * math.sin(a), 10.0]})
    return {"name": f"swap-{n}", "vehicles": vehicles, "obstacles": [],
            "controller": {"law": "thanh2018-relative"} | dict(controller), "sim": {"duration": 60.0}}


def head_on(**controller: object) -> dict:
    return {"name": "pair", "obstacles": [], "controller": dict(controller),
            "vehicles": [{"id": "A", "start": [0, 0, 10], "target": [16, 0, 10]},
                         {"id": "B", "start": [16, 0.3, 10], "target": [0, 0.3, 10]}],
            "sim": {"duration": 30.0}}


# --- the file form and its bad inputs --------------------------------------------------


def test_vehicles_round_trip_through_the_file_form() -> None:
    data = circle(3)
    data["vehicles"][1]["controller"] = {"cruise_speed": 1.5}
    data["vehicles"][2]["start"] = {"position": [1.0, -7.0, 10.0], "speed": 0.5}
    sc = scenario_from_dict(data)
    assert [v.id for v in sc.vehicles] == ["V0", "V1", "V2"]
    assert sc.vehicles[1].controller.cruise_speed == 1.5
    assert sc.vehicles[0].controller is None
    assert sc.vehicles[2].start_speed == 0.5
    again = scenario_from_dict(scenario_to_dict(sc))
    assert again == sc
    flights = sc.flights()
    assert [f.vehicle_id for f in flights] == ["V0", "V1", "V2"]
    assert flights[1].controller.cruise_speed == 1.5
    assert flights[0].controller.cruise_speed == sc.controller.cruise_speed


@pytest.mark.parametrize("change, field", [
    (lambda d: d["vehicles"][2].update(id="V0"), "vehicles[2].id"),
    (lambda d: d["vehicles"][1].update(start=[10.2, 0.1, 10.0]), "vehicles[1].start.position"),
    (lambda d: d["vehicles"][2].update(target=[-10.0, 0.4, 10.0]), "vehicles[2].target.position"),
    (lambda d: d["obstacles"].append({"id": "O1", "position": [10.0, 0.0, 10.0], "radius": 1.0}),
     "vehicles[0].start.position"),
    (lambda d: d["obstacles"].append({"id": "O1", "position": [0.0, -10.0, 10.0], "radius": 1.0}),
     "vehicles[1].target.position"),
    (lambda d: d["vehicles"][1].update(controller={"k1": -1.0}), "vehicles[1].controller.k1"),
    (lambda d: d["vehicles"][1].update(controller={"nonsense": 1}), "vehicles[1].controller.nonsense"),
    (lambda d: d.update(start={"position": [0, 0, 10]}), "vehicles"),
    (lambda d: d["controller"].update(reciprocity="half"), "controller.reciprocity"),
    (lambda d: d.update(vehicles=[]), "vehicles"),
])
def test_bad_vehicles_name_their_field(change, field) -> None:
    data = circle(4)
    change(data)
    with pytest.raises(InvalidInput) as err:
        scenario_from_dict(data)
    assert err.value.field == field, err.value


def test_more_vehicles_than_the_limit_are_refused() -> None:
    data = circle(MAX_VEHICLES + 1, radius=200.0)
    with pytest.raises(InvalidInput) as err:
        scenario_from_dict(data)
    assert err.value.field == "vehicles"
    assert str(MAX_VEHICLES) in err.value.message


def test_one_form_or_the_other_is_required() -> None:
    with pytest.raises(InvalidInput) as err:
        scenario_from_dict({"name": "x", "target": {"position": [1, 1, 1]}, "obstacles": []})
    assert err.value.field == "start"


# --- the coupled kernel ----------------------------------------------------------------


def test_a_head_on_pair_avoids_each_other_and_both_arrive() -> None:
    res = simulate_scene(scenario_from_dict(head_on(law="thanh2018-relative")), log=False)
    assert res.outcome == Outcome.ARRIVED
    assert [r.vehicle for r in res.vehicles] == ["A", "B"]
    assert 0.0 < res.min_separation < 8.0
    # each saw the other, by its id
    for me, other in (("A", "B"), ("B", "A")):
        seen = [e for e in next(r for r in res.vehicles if r.vehicle == me).events if e.type == "detect"]
        assert seen and seen[0].obstacle == other


def test_a_contact_is_a_collision_of_both_naming_the_other() -> None:
    # B moves half a metre and stops on A's line; A flies a potential field without
    # repulsion, no barrier and no safety layer, straight through where B stands (a mover
    # in sight would draw the step aside and the dodge: a vehicle at rest draws neither)
    data = head_on(law="apf", apf_repulsion=1e-9, safety="off", barrier_rate=100.0)
    data["vehicles"][1].update(start=[8, 0.3, 10], target=[8.5, 0.3, 10])
    sc = scenario_from_dict(data)
    res = simulate_scene(sc, log=False)
    a, b = res.vehicles
    assert a.outcome == b.outcome == Outcome.COLLIDED
    hit_a = [e for e in a.events if e.type == "collision"]
    hit_b = [e for e in b.events if e.type == "collision"]
    assert hit_a[0].obstacle == "B" and hit_b[0].obstacle == "A"
    assert hit_a[0].t == hit_b[0].t
    assert res.outcome == Outcome.COLLIDED
    assert res.first_collision()["with"] in ("A", "B")
    assert res.min_separation < 0.0
    d = res.to_dict()
    assert d["collided"] == ["A", "B"] and d["makespan"] is None


def test_vehicles_alone_in_their_scenes_fly_as_single_runs() -> None:
    """A fleet of scenes of one flies each exactly as simulate() does, and a scene of
    several beside them leaves them so (the coupled path flies a scene of one alone)."""
    one = load_scenario("paper-single-left")
    alone = simulate(one, log=False)
    fleet = Fleet([one, scenario_from_dict(head_on(law="vo")), one], halt=True, log=False)
    assert fleet.swarm
    fleet.run()
    for s in (0, 2):
        m = fleet.scene_metrics(s)
        assert m["outcome"] == alone.outcome.value
        assert m["arrival_time"] == alone.arrival_time
        assert m["min_clearance"] == alone.min_clearance
        assert m["path_length"] == alone.path_length
    pair = fleet.scene_metrics(1)
    assert pair["n_vehicles"] == 2 and pair["n_arrived"] == 2


def test_lockstep_both_see_the_same_instant() -> None:
    """Swapping the order of two mirror-image vehicles mirrors their results exactly: each
    reads the other's state at the same instant, whichever is updated first."""
    data = head_on(law="thanh2018-relative")
    data["vehicles"][1]["start"] = [16, 0, 10]
    data["vehicles"][1]["target"] = [0, 0, 10]
    data["vehicles"][0]["start"] = [0, 0.5, 10]
    data["vehicles"][0]["target"] = [16, 0.5, 10]
    first = simulate_scene(scenario_from_dict(data), log=False)
    data["vehicles"].reverse()
    second = simulate_scene(scenario_from_dict(data), log=False)
    by_id = {r.vehicle: r for r in second.vehicles}
    for r in first.vehicles:
        assert by_id[r.vehicle].arrival_time == r.arrival_time
        assert by_id[r.vehicle].path_length == r.path_length


@pytest.mark.parametrize("reciprocity", ["reciprocal", "full"])
def test_an_eight_vehicle_swap_arrives_without_contact(reciprocity: str) -> None:
    res = simulate_scene(scenario_from_dict(circle(8, reciprocity=reciprocity)), log=False)
    assert res.outcome == Outcome.ARRIVED, res.to_dict()["first_collision"]
    assert res.min_separation > 0.0


def test_reciprocity_changes_the_relative_law_among_vehicles_only() -> None:
    recip = simulate_scene(scenario_from_dict(circle(4, reciprocity="reciprocal")), log=False)
    full = simulate_scene(scenario_from_dict(circle(4, reciprocity="full")), log=False)
    assert [r.path_length for r in recip.vehicles] != [r.path_length for r in full.vehicles]
    one = load_scenario("paper-single-left")
    from dataclasses import replace
    other = replace(one, controller=replace(one.controller, reciprocity="full"))
    assert simulate(one, log=False).path_length == simulate(other, log=False).path_length


def test_a_grid_finds_the_neighbours_of_a_large_scene() -> None:
    """Beyond GRID_FROM vehicles each holds NEIGHBOURS slots, filled from the grid with
    the vehicles within reach: here rows of vehicles 4 m apart on a line, each of which
    sees those within D_detect and both radii, and no other."""
    n = swarm.GRID_FROM + 8
    vehicles = [{"id": f"V{k}", "start": [4.0 * k, 0.0, 10.0], "target": [4.0 * k, 30.0, 10.0]}
                for k in range(n)]
    sc = scenario_from_dict({"name": "line", "vehicles": vehicles, "obstacles": [],
                             "controller": {"law": "vo"}, "sim": {"duration": 0.5}})
    fleet = Fleet([sc], halt=True, log=False)
    assert fleet.VEH[0, swarm.V_NSLOT] == swarm.NEIGHBOURS
    fleet.advance(1)  # the first guidance update fills the slots
    reach = sc.controller.d_detect + 2 * sc.vehicle.radius
    for i in range(n):
        held = sorted(int(o) for o in fleet.VOCC[i] if o >= 0)
        expect = [k for k in range(n) if k != i and abs(k - i) * 4.0 <= reach]
        assert held == expect
        s0 = int(fleet.VEH[i, swarm.V_SLOT0])
        for k, o in enumerate(fleet.VOCC[i]):
            if o >= 0:
                # where it was at the update, one physics step before now
                assert abs(fleet.OBS[i, s0 + k, L.OB_X] - fleet.X[o, L.X_X]) < 0.01
    res = simulate_scene(sc, log=False)
    assert res.outcome in (Outcome.ARRIVED, Outcome.TIMEOUT)


def test_trajectories_name_the_vehicle_and_the_other_in_focus() -> None:
    res = simulate_scene(scenario_from_dict(head_on(law="thanh2018-relative")))
    a = res.vehicles[0].trajectory
    assert a.vehicle == "A" and a.vehicle_ids == ("A", "B")
    focus = set(a.column("obstacle"))
    assert "B" in focus
    assert np.all(np.isfinite(a.raw("x")))


# --- the command line, the exports and the API -------------------------------------------


def test_cli_runs_a_scene_and_exports_one_file_for_all(tmp_path, capsys) -> None:
    import csv
    import json

    from quadavoid_app.cli import main

    path = tmp_path / "pair.json"
    path.write_text(json.dumps(head_on(law="thanh2018-relative")))
    out = tmp_path / "pair.csv"
    assert main(["run", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "2 of 2 vehicles arrived" in text and "least separation" in text
    rows = list(csv.DictReader(out.open()))
    assert {r["vehicle"] for r in rows} == {"A", "B"}
    assert {r["law"] for r in rows} == {"thanh2018-relative"}
    assert "B" in {r["obstacle"] for r in rows if r["vehicle"] == "A"}
    assert main(["run", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["outcome"] == "arrived" and d["n_vehicles"] == 2
    assert [v["vehicle"] for v in d["vehicles"]] == ["A", "B"]
    assert {e["vehicle"] for e in d["events"]} == {"A", "B"}
    assert main(["run", str(path), "--plot", str(tmp_path)]) != 0
    assert "--plot: draws one vehicle's run" in capsys.readouterr().err


def test_mcap_of_a_scene_has_each_vehicle_under_its_own_frame(tmp_path) -> None:
    from exports.test_mcap_export import read

    from quadavoid_app.mcap_export import write_scene_mcap

    sc = scenario_from_dict(head_on(law="vo"))
    res = simulate_scene(sc)
    path = tmp_path / "pair.mcap"
    counts = write_scene_mcap(path, sc, res)
    channels, messages = read(path)
    for r in res.vehicles:
        n = len(r.trajectory)
        for name in ("pose", "state", "distance"):
            assert channels[f"/vehicle/{r.vehicle}/{name}"][2] == n == counts[f"/vehicle/{r.vehicle}/{name}"]
    frames = {m.child_frame_id for _, m in messages["/tf"]}
    assert frames == {"vehicle/A", "vehicle/B"}
    scene = messages["/scene"][0][1]
    ids = {e.id for e in scene.entities}
    assert {"target/A", "target/B", "vehicle/A/body", "vehicle/B/body"} <= ids
    names = {m.name for _, m in messages["/events"]}
    assert names == {"vehicle/A", "vehicle/B"}
    # the last pose of each is where its trajectory ends
    last = {r.vehicle: r.trajectory.samples[-1] for r in res.vehicles}
    for vid, sample in last.items():
        pose = messages[f"/vehicle/{vid}/pose"][-1][1].pose.position
        assert math.isclose(pose.x, sample[L.LG_X]) and math.isclose(pose.y, sample[L.LG_Y])


def test_api_runs_a_scene_and_serves_its_trajectories(tmp_path, scenario_dir) -> None:
    import csv
    import io
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient

    from quadavoid_app.api import create_app
    from quadavoid_app.session import LiveSession
    from quadavoid_app.store import RunStore

    store = RunStore.open(tmp_path / "data")
    app = create_app(LiveSession(load_scenario("paper-single-left", scenario_dir)),
                     scenario_dir=scenario_dir, store=store, viewer_url="http://127.0.0.1:9")
    try:
        with TestClient(app, base_url="http://127.0.0.1") as c:
            r = c.post("/api/runs", json={"scenario": head_on(law="thanh2018-relative")})
            assert r.status_code == 201, r.text
            body = r.json()
            assert body["outcome"] == "arrived" and body["n_vehicles"] == 2
            assert [v["vehicle"] for v in body["vehicles"]] == ["A", "B"]
            run_id = body["id"]
            t = c.get(f"/api/runs/{run_id}/trajectory", params={"format": "csv"})
            assert t.status_code == 200
            rows = list(csv.DictReader(io.StringIO(t.text)))
            assert {row["vehicle"] for row in rows} == {"A", "B"}
            j = c.get(f"/api/runs/{run_id}/trajectory", params={"rate": 10}).json()
            assert j["vehicles"] == ["A", "B"] and j["columns"][-2:] == ["vehicle", "law"]
            assert j["samples"] == len(j["rows"]) == len(j["distances"])
            m = c.get(f"/api/runs/{run_id}/export")
            assert m.status_code == 200 and m.content[:5] == b"\x89MCAP"
            bad = head_on()
            bad["vehicles"][1]["id"] = "A"
            r = c.post("/api/runs", json={"scenario": bad})
            assert r.status_code == 422
            assert "vehicles[1].id" in r.text
    finally:
        store.close()


# --- ORCA -------------------------------------------------------------------------------


def test_orca_lines_touch_the_velocity_obstacle_with_the_outward_normal() -> None:
    """u carries the relative velocity onto the boundary of the truncated cone (horizon
    5 s), and n points out of it there: a step along n leaves it, a step against enters."""
    from quadavoid_app.core.guidance.laws import orca_line, vo_time_to_collision

    rng = np.random.default_rng(3)
    checked = 0
    while checked < 300:
        dx, dy = rng.uniform(-10, 10, 2)
        r = rng.uniform(0.5, 3.0)
        if dx * dx + dy * dy <= r * r:
            continue
        wx, wy = rng.uniform(-4, 4, 2)
        ux, uy, nx, ny = orca_line(dx, dy, wx, wy, r, 5.0, 0.01)
        assert math.isclose(math.hypot(nx, ny), 1.0)
        bx, by = wx + ux, wy + uy
        assert vo_time_to_collision(dx, dy, bx + 1e-4 * nx, by + 1e-4 * ny, r) > 5.0
        assert vo_time_to_collision(dx, dy, bx - 1e-4 * nx, by - 1e-4 * ny, r) <= 5.0
        checked += 1


@pytest.mark.parametrize("reciprocity", ["reciprocal", "full"])
def test_orca_swaps_eight_without_contact(reciprocity: str) -> None:
    res = simulate_scene(scenario_from_dict(circle(8, law="orca", reciprocity=reciprocity)),
                         log=False)
    assert res.outcome == Outcome.ARRIVED, res.to_dict()["first_collision"]
    assert res.min_separation > 0.0
