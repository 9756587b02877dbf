"""Lock states a search tries where the scenario leaves them unknown.

First the four axle-level candidates per car (all locked, all free, front axle, rear axle);
where no combination of those fits, the per-wheel mixtures of one car at a time (16 per car),
the other car keeping its best state; where that moves one car's best state and still nothing
fits, the other car's states beside its new one (:func:`states_beside`), and so on for a few
rounds (``SearchOptions.mixture_rounds``).
"""

from __future__ import annotations

import itertools

from sim.scenario import Scenario
from sim.vehicle import lock_bits
from sim.world import WHEEL_PRESETS

WHEEL_CANDIDATES = ("locked", "free", "front", "rear")
"""The axle-level candidates, tried first."""

Combo = tuple[tuple[bool, ...], tuple[bool, ...]]


def wheel_bits(wheels) -> str:
    """Both cars' lock states as bits, e.g. ``"0001 1111"``."""
    return " ".join(lock_bits(w) for w in wheels)


def wheel_options(scn: Scenario, given: dict[str, tuple[bool, ...]] | None) -> tuple[list[Combo], tuple[bool, bool]]:
    """Every axle-level lock-state combination to try, and which cars' states are inferred."""
    per_car, inferred = [], []
    for v in scn.vehicles:
        w = (given or {}).get(v.id, v.wheels_locked)
        if w is None:
            per_car.append([WHEEL_PRESETS[n] for n in WHEEL_CANDIDATES])
            inferred.append(True)
        else:
            per_car.append([tuple(w)])
            inferred.append(False)
    return [tuple(c) for c in itertools.product(*per_car)], tuple(inferred)


def per_wheel_mixtures(best: Combo, inferred: tuple[bool, bool]) -> list[Combo]:
    """Per-wheel mixtures not yet tried: each inferred car's 16 states with the other car at
    its state in ``best`` (axle-level states already tried are left out)."""
    axle = set(WHEEL_PRESETS.values())
    return [combo for c in range(2) if inferred[c] for combo in states_beside(best, c, ()) if combo[c] not in axle]


def states_beside(best: Combo, car: int, tried) -> list[Combo]:
    """Every per-wheel state of car ``car`` (16) beside the other car's state in ``best``, those in
    ``tried`` left out: the next round of a screening that changes one car at a time, after the
    other car's state changed (a car's best mixture depends on the other car's wheels)."""
    out = []
    for bits in itertools.product((True, False), repeat=4):
        combo = (bits, best[1]) if car == 0 else (best[0], bits)
        if combo not in tried:
            out.append(combo)
    return out
