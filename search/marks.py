"""Second-impact marks matched on the car bodies.

A mark says where on a body the second impact struck: a side (left, right, front, rear) and a
distance along it. A simulated second impact matches it when the impact's centre, taken into
that car's body frame at the moment of the impact and projected onto the undeformed outline,
lands within the mark tolerance of the mark, measured along the outline (a mark at a corner is
matched by a strike just round it). Distances are measured along the
outline, so a strike on the other side of the car is as far from the mark as the way round the
body, never the short way through it or across the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.geometry import to_body
from sim.vehicle import Vehicle

SIDES = ("left", "rear", "right", "front")
"""The outline's edges in the order of ``Vehicle.outline()`` (counter-clockwise from the
front-left corner)."""


@dataclass(frozen=True)
class MarkMatch:
    """How a simulated second impact lies against one car's mark."""

    vehicle_id: str
    mark_side: str
    mark_offset_m: float
    struck_sides: tuple[str, ...]
    """The side or sides (two at a corner) of the undeformed outline nearest the impact centre."""
    struck_along_m: float
    """The struck point's coordinate in the mark's convention: x along a side, y across an end."""
    error_m: float
    """Distance from the mark to the struck point along the outline, m."""
    matched: bool
    """The struck point lies within the tolerance of the mark, along the outline (so round a
    corner only as far as the tolerance reaches)."""

    def to_dict(self) -> dict:
        """Plain values for a result file."""
        return {"vehicle": self.vehicle_id, "mark": {"side": self.mark_side, "offset_m": self.mark_offset_m},
                "struck_sides": list(self.struck_sides), "struck_along_m": round(self.struck_along_m, 4),
                "error_m": round(self.error_m, 4), "matched": self.matched}


def _edges(v: Vehicle) -> list[tuple[np.ndarray, np.ndarray]]:
    o = v.outline()
    return [(o[i], o[(i + 1) % 4]) for i in range(4)]


def outline_position(v: Vehicle, p_body: np.ndarray) -> tuple[float, tuple[str, ...], np.ndarray]:
    """Project a body-frame point onto the undeformed outline.

    Returns the perimeter coordinate of the projection (m, from the front-left corner,
    counter-clockwise), the sides it lies on (two at a corner) and the projected point.
    """
    best, s0, out = None, 0.0, None
    for i, (a, b) in enumerate(_edges(v)):
        d = b - a
        n = float(np.dot(d, d))
        u = min(max(float(np.dot(p_body - a, d)) / n, 0.0), 1.0)
        q = a + u * d
        dist = float(np.hypot(*(p_body - q)))
        if best is None or dist < best[0] - 1e-12:
            best, out = (dist, i, u), (s0 + u * np.sqrt(n), q)
        s0 += float(np.sqrt(n))
    _, i, u = best
    sides = [SIDES[i]]
    if u <= 1e-9:
        sides.append(SIDES[(i - 1) % 4])
    elif u >= 1.0 - 1e-9:
        sides.append(SIDES[(i + 1) % 4])
    return out[0], tuple(sides), out[1]


def perimeter_m(v: Vehicle) -> float:
    """Length of the undeformed outline, m."""
    return 2.0 * (v.length + v.width)


def _along(side: str, q: np.ndarray) -> float:
    return float(q[0] if side in ("left", "right") else q[1])


def match_mark(v: Vehicle, center_world: tuple[float, float], pose: tuple[float, float, float],
               tolerance_m: float) -> MarkMatch:
    """Match a car's mark against an impact centre; ``pose`` is the car's (x, y, heading_rad)
    at the impact. The car must have a mark."""
    m = v.second_impact_mark
    p = to_body(np.array([center_world], dtype=float), *pose)[0]
    s, sides, q = outline_position(v, p)
    s_mark, _, _ = outline_position(v, v.mark_point())
    gap = abs(s - s_mark)
    err = min(gap, perimeter_m(v) - gap)
    along = _along(m.side if m.side in sides else sides[0], q)
    return MarkMatch(v.id, m.side, float(m.offset), sides, along, float(err), bool(err <= tolerance_m))
