"""Forward simulations per second on JARI T1, from the first impact to rest.

Prints the median of several timed batches (this machine is shared and noisy), and checks that
the default step gives rest poses within 2 cm of a 5x finer step. Last line:
``forward_sims_per_s=<number>``.
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sim.scenario import load_scenario  # noqa: E402
from sim.world import WHEEL_PRESETS, Motion, SimConfig, World, initial_velocity  # noqa: E402

SCENARIO = os.path.join(os.path.dirname(__file__), "..", "scenarios", "jari_t1.toml")
SPEEDS_KMH = {"A": 40.0, "B": 40.0}  # round values near the test's, not its measured ones
WHEELS = (WHEEL_PRESETS["locked"], WHEEL_PRESETS["locked"])
BATCHES, PER_BATCH = 7, 300


def main() -> None:
    scn = load_scenario(SCENARIO)
    cfg = SimConfig()
    world = World(scn, cfg)
    vel = tuple(initial_velocity(v, Motion(SPEEDS_KMH[v.id])) for v in scn.vehicles)
    traj = world.run(vel, WHEELS)  # compiles (or loads the cached kernel)
    fine = World(scn, SimConfig(dt_s=cfg.dt_s / 5)).run(vel, WHEELS)
    worst = max(math.hypot(traj.rest_pose(c).x - fine.rest_pose(c).x, traj.rest_pose(c).y - fine.rest_pose(c).y)
                for c in range(2))
    print(f"scenario {scn.name}, speeds {SPEEDS_KMH} km/h, wheels all locked, dt {cfg.dt_s * 1000:g} ms, "
          f"{len(traj.t)} samples, {traj.duration_s:.2f} s to rest, {len(traj.impacts)} impact(s)")
    print(f"step check: rest poses at dt and dt/5 differ by {worst * 100:.2f} cm (limit 2 cm): "
          f"{'ok' if worst < 0.02 else 'FAIL'}")
    rates = {}
    for label, record in (("recorded trajectory", True), ("rest poses only", False)):
        per = []
        for _ in range(BATCHES):
            t0 = time.perf_counter()
            for _ in range(PER_BATCH):
                world.run(vel, WHEELS, record=record)
            per.append(PER_BATCH / (time.perf_counter() - t0))
        rates[label] = statistics.median(per)
        print(f"{label}: median {rates[label]:.0f} sims/s over {BATCHES} batches of {PER_BATCH} "
              f"(min {min(per):.0f}, max {max(per):.0f}), one core")
    # the second engine, pymunk's own Space.step at 1 ms, on the same case (a check, not a search tool)
    pm = World(scn, SimConfig(engine="pymunk", dt_s=0.001))
    pm.run(vel, WHEELS)
    per = []
    for _ in range(BATCHES):
        t0 = time.perf_counter()
        for _ in range(PER_BATCH // 10):
            pm.run(vel, WHEELS)
        per.append((PER_BATCH // 10) / (time.perf_counter() - t0))
    print(f"pymunk engine (dt 1 ms): median {statistics.median(per):.0f} sims/s over {BATCHES} batches of "
          f"{PER_BATCH // 10}, one core")
    print(f"forward_sims_per_s={rates['recorded trajectory']:.0f}")


if __name__ == "__main__":
    main()
