"""Centred collinear rear-ends worked out by hand, recovered blind by the searches.

Along the line, momentum and restitution give the post-impact speeds; every wheel locked, each
car then slides v^2 / (2 mu g). After a rear-end the front car is always the faster one, so the
rest poses are also reached by two cars that never touch, each sliding from its own speed: a
search must not take that for an answer.
"""

import math

import pytest

from search.forward import SearchOptions, reconstruct_forward
from sim.scenario import parse_scenario
from sim.units import G, kmh_to_ms, ms_to_kmh
from sim.world import simulate

from conftest import scenario_dict

MU = 0.7


def by_hand(ma, mb, va, vb, e):
    """Post-impact speeds (m/s) of a centred collinear impact: A behind at va, B ahead at vb."""
    p = ma * va + mb * vb
    return (p - mb * e * (va - vb)) / (ma + mb), (p + ma * e * (va - vb)) / (ma + mb)


def rear_end(ma, mb, va_kmh, vb_kmh, e):
    return parse_scenario(rear_end_dict(ma, mb, va_kmh, vb_kmh, e), "rear_end.toml")


def rear_end_dict(ma, mb, va_kmh, vb_kmh, e) -> dict:
    """A centred collinear rear-end whose rest poses are worked out by hand."""
    d = scenario_dict()
    d["road"]["friction"] = MU
    d["impact"] = {"restitution_normal": e, "restitution_tangential": 0.0}
    d["vehicle"][0]["mass"], d["vehicle"][1]["mass"] = ma, mb
    a, b = by_hand(ma, mb, kmh_to_ms(va_kmh), kmh_to_ms(vb_kmh), e)
    for veh, v in zip(d["vehicle"], (a, b)):
        veh["rest"] = {"x": veh["impact"]["x"] + v * v / (2 * MU * G), "y": 0.0, "heading": 0.0}
    return d


CASES = [  # mass A, mass B, speed A, speed B (km/h), restitution
    (1200.0, 1000.0, 55.0, 10.0, 0.25),
    (1000.0, 1600.0, 60.0, 25.0, 0.10),
    (1800.0, 900.0, 45.0, 20.0, 0.40),
]


@pytest.mark.parametrize("ma,mb,va,vb,e", CASES)
def test_the_worked_rest_poses_follow_from_the_simulator(ma, mb, va, vb, e):
    # the hand calculation and the simulator agree before anything is searched
    scn = rear_end(ma, mb, va, vb, e)
    tr = simulate(scn, {"A": va, "B": vb})
    for c, v in enumerate(scn.vehicles):
        assert tr.rest_pose(c).x == pytest.approx(v.rest.x, abs=0.01)
    assert tr.impact(2) is None


@pytest.mark.parametrize("ma,mb,va,vb,e", CASES)
def test_a_rear_end_is_recovered_blind_within_one_percent(ma, mb, va, vb, e):
    scn = rear_end(ma, mb, va, vb, e)
    r = reconstruct_forward(scn, SearchOptions())
    assert r.converged and r.fit.collision
    assert r.speeds_kmh["A"] == pytest.approx(va, rel=0.01)
    assert r.speeds_kmh["B"] == pytest.approx(vb, rel=0.01)
    assert r.trajectory.first_closing_speed_ms > 0


def test_cars_that_never_touch_are_no_answer():
    # each car sliding from its own post-impact speed reaches the rest poses exactly, but the
    # cars do not close at the impact pose: that motion must never count as fitting
    ma, mb, va, vb, e = CASES[0]
    scn = rear_end(ma, mb, va, vb, e)
    a, b = by_hand(ma, mb, kmh_to_ms(va), kmh_to_ms(vb), e)
    from search.evidence import evaluate
    tr = simulate(scn, {"A": ms_to_kmh(a), "B": ms_to_kmh(b)})
    fit = evaluate(scn, tr)
    assert tr.impacts == () and tr.first_closing_speed_ms < 0
    assert all(abs(x) <= 1.0 for x in fit.residuals)  # the trap: the rest poses fit
    assert not fit.collision and not fit.inside
    assert math.isfinite(fit.objective) and fit.objective > 1e5
