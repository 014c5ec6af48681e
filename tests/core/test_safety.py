"""The safety layer (core/guidance/safety.py): an obstacle met before the vehicle could
stop is braked for at the vehicle's real authority, or turned away from; the paper's
runs never see it; a bad ``controller.safety`` names the field."""

from __future__ import annotations

import math

import pytest

from quadavoid_app.core import Fleet, validate
from quadavoid_app.core import layout as L
from quadavoid_app.errors import InvalidInput
from quadavoid_app.scenario_io import load_scenario, scenario_from_dict

R_OB = 0.5
R_MC = 0.35


def _ahead(speed: float, gap: float, angle_deg: float = 0.0, **controller) -> dict:
    """Flying at ``speed`` [m/s] along +x at t = 0, a sphere whose surface is ``gap`` [m]
    from the vehicle's, its centre ``angle_deg`` off the heading; T beyond it."""
    d = R_OB + R_MC + gap
    th = math.radians(angle_deg)
    cx, cy = d * math.cos(th), d * math.sin(th)
    doc = {
        "name": "ahead",
        "start": {"position": [0, 0, 10], "speed": speed, "heading_deg": 0.0},
        "target": {"position": [cx + R_OB + 8.0, 0, 10]},
        "obstacles": [{"id": "O1", "position": [cx, cy, 10], "radius": R_OB}],
        "sim": {"duration": 30.0},
    }
    if controller:
        doc["controller"] = controller
    return doc


def _fly(doc: dict) -> Fleet:
    fleet = Fleet([validate(scenario_from_dict(doc))], halt=True, log=False)
    fleet.run()
    return fleet


# gaps along the velocity of at least 1.15 x the measured d_stop(v) (0.18, 0.55, 1.09 m),
# where the laws alone, braking through the velocity loop's 2.5/s and the set point's
# 1 m/s^2, collide
@pytest.mark.parametrize(("speed", "gap"), [(1.0, 0.3), (2.0, 0.7), (3.0, 1.25)])
def test_already_moving_with_a_sphere_ahead_brakes_in_time(speed, gap):
    fleet = _fly(_ahead(speed, gap))
    m = fleet.metrics(0)
    assert m["outcome"] == "arrived", m
    assert m["min_clearance"] > 0.0


@pytest.mark.parametrize("angle", [10.0, 20.0])
def test_sphere_off_the_heading_is_braked_for_or_turned_from(angle):
    fleet = _fly(_ahead(2.0, 0.6, angle))
    m = fleet.metrics(0)
    assert m["outcome"] == "arrived", m
    assert m["min_clearance"] > 0.0


def test_off_flies_the_laws_alone_and_they_collide():
    fleet = _fly(_ahead(2.0, 0.7, safety="off"))
    assert fleet.metrics(0)["outcome"] == "collided"
    assert fleet.CF[0, L.CF_SAFE_N] == 0.0


@pytest.mark.parametrize("name", ["paper-single-left", "paper-single-right", "paper-multi-18-24",
                                  "paper-multi-20-22"])
def test_the_layer_never_acts_in_the_paper_runs(name):
    fleet = Fleet([load_scenario(name)], halt=True, log=False)
    fleet.run()
    assert fleet.CF[0, L.CF_SAFE_N] == 0.0
    assert fleet.CF[0, L.CF_SAFE_T] == -1.0
    assert fleet.metrics(0)["outcome"] == "arrived"


@pytest.mark.parametrize("value", ["on", "", "BRAKE", 1])
def test_a_bad_safety_value_names_the_field(value):
    doc = _ahead(2.0, 1.0)
    doc["controller"] = {"safety": value}
    with pytest.raises(InvalidInput) as info:
        validate(scenario_from_dict(doc))
    assert info.value.field == "controller.safety"


@pytest.mark.parametrize("speed", [0.1, 0.3, 1.0, 3.0])
def test_the_stopping_model_covers_a_full_brake_flown_on_the_model(speed):
    # a full brake from level flight (the layer's own brake, the 6-DOF physics at 1 kHz):
    # the model the layer decides on must not fall short of it by more than 2 mm (the fit
    # is within 1.4 mm from 1 to 5 m/s).
    # Below about 0.6 m/s the quadratic fit alone did (by 4 and 9 mm at 0.1 and 0.3 m/s):
    # the brake's landing on zero speed is slower than its full deceleration
    from quadavoid_app.core import Scenario
    from quadavoid_app.core.guidance import safety as S
    from quadavoid_app.core.inner_loop import physics_step

    sc = Scenario(name="stop", start=(0.0, 0.0, 10.0), target=(1000.0, 0.0, 10.0), obstacles=(),
                  start_speed=speed, start_heading=0.0)
    fleet = Fleet([sc], halt=False, log=False)
    X, CF, P = fleet.X, fleet.CF, fleet.P
    every = int(P[0, L.P_CTRL_EVERY])
    far = 0.0
    for step in range(3000):
        if step % every == 0:
            S.brake(CF, P, 0, X[0, L.X_VX], X[0, L.X_VY], True)
        physics_step(X.reshape(-1), 0, CF.reshape(-1), 0, P.reshape(-1), 0, 1, fleet.TGT[0, 2])
        far = max(far, X[0, L.X_X])
    model = S.stopping_distance(speed, P[0, L.P_G], P[0, L.P_TAN_TILT])
    assert far < model + 2e-3, (far, model)
