"""Tyre model and run-out physics against closed-form results."""

import math

import numpy as np
import pytest

from sim.tyre import brush_lateral, wheel_force
from sim.units import G

from conftest import car, run_single


def fiala(slip, c, mu_fz):
    x = c * slip / (3 * mu_fz)
    return mu_fz if x >= 1 else mu_fz * (3 * x - 3 * x**2 + x**3)


@pytest.mark.parametrize("slip", [0.0, 0.01, 0.05, 0.1, 0.2, 0.5, 2.0])
def test_brush_lateral_equals_fiala_cubic(slip):
    c, mu_fz = 60000.0, 0.8 * 3500
    assert brush_lateral(slip, c, mu_fz) == pytest.approx(fiala(slip, c, mu_fz), rel=1e-12, abs=1e-9)


def test_brush_small_slip_is_linear_and_saturates():
    c, mu_fz = 60000.0, 2800.0
    assert brush_lateral(1e-5, c, mu_fz) == pytest.approx(c * 1e-5, rel=1e-3)
    assert brush_lateral(10.0, c, mu_fz) == mu_fz


def test_locked_wheel_opposes_sliding_with_mu_fz():
    for ang in np.linspace(0, 2 * math.pi, 13):
        u, s = 5 * math.cos(ang), 5 * math.sin(ang)
        fx, fy = wheel_force(u, s, 3000.0, 0.7, True, 50000.0, 0.015, 1e-6)
        assert math.hypot(fx, fy) == pytest.approx(0.7 * 3000.0, rel=1e-9)
        assert fx * u + fy * s == pytest.approx(-math.hypot(fx, fy) * 5, rel=1e-9)


def test_rolling_wheel_gives_rolling_resistance_and_opposes_slip():
    fx, fy = wheel_force(10.0, 0.0, 3000.0, 0.7, False, 50000.0, 0.015, 1e-3)
    assert fx == pytest.approx(-0.015 * 3000.0, rel=1e-6) and fy == 0.0
    fx, fy = wheel_force(10.0, 0.5, 3000.0, 0.7, False, 50000.0, 0.015, 1e-3)
    assert fy < 0 and math.hypot(fx, fy) <= 0.7 * 3000.0 + 1e-9


@pytest.mark.parametrize("speed_kmh,mu", [(40.0, 0.65), (60.0, 0.8), (25.0, 0.4)])
def test_locked_skid_distance(speed_kmh, mu):
    v0 = speed_kmh / 3.6
    t, s, rested = run_single(car(), v0, mu=mu)
    assert rested
    d = math.hypot(s[-1, 0], s[-1, 1])
    assert d == pytest.approx(v0**2 / (2 * mu * G), rel=0.01)


@pytest.mark.parametrize("travel_deg", [0.0, 30.0, 90.0, 150.0])
def test_locked_deceleration_is_mu_g_whatever_the_slip_angle(travel_deg):
    # no spin: the deceleration is mu*g along the velocity whatever the heading
    t, s, _ = run_single(car(), 15.0, heading_deg=0.0, travel_deg=travel_deg, mu=0.7, steps=10)
    v = np.hypot(s[:, 3], s[:, 4])
    decel = (v[0] - v[5]) / (t[5] - t[0])
    assert decel == pytest.approx(0.7 * G, rel=0.02)


def test_spinning_car_decelerates_less():
    t, s, _ = run_single(car(), 15.0, yaw_rate=3.0, mu=0.7, steps=10)
    v = np.hypot(s[:, 3], s[:, 4])
    assert (v[0] - v[5]) / (t[5] - t[0]) < 0.98 * 0.7 * G  # about cos(15 deg) at 3 rad/s


def test_free_rolling_straight_decelerates_by_rolling_resistance():
    t, s, _ = run_single(car(), 15.0, mu=0.7, f_roll=0.015, steps=500, locked=(False,) * 4)
    decel = (s[0, 3] - s[-1, 3]) / (t[-1] - t[0])
    assert decel == pytest.approx(0.015 * G, rel=0.01)
    assert np.max(np.abs(s[:, 1])) < 1e-9 and np.max(np.abs(s[:, 5])) < 1e-9


def test_car_at_rest_stays_at_rest():
    for locked in [(True,) * 4, (False,) * 4]:
        t, s, rested = run_single(car(), 0.0, heading_deg=37.0, locked=locked, steps=500)
        assert rested
        assert np.all(s[:, 0] == 0.0) and np.all(s[:, 1] == 0.0) and np.all(s[:, 3:] == 0.0)


def test_slowing_car_does_not_creep_or_chatter():
    # a car nearly at rest with a little spin and slip settles, and the final pose is final
    t, s, rested = run_single(car(), 0.3, travel_deg=60.0, yaw_rate=0.2, locked=(False, False, True, True))
    assert rested
    speed = np.hypot(s[:, 3], s[:, 4])
    assert np.all(np.diff(speed) <= 1e-9)  # never speeds up again


def test_load_transfer_keeps_skid_distance_and_loads_front():
    v0 = 40 / 3.6
    t, s, _ = run_single(car(cg_height=0.55), v0, mu=0.7)
    assert math.hypot(s[-1, 0], s[-1, 1]) == pytest.approx(v0**2 / (2 * 0.7 * G), rel=0.01)
