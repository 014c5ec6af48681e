"""Bad moving-obstacle and law input: strict types, a clear message naming the field."""

from __future__ import annotations

import pytest

from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import scenario_from_dict


def _scenario(obstacle, controller=None):
    d = {"name": "m", "start": {"position": [0, 0, 10]}, "target": {"position": [40, 0, 10]},
         "obstacles": [{"id": "O1", "position": [10, 9, 10], "radius": 1.0, **obstacle}]}
    if controller:
        d["controller"] = controller
    return scenario_from_dict(d)


@pytest.mark.parametrize("loop", ["yes", "false", 1, 0, None])
def test_path_loop_is_a_strict_bool(loop):
    with pytest.raises(InvalidInput) as exc:
        _scenario({"path": {"waypoints": [[0, 9, 10], [1, 9, 10]], "speed": 1.0, "loop": loop}})
    assert exc.value.field == "obstacles[0].path.loop"
    assert "true or false" in str(exc.value)


@pytest.mark.parametrize("loop", [True, False])
def test_path_loop_true_or_false_is_taken(loop):
    sc = _scenario({"path": {"waypoints": [[0, 9, 10], [1, 9, 10]], "speed": 1.0, "loop": loop}})
    assert sc.obstacles[0].path.loop is loop


@pytest.mark.parametrize("velocity", ["fast", 3, {"x": 1}])
def test_a_velocity_that_is_not_a_triple_says_what_is_expected(velocity):
    with pytest.raises(InvalidInput) as exc:
        _scenario({"velocity": velocity})
    assert exc.value.field == "obstacles[0].velocity"
    assert "must be a list of 3 numbers [x, y, z]" in str(exc.value)
    assert "valid tuple" not in str(exc.value)


def test_vo_margin_is_bounded_by_d_detect():
    assert _scenario({}, {"law": "vo", "vo_margin": 2.0}).controller.vo_margin == 2.0
    with pytest.raises(InvalidInput) as exc:
        _scenario({}, {"law": "vo", "vo_margin": 1e9})
    assert exc.value.field == "controller.vo_margin" and "d_detect" in str(exc.value)
