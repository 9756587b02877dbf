"""Run-out inversion: the velocity a car needs just after an impact to come to rest at its
measured rest pose, found with the same tyre model the forward simulation uses."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from sim.scenario import Scenario
from sim.units import G, heading_error_deg
from sim.vehicle import Pose
from sim.world import World

DECEL_SHARE_LOCKED = 1.0
"""Share of mu*g a locked wheel brakes with; a rolling one brakes only while it slides sideways."""
DECEL_SHARE_ROLLING = 0.35


@dataclass(frozen=True)
class Inversion:
    """Post-impact velocity ``(vx, vy, yaw_rate)`` of one car and how well it reaches rest."""

    velocity: tuple[float, float, float]
    cost: float
    """Squared rest errors in tolerance units (1 per coordinate at the tolerance)."""
    runs: tuple = ()
    """The scipy results of the fits."""

    @property
    def fits(self) -> bool:
        """True when the run-out reaches the rest pose within about the tolerance."""
        return self.cost <= 1.0


def pose_cost(scn: Scenario, state: np.ndarray, target: Pose) -> float:
    """Squared errors of a state's pose against ``target`` in tolerance units."""
    tol = scn.tolerance
    ex = (state[0] - target.x) / tol.x
    ey = (state[1] - target.y) / tol.y
    eh = heading_error_deg(math.degrees(state[2]), target.heading_deg, tol.heading_unwrapped) / tol.heading_deg
    return float(ex * ex + ey * ey + eh * eh)


def guesses(scn: Scenario, c: int, pose, wheels: tuple[bool, ...]) -> list[np.ndarray]:
    """Start points: the speed a uniform deceleration needs for the distance to rest, towards the
    rest position, turning the short way and the long way round."""
    v = scn.vehicles[c]
    d = np.array([v.rest.x - pose[0], v.rest.y - pose[1]])
    dist = float(np.linalg.norm(d))
    share = sum(float(w) * DECEL_SHARE_LOCKED + (1.0 - float(w)) * DECEL_SHARE_ROLLING for w in wheels) / 4.0
    a = share * scn.road.friction * G
    sp = math.sqrt(2 * a * dist)
    t_stop = max(sp / a, 0.3)
    dth = math.remainder(math.radians(v.rest.heading_deg) - pose[2], 2 * math.pi)
    u = d / dist if dist > 1e-9 else np.zeros(2)
    return [np.array([sp * u[0], sp * u[1], 2 * turn / t_stop]) for turn in (dth, dth - math.copysign(2 * math.pi, dth))]


def invert_alone(world: World, c: int, wheels, budget: int = 300, counter: list | None = None) -> Inversion:
    """Car ``c``'s post-first-impact velocity that runs it out, alone (the other car is not
    there), from its impact pose to its rest pose with lock states ``wheels[c]``."""
    scn = world.scenario
    poses = np.array([[v.impact.x, v.impact.y, v.impact.heading_rad] for v in scn.vehicles])
    target = scn.vehicles[c].rest
    vel = np.zeros((2, 3))

    def f(x):
        vel[c] = x
        if counter is not None:
            counter[0] += 1
        tr = world.run_out(poses, vel, wheels, record=False)
        return pose_cost(scn, tr.states[-1, c], target)

    best, runs = None, []
    for i, start in enumerate(guesses(scn, c, poses[c], wheels[c])):
        if i > 0 and best.fun <= 1.0:
            break  # headings compare modulo 360: a further turn only if the short one cannot fit
        simplex = [start] + [start + np.eye(3)[k] * (0.5, 0.5, 0.3)[k] for k in range(3)]
        r = minimize(f, start, method="Nelder-Mead",
                     options={"maxfev": budget, "xatol": 1e-4, "fatol": 1e-6, "initial_simplex": np.array(simplex)})
        runs.append(r)
        if best is None or r.fun < best.fun:
            best = r
    return Inversion(tuple(float(x) for x in best.x), float(best.fun), tuple(runs))
