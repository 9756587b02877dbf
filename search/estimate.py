"""A starting point for the search from the evidence alone: momentum and run-out distances."""

from __future__ import annotations

import math

import numpy as np

from sim.scenario import Scenario
from sim.units import G, ms_to_kmh

# share of mu*g a car's run-out averages with these lock states (a sliding, spinning car brakes
# on every wheel; rolling wheels brake only while they slide sideways)
_DECEL_SHARE = {(True,) * 4: 1.0, (True, True, False, False): 0.75, (False, False, True, True): 0.65,
                (False,) * 4: 0.45}


PARALLEL_SIN = math.sin(math.radians(10.0))
"""Headings closer than this to parallel (or opposite) leave momentum only one equation."""


def momentum_start(scn: Scenario, wheels: tuple[tuple[bool, ...], tuple[bool, ...]],
                   normal: tuple[float, float] | None = None) -> dict[str, float]:
    """Pre-impact speeds (km/h) from conservation of momentum through the impact.

    Each car's post-impact speed follows from its run-out distance, v = sqrt(2 a d); the sum of
    the post-impact momenta equals the pre-impact one, which is split along the two headings.
    Where the headings are (nearly) parallel, momentum gives one equation only; the second is
    then the restitution along the impact ``normal`` (A to B): the contact points part at e
    times the speed at which they closed (e at the midpoint of its range, 0.1 where it is 0).
    """
    mu = scn.road.friction
    p = np.zeros(2)
    cols, post = [], []
    for v, w in zip(scn.vehicles, wheels):
        if v.rest is None:
            raise ValueError(f"{scn.source}: vehicle {v.id}: a rest pose is needed for reconstruction")
        d = np.array([v.rest.x - v.impact.x, v.rest.y - v.impact.y])
        dist = float(np.linalg.norm(d))
        a = _DECEL_SHARE.get(tuple(w), 0.7) * mu * G
        vel = math.sqrt(2 * a * dist) * d / dist if dist > 1e-9 else np.zeros(2)
        post.append(vel)
        p += v.mass * vel
        cols.append(np.array([math.cos(v.impact.heading_rad), math.sin(v.impact.heading_rad)]))
    m = np.column_stack([v.mass * c for v, c in zip(scn.vehicles, cols)])
    sin_ab = abs(cols[0][0] * cols[1][1] - cols[0][1] * cols[1][0])
    if sin_ab < PARALLEL_SIN and normal is not None:
        n = np.asarray(normal, float)
        e = scn.restitution("first")[0] or 0.1
        parting = float((post[1] - post[0]) @ n)
        # momentum along the first heading, and closing = parting / e along the normal
        lhs = np.array([[m[:, 0] @ cols[0], m[:, 1] @ cols[0]], [-(cols[0] @ n), cols[1] @ n]])
        rhs = np.array([p @ cols[0], -max(parting, 0.0) / e])
        try:
            speeds = np.linalg.solve(lhs, rhs)
        except np.linalg.LinAlgError:
            speeds, *_ = np.linalg.lstsq(m, p, rcond=None)
    else:
        speeds, *_ = np.linalg.lstsq(m, p, rcond=None)  # minimum-norm split for parallel headings
    out = {}
    for v, s in zip(scn.vehicles, speeds):
        out[v.id] = float(np.clip(ms_to_kmh(s), 5.0, 150.0))
    return out
