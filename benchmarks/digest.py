"""A fingerprint of what the simulator computes, to check that a speed-up changed no number.

Simulates the five JARI scenarios at three round speed pairs each, with fixed lock states and
the scenarios' restitution midpoints, and hashes every recorded time, state, wheel force and
sliding flag, and every impact's time, impulse, dissipated energy, achieved restitution and
number of impulses (as floats). With ``--reconstruct`` it also hashes a forward reconstruction
of each scenario with those lock states given (simulations used, objective, speeds, speed
intervals; about 10 s). Run it at two commits: the same last line means the same numbers, bit
for bit. Last line: ``digest=<sha256>``.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from crashrecon.cli import parse_wheels  # noqa: E402
from search.forward import SearchOptions, reconstruct_forward  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.world import simulate  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
LOCKS = {  # the lock states the forward search infers for each test (bits: LF RF LR RR)
    "jari_t1": ("0001", "1111"), "jari_t2": ("0000", "0111"), "jari_t3": ("1100", "1111"),
    "jari_t4": ("0000", "1101"), "jari_t5": ("1000", "1100"),
}
SPEEDS_KMH = ((30.0, 40.0), (50.0, 50.0), (60.0, 20.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reconstruct", action="store_true", help="also hash a reconstruction per scenario")
    args = ap.parse_args()
    h = hashlib.sha256()
    for name, locks in LOCKS.items():
        scn = load_scenario(os.path.join(HERE, "..", "scenarios", f"{name}.toml"))
        wheels = {v.id: parse_wheels(b) for v, b in zip(scn.vehicles, locks)}
        for pair in SPEEDS_KMH:
            tr = simulate(scn, dict(zip(scn.ids, pair)), wheels)
            for arr in (tr.t, tr.states, tr.wheel_forces, tr.sliding):
                h.update(arr.tobytes())
            h.update(repr([tuple(map(float, (e.time_s, *e.impulse, e.energy_dissipated_j, *e.achieved_restitution,
                                             len(e.impulses)))) for e in tr.impacts]).encode())
        line = f"{name}: simulations hashed"
        if args.reconstruct:
            r = reconstruct_forward(scn, SearchOptions(), wheels)
            speeds = [float(m.speed_kmh) for m in r.motions.values()]
            spans = {k: None if v is None else tuple(map(float, v)) for k, v in r.speed_intervals_kmh.items()}
            rec = f"{r.evaluations} {float(r.fit.objective)!r} {speeds!r} {spans!r}"
            h.update(rec.encode())
            line += f"; reconstruction {rec}"
        print(line, flush=True)
    print(f"digest={h.hexdigest()}")


if __name__ == "__main__":
    main()
