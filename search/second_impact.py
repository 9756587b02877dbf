"""Where the second impact happened, estimated from run-outs that ignore it (the paper's eqs 1-2).

With the bodies passing through each other, follow both cars' marks. At each sample take the
distance d between the marks and the angle beta between the cars' long axes folded into
[0, pi/2]; the estimate is the sample minimising d + beta (metres plus radians), and the centre
is the midpoint of the two marks there. The search starts once the first impact's zone has
cleared, or the minimum would sit at t = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim import geometry as geo
from sim.scenario import Scenario
from sim.trajectory import Trajectory

from .evidence import mark_points, marks_world


@dataclass(frozen=True)
class SecondImpactEstimate:
    """The sample where the marks come closest, in the d + beta sense."""

    index: int
    time_s: float
    center: tuple[float, float]
    mark_distance_m: float
    axis_angle_rad: float
    states: np.ndarray
    """Both cars' states at that sample, shape (2, 6)."""


def axis_angle(theta_a: float, theta_b: float) -> float:
    """Angle between two cars' long axes folded into [0, pi/2] (parallel either way = 0)."""
    d = abs(math.remainder(theta_a - theta_b, 2.0 * math.pi))
    return math.pi - d if d > math.pi / 2 else d


def zone_cleared_index(scn: Scenario, traj: Trajectory, fraction: float = 0.5) -> int:
    """First sample where the original outlines overlap by less than ``fraction`` of the start."""
    outl = [v.outline() for v in scn.vehicles]

    def overlap(i):
        s = traj.states[i]
        a = geo.to_world(outl[0], s[0, 0], s[0, 1], s[0, 2])
        b = geo.to_world(outl[1], s[1, 0], s[1, 1], s[1, 2])
        p = geo.intersect_convex(a, b)
        return geo.area(p) if len(p) >= 3 else 0.0

    a0 = overlap(0)
    for i in range(1, len(traj.t)):
        if overlap(i) <= fraction * a0:
            return i
    return len(traj.t) - 1


def estimate_second_impact(scn: Scenario, traj: Trajectory) -> SecondImpactEstimate | None:
    """Eqs 1-2 on a pass-through trajectory; ``None`` when a car has no mark."""
    marks = mark_points(scn)
    if marks is None or len(traj.t) < 2:
        return None
    start = zone_cleared_index(scn, traj)
    wa, wb = marks_world(marks, traj.states)
    d = np.hypot(*(wa - wb).T)
    beta = np.array([axis_angle(s[0, 2], s[1, 2]) for s in traj.states])
    score = d + beta
    j = start + int(np.argmin(score[start:]))
    c = 0.5 * (wa[j] + wb[j])
    return SecondImpactEstimate(j, float(traj.t[j]), (float(c[0]), float(c[1])), float(d[j]), float(beta[j]),
                                traj.states[j].copy())
