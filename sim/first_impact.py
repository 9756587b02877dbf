"""The first impact's geometry, fixed by the impact poses: its centre and plane, the overlap of
the two bodies, and each car's outline with that overlap taken out as permanent crush.

Runs once per scenario (cached per process), never inside the simulation step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry as geo
from .scenario import Scenario
from .vehicle import Vehicle

CRUSH_MODES = ("split", "full")
MAX_OVERLAP_SHARE = 0.5
"""Largest overlap of the impact poses, as a share of the smaller car's area."""
USUAL_OVERLAP_M2 = 1.5
"""Overlaps beyond this are possible (deep crush) but unusual, and warned of."""
POINT_ON_BODIES_M = 0.05
"""How far a given impact centre may lie outside the overlap of the two bodies."""


class SimulationError(ValueError):
    """The scenario cannot be simulated as given (e.g. the impact poses do not touch)."""


@dataclass(frozen=True)
class FirstImpact:
    """Geometry of the first impact, fixed by the impact poses."""

    center: tuple[float, float]
    normal: tuple[float, float]
    plane_angle_deg: float
    overlap_area_m2: float
    struck: str | None
    """Id of the car whose side or end was entered (None when the plane was given)."""
    center_source: str
    plane_source: str
    crush_lost_m2: tuple[float, float] = (0.0, 0.0)
    """Area each car lost to the crush, m^2 (they add up to the overlap with the split crush)."""
    plane_extent_m: tuple[float, float] = (0.0, 0.0)
    """How far the overlap reaches along the impact plane on either side of the centre, m
    (negative, positive): where else along the plane the impulse could act."""
    normal_extent_m: tuple[float, float] = (0.0, 0.0)
    """How far the overlap reaches across the plane (along the normal) on either side of the
    centre, m (negative, positive)."""

    warnings: tuple[str, ...] = ()
    """One line per unusual feature of the impact poses (a deep overlap)."""
    overlap: tuple[tuple[float, float], ...] = ()
    """The overlap polygon of the two bodies at the impact poses (ground frame, counter-clockwise)."""

    def centre_at(self, offset_m: float, across_m: float = 0.0) -> tuple[float, float]:
        """The point ``offset_m`` along the impact plane and ``across_m`` along its normal from
        the centre."""
        nx, ny = self.normal
        return (self.center[0] + offset_m * ny + across_m * nx, self.center[1] - offset_m * nx + across_m * ny)

    def normal_turned(self, turn_deg: float) -> tuple[float, float]:
        """The impact plane's normal turned by ``turn_deg`` counter-clockwise."""
        c, s = math.cos(math.radians(turn_deg)), math.sin(math.radians(turn_deg))
        nx, ny = self.normal
        return (c * nx - s * ny, s * nx + c * ny)

    def in_overlap(self, point: tuple[float, float]) -> bool:
        """Whether ``point`` lies inside the two bodies' overlap at the impact poses (within
        ``POINT_ON_BODIES_M``; always true for poses that only touch)."""
        if len(self.overlap) < 3:
            return True
        return geo.distance_to_polygon(np.asarray(point, float), np.asarray(self.overlap)) <= POINT_ON_BODIES_M


_GEOMETRY_CACHE: dict = {}
GEOMETRY_CACHE_SIZE = 64
"""First-impact geometries kept per process: an uncertainty study builds a world per sample, and
when the impact poses do not vary the geometry is the same every time."""


def first_impact_geometry(scn: Scenario, crush: str = "split") -> tuple[FirstImpact, list[list[np.ndarray]]]:
    """Impact centre and plane, and each car's outline with the crush taken out (body frame).

    The overlap of the impact poses is the crush. ``"split"`` shares it between the cars along a
    line parallel to the impact plane, in inverse proportion to their ``crush_stiffness``, so
    that the crushed bodies meet on that line; ``"full"`` cuts all of it out of both.
    """
    # everything the geometry depends on (masses, friction and rest poses do not enter)
    key = (scn.source, scn.impact.point, scn.impact.plane_angle_deg, crush,
           tuple((v.id, v.length, v.width, v.front_overhang, v.cg_to_front_axle, v.impact, v.crush_stiffness)
                 for v in scn.vehicles))
    if key not in _GEOMETRY_CACHE:
        if len(_GEOMETRY_CACHE) >= GEOMETRY_CACHE_SIZE:
            _GEOMETRY_CACHE.pop(next(iter(_GEOMETRY_CACHE)))
        _GEOMETRY_CACHE[key] = _first_impact_geometry(scn, crush)
    fi, pieces = _GEOMETRY_CACHE[key]
    return fi, [[p.copy() for p in parts] for parts in pieces]


def _first_impact_geometry(scn: Scenario, crush: str) -> tuple[FirstImpact, list[list[np.ndarray]]]:
    if crush not in CRUSH_MODES:
        raise SimulationError(f"crush {crush!r}: use {' or '.join(CRUSH_MODES)}")
    va, vb = scn.vehicles
    warnings: list[str] = []
    wa = geo.to_world(va.outline(), va.impact.x, va.impact.y, va.impact.heading_rad)
    wb = geo.to_world(vb.outline(), vb.impact.x, vb.impact.y, vb.impact.heading_rad)
    ov = geo.intersect_convex(wa, wb)
    if geo.area(ov) < 0.0:  # oriented once here, so that point tests need not check it
        ov = ov[::-1]
    ov_area = geo.area(ov) if len(ov) >= 3 else 0.0
    spec = scn.impact
    touching = ov_area < 1e-4
    if touching and (spec.point is None or spec.plane_angle_deg is None):
        raise SimulationError(f"{scn.source}: vehicle impact poses do not touch (overlap {ov_area:.4f} m^2); "
                              "move the impact poses together, or give impact.point and impact.plane_angle "
                              "for poses at first contact")
    smaller = min(va.length * va.width, vb.length * vb.width)
    if ov_area > MAX_OVERLAP_SHARE * smaller:
        raise SimulationError(f"{scn.source}: vehicle impact poses overlap by {ov_area:.2f} m^2, "
                              f"{100 * ov_area / smaller:.0f} % of the smaller car (at most {100 * MAX_OVERLAP_SHARE:.0f} %): "
                              "the impact poses are where the cars first met, not where they ended up")
    if spec.point is not None:
        center, c_src = np.array(spec.point, float), "scenario"
        # poses at first contact (as other impulse tools record them) have no overlap: the
        # point must then lie on both bodies
        off = max(geo.distance_to_polygon(center, wa), geo.distance_to_polygon(center, wb)) if touching else \
            geo.distance_to_polygon(center, ov)
        if off > POINT_ON_BODIES_M:
            where = "one of the bodies" if touching else "where the bodies overlap"
            raise SimulationError(f"{scn.source}: impact.point: ({center[0]:g}, {center[1]:g}) lies "
                                  f"{off:.2f} m from {where}; the impact centre must lie on both bodies")
    else:
        center, c_src = geo.centroid(ov), "overlap centroid"
    struck = None
    if spec.plane_angle_deg is not None:
        ang = math.radians(spec.plane_angle_deg)
        n = np.array([-math.sin(ang), math.cos(ang)])
        if n @ (np.array([vb.impact.x - va.impact.x, vb.impact.y - va.impact.y])) < 0:
            n = -n
        p_src = "scenario"
    else:
        struck, n = _entered_edge(va, wa, vb, wb)
        p_src = f"edge of {struck} entered by the other car"
    plane = math.degrees(math.atan2(n[0], -n[1]))
    share_a = vb.crush_stiffness / (va.crush_stiffness + vb.crush_stiffness)
    parts_a, parts_b = geo.crushed_outlines(wa, wb, center, n, crush, share_a)
    lost = tuple(float(geo.area(w) - sum(geo.area(p) for p in parts)) for w, parts in ((wa, parts_a), (wb, parts_b)))
    pieces = [[geo.to_body(p, v.impact.x, v.impact.y, v.impact.heading_rad) for p in parts]
              for v, parts in ((va, parts_a), (vb, parts_b))]
    tangent = np.array([n[1], -n[0]])
    along = (ov - center) @ tangent if len(ov) >= 3 else np.zeros(1)
    across = (ov - center) @ n if len(ov) >= 3 else np.zeros(1)
    if touching:
        warnings.append(f"{scn.source}: the impact poses touch without overlapping (first contact): "
                        "no crush is taken out of the bodies")
    if ov_area > USUAL_OVERLAP_M2:
        warnings.append(f"{scn.source}: the impact poses overlap by {ov_area:.2f} m^2, more than the usual "
                        f"{USUAL_OVERLAP_M2:g} m^2 of crush")
    fi = FirstImpact((float(center[0]), float(center[1])), (float(n[0]), float(n[1])), plane,
                     ov_area, struck, c_src, p_src, lost, (float(min(along.min(), 0.0)), float(max(along.max(), 0.0))),
                     (float(min(across.min(), 0.0)), float(max(across.max(), 0.0))),
                     tuple(warnings), tuple((float(x), float(y)) for x, y in ov))
    return fi, pieces


def _entered_edge(va: Vehicle, wa: np.ndarray, vb: Vehicle, wb: np.ndarray):
    # outline edges: 0 left side, 1 rear, 2 right side, 3 front. The struck car is the one whose
    # side is entered by the other's end; end-to-end or side-to-side, the longer contact wins.
    best = []
    for poly, other in ((wa, wb), (wb, wa)):
        lens = [geo.edge_inside_length(poly, i, other) for i in range(4)]
        i = int(np.argmax(lens))
        best.append((i, lens[i]))
    side = [i % 2 == 0 for i, _ in best]
    if side[0] != side[1]:
        k = 0 if side[0] else 1
    else:
        k = 0 if best[0][1] > best[1][1] else 1
    poly, i = (wa, wb)[k], best[k][0]
    e = poly[(i + 1) % 4] - poly[i]
    outward = np.array([e[1], -e[0]]) / np.linalg.norm(e)  # CCW polygon: right of the edge
    n = outward if k == 0 else -outward
    return (va.id, vb.id)[k], n
