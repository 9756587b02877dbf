"""Does the search find the answer where the model is right? Blind reconstructions of synthetic
second impacts that carry their marks, by several search configurations.

Each case takes a base scenario's cars and impact poses (JARI T1, T3, T4, T5 by default, in turn)
and draws, from its seed, both speeds, each wheel locked or rolling and both impacts' restitution
(:func:`search.calibration.draw_case`; the speeds from ``--speeds``, default 20-70 km/h as in the
JARI tests, the search's bounds the scenario's own), again until the cars strike each other a second time. Its
evidence is the simulated rest poses (with a normal error of ``--noise`` tolerances) and the
marks that second impact left (:func:`search.calibration.simulated_marks`). Each case is then
reconstructed blind, the lock states inferred (or, with ``--wheels-given``, told), by each
search of ``--searches`` (:data:`SEARCHES`: the default; "plain", the default without the
marks rescue, ``--no-marks-rescue``; ``--marks-first``; a CMA-ES global stage; both; "rounds",
the default with ``--mixture-rounds 2``); the true speeds
are read only for scoring. Every case has a fit: its own motion.

Prints one line per case and search, then per search: the mean and worst speed error, the share
within 10 %, how many converged, how many struck both marks, and the median wall time; last,
per search, ``converged_<search>=<k>/<N>``.
Usage: ``python benchmarks/synthetic_recovery.py [--cases N] [--seed S] [--noise F] [--workers K]
[--speeds LO HI] [--only 2,5] [--searches default,plain,marks-first,global,marks-first+global,rounds]
[--set FIELD=VALUE ...] [--fit-poses] [--wheels-given] [SCENARIO ...]`` (lock states inferred:
about a minute per case and search on 2 workers; given: seconds).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from search.calibration import SEARCH_STUDY_NOISE, TEST_SPEEDS_KMH, draw_case  # noqa: E402
from search.forward import SearchOptions, reconstruct_forward  # noqa: E402
from search.locks import wheel_bits  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
BASES = ["jari_t1", "jari_t3", "jari_t4", "jari_t5"]
SEARCHES = {"default": {}, "plain": {"marks_rescue": False}, "marks-first": {"marks_first": True},
            "global": {"global_method": "cma"}, "marks-first+global": {"marks_first": True, "global_method": "cma"},
            "rounds": {"mixture_rounds": 2}}
"""The search configurations to compare: :class:`SearchOptions` fields."""


def blind(case, opts: SearchOptions, pool, wheels_given: bool = False) -> dict:
    """One blind reconstruction of ``case`` (its lock states hidden unless ``wheels_given``),
    scored against its truth."""
    scn = case.scenario
    hidden = scn if wheels_given else dataclasses.replace(
        scn, vehicles=tuple(dataclasses.replace(v, wheels_locked=None) for v in scn.vehicles))
    t0 = time.perf_counter()
    r = reconstruct_forward(hidden, opts, pool=pool)
    errs = [abs(r.speeds_kmh[v.id] - s) for v, s in zip(scn.vehicles, case.speeds_kmh)]
    rel = [e / s for e, s in zip(errs, case.speeds_kmh)]
    return {"errs": errs, "rel": rel, "converged": r.converged, "marks": bool(r.fit.marks_matched),
            "inside": bool(r.fit.rest_inside), "wall_s": time.perf_counter() - t0, "r": r}


def summary(label: str, rows: list[dict]) -> None:
    """Print the figures of one search over every case."""
    errs = [e for row in rows for e in row["errs"]]
    rel = [x for row in rows for x in row["rel"]]
    mean = statistics.fmean(errs)
    print(f"{label}: mean error {mean:.1f} km/h, worst {max(errs):.1f}, {sum(x <= 0.10 for x in rel)} of "
          f"{len(rel)} within 10 %, {sum(r['converged'] for r in rows)} of {len(rows)} converged, "
          f"{sum(r['marks'] for r in rows)} struck both marks, "
          f"median {statistics.median(r['wall_s'] for r in rows):.0f} s per case")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", default="",
                    help="comma-separated case numbers to run of the --cases drawn (default: all)")
    ap.add_argument("--speeds", type=float, nargs=2, default=TEST_SPEEDS_KMH, metavar=("LO", "HI"),
                    help=f"the true speeds' range, km/h (default {TEST_SPEEDS_KMH[0]:g} {TEST_SPEEDS_KMH[1]:g}, as "
                         "the JARI tests'; the searches keep the scenario's own bounds)")
    ap.add_argument("--noise", type=float, default=SEARCH_STUDY_NOISE,
                    help=f"rest-pose error sd in tolerances (default {SEARCH_STUDY_NOISE:g}: the truth itself fits)")
    ap.add_argument("--workers", type=int, default=2, help="local Dask workers (0: in this process)")
    ap.add_argument("--fit-poses", action="store_true",
                    help="both searches also fit the impact poses and directions of travel (the truth has none)")
    ap.add_argument("--wheels-given", action="store_true",
                    help="the searches are told each case's true lock states (what is left is the search "
                         "itself)")
    ap.add_argument("--searches", default="default,marks-first",
                    help=f"comma-separated, of {', '.join(SEARCHES)} (default default,marks-first)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a SearchOptions field for every search, e.g. marks_evaluations=300 (repeatable)")
    ap.add_argument("scenarios", nargs="*")
    a = ap.parse_args()
    paths = a.scenarios or [os.path.join(HERE, "..", "scenarios", f"{n}.toml") for n in BASES]
    bases = [load_scenario(p) for p in paths]
    extra = {"fit_poses": True, "fit_sideslip": True} if a.fit_poses else {}
    wanted = [w.strip() for w in a.searches.split(",") if w.strip()]
    bad = [w for w in wanted if w not in SEARCHES]
    if bad or not wanted:
        ap.error(f"--searches: {', '.join(bad) or 'empty'}: use {', '.join(SEARCHES)}")
    try:
        only = {int(k) for k in a.only.split(",") if k.strip()}
    except ValueError:
        ap.error(f"--only: {a.only!r}: give case numbers, e.g. 2,5")
    fields = {f.name: f.type for f in dataclasses.fields(SearchOptions)}
    for item in a.set:
        key, _, val = item.partition("=")
        if key not in fields or not val or fields[key] not in ("int", "float", "str", "bool"):
            ap.error(f"--set {item}: give FIELD=VALUE for a number, text or yes/no field of SearchOptions")
        kind = fields[key]
        try:
            extra[key] = (val.lower() in ("1", "true", "yes")) if kind == "bool" else \
                int(val) if kind == "int" else float(val) if kind == "float" else val
        except ValueError:
            ap.error(f"--set {item}: {key} takes a {kind}")
    searches = {w: SearchOptions(**{**SEARCHES[w], **extra}) for w in wanted}
    print(f"{a.cases} cases, seed {a.seed}, true speeds {a.speeds[0]:g}-{a.speeds[1]:g} km/h, rest-pose noise "
          f"{a.noise} tolerances, bases "
          f"{', '.join(b.name for b in bases)}; lock states {'given' if a.wheels_given else 'inferred'}"
          f"{'; poses fitted' if a.fit_poses else ''}{''.join('; ' + x for x in a.set)}")
    engine = contextlib.nullcontext()
    if a.workers:
        from crashrecon.engine import Engine  # noqa: PLC0415
        engine = Engine(workers=a.workers)
    rows = {k: [] for k in searches}
    with engine as eng:
        pool = None if eng is None else eng.pool()
        for i in range(a.cases):
            if only and i not in only:
                continue
            case = draw_case(bases[i % len(bases)], a.seed, i, marks=True, noise=a.noise, second_impact=True,
                             speeds_kmh=tuple(a.speeds))
            truth = ", ".join(f"{v.id} {s:.1f}" for v, s in zip(case.scenario.vehicles, case.speeds_kmh))
            marks = "; ".join(f"{v.id} {v.second_impact_mark.side} {v.second_impact_mark.offset:+.2f} m"
                              for v in case.scenario.vehicles)
            wheels = " ".join("".join(str(int(b)) for b in w) for w in case.wheels)
            print(f"case {i} ({case.scenario.name}): truth {truth} km/h, lock states {wheels}, marks {marks}",
                  flush=True)
            for label, opts in searches.items():
                row = blind(case, opts, pool, a.wheels_given)
                rows[label].append(row)
                r = row["r"]
                got = ", ".join(f"{k} {s:.1f}" for k, s in r.speeds_kmh.items())
                print(f"  {label}: {got} km/h (errors {', '.join(f'{e:.1f}' for e in row['errs'])}), {r.verdict}, "
                      f"lock states {wheel_bits(r.wheels)}, "
                      f"marks {'struck' if row['marks'] else 'missed'}, rest poses "
                      f"{'inside' if row['inside'] else 'outside'}, {row['wall_s']:.0f} s", flush=True)
    for label in searches:
        summary(label, rows[label])
    for label in searches:
        print(f"converged_{label}={sum(r['converged'] for r in rows[label])}/{len(rows[label])}")


if __name__ == "__main__":
    main()
