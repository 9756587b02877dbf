"""The global stage: it finds a deep basin that a local start misses, it is seeded, and a
reconstruction with it still recovers a simulated case."""

import numpy as np
import pytest

from search.evidence import Fit
from search.forward import SearchOptions, nelder_mead, reconstruct_forward
from search.global_stage import global_search
from sim.world import WHEEL_PRESETS

from test_search import made_by_simulator

LOCKED = WHEEL_PRESETS["locked"]


class TwoBasins:
    """An objective on [-10, 10]^2 with a shallow basin at (-5, -5) (value 1) and a deeper one at
    (5, 5) (value 0): the same interface a search problem offers the optimisers."""

    names = ("u", "v")
    bounds = [(-10.0, 10.0), (-10.0, 10.0)]

    def __init__(self):
        self.evaluations = 0
        self.runs = []

    def value(self, x):
        x = np.asarray(x, float)
        return min(1.0 + 0.02 * float(np.sum((x + 5.0) ** 2)), 0.1 * float(np.sum((x - 5.0) ** 2)))

    def fit(self, x):
        self.evaluations += 1
        return Fit(self.value(x), (0.0,) * 6, None, False), None

    def steps(self, x):
        return np.array([1.0, 1.0])

    def clip(self, x):
        return np.clip(np.asarray(x, float), -10.0, 10.0)


@pytest.mark.parametrize("method", ["cma", "de"])
def test_the_global_stage_finds_the_deep_basin_a_local_start_misses(method):
    start = np.array([-5.5, -4.5])
    local = TwoBasins()
    x_local, f_local = nelder_mead(local, start, 400)
    assert f_local.objective > 0.9 and np.allclose(x_local, -5.0, atol=0.5)  # stuck in the shallow basin
    g = TwoBasins()
    x, f = global_search(g, start, 800, method, seed=3)
    assert f.objective < 0.05 and np.allclose(x, 5.0, atol=0.7)
    assert g.evaluations <= 800


def test_a_budget_too_small_for_a_simplex_returns_the_scored_start():
    p = TwoBasins()
    x, f = nelder_mead(p, np.array([-5.5, -4.5]), 3)
    assert np.allclose(x, [-5.5, -4.5]) and f.objective == pytest.approx(p.value(x)) and p.evaluations == 1


@pytest.mark.parametrize("method", ["cma", "de"])
def test_the_global_stage_gives_up_when_nothing_is_found_within_its_patience(method):
    # nothing is ever "found": the stage stops once its patience is spent, not at its budget
    p = TwoBasins()
    global_search(p, np.zeros(2), 800, method, seed=3, found=lambda fit: False, patience=100)
    assert 100 <= p.evaluations < 200
    # found early (the deep basin's floor): the whole budget is spent, as without patience
    q, r = TwoBasins(), TwoBasins()
    global_search(q, np.zeros(2), 800, method, seed=3, found=lambda fit: fit.objective < 1.0, patience=100)
    global_search(r, np.zeros(2), 800, method, seed=3)
    assert q.evaluations == r.evaluations > 200


def test_the_global_stage_is_seeded():
    a = global_search(TwoBasins(), np.zeros(2), 300, "cma", seed=5)
    b = global_search(TwoBasins(), np.zeros(2), 300, "cma", seed=5)
    assert np.array_equal(a[0], b[0]) and a[1].objective == b[1].objective
    with pytest.raises(ValueError, match="global method"):
        global_search(TwoBasins(), np.zeros(2), 10, "random")


def test_a_reconstruction_with_the_global_stage_recovers_a_simulated_case(rear_end):
    speeds = {"A": 55.0, "B": 20.0}
    scn, _ = made_by_simulator(rear_end, speeds, {"A": LOCKED, "B": LOCKED}, (0.1, 0.0))
    r = reconstruct_forward(scn, SearchOptions(global_method="cma", global_evaluations=150, max_evaluations=300))
    assert r.converged
    for vid, s in speeds.items():
        assert r.speeds_kmh[vid] == pytest.approx(s, abs=0.5)
    assert r.assumptions["global_stage"] == {"method": "cma", "evaluations": 150, "seed": 1}


@pytest.mark.parametrize("method", ["cma", "de"])
def test_the_global_stage_on_dask_workers_gives_the_same_answer(rear_end, method):
    from crashrecon.engine import Engine

    scn, _ = made_by_simulator(rear_end, {"A": 55.0, "B": 20.0}, {"A": LOCKED, "B": LOCKED}, (0.1, 0.0))
    opts = SearchOptions(global_method=method, global_evaluations=60, max_evaluations=60)
    here = reconstruct_forward(scn, opts)
    with Engine(workers=2) as eng:
        there = reconstruct_forward(scn, opts, pool=eng.pool())
    assert here.speeds_kmh == there.speeds_kmh and here.fit.objective == there.fit.objective
    assert here.evaluations == there.evaluations


def test_workers_for_a_method_that_runs_in_process_are_refused(capsys):
    import os

    from crashrecon.cli import main
    from conftest import SCENARIOS

    rc = main(["reconstruct", os.path.join(SCENARIOS, "jari_t3.toml"), "--method", "momentum", "--workers", "2",
               "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "--workers: only with the forward method" in err and len(err.strip().splitlines()) == 1
