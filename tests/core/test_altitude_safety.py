"""Guidance that sees in 3D while the vehicle changes altitude (core/guidance/altitude.py).

The flights rebuild the situations where the planar guidance, seeing only the
section at its altitude, collides: a target at another altitude with a
sphere on the climb or descent line, a cylinder whose top the climb crosses, a
random 3D field, and a vehicle settling onto an altitude beside a sphere. Each
starts at 2 m/s towards the target (a scenario's default), clear of everything
by more than the stopping distance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid_app.core import Obstacle, Scenario, simulate, validate
from quadavoid_app.core import layout as L
from quadavoid_app.core.params import SimParams
from quadavoid_app.core.sections import VERTICAL_MARGIN, band_section, pack_rows, vertical_limits
from quadavoid_app.core.simulate import Fleet

R_MC = 0.35


def _scenario(start, target, obstacles, speed=2.0, duration=60.0):
    return validate(Scenario(name="altitude", start=start, target=target, obstacles=tuple(obstacles),
                             start_speed=speed, sim=SimParams(duration=duration)))


def _sphere(k, centre, r):
    return Obstacle(f"O{k}", centre, r)


def _cylinder(k, base, r, height):
    return Obstacle(f"O{k}", base, r, shape="cylinder", height=height)


# fields drawn by benchmarks/safety/altitude.py (field-3d)
FIELD_48 = [
    _sphere(1, (-6.323413036915915, -1.8996102392412717, 12.603251592525455), 1.231444776137642),
    _sphere(2, (0.5473541179847814, -2.351382814026859, 17.155987825659736), 1.983706252565706),
    _cylinder(3, (-8.958723156659868, -0.6577768781165654, 0.0), 1.513604621236667, 7.001069560089671),
    _sphere(4, (-5.478100500937691, -2.8611052994670976, 13.611559849852869), 0.5164473826320428),
    _sphere(5, (-1.0475257989949753, -0.999321195142632, 8.74783640691227), 0.9526622224993144),
    _sphere(6, (-1.3783529946772806, 2.4901756627549716, 5.320790982064413), 1.423474475964341),
    _sphere(7, (-6.688426696428888, 0.1317402284375695, 9.463623736703745), 1.0151814135750878),
    _sphere(8, (2.874158543437627, 0.6986987504076234, 12.414339160019274), 1.98925860921297),
    _cylinder(9, (1.4789347096649692, 1.3111262933080523, 0.0), 0.9399874535316333, 4.811724198865874),
]

FIELD_3 = [
    _sphere(1, (-7.366148561890203, -0.10003101580277418, 13.012233096859761), 0.39224552949073244),
    _sphere(2, (-12.70179721624526, 0.6195376158287038, 8.589298861382439), 0.9813555638269553),
    _cylinder(3, (-16.083379342481326, 8.425777932139402, 0.0), 1.1470351369382359, 0.8119363635817913),
    _sphere(4, (-5.278295899683904, 3.2010684375830802, 10.710738443972765), 1.9075602698011784),
    _cylinder(5, (0.4415221233615725, -2.7562719561218625, 0.0), 1.0471885927271767, 9.777706994916015),
    _cylinder(6, (-9.629610431638396, -0.20755374476150168, 0.0), 1.1976596494766845, 4.950812068347408),
    _sphere(7, (-5.477936083134907, -1.1257882225395013, 10.041467767356867), 0.6966987814624869),
    _sphere(8, (-8.327237861335835, -2.31188175829791, 6.833419107284429), 0.7929170339336169),
]

# (start, target, obstacles): drawn by benchmarks/safety/altitude.py, each collided when
# only the section at the vehicle's altitude was seen
FLIGHTS = {
    "sphere on the climb line": (
        (0.0, 0.0, 3.6624861265166504), (5.387649153181534, -3.512693496410562, 9.20338126909726),
        [_sphere(1, (3.426169603186985, -2.2373599164992277, 7.153083487405307), 0.9013443556249969)]),
    "large sphere just off the climb line": (
        (0.0, 0.0, 2.9688757582880303), (-1.8403941714194298, -9.538470330681807, 8.93468581557983),
        [_sphere(1, (-1.4988553019818078, -2.9264384520179623, 4.503245240835979), 2.386261411805455)]),
    "sphere on the descent line": (
        (0.0, 0.0, 8.120779550882393), (-0.5109113014915477, 6.286860305625388, 2.1387703154370037),
        [_sphere(1, (-0.6791830546840594, 3.824828273032347, 4.234530391289283), 1.0428474826507932)]),
    "cylinder top under the descent": (
        (0.0, 0.0, 9.858911773747831), (-9.225908318637329, -2.1630927542236487, 4.247966101247802),
        [_cylinder(1, (-3.364588178571881, -0.7888563444006055, 0.0), 0.6529854014829517,
                   7.331452033299112)]),
    "cylinder top across the descent": (
        (0.0, 0.0, 8.157913721458048), (3.185954072599177, -7.435301871369806, 2.379908993500301),
        [_cylinder(1, (2.332297231724009, -5.443058366965306, 0.0), 0.7371583082500774, 3.518084591068426)]),
    "field of spheres and cylinders": (
        (0.0, 0.0, 7.054566051291049), (-7.062408213261729, -0.3362421379883525, 14.77928351999013),
        FIELD_48),
    "another field": (
        (0.0, 0.0, 6.456031763214737), (-13.091395668425152, 5.7323655966904035, 10.215344436364653),
        FIELD_3),
}


@pytest.mark.parametrize("name", sorted(FLIGHTS))
def test_altitude_change_past_an_obstacle_arrives_without_contact(name):
    start, target, obstacles = FLIGHTS[name]
    result = simulate(_scenario(start, target, obstacles), log=False)
    assert result.outcome.value == "arrived", (name, result.outcome, result.min_clearance)
    assert result.min_clearance > 0.0


def test_settling_beside_a_sphere_never_grows_its_section_onto_the_vehicle():
    """At rest beside a sphere whose centre is 1 m off the final altitude, 1 m below
    that altitude: the law sees, from the first update, the section it will settle into
    (the band reaches the target's altitude), and that section never grows while the
    vehicle climbs and settles."""
    rb = 1.5 + R_MC
    sc = _scenario((0.0, 0.0, 3.0), (0.0, 0.0, 4.0), [_sphere(1, (1.75, 0.0, 5.0), 1.5)], speed=0.0,
                   duration=8.0)
    fleet = Fleet([sc], halt=True, log=False)
    seen = []
    while fleet.outcome(0) is None:
        fleet.advance(sc.sim.control_every)
        seen.append(float(fleet.OF[0, 0, L.OF_R]))  # the section's radius the law sees
    assert fleet.outcome(0).value == "arrived"
    settled = math.sqrt(rb * rb - 1.0)  # the section at the final altitude
    assert seen[0] == pytest.approx(settled, abs=1e-3)
    assert max(seen) <= seen[0] + 1e-3
    assert fleet.metrics(0)["min_clearance"] > 0.1


def test_vertical_barrier_stops_the_climb_under_a_sphere():
    """Straight under a sphere, the target above it: the climb stops short of the sphere
    (VERTICAL_MARGIN outside it, less the way flown meanwhile), instead of running into it."""
    result = simulate(_scenario((0.0, 0.0, 2.0), (0.5, 0.0, 8.0), [_sphere(1, (0.3, 0.0, 5.0), 1.0)],
                                speed=0.0, duration=6.0))
    assert result.outcome.value != "collided"
    assert result.min_clearance > 0.0
    z = result.trajectory.samples[:, L.LG_Z]
    assert z.max() < 5.0 - (1.0 + R_MC) + 1e-9


def _obs(*rows):
    out = np.zeros((1, len(rows), L.N_OB))
    pack_rows(rows, out[0])
    return out


def test_band_section_is_the_widest_over_the_band_and_stops_at_the_vertical_limit():
    obs = _obs((L.SHAPE_SPHERE, 0.0, 0.0, 5.0, 1.0, 5.0, 5.0))
    rb = 1.0 + R_MC
    # no band: the section at the vehicle's altitude, as the planar guidance sees it
    assert band_section(obs, 0, 0, 3.0, 3.0, 3.0, 3.0, 0.0, R_MC)[0] == 0.0
    # a band through the centre's altitude: the full circle; the range stays the 3D one
    rs, d3, _ = band_section(obs, 0, 0, 3.0, 3.0, 3.0, 6.0, 0.0, R_MC)
    assert rs == rb and d3 == pytest.approx(math.hypot(3.0, 2.0))
    # beside it, within its footprint: the band stops where the vertical line meets it,
    # so the section seen stays narrower than the distance to it
    dt = 1.2
    floor, ceiling = vertical_limits(obs, 0, 0, dt, 3.0, R_MC)
    assert floor == -math.inf
    assert ceiling == pytest.approx(5.0 - math.sqrt((rb + VERTICAL_MARGIN) ** 2 - dt * dt))
    rs = band_section(obs, 0, 0, dt, 3.0, 3.0, 6.0, 0.0, R_MC)[0]
    assert 0.0 < rs < dt
    # cylinder: its top's altitude plus R_mc is where a climb over it may pass
    cyl = _obs((L.SHAPE_CYLINDER, 0.0, 0.0, 1.5, 1.0, 0.0, 3.0))
    assert vertical_limits(cyl, 0, 0, 0.5, 5.0, R_MC) == (3.0 + R_MC + VERTICAL_MARGIN, math.inf)
    assert band_section(cyl, 0, 0, 2.0, 5.0, 2.0, 5.0, 0.0, R_MC)[0] == rb
    # beside its side nothing bounds the altitude: its side is vertical
    assert vertical_limits(cyl, 0, 0, 1.3, 2.0, R_MC) == (-math.inf, math.inf)


def test_flying_around_a_tall_cylinder_keeps_the_altitude():
    """Around a mast taller than the flight, after a climb: the vertical line near its
    side meets the mast, but beside it nothing bounds the altitude (read as an obstacle
    above, it would make the vehicle dive to under the mast's base)."""
    sc = _scenario((0.0, 0.0, 1.5), (20.0, 1.0, 6.0),
                   [_cylinder(1, (10.0, 0.8, 0.0), 1.0, 20.0)], speed=0.0, duration=40.0)
    result = simulate(sc)
    assert result.outcome.value == "arrived"
    z = result.trajectory.samples[:, L.LG_Z]
    t = result.trajectory.samples[:, L.LG_T]
    assert z[t > 5.0].min() > 5.9
