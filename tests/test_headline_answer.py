"""The headline answer of a reconstruction is the one its verdict speaks of."""

import os
import random

import pytest

from conftest import ROOT

from search import reconstruct
from search.result import WheelTrial, answer_key, verdict_of
from sim.scenario import load_scenario


def _random_trials(rng):
    out = []
    for k in range(rng.randint(1, 5)):
        combo = (tuple(bool(k >> i & 1) for i in range(4)), (True,) * 4)  # a different one each
        out.append(WheelTrial(combo, rng.uniform(0.0, 50.0), rng.random() < 0.4, "full", (40.0, 20.0),
                              rng.random() < 0.5))
    return out


def test_the_chosen_candidate_agrees_with_the_verdict():
    rng = random.Random(16)
    seen = set()
    for _ in range(2000):
        trials = _random_trials(rng)
        verdict = verdict_of(trials)
        seen.add(verdict)
        chosen = min(trials, key=lambda t: answer_key(t.inside, t.plausible, t.objective))
        if verdict in ("converged", "ambiguous"):
            assert chosen.inside and chosen.plausible
        elif verdict == "implausible":
            assert chosen.inside and not chosen.plausible
        else:
            assert chosen.objective == min(t.objective for t in trials)
    assert seen == {"converged", "ambiguous", "implausible", "not_converged"}


@pytest.mark.parametrize("method", ["staged", "momentum"])
def test_a_verdict_that_speaks_of_a_fit_heads_a_fitting_answer(method):
    r = reconstruct(load_scenario(os.path.join(ROOT, "scenarios", "jari_t3.toml")), method)
    if r.verdict != "not_converged":
        assert r.fit.inside, (r.verdict, r.speeds_kmh)
