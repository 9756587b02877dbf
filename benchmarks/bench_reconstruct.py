"""Wall time of a forward reconstruction per JARI scenario.

For each scenario: one run that infers the unknown lock states, then several runs with those
lock states given (the target case); medians are printed. Last line:
``median_reconstruct_s=<number>`` (median over the five scenarios, lock states given).
"""

from __future__ import annotations

import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from search.forward import SearchOptions, reconstruct_forward  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
NAMES = ["jari_t1", "jari_t2", "jari_t3", "jari_t4", "jari_t5"]
REPEATS = 3


def main() -> None:
    opts = SearchOptions()
    medians = []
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
        bits = " ".join("".join("1" if b else "0" for b in w) for w in inferred.wheels)
        print(f"{name}: lock states given ({bits}) median {med:.2f} s over {REPEATS} "
              f"(min {min(times):.2f}, max {max(times):.2f}), {r.evaluations} simulations; "
              f"with inference {t_inf:.2f} s, {inferred.evaluations} simulations; converged {r.converged}",
              flush=True)
    print(f"median_reconstruct_s={statistics.median(medians):.2f}")


if __name__ == "__main__":
    main()
