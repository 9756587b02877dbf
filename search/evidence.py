"""How well a simulated trajectory fits the evidence: rest poses and second-impact marks."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.compare import rest_errors
from sim.geometry import point_to_world, to_world_many
from sim.scenario import Scenario
from sim.trajectory import Trajectory

from .marks import MarkMatch, match_mark, perimeter_m

MISSING_SECOND_IMPACT = 4.0
"""Penalty, in squared tolerance units, when the scenario says there was a second impact and
the simulation has none (scenarios without marks)."""
NO_COLLISION = 1e6
"""Objective of a motion in which the cars do not strike each other at the first impact: worse
than any motion in which they do, however well its rest poses fit."""


@dataclass(frozen=True)
class Fit:
    """The misfit of one simulation, in tolerance units (1.0 = exactly at the tolerance)."""

    objective: float
    residuals: tuple[float, ...]
    """Rest errors / tolerance: x, y, heading of the first car, then of the second."""
    mark_distance_m: float | None
    """Mean ground distance of the two marks from the second-impact centre (closest approach of
    the marks when there was no second impact); ``None`` unless both cars have a mark."""
    second_impact: bool
    collision: bool = True
    """False when the contact points were not closing at the first impact: the cars never struck
    each other, so the motion is no reconstruction whatever its rest poses."""
    marks: tuple[MarkMatch, ...] = ()
    """Each marked car's mark against the simulated second impact (empty without one)."""
    mark_residuals: tuple[float, ...] = ()
    """Each marked car's along-the-body error / mark tolerance; with marks but no simulated
    second impact, the largest possible error (half the outline) for each."""
    prior_penalty: float = 0.0
    """The share of ``objective`` that the priors of the collision's unknowns add (a search
    that fits them: the squared distance of each from its prior mean, in sds)."""
    miss_penalty: float = 0.0
    """The share of ``objective`` that marks missed beyond their tolerance add in a search that
    enforces them (:mod:`search.marks_first`)."""

    @property
    def marks_matched(self) -> bool | None:
        """True when the second impact strikes every mark, False when it misses one or there is
        none where marks show one, ``None`` for a scenario without marks."""
        if not self.mark_residuals:
            return None
        return bool(self.marks) and all(m.matched for m in self.marks)

    @property
    def rest_inside(self) -> bool:
        """Every rest coordinate inside its tolerance."""
        return all(abs(r) <= 1.0 for r in self.residuals)

    @property
    def inside(self) -> bool:
        """A fit: a collision, every rest coordinate inside its tolerance and, where there are
        marks, a second impact that strikes them."""
        return self.collision and self.rest_inside and self.marks_matched is not False


def mark_points(scn: Scenario) -> list[np.ndarray] | None:
    """Body-frame mark points of both cars, or ``None`` unless both cars have one."""
    pts = [v.mark_point() for v in scn.vehicles]
    return None if any(p is None for p in pts) else pts


def marks_world(marks: list[np.ndarray], states: np.ndarray) -> list[np.ndarray]:
    """Ground-frame positions of each car's mark for an array of states (n, 2, 6)."""
    return [to_world_many(marks[c], states[:, c])[:, 0] for c in range(2)]


def match_marks(scn: Scenario, traj: Trajectory) -> tuple[MarkMatch, ...]:
    """Every marked car's mark against the trajectory's second impact (empty without one)."""
    k = traj.impact(2)
    if k is None:
        return ()
    st = traj.state_at(k.time_s)
    dents = k.dents or {}
    return tuple(match_mark(v, k.center, tuple(st[c, :3]), scn.tolerance.mark_m, dents.get(v.id))
                 for c, v in enumerate(scn.vehicles) if v.second_impact_mark is not None)


def evaluate(scn: Scenario, traj: Trajectory) -> Fit:
    """Score a trajectory against the rest poses and, where there are marks, the second impact.

    The marks are matched on the bodies: each marked car's error is the distance along its
    outline from the mark to where the simulated second impact struck it, in units of the
    scenario's mark tolerance. A motion without a second impact where marks show one costs
    the largest possible error on every mark, plus the closest approach of the two marks (so
    that the search is led towards one): no strike is never cheaper than a strike in the
    wrong place.
    """
    tol = scn.tolerance
    collision = traj.impact(1) is not None and not traj.first_closing_speed_ms <= 0.0
    res = []
    for e in rest_errors(traj, scn).values():
        if e is None:
            raise ValueError("every vehicle needs a rest pose to be scored")
        res += [e.x / tol.x, e.y / tol.y, e.heading_deg / tol.heading_deg]
    j = float(sum(r * r for r in res))
    k = traj.impact(2)
    marked = [v for v in scn.vehicles if v.second_impact_mark is not None]
    matches = match_marks(scn, traj)
    if k is not None:
        mres = tuple(m.error_m / tol.mark_m for m in matches)
    else:
        mres = tuple(0.5 * perimeter_m(v) / tol.mark_m for v in marked)
    j += float(sum(r * r for r in mres))
    both = mark_points(scn)
    dist = None
    if both is not None:
        if k is not None:
            st = traj.state_at(k.time_s)
            dist = 0.5 * sum(math.dist(point_to_world(*both[c], *st[c, :3]), k.center) for c in range(2))
        else:
            wa, wb = marks_world(both, traj.states)
            dist = float(np.min(np.hypot(*(wa - wb).T)))
            j += (dist / tol.mark_m) ** 2
    elif scn.second_impact is not None and k is None:
        j += MISSING_SECOND_IMPACT
    gain = sum(e.energy_gained_j for e in traj.impacts)
    if gain > 0:
        j += 10.0 + gain / 1000.0  # an impulse that creates energy is not an answer
    if not all(traj.at_rest):
        j += 10.0
    if not collision:
        # the search must climb back to closing speeds: the further off, the worse
        opening = 0.0 if not math.isfinite(traj.first_closing_speed_ms) else max(0.0, -traj.first_closing_speed_ms)
        j = NO_COLLISION * (1.0 + opening)
    return Fit(j, tuple(res), dist, k is not None, collision, matches, mres)


SIDESLIP_WARN_DEG = 10.0
YAW_WARN_RAD_S = 0.5


def motion_warnings(scn: Scenario, motions: dict, method: str) -> list[str]:
    """Notes for reconstructed pre-impact motions far off the car's heading or spinning.

    A car in a collision normally travels along its heading; a large sideslip or yaw rate before
    the impact is the sign that the fit describes something other than this crash.
    """
    out = []
    for v in scn.vehicles:
        m = motions[v.id]
        travel = m.travel_deg(v)
        off = math.degrees(math.remainder(math.radians(travel - v.impact.heading_deg), 2 * math.pi))
        if abs(off) > SIDESLIP_WARN_DEG or abs(m.yaw_rate_rad_s) > YAW_WARN_RAD_S:
            out.append(f"vehicle {v.id}: {method} pre-impact velocity is {off:+.0f} deg off the heading with yaw rate "
                       f"{m.yaw_rate_rad_s:+.2f} rad/s, a sign that the fit does not describe this crash")
    return out
