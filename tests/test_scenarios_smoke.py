"""Every file in scenarios/ loads and runs to an outcome."""

from __future__ import annotations

import pytest
from conftest import SCENARIOS

from quadavoid_app.core import simulate
from quadavoid_app.scenario_io import load_scenario


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.json")), ids=lambda p: p.stem)
def test_scenario_loads_and_runs(path):
    sc = load_scenario(str(path))
    assert sc.name == path.stem
    r = simulate(sc)
    assert r.outcome is not None
    assert r.min_clearance >= -0.01
