"""Nested sampling (dynesty) against ensemble MCMC (emcee) on the same posterior.

For each scenario (default JARI T3 and T5): a forward reconstruction picks the lock states, then
both samplers sample that one mode's posterior (speeds and restitution; flags add unknowns) in
this process. Printed per sampler: likelihood calls, wall time, effective sample size, each
speed's median and 5-95 % interval; then how far apart the two posteriors are (difference of the
medians in posterior sds, and of the interval ends in km/h). The measured speeds are printed
for reference only. Last line: ``sampler_compare agree=<max median shift in sd>``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from search import SearchOptions, reconstruct  # noqa: E402
from search.posterior import SamplerOptions, percentiles, plan_posterior, run_posterior  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["jari_t3", "jari_t5"])
    ap.add_argument("--fit-sideslip", action="store_true")
    ap.add_argument("--live-points", type=int, default=60)
    ap.add_argument("--steps", type=int, default=1000, help="emcee steps per walker")
    args = ap.parse_args()
    worst = 0.0
    for name in args.scenarios:
        scn = load_scenario(os.path.join(HERE, "..", "scenarios", f"{name}.toml"))
        opts = SearchOptions(fit_sideslip=args.fit_sideslip)
        nominal = reconstruct(scn, "forward", opts)
        truth = ", ".join(f"{v.id} {v.measured_speed_kmh}" for v in scn.vehicles)
        print(f"{name}: lock states {' '.join(''.join(str(int(b)) for b in w) for w in nominal.wheels)}, "
              f"measured (reference only) {truth}", flush=True)
        got = {}
        for sampler in ("dynesty", "emcee"):
            so = SamplerOptions(sampler=sampler, max_modes=1, live_points=args.live_points, steps=args.steps,
                                max_calls=100000)
            plan = plan_posterior(nominal, opts, 1, so)
            t0 = time.perf_counter()
            post = run_posterior(plan)
            wall = time.perf_counter() - t0
            m = post.modes[0]
            xs, ws, _ = post.pooled()
            got[sampler] = [percentiles(xs[:, c], ws) for c in range(2)]
            spans = "; ".join(f"{v.id} {p['median']:.1f} ({p['p05']:.1f}-{p['p95']:.1f})"
                              for v, p in zip(scn.vehicles, got[sampler]))
            z = "" if m.log_evidence is None else f", log Z {m.log_evidence:.2f} +- {m.log_evidence_error:.2f}"
            print(f"  {sampler}: {m.likelihood_calls} likelihood calls, {wall:.1f} s, ESS {m.ess:.0f}{z}; "
                  f"km/h {spans}", flush=True)
        for c, v in enumerate(scn.vehicles):
            a, b = got["dynesty"][c], got["emcee"][c]
            shift = abs(a["median"] - b["median"]) / max(a["sd"], b["sd"], 1e-9)
            worst = max(worst, shift)
            print(f"  {v.id}: medians {shift:.2f} sd apart; p05 {a['p05'] - b['p05']:+.2f}, "
                  f"p95 {a['p95'] - b['p95']:+.2f} km/h (dynesty - emcee)")
    print(f"sampler_compare agree={worst:.2f}")


if __name__ == "__main__":
    main()
