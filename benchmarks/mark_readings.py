"""Which reading of the second-impact marks' sides the evidence allows.

The paper prints each mark's side as "(L)" or "(R)" without saying in which frame. For every
JARI scenario and every reading (as printed; car A's side mirrored; car B's; both), this runs the
blind forward reconstruction (lock states inferred, restitution fitted; the measured speeds are
never read) and asks whether any motion reaches the rest poses with its second impact on the
marks. A reading under which none does is inconsistent with the evidence; the measured speeds
take no part in that decision (they are printed beside, for scoring only).

Usage: ``python benchmarks/mark_readings.py [--freedoms none|poses|all|all+body] [--workers K] [--readings R1,R2]
[--mark-tolerance M] [--pass-through] [--mark-at dent|touch] [SCENARIO ...]`` (``--mark-tolerance``: a what-if, how far the
strikes miss; ``--pass-through``: a what-if, the contacts after each impact not held, see
``SimConfig.hold_contacts``; ``--mark-at touch``: a what-if, the marks matched at the first touch, not
the dent's centre)
(default: no extra freedoms, 2 workers, every shipped JARI scenario). Last line:
``consistent_readings=<scenario: reading; ...>`` (``none`` where no reading fits).
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from crashrecon.engine import Engine  # noqa: E402
from crashrecon.validate import reconstruct_task  # noqa: E402
from search.common import SearchOptions  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.vehicle import Mark  # noqa: E402
from sim.world import SimConfig  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
FLIP = {"left": "right", "right": "left"}
READINGS = ("as printed", "A mirrored", "B mirrored", "both mirrored")
FREEDOMS = {
    "none": SearchOptions(),
    "poses": SearchOptions(fit_poses=True, fit_sideslip=True),
    "all": SearchOptions(fit_poses=True, fit_sideslip=True, fit_impact_centre=True, fit_impact_plane=True),
    "all+body": SearchOptions(fit_poses=True, fit_sideslip=True, fit_impact_centre=True, fit_impact_plane=True,
                              fit_body=True),
}
"""The collision's unknowns the search fits besides speeds, lock states and restitution: none;
the impact poses and directions of travel; those and the first impulse's centre and direction;
all those and where each car's bumpers lie."""


def mirrored(mark: Mark) -> Mark:
    """The mark read in the other frame: left and right swap (an end mark's offset across the
    car changes sign)."""
    if mark.side in FLIP:
        return Mark(FLIP[mark.side], mark.offset)
    return Mark(mark.side, -mark.offset)


def reading(scn, which: str):
    """``scn`` with its marks read as ``which`` (one of ``READINGS``)."""
    flip = {"as printed": (), "A mirrored": (0,), "B mirrored": (1,), "both mirrored": (0, 1)}[which]
    vs = tuple(dataclasses.replace(v, second_impact_mark=mirrored(v.second_impact_mark))
               if c in flip and v.second_impact_mark is not None else v for c, v in enumerate(scn.vehicles))
    return dataclasses.replace(scn, vehicles=vs, name=f"{scn.name} [{which}]")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--freedoms", choices=tuple(FREEDOMS), default="none")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--readings", default=",".join(READINGS),
                    help="comma-separated readings to run (default all four)")
    ap.add_argument("--mark-tolerance", type=float, default=None, metavar="M",
                    help="a what-if: the marks' tolerance along the body set to M metres instead of the file's "
                         "(a diagnostic of how far the strikes miss, not a reading of the evidence)")
    ap.add_argument("--pass-through", action="store_true",
                    help="a what-if: after an impact the bodies pass through each other until they have parted "
                         "(SimConfig.hold_contacts off), so the impulse alone makes each impact's exchange")
    ap.add_argument("--mark-at", choices=("dent", "touch"), default="dent",
                    help="what a mark is matched against: the centre of the dent the second impact leaves "
                         "(default, the model) or, a what-if, the point where the bodies first touched")
    ap.add_argument("scenarios", nargs="*")
    a = ap.parse_args()
    paths = a.scenarios or sorted(glob.glob(os.path.join(HERE, "..", "scenarios", "jari_t*.toml")))
    opts = FREEDOMS[a.freedoms]
    if a.pass_through or a.mark_at == "touch":
        opts = dataclasses.replace(opts, config=SimConfig(hold_contacts=not a.pass_through, dents=a.mark_at == "dent"))
    jobs = []
    for path in paths:
        scn = load_scenario(path)
        if not any(v.second_impact_mark for v in scn.vehicles):
            continue
        if a.mark_tolerance is not None:
            scn = dataclasses.replace(scn, tolerance=dataclasses.replace(scn.tolerance, mark_m=a.mark_tolerance))
        jobs += [(reading(scn, r), "forward") for r in a.readings.split(",")]
    t0 = time.perf_counter()
    with Engine(workers=a.workers) as engine:
        results = engine.map(reconstruct_task, opts, jobs)
    consistent: dict[str, list[str]] = {}
    for (scn, _), r in zip(jobs, results):
        base, which = scn.name.rsplit(" [", 1)
        which = which.rstrip("]")
        marks = r.fit.marks_matched
        struck = "; ".join(f"{m.vehicle_id} {m.mark_side} {m.mark_offset_m:+.2f}: struck {'/'.join(m.struck_sides)} "
                           f"{m.error_m:.2f} m off" for m in r.fit.marks) or "no second impact"
        speeds = ", ".join(f"{v.id} {r.speeds_kmh[v.id]:.1f}" + (f" (test {v.measured_speed_kmh:.1f})"
                                                                 if v.measured_speed_kmh else "")
                           for v in scn.vehicles)
        print(f"{base} [{which}]: {r.verdict}, objective {r.fit.objective:.1f}, rest poses "
              f"{'inside' if r.fit.rest_inside else 'outside'}, marks {'struck' if marks else 'missed'} ({struck}); "
              f"speeds {speeds} km/h")
        consistent.setdefault(base, [])
        if r.verdict in ("converged", "ambiguous"):  # some plausible motion fits under this reading
            consistent[base].append(which)
    print(f"{len(jobs)} reconstructions in {time.perf_counter() - t0:.0f} s on {a.workers} workers, "
          f"freedoms {a.freedoms}" + (f", mark tolerance {a.mark_tolerance} m (what-if)"
                                      if a.mark_tolerance is not None else "")
          + (", bodies passing through each other until parted (what-if)" if a.pass_through else "")
          + (", marks matched at the first touch (what-if)" if a.mark_at == "touch" else ""))
    print("consistent_readings=" + "; ".join(f"{k}: {', '.join(v) or 'none'}" for k, v in consistent.items()))


if __name__ == "__main__":
    main()
