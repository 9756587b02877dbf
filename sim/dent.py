"""Where a later impact dents each car: the stretch of each body's outline that the other car
enters while the impact's crush is taken up, and the stretch's centre.

A mark on a body is a dent, and a mark's position is its centre: the first point of the bodies
to touch is where the dent begins, and where the contact slides (a sideswipe) the dent runs on
from it along the body. The impulse model resolves an impact in an instant, so the crush it
stands for is rebuilt here, with two assumptions, both stated where the dent is reported:

- **The crush takes energy in proportion to the area crushed**, the same for both impacts of
  the same two cars: an impact that dissipates E_k crushes ``A_1 E_k / E_1``, with ``A_1`` the
  first impact's overlap at its poses (the crush of the evidence) and ``E_1`` the energy its
  impulse dissipated.
- **During the pulse the velocities change at a constant rate** from their values before the
  impulse to those after it. The bodies are deepest in each other when the normal approach
  at the centre has stopped, a share ``1 / (1 + e_n)`` of the way through the pulse; that
  moment lies on a line through the touching poses, ``pose + T D`` with ``D`` fixed by the
  velocities and ``T`` the pulse's length, and ``T`` is the one at which the bodies, passing
  through each other, overlap by the crushed area.

The dent on a car is the stretch of its outline the other car has entered on the way there:
the smallest stretch of the outline that holds the first touch and the overlaps at
``SWEEP_SAMPLES`` moments up to the deepest, projected onto it. Its middle is the dent's centre.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import compiled
from .contact import place_pieces
from .outline import point_on_outline, project_on_outline

NEAR_M = 0.02
"""The pieces of each car within this of the impact's centre at the touch are the ones that
crush (the others belong to contacts elsewhere, such as the first impact's)."""
MAX_PULSE_S = 2.0
"""Longest pulse searched for: an impact whose crush no pulse reaches dents as far as it can."""
_MAXV = 32


@compiled(inline="always")
def _clip(src, n, ax, ay, bx, by, dst):
    # the part of convex polygon src[:n] left of the directed line a -> b
    m = 0
    for i in range(n):
        j = (i + 1) % n
        si = (bx - ax) * (src[i, 1] - ay) - (by - ay) * (src[i, 0] - ax)
        sj = (bx - ax) * (src[j, 1] - ay) - (by - ay) * (src[j, 0] - ax)
        if si >= 0.0:
            dst[m, 0], dst[m, 1] = src[i, 0], src[i, 1]
            m += 1
        if (si >= 0.0) != (sj >= 0.0):
            f = si / (si - sj)
            dst[m, 0] = src[i, 0] + f * (src[j, 0] - src[i, 0])
            dst[m, 1] = src[i, 1] + f * (src[j, 1] - src[i, 1])
            m += 1
    return m


@compiled(inline="always")
def _area(p, n):
    a = 0.0
    for i in range(n):
        j = (i + 1) % n
        a += p[i, 0] * p[j, 1] - p[j, 0] * p[i, 1]
    return 0.5 * a


@compiled(inline="always")
def _distance(placed, p, n, px, py):
    # from (px, py) to placed piece p (n vertices), 0 inside
    poly = placed[p]
    inside = True
    best = 1e300
    for i in range(n):
        j = (i + 1) % n
        ex, ey = poly[j, 0] - poly[i, 0], poly[j, 1] - poly[i, 1]
        if ex * (py - poly[i, 1]) - ey * (px - poly[i, 0]) < 0.0:
            inside = False
        ln2 = ex * ex + ey * ey
        u = 0.0 if ln2 < 1e-18 else min(max(((px - poly[i, 0]) * ex + (py - poly[i, 1]) * ey) / ln2, 0.0), 1.0)
        best = min(best, math.hypot(px - poly[i, 0] - u * ex, py - poly[i, 1] - u * ey))
    return 0.0 if inside else best


@compiled
def _buffers(n_pieces):
    # work arrays of the overlap: both cars' placed pieces, two clip buffers, a count
    return (np.empty((n_pieces, _MAXV, 2)), np.empty((n_pieces, _MAXV, 2)), np.empty((_MAXV, 2)),
            np.empty((_MAXV, 2)), np.full(1, -1, dtype=np.int64))


@compiled
def _overlap(pieces, npieces, nverts, near, poses, out, nout, work):
    """Area of the overlap of the near pieces placed at ``poses`` (2, 3); when ``nout[0] >= 0``
    the overlap polygons' vertices are also written to ``out`` (their count to ``nout[0]``)."""
    wa, wb, buf1, buf2, _ = work
    place_pieces(poses, pieces, npieces, nverts, wa, wb)
    total = 0.0
    for q in range(npieces[1]):
        if not near[1, q]:
            continue
        nb = nverts[1, q]
        for p in range(npieces[0]):
            if not near[0, p]:
                continue
            m = nverts[0, p]
            buf1[:m] = wa[p, :m]
            for i in range(nb):
                j = (i + 1) % nb
                m = _clip(buf1, m, wb[q, i, 0], wb[q, i, 1], wb[q, j, 0], wb[q, j, 1], buf2)
                buf1[:m] = buf2[:m]
                if m == 0:
                    break
            if m >= 3:
                a = _area(buf1, m)
                if a > 0.0:
                    total += a
                    if nout[0] >= 0:
                        for k in range(m):
                            if nout[0] < out.shape[0]:
                                out[nout[0], 0], out[nout[0], 1] = buf1[k, 0], buf1[k, 1]
                                nout[0] += 1
    return total


@compiled
def _area_at(pieces, npieces, nverts, near, state, d, t, poses, out, work):
    # the overlap with both cars moved from the touch along their lines of engagement by t
    for c in range(2):
        for k in range(3):
            poses[c, k] = state[c, k] + t * d[c, k]
    return _overlap(pieces, npieces, nverts, near, poses, out, work[4], work)


SWEEP_SAMPLES = 8
"""Moments of the engagement (evenly spaced up to the deepest) whose overlaps make the dent."""
MAX_POINTS = 1024


@compiled
def _into_bodies(out, n, poses, dims, s_out, ns):
    # ground-frame points out[:n] onto both cars' outlines at ``poses``: perimeter coordinates
    for c in range(2):
        f, r, h = dims[c, 0], dims[c, 1], dims[c, 2]
        per = 2.0 * ((f - r) + 2.0 * h)
        ct, st = math.cos(poses[c, 2]), math.sin(poses[c, 2])
        for k in range(n):
            if ns[0] + k >= s_out.shape[1]:
                break
            ex, ey = out[k, 0] - poses[c, 0], out[k, 1] - poses[c, 1]
            s_out[c, ns[0] + k] = project_on_outline(f, r, h, ct * ex + st * ey, -st * ex + ct * ey)[0] % per
    ns[0] = min(ns[0] + n, s_out.shape[1])


@compiled
def engagement(pieces, npieces, nverts, state, post, e_n, cx, cy, target_m2, dims, s_out):
    """The dent of an impact at centre ``(cx, cy)`` whose bodies touch at ``state`` (2, 6: poses
    and the velocities before the impulse) and leave it with ``post`` (2, 3), normal restitution
    ``e_n``. The pulse length T is the one at which the bodies, passing through each other, overlap
    by ``target_m2`` at their deepest (or as much as any pulse up to ``MAX_PULSE_S`` gives).
    Writes to ``s_out[c]`` the perimeter coordinates (car ``c``'s outline, ``dims[c]`` = front x,
    rear x, half-width) of the touch and of every overlap met on the way to the deepest moment;
    returns ``(T, overlap m^2 at the deepest, number of coordinates)``."""
    near = np.zeros((2, nverts.shape[1]), dtype=np.bool_)
    work = _buffers(nverts.shape[1])
    wa, wb = work[0], work[1]
    place_pieces(state, pieces, npieces, nverts, wa, wb)
    for c in range(2):
        for p in range(npieces[c]):
            near[c, p] = _distance(wa if c == 0 else wb, p, nverts[c, p], cx, cy) <= NEAR_M
    f = 1.0 / (1.0 + e_n)
    d = np.empty((2, 3))
    for c in range(2):
        for k in range(3):
            d[c, k] = state[c, 3 + k] * f + (post[c, k] - state[c, 3 + k]) * f * f / 2.0
    poses = np.empty((2, 3))
    out = np.empty((MAX_POINTS, 2))
    lo, hi = 0.0, 1e-3
    a_hi = _area_at(pieces, npieces, nverts, near, state, d, hi, poses, out, work)
    while a_hi < target_m2 and hi < MAX_PULSE_S:
        a_next = _area_at(pieces, npieces, nverts, near, state, d, 2.0 * hi, poses, out, work)
        if a_hi > 0.0 and a_next < a_hi:
            # turning out of each other: the overlap rises, then falls, along the line. Where its
            # peak holds the crush, the crush is taken up on the way there; where it does not,
            # the peak (the deepest they get) is as far as the dent goes
            a, b = lo, 2.0 * hi
            for _ in range(40):
                m1, m2 = a + (b - a) / 3.0, b - (b - a) / 3.0
                if (_area_at(pieces, npieces, nverts, near, state, d, m1, poses, out, work)
                        < _area_at(pieces, npieces, nverts, near, state, d, m2, poses, out, work)):
                    a = m1
                else:
                    b = m2
            hi = 0.5 * (a + b)
            a_hi = _area_at(pieces, npieces, nverts, near, state, d, hi, poses, out, work)
            break
        lo, hi, a_hi = hi, 2.0 * hi, a_next
    if a_hi >= target_m2:
        for _ in range(30):  # the pulse to a part in 10^9 of the bracket
            mid = 0.5 * (lo + hi)
            if _area_at(pieces, npieces, nverts, near, state, d, mid, poses, out, work) >= target_m2:
                hi = mid
            else:
                lo = mid
    ns = np.zeros(1, dtype=np.int64)
    out[0, 0], out[0, 1] = cx, cy
    for c in range(2):
        for k in range(3):
            poses[c, k] = state[c, k]
    _into_bodies(out, 1, poses, dims, s_out, ns)
    area = 0.0
    n = np.zeros(1, dtype=np.int64)
    for j in range(1, SWEEP_SAMPLES + 1):
        t = hi * j / SWEEP_SAMPLES
        for c in range(2):
            for k in range(3):
                poses[c, k] = state[c, k] + t * d[c, k]
        n[0] = 0
        area = _overlap(pieces, npieces, nverts, near, poses, out, n, work)
        _into_bodies(out, n[0], poses, dims, s_out, ns)
    return hi, area, ns[0]


@compiled
def covering_arc(s, n, per):
    """The shortest stretch of a closed outline of length ``per`` that holds the perimeter
    coordinates ``s[:n]``: ``(start, length)``, counter-clockwise from ``start``."""
    v = np.sort(s[:n])
    # the widest gap between neighbours (round the end too) is what the stretch leaves out
    gap, start = per - (v[n - 1] - v[0]), v[0]
    for k in range(n - 1):
        if v[k + 1] - v[k] > gap:
            gap, start = v[k + 1] - v[k], v[k + 1]
    return start, per - gap


def crushed_area_m2(first_overlap_m2: float, first_energy_j: float, energy_j: float) -> float:
    """The area an impact dissipating ``energy_j`` crushes, at the first impact's energy per
    crushed area (its overlap at the impact poses over its impulse's energy)."""
    return first_overlap_m2 * energy_j / first_energy_j


def dents(shapes, state, post, e_n: float, centre, target_m2: float, vehicles):
    """Each car's dent from a later impact (see the module's description): per car
    ``(start s, length, centre s, centre point (x, y))`` on its undeformed outline, then the
    overlap reached at the deepest moment (m^2) and the pulse length (s). ``state`` is both cars'
    state at the touch, before the impulse; ``post`` their velocities after it."""
    dims = np.array([[v.front_x, v.rear_x, v.width / 2.0] for v in vehicles])
    s_out = np.zeros((2, MAX_POINTS))
    t, area, n = engagement(shapes.pieces, shapes.npieces, shapes.nverts, np.asarray(state, float),
                            np.asarray(post, float), float(e_n), float(centre[0]), float(centre[1]),
                            float(target_m2), dims, s_out)
    cars = []
    for c in range(2):
        f, r, h = dims[c]
        per = 2.0 * ((f - r) + 2.0 * h)
        start, length = covering_arc(s_out[c], n, per)
        mid = (start + 0.5 * length) % per
        cars.append((float(start), float(length), float(mid), tuple(point_on_outline(f, r, h, mid))))
    return tuple(cars), float(area), float(t)


def impact_dents(shapes, first_overlap_m2: float, traj, index: int, vehicles, energy_factor: float = 1.0):
    """:func:`dents` of impact ``index`` of a finished trajectory (its first impact's overlap at
    the impact poses is ``first_overlap_m2``), as the world rebuilds them, with the crushed area
    scaled by ``energy_factor`` (a what-if: that many times the impact's energy)."""
    k1, k = traj.impact(1), traj.impact(index)
    state = traj.state_at(k.time_s).copy()
    state[:, 3:] = [k.pre[i] for i in traj.ids]
    crushed = crushed_area_m2(first_overlap_m2, k1.energy_dissipated_j, k.energy_dissipated_j)
    return dents(shapes, state, [k.post[i] for i in traj.ids], k.restitution_normal, k.center,
                 energy_factor * crushed, vehicles)
