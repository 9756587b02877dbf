"""Held contacts between the crushed bodies: a compliant contact compiled into the step.

An impact is an impulse (:mod:`sim.impact`) that stands for its whole crash pulse. What follows
it while the bodies still touch (they turn into each other, one pushes the other, or they slide
along each other) is a held contact: a force, not an impulse, integrated with the tyre forces by
the same Heun step, so it converges with the step like the rest of the motion.

Where the bodies interpenetrate, each pair of convex pieces gives a contact manifold (the
reference face is the outline edge of least overlap, the other piece's incident edge is clipped
to it: up to two points, each with its depth). At each point:

* a critically damped normal force, ``F_n = max(0, k d - c u_n)`` with ``k = m w^2`` and
  ``c = 2 zeta m w``, ``m`` the pair's effective mass at the point along the normal, ``w`` the
  contact's natural frequency (``SimConfig.contact_frequency_hz``): the bodies stop approaching
  within a few milliseconds, without rebound, at a depth of millimetres;
* Coulomb friction between the bodies, viscous below sliding, ``|F_t| <= mu_c F_n``.

Both forces only push and only resist motion, so the contact dissipates energy, up to the
little it stores in its spring (``1/2 k d^2``, a few joules).

A contact that begins fast (the bodies turning into each other right after an impulse, at up
to several m/s) would sink centimetres into the spring before it stops. So where a contact
point (touching, or within the margin) approaches faster than ``catch_ms`` the contact is first
caught by an impulse
(:func:`catch`): the approach stopped at every point at once, no rebound, friction within the
cone, solved by projected Gauss-Seidel from zero. Normal impulses alone, each sweep step
minimising the kinetic energy along one point, cannot gain energy; a solve whose friction
would (friction bounds move during the sweeps) is done again without friction. So no catch
gains energy either.

Layout of :class:`Held` (float64 arrays, filled by the world, changed in place by the kernel):

* ``cfg = [mu_c, w_rad_s, zeta, margin_m, pulse_s, substeps, catch_ms, iterations]``;
* ``imp``: the impact the contacts follow (see the ``I_*`` indices): active flag, its time, and
  both cars' velocities as the impact's impulse and the contact forces within ``pulse_s`` of it
  alone make them (what the centre's restitution becomes once those early contacts count);
* ``agg``: the contact since the impact (see the ``G_*`` indices): steps in contact, the impulse
  of the contact forces and catches on the first car, the energy they dissipated, both cars'
  velocity changes, the first and last time, the number of catches.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from .compiled import bare, compiled

Held = namedtuple("Held", ["cfg", "imp", "agg", "zones", "nzones", "spots", "nspots", "strike"])
Held.__doc__ = """Contact settings, the impact the contacts follow and their sums, the impact zones
and a strike found (see the module docstring)."""

C_MU, C_OMEGA, C_ZETA, C_MARGIN, C_PULSE, C_SUBSTEPS, C_CATCH, C_ITER, C_ZONE, C_PASS = range(10)
MAX_ZONE = 16
"""Vertices of a car's first impact zone: its crush (the overlap, a convex polygon in the car's
body frame). ``spots[c, k]``: the centre of each later impact in car c's body frame."""
MAX_SPOTS = 8
I_ACTIVE, I_T0 = range(2)
I_UO = 2
"""``imp[I_UO + 3 c + k]``: car c's velocity component k as the impact's impulse and the contact
forces within ``pulse_s`` of it alone make them."""
IMP_SIZE = 8
G_N, G_PX, G_PY, G_ENERGY = range(4)
G_DV = 4
"""``agg[G_DV + 3 c + k]``: car c's velocity change, component k."""
G_T0, G_T1, G_CATCHES = 10, 11, 12
AGG_SIZE = 13
MAX_POINTS = 32
POINT_SHARE = 0.5
"""Each point of a manifold carries half a contact: a face pressed at both ends is one contact,
not two. (A share that followed the number of points pressing would jump as the second one
starts to, and a force that jumps with the state costs Heun's method its second order.)"""
"""Contact points a manifold of all piece pairs may hold (two per pair)."""


def new_held(mu_c: float, frequency_hz: float, zeta: float, margin_m: float, pulse_s: float,
             substeps: int = 1, catch_ms: float = 0.1, iterations: int = 10, zone_m: float = 0.3,
             pass_zones: bool = False) -> Held:
    """Empty contact arrays with these settings (``substeps``: Heun steps per step while the
    bodies touch; ``catch_ms``: approach speed from which a contact is caught by an impulse;
    ``iterations``: Gauss-Seidel sweeps of that impulse; ``zone_m``: how far from the impact
    zones a fast contact is a new impact; ``pass_zones``: the bodies pass through each other
    inside the impact zones, where the impulse stands for the whole crash pulse, and are held
    or strike only elsewhere)."""
    return Held(np.array([mu_c, 2.0 * math.pi * frequency_hz, zeta, margin_m, pulse_s, float(substeps), catch_ms,
                          float(iterations), zone_m, float(pass_zones)]), np.zeros(IMP_SIZE), np.zeros(AGG_SIZE),
                np.zeros((2, MAX_ZONE, 2)), np.zeros(2, dtype=np.int64), np.zeros((2, MAX_SPOTS, 2)),
                np.zeros(1, dtype=np.int64), np.zeros(5))


@compiled(inline="always")
def place_pieces(s, pieces, npieces, nverts, wa, wb):
    # both cars' pieces in the ground frame at state s (the kernel's own body-to-ground
    # transform: sim.geometry.to_world is the same on numpy arrays, outside the hot path)
    for c in range(2):
        ct, st = math.cos(s[c, 2]), math.sin(s[c, 2])
        w = wa if c == 0 else wb
        for p in range(npieces[c]):
            for k in range(nverts[c, p]):
                bx, by = pieces[c, p, k, 0], pieces[c, p, k, 1]
                w[p, k, 0] = s[c, 0] + ct * bx - st * by
                w[p, k, 1] = s[c, 1] + st * bx + ct * by


@compiled(inline="always")
def _least_separation(r, nr, orr, o, no, enough):
    """Over the outline edges of polygon ``r`` (flags ``orr``), the largest separation of polygon
    ``o`` from the edge's line along its outward normal: ``(separation, edge)``; negative
    separation is the overlap along that normal. ``edge`` is -1 when ``r`` has no outline edge.
    A separation beyond ``enough`` is returned at once (the pieces are too far apart to matter)."""
    best, edge = -1e30, -1
    for i in range(nr):
        if not orr[i]:
            continue
        j = (i + 1) % nr
        ex, ey = r[j, 0] - r[i, 0], r[j, 1] - r[i, 1]
        ln = math.sqrt(ex * ex + ey * ey)
        if ln < 1e-12:
            continue
        nx, ny = ey / ln, -ex / ln
        sep = 1e30
        for k in range(no):
            sep = min(sep, (o[k, 0] - r[i, 0]) * nx + (o[k, 1] - r[i, 1]) * ny)
        if sep > best:
            best, edge = sep, i
            if sep > enough:
                break
    return best, edge


@compiled(inline="always")
def _manifold(a, na, oa, b, nb, ob, margin, pts, npts):
    """Contact points of two convex CCW pieces (``a`` of the first car, ``b`` of the second) that
    interpenetrate or lie within ``margin``: appended to ``pts`` from row ``npts`` as ``(x, y,
    depth, nx, ny)``, the normal pointing from the first car to the second. Returns the new
    row count."""
    sa, ea = _least_separation(a, na, oa, b, nb, margin)
    if sa > margin:
        return npts
    sb, eb = _least_separation(b, nb, ob, a, na, margin)
    if (ea < 0 and eb < 0) or sb > margin:
        return npts
    # the reference face: the outline edge along which the other piece sits least deep (a's, on
    # a near tie, so that the choice does not flip between steps)
    if ea >= 0 and (eb < 0 or sa >= sb - 1e-9):
        r, nr, i, o, no, flip = a, na, ea, b, nb, False
    else:
        r, nr, i, o, no, flip = b, nb, eb, a, na, True
    j = (i + 1) % nr
    v1x, v1y, v2x, v2y = r[i, 0], r[i, 1], r[j, 0], r[j, 1]
    ln = math.sqrt((v2x - v1x) ** 2 + (v2y - v1y) ** 2)
    tx, ty = (v2x - v1x) / ln, (v2y - v1y) / ln
    nx, ny = ty, -tx
    # the incident edge: the other piece's edge facing the reference face most
    best, k0 = 1e30, 0
    for k in range(no):
        l = (k + 1) % no
        ex, ey = o[l, 0] - o[k, 0], o[l, 1] - o[k, 1]
        le = math.sqrt(ex * ex + ey * ey)
        if le < 1e-12:
            continue
        d = (ey * nx - ex * ny) / le
        if d < best:
            best, k0 = d, k
    k1 = (k0 + 1) % no
    w1x, w1y, w2x, w2y = o[k0, 0], o[k0, 1], o[k1, 0], o[k1, 1]
    # clip the incident edge to the reference face's extent along it
    s1 = (w1x - v1x) * tx + (w1y - v1y) * ty
    s2 = (w2x - v1x) * tx + (w2y - v1y) * ty
    lo, hi = max(min(s1, s2), 0.0), min(max(s1, s2), ln)
    if hi < lo or abs(s2 - s1) < 1e-12:
        return npts
    for s in (lo, hi):
        f = (s - s1) / (s2 - s1)
        px, py = w1x + f * (w2x - w1x), w1y + f * (w2y - w1y)
        depth = -((px - v1x) * nx + (py - v1y) * ny)
        if depth <= -margin or npts >= MAX_POINTS:
            continue
        # the point midway between the two surfaces, the normal from the first car to the second
        pts[npts, 0] = px + 0.5 * depth * nx
        pts[npts, 1] = py + 0.5 * depth * ny
        pts[npts, 2] = depth
        pts[npts, 3] = -nx if flip else nx
        pts[npts, 4] = -ny if flip else ny
        npts += 1
        if hi - lo < 1e-9:
            break
    return npts


@compiled(inline="always")
def _effective_mass(car, s, px, py, nx, ny):
    # mass the pair presents at point p along n: 1 / (relative velocity change per unit impulse)
    k = 1.0 / car[0, 0] + 1.0 / car[1, 0]
    for c in range(2):
        rx, ry = px - s[c, 0], py - s[c, 1]
        cr = rx * ny - ry * nx
        k += cr * cr / car[c, 1]
    return 1.0 / k


@compiled(inline="always")
def contact_points(s, shapes, margin, wa, wb, pts):
    """The contact points of the two cars at state ``s``, every pair of pieces that
    interpenetrates or lies within ``margin``, into ``pts`` as ``(x, y, depth, nx, ny)``;
    returns their number. ``wa``/``wb`` are scratch for the placed pieces."""
    pieces, npieces, nverts, outer = shapes.pieces, shapes.npieces, shapes.nverts, shapes.outer
    place_pieces(s, pieces, npieces, nverts, wa, wb)
    n = 0
    for p in range(npieces[0]):
        for q in range(npieces[1]):
            n = _manifold(wa[p], nverts[0, p], outer[0, p], wb[q], nverts[1, q], outer[1, q], margin, pts, n)
    return n


@compiled(inline="always")
def forces_at(s, car, held, pts, n, gf):
    """Contact forces at the ``n`` points ``pts`` (:func:`contact_points` of state ``s``): fills
    ``gf[c] = (fx, fy, moment)`` per car and returns the power, the rate at which the forces do
    work on the pair (never positive but for the springs' release)."""
    for c in range(2):
        for k in range(3):
            gf[c, k] = 0.0
    cfg = held.cfg
    mu, omega, zeta = cfg[C_MU], cfg[C_OMEGA], cfg[C_ZETA]
    passing = cfg[C_PASS] > 0.5
    power = 0.0
    for i in range(n):
        depth = pts[i, 2]
        if depth <= 0.0:
            continue
        px, py, nx, ny = pts[i, 0], pts[i, 1], pts[i, 3], pts[i, 4]
        if passing and _in_zones(s, px, py, held, cfg[C_ZONE]):
            continue  # the crushed structures: the impulse made their whole exchange
        tx, ty = ny, -nx
        rax, ray, rbx, rby = px - s[0, 0], py - s[0, 1], px - s[1, 0], py - s[1, 1]
        ux = (s[1, 3] - s[1, 5] * rby) - (s[0, 3] - s[0, 5] * ray)
        uy = (s[1, 4] + s[1, 5] * rbx) - (s[0, 4] + s[0, 5] * rax)
        u_n, u_t = ux * nx + uy * ny, ux * tx + uy * ty
        if passing and u_n < -cfg[C_CATCH]:
            # a fast point out of the zones strikes (see catch) at the next sub-step: a damper
            # taking part of its approach first would take a share that shrinks with the step
            continue
        m_n = _effective_mass(car, s, px, py, nx, ny)
        spring = min(depth, PASS_SPRING_M) if passing else depth
        f_n = POINT_SHARE * m_n * omega * (omega * spring - 2.0 * zeta * u_n)
        if f_n <= 0.0:
            continue
        m_t = _effective_mass(car, s, px, py, tx, ty)
        f_t = -POINT_SHARE * 2.0 * zeta * m_t * omega * u_t
        lim = mu * f_n
        if f_t > lim:
            f_t = lim
        elif f_t < -lim:
            f_t = -lim
        # force on the second car; the first gets the opposite
        fx, fy = f_n * nx + f_t * tx, f_n * ny + f_t * ty
        gf[1, 0] += fx
        gf[1, 1] += fy
        gf[1, 2] += rbx * fy - rby * fx
        gf[0, 0] -= fx
        gf[0, 1] -= fy
        gf[0, 2] -= rax * fy - ray * fx
        power += fx * ux + fy * uy
    return power


@bare
def contact_forces(s, car, shapes, held, wa, wb, pts, gf):
    """Contact forces between the two cars at state ``s`` (see the module docstring): fills
    ``gf[c] = (fx, fy, moment)`` per car and returns ``(points, power)`` (:func:`forces_at`).
    ``wa``/``wb`` are scratch for the placed pieces, ``pts`` for the contact points."""
    n = contact_points(s, shapes, held.cfg[C_MARGIN], wa, wb, pts)
    return n, forces_at(s, car, held, pts, n, gf)


@compiled(inline="always")
def _kinetic(state, car):
    e = 0.0
    for c in range(2):
        e += 0.5 * car[c, 0] * (state[c, 3] ** 2 + state[c, 4] ** 2) + 0.5 * car[c, 1] * state[c, 5] ** 2
    return e


@compiled(inline="always")
def _apply(state, car, rax, ray, rbx, rby, px, py):
    # impulse (px, py) on the first car at lever (rax, ray), the opposite on the second
    state[0, 3] += px / car[0, 0]
    state[0, 4] += py / car[0, 0]
    state[0, 5] += (rax * py - ray * px) / car[0, 1]
    state[1, 3] -= px / car[1, 0]
    state[1, 4] -= py / car[1, 0]
    state[1, 5] -= (rbx * py - rby * px) / car[1, 1]


@compiled(inline="always")
def _rel(state, rax, ray, rbx, rby, nx, ny):
    # velocity of B's body point minus A's along n
    return (state[1, 3] - state[1, 5] * rby - state[0, 3] + state[0, 5] * ray) * nx + \
        (state[1, 4] + state[1, 5] * rbx - state[0, 4] - state[0, 5] * rax) * ny


PASS_SPRING_M = 0.002
"""Where the bodies pass through each other in the impact zones, the depth a held contact's
spring acts on is at most this: a point that leaves a zone deep in the other body must not push
with a spring it never compressed (its release would create the energy; 2 mm stores ~10 J)."""
NOTHING, CAUGHT, STRIKE = 0, 1, 2
"""What :func:`catch` found: no fast contact, one it caught, or a strike (a new impact)."""
TOUCH_M = 1e-4
"""A point this close counts as touching (for catching it)."""


@compiled(inline="always")
def _in_zones(state, px, py, held, zone_m):
    # is the point within zone_m of an impact zone on both cars (body frames)? A strike away
    # from them on either car is a new impact: other body points meet
    for c in range(2):
        ct, st = math.cos(state[c, 2]), math.sin(state[c, 2])
        dx, dy = px - state[c, 0], py - state[c, 1]
        bx, by = ct * dx + st * dy, -st * dx + ct * dy
        n = held.nzones[c]
        best = 1e30
        for k in range(held.nspots[0]):
            best = min(best, math.sqrt((bx - held.spots[c, k, 0]) ** 2 + (by - held.spots[c, k, 1]) ** 2))
        for k in range(n):
            # distance to each zone point and to each edge of the zone outline (closed)
            ax, ay = held.zones[c, k, 0], held.zones[c, k, 1]
            qx, qy = held.zones[c, (k + 1) % n, 0], held.zones[c, (k + 1) % n, 1]
            ex, ey = qx - ax, qy - ay
            ll = ex * ex + ey * ey
            f = 0.0 if ll < 1e-18 else min(1.0, max(0.0, ((bx - ax) * ex + (by - ay) * ey) / ll))
            best = min(best, math.sqrt((bx - ax - f * ex) ** 2 + (by - ay - f * ey) ** 2))
        if best > zone_m and not _inside(held.zones[c], n, bx, by):
            return False
    return True


@compiled(inline="always")
def _inside(poly, n, x, y):
    # point in a convex polygon, either orientation (at least three points)
    if n < 3:
        return False
    sign = 0.0
    for k in range(n):
        l = (k + 1) % n
        cr = (poly[l, 0] - poly[k, 0]) * (y - poly[k, 1]) - (poly[l, 1] - poly[k, 1]) * (x - poly[k, 0])
        if cr != 0.0:
            if sign == 0.0:
                sign = cr
            elif sign * cr < 0.0:
                return False
    return True


@bare
def catch(state, rest, t, car, shapes, held, wa, wb, pts, lam, vel0):
    """Catch a fast contact by an impulse (see the module docstring) at state ``state``, in
    place; its figures go to ``held.agg``. Returns ``(what, n)``: ``CAUGHT`` when it did,
    ``STRIKE`` when the fast contact is away from the impact zones (a new impact: its point and
    normal are then in ``held.strike``, nothing is changed), else ``NOTHING``; and the number of
    contact points it left in ``pts`` (the positions did not change: they serve the step that
    follows). ``held.strike[4]`` is then the time
    until the first fast point still apart touches (1e30: none). ``wa``/``wb``, ``pts``, ``lam``
    and ``vel0`` are scratch."""
    cfg = held.cfg
    n = contact_points(state, shapes, cfg[C_MARGIN], wa, wb, pts)
    # a fast point that touches is caught now; one still apart (within the margin) says when it
    # will touch, and the step is cut there, so that it is caught at contact, not before it
    fast = False
    held.strike[4] = 1e30
    for i in range(n):
        rax, ray = pts[i, 0] - state[0, 0], pts[i, 1] - state[0, 1]
        rbx, rby = pts[i, 0] - state[1, 0], pts[i, 1] - state[1, 1]
        u_n = _rel(state, rax, ray, rbx, rby, pts[i, 3], pts[i, 4])
        if u_n >= -cfg[C_CATCH]:
            continue
        if pts[i, 2] < -TOUCH_M:
            held.strike[4] = min(held.strike[4], -pts[i, 2] / -u_n)
            continue
        in_zone = _in_zones(state, pts[i, 0], pts[i, 1], held, cfg[C_ZONE])
        if in_zone and cfg[C_PASS] > 0.5:
            continue  # passes through: see forces_at
        fast = True
        if not in_zone:
            # other body points strike: a new impact, for the impulse model
            held.strike[0], held.strike[1], held.strike[2], held.strike[3] = pts[i, 0], pts[i, 1], pts[i, 3], pts[i, 4]
            return STRIKE, n
    if not fast:
        return NOTHING, n
    for c in range(2):
        for k in range(3):
            vel0[c, k] = state[c, 3 + k]
    e0 = _kinetic(state, car)
    mu = cfg[C_MU]
    use_friction = mu > 0.0
    while True:
        for i in range(n):
            lam[i, 0] = 0.0
            lam[i, 1] = 0.0
        for _ in range(int(cfg[C_ITER])):
            for i in range(n):
                if pts[i, 2] < -TOUCH_M:
                    continue  # not touching yet
                nx, ny = pts[i, 3], pts[i, 4]
                rax, ray = pts[i, 0] - state[0, 0], pts[i, 1] - state[0, 1]
                rbx, rby = pts[i, 0] - state[1, 0], pts[i, 1] - state[1, 1]
                m_n = _effective_mass(car, state, pts[i, 0], pts[i, 1], nx, ny)
                new = max(lam[i, 0] - m_n * _rel(state, rax, ray, rbx, rby, nx, ny), 0.0)
                dl = new - lam[i, 0]
                lam[i, 0] = new
                _apply(state, car, rax, ray, rbx, rby, -dl * nx, -dl * ny)
                if use_friction:
                    tx, ty = ny, -nx
                    m_t = _effective_mass(car, state, pts[i, 0], pts[i, 1], tx, ty)
                    bound = mu * lam[i, 0]
                    new = min(max(lam[i, 1] - m_t * _rel(state, rax, ray, rbx, rby, tx, ty), -bound), bound)
                    df = new - lam[i, 1]
                    lam[i, 1] = new
                    _apply(state, car, rax, ray, rbx, rby, -df * tx, -df * ty)
        e1 = _kinetic(state, car)
        if e1 <= e0 + 1e-9 * (1.0 + e0) or not use_friction:
            break
        for c in range(2):
            for k in range(3):
                state[c, 3 + k] = vel0[c, k]
        use_friction = False
    g, imp = held.agg, held.imp
    early = imp[I_ACTIVE] > 0.5 and t - imp[I_T0] <= cfg[C_PULSE]
    if g[G_N] + g[G_CATCHES] == 0.0:
        g[G_T0] = t
    g[G_CATCHES] += 1.0
    g[G_T1] = max(g[G_T1], t)
    g[G_ENERGY] += e0 - e1
    for i in range(n):
        if pts[i, 2] < -TOUCH_M:
            continue
        nx, ny = pts[i, 3], pts[i, 4]
        g[G_PX] -= lam[i, 0] * nx + lam[i, 1] * ny
        g[G_PY] -= lam[i, 0] * ny - lam[i, 1] * nx
    for c in range(2):
        for k in range(3):
            dv = state[c, 3 + k] - vel0[c, k]
            g[G_DV + 3 * c + k] += dv
            if early:
                imp[I_UO + 3 * c + k] += dv
        rest[c] = False
    return CAUGHT, n
