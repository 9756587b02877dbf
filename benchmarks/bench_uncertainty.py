"""Wall time of the uncertainty commands on JARI T1.

The input study: 1,000 samples, lock states given (the ones a forward reconstruction infers;
that run is not timed). The timed part is what ``crashrecon uncertainty --method inputs --wheels
...`` does: start a local Dask cluster on every core, the nominal reconstruction, the plan, the
samples, the summary; printed as ``uncertainty_1000_s=<median seconds>``.

The posterior: what ``crashrecon uncertainty`` does by default, all timed: the cluster, the
nominal reconstruction with the lock states inferred (it picks the modes), the nested sampling of
each mode, the summary; the last line is ``posterior_s=<median seconds>``. Each of REPEATS runs of
either is printed.
"""

from __future__ import annotations

import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from crashrecon.engine import Engine  # noqa: E402
from crashrecon.posterior_study import run_posterior_study  # noqa: E402
from crashrecon.study import run_study  # noqa: E402
from search import SearchOptions, reconstruct  # noqa: E402
from search.uncertainty import wheel_bits  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
SAMPLES = 1000
REPEATS = 3


def main() -> None:
    scn = load_scenario(os.path.join(HERE, "..", "scenarios", "jari_t1.toml"))
    inferred = reconstruct(scn, "forward", SearchOptions())
    wheels = {v.id: inferred.wheels[c] for c, v in enumerate(scn.vehicles)}
    bits = wheel_bits(inferred.wheels)
    times = []
    for k in range(REPEATS):
        t0 = time.perf_counter()
        with Engine() as eng:
            up = time.perf_counter() - t0
            study = run_study(scn, eng, SAMPLES, seed=1, wheels=wheels)
        times.append(time.perf_counter() - t0)
        s = study.summary
        a, b = (s["vehicles"][v]["speed_kmh"] for v in scn.ids)
        print(f"run {k + 1}: {times[-1]:.1f} s ({eng.info.workers} workers, cluster up in {up:.1f} s), "
              f"lock states {bits}, {s['converged_samples']} of {SAMPLES} samples fit, "
              f"{s['evaluations_per_sample']:.1f} simulations per sample; "
              f"A median {a['median']}, B median {b['median']}", flush=True)
    print(f"uncertainty_1000_s={statistics.median(times):.1f}", flush=True)
    post = []
    for k in range(REPEATS):
        t0 = time.perf_counter()
        with Engine() as eng:
            st = run_posterior_study(scn, eng, seed=1)
        post.append(time.perf_counter() - t0)
        a, b = (st.summary["vehicles"][v]["speed_kmh"] for v in scn.ids)
        print(f"posterior run {k + 1}: {post[-1]:.1f} s ({eng.info.workers} workers), {len(st.posterior.modes)} modes, "
              f"{st.summary['diagnostics']['likelihood_calls']} likelihood calls; A {a['median']:.1f} "
              f"({a['p05']:.1f}-{a['p95']:.1f}), B {b['median']:.1f} ({b['p05']:.1f}-{b['p95']:.1f}) km/h", flush=True)
    print(f"uncertainty_1000_s={statistics.median(times):.1f}")
    print(f"posterior_s={statistics.median(post):.1f}")


if __name__ == "__main__":
    main()
