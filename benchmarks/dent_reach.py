"""How far a result's second impact could dent the cars: its dents rebuilt with the crushed area
scaled up, as if the impact had taken that many times its energy.

A diagnostic of one motion, not a model: ``sim.dent`` rebuilds a later impact's dent from the
energy its impulse dissipated (at the first impact's energy per crushed area). Where a mark lies
beyond the dent's centre, this says whether more energy would carry the dent there, or whether
the strike's geometry stops it: bodies that turn out of each other (a glancing corner) overlap by
no more than they do along their line of engagement, however much energy is given.
Usage: ``python benchmarks/dent_reach.py RESULT.json SCENARIO [--factors 1,10,100,1000]`` (the
result of ``crashrecon reconstruct ... --json``, and the scenario it reconstructed). Prints one
line per factor: the energy, the overlap reached, the pulse, and per marked car the dent's
length and its centre's distance from the mark along the body.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from search.marks import mark_error_m  # noqa: E402
from sim.dent import crushed_area_m2, impact_dents  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.trajectory import Trajectory  # noqa: E402
from sim.world import World, kernel_shapes  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("result")
    ap.add_argument("scenario")
    ap.add_argument("--factors", default="1,10,100,1000")
    a = ap.parse_args()
    scn = load_scenario(a.scenario)
    with open(a.result, encoding="utf-8") as fh:
        traj = Trajectory.from_dict(json.load(fh)["trajectory"])
    k1, k = traj.impact(1), traj.impact(2)
    if k1 is None or k is None:
        sys.exit(f"{a.result}: the motion has no second impact")
    overlap = World(scn).first.overlap_area_m2
    crushed = crushed_area_m2(overlap, k1.energy_dissipated_j, k.energy_dissipated_j)
    shapes = kernel_shapes([list(p) for p in traj.outlines])
    print(f"{scn.name}: first impact {k1.energy_dissipated_j / 1000:.1f} kJ, second {k.energy_dissipated_j:.0f} J "
          f"at t = {k.time_s:.3f} s, crushed area {crushed:.5f} m2")
    for f in (float(x) for x in a.factors.split(",")):
        cars, area, pulse = impact_dents(shapes, overlap, traj, 2, scn.vehicles, f)
        parts = []
        for (start, length, centre, _), v in zip(cars, scn.vehicles):
            if v.second_impact_mark is None:
                continue
            err = mark_error_m(v, centre)
            parts.append(f"{v.id} dent {length:.2f} m, centre {err:.2f} m from the mark")
        print(f"x{f:g}: {f * k.energy_dissipated_j / 1000:.2f} kJ, overlap {area:.5f} m2 (asked {f * crushed:.5f}), "
              f"pulse {pulse * 1000:.0f} ms; " + "; ".join(parts))


if __name__ == "__main__":
    main()
