"""Coming to rest: the closed-form finish against stepping, and spinning cars that must settle."""

import math

import numpy as np
import pytest

from sim.units import G

from conftest import car, run_single

PRESETS = {"locked": (True, True, True, True), "free": (False, False, False, False),
           "front": (True, True, False, False), "rear": (False, False, True, True)}
F_ROLL = 0.015
DT = 0.004
LIMIT_STEPS = int(30.0 / DT)  # the simulator's 30 s limit


def straight_decel(v, wheels, mu, f_roll=F_ROLL):
    """Deceleration of a car braking straight with its loads shifted by that same deceleration.

    An axle's coefficient is mu when locked, f_roll when rolling; the front axle carries
    m (g b + a h) / L, the rear m (g a_f - a h) / L, so a = g (c_f b + c_r a_f) / (L - (c_f - c_r) h).
    """
    cf = mu if wheels[0] else f_roll
    cr = mu if wheels[2] else f_roll
    h = v.cg_height or 0.0
    return G * (cf * v.cg_to_rear_axle + cr * v.cg_to_front_axle) / (v.wheelbase - (cf - cr) * h)


@pytest.mark.parametrize("mu", [0.65, 1.1])
@pytest.mark.parametrize("cg_height", [None, 0.55])
@pytest.mark.parametrize("preset", list(PRESETS))
def test_closed_form_finish_matches_stepping(preset, cg_height, mu):
    wheels = PRESETS[preset]
    v, v0 = car(cg_height=cg_height), 50 / 3.6
    steps = int(1.2 * v0 / straight_decel(v, wheels, mu) / DT)  # enough to stop when stepped
    t_s, s_s, rest_s = run_single(v, v0, mu=mu, locked=wheels, steps=steps, coast=False)
    t_c, s_c, rest_c = run_single(v, v0, mu=mu, locked=wheels, steps=steps, coast=True)
    assert rest_s and rest_c
    assert len(t_c) < len(t_s) / 2  # the closed form did finish the run
    d_s, d_c = math.hypot(s_s[-1, 0], s_s[-1, 1]), math.hypot(s_c[-1, 0], s_c[-1, 1])
    assert abs(d_c - d_s) < 0.01
    # and both are the physics: uniform deceleration with the load transfer it causes itself
    # (stepping starts from static loads, which costs about 1 cm in 20 m)
    assert d_s == pytest.approx(v0**2 / (2 * straight_decel(v, wheels, mu)), rel=0.002)


@pytest.mark.parametrize("coast", [False, True])
def test_locked_skid_from_50_kmh_is_v2_over_2_mu_g(coast):
    v0, mu = 50 / 3.6, 0.65
    t, s, rested = run_single(car(), v0, mu=mu, coast=coast)
    assert rested
    assert math.hypot(s[-1, 0], s[-1, 1]) == pytest.approx(v0**2 / (2 * mu * G), rel=0.01)


# Spinning, sideslipping cars that used to stop short at about 1 s with 1-3 mm/s and about
# 0.02 rad/s left, and then ran to the 30 s limit frozen there (Heun's second stage undid the
# first) or creeping (the last one turned 0.3 degrees back against its own yaw rate). All have
# little yaw inertia for their wheel spread: radius of gyration 0.82-1.03 m, wheels 1.34-1.61 m
# from the CG.
FROZE = [
    pytest.param(dict(k=1.003, h=None, wheels="locked", mu=0.9783, speed=2.8879, heading=8.45,
                      travel=-39.78, yaw=0.6715), id="locked"),
    pytest.param(dict(k=1.029, h=None, wheels="locked", mu=1.1292, speed=3.9279, heading=84.13,
                      travel=0.39, yaw=1.4701), id="locked-high-mu"),
    pytest.param(dict(k=1.028, h=0.55, wheels="locked", mu=0.9157, speed=2.9243, heading=-71.83,
                      travel=-186.94, yaw=1.1353), id="locked-cg-height"),
    pytest.param(dict(k=0.930, h=None, wheels="front", mu=0.9701, speed=3.4654, heading=0.0,
                      travel=40.10, yaw=-3.4565), id="front"),
    pytest.param(dict(k=0.931, h=None, wheels="rear", mu=0.9075, speed=2.4583, heading=0.0,
                      travel=101.76, yaw=2.6135), id="rear"),
    # here the locked rear tyres alone could not take out this yaw in a step: the rolling front
    # tyres' cornering force is part of what holds the car
    pytest.param(dict(k=0.822, h=None, wheels="rear", mu=0.5350, speed=2.1865, heading=0.0,
                      travel=-119.78, yaw=-1.5370), id="rear-with-rolling-front"),
]


def _run(case, dt=DT):
    v = car(yaw_radius_of_gyration=case["k"], cg_height=case["h"])
    return run_single(v, case["speed"], heading_deg=case["heading"], travel_deg=case["travel"],
                      yaw_rate=case["yaw"], mu=case["mu"], dt=dt, steps=int(30.0 / dt),
                      locked=PRESETS[case["wheels"]])


@pytest.mark.parametrize("case", FROZE)
def test_spinning_car_comes_to_rest(case):
    t, s, rested = _run(case)
    assert rested
    assert t[-1] < 5.0  # these stop within about 1.5 s; the limit is 30 s
    assert np.all(s[-1, 3:] == 0.0)
    # settled where the physics stops it, not where the step happens to: a 5x finer step comes
    # to rest at the same pose (it froze too, at any step: the overshoot does not scale with it)
    t_f, s_f, rested_f = _run(case, dt=DT / 5)
    assert rested_f
    assert math.hypot(s[-1, 0] - s_f[-1, 0], s[-1, 1] - s_f[-1, 1]) < 0.01
    assert abs(s[-1, 2] - s_f[-1, 2]) < math.radians(0.5)


@pytest.mark.parametrize("preset,v0", [(p, 0.5) for p in PRESETS] + [("free", 0.2)])
def test_slow_car_is_not_stopped_early(preset, v0):
    # a rolling tyre cannot hold its share of the car: it must roll its full distance (0.85 m
    # free rolling from 0.5 m/s; from 0.2 m/s, 1 % short means settled at 0.02 m/s), on a
    # straight run at 37 degrees so that no axis is special
    wheels, mu = PRESETS[preset], 0.9
    t, s, rested = run_single(car(), v0, heading_deg=37.0, mu=mu, locked=wheels, steps=LIMIT_STEPS)
    assert rested
    assert math.hypot(s[-1, 0], s[-1, 1]) == pytest.approx(v0**2 / (2 * straight_decel(car(), wheels, mu)),
                                                          rel=0.01)

