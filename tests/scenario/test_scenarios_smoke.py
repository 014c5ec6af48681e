"""Every file in scenarios/ loads and runs to an outcome."""

from __future__ import annotations

import pytest
from conftest import SCENARIOS

from quadavoid_app.core import simulate, simulate_scene
from quadavoid_app.scenario_io import load_scenario


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.json")), ids=lambda p: p.stem)
def test_scenario_loads_and_runs(path):
    sc = load_scenario(str(path))
    assert sc.name == path.stem
    if sc.vehicles:  # a scene of several vehicles: each to an outcome, none in contact
        scene = simulate_scene(sc, log=False)
        assert all(r.outcome is not None for r in scene.vehicles)
        assert min(r.min_clearance for r in scene.vehicles) >= -0.01
        return
    r = simulate(sc)
    assert r.outcome is not None
    assert r.min_clearance >= -0.01
