"""Wall time of a reconstruction per JARI scenario.

For each scenario: one forward run that infers the unknown lock states, then several forward
runs with those lock states given (the target case), and the momentum method with the same lock
states given; medians are printed. Last lines: ``median_momentum_s=<number>`` and
``median_reconstruct_s=<number>`` (medians over the five scenarios, lock states given).
"""

from __future__ import annotations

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
REPEATS = 3


def main() -> None:
    opts = SearchOptions()
    medians, mom_medians = [], []
    load_scenario(os.path.join(HERE, "..", "scenarios", "jari_t3.toml"))
    for name in NAMES:
        scn = load_scenario(os.path.join(HERE, "..", "scenarios", f"{name}.toml"))
        t0 = time.perf_counter()
        inferred = reconstruct_forward(scn, opts)
        t_inf = time.perf_counter() - t0
        wheels = {v.id: inferred.wheels[c] for c, v in enumerate(scn.vehicles)}
        times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            r = reconstruct_forward(scn, opts, wheels)
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        medians.append(med)
        mom_times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            m = reconstruct_momentum(scn, opts, wheels)
            mom_times.append(time.perf_counter() - t0)
        mom_medians.append(statistics.median(mom_times))
        bits = wheel_bits(inferred.wheels)
        print(f"{name}: lock states given ({bits}) median {med:.2f} s over {REPEATS} "
              f"(min {min(times):.2f}, max {max(times):.2f}), {r.evaluations} simulations; "
              f"with inference {t_inf:.2f} s, {inferred.evaluations} simulations, {inferred.verdict}; "
              f"momentum method (lock states given) median {mom_medians[-1]:.2f} s, {m.evaluations} simulations, "
              f"{m.verdict}", flush=True)
    print(f"median_momentum_s={statistics.median(mom_medians):.2f}")
    print(f"median_reconstruct_s={statistics.median(medians):.2f}")


if __name__ == "__main__":
    main()
