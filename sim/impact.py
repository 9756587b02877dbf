"""The closed-form impulse model of a car-to-car impact, as pure functions.

Contact frame at the impact centre k: tau along the contact surface, eta along the normal, eta
pointing from car A towards car B. ``P`` is the impulse on A; B receives ``-P`` (the paper prints
B's equations with A's signs, which breaks momentum conservation; here B gets the opposite
impulse). Restitution acts per component on the relative velocity of the contact points:
``u+_eta = -e_n u-_eta`` and ``u+_tau = -e_t u-_tau``.

Velocities are ``(vx, vy, omega)`` in the ground frame; ``r`` is the lever arm k - CG.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Body2D:
    """Mass properties and CG position of one car at the instant of an impact."""

    mass: float
    inertia: float
    cg: tuple[float, float]


@dataclass(frozen=True)
class ImpulseResult:
    """Outcome of one impulse: the impulse on A (ground frame) and both cars' velocities."""

    impulse: tuple[float, float]
    pre_a: tuple[float, float, float]
    pre_b: tuple[float, float, float]
    post_a: tuple[float, float, float]
    post_b: tuple[float, float, float]
    energy_dissipated_j: float
    """Kinetic energy lost; negative is a gain and marks the restitution pair as unphysical here."""
    u_pre: tuple[float, float] = (math.nan, math.nan)
    """Relative contact velocity (u_tau, u_eta) before the impulse; u_eta < 0 means closing."""
    rule: str = "restitution"
    """Which impulse it is (see :func:`solve_forward`): "restitution" (both targets met),
    "sliding" (the tangential target needed more than the contact friction: the contact slid at
    its limit) or "frictionless" (no tangential impulse)."""


def frame(normal: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (tau, eta) of the contact frame for a normal pointing from A to B."""
    eta = np.asarray(normal, float)
    eta = eta / math.hypot(eta[0], eta[1])
    return np.array([eta[1], -eta[0]]), eta  # right-handed: tau x eta = +1


def kinetic_energy(body: Body2D, vel: tuple[float, float, float]) -> float:
    """Translational plus yaw kinetic energy, J."""
    return 0.5 * body.mass * (vel[0] ** 2 + vel[1] ** 2) + 0.5 * body.inertia * vel[2] ** 2


def _lever(body: Body2D, center, tau, eta) -> tuple[float, float]:
    r = np.asarray(center, float) - np.asarray(body.cg, float)
    return float(r @ tau), float(r @ eta)


def compliance(body: Body2D, r_tau: float, r_eta: float) -> np.ndarray:
    """Contact-point velocity change per unit impulse for one car, rows/cols (tau, eta)."""
    im, ii = 1.0 / body.mass, 1.0 / body.inertia
    return np.array([[im + r_eta * r_eta * ii, -r_tau * r_eta * ii],
                     [-r_tau * r_eta * ii, im + r_tau * r_tau * ii]])


def contact_velocity(vel, r) -> np.ndarray:
    """Ground-frame velocity of the body point at lever arm ``r`` from the CG."""
    return np.array([vel[0] - vel[2] * r[1], vel[1] + vel[2] * r[0]])


def apply_impulse(body: Body2D, vel, r, p) -> tuple[float, float, float]:
    """Velocities after impulse ``p`` (ground frame) acts at lever arm ``r``."""
    return (vel[0] + p[0] / body.mass, vel[1] + p[1] / body.mass,
            vel[2] + (r[0] * p[1] - r[1] * p[0]) / body.inertia)


def relative_contact_velocity(a: Body2D, va, b: Body2D, vb, center, tau, eta) -> np.ndarray:
    """(u_tau, u_eta): velocity of B's contact point minus A's, in the contact frame."""
    c = np.asarray(center, float)
    u = contact_velocity(vb, c - np.asarray(b.cg)) - contact_velocity(va, c - np.asarray(a.cg))
    return np.array([u @ tau, u @ eta])


def _to_ground(a: Body2D, b: Body2D, center, tau, eta, p_frame) -> tuple:
    # the impulse in the ground frame and both lever arms
    p = p_frame[0] * tau + p_frame[1] * eta
    c = np.asarray(center, float)
    return p, c - np.asarray(a.cg), c - np.asarray(b.cg)


def solve_forward(a: Body2D, va, b: Body2D, vb, center, normal, e_n: float, e_t: float,
                  contact_friction: float = math.inf) -> ImpulseResult:
    """Pre-impact velocities to post-impact ones, with the impulse bounded by Coulomb friction.

    The restitution targets give P = K^-1 ((1+e_t) u_tau, (1+e_n) u_eta). That impulse is taken
    when it pushes the cars apart, its tangential part is within the contact friction,
    |P_tau| <= mu_c |P_eta|, and it dissipates energy (where normal and tangential are coupled,
    a sticking target can call for a pull). Otherwise the contact slides at its friction limit for the whole impact:
    P_tau = s mu_c |P_eta| (s: the sign the target impulse had), with P_eta still meeting the
    normal target; and where that too would gain energy (or jam), the impulse is normal only.
    The normal-only impulse loses (1 - e_n^2)/2 of the normal approach's energy, so no impulse
    created here gains energy. ``e_t`` is thus a target the friction may not allow: the impact
    reports the rule it took and the restitution it achieved.

    Written out on plain floats: it runs at every impact of every simulation of a search.
    """
    ln = math.hypot(normal[0], normal[1])
    ex, ey = normal[0] / ln, normal[1] / ln
    tx, ty = ey, -ex
    rax, ray = center[0] - a.cg[0], center[1] - a.cg[1]
    rbx, rby = center[0] - b.cg[0], center[1] - b.cg[1]
    at, ae = rax * tx + ray * ty, rax * ex + ray * ey
    bt, be = rbx * tx + rby * ty, rbx * ex + rby * ey
    im = 1.0 / a.mass + 1.0 / b.mass
    k11 = im + ae * ae / a.inertia + be * be / b.inertia
    k12 = -(at * ae / a.inertia + bt * be / b.inertia)
    k22 = im + at * at / a.inertia + bt * bt / b.inertia
    ux = (vb[0] - vb[2] * rby) - (va[0] - va[2] * ray)
    uy = (vb[1] + vb[2] * rbx) - (va[1] + va[2] * rax)
    u_t, u_e = ux * tx + uy * ty, ux * ex + uy * ey
    r1, r2 = (1.0 + e_t) * u_t, (1.0 + e_n) * u_e
    det = k11 * k22 - k12 * k12
    p_t, p_e = (k22 * r1 - k12 * r2) / det, (k11 * r2 - k12 * r1) / det
    pre_a, pre_b = tuple(float(v) for v in va), tuple(float(v) for v in vb)
    rule = "restitution"
    result = None
    if p_e < 0.0 and abs(p_t) <= contact_friction * -p_e:  # pushes, inside the friction cone
        result = _impulse_result(a, b, pre_a, pre_b, (rax, ray), (rbx, rby), p_t, p_e, (tx, ty), (ex, ey), u_t, u_e, rule)
    if result is None or result.energy_dissipated_j < 0.0:
        # slide at the friction limit: P_tau = s mu P_n, P_eta = -P_n, normal target kept
        s = math.copysign(1.0, p_t)
        den = k22 - k12 * s * contact_friction
        if math.isfinite(contact_friction) and den > 0.0:
            push = -(1.0 + e_n) * u_e / den
            result = _impulse_result(a, b, pre_a, pre_b, (rax, ray), (rbx, rby), s * contact_friction * push, -push,
                                     (tx, ty), (ex, ey), u_t, u_e, "sliding")
        if result is None or result.energy_dissipated_j < 0.0:
            result = _impulse_result(a, b, pre_a, pre_b, (rax, ray), (rbx, rby), 0.0, (1.0 + e_n) * u_e / k22,
                                     (tx, ty), (ex, ey), u_t, u_e, "frictionless")
    return result


def _impulse_result(a, b, pre_a, pre_b, ra, rb, p_t, p_e, t, e, u_t, u_e, rule) -> ImpulseResult:
    # the impulse (p_t, p_e) on A in the contact frame applied to both cars
    px, py = p_t * t[0] + p_e * e[0], p_t * t[1] + p_e * e[1]
    post_a = apply_impulse(a, pre_a, ra, (px, py))
    post_b = apply_impulse(b, pre_b, rb, (-px, -py))
    lost = kinetic_energy(a, pre_a) + kinetic_energy(b, pre_b) - kinetic_energy(a, post_a) - kinetic_energy(b, post_b)
    return ImpulseResult((float(px), float(py)), pre_a, pre_b, post_a, post_b, float(lost),
                         (float(u_t), float(u_e)), rule)


def solve_backward(a: Body2D, va_post, b: Body2D, vb_post, center, normal, e_n: float,
                   e_t: float) -> ImpulseResult:
    """Post-impact velocities to pre-impact ones (needs e_n and e_t nonzero).

    Errors in the post-impact velocities grow by about 1/e on the way back.
    """
    if e_n == 0.0 or e_t == 0.0:
        raise ValueError("the backward impulse model needs nonzero restitution (e_n and e_t)")
    tau, eta = frame(normal)
    k = compliance(a, *_lever(a, center, tau, eta)) + compliance(b, *_lever(b, center, tau, eta))
    u_post = relative_contact_velocity(a, va_post, b, vb_post, center, tau, eta)
    p_frame = -np.linalg.solve(k, np.array([(1.0 + 1.0 / e_t) * u_post[0], (1.0 + 1.0 / e_n) * u_post[1]]))
    p, ra, rb = _to_ground(a, b, center, tau, eta, p_frame)
    pre_a = apply_impulse(a, va_post, ra, -p)
    pre_b = apply_impulse(b, vb_post, rb, p)
    lost = kinetic_energy(a, pre_a) + kinetic_energy(b, pre_b) - kinetic_energy(a, va_post) - kinetic_energy(b, vb_post)
    return ImpulseResult((float(p[0]), float(p[1])), pre_a, pre_b, tuple(map(float, va_post)),
                         tuple(map(float, vb_post)), float(lost))


def paper_backward_impulse(a: Body2D, va_post, b: Body2D, vb_post, center, normal, e_n: float,
                           e_t: float) -> tuple[float, float]:
    """The paper's closed form for the impulse (P_tau, P_eta) from post-impact velocities.

    Written with its reduced masses m_eta, m_tau, coupling m_o and the gamma factors; tau_i, eta_i
    are the CG coordinates in the contact frame (origin at k). Kept to check it against the
    matrix form, which :func:`solve_backward` uses.
    """
    tau, eta = frame(normal)
    c = np.asarray(center, float)
    ta, ea = (np.asarray(a.cg) - c) @ tau, (np.asarray(a.cg) - c) @ eta
    tb, eb = (np.asarray(b.cg) - c) @ tau, (np.asarray(b.cg) - c) @ eta
    rho2a, rho2b = a.inertia / a.mass, b.inertia / b.mass
    g_eta_a, g_eta_b = rho2a / (rho2a + ta**2), rho2b / (rho2b + tb**2)
    g_tau_a, g_tau_b = rho2a / (rho2a + ea**2), rho2b / (rho2b + eb**2)
    m_eta = g_eta_a * a.mass * g_eta_b * b.mass / (g_eta_a * a.mass + g_eta_b * b.mass)
    m_tau = g_tau_a * a.mass * g_tau_b * b.mass / (g_tau_a * a.mass + g_tau_b * b.mass)
    m_o = ta * ea / a.inertia + tb * eb / b.inertia
    big_m = m_eta * m_tau * m_o
    vta, vea = np.asarray(va_post[:2]) @ tau, np.asarray(va_post[:2]) @ eta
    vtb, veb = np.asarray(vb_post[:2]) @ tau, np.asarray(vb_post[:2]) @ eta
    wa, wb = va_post[2], vb_post[2]
    r_ds = veb - tb * wb - vea + ta * wa
    r_ss = vtb + eb * wb - vta - ea * wa
    den = 1.0 - big_m * m_o
    p_eta = -(m_eta * r_ds * (1 + 1 / e_n) + big_m * r_ss * (1 + 1 / e_t)) / den
    p_tau = -(big_m * r_ds * (1 + 1 / e_n) + m_tau * r_ss * (1 + 1 / e_t)) / den
    return float(p_tau), float(p_eta)


# ---------------------------------------------------------------- small helpers on plain floats


def approach(va, ra, vb, rb, n) -> float:
    """Relative velocity of two body points along ``n`` (B's point minus A's, levers ``ra``,
    ``rb``; negative: closing), on plain floats."""
    ux = (vb[0] - vb[2] * rb[1]) - (va[0] - va[2] * ra[1])
    uy = (vb[1] + vb[2] * rb[0]) - (va[1] + va[2] * ra[0])
    return ux * n[0] + uy * n[1]


def unit_vector(n) -> tuple[float, float]:
    """``n`` scaled to length one, as plain floats."""
    ln = math.hypot(n[0], n[1])
    return (float(n[0]) / ln, float(n[1]) / ln)


def relative_velocity(va, ra, vb, rb) -> np.ndarray:
    """Velocity of B's body point at lever ``rb`` minus A's at lever ``ra`` (ground frame)."""
    return contact_velocity(vb, rb) - contact_velocity(va, ra)
