"""Randomly perturbed JARI scenarios, speeds, lock states and restitution through the forward
simulation and a short reconstruction; every failure is classified and one reproducible case
per class is printed.

A failure is an exception other than a clean refusal (ScenarioError / SimulationError), a NaN
or infinite number anywhere in a trajectory, a car not at rest at the time limit on a road with
friction of at least 0.3 when all its wheels are locked, or an impulse that creates energy with
e_t = e_n. Usage: ``python benchmarks/fuzz.py [--cases N] [--seed S] [--reconstruct-every K]``;
last line ``fuzz_cases=<N> failures=<K>``. Case i of seed S is reproduced by
``--seed S --only i``.
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import math
import os
import random
import sys
import traceback

import numpy as np
from tqdm import tqdm

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from search.forward import SearchOptions, reconstruct_forward  # noqa: E402
from sim.scenario import Restitution, ScenarioError, load_scenario  # noqa: E402
from sim.vehicle import Pose  # noqa: E402
from sim.world import Motion, SimulationError, World, initial_velocity  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def perturb(scn, rng: random.Random):
    """A plausible neighbour of a scenario: friction, masses, inertia, poses and restitution moved."""
    vs = []
    for v in scn.vehicles:
        imp = Pose(v.impact.x + rng.uniform(-0.05, 0.05), v.impact.y + rng.uniform(-0.05, 0.05),
                   v.impact.heading_deg + rng.uniform(-2.0, 2.0))
        rest = Pose(v.rest.x + rng.uniform(-1, 1), v.rest.y + rng.uniform(-1, 1), v.rest.heading_deg + rng.uniform(-20, 20))
        vs.append(dataclasses.replace(v, mass=v.mass * rng.uniform(0.8, 1.2),
                                      yaw_radius_of_gyration=v.yaw_radius_of_gyration * rng.uniform(0.85, 1.1),
                                      cg_height=rng.choice([None, rng.uniform(0.4, 0.7)]), impact=imp, rest=rest,
                                      wheels_locked=tuple(rng.random() < 0.5 for _ in range(4))))
    e_n, e_t = rng.uniform(0.0, 0.3), rng.uniform(-1.0, 0.0)
    spec = dataclasses.replace(scn.impact, restitution_normal=Restitution(e_n, e_n),
                               restitution_tangential=Restitution(e_t, e_t))
    road = dataclasses.replace(scn.road, friction=rng.uniform(0.3, 1.1))
    return dataclasses.replace(scn, vehicles=tuple(vs), impact=spec, second_impact=spec, road=road)


def one_case(base, i: int, seed: int, reconstruct: bool) -> str | None:
    """The failure class of case ``i``, or ``None``."""
    rng = random.Random(f"{seed}:{i}")
    scn = perturb(rng.choice(base), rng)
    try:
        world = World(scn)
    except (ScenarioError, SimulationError):
        return "refused"  # a clean refusal, counted apart
    speeds = [rng.uniform(5.0, 90.0) for _ in range(2)]
    motions = [Motion(s, v.impact.heading_deg + rng.uniform(-10, 10), rng.uniform(-1, 1))
               for s, v in zip(speeds, scn.vehicles)]
    vel = tuple(initial_velocity(v, m) for v, m in zip(scn.vehicles, motions))
    wheels = tuple(v.wheels_locked for v in scn.vehicles)
    tr = world.run(vel, wheels)
    if not (np.all(np.isfinite(tr.states)) and np.all(np.isfinite(tr.wheel_forces))):
        return "non-finite trajectory"
    for c, w in enumerate(wheels):
        if all(w) and not tr.at_rest[c]:
            return "locked car not at rest"
    if scn.impact.restitution_normal.value == scn.impact.restitution_tangential.value and \
            any(e.energy_gain for e in tr.impacts):
        return "energy created with e_t = e_n"
    if reconstruct:
        r = reconstruct_forward(scn, SearchOptions(max_evaluations=30, screen_evaluations=10))
        if not all(math.isfinite(s) for s in r.speeds_kmh.values()):
            return "non-finite reconstruction"
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--cases", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--reconstruct-every", type=int, default=50, help="a short reconstruction every K cases")
    ap.add_argument("--only", type=int, help="run case I alone and show its traceback")
    args = ap.parse_args()
    base = [load_scenario(p) for p in sorted(glob.glob(os.path.join(HERE, "..", "scenarios", "jari_t*.toml")))]
    cases = [args.only] if args.only is not None else range(args.cases)
    failures: dict[str, list[int]] = {}
    for i in tqdm(cases, unit="case", file=sys.stderr, disable=None):
        try:
            kind = one_case(base, i, args.seed, i % args.reconstruct_every == 0)
        except Exception as e:  # anything but a clean refusal is a failure to report
            kind = f"{type(e).__name__}: {str(e).splitlines()[0][:80] if str(e) else ''}"
            if args.only is not None:
                traceback.print_exc()
        if kind:
            failures.setdefault(kind, []).append(i)
    refused = len(failures.pop("refused", []))
    print(f"{refused} of {len(cases)} perturbed scenarios refused cleanly at load (not failures)")
    for kind, idx in sorted(failures.items(), key=lambda kv: -len(kv[1])):
        print(f"{len(idx):6d}  {kind}  (reproduce: python benchmarks/fuzz.py --seed {args.seed} --only {idx[0]})")
    print(f"fuzz_cases={len(cases)} failures={sum(len(v) for v in failures.values())}")


if __name__ == "__main__":
    main()
