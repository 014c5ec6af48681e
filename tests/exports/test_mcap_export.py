"""The MCAP export read back with the ``mcap`` reader: schemas, counts, poses, events."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from conftest import SCENARIOS, drifting_scenario
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from quadavoid_app.core.simulate import simulate
from quadavoid_app.mcap_export import TOPICS, VEHICLE_TOPICS, write_mcap
from quadavoid_app.scenario_io import load_scenario

PER_SAMPLE = ("/tf", "/guidance", "/vehicle/pose", "/vehicle/state", "/vehicle/distance")


def read(path: Path) -> tuple[dict, dict[str, list]]:
    """The file's channels (topic -> (schema name, encoding, count)) and its decoded
    messages by topic, as (log time [ns], message)."""
    messages: dict[str, list] = {}
    protobuf = DecoderFactory()
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {ch.topic: (summary.schemas[ch.schema_id].name, ch.message_encoding,
                               summary.statistics.channel_message_counts.get(cid, 0))
                    for cid, ch in summary.channels.items()}
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                decoded = json.loads(message.data)
            else:
                decoded = protobuf.decoder_for(channel.message_encoding, schema)(message.data)
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return channels, messages


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    sc = load_scenario(str(SCENARIOS / "paper-single-left.json"))
    result = simulate(sc)
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    counts = write_mcap(path, sc, result.trajectory, result.events)
    return sc, result, path, counts


def test_every_channel_has_its_foxglove_schema_and_a_count_per_logged_sample(paper):
    sc, result, path, counts = paper
    channels, messages = read(path)
    expected = {**TOPICS, **{f"/vehicle/{k}": v for k, v in VEHICLE_TOPICS.items()}}
    assert {t: c[0] for t, c in channels.items()} == expected
    assert channels["/vehicle/state"][1] == "json" and channels["/tf"][1] == "protobuf"
    n = len(result.trajectory)
    # one sample per 1/log_rate of simulated time, from 0 to the end
    assert n == round(result.end_time * sc.sim.log_rate) + 1
    for topic in PER_SAMPLE:
        assert channels[topic][2] == n == len(messages[topic]) == counts[topic]
    assert channels["/scene"][2] == 1  # the obstacles are at rest: the scene once
    assert channels["/trail"][2] == math.ceil(n / round(sc.sim.log_rate))  # once a second
    assert channels["/events"][2] == len(result.events)


def test_poses_and_transforms_are_the_trajectory_on_simulation_time(paper):
    _, result, path, _ = paper
    _, messages = read(path)
    traj = result.trajectory
    for k, ((t_pose, pose), (t_tf, tf)) in enumerate(zip(messages["/vehicle/pose"],
                                                          messages["/tf"], strict=True)):
        t = traj.t[k]
        assert t_pose == t_tf == round(t * 1e9)
        assert pose.timestamp.seconds * 1_000_000_000 + pose.timestamp.nanos == round(t * 1e9)
        assert tf.parent_frame_id == "world" and tf.child_frame_id == "vehicle"
        for got in (pose.pose.position, tf.translation):
            assert abs(got.x - traj.raw("x")[k]) <= 1e-9
            assert abs(got.y - traj.raw("y")[k]) <= 1e-9
            assert abs(got.z - traj.raw("z")[k]) <= 1e-9
        q = tf.rotation
        assert math.isclose(q.w ** 2 + q.x ** 2 + q.y ** 2 + q.z ** 2, 1.0, rel_tol=1e-12)
        # the Z-Y-X angles of the rotation are the logged roll, pitch and yaw
        roll = math.atan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x ** 2 + q.y ** 2))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (q.w * q.y - q.z * q.x))))
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))
        for got, name in ((roll, "roll"), (pitch, "pitch"), (yaw, "yaw")):
            want = traj.raw(name)[k]
            assert abs(math.remainder(got - want, 2 * math.pi)) <= 1e-9


def test_numbers_for_plots_and_the_events_match_the_run(paper):
    _, result, path, _ = paper
    _, messages = read(path)
    traj = result.trajectory
    states = [m for _, m in messages["/vehicle/state"]]
    assert [s["speed"] for s in states] == pytest.approx(list(traj.raw("speed")), abs=1e-12)
    assert [s["mode"] for s in states] == traj.column("mode")
    alphas = [s["alpha"] for s in states]
    assert any(a is not None for a in alphas)  # alpha plotted while an obstacle is in view
    first = next(k for k, a in enumerate(alphas) if a is not None)
    assert alphas[first] == pytest.approx(math.degrees(traj.raw("alpha")[first]), abs=1e-9)
    distances = [m for _, m in messages["/vehicle/distance"]]
    assert [d["O1"] for d in distances] == pytest.approx(list(traj.distances[:, 0]), abs=1e-12)
    events = messages["/events"]
    assert [t for t, _ in events] == [round(e.t * 1e9) for e in result.events]
    assert [m.message.split()[0] for _, m in events] == [e.type for e in result.events]
    activate = next(m for (_, m), e in zip(events, result.events, strict=True) if e.type == "activate")
    assert "O1" in activate.message and ("left" in activate.message or "right" in activate.message)


def test_the_scene_has_the_obstacle_its_boundary_the_target_and_cones_by_state(paper):
    sc, result, path, _ = paper
    _, messages = read(path)
    ((_, scene),) = messages["/scene"]
    by_id = {e.id: e for e in scene.entities}
    ob = sc.obstacles[0]
    body, boundary = by_id[f"obstacle/{ob.id}"].spheres
    assert body.size.x == pytest.approx(2 * ob.radius) and boundary.size.x == pytest.approx(
        2 * (ob.radius + sc.vehicle.radius))
    assert boundary.color.a < 1.0  # translucent
    assert by_id["target"].spheres[0].pose.position.x == pytest.approx(sc.target[0])
    assert by_id["vehicle/body"].frame_locked and by_id["vehicle/body"].frame_id == "vehicle"
    cones = [m.entities[0] for _, m in messages["/guidance"]]
    drawn = [c.lines[0] for c in cones if c.lines]
    assert drawn and all(len(line.points) == 4 for line in drawn)  # two tangent lines
    tracked = {(round(c.r, 2), round(c.g, 2)) for line in drawn for c in line.colors}
    assert len(tracked) == 2  # in view (detected) and the one the guidance is on
    # the tangent lines touch the boundary circle: distance from centre to tip = R
    line = drawn[len(drawn) // 2]
    tip = line.points[1]
    R = ob.radius + sc.vehicle.radius
    assert math.hypot(tip.x - ob.position[0], tip.y - ob.position[1]) == pytest.approx(R, abs=1e-9)


def test_the_file_is_what_foxglove_reads(paper):
    """What Foxglove's reader relies on, checked without it: an indexed file (a summary
    with chunk indexes and statistics, so that a player seeks), each channel's message
    encoding matching its schema's (protobuf with a FileDescriptorSet that defines the
    schema's message, JSON with a JSON Schema), and on each channel log times that never
    go back, equal to the messages' own timestamps."""
    import json as _json

    from google.protobuf import descriptor_pb2
    from mcap.reader import make_reader

    _, _, path, _ = paper
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes and summary.statistics.message_count > 0
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            if ch.message_encoding == "protobuf":
                assert schema.encoding == "protobuf", ch.topic
                files = descriptor_pb2.FileDescriptorSet.FromString(schema.data).file
                names = {f"{fd.package}.{m.name}" for fd in files for m in fd.message_type}
                assert schema.name in names, ch.topic
            else:
                assert (ch.message_encoding, schema.encoding) == ("json", "jsonschema"), ch.topic
                assert _json.loads(schema.data)["type"] == "object", ch.topic
        last: dict[str, int] = {}
        protobuf = DecoderFactory()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert message.log_time >= last.get(channel.topic, 0), channel.topic
            last[channel.topic] = message.log_time
            if channel.message_encoding == "protobuf":
                decoded = protobuf.decoder_for("protobuf", schema)(message.data)
                stamp = getattr(decoded, "timestamp", None)
                if stamp is not None and decoded.HasField("timestamp"):
                    assert stamp.seconds * 10**9 + stamp.nanos == message.log_time, channel.topic


def test_a_moving_obstacle_moves_in_the_scene(tmp_path):
    sc = drifting_scenario()
    result = simulate(sc)
    path = tmp_path / "moving.mcap"
    write_mcap(path, sc, result.trajectory, result.events)
    channels, messages = read(path)
    n = len(result.trajectory)
    assert channels["/scene"][2] == n  # the scene at every sample while something moves
    positions = result.trajectory.obstacle_positions
    for k, (_, scene) in enumerate(messages["/scene"]):
        by_id = {e.id: e for e in scene.entities}
        got = by_id["obstacle/drifter"].spheres[0].pose.position
        assert abs(got.x - positions[k, 0, 0]) <= 1e-9 and abs(got.y - positions[k, 0, 1]) <= 1e-9
        post = by_id["obstacle/post"].cylinders[0]
        assert post.size.z == pytest.approx(20.0) and post.pose.position.z == pytest.approx(10.0)


def test_run_out_mcap_from_the_command_line(tmp_path, capsys):
    from quadavoid_app.cli import main

    out = tmp_path / "run.mcap"
    assert main(["run", "paper-single-left", "--scenarios", str(SCENARIOS), "--out", str(out)]) == 0
    capsys.readouterr()
    channels, _ = read(out)
    assert channels["/tf"][0] == "foxglove.FrameTransform" and channels["/tf"][2] > 100


def test_the_api_exports_a_stored_run_and_the_live_session_with_its_ghost(tmp_path, scenario_dir):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient

    from quadavoid_app.api import create_app
    from quadavoid_app.session import LiveSession
    from quadavoid_app.store import RunStore

    session = LiveSession(load_scenario("paper-single-left", scenario_dir))
    store = RunStore.open(tmp_path / "data")
    app = create_app(session, scenario_dir=scenario_dir, store=store)
    with TestClient(app, base_url="http://127.0.0.1") as client:
        run = client.post("/api/runs", json={"name": "paper-single-left"}).json()
        r = client.get(f"/api/runs/{run['id']}/export", params={"format": "mcap"})
        assert r.status_code == 200, r.text
        assert r.headers["content-disposition"].endswith('.mcap"')
        (tmp_path / "run.mcap").write_bytes(r.content)
        channels, messages = read(tmp_path / "run.mcap")
        assert channels["/events"][2] == len(run["events"])
        assert [m.message.split()[0] for _, m in messages["/events"]] == [
            e["type"] for e in run["events"]]
        assert client.get(f"/api/runs/{run['id']}/export", params={"format": "csv"}).status_code == 422
        # the live session: the vehicle and a ghost flying another law, each its own frame
        client.put("/api/session/ghost", json={"law": "apf"})
        client.post("/api/session/step", json={"periods": 400})
        live = client.get("/api/session/export", params={"format": "mcap"})
        assert live.status_code == 200, live.text
        (tmp_path / "live.mcap").write_bytes(live.content)
        channels, messages = read(tmp_path / "live.mcap")
    store.close()
    mine, ghost = session.trajectory(), session.ghost_trajectory()
    assert channels["/vehicle/pose"][2] == len(mine) and channels["/ghost/pose"][2] == len(ghost)
    assert channels["/tf"][2] == len(mine) + len(ghost)
    assert {m.child_frame_id for _, m in messages["/tf"]} == {"vehicle", "ghost"}
    last = messages["/ghost/pose"][-1][1].pose.position
    assert abs(last.x - ghost.raw("x")[-1]) <= 1e-9 and abs(last.y - ghost.raw("y")[-1]) <= 1e-9


def test_mesh_obstacles_are_triangle_lists_and_their_columns_boundary_cylinders(tmp_path):
    from dataclasses import replace

    sc = load_scenario(str(SCENARIOS / "city-block.json"))
    sc = replace(sc, sim=replace(sc.sim, duration=1.0))
    meshes = [ob for ob in sc.obstacles if ob.shape == "mesh"]
    assert meshes
    result = simulate(sc)
    write_mcap(tmp_path / "city.mcap", sc, result.trajectory, result.events)
    _, messages = read(tmp_path / "city.mcap")
    ((_, scene),) = messages["/scene"]
    by_id = {e.id: e for e in scene.entities}
    for ob in meshes:
        entity = by_id[f"obstacle/{ob.id}"]
        (tri,) = entity.triangles
        assert len(tri.points) % 3 == 0 and len(tri.points) >= 12
        assert len(entity.cylinders) == len(ob.columns)  # one boundary per covering column


def test_a_batch_writes_its_worst_runs_as_mcap(tmp_path, capsys):
    from quadavoid_app.cli import main

    batch = tmp_path / "batch.json"
    batch.write_text(json.dumps({"base": "paper-single-left", "overrides": {"sim.duration": 8},
                                 "random": {"fields": 3, "obstacles": [1, 2], "radius": [0.5, 1.0]}}))
    out = tmp_path / "worst"
    code = main(["batch", str(batch), "--scenarios", str(SCENARIOS), "--mcap", str(out),
                 "--worst", "2", "--no-progress", "--no-oracle", "--out", str(tmp_path / "r.csv")])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    files = sorted(out.glob("run-*.mcap"))
    assert len(files) == 2 and str(files[0]) in cap.out
    import csv

    with (tmp_path / "r.csv").open() as f:
        end = {int(r["run"]): float(r["end_time"]) for r in csv.DictReader(f)}
    for path in files:  # the run flown again: one sample per 1/50 s up to its end
        channels, _ = read(path)
        run = int(path.name.split("-")[1])
        assert channels["/tf"][2] == round(end[run] * 50) + 1
