"""The viewer's trail stays bounded in a long live session: nodes and points are capped, the
oldest part is drawn coarser, and the trail still runs unbroken from the start to now."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import viser

from quadavoid_app.viewer.trail import TRAIL_CHUNK, TRAIL_MAX_CHUNKS, Trail, TrailUpdate


@pytest.fixture
def scene():
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server.scene
    server.stop()


def test_an_hour_of_trail_is_bounded_and_unbroken(scene):
    trail = Trail(scene)
    rate, hours = 50, 1.0
    n = int(rate * 3600 * hours)
    t = np.arange(n) / rate
    xyz = np.stack([np.cos(t / 60), np.sin(t / 60), np.full(n, 10.0)], axis=1) * [30, 30, 1]
    most_points = 0
    for start in range(0, n, 13):  # 0.25 s of samples per update, as the viewer sends them
        end = min(n, start + 13)
        trail.extend(TrailUpdate(xyz[start:end], ("cruise",) * (end - start), start == 0))
        most_points = max(most_points, trail.n_points)
    assert trail.n_samples == n
    assert len(trail._closed) <= TRAIL_MAX_CHUNKS
    assert most_points <= (TRAIL_MAX_CHUNKS + 1) * (TRAIL_CHUNK + 1)
    chunks = [x for x, _ in trail._closed_data] + [trail._xyz]
    assert np.allclose(chunks[0][0], xyz[0]) and np.allclose(chunks[-1][-1], xyz[-1])
    for a, b in zip(chunks, chunks[1:], strict=False):
        assert np.allclose(a[-1], b[0])  # no gap between chunks
    # the recent part keeps every sample
    assert np.allclose(trail._closed_data[-1][0], xyz[-len(trail._xyz) - TRAIL_CHUNK:-len(trail._xyz) + 1])


def test_a_restart_clears_the_trail(scene):
    trail = Trail(scene)
    xyz = np.zeros((5000, 3))
    xyz[:, 0] = np.arange(5000)
    trail.extend(TrailUpdate(xyz, ("avoid",) * 5000, True))
    assert trail._closed
    trail.extend(TrailUpdate(xyz[:3], ("cruise",) * 3, True))
    assert trail._closed == [] and trail.n_samples == 3 and trail.n_points == 3


def test_what_a_new_browser_is_sent_stays_bounded_over_hours():
    # viser keeps, for the browsers that connect later, the removal of every node name until the
    # name is added again: with a new name for each merged chunk, 1800 removals a simulated hour
    # piled up in the live process (its memory crept 1-2 MB an hour) and in each new browser's
    # first payload
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        kept = server._websock_server._broadcast_buffer.message_from_id  # what a new browser gets
        trail = Trail(server.scene)
        rate = 50
        t = np.arange(rate * 3600) / rate
        xyz = np.stack([np.cos(t / 60), np.sin(t / 60), np.full(len(t), 10.0)], axis=1) * [30, 30, 1]
        counts = []
        for _hour in range(2):
            for start in range(0, len(t), 13):
                trail.extend(TrailUpdate(xyz[start:start + 13], ("cruise",) * len(xyz[start:start + 13]),
                                         False))
            counts.append(len(kept))
        assert counts[1] == counts[0] <= 3 * TRAIL_MAX_CHUNKS, counts
    finally:
        server.stop()
