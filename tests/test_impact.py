"""The impulse model: conservation laws, restitution, the paper's closed form, energy."""

import itertools
import math

import numpy as np
import pytest

from sim.impact import (Body2D, compliance, frame, kinetic_energy, paper_backward_impulse, relative_contact_velocity,
                        solve_backward, solve_forward)

RNG = np.random.default_rng(12345)


def random_case():
    """A random impact whose contact points are closing (drawn again until they are)."""
    while True:
        a = Body2D(RNG.uniform(800, 2000), RNG.uniform(1500, 3500), tuple(RNG.uniform(-2, 2, 2)))
        b = Body2D(RNG.uniform(800, 2000), RNG.uniform(1500, 3500), tuple(RNG.uniform(-2, 2, 2)))
        k = tuple(RNG.uniform(-1, 1, 2))
        ang = RNG.uniform(0, 2 * math.pi)
        n = (math.cos(ang), math.sin(ang))
        va = (*RNG.uniform(-15, 15, 2), RNG.uniform(-2, 2))
        vb = (*RNG.uniform(-15, 15, 2), RNG.uniform(-2, 2))
        e_n, e_t = RNG.uniform(0.05, 0.4), RNG.uniform(-0.9, 0.3)
        if relative_contact_velocity(a, va, b, vb, k, *frame(n))[1] < 0.0:
            return a, va, b, vb, k, n, e_n, e_t


def momenta(a, va, b, vb, k):
    p = a.mass * np.array(va[:2]) + b.mass * np.array(vb[:2])
    ang = 0.0
    for body, v in ((a, va), (b, vb)):
        r = np.array(body.cg) - np.array(k)
        ang += body.inertia * v[2] + body.mass * (r[0] * v[1] - r[1] * v[0])
    return p, ang


CASES = [random_case() for _ in range(40)]


@pytest.mark.parametrize("case", CASES)
def test_momentum_and_angular_momentum_about_the_impact_point_are_conserved(case):
    a, va, b, vb, k, n, e_n, e_t = case
    r = solve_forward(a, va, b, vb, k, n, e_n, e_t)
    p0, l0 = momenta(a, va, b, vb, k)
    p1, l1 = momenta(a, r.post_a, b, r.post_b, k)
    assert np.max(np.abs(p1 - p0)) < 1e-9 * max(1.0, np.max(np.abs(p0)) / 1e3)
    assert abs(l1 - l0) < 1e-9 * max(1.0, abs(l0) / 1e3)


@pytest.mark.parametrize("case", CASES)
def test_achieved_restitution_equals_input(case):
    a, va, b, vb, k, n, e_n, e_t = case
    r = solve_forward(a, va, b, vb, k, n, e_n, e_t)
    tau, eta = frame(n)
    u0 = relative_contact_velocity(a, va, b, vb, k, tau, eta)
    u1 = relative_contact_velocity(a, r.post_a, b, r.post_b, k, tau, eta)
    # the normal target always holds; the tangential one where the impulse that meets it pushes
    # and dissipates (without a friction limit given), else the contact slid or took none
    assert u1[1] == pytest.approx(-e_n * u0[1], rel=1e-9, abs=1e-12)
    if r.rule == "restitution":
        assert u1[0] == pytest.approx(-e_t * u0[0], rel=1e-9, abs=1e-12)
    else:
        assert r.rule in ("sliding", "frictionless") and r.energy_dissipated_j >= 0.0


def test_most_random_impacts_meet_both_targets():
    # the fallbacks are for the coupled geometries where the targets call for a pull or energy
    rules = [solve_forward(*c).rule for c in CASES]
    assert rules.count("restitution") >= 0.6 * len(CASES)


@pytest.mark.parametrize("case", CASES[:15])
def test_backward_inverts_forward_and_the_paper_closed_form_equals_the_matrix_form(case):
    a, va, b, vb, k, n, e_n, e_t = case
    e_t = e_t if abs(e_t) > 0.05 else -0.5
    post = solve_forward(a, va, b, vb, k, n, e_n, e_t)
    if post.rule != "restitution":
        pytest.skip("the targets call for a pull or energy here: the impulse is another one, not invertible by them")
    back = solve_backward(a, post.post_a, b, post.post_b, k, n, e_n, e_t)
    assert np.allclose(back.pre_a, va, atol=1e-8) and np.allclose(back.pre_b, vb, atol=1e-8)
    tau, eta = frame(n)
    p_tau, p_eta = paper_backward_impulse(a, post.post_a, b, post.post_b, k, n, e_n, e_t)
    assert np.allclose(p_tau * tau + p_eta * eta, np.array(back.impulse), rtol=1e-9, atol=1e-7)


def test_energy_dissipated_matches_kinetic_energies():
    for case in CASES:
        a, va, b, vb, k, n, _, _ = case
        for e_n, e_t in itertools.product([0.0, 0.2], [-0.5, 0.0, 0.9]):
            r = solve_forward(a, va, b, vb, k, n, e_n, e_t)
            before = kinetic_energy(a, va) + kinetic_energy(b, vb)
            after = kinetic_energy(a, r.post_a) + kinetic_energy(b, r.post_b)
            assert r.energy_dissipated_j == pytest.approx(before - after, rel=1e-9, abs=1e-6)


def test_a_restitution_pair_that_would_gain_energy_slides_or_drops_its_tangential_part():
    # e_t != e_n with strong coupling between the normal and tangential directions: keeping the
    # tangential slip (e_t near -1) needs a tangential impulse that feeds energy in. The impulse
    # then takes the contact friction's limit or none, and dissipates.
    a = Body2D(1000.0, 1500.0, (0.0, 0.0))
    b = Body2D(1000.0, 1500.0, (-2.387, -1.284))
    k, n = (0.8127, 0.5800), (-0.2598, -0.9657)
    va, vb = (8.129, -3.445, -0.309), (-3.407, 2.577, 2.586)
    tau, eta = frame(n)
    assert relative_contact_velocity(a, va, b, vb, k, tau, eta)[1] < 0  # a real, closing impact
    # the bare restitution targets, from the matrix form: they would create over 1 kJ
    kk = compliance(a, *(np.subtract(k, a.cg) @ np.array([tau, eta]).T)) + \
        compliance(b, *(np.subtract(k, b.cg) @ np.array([tau, eta]).T))
    u = relative_contact_velocity(a, va, b, vb, k, tau, eta)
    p_frame = np.linalg.solve(kk, [(1 - 0.99) * u[0], (1 + 0.212) * u[1]])
    p = p_frame[0] * tau + p_frame[1] * eta
    ra, rb = np.subtract(k, a.cg), np.subtract(k, b.cg)
    post_a = (va[0] + p[0] / a.mass, va[1] + p[1] / a.mass, va[2] + (ra[0] * p[1] - ra[1] * p[0]) / a.inertia)
    post_b = (vb[0] - p[0] / b.mass, vb[1] - p[1] / b.mass, vb[2] - (rb[0] * p[1] - rb[1] * p[0]) / b.inertia)
    gain = kinetic_energy(a, post_a) + kinetic_energy(b, post_b) - kinetic_energy(a, va) - kinetic_energy(b, vb)
    assert gain > 1000.0
    for friction in (math.inf, 0.5):
        r = solve_forward(a, va, b, vb, k, n, 0.212, -0.99, friction)
        assert r.rule in ("sliding", "frictionless") and r.energy_dissipated_j > 0.0
        # the normal target holds whatever happened to the tangential one
        assert relative_contact_velocity(a, r.post_a, b, r.post_b, k, tau, eta)[1] == pytest.approx(-0.212 * u[1], rel=1e-9)
    # an impact event made of an energy-creating impulse is flagged (from a saved file, say)
    from sim.trajectory import ImpactEvent
    ev = ImpactEvent(2, 0.1, k, n, 0.212, -0.99, tuple(p), {"A": va, "B": vb}, {"A": post_a, "B": post_b}, -gain)
    assert ev.energy_gain


def test_zero_restitution_pair_is_plastic_along_the_normal():
    a = Body2D(1000, 1500, (0.0, 0.0))
    b = Body2D(1000, 1500, (4.0, 0.0))
    r = solve_forward(a, (10.0, 0.0, 0.0), b, (0.0, 0.0, 0.0), (2.0, 0.0), (1.0, 0.0), 0.0, 0.0)
    assert r.post_a[0] == pytest.approx(5.0) and r.post_b[0] == pytest.approx(5.0)
    assert r.energy_dissipated_j == pytest.approx(0.5 * 1000 * 100 - 2 * 0.5 * 1000 * 25)


def test_collinear_centred_rear_end_gives_no_yaw():
    a = Body2D(1200, 2000, (0.0, 0.0))
    b = Body2D(900, 1400, (4.3, 0.0))
    r = solve_forward(a, (15.0, 0.0, 0.0), b, (5.0, 0.0, 0.0), (2.1, 0.0), (1.0, 0.0), 0.2, 0.0)
    assert r.post_a[2] == 0.0 and r.post_b[2] == 0.0
    assert r.post_a[1] == 0.0 and r.post_b[1] == 0.0


def test_backward_needs_nonzero_restitution():
    a = Body2D(1000, 1500, (0.0, 0.0))
    b = Body2D(1000, 1500, (4.0, 0.0))
    with pytest.raises(ValueError):
        solve_backward(a, (5, 0, 0), b, (5, 0, 0), (2, 0), (1, 0), 0.0, 0.0)
