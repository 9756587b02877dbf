"""Which global optimiser does better per simulation: CMA-ES (``cma``), scipy's differential
evolution, or Nelder-Mead alone, on JARI scenarios with every unknown of the forward search
(speeds, restitution, impact poses and directions of travel with their priors).

Each method gets the same budget of simulations from the same start (the momentum estimate),
under the lock states given below (the best ones of ``gap_at_test_speeds.py``; the measured
speeds are not used). Prints per scenario and method the best objective of each seed and their
median; last line: ``global_winner=<method>`` (the lowest median of the per-scenario ranks).
"cma+nm" and "de+nm" spend half the budget on the global stage and the rest on Nelder-Mead
from its best point (the way the search would use them).
Usage: ``python benchmarks/global_stage.py [--budget N] [--seeds K] [--methods cma,de,nm,...]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from search.estimate import momentum_start  # noqa: E402
from search.forward import Problem, SearchOptions, nelder_mead  # noqa: E402
from search.global_stage import global_search  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.world import World  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
CASES = {  # scenario: lock states (LF RF LR RR) of A and B
    "jari_t1": ("0100", "1101"),
    "jari_t3": ("1110", "1111"),
    "jari_t4": ("0100", "0001"),
}


def bits(s):
    return tuple(c == "1" for c in s)


def run(name, method, budget, seed):
    scn = load_scenario(os.path.join(HERE, "..", "scenarios", f"{name}.toml"))
    world = World(scn)
    combo = tuple(bits(b) for b in CASES[name])
    p = Problem(world, combo, SearchOptions(fit_poses=True, fit_sideslip=True))
    x0 = p.x0(momentum_start(scn, combo, world.first.normal))
    t0 = time.perf_counter()
    if method == "nm":
        _, fit = nelder_mead(p, x0, budget)
    elif method.endswith("+nm"):  # half the budget global, half the local polish from its best
        x, _ = global_search(p, x0, budget // 2, method[:-3], seed)
        _, fit = nelder_mead(p, x, budget - p.evaluations)
    else:
        _, fit = global_search(p, x0, budget, method, seed)
    return fit.objective, p.evaluations, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=600)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--methods", default="cma,de,nm,cma+nm,de+nm")
    a = ap.parse_args()
    ranks = {m: [] for m in a.methods.split(",")}
    for name in CASES:
        med = {}
        for method in ranks:
            seeds = [1] if method == "nm" else range(1, a.seeds + 1)  # Nelder-Mead is deterministic
            got = [run(name, method, a.budget, s) for s in seeds]
            objs = [g[0] for g in got]
            med[method] = statistics.median(objs)
            print(f"{name} {method:>3}: best objective {', '.join(f'{o:.1f}' for o in objs)} "
                  f"(median {med[method]:.1f}; {statistics.median(g[1] for g in got):.0f} simulations, "
                  f"{statistics.median(g[2] for g in got):.1f} s)")
            sys.stdout.flush()
        for r, m in enumerate(sorted(med, key=med.get)):
            ranks[m].append(r)
    winner = min(ranks, key=lambda m: (statistics.median(ranks[m]), sum(ranks[m])))
    print("ranks per scenario: " + ", ".join(f"{m} {ranks[m]}" for m in ranks))
    print(f"global_winner={winner}")


if __name__ == "__main__":
    main()
