"""Positions on a car's undeformed outline, measured along it.

The outline is the body-frame rectangle of :meth:`sim.vehicle.Vehicle.outline`: corners
front-left, rear-left, rear-right, front-right, counter-clockwise. A perimeter coordinate ``s``
runs from the front-left corner along the left side, the rear, the right side and the front,
in metres. Compiled: a search places every second impact's dent on both outlines.
"""

from __future__ import annotations

import math

from .compiled import compiled


@compiled(inline="always")
def _corner(f, r, h, i):
    if i == 0:
        return f, h
    if i == 1:
        return r, h
    if i == 2:
        return r, -h
    return f, -h


@compiled
def project_on_outline(f, r, h, px, py):
    """The point of the outline (front x ``f``, rear x ``r``, half-width ``h``) nearest the
    body-frame point ``(px, py)``: ``(s, edge, u, qx, qy)`` with ``s`` its perimeter coordinate,
    ``edge`` 0-3 (left, rear, right, front), ``u`` in [0, 1] along that edge and ``(qx, qy)`` the
    point. Of two edges equally near, the first in that order."""
    best, bi, bu, bs, bqx, bqy = 1e300, 0, 0.0, 0.0, f, h
    s0 = 0.0
    for i in range(4):
        ax, ay = _corner(f, r, h, i)
        bx, by = _corner(f, r, h, (i + 1) % 4)
        dx, dy = bx - ax, by - ay
        n = dx * dx + dy * dy
        u = min(max(((px - ax) * dx + (py - ay) * dy) / n, 0.0), 1.0)
        qx, qy = ax + u * dx, ay + u * dy
        dist = math.hypot(px - qx, py - qy)
        length = math.sqrt(n)
        if dist < best - 1e-12:
            best, bi, bu, bs, bqx, bqy = dist, i, u, s0 + u * length, qx, qy
        s0 += length
    return bs, bi, bu, bqx, bqy


@compiled
def point_on_outline(f, r, h, s):
    """The body-frame point at perimeter coordinate ``s`` (taken modulo the perimeter)."""
    per = 2.0 * ((f - r) + 2.0 * h)
    s = s % per
    for i in range(4):
        ax, ay = _corner(f, r, h, i)
        bx, by = _corner(f, r, h, (i + 1) % 4)
        length = math.hypot(bx - ax, by - ay)
        if s <= length or i == 3:
            u = min(s / length, 1.0)
            return ax + u * (bx - ax), ay + u * (by - ay)
        s -= length
    return f, h


def perimeter_distance(s1: float, s2: float, perimeter: float) -> float:
    """Distance between two perimeter coordinates along the outline, the shorter way round."""
    gap = abs(s1 - s2) % perimeter
    return min(gap, perimeter - gap)
