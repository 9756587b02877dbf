"""Held contacts between the crushed bodies, compiled into the simulation step.

An impact is an impulse (:mod:`sim.impact`) that stands for its whole crash pulse. What follows
it while the bodies still touch is a held contact: every step in which the bodies
interpenetrate before they have parted, each interpenetrating pair of convex pieces becomes a
contact (its overlap's two ends, the separating-axis normal, its depth) and the contacts are
solved together, at velocity level, by projected Gauss-Seidel (at both ends of each overlap, so
that the bodies cannot turn into each other about a contact point):

* no approach along each contact's normal (normal impulse >= 0, no rebound);
* Coulomb friction along it, ``|friction| <= mu_c * normal`` (sticking inside the cone, sliding
  on it).

Every solve is checked for energy: one that would gain kinetic energy (friction bounds that
moved during the sweeps can do that) is done again without friction. Normal impulses alone,
from zero, each sweep step minimising the kinetic energy along one contact, cannot gain energy,
so no held contact does. What is left of the depth beyond a small slop is then taken out by
moving the bodies apart along the deepest contact's normal, in inverse proportion to their
masses (positions only: no energy).

Layout of :class:`Held` (float64 arrays, filled by the world, changed in place here):

* ``cfg = [mu_c, slop_m, pulse_s, iterations]``;
* ``imp``: the impact the contacts follow (see the ``I_*`` indices): active flag, its time, its
  normal and the centre's lever arms from both CGs then, and both cars' velocities as the
  impact's impulse and the contacts held within ``pulse_s`` of it alone make them (what the
  centre's restitution becomes once those early contacts are counted);
* ``agg``: the contacts held since the impact (see the ``G_*`` indices): step count, the impulse
  sum on the first car, the energy dissipated, the largest gain of one step, both cars' velocity
  changes, the first and last time.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from .compiled import compiled

Held = namedtuple("Held", ["cfg", "imp", "agg"])
Held.__doc__ = """Held-contact settings, the impact the contacts follow and their sums (see the
module docstring)."""

C_MU, C_SLOP, C_PULSE, C_ITER = range(4)
I_ACTIVE, I_T0, I_NX, I_NY, I_LAX, I_LAY, I_LBX, I_LBY = range(8)
I_UO = 8
"""``imp[I_UO + 3 c + k]``: car c's velocity component k as the impact's impulse and the contacts
held within ``pulse_s`` of it alone make them."""
IMP_SIZE = 14
G_N, G_PX, G_PY, G_ENERGY, G_GAIN = range(5)
G_DV = 5
"""``agg[G_DV + 3 c + k]``: car c's velocity change, component k."""
G_T0, G_T1 = 11, 12
AGG_SIZE = 13
MAX_CONTACTS = 16
CLIP_VERTS = 24


def new_held(mu_c: float, slop_m: float, pulse_s: float, iterations: int = 12) -> Held:
    """Empty held-contact arrays with these settings."""
    return Held(np.array([mu_c, slop_m, pulse_s, float(iterations)]), np.zeros(IMP_SIZE), np.zeros(AGG_SIZE))


@compiled(inline="always")
def _sat_axis(a, na, oa, b, nb, ob):
    """Separating-axis test of two convex CCW polygons: ``(depth, nx, ny)``, depth negative when
    an axis separates them (the gap along it); otherwise the least overlap along an axis of an
    outline edge (``oa``/``ob`` flag them), that axis pointing from ``a`` towards ``b``."""
    depth, bx, by = 1e30, 0.0, 0.0
    gap = 1e30
    for pass_ in range(2):
        p = a if pass_ == 0 else b
        n = na if pass_ == 0 else nb
        o = oa if pass_ == 0 else ob
        for i in range(n):
            j = (i + 1) % n
            ex = p[j, 0] - p[i, 0]
            ey = p[j, 1] - p[i, 1]
            ln = math.sqrt(ex * ex + ey * ey)
            if ln < 1e-12:
                continue
            nx, ny = ey / ln, -ex / ln
            amin, amax = 1e30, -1e30
            for k in range(na):
                d = a[k, 0] * nx + a[k, 1] * ny
                amin = min(amin, d)
                amax = max(amax, d)
            bmin, bmax = 1e30, -1e30
            for k in range(nb):
                d = b[k, 0] * nx + b[k, 1] * ny
                bmin = min(bmin, d)
                bmax = max(bmax, d)
            gap = min(gap, amax - bmin, bmax - amin)
            if not o[i]:
                continue
            if amax - bmin < depth:  # b lies on the +n side of a
                depth, bx, by = amax - bmin, nx, ny
            if bmax - amin < depth:  # b lies on the -n side
                depth, bx, by = bmax - amin, -nx, -ny
    if gap <= 0.0 or depth == 1e30:
        return min(gap, 0.0), 0.0, 0.0
    return depth, bx, by


@compiled(inline="always")
def _contact_ends(a, na, b, nb, tx, ty, buf0, buf1):
    """The two ends, along the tangent ``(tx, ty)``, of the intersection of two convex CCW
    polygons (Sutherland-Hodgman clipping): ``(x0, y0, x1, y1, ok)``, ``ok`` False when they do
    not intersect. Holding both ends (not one middle point) keeps the bodies from turning into
    each other about the contact."""
    m = na
    for k in range(na):
        buf0[k, 0] = a[k, 0]
        buf0[k, 1] = a[k, 1]
    src, dst = buf0, buf1
    for i in range(nb):
        j = (i + 1) % nb
        ex, ey = b[j, 0] - b[i, 0], b[j, 1] - b[i, 1]
        cnt = 0
        for k in range(m):
            l = (k + 1) % m
            sk = ex * (src[k, 1] - b[i, 1]) - ey * (src[k, 0] - b[i, 0])
            sl = ex * (src[l, 1] - b[i, 1]) - ey * (src[l, 0] - b[i, 0])
            if sk >= 0.0 and cnt < CLIP_VERTS:
                dst[cnt, 0] = src[k, 0]
                dst[cnt, 1] = src[k, 1]
                cnt += 1
            if (sk >= 0.0) != (sl >= 0.0) and cnt < CLIP_VERTS:
                f = sk / (sk - sl)
                dst[cnt, 0] = src[k, 0] + f * (src[l, 0] - src[k, 0])
                dst[cnt, 1] = src[k, 1] + f * (src[l, 1] - src[k, 1])
                cnt += 1
        m = cnt
        src, dst = dst, src
        if m == 0:
            return 0.0, 0.0, 0.0, 0.0, False
    lo, hi = 1e30, -1e30
    x0, y0, x1, y1 = 0.0, 0.0, 0.0, 0.0
    for k in range(m):
        d = src[k, 0] * tx + src[k, 1] * ty
        if d < lo:
            lo, x0, y0 = d, src[k, 0], src[k, 1]
        if d > hi:
            hi, x1, y1 = d, src[k, 0], src[k, 1]
    return x0, y0, x1, y1, True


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
def _kinetic(state, car):
    e = 0.0
    for c in range(2):
        e += 0.5 * car[c, 0] * (state[c, 3] ** 2 + state[c, 4] ** 2) + 0.5 * car[c, 1] * state[c, 5] ** 2
    return e


@compiled(inline="always")
def _compliance(car, rax, ray, rbx, rby, nx, ny, sax, say, sbx, sby, mx, my):
    # change of the relative velocity along n at levers r per unit impulse on A along -m at levers s
    return (nx * mx + ny * my) * (1.0 / car[0, 0] + 1.0 / car[1, 0]) + \
        (rax * ny - ray * nx) * (sax * my - say * mx) / car[0, 1] + \
        (rbx * ny - rby * nx) * (sbx * my - sby * mx) / car[1, 1]


@compiled
def hold(state, rest, t, car, shapes, held, wa, wb, cbuf, lam, vel0, buf0, buf1):
    """Hold the contacts of the interpenetrating bodies at state ``state`` (see the module
    docstring); ``wa``/``wb`` are scratch for the placed pieces, ``cbuf`` for up to
    ``MAX_CONTACTS`` contacts ``(x, y, nx, ny, depth)``, ``lam`` for their impulses, ``vel0`` for
    the velocities before the solve, ``buf0``/``buf1`` for clipping. Returns the number of
    contacts (0: nothing to hold)."""
    pieces, npieces, nverts, outer = shapes.pieces, shapes.npieces, shapes.nverts, shapes.outer
    for c in range(2):
        ct, st = math.cos(state[c, 2]), math.sin(state[c, 2])
        w = wa if c == 0 else wb
        for p in range(npieces[c]):
            for k in range(nverts[c, p]):
                bx, by = pieces[c, p, k, 0], pieces[c, p, k, 1]
                w[p, k, 0] = state[c, 0] + ct * bx - st * by
                w[p, k, 1] = state[c, 1] + st * bx + ct * by
    nc = 0
    deepest = -1
    for p in range(npieces[0]):
        for q in range(npieces[1]):
            if nc >= MAX_CONTACTS:
                break
            d, nx, ny = _sat_axis(wa[p], nverts[0, p], outer[0, p], wb[q], nverts[1, q], outer[1, q])
            if d <= 0.0:
                continue
            x0, y0, x1, y1, ok = _contact_ends(wa[p], nverts[0, p], wb[q], nverts[1, q], ny, -nx, buf0, buf1)
            if not ok:
                continue
            if deepest < 0 or d > cbuf[deepest, 4]:
                deepest = nc
            cbuf[nc, 0], cbuf[nc, 1], cbuf[nc, 2], cbuf[nc, 3], cbuf[nc, 4] = x0, y0, nx, ny, d
            nc += 1
            if (x1 - x0) ** 2 + (y1 - y0) ** 2 > 1e-6 and nc < MAX_CONTACTS:
                cbuf[nc, 0], cbuf[nc, 1], cbuf[nc, 2], cbuf[nc, 3], cbuf[nc, 4] = x1, y1, nx, ny, d
                nc += 1
    if nc == 0:
        return 0
    cfg, imp = held.cfg, held.imp
    mu = cfg[C_MU]
    n_iter = int(cfg[C_ITER])
    early = imp[I_ACTIVE] > 0.5 and t - imp[I_T0] <= cfg[C_PULSE]
    for c in range(2):
        for k in range(3):
            vel0[c, k] = state[c, 3 + k]
    e0 = _kinetic(state, car)
    use_friction = mu > 0.0
    while True:
        for i in range(nc):
            lam[i, 0] = 0.0
            lam[i, 1] = 0.0
        for _ in range(n_iter):
            for i in range(nc):
                qx, qy, nx, ny = cbuf[i, 0], cbuf[i, 1], cbuf[i, 2], cbuf[i, 3]
                rax, ray, rbx, rby = qx - state[0, 0], qy - state[0, 1], qx - state[1, 0], qy - state[1, 1]
                # normal: no approach
                u_n = (state[1, 3] - state[1, 5] * rby - state[0, 3] + state[0, 5] * ray) * nx + \
                    (state[1, 4] + state[1, 5] * rbx - state[0, 4] - state[0, 5] * rax) * ny
                k_nn = _compliance(car, rax, ray, rbx, rby, nx, ny, rax, ray, rbx, rby, nx, ny)
                new = max(lam[i, 0] - u_n / k_nn, 0.0)
                dl = new - lam[i, 0]
                lam[i, 0] = new
                _apply(state, car, rax, ray, rbx, rby, -dl * nx, -dl * ny)
                if use_friction:
                    tx, ty = ny, -nx
                    u_t = (state[1, 3] - state[1, 5] * rby - state[0, 3] + state[0, 5] * ray) * tx + \
                        (state[1, 4] + state[1, 5] * rbx - state[0, 4] - state[0, 5] * rax) * ty
                    k_tt = _compliance(car, rax, ray, rbx, rby, tx, ty, rax, ray, rbx, rby, tx, ty)
                    bound = mu * lam[i, 0]
                    new = min(max(lam[i, 1] - u_t / k_tt, -bound), bound)
                    df = new - lam[i, 1]
                    lam[i, 1] = new
                    _apply(state, car, rax, ray, rbx, rby, -df * tx, -df * ty)
        e1 = _kinetic(state, car)
        if e1 <= e0 + 1e-9 * (1.0 + e0) or not use_friction:
            break
        # friction made this solve gain energy: restore and solve with normal impulses alone
        for c in range(2):
            for k in range(3):
                state[c, 3 + k] = vel0[c, k]
        use_friction = False
    # what the solve did, for the impact's contact phase
    g = held.agg
    g[G_N] += 1.0
    if g[G_N] == 1.0:
        g[G_T0] = t
    g[G_T1] = t
    g[G_ENERGY] += e0 - e1
    g[G_GAIN] = max(g[G_GAIN], e1 - e0)
    for c in range(2):
        moved = False
        for k in range(3):
            dv = state[c, 3 + k] - vel0[c, k]
            g[G_DV + 3 * c + k] += dv
            if early:
                imp[I_UO + 3 * c + k] += dv
            moved = moved or dv != 0.0
        if moved:
            rest[c] = False
    for i in range(nc):
        nx, ny = cbuf[i, 2], cbuf[i, 3]
        g[G_PX] -= lam[i, 0] * nx + lam[i, 1] * ny
        g[G_PY] -= lam[i, 0] * ny - lam[i, 1] * nx
    # what is left of the depth beyond the slop: move the bodies apart along the deepest normal
    excess = cbuf[deepest, 4] - cfg[C_SLOP]
    if excess > 0.0:
        ma, mb = car[0, 0], car[1, 0]
        nx, ny = cbuf[deepest, 2], cbuf[deepest, 3]
        fa, fb = excess * mb / (ma + mb), excess * ma / (ma + mb)
        state[0, 0] -= fa * nx
        state[0, 1] -= fa * ny
        state[1, 0] += fb * nx
        state[1, 1] += fb * ny
    return nc
