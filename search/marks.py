"""Second-impact marks matched on the car bodies.

A mark says where on a body the second impact struck: a side (left, right, front, rear) and a
distance along it, the position of the mark's centre. A simulated second impact matches it when
the centre of the dent it leaves on that car (:mod:`sim.dent`; where no dent is rebuilt, the
point where the bodies first touched, taken into the car's body frame and projected onto the
undeformed outline) lies within the mark tolerance of the mark, measured along the outline (a
mark at a corner is matched by a strike just round it). Distances are measured along the
outline, so a strike on the other side of the car is as far from the mark as the way round the
body, never the short way through it or across the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from sim.outline import perimeter_distance, project_on_outline
from sim.trajectory import Dent
from sim.vehicle import Mark, Vehicle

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
    dent_length_m: float | None = None
    """Length of the dent whose centre is the struck point; ``None``: no dent was rebuilt and the
    struck point is where the bodies first touched."""

    def to_dict(self) -> dict:
        """Plain values for a result file."""
        return {"vehicle": self.vehicle_id, "mark": {"side": self.mark_side, "offset_m": self.mark_offset_m},
                "struck_sides": list(self.struck_sides), "struck_along_m": round(self.struck_along_m, 4),
                "error_m": round(self.error_m, 4), "matched": self.matched,
                "struck_at": "first touch" if self.dent_length_m is None else "dent centre",
                "dent_length_m": None if self.dent_length_m is None else round(self.dent_length_m, 4)}


def _project(f: float, r: float, h: float, px: float, py: float):
    s, i, u, qx, qy = project_on_outline(f, r, h, px, py)
    sides = [SIDES[i]]
    if u <= 1e-9:
        sides.append(SIDES[(i - 1) % 4])
    elif u >= 1.0 - 1e-9:
        sides.append(SIDES[(i + 1) % 4])
    return s, tuple(sides), (qx, qy)


def outline_position(v: Vehicle, p_body) -> tuple[float, tuple[str, ...], tuple[float, float]]:
    """Project a body-frame point onto the undeformed outline.

    Returns the perimeter coordinate of the projection (m, from the front-left corner,
    counter-clockwise), the sides it lies on (two at a corner) and the projected point.
    """
    return _project(v.front_x, v.rear_x, v.width / 2.0, float(p_body[0]), float(p_body[1]))


@lru_cache(maxsize=64)
def _mark_coordinate(f: float, r: float, h: float, mx: float, my: float) -> float:
    # the mark's own perimeter coordinate: the same in every evaluation of a search
    return _project(f, r, h, mx, my)[0]


def perimeter_m(v: Vehicle) -> float:
    """Length of the undeformed outline, m."""
    return 2.0 * (v.length + v.width)


def _along(side: str, q) -> float:
    return float(q[0] if side in ("left", "right") else q[1])


def mark_error_m(v: Vehicle, s: float) -> float:
    """Distance along the undeformed outline from car ``v``'s mark to perimeter coordinate ``s``
    (see :func:`outline_position`), m. The car must have a mark."""
    mx, my = v.mark_point()
    return float(perimeter_distance(s, _mark_coordinate(v.front_x, v.rear_x, v.width / 2.0, float(mx), float(my)),
                                    perimeter_m(v)))


def struck_point_body(center_world: tuple[float, float], pose: tuple[float, float, float],
                      dent: Dent | None = None) -> tuple[float, float]:
    """Where a second impact struck a car, in its body frame: the centre of its ``dent`` where
    there is one (:mod:`sim.dent`), else the point where the bodies first touched,
    ``center_world``, with ``pose`` the car's (x, y, heading_rad) then."""
    if dent is not None:
        return dent.centre_body
    x, y, th = pose
    c, sn = math.cos(th), math.sin(th)
    ex, ey = center_world[0] - x, center_world[1] - y
    return c * ex + sn * ey, -sn * ex + c * ey


def mark_at(v: Vehicle, p_body) -> Mark:
    """The mark a strike at body point ``p_body`` leaves on car ``v``: the outline's edge nearest
    it, and the point's coordinate in the mark's convention (x along a side, y across an end)."""
    side = outline_position(v, p_body)[1][0]
    return Mark(side, _along(side, p_body))


def match_mark(v: Vehicle, center_world: tuple[float, float], pose: tuple[float, float, float],
               tolerance_m: float, dent: Dent | None = None) -> MarkMatch:
    """Match a car's mark against a second impact (where it struck: :func:`struck_point_body`).
    The car must have a mark."""
    m = v.second_impact_mark
    s, sides, q = outline_position(v, struck_point_body(center_world, pose, dent))
    err = mark_error_m(v, s)
    along = _along(m.side if m.side in sides else sides[0], q)
    return MarkMatch(v.id, m.side, float(m.offset), sides, along, float(err), bool(err <= tolerance_m),
                     None if dent is None else dent.length_m)
