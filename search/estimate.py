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


def momentum_start(scn: Scenario, wheels: tuple[tuple[bool, ...], tuple[bool, ...]]) -> dict[str, float]:
    """Pre-impact speeds (km/h) from conservation of momentum through the impact.

    Each car's post-impact speed follows from its run-out distance, v = sqrt(2 a d); the sum of
    the post-impact momenta equals the pre-impact one, which is split along the two headings.
    Where the headings are (nearly) parallel the split is the least-squares one.
    """
    mu = scn.road.friction
    p = np.zeros(2)
    cols = []
    for v, w in zip(scn.vehicles, wheels):
        if v.rest is None:
            raise ValueError(f"{scn.source}: vehicle {v.id}: a rest pose is needed for reconstruction")
        d = np.array([v.rest.x - v.impact.x, v.rest.y - v.impact.y])
        dist = float(np.linalg.norm(d))
        a = _DECEL_SHARE.get(tuple(w), 0.7) * mu * G
        post = math.sqrt(2 * a * dist)
        if dist > 1e-9:
            p += v.mass * post * d / dist
        cols.append(v.mass * np.array([math.cos(v.impact.heading_rad), math.sin(v.impact.heading_rad)]))
    m = np.column_stack(cols)
    speeds, *_ = np.linalg.lstsq(m, p, rcond=None)  # minimum-norm split for parallel headings
    out = {}
    for v, s in zip(scn.vehicles, speeds):
        out[v.id] = float(np.clip(ms_to_kmh(s), 5.0, 150.0))
    return out
