"""What it would take for the model to strike the second-impact marks.

A diagnostic of the model, not a reconstruction. No JARI reconstruction strikes both marks, and
their second impacts glance: a corner meets a side and leaves a short dent. This asks two
questions per scenario and reading of the marks' sides (see ``mark_readings.py``), with every
collision unknown free under its prior (speeds, directions of travel, impact poses, the first
impulse's centre and direction, restitution) and four lock-state combinations (each car's wheels
all locked or all rolling):

1. **Can the model strike both marks at all?** The search minimises the marks' errors along the
   bodies plus the priors' penalty, the rest poses ignored (CMA-ES, ``search.global_stage``).
2. **At what cost in the rest poses?** From each combination's stage-1 motion, CMA-ES on the
   full objective with the marks enforced as ``--marks-first`` enforces them (an error beyond
   the mark tolerance costs 100 times the excess squared, ``search.marks_first``), the best then
   polished by Nelder-Mead.

For each it prints the speeds (the measured ones beside, for scoring only; they never reach the
search), where each car was struck (its error along the body and the dent's length), the angle
between the struck edges (0: the sides meet flat, as a sideswipe does), the energy the second
impact dissipates, the rest errors and how far each unknown moved in prior sds. A stage-1 answer
whose priors' penalty is large says what striking the marks would take: collision values the
evidence calls unlikely.

Usage: ``python benchmarks/marks_reach.py [--readings "as printed,B mirrored"] [--budget N]
[SCENARIO ...]`` (default: both readings, 2,500 simulations per stage and lock-state combination,
every shipped JARI scenario; 1-3 minutes per scenario and reading). Last line per scenario:
``reach <scenario> [<reading>]: marks struck <yes|no>, rest <objective> with them``.
"""

from __future__ import annotations

import argparse
import glob
import math
import os
import sys
import time

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from mark_readings import reading  # noqa: E402
from search.common import SearchOptions  # noqa: E402
from search.global_stage import global_search  # noqa: E402
from search.marks_first import marks_score  # noqa: E402
from search.problem import Problem, moved_notes  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.vehicle import lock_bits  # noqa: E402
from sim.world import SimConfig, World  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OPTIONS = SearchOptions(fit_poses=True, fit_sideslip=True, fit_impact_centre=True, fit_impact_plane=True,
                        marks_first=True)
"""Every collision unknown; ``marks_first`` for its enforced misses (the stages' own start is here)."""
LOCKED, ROLLING = (True,) * 4, (False,) * 4
COMBOS = ((LOCKED, LOCKED), (ROLLING, ROLLING), (LOCKED, ROLLING), (ROLLING, LOCKED))


def edge_angle_deg(fit, traj) -> float | None:
    """Angle between the two struck edges at the second impact, folded into [0, 90] deg: 0 where
    the struck sides lie flat against each other, 90 where an end meets a side square on."""
    k = traj.impact(2)
    if k is None or len(fit.marks) < 2:
        return None
    st = traj.state_at(k.time_s)
    d = [st[c, 2] + (0.0 if m.struck_sides[0] in ("left", "right") else math.pi / 2)
         for c, m in enumerate(fit.marks)]
    a = abs(math.remainder(d[0] - d[1], 2 * math.pi))
    return math.degrees(math.pi - a if a > math.pi / 2 else a)


def marks_alone(fit) -> float:
    """Stage 1's score: the marks' errors and the priors (``search.marks_first.marks_score``)."""
    if not fit.collision:
        return 1e9
    runaway = sum(r * r for r in fit.residuals) > 1e6  # a car that never stops is no motion to learn from
    return marks_score(fit) + (1e6 if runaway else 0.0)


def enforced(fit) -> float:
    """Stage 2's score: the objective with the misses enforced (the problem's, with
    ``marks_first``)."""
    return fit.objective if fit.collision else 1e9


def describe(p: Problem, x, label: str, measured: str) -> tuple[bool, float]:
    fit, tr = p.fit(x)
    tol = p.scenario.tolerance
    speeds = ", ".join(f"{v.id} {x[p.names.index(f'speed_kmh.{v.id}')]:.1f}" for v in p.scenario.vehicles)
    rest = sum(r * r for r in fit.residuals)
    print(f"  {label}: {speeds} km/h (test {measured}); rest {rest:.1f}, priors {fit.prior_penalty:.2f}, "
          f"lock states A {lock_bits(p.wheels[0])} B {lock_bits(p.wheels[1])}")
    k = tr.impact(2) if tr is not None else None
    if k is None:
        print("    no second impact")
        return False, rest
    ang = edge_angle_deg(fit, tr)
    edges = "" if ang is None else f", struck edges at {ang:.0f} deg"
    print(f"    second impact at t = {k.time_s:.2f} s, {k.energy_dissipated_j:.0f} J dissipated{edges}")
    for m in fit.marks:
        dent = "first touch" if m.dent_length_m is None else f"centre of a {m.dent_length_m:.2f} m dent"
        print(f"    {m.vehicle_id}: mark {m.mark_side} {m.mark_offset_m:+.2f} m, struck {'/'.join(m.struck_sides)} at "
              f"{m.struck_along_m:+.2f} m ({dent}), {m.error_m:.2f} m off: {'struck' if m.matched else 'MISSED'}")
    res = np.array(fit.residuals) * np.array([tol.x, tol.y, tol.heading_deg] * 2)
    for c, v in enumerate(p.scenario.vehicles):
        dx, dy, dh = res[3 * c: 3 * c + 3]
        print(f"    {v.id} rest error {dx:+.2f} m, {dy:+.2f} m, {dh:+.1f} deg")
    for line in moved_notes(p, x):
        print(f"    {line}")
    return bool(fit.marks) and all(m.matched for m in fit.marks), rest


def reach(scn, budget: int, config: SimConfig) -> None:
    world = World(scn, config)
    measured = ", ".join(f"{v.id} {v.measured_speed_kmh:.1f}" for v in scn.vehicles)
    t0 = time.time()
    first = []
    for combo in COMBOS:
        p = Problem(world, combo, OPTIONS)
        mid = 0.5 * (scn.priors.speed_min_kmh + scn.priors.speed_max_kmh)
        x, fit = global_search(p, p.x0({v.id: min(mid, 60.0) for v in scn.vehicles}), budget, "cma", seed=1,
                               score=marks_alone)
        first.append((marks_alone(fit), p, x))
    obj1, p, x1 = min(first, key=lambda r: r[0])
    print(f"{scn.name}: stage 1, the marks alone (and the priors), best of {len(COMBOS)} lock-state combinations: "
          f"{obj1:.2f}")
    struck1, _ = describe(p, x1, "marks alone", measured)
    second = []
    for _, pc, xc in first:
        x, fit = global_search(pc, xc, budget, "cma", seed=2, score=enforced)
        second.append((enforced(fit), pc, x))
    obj2, p, x2 = min(second, key=lambda r: r[0])
    p = Problem(world, p.wheels, OPTIONS)  # the polish keeps its own best point
    minimize(lambda y: enforced(p.fit(p.clip(y))[0]), x2, method="Nelder-Mead",
             options={"maxfev": budget, "xatol": 1e-4, "fatol": 1e-4, "adaptive": True,
                      "initial_simplex": np.array([x2] + [x2 + np.eye(len(x2))[i] * p.steps(x2)[i] * 0.5
                                                          for i in range(len(x2))])})
    if p.best[0] < obj2:
        obj2, x2 = p.best[0], p.best[1]
    print(f"  stage 2, the rest poses with the marks enforced, best of {len(COMBOS)}: {obj2:.2f}")
    struck2, rest2 = describe(p, x2, "marks enforced", measured)
    print(f"  ({time.time() - t0:.0f} s)")
    print(f"reach {scn.name}: marks struck {'yes' if struck1 else 'no'}, rest {rest2:.1f} with them"
          f"{'' if struck2 else ' (marks missed again)'}")
    sys.stdout.flush()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--readings", default="as printed,B mirrored")
    ap.add_argument("--budget", type=int, default=2500, help="simulations per stage and lock-state combination")
    ap.add_argument("scenarios", nargs="*")
    a = ap.parse_args()
    paths = a.scenarios or sorted(glob.glob(os.path.join(HERE, "..", "scenarios", "jari_t*.toml")))
    print(f"budget {a.budget} simulations per stage and lock-state combination; readings: {a.readings}")
    for path in paths:
        for which in a.readings.split(","):
            reach(reading(load_scenario(path), which.strip()), a.budget, SimConfig())


if __name__ == "__main__":
    main()
