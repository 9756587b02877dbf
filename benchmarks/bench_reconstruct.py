"""Wall time of a reconstruction per JARI scenario.

For each scenario: forward runs that infer the unknown lock states (in this process, and with
``--workers K`` also on a local Dask cluster of K workers, the cluster started once beforehand),
then forward runs with those lock states given (the target case), and the momentum method with
the same lock states given; medians are printed. Last lines: ``median_momentum_s=<number>``,
``median_inferred_s=<number>`` (and ``median_inferred_workers_s=`` with ``--workers``) and
``median_reconstruct_s=<number>`` (medians over the five scenarios; the last with lock states
given).
Usage: ``python benchmarks/bench_reconstruct.py [--repeats N] [--inferred-repeats N] [--workers K]
[--fit-brakes] [--no-marks-rescue] [--mixture-rounds N] [--only jari_t1,...] [--workers-only]``
(``--fit-brakes``: the inferred runs fit brake factors where no locked/rolling state fits; the
runs with lock states given take the inferred run's wheel states, factors included)
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from search.forward import SearchOptions, reconstruct_forward  # noqa: E402
from search.momentum import reconstruct_momentum  # noqa: E402
from search.uncertainty import wheel_bits  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
NAMES = ["jari_t1", "jari_t2", "jari_t3", "jari_t4", "jari_t5"]


def timed(fn, repeats: int):
    """``(median seconds, min, max, last result)`` of ``repeats`` calls of ``fn``."""
    times, r = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times), r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs per figure with lock states given (default 3)")
    ap.add_argument("--inferred-repeats", type=int, default=1, help="runs with lock states inferred (default 1)")
    ap.add_argument("--workers", type=int, default=0, help="also time the inferred runs on K Dask workers")
    ap.add_argument("--fit-brakes", action="store_true",
                    help="the inferred runs fit brake factors where no locked/rolling state fits")
    ap.add_argument("--no-marks-rescue", dest="marks_rescue", action="store_false",
                    help="every run without the marks rescue (on by default)")
    ap.add_argument("--mixture-rounds", type=int, default=0, metavar="N",
                    help="the inferred runs with N rounds of per-wheel screening (default 0)")
    ap.add_argument("--only", default=",".join(NAMES), help=f"comma-separated scenarios (default {','.join(NAMES)})")
    ap.add_argument("--workers-only", action="store_true",
                    help="with --workers, time the inferred runs on the workers only (not in this process)")
    args = ap.parse_args()
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    if not names or any(n not in NAMES for n in names):
        ap.error(f"--only {args.only}: use names of {', '.join(NAMES)}")
    if args.workers_only and not args.workers:
        ap.error("--workers-only: needs --workers K")
    opts = SearchOptions(marks_rescue=args.marks_rescue)
    inf_opts = SearchOptions(fit_brakes=args.fit_brakes, marks_rescue=args.marks_rescue,
                             mixture_rounds=args.mixture_rounds)
    medians, mom_medians, inf_medians, par_medians = [], [], [], []
    engine = contextlib.nullcontext()
    if args.workers:
        from crashrecon.engine import Engine  # noqa: PLC0415
        engine = Engine(workers=args.workers)
    with engine as eng:
        # the kernel's first call in a process loads (or, in a fresh checkout, compiles) it:
        # not part of any figure
        warm = load_scenario(os.path.join(HERE, "..", "scenarios", "jari_t3.toml"))
        few = SearchOptions(max_evaluations=10, screen_evaluations=10)
        reconstruct_forward(warm, few, {v.id: (True,) * 4 for v in warm.vehicles})
        if eng is not None:
            reconstruct_forward(warm, few, pool=eng.pool())
        for name in names:
            scn = load_scenario(os.path.join(HERE, "..", "scenarios", f"{name}.toml"))
            inferred = None
            if not args.workers_only:
                t_inf, lo_inf, hi_inf, inferred = timed(lambda: reconstruct_forward(scn, inf_opts),
                                                        args.inferred_repeats)
                inf_medians.append(t_inf)
                here = f" median {t_inf:.2f} s over {args.inferred_repeats} (min {lo_inf:.2f}, max {hi_inf:.2f})"
            else:
                here = ""
            par = ""
            if eng is not None:
                t_par, lo_par, hi_par, there = timed(lambda: reconstruct_forward(scn, inf_opts, pool=eng.pool()),
                                                     args.inferred_repeats)
                par_medians.append(t_par)
                same = "" if inferred is None else ", the same answer" if there.speeds_kmh == inferred.speeds_kmh \
                    else ", A DIFFERENT ANSWER"
                par = f" (on {args.workers} workers {t_par:.2f} s, min {lo_par:.2f}, max {hi_par:.2f}{same})"
                inferred = inferred or there
            wheels = {v.id: inferred.wheels[c] for c, v in enumerate(scn.vehicles)}
            med, lo, hi, r = timed(lambda: reconstruct_forward(scn, opts, wheels), args.repeats)
            medians.append(med)
            mom, _, _, m = timed(lambda: reconstruct_momentum(scn, opts, wheels), args.repeats)
            mom_medians.append(mom)
            print(f"{name}: lock states given ({wheel_bits(inferred.wheels)}) median {med:.2f} s over {args.repeats} "
                  f"(min {lo:.2f}, max {hi:.2f}), {r.evaluations} simulations; with inference{here}{par}, "
                  f"{inferred.evaluations} "
                  f"simulations, {inferred.verdict}; momentum method (lock states given) median {mom:.2f} s, "
                  f"{m.evaluations} simulations, {m.verdict}", flush=True)
    print(f"median_momentum_s={statistics.median(mom_medians):.2f}")
    if inf_medians:
        print(f"median_inferred_s={statistics.median(inf_medians):.2f}")
    if par_medians:
        print(f"median_inferred_workers_s={statistics.median(par_medians):.2f}")
    print(f"median_reconstruct_s={statistics.median(medians):.2f}")


if __name__ == "__main__":
    main()
