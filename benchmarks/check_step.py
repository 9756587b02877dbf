"""How much the results move with the time step, on JARI T1, T3, T4 and T5.

For each case: rest poses and the second-impact centre at the default step and at steps down to
1/5 of it, against the finest. Round test speeds near the staged tests' (not the measured ones),
fixed restitution and lock states; these are numerical checks, not reconstructions.
"""

from __future__ import annotations

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sim.scenario import load_scenario  # noqa: E402
from sim.world import WHEEL_PRESETS, Motion, SimConfig, World, initial_velocity  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
CASES = [  # scenario, speeds km/h, restitution (e_n, e_t), lock states
    ("jari_t1", {"A": 40, "B": 40}, (0.1, 0.0), ("locked", "locked")),
    ("jari_t3", {"A": 50, "B": 16}, (0.1, 0.0), ("locked", "locked")),
    ("jari_t4", {"A": 50, "B": 50}, (0.1, -0.5), ("locked", "locked")),
    ("jari_t4", {"A": 50, "B": 50}, (0.1, 0.0), ("rear", "rear")),
    ("jari_t5", {"A": 45, "B": 45}, (0.1, -0.5), ("front", "front")),
]


def main() -> None:
    dt0 = SimConfig().dt_s
    for name, speeds, e, wheels in CASES:
        scn = load_scenario(os.path.join(HERE, "..", "scenarios", f"{name}.toml"))
        vel = tuple(initial_velocity(v, Motion(speeds[v.id])) for v in scn.vehicles)
        locks = tuple(WHEEL_PRESETS[w] for w in wheels)
        runs = [(dt, World(scn, SimConfig(dt_s=dt)).run(vel, locks, e, e)) for dt in (dt0, dt0 / 2, dt0 / 5)]
        ref = runs[-1][1]
        for dt, tr in runs[:-1]:
            dpos = max(math.dist((tr.rest_pose(c).x, tr.rest_pose(c).y), (ref.rest_pose(c).x, ref.rest_pose(c).y))
                       for c in range(2))
            dh = max(abs(tr.rest_pose(c).heading_deg - ref.rest_pose(c).heading_deg) for c in range(2))
            k, kr = tr.impact(2), ref.impact(2)
            dk = "no second impact" if k is None or kr is None else f"second impact {math.dist(k.center, kr.center) * 100:.2f} cm"
            print(f"{name} {speeds} e={e} wheels={wheels}: dt {dt * 1000:g} ms vs {dt0 / 5 * 1000:g} ms: "
                  f"rest {dpos * 100:.2f} cm, {dh:.3f} deg, {dk}")


if __name__ == "__main__":
    main()
