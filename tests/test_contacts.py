"""Contacts inside one impact: they stop interpenetration but add no rebound, and the impact
reports what its impulses did."""

import math
import re
import os

import numpy as np
import pytest

from sim.impact import Body2D, contact_keeping_centre, kinetic_energy, plastic_contact, relative_velocity
from sim.scenario import load_scenario
from sim.units import ms_to_kmh
from sim.world import WHEEL_PRESETS, simulate

from conftest import SCENARIOS

TESTS = ["t1", "t2", "t3", "t4", "t5"]


def jari(name):
    return load_scenario(os.path.join(SCENARIOS, f"jari_{name}.toml"))


def at_test_speeds(name, wheels_a):
    scn = jari(name)
    speeds = {v.id: v.measured_speed_kmh for v in scn.vehicles}
    tr = simulate(scn, speeds, {"A": WHEEL_PRESETS[wheels_a], "B": WHEEL_PRESETS["locked"]},
                  restitution=(0.10, 0.0), second_restitution=(0.10, 0.0))
    return scn, tr


def achieved_normal_restitution(scn, e):
    """From the impact's pre-impact velocities and the velocity changes of its impulses, at the
    body points that were at its centre when it began (worked out here, not read from the event)."""
    tau = np.array([e.normal[1], -e.normal[0]])
    eta = np.array(e.normal)
    cg = [np.array((v.impact.x, v.impact.y)) for v in scn.vehicles]
    u = []
    for vel in (e.pre, {k: tuple(np.add(e.pre[k], e.velocity_change[k])) for k in e.pre}):
        pts = []
        for c, vid in enumerate(scn.ids):
            r = np.array(e.center) - cg[c]
            vx, vy, w = vel[vid]
            pts.append(np.array([vx - w * r[1], vy + w * r[0]]))
        u.append(pts[1] - pts[0])
    return -float(u[1] @ eta) / float(u[0] @ eta), float(u[0] @ tau)


@pytest.mark.parametrize("wheels_a", ["locked", "front"])
@pytest.mark.parametrize("name", TESTS)
def test_first_impact_achieves_the_restitution_that_was_input(name, wheels_a):
    scn, tr = at_test_speeds(name, wheels_a)
    e = tr.impact(1)
    e_n, _ = achieved_normal_restitution(scn, e)
    assert e_n == pytest.approx(0.10, abs=0.05)
    assert e.achieved_restitution[0] == pytest.approx(e_n, abs=1e-9)
    # contacts before the bodies parted belong to this impact and gained no energy
    assert not any(c.energy_gain for c in e.impulses)


@pytest.mark.parametrize("name", TESTS)
def test_an_impact_of_several_impulses_conserves_momentum_and_reports_their_sum(name):
    scn, tr = at_test_speeds(name, "front")
    m = {v.id: v.mass for v in scn.vehicles}
    inertia = {v.id: v.yaw_inertia for v in scn.vehicles}
    a, b = scn.ids
    for e in tr.impacts:
        total = np.sum([p for c in e.impulses for p in c.impulses], axis=0)
        assert e.impulse == pytest.approx(tuple(total), abs=1e-6)
        # delta-V is |sum P| / m, whatever the tyres did between the impulses
        assert e.delta_v_kmh(a) == pytest.approx(ms_to_kmh(np.hypot(*total) / m[a]), rel=1e-9)
        assert e.delta_v_kmh(b) == pytest.approx(ms_to_kmh(np.hypot(*total) / m[b]), rel=1e-9)
        # linear momentum of the pair is unchanged by the impulses
        dp = [m[a] * e.velocity_change[a][k] + m[b] * e.velocity_change[b][k] for k in range(2)]
        assert dp == pytest.approx([0.0, 0.0], abs=1e-6 * np.hypot(*total))
        # and so is angular momentum: each impulse acts at one point on both cars, and the
        # yaw-rate changes carry exactly its moments about the CGs where the cars were
        for i, (vid, sign) in enumerate(((a, 1.0), (b, -1.0))):
            moment = sum(sign * ((pt[0] - c.cgs[i][0]) * p[1] - (pt[1] - c.cgs[i][1]) * p[0])
                         for c in e.impulses for pt, p in zip(c.points, c.impulses))
            assert inertia[vid] * e.velocity_change[vid][2] == pytest.approx(moment, rel=1e-9, abs=1e-9)
        assert e.energy_dissipated_j == pytest.approx(sum(c.energy_dissipated_j for c in e.impulses), rel=1e-12)
        assert e.duration_s >= 0.0 and (e.end_time_s is None or e.end_time_s >= e.time_s)


def angular_momentum(a, va, b, vb):
    """Of both cars about the origin."""
    return sum(bd.mass * (bd.cg[0] * v[1] - bd.cg[1] * v[0]) + bd.inertia * v[2] for bd, v in ((a, va), (b, vb)))


def test_a_plastic_contact_stops_the_approach_and_conserves_momenta():
    a, b = Body2D(1200.0, 2000.0, (0.0, 0.0)), Body2D(1000.0, 1500.0, (3.0, 1.0))
    va, vb = (8.0, 1.0, 0.5), (-2.0, 0.5, -1.0)
    point, n = np.array([1.6, 0.7]), np.array([0.9, 0.3]) / math.hypot(0.9, 0.3)
    ra, rb = point - a.cg, point - b.cg
    r = plastic_contact(a, va, b, vb, ra, rb, n)
    assert relative_velocity(r.post_a, ra, r.post_b, rb) @ n == pytest.approx(0.0, abs=1e-12)
    p = a.mass * np.array(r.post_a[:2]) + b.mass * np.array(r.post_b[:2])
    assert p == pytest.approx(a.mass * np.array(va[:2]) + b.mass * np.array(vb[:2]), rel=1e-12)
    assert angular_momentum(a, r.post_a, b, r.post_b) == pytest.approx(angular_momentum(a, va, b, vb), rel=1e-12)

    assert angular_momentum(a, r.post_a, b, r.post_b) == pytest.approx(angular_momentum(a, va, b, vb), rel=1e-12)
    assert r.energy_dissipated_j > 0.0
    assert kinetic_energy(a, r.post_a) + kinetic_energy(b, r.post_b) < kinetic_energy(a, va) + kinetic_energy(b, vb)
    # contact points already parting get nothing
    assert plastic_contact(a, r.post_a, b, r.post_b, ra, rb, n) is None or \
        plastic_contact(a, r.post_a, b, r.post_b, ra, rb, n).impulses[0] == pytest.approx((0.0, 0.0), abs=1e-9)


def test_a_contact_inside_the_pulse_holds_the_centre_and_stops_its_own_approach():
    a, b = Body2D(1200.0, 2000.0, (0.0, 0.0)), Body2D(1000.0, 1500.0, (2.5, 1.8))
    va, vb = (3.0, 0.2, 1.5), (1.0, -1.0, -0.5)
    k, nk = np.array([1.2, 0.9]), np.array([0.0, 1.0])
    q, nq = np.array([0.4, 1.0]), np.array([0.2, 1.0]) / math.hypot(0.2, 1.0)
    lk = (k - a.cg, k - b.cg)
    lq = (q - a.cg, q - b.cg)
    du = 0.3  # the normal change still owed at the centre
    before = relative_velocity(va, *[lk[0]], vb, lk[1]) @ nk
    r = contact_keeping_centre(a, va, b, vb, lk, lk, nk, du, lq, nq)
    assert r is not None and r.rule == "centre kept"
    assert relative_velocity(r.post_a, lq[0], r.post_b, lq[1]) @ nq == pytest.approx(0.0, abs=1e-12)
    assert relative_velocity(r.post_a, lk[0], r.post_b, lk[1]) @ nk == pytest.approx(before + du, abs=1e-12)
    # both impulses act along their normals only: nothing tangential is added
    for p, n in zip(r.impulses, (nk, nq)):
        assert abs(p[0] * n[1] - p[1] * n[0]) < 1e-9
    p = a.mass * np.array(r.post_a[:2]) + b.mass * np.array(r.post_b[:2])
    assert p == pytest.approx(a.mass * np.array(va[:2]) + b.mass * np.array(vb[:2]), rel=1e-12)
    assert angular_momentum(a, r.post_a, b, r.post_b) == pytest.approx(angular_momentum(a, va, b, vb), rel=1e-12)


def test_the_report_gives_the_achieved_restitution_and_no_negative_zero(capsys):
    from crashrecon.cli import main
    path = os.path.join(SCENARIOS, "jari_t3.toml")
    assert main(["simulate", path, "--speed", "A=49.7", "--speed", "B=16.3", "--wheels", "A=locked",
                 "--wheels", "B=locked", "--restitution", "0.1,0", "--second-restitution", "0.1,0"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("impact 1"))
    assert "achieved at its centre e_n 0.10" in line and "impulses" in line
    assert not re.search(r"-0\.0+(?![0-9])", out)  # no negative zero


def test_pdof_and_ees_of_a_rear_end_and_a_t_bone(rear_end):
    tr = simulate(rear_end, {"A": 50.0, "B": 20.0})
    e = tr.impact(1)
    # the car behind is struck at its front, the one ahead from behind
    assert e.pdof_deg["A"] == pytest.approx(0.0, abs=1e-6)
    assert abs(e.pdof_deg["B"]) == pytest.approx(180.0, abs=1e-6)
    m = {v.id: v.mass for v in rear_end.vehicles}
    energy = sum(0.5 * m[k] * (e.ees_kmh[k] / 3.6) ** 2 for k in m)
    assert energy == pytest.approx(e.energy_dissipated_j, rel=1e-9)
    # JARI T3: A (heading +X) drives into B's left side (B heads +Y, its left is -X): A is
    # struck from ahead, B from its left, counter-clockwise from its nose
    scn, tr = at_test_speeds("t3", "locked")
    e = tr.impact(1)
    assert abs(e.pdof_deg["A"]) < 30.0 and -120.0 < e.pdof_deg["B"] < -60.0
    # equal crush areas at equal stiffness: the energy splits in inverse proportion to mass
    ratio = (e.ees_kmh["A"] / e.ees_kmh["B"]) ** 2
    assert ratio == pytest.approx(scn.vehicles[1].mass / scn.vehicles[0].mass, rel=1e-6)
